"""One evaluation for every policy: deterministic SlipRun-v0 episodes -> return and steady gait.

Works for anything with SB3's ``predict(obs, state=None, episode_start=None,
deterministic=True) -> (actions, state)``: a :class:`agents.baseline.TacticsPolicy` or a
trained Stable-Baselines3 model. The episodes run side by side in one
:class:`slip_env.vector_env.SlipRunVectorEnv` (row i seeded with ``seed + i``).

The steady state is computed as the simulator's run summary does (``kernel.summarize``): over
the complete steps with a stride (from the 2nd step on) whose apex time is within the last
``ModelOptions.window_s`` seconds of the episode.

Example::

    from agents.baseline import TacticsPolicy
    from agents.evaluate import evaluate_policy
    ev = evaluate_policy(TacticsPolicy.table4("P1"), participant="P1")
    ev.mean_return, ev.stride_m, ev.cadence_hz
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from slip_env.env.core import I_APEX_T, I_AMP, I_CAD, I_EREF, I_REWARD, I_SPEED, I_STATUS, I_STRIDE, I_TERM, I_TRUNC, \
    I_WF, I_WK, I_WTH
from slip_env.model.options import DEFAULT_OPTIONS, STATUS_NAMES, ModelOptions
from slip_env.model.participants import Participant
from slip_env.env import SlipRunVectorEnv


@dataclass(frozen=True)
class Evaluation:
    """Result of :func:`evaluate_policy`; gait values are means over episodes of each
    episode's steady-window mean (SI units; amplitude in mm)."""

    participant: str
    n_episodes: int
    mean_return: float
    std_return: float
    returns: tuple[float, ...]
    episode_steps: tuple[int, ...]
    n_falls: int
    fall_reasons: tuple[str, ...]
    stride_m: float
    cadence_hz: float
    speed_mps: float
    amplitude_mm: float
    stride_sd_m: float
    cadence_sd_hz: float
    n_window: int
    weights: tuple[float, float, float]
    e_ref_j: float
    target_stride_m: float
    target_cadence_hz: float
    v_ref_mps: float

    @property
    def stride_error_m(self) -> float:
        return self.stride_m - self.target_stride_m

    @property
    def cadence_error_hz(self) -> float:
        return self.cadence_hz - self.target_cadence_hz

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["stride_error_m"] = self.stride_error_m
        d["cadence_error_hz"] = self.cadence_error_hz
        return d


def _run_episodes(model: Any, venv: SlipRunVectorEnv, seed: int, deterministic: bool) -> list[np.ndarray]:
    """Step all rows until each has ended once; per row, its episode's info rows (steps, NI)."""
    obs, _ = venv.reset(seed=seed)
    n = venv.num_envs
    done = np.zeros(n, dtype=np.bool_)
    rows: list[list[np.ndarray]] = [[] for _ in range(n)]
    state, starts = None, np.ones(n, dtype=np.bool_)
    while not done.all():
        actions, state = model.predict(obs, state=state, episode_start=starts, deterministic=deterministic)
        obs, info, stepped, _ = venv.step_arrays(actions)
        starts = np.zeros(n, dtype=np.bool_)
        for i in np.flatnonzero(stepped & ~done):
            rows[i].append(info[i])
        done |= (info[:, I_TERM] == 1.0) | (info[:, I_TRUNC] == 1.0)
    return [np.array(r) for r in rows]


def _exact_mean(x: np.ndarray) -> float:
    """Mean that returns a constant column's value exactly (weights of a constant policy)."""
    if len(x) == 0:
        return float("nan")
    return float(x[0]) if np.all(x == x[0]) else float(x.mean())


def _steady(ep: np.ndarray, window_s: float) -> dict[str, np.ndarray | int]:
    """Window statistics of one episode's info rows, as ``kernel.summarize`` computes them."""
    ok = ep[:, I_STATUS] == 0.0
    n_ok = int(ok.sum())
    t_end = ep[n_ok - 1, I_APEX_T] if n_ok > 0 else 0.0
    idx = np.arange(len(ep))
    win = ok & (idx >= 1) & (ep[:, I_APEX_T] >= t_end - window_s)
    w = ep[win]
    out: dict[str, Any] = {"n": int(win.sum())}
    for key, col in (("stride", I_STRIDE), ("cadence", I_CAD), ("speed", I_SPEED), ("amp", I_AMP)):
        out[key] = float(w[:, col].mean()) if len(w) else float("nan")
    for key, col in (("wk", I_WK), ("wth", I_WTH), ("wf", I_WF), ("eref", I_EREF)):
        out[key] = _exact_mean(w[:, col])
    dd = max(len(w) - 1, 1)
    out["stride_sd"] = float(np.sqrt(((w[:, I_STRIDE] - out["stride"]) ** 2).sum() / dd)) if len(w) else float("nan")
    out["cadence_sd"] = float(np.sqrt(((w[:, I_CAD] - out["cadence"]) ** 2).sum() / dd)) if len(w) else float("nan")
    return out


def evaluate_policy(model: Any, participant: str | Participant = "P1", n_episodes: int = 1, seed: int = 0,
                    init_noise: float = 0.0, deterministic: bool = True,
                    options: ModelOptions = DEFAULT_OPTIONS, **env_kwargs: Any) -> Evaluation:
    """Run ``n_episodes`` deterministic episodes of SlipRun-v0 with ``model.predict``.

    Args:
        model: a TacticsPolicy, an SB3 model or anything with SB3's ``predict``.
        participant: the runner (name, TOML path or Participant).
        n_episodes: episodes, run in parallel rows (>= 1); they differ only with init_noise > 0.
        seed: row i is seeded with seed + i.
        init_noise: initial-state perturbation in [0, 1] (see SlipRunEnv).
        deterministic: passed to ``predict``.
        options: simulator options; its ``window_s`` is the steady window.
        **env_kwargs: further SlipRunEnv arguments (decision, energy_action, duration_s, targets,
            reward weights, ...).

    Returns an :class:`Evaluation`: mean/std return, falls, steady stride/cadence/speed/amplitude
    and the weights and E_ref the policy used in the window (means).
    """
    if isinstance(n_episodes, bool) or not isinstance(n_episodes, (int, np.integer)) or n_episodes < 1:
        raise ValueError(f"n_episodes must be an integer >= 1, got {n_episodes!r}")
    venv = SlipRunVectorEnv(int(n_episodes), participant=participant, init_noise=init_noise, options=options,
                            **env_kwargs)
    episodes = _run_episodes(model, venv, seed, deterministic)
    returns = [float(ep[:, I_REWARD].sum()) for ep in episodes]
    falls = [STATUS_NAMES[int(ep[-1, I_STATUS])] for ep in episodes if ep[-1, I_TERM] == 1.0]
    st = [_steady(ep, options.window_s) for ep in episodes]

    def mean(key: str) -> float:
        return _exact_mean(np.array([s[key] for s in st]))

    cfg = venv.configs[0]
    return Evaluation(
        participant=cfg.participant.name, n_episodes=int(n_episodes), mean_return=float(np.mean(returns)),
        std_return=float(np.std(returns)), returns=tuple(returns), episode_steps=tuple(len(ep) for ep in episodes),
        n_falls=len(falls), fall_reasons=tuple(falls), stride_m=mean("stride"), cadence_hz=mean("cadence"),
        speed_mps=mean("speed"), amplitude_mm=mean("amp") * 1e3, stride_sd_m=mean("stride_sd"),
        cadence_sd_hz=mean("cadence_sd"), n_window=int(min(s["n"] for s in st)),
        weights=(mean("wk"), mean("wth"), mean("wf")), e_ref_j=mean("eref"),
        target_stride_m=cfg.target_stride_m, target_cadence_hz=cfg.target_cadence_hz,
        v_ref_mps=cfg.participant.v_ref_mps,
    )
