"""``SlipRunVectorEnv``: N SlipRun runners advanced together by one compiled kernel call per step.

A native :class:`gymnasium.vector.VectorEnv` (what ``gymnasium.make_vec("SlipRun-v0",
num_envs=N, vectorization_mode="vector_entry_point")`` returns). It shares the compiled step of
:class:`~slip_env.env.sliprun.SlipRunEnv` (:class:`~slip_env.env.core.RunnerBatch`), so row i gives exactly
what a single env seeded with ``seed + i`` gives, step by step, and its ``info`` dict has the
layout Gymnasium's ``SyncVectorEnv`` builds from the single envs' infos.
"""

from __future__ import annotations

import numbers
from collections import deque
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..checks import shown
from ..model.options import STATUS_NAMES
from ..model.participants import Participant
from .batch import RowUpdate, RunnerBatch
from .indices import I_REWARD, I_STATUS, I_STRIDE, I_TERM, I_TRUNC, NI
from .runner import RunnerConfig
from .schema import INFO_KEYS, INFO_KEYS_P, action_space_for
from .versions import settings_from_kwargs, observation_space
from .sliprun import RENDER_HISTORY_STEPS, RESET_OPTIONS
from .state import (State, arrays_and_flags, copy_generator, generator_from_state, generator_state, load_generator,
                    set_arrays_and_flags, set_batch_arrays)
from .validation import check_actions, check_init_noise, check_render_mode, check_reset_options, check_row_seeds


VECTOR_RESET_OPTIONS = RESET_OPTIONS + ("reset_mask",)
"""The keys a vector env's ``reset(options=...)`` accepts."""


def _is_per_row(value: Any) -> bool:
    """A list, tuple or 1-D array holds one value per row; anything else is one value for all."""
    return isinstance(value, (list, tuple)) or (isinstance(value, np.ndarray) and value.ndim == 1)


def _per_row(value: Any, n: int, name: str) -> list[Any]:
    """One value for all rows, or a list/tuple/1-D array with one value per row (ValueError naming
    ``name`` on another length)."""
    if _is_per_row(value):
        if len(value) != n:
            raise ValueError(f"{name} must be one value or a list of num_envs={n} values, got {len(value)} values")
        return list(value)
    return [value] * n


@dataclass(frozen=True)
class _ResetPlan:
    """A checked ``reset``: the rows it resets, their seeds (None: keep the row's generator) and the
    new settings it writes into them."""

    rows: np.ndarray
    seeds: list[int | None]
    env_seed: int | None
    update: RowUpdate | None


def check_episode_steps(max_episode_steps: Any, duration_s: float) -> None:
    """``max_episode_steps`` of ``gymnasium.make_vec`` (the spec's, or the caller's): the vector env
    ends episodes by simulated time, so it accepts None or a bound no run of ``duration_s`` can
    reach (:func:`slip_env.env.registration.step_bound`); a smaller one would have to cut episodes
    by step count, which it does not do: ValueError, rather than ignore it."""
    from .registration import step_bound

    if max_episode_steps is None:
        return
    bound = step_bound(duration_s)
    if isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, (int, np.integer)) \
            or max_episode_steps < bound:
        raise ValueError(f"max_episode_steps must be None or an integer >= {bound} (the most steps a run of "
                         f"duration_s={duration_s:g} can take; episodes end by simulated time: set duration_s), "
                         f"got {max_episode_steps!r}")


THREADED_COPY_ROWS = 16
"""Rows from which :meth:`SlipRunVectorEnv.copy_rows` makes a copy that steps over numba's threads:
the rollout look-ahead's 27 copies of one runner stepped in 0.77 s a run of ``python -m
agents.tune`` threaded, against 0.87 s serially, with the same results (2 cores)."""


class SlipRunVectorEnv(VectorEnv):
    """N independent SlipRun-v0 runners in one batch (see :class:`~slip_env.env.sliprun.SlipRunEnv`
    for actions, observations, rewards and episode ends; all its keyword arguments are accepted
    here and apply to every row).

    Extra arguments:

    | argument | default | meaning |
    |---|---|---|
    | num_envs | 1 | number of runners N >= 1 |
    | participant | "P1" | one participant for all rows, or a list of N (names, TOML paths, Participant) |
    | init_noise | 0.0 | one value or a list of N values in [0, 1] |
    | autoreset_mode | NEXT_STEP | ``AutoresetMode`` (or its value string) |

    Autoreset (``metadata["autoreset_mode"]``):

    * ``NEXT_STEP`` (default, Gymnasium's): a row that ended is reset by the following
      ``step``, whose action for that row is ignored; that step returns the reset observation,
      reward 0, terminated = truncated = False, and no step info for the row (masks False).
    * ``SAME_STEP``: ended rows are reset within the same ``step``; the returned observation is
      the reset one and ``info["final_obs"]`` / ``info["final_info"]`` (with masks
      ``_final_obs`` / ``_final_info``) hold the last observation and step info.
    * ``DISABLED``: ended rows must be reset with ``reset(options={"reset_mask": mask})``
      before the next step (else RuntimeError).

    Actions: exactly (N, action_dim) (the batched ``action_space``'s shape), numbers, finite; any
    other shape ((N * action_dim,), (action_dim, N), (2, N, 2), a single row) is a ValueError naming
    both shapes, as in the single env nothing is reshaped. ``step`` before the first ``reset`` is a
    RuntimeError; after an episode end a row autoresets (above).

    Seeding: ``reset(seed=s)`` seeds row i's generator with s + i (a list of N seeds, each None or
    an integer >= 0, gives one per row), as ``SyncVectorEnv`` seeds its sub-envs; autoresets draw
    from the row's generator. ``reset(options=...)`` accepts ``participant`` (one or a list of N),
    ``init_noise`` (one or a list of N) and ``reset_mask`` (bool array (N,): reset only those rows);
    participant and noise persist. ``reset`` checks everything (seed, option keys, every entry of a
    per-row list, also those of rows the mask leaves alone) before it changes anything: a bad value
    is a ValueError naming it, and the env is left exactly as it was.

    Each ``step`` makes one ``kernel.step_batch_serial`` call for all rows (one numba thread)
    between two small compiled calls (action map, then reward/observation).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 3, "autoreset_mode": AutoresetMode.NEXT_STEP}
    version = 0

    def __init__(self, num_envs: int = 1, participant: str | Participant | Sequence[str | Participant] = "P1", *,
                 init_noise: float | Sequence[float] = 0.0, render_mode: str | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, max_episode_steps: int | None = None,
                 **kwargs: Any):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        check_render_mode(render_mode, self.metadata["render_modes"])
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            allowed = ", ".join(m.value for m in AutoresetMode)
            raise ValueError(f"autoreset_mode must be one of {allowed}; got {autoreset_mode!r}") from None
        n = int(num_envs)
        settings, reward = settings_from_kwargs(kwargs, self.version)
        configs = [RunnerConfig.build(p, settings, reward, self.version) for p in _per_row(participant, n, "participant")]
        check_episode_steps(max_episode_steps, settings.duration_s)
        self._setup(configs, _per_row(init_noise, n, "init_noise"), mode, render_mode)

    def _setup(self, configs: list[RunnerConfig], init_noise: list[float], mode: AutoresetMode,
               render_mode: str | None) -> None:
        """The env's rows from their configs (:meth:`__init__` and :meth:`copy_rows`)."""
        n = len(configs)
        self._batch = RunnerBatch(configs, init_noise)
        self.num_envs = n
        self.autoreset_mode = mode
        self.metadata = dict(type(self).metadata, autoreset_mode=mode)
        self.render_mode = render_mode
        self.single_action_space = action_space_for(configs[0].energy_action, configs[0].options.n_tactics)
        self.action_space = batch_space(self.single_action_space, n)
        self.single_observation_space = observation_space(self.version, configs[0].amplitude_on)
        self.observation_space = batch_space(self.single_observation_space, n)
        self._actions_shape: tuple[int, int] = (n, self.single_action_space.shape[0])
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._ended = np.zeros(n, dtype=np.bool_)  # row finished its episode in the last step
        self._has_reset = False
        self._history: list[deque[np.ndarray]] = [deque(maxlen=RENDER_HISTORY_STEPS) for _ in range(n)]

    # ------------------------------------------------------------------ properties
    @property
    def configs(self) -> list[RunnerConfig]:
        """Per-row settings (participant, targets, E_ref, ...)."""
        return list(self._batch.configs)

    @property
    def kernel_states(self) -> np.ndarray:
        """Kernel states (N, kernel.NS), a copy."""
        return self._batch.states.copy()

    @property
    def kernel_params(self) -> np.ndarray:
        """Kernel parameters (N, kernel.NP) in force (gains and E_ref of the last step), a copy."""
        return self._batch.params.copy()

    @property
    def last_records(self) -> np.ndarray:
        """Last step's records (N, kernel.NR), a copy."""
        return self._batch.records.copy()

    @property
    def amplitude_on(self) -> bool:
        """The step's ``info`` rows carry the amplitude entries (:data:`~slip_env.env.core.INFO_KEYS_P`)."""
        return bool(self._batch.amplitude)

    # ------------------------------------------------------------------ state
    def get_state(self) -> State:
        """``(meta, arrays)`` (:mod:`slip_env.env.state`): each row's generator, the env's own, whether
        it was reset, which rows ended, and every runner's kernel arrays. JSON-ready data and numpy
        arrays only."""
        meta = {"rngs": [generator_state(g) for g in self._rngs], "np_random": generator_state(self._np_random),
                "np_random_seed": self._np_random_seed, "has_reset": bool(self._has_reset)}
        return meta, arrays_and_flags(self._batch, "ended", self._ended)

    def set_state(self, state: State, source: str) -> None:
        """Restore :meth:`get_state`'s output (an env built with the same arguments); ValueError
        naming ``source`` if it does not fit this env (checked before anything changes)."""
        meta, arrays = state
        if len(meta["rngs"]) != self.num_envs:
            raise ValueError(f"{source}: the state has {len(meta['rngs'])} envs, this env {self.num_envs}")
        rngs = [generator_from_state(g, source) for g in meta["rngs"]]
        np_random = generator_from_state(meta["np_random"], source)
        set_arrays_and_flags(self._batch, "ended", self._ended, arrays, source)
        self._rngs, self._np_random, self._np_random_seed = rngs, np_random, meta["np_random_seed"]
        self._has_reset = bool(meta["has_reset"])

    def copy_rows(self, rows: Sequence[int]) -> "SlipRunVectorEnv":
        """A new env of this class whose row j is a copy of this env's row ``rows[j]`` (repeats
        allowed): its settings and its current state (kernel arrays, generator, ended flag), with no
        render mode. Stepping the copy leaves this env as it is, and row j of the copy steps as row
        ``rows[j]`` would. :meth:`load_rows` brings a copy up to date later (a look-ahead, say, steps
        such copies from each state of a run). A copy of :data:`THREADED_COPY_ROWS` rows or more
        steps its rows over numba's threads (the same results). ValueError on a row outside 0..N-1."""
        idx = self._check_rows(rows)
        new = type(self).__new__(type(self))
        new._setup([self._batch.configs[i] for i in idx], [float(x) for x in self._batch.init_noise[idx]],
                   self.autoreset_mode, None)
        new._batch.threaded = len(idx) >= THREADED_COPY_ROWS
        new.load_rows(self, idx)
        return new

    def load_rows(self, source: "SlipRunVectorEnv", rows: Sequence[int]) -> None:
        """Set every row j of this env to the current state of ``source``'s row ``rows[j]``: this env
        must be ``source.copy_rows(rows)`` (the same rows, whose settings ``source`` has kept);
        ValueError otherwise, before anything changes."""
        idx = source._check_rows(rows)
        if type(source) is not type(self) or len(idx) != self.num_envs \
                or any(self._batch.configs[j] is not source._batch.configs[i] for j, i in enumerate(idx)):
            raise ValueError("load_rows: this env is not source.copy_rows(rows) (other rows, or their settings changed)")
        set_batch_arrays(self._batch, {k: v[idx] for k, v in vars(source._batch).items() if isinstance(v, np.ndarray)},
                         "load_rows")
        self._ended[...] = source._ended[idx]
        states = {i: g.bit_generator.state for i in set(idx.tolist()) if (g := source._rngs[i]) is not None}
        self._rngs = [load_generator(self._rngs[j], source._rngs[i], states.get(i)) for j, i in enumerate(idx.tolist())]
        self._np_random = load_generator(self._np_random, source._np_random)
        self._np_random_seed = source._np_random_seed
        self._has_reset = source._has_reset

    def _check_rows(self, rows: Sequence[int]) -> np.ndarray:
        idx = np.asarray(rows)
        if idx.ndim != 1 or len(idx) == 0 or idx.dtype.kind not in "iu" or idx.min() < 0 or idx.max() >= self.num_envs:
            raise ValueError(f"rows must be a non-empty list of row indices in 0..{self.num_envs - 1}, got {shown(rows)}")
        return idx.astype(np.int64)

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        plan = self._plan_reset(seed, options)  # everything checked before anything changes
        super().reset(seed=plan.env_seed)
        for i in plan.rows:
            if plan.seeds[i] is not None or self._rngs[i] is None:
                self._rngs[i] = seeding.np_random(plan.seeds[i])[0]
        if plan.update is not None:
            self._batch.apply(plan.update)
        self._reset(plan.rows)
        self._has_reset = True
        return self._batch.obs.copy(), {}

    def check_reset(self, *, seed: Any = None, options: Any = None) -> None:
        """Raise the ValueError ``reset(seed=seed, options=options)`` would raise, if any; changes
        nothing (the SB3 adapter checks its stored seeds and options with it)."""
        self._plan_reset(seed, options)

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        obs, info_rows, stepped, final_obs = self.step_arrays(actions)
        rew = info_rows[:, I_REWARD].copy()
        term = info_rows[:, I_TERM] == 1.0
        trunc = info_rows[:, I_TRUNC] == 1.0
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            ended = term | trunc
            infos = self._info_dict(info_rows, stepped & ~ended, term & ~ended)
            if ended.any():
                infos.update(self._final_infos(info_rows, final_obs, ended, term))
        else:
            infos = self._info_dict(info_rows, stepped, term)
        return obs, rew, term, trunc, infos

    def step_arrays(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
        """The step as arrays: (observations (N, 14) float32, info rows (N, env.NI) with reward,
        status, terminated and truncated in columns env.I_REWARD, I_STATUS, I_TERM, I_TRUNC and
        the metrics of ``INFO_KEYS`` from env.I_STRIDE on, mask of the rows that were stepped,
        final observations of the rows that ended (SAME_STEP mode; else None))."""
        if not self._has_reset:
            raise RuntimeError("call reset() before step()")
        acts = check_actions(actions, self._actions_shape, "actions")
        stepped = ~self._ended
        if self._ended.any():
            if self.autoreset_mode == AutoresetMode.DISABLED:
                raise RuntimeError("autoreset_mode=DISABLED: reset the ended rows with "
                                   "reset(options={'reset_mask': mask}) before stepping")
            self._reset(np.flatnonzero(self._ended))  # NEXT_STEP
        info_rows = np.zeros((self.num_envs, NI))
        self._batch.step(acts, stepped, info_rows)
        ended = (info_rows[:, I_TERM] == 1.0) | (info_rows[:, I_TRUNC] == 1.0)
        if self.render_mode is not None:
            self._remember(stepped & (info_rows[:, I_TERM] == 0.0))
        final_obs = None
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            if ended.any():
                final_obs = self._batch.obs[ended].copy()
                self._reset(np.flatnonzero(ended))
            self._ended[:] = False
        else:
            self._ended = ended
        return self._batch.obs.copy(), info_rows, stepped, final_obs

    def render(self) -> tuple[np.ndarray, ...] | None:
        if self.render_mode is None:
            return None
        from .render import render_runner

        b = self._batch
        return tuple(render_runner(list(self._history[i]), b.states[i], b.params[i]) for i in range(self.num_envs))

    def action_to_controls(self, actions: Any) -> np.ndarray:
        """(N, 4) array of the (w_k, w_theta, w_f, E_ref) each row's action maps to."""
        return self._batch.controls(check_actions(actions, self._actions_shape, "actions"))

    # ------------------------------------------------------------------ helpers
    def _reset(self, rows: np.ndarray) -> None:
        self._batch.reset_rows(rows, [self._rngs[i] for i in rows])
        self._ended[rows] = False
        for i in rows:
            self._history[i].clear()

    def _reset_mask(self, mask: Any) -> np.ndarray:
        if mask is None:
            return np.ones(self.num_envs, dtype=np.bool_)
        if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (self.num_envs,):
            raise ValueError(f"options['reset_mask'] must be a bool numpy array of shape ({self.num_envs},)")
        if not mask.any():
            raise ValueError("options['reset_mask'] must select at least one row")
        return mask

    def _plan_reset(self, seed: Any, options: Any) -> _ResetPlan:
        """``reset``'s arguments checked (ValueError naming the argument and what it allows) and
        turned into what it applies; changes nothing. A per-row list is checked in every entry,
        also those of rows the mask leaves alone (they are not applied)."""
        seeds = check_row_seeds(seed, self.num_envs)
        opts = check_reset_options(options, VECTOR_RESET_OPTIONS)
        rows = np.flatnonzero(self._reset_mask(opts.pop("reset_mask", None)))
        configs = noise = None
        if "participant" in opts:
            configs = self._per_row_option(opts["participant"], "participant", rows,
                                           lambda i, p: self._batch.configs[i].with_participant(p))
        if "init_noise" in opts:
            noise = self._per_row_option(opts["init_noise"], "init_noise", rows, lambda i, x: check_init_noise(x))
        update = None if configs is None and noise is None else self._batch.prepare(rows, configs, noise)
        env_seed = seeds[0] if isinstance(seed, numbers.Integral) else None
        return _ResetPlan(rows, seeds, env_seed, update)

    def _per_row_option(self, value: Any, key: str, rows: np.ndarray, check: Callable[[int, Any], Any]) -> list[Any]:
        """``check(i, entry)`` (which raises ValueError on a bad entry) of reset option ``key``'s
        entry for each row: every row of a per-row list, the reset rows for one value; its results
        for ``rows``. The error names the option and, in a list, the entry."""
        per_row = _is_per_row(value)
        entries = _per_row(value, self.num_envs, f"options['{key}']")
        results = {}
        for i in range(self.num_envs) if per_row else rows:
            try:
                results[i] = check(int(i), entries[i])
            except ValueError as e:
                raise ValueError(f"options['{key}']{f'[{i}]' if per_row else ''}: {e}") from None
        return [results[i] for i in rows]

    def _info_dict(self, info_rows: np.ndarray, mask: np.ndarray, fell: np.ndarray) -> dict[str, Any]:
        """Gymnasium vector info: each key's (N,) array (0 where masked out, as ``SyncVectorEnv``
        fills it) plus a bool mask ``_key``."""
        cols = info_rows.T.copy()
        if not mask.all():
            cols[:, ~mask] = 0.0
        keys = INFO_KEYS_P if self._batch.amplitude else INFO_KEYS
        masks = np.repeat(mask[None, :], len(keys) + 1, axis=0)
        infos: dict[str, Any] = {}
        for j, key in enumerate(keys):
            infos[key] = cols[I_STRIDE + j]
            infos["_" + key] = masks[j]
        infos["status"] = cols[I_STATUS].astype(np.int64)
        infos["_status"] = masks[-1]
        if fell.any():
            reasons = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(fell):
                reasons[i] = STATUS_NAMES[int(info_rows[i, I_STATUS])]
            infos["fall_reason"] = reasons
            infos["_fall_reason"] = fell.copy()
        return infos

    def _final_infos(self, info_rows: np.ndarray, final_obs: np.ndarray, ended: np.ndarray,
                     term: np.ndarray) -> dict[str, Any]:
        obs_arr = np.full(self.num_envs, None, dtype=object)
        for k, i in enumerate(np.flatnonzero(ended)):
            obs_arr[i] = final_obs[k]
        return {"final_obs": obs_arr, "_final_obs": ended.copy(),
                "final_info": self._info_dict(info_rows, ended, term), "_final_info": ended.copy()}

    def _remember(self, rows_ok: np.ndarray) -> None:
        for i in np.flatnonzero(rows_ok):
            self._history[i].append(self._batch.records[i].copy())

    def __repr__(self) -> str:
        return f"{type(self).__name__}(num_envs={self.num_envs}, participant={self._batch.configs[0].participant.name})"


class SlipRunV1VectorEnv(SlipRunVectorEnv):
    """N independent SlipRun-v1 runners in one batch (:class:`~slip_env.env.sliprun.SlipRunV1Env`'s
    contract; everything else as :class:`SlipRunVectorEnv`)."""

    version = 1


__all__ = ["THREADED_COPY_ROWS", "SlipRunVectorEnv", "SlipRunV1VectorEnv"]
