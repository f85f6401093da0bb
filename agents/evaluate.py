"""The one evaluation of a policy: deterministic SlipRun episodes -> return and steady gait.

Works for anything with SB3's ``predict(obs, state=None, episode_start=None,
deterministic=True) -> (actions, state)``: a :class:`agents.baseline.TacticsPolicy`, a trained
Stable-Baselines3 model or :class:`agents.ppo.NormalizedPolicy`. The episodes run side by side in
one :class:`slip_env.env.SlipRunVectorEnv` (row i seeded with ``seed + i``), which gives exactly
what single envs give.

The steady state is measured with the simulator's own rule (:func:`slip_env.measure.window_mask`:
the complete steps from the 2nd on whose apex time lies within the last ``ModelOptions.window_s``
seconds of the episode), so a constant policy's evaluation equals ``simulate()``'s summary.

Example::

    from agents.baseline import TacticsPolicy
    from agents.evaluate import evaluate_policy
    ev = evaluate_policy(TacticsPolicy.table4("P1"), participant="P1")
    ev.mean_return, ev.stride_m, ev.cadence_hz
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Sequence

import numpy as np

from slip_env.checks import check_int
from slip_env.env import SlipRunVectorEnv
from slip_env.env.core import INFO
from slip_env.measure import mean_sd, meets_target, time_to_target, window_mask
from slip_env.model.options import DEFAULT_OPTIONS, STATUS_NAMES, ModelOptions
from slip_env.model.participants import Participant, weight_labels

FALL_SCORE = -1e12
"""``window_reward`` of an episode that fell: below any finished run (plus its steps, so that
surviving longer ranks higher)."""


@dataclass(frozen=True)
class EpisodeStats:
    """One episode's steady window (SI units; amplitude in mm). Means are NaN for an empty window."""

    status: str
    steps: int
    total_reward: float
    window_reward: float
    n_window: int
    stride_m: float
    stride_sd_m: float
    cadence_hz: float
    cadence_sd_hz: float
    speed_mps: float
    amplitude_mm: float
    weights: tuple[float, ...]
    weights_range: tuple[tuple[float, float], ...]
    e_ref_j: float
    e_ref_range_j: tuple[float, float]
    time_to_target_s: float | None = None
    steps_to_target: int | None = None


@dataclass(frozen=True)
class Evaluation:
    """Result of :func:`evaluate_policy`; gait values are means over episodes of each
    episode's steady-window mean (SI units; amplitude in mm). Its repr shows the headline numbers."""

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
    weights: tuple[float, ...]
    e_ref_j: float
    target_stride_m: float
    target_cadence_hz: float
    v_ref_mps: float
    episodes: tuple[EpisodeStats, ...] = ()
    target_amplitude_mm: float | None = None

    @property
    def stride_error_m(self) -> float:
        return self.stride_m - self.target_stride_m

    @property
    def cadence_error_hz(self) -> float:
        return self.cadence_hz - self.target_cadence_hz

    @property
    def amplitude_error_mm(self) -> float:
        return math.nan if self.target_amplitude_mm is None else self.amplitude_mm - self.target_amplitude_mm

    @property
    def status(self) -> str:
        """``ok``, or the first fall's reason."""
        return self.fall_reasons[0] if self.fall_reasons else "ok"

    @property
    def meets_target(self) -> bool:
        """No fall and the accuracy target (:func:`slip_env.measure.meets_target`) in the window."""
        es, ec = self.stride_error_m, self.cadence_error_hz
        return bool(self.n_falls == 0 and math.isfinite(es) and math.isfinite(ec) and meets_target(es, ec))

    def __repr__(self) -> str:
        """The headline numbers (the episodes and per-episode tuples are in the fields)."""
        return (f"Evaluation(participant={self.participant!r}, n_episodes={self.n_episodes}, "
                f"mean_return={self.mean_return:.6g}, status={self.status!r}, n_falls={self.n_falls}, "
                f"stride_m={self.stride_m:.6g}, cadence_hz={self.cadence_hz:.6g}, "
                f"stride_error_m={self.stride_error_m:+.4g}, cadence_error_hz={self.cadence_error_hz:+.4g}, "
                f"weights={tuple(round(w, 4) for w in self.weights)}, e_ref_j={self.e_ref_j:.6g}, "
                f"meets_target={self.meets_target})")

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d.pop("episodes")
        d["stride_error_m"] = self.stride_error_m
        d["cadence_error_hz"] = self.cadence_error_hz
        return d

    def curve_row(self) -> dict[str, Any]:
        """The first episode as one row of an evaluation curve (``evaluations.json``): status,
        steps, return, n_window, window_reward (the score a training run keeps its best model
        by), the strategy in the window (weights and E_ref, means and [min, max]), the steady
        means and their errors, meets_target."""
        ep = self.episodes[0]
        return {
            "status": ep.status, "steps": ep.steps, "return": ep.total_reward, "n_window": ep.n_window,
            "window_reward": ep.window_reward, "weights": list(ep.weights),
            "weights_range": [list(r) for r in ep.weights_range], "e_ref_j": ep.e_ref_j,
            "e_ref_range_j": list(ep.e_ref_range_j), "stride_m": ep.stride_m, "cadence_hz": ep.cadence_hz,
            "speed_mps": ep.speed_mps, "amplitude_mm": ep.amplitude_mm,
            "stride_error_m": ep.stride_m - self.target_stride_m,
            "cadence_error_hz": ep.cadence_hz - self.target_cadence_hz,
            "amplitude_error_mm": (math.nan if self.target_amplitude_mm is None
                                   else ep.amplitude_mm - self.target_amplitude_mm),
            "time_to_target_s": ep.time_to_target_s, "steps_to_target": ep.steps_to_target,
            "meets_target": bool(ep.status == "ok" and math.isfinite(ep.stride_m - self.target_stride_m)
                                 and meets_target(ep.stride_m - self.target_stride_m,
                                                  ep.cadence_hz - self.target_cadence_hz)),
        }


def _run_episodes(model: Any, venv: SlipRunVectorEnv, seed: int, deterministic: bool,
                  action_filter: Any = None) -> list[np.ndarray]:
    """Step all rows until each has ended once; per row, its episode's info rows (steps, NI).
    ``action_filter(venv, obs, actions, done) -> actions``, if given, may change each step's
    actions before they run (:class:`agents.lookahead.LookaheadFilter`)."""
    obs, _ = venv.reset(seed=seed)
    n = venv.num_envs
    done = np.zeros(n, dtype=np.bool_)
    rows: list[list[np.ndarray]] = [[] for _ in range(n)]
    state, starts = None, np.ones(n, dtype=np.bool_)
    while not done.all():
        actions, state = model.predict(obs, state=state, episode_start=starts, deterministic=deterministic)
        if action_filter is not None:
            actions = action_filter(venv, obs, actions, done)
        obs, info, stepped, _ = venv.step_arrays(actions)
        starts = np.zeros(n, dtype=np.bool_)
        for i in np.flatnonzero(stepped & ~done):
            rows[i].append(info[i])
        ended = INFO.columns(info)
        done |= (ended["terminated"] == 1.0) | (ended["truncated"] == 1.0)
    return [np.array(r) for r in rows]


def _vector_env(env_id: str) -> type:
    from slip_env.env import SlipRunV1VectorEnv

    classes = {"SlipRun-v0": SlipRunVectorEnv, "SlipRun-v1": SlipRunV1VectorEnv}
    if env_id not in classes:
        raise ValueError(f"env_id must be one of {', '.join(classes)}; got {env_id!r}")
    return classes[env_id]


def _exact_mean(x: np.ndarray) -> float:
    """Mean that returns a constant column's value exactly (weights of a constant policy)."""
    if len(x) == 0:
        return float("nan")
    return float(x[0]) if np.all(x == x[0]) else float(x.mean())


def episode_stats(ep: np.ndarray, window_s: float, target_stride_m: float | None = None,
                  n_weights: int = 3) -> EpisodeStats:
    """The steady window of one episode's info rows (layout ``INFO``; the last row may be a fall),
    and, given the target stride, its time to target (:func:`slip_env.measure.time_to_target`;
    None after a fall). ``n_weights`` 4: the fourth tactic's w_p is the last weight."""
    c = INFO.columns(ep)
    n_ok = int((c["status"] == 0.0).sum())  # the steps before a fall (a fall ends the episode)
    win = np.zeros(len(ep), dtype=bool)
    win[:n_ok] = window_mask(c["apex_time_s"][:n_ok], window_s)
    w = {k: v[win] for k, v in c.items()}
    fell = bool(ep[-1, INFO.index("terminated")] == 1.0)
    status = STATUS_NAMES[int(ep[-1, INFO.index("status")])] if fell else "ok"
    n_win = int(win.sum())
    stride, stride_sd = mean_sd(w["stride_m"])
    cad, cad_sd = mean_sd(w["cadence_hz"])
    if n_win:
        src = w
    else:  # no window: the strategy of the last step simulated
        last = max(n_ok, 1) - 1
        src = {k: v[last:last + 1] for k, v in c.items()}
    controls = [src[k] for k in (*weight_labels(n_weights), "e_ref_j")]
    nw = n_weights
    reached = None
    if target_stride_m is not None and status == "ok":
        reached = time_to_target(c["apex_time_s"][:n_ok], c["stride_m"][:n_ok], target_stride_m)
    return EpisodeStats(
        status=status, steps=len(ep), total_reward=float(c["reward"].sum()),
        window_reward=float(w["reward"].mean()) if status == "ok" and n_win else FALL_SCORE + len(ep),
        n_window=n_win, stride_m=stride, stride_sd_m=stride_sd, cadence_hz=cad, cadence_sd_hz=cad_sd,
        speed_mps=mean_sd(w["speed_mps"])[0], amplitude_mm=mean_sd(w["amplitude_m"])[0] * 1e3,
        weights=tuple(_exact_mean(x) for x in controls[:nw]),  # type: ignore[arg-type]
        weights_range=tuple((float(x.min()), float(x.max())) for x in controls[:nw]),
        e_ref_j=_exact_mean(controls[nw]), e_ref_range_j=(float(controls[nw].min()), float(controls[nw].max())),
        time_to_target_s=None if reached is None else reached[0],
        steps_to_target=None if reached is None else reached[1],
    )


def policy_env_id(model: Any, env_id: str | None = None) -> str:
    """The env a policy is evaluated on: ``env_id`` if given, else the policy's own ``env_id``
    attribute (:class:`~agents.baseline.TacticsPolicy` and :class:`~agents.baseline.IntegralTuner`
    act on SlipRun-v0, the generalist on SlipRun-v1); a model that says nothing (a Stable-Baselines3
    model) needs ``env_id``: ValueError, rather than a guess that would score it with another
    env's rewards."""
    env_id = env_id if env_id is not None else getattr(model, "env_id", None)
    if env_id not in ("SlipRun-v0", "SlipRun-v1"):
        raise ValueError(f"env_id must be 'SlipRun-v0' or 'SlipRun-v1' (the env the policy acts on), got {env_id!r}"
                         + ("; this model does not say which: pass env_id=" if env_id is None else ""))
    return env_id


def evaluate_policy(model: Any, participant: str | Participant = "P1", *, n_episodes: int = 1, seed: int = 0,
                    init_noise: float = 0.0, deterministic: bool = True,
                    options: ModelOptions = DEFAULT_OPTIONS, env_id: str | None = None, **env_kwargs: Any) -> Evaluation:
    """Run ``n_episodes`` deterministic episodes of ``env_id`` (SlipRun-v0 or -v1) with ``model.predict``.

    Not Stable-Baselines3's ``evaluate_policy`` (which takes an env and returns the mean and SD of
    the return): this one takes a runner and returns an :class:`Evaluation` with the steady gait.

    Args:
        model: a TacticsPolicy, an SB3 model or anything with SB3's ``predict``.
        participant: the runner (name, TOML path or Participant).
        n_episodes: episodes, run in parallel rows (>= 1); they differ only with init_noise > 0.
        seed: row i is seeded with seed + i.
        init_noise: initial-state perturbation in [0, 1] (see SlipRunEnv).
        deterministic: passed to ``predict``.
        options: simulator options; its ``window_s`` is the steady window.
        env_id: ``"SlipRun-v0"`` or ``"SlipRun-v1"`` (its vector env runs the episodes); none: the
            model's own ``env_id`` (:func:`policy_env_id`); a model without one needs it.
        **env_kwargs: further arguments of that env (decision, energy_action, duration_s, targets,
            reward weights, ...).

    Returns an :class:`Evaluation`: mean/std return, falls, steady stride/cadence/speed/amplitude
    and the weights and E_ref the policy used in the window (means), and each episode's
    :class:`EpisodeStats`.
    """
    n_episodes = check_int("n_episodes", n_episodes, 1)
    env_id = policy_env_id(model, env_id)
    venv = _vector_env(env_id)(n_episodes, participant=participant, init_noise=init_noise, options=options,
                               **env_kwargs)
    cfg = venv.configs[0]
    episodes = [episode_stats(ep, options.window_s, cfg.target_stride_m, cfg.options.n_tactics)
                for ep in _run_episodes(model, venv, seed, deterministic)]
    return _evaluation(cfg, episodes)


def evaluate_runners(model: Any, participants: Sequence[str | Participant], *, seed: int = 0,
                     init_noise: float = 0.0, deterministic: bool = True, options: ModelOptions = DEFAULT_OPTIONS,
                     env_id: str = "SlipRun-v1", action_filter: Any = None, **env_kwargs: Any) -> list[Evaluation]:
    """One deterministic episode of ``env_id`` for each runner of ``participants`` (one row each of
    one vector env; row i seeded with seed + i, so its initial state is the one
    ``evaluate_policy(model, participants[i], seed=seed + i, init_noise=init_noise)`` starts
    from), with ``model.predict`` over all rows at once; one :class:`Evaluation` per runner, in order.
    ``action_filter``: see :func:`_run_episodes` (none by default: the policy's actions as they are)."""
    if len(participants) == 0:
        raise ValueError("participants must name at least one runner")
    venv = _vector_env(env_id)(len(participants), participant=list(participants), init_noise=init_noise,
                               options=options, **env_kwargs)
    eps = _run_episodes(model, venv, seed, deterministic, action_filter)
    return [_evaluation(cfg, [episode_stats(ep, options.window_s, cfg.target_stride_m, cfg.options.n_tactics)])
            for cfg, ep in zip(venv.configs, eps)]


def _evaluation(cfg: Any, episodes: list[EpisodeStats]) -> Evaluation:
    """The :class:`Evaluation` of one runner's episodes (``cfg``: its env config)."""
    n_episodes = len(episodes)
    returns = [e.total_reward for e in episodes]
    falls = [e.status for e in episodes if e.status != "ok"]

    def mean(key: str) -> float:
        return _exact_mean(np.array([getattr(e, key) for e in episodes]))

    p = cfg.participant
    return Evaluation(
        participant=p.name, n_episodes=n_episodes, mean_return=float(np.mean(returns)),
        std_return=float(np.std(returns)), returns=tuple(returns), episode_steps=tuple(e.steps for e in episodes),
        n_falls=len(falls), fall_reasons=tuple(falls), stride_m=mean("stride_m"), cadence_hz=mean("cadence_hz"),
        speed_mps=mean("speed_mps"), amplitude_mm=mean("amplitude_mm"), stride_sd_m=mean("stride_sd_m"),
        cadence_sd_hz=mean("cadence_sd_hz"), n_window=int(min(e.n_window for e in episodes)),
        weights=tuple(_exact_mean(np.array([e.weights[j] for e in episodes]))  # type: ignore
                      for j in range(len(episodes[0].weights))),
        e_ref_j=mean("e_ref_j"), target_stride_m=cfg.target_stride_m, target_cadence_hz=cfg.target_cadence_hz,
        v_ref_mps=p.v_ref_mps, episodes=tuple(episodes),
        target_amplitude_mm=None if p.experiment is None else p.experiment.amplitude_mm,
    )


__all__ = ["Evaluation", "EpisodeStats", "evaluate_policy", "evaluate_runners", "episode_stats", "FALL_SCORE"]
