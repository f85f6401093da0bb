"""Stable-Baselines3 ``VecEnv`` adapter over :class:`slip_env.vector_env.SlipRunVectorEnv`.

Stable-Baselines3 does not accept Gymnasium vector envs, so this class speaks SB3's VecEnv API
(``reset() -> obs``, ``step_async`` / ``step_wait -> (obs, rewards, dones, infos)``, a list of
per-env info dicts with ``terminal_observation`` and ``TimeLimit.truncated``) on top of the
batched env, which it drives in ``SAME_STEP`` autoreset mode: as in SB3's own ``DummyVecEnv``,
an ended env is reset within the step, the returned observation is the reset one and the
last observation is in ``infos[i]["terminal_observation"]``.

Usage::

    from stable_baselines3 import PPO
    from agents.vec_env import SlipRunSB3VecEnv
    venv = SlipRunSB3VecEnv(num_envs=8, participant="P3")   # any SlipRunEnv argument
    model = PPO("MlpPolicy", venv).learn(100_000)
"""

from __future__ import annotations

from copy import deepcopy
from typing import Any, Sequence

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from slip_env.checks import shown
from slip_env.env import SlipRunV1VectorEnv, SlipRunVectorEnv
from slip_env.env.core import INFO, check_actions, check_render_mode, check_seed, step_info
from slip_env.env.sliprun import RESET_OPTIONS

from .env_state import State

PER_ROW_ATTRS = ("config", "participant")
"""Attributes that ``get_attr`` returns row by row (from ``SlipRunVectorEnv.configs``)."""
SETTABLE_ATTRS = ("render_mode",)
"""Attributes ``set_attr`` may change (checked as the constructor checks them); the env's other
settings are constructor arguments, and participant and init_noise reset options (``set_options``)."""


class SlipRunSB3VecEnv(VecEnv):
    """SB3 ``VecEnv`` of N SlipRun-v0 runners stepped by one compiled call.

    Args:
        num_envs: number of runners (ignored when ``venv`` is given).
        env_id: ``"SlipRun-v0"`` or ``"SlipRun-v1"`` (ignored when ``venv`` is given).
        venv: an existing ``SlipRunVectorEnv`` with ``autoreset_mode=SAME_STEP``; by default
            one is built from ``num_envs`` and ``env_kwargs``.
        **env_kwargs: :class:`slip_env.env.SlipRunEnv` arguments (participant, decision, ...).

    Per-env infos: the single env's (:func:`slip_env.env.core.step_info`: the metrics of
    ``INFO_KEYS``, ``status``, ``fall_reason`` on a fall) plus ``TimeLimit.truncated`` (truncated
    and not terminated) and, when the episode ended, ``terminal_observation``. Rewards are
    float32, as in ``DummyVecEnv``.

    ``seed(s)`` (SB3: env i gets s + i at the next reset) and ``set_options`` are honoured by the
    next ``reset()``; both check their argument at once (seed None or an integer >= 0; options
    None, one dict or a list of ``num_envs`` dicts with keys participant and init_noise, each value
    as ``reset`` checks it) and raise ValueError, keeping what was set before, on a bad one.
    ``step_async`` takes exactly (num_envs, action_dim) finite numbers (SB3's batch of actions;
    ValueError otherwise, before anything is stored). ``get_attr`` returns the batched env's
    attribute for every index (per row for ``config`` and ``participant``; AttributeError for an
    unknown name, as SB3 expects). ``set_attr`` (only :data:`SETTABLE_ATTRS`) and ``env_method``
    (a public method of the batched env) act on the batched env as a whole, so their ``indices``
    must select every env; anything else is a ValueError. No env is wrapped.
    :meth:`get_state` / :meth:`set_state` save and restore the full state of the runners (kernel
    arrays, per-env generators), so that stepping on from a restored state gives what stepping on
    from the saved one gave (checkpoints, :mod:`agents.ppo.checkpoint`).
    """

    def __init__(self, num_envs: int = 8, venv: SlipRunVectorEnv | None = None, env_id: str = "SlipRun-v0",
                 **env_kwargs: Any):
        if venv is None:
            classes = {"SlipRun-v0": SlipRunVectorEnv, "SlipRun-v1": SlipRunV1VectorEnv}
            if env_id not in classes:
                raise ValueError(f"env_id must be one of {', '.join(classes)}; got {env_id!r}")
            venv = classes[env_id](num_envs, autoreset_mode=AutoresetMode.SAME_STEP, **env_kwargs)
        elif env_kwargs:
            raise ValueError("pass either venv or env keyword arguments, not both")
        if venv.autoreset_mode != AutoresetMode.SAME_STEP:
            raise ValueError("the SlipRunVectorEnv must use autoreset_mode=AutoresetMode.SAME_STEP")
        self.venv = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None
        self._actions_shape: tuple[int, ...] = tuple(venv.action_space.shape)

    # ------------------------------------------------------------------ SB3 API
    def reset(self) -> np.ndarray:
        seeds: list[int | None] | None = list(self._seeds) if any(s is not None for s in self._seeds) else None
        resets = self._option_resets(self._options)
        if resets[0][0] is None:  # the same options for every env
            obs, _ = self.venv.reset(seed=seeds, options=dict(resets[0][1]) or None)
        else:  # per-env options: one masked reset per env, each checked before the first
            self._check_option_resets(resets)
            obs, _ = self.venv.reset(seed=seeds)
            for mask, opt in resets:
                obs, _ = self.venv.reset(options={**opt, "reset_mask": mask})
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = check_actions(actions, self._actions_shape, "actions")

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        return super().seed(check_seed(seed))

    def set_options(self, options: list[dict] | dict | None = None) -> None:
        per_env = self._per_env_options(options)
        self._check_option_resets(self._option_resets(per_env))
        self._options = per_env

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_async() must be called before step_wait()")
        obs, rows, _, final_obs = self.venv.step_arrays(self._actions)
        self._actions = None
        cols = INFO.columns(rows)
        dones = (cols["terminated"] == 1.0) | (cols["truncated"] == 1.0)
        infos = [self._info(row) for row in rows]
        if final_obs is not None:
            for k, i in enumerate(np.flatnonzero(dones)):
                infos[i]["terminal_observation"] = final_obs[k]
        return obs, cols["reward"].astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        idx = list(self._get_indices(indices))
        if attr_name in PER_ROW_ATTRS:
            configs = self.venv.configs
            return [configs[i] if attr_name == "config" else configs[i].participant for i in idx]
        value = getattr(self.venv, attr_name)
        return [value for _ in idx]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        self._check_all_indices("set_attr", indices)
        if attr_name not in SETTABLE_ATTRS:
            raise ValueError(f"set_attr: attr_name must be one of {', '.join(SETTABLE_ATTRS)}, got {attr_name!r} "
                             "(settings are constructor arguments; participant and init_noise: set_options)")
        check_render_mode(value, self.venv.metadata["render_modes"])
        self.venv.render_mode = value
        self.render_mode = value  # SB3's VecEnv.render reads its own copy

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None,
                   **method_kwargs: Any) -> list[Any]:
        idx = self._check_all_indices("env_method", indices)
        method = None if not isinstance(method_name, str) or method_name.startswith("_") \
            else getattr(type(self.venv), method_name, None)
        if not callable(method):
            raise ValueError(f"env_method: method_name must name a public method of {type(self.venv).__name__}, "
                             f"got {method_name!r}")
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in idx]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        frames = self.venv.render()
        return [None] * self.num_envs if frames is None else list(frames)

    # ------------------------------------------------------------------ state
    def get_state(self) -> State:
        """``(meta, arrays)`` (:mod:`agents.env_state`): every runner's kernel arrays, which rows
        ended, each row's generator state and pending SB3 seeds. JSON and numpy arrays only."""
        meta, arrays = self.venv.get_state()
        return {**meta, "seeds": list(self._seeds), "options": [dict(o) for o in self._options]}, arrays

    def set_state(self, state: State, source: str) -> None:
        """Restore :meth:`get_state`'s output (an env built with the same arguments); ValueError
        naming ``source`` if it does not fit this env (checked before anything changes)."""
        meta, arrays = state
        self.venv.set_state((meta, arrays), source)
        self._seeds, self._options = list(meta["seeds"]), [dict(o) for o in meta["options"]]

    # ------------------------------------------------------------------ helpers
    def _check_all_indices(self, what: str, indices: VecEnvIndices) -> list[int]:
        idx = list(self._get_indices(indices))
        if sorted(idx) != list(range(self.num_envs)):
            raise ValueError(f"{what} acts on the batched env as a whole: indices must select every env "
                             f"(None or all of 0..{self.num_envs - 1}), got {shown(indices)}")
        return idx

    def _per_env_options(self, options: Any) -> list[dict[str, Any]]:
        """SB3's ``set_options`` argument as one dict per env (None: {}; one dict: the same for
        all); ValueError on anything else or on a key ``reset`` would not accept here."""
        if options is None:
            options = {}
        if isinstance(options, dict):
            options = [options] * self.num_envs
        if not isinstance(options, (list, tuple)) or len(options) != self.num_envs \
                or not all(isinstance(o, dict) for o in options):
            raise ValueError(f"options must be None, a dict or a list of num_envs={self.num_envs} dicts; "
                             f"got {shown(options)}")
        for opt in options:
            unknown = sorted(map(str, set(opt) - set(RESET_OPTIONS)))
            if unknown:
                raise ValueError(f"unknown reset option(s) {unknown}; allowed: {', '.join(RESET_OPTIONS)}")
        return deepcopy(list(options))

    def _option_resets(self, options: list[dict[str, Any]]) -> list[tuple[np.ndarray | None, dict[str, Any]]]:
        """The resets that apply per-env ``options``: [(None, options)] when every env has the same
        ones, else one (mask of env i, env i's options) per env that has any."""
        if all(o == options[0] for o in options):
            return [(None, options[0])]
        out = []
        for i, opt in enumerate(options):
            if opt:
                mask = np.zeros(self.num_envs, dtype=np.bool_)
                mask[i] = True
                out.append((mask, opt))
        return out

    def _check_option_resets(self, resets: list[tuple[np.ndarray | None, dict[str, Any]]]) -> None:
        """ValueError (naming the env for per-env options) if the batched env would reject one of
        ``resets`` (:meth:`_option_resets`); changes nothing."""
        for mask, opt in resets:
            if mask is None:
                self.venv.check_reset(options=opt)
                continue
            try:
                self.venv.check_reset(options={**opt, "reset_mask": mask})
            except ValueError as e:
                raise ValueError(f"options[{int(np.flatnonzero(mask)[0])}]: {e}") from None

    def _info(self, row: np.ndarray) -> dict[str, Any]:
        _, terminated, truncated, info = step_info(row, self.venv.amplitude_on)
        info["TimeLimit.truncated"] = truncated and not terminated
        return info
