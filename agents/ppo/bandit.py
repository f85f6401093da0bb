"""``decision="episode"`` as the one-step bandit it is (:class:`EpisodeBandit`), rewarded over the
causal steady window of :mod:`slip_env.measure`."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from slip_env.env import SlipRunEnv
from slip_env.measure import in_online_window

from ..env_state import State, check_arrays


class EpisodeBandit(gym.Wrapper):
    """``decision="episode"`` as a one-step (contextual) bandit.

    ``step(a)`` runs the wrapped ``SlipRunEnv(decision="episode")`` to its end with ``a`` (the env
    holds the first action anyway) and returns one transition, ``terminated=True``, with reward

        R = (sum of env rewards of the steps in the steady window + the env's fall reward) / n_nom

    where the steady window is the causal one (:func:`slip_env.measure.in_online_window`: apex
    time >= duration_s - window_s, 20 s) and
    n_nom = window_s x target cadence is its nominal length: R is the env's mean per-step reward
    in the window of a full run, and a fall (whose env reward charges every remaining step at the
    worst term) is always worse than finishing. ``info`` has the last step's env info plus
    ``env_steps`` (running steps simulated by this pull: the cost) and ``fell``. The observation
    is the env's reset observation (the context; constant without ``init_noise``).
    :meth:`get_state` / :meth:`set_state` save and restore the whole state (checkpoints).
    """

    def __init__(self, env: gym.Env, window_s: float | None = None, transform: str = "mean"):
        super().__init__(env)
        if transform not in ("mean", "log"):
            raise ValueError(f"transform must be 'mean' or 'log', got {transform!r}")
        self.transform = transform
        base: SlipRunEnv = env.unwrapped  # type: ignore[assignment]
        if base.config.decision != "episode":
            raise ValueError("EpisodeBandit needs SlipRunEnv(decision='episode')")
        self.window_s = base.config.options.window_s if window_s is None else float(window_s)
        self._obs0: np.ndarray | None = None

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._obs0 = obs
        return obs, info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        base: SlipRunEnv = self.env.unwrapped  # type: ignore[assignment]
        duration_s = base.config.duration_s
        n_nom = max(self.window_s * base.config.target_cadence_hz, 1.0)
        total = 0.0
        n = 0
        while True:
            obs, r, term, trunc, info = self.env.step(action)
            n += 1
            if term:
                total += r
                break
            if in_online_window(info["apex_time_s"], duration_s, self.window_s) and info["cadence_hz"] > 0.0:
                total += r
            if trunc:
                break
        info = dict(info)
        info["env_steps"] = n
        info["fell"] = bool(term)
        assert self._obs0 is not None
        reward = total / n_nom
        if self.transform == "log":  # -log of the mean per-step penalty (>= 0), floored at 1e-3
            reward = -math.log(max(-reward, 0.0) + 1e-3)
        return self._obs0, reward, True, False, info

    def get_state(self) -> State:
        """``(meta, arrays)`` (:mod:`agents.env_state`): the wrapped env's full state and the
        context observation."""
        meta, arrays = self.env.unwrapped.get_state()
        if self._obs0 is not None:
            arrays["obs0"] = self._obs0.copy()
        return meta, arrays

    def set_state(self, state: State, source: str) -> None:
        """Restore :meth:`get_state`'s output (a bandit built with the same arguments); ValueError
        naming ``source`` if it does not fit (checked before anything changes)."""
        meta, arrays = state
        obs0 = arrays.get("obs0")
        if obs0 is not None:
            check_arrays({"obs0": np.zeros(self.observation_space.shape, self.observation_space.dtype)},
                         {"obs0": obs0}, source, "bandit")
        self.env.unwrapped.set_state((meta, {k: a for k, a in arrays.items() if k != "obs0"}), source)
        self._obs0 = None if obs0 is None else obs0.copy()
