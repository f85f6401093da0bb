"""Dense time series of one simulated run: COG position/velocity, ground reaction force, COP.

The per-step simulation only keeps events (touchdown, take-off, apex). This module re-runs a
run with the reference integrator (``scipy.integrate.solve_ivp``, DOP853, with dense output) and
samples it on a uniform time grid, for plots (Fig. 3's COG-height panel) and for synthetic
force-plate / motion-capture trials (:mod:`slip_env.synthetic`).

The step sequence is exactly :func:`slip_env.model.reference.run_one_reference`'s: for each step,
``kernel.update_controls``, ``kernel.pre_stance`` (flight to touchdown), the stance by
:func:`slip_env.model.reference.stance_reference` (``dense=True``) and ``kernel.post_stance``; so the
step records equal ``simulate(..., integrator="reference")``'s bit for bit.

Frame: the simulator's ground frame (x forward along the ground, y up, ground at y = 0, the
run starts at x = 0, t = 0). Between samples:

* flight: ballistic closed form from the apex (before touchdown) or the take-off state (after);
* stance (Eq. 4, Kitagawa et al. 2025): the solver's dense interpolant, foot fixed at x_foot;
  ground reaction force on the mass ``F u`` with ``F = k (L0 - l) - c l' + f_push`` (N),
  ``u = (p - foot) / l``; f_push = f_in from maximum compression to take-off, else 0;
* COP = the foot's x during stance; in flight it stays at the last foot position (before the
  first touchdown: the first foot position) and the GRF is 0.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from .model import kernel as K
from .model.options import DEFAULT_OPTIONS, ModelOptions
from .checks import check_range
from .model.participants import Participant, check_weights, get_participant
from .model.reference import stance_reference
from .simulate import DEFAULT_DURATION_S, RunResult, Summary, make_params, make_state

RATE_RANGE_HZ = (1.0, 1e5)
"""Allowed sampling rates (Hz) of :func:`sample_trajectory`."""

TRAJECTORY_FIELDS = ("time_s", "cog_x_m", "cog_y_m", "cog_vx_mps", "cog_vy_mps", "grf_x_n", "grf_y_n",
                     "cop_x_m", "in_stance")
"""Array keys of :func:`sample_trajectory`'s result (``in_stance`` is bool, the others float64)."""


def _flight(t: np.ndarray, t0: float, x0: float, y0: float, vx0: float, vy0: float, g: float,
            out: dict[str, np.ndarray], idx: slice) -> None:
    tau = t - t0
    out["cog_x_m"][idx] = x0 + vx0 * tau
    out["cog_y_m"][idx] = y0 + vy0 * tau - 0.5 * g * tau * tau
    out["cog_vx_mps"][idx] = vx0
    out["cog_vy_mps"][idx] = vy0 - g * tau


@dataclass(frozen=True)
class DenseStep:
    """One complete step of a dense run: the apex it started from (t, x, y, vx, vy), its
    touchdown (layout ``TD_*``) and take-off (``TO_*``), the stance's dense solutions (one per
    phase), the controls it ran with and the time of the next apex."""

    apex: tuple[float, float, float, float, float]
    td: np.ndarray
    res: np.ndarray
    sols: list
    k_n_per_m: float
    f_in_n: float
    t_next_apex_s: float


def dense_run(p: Participant, weights: Sequence[float], e_ref_j: float | None, duration_s: float,
              options: ModelOptions) -> tuple[RunResult, list[DenseStep]]:
    """Stage 1: the run of :func:`slip_env.model.reference.run_one_reference` step by step, keeping
    each stance's dense solutions."""
    par = make_params(p, weights, e_ref_j, options, duration_s)
    state = make_state(p, par)
    recs = np.zeros((K.max_steps_for(duration_s), K.NR))
    steps: list[DenseStep] = []
    n = 0
    status = K.ST_OK
    t_wall = time.perf_counter()
    while n < recs.shape[0] and state[K.S_T] < par[K.P_DUR]:
        K.update_controls(state, par)
        apex = (float(state[K.S_T]), float(state[K.S_X]), float(state[K.S_Y]), float(state[K.S_VX]),
                float(state[K.S_VY]))
        td = np.empty(K.NTD)
        status = int(K.pre_stance(state, par, recs[n], td))
        n += 1
        if status != K.ST_OK:
            break
        res = np.empty(K.NTO)
        k_now = float(state[K.S_K])
        f_now = float(state[K.S_F])
        status, sols = stance_reference(td[K.TD_XREL], td[K.TD_Y], td[K.TD_VX], td[K.TD_VY], k_now,
                                        float(par[K.P_C]), float(K.rest_length(state, par)), float(par[K.P_M]),
                                        float(par[K.P_G]), f_now, int(par[K.P_TAKEOFF]), float(par[K.P_FLOOR]),
                                        float(par[K.P_MAXST]), res, options.rtol, dense=True,
                                        push_angle=float(K.push_angle(state, par)))
        status = int(status)
        if status != K.ST_OK:
            state[K.S_STATUS] = status
            break
        status = int(K.post_stance(state, par, recs[n - 1], td, res))
        if status != K.ST_OK:
            break
        steps.append(DenseStep(apex, td.copy(), res.copy(), sols, k_now, f_now, float(state[K.S_T])))
    wall = time.perf_counter() - t_wall
    u = np.zeros(K.NU)
    K.summarize(recs, n, status, par, state, u)
    run = RunResult(p, tuple(weights), float(par[K.P_EREF]), float(duration_s), options, "reference",
                    recs[:n].copy(), Summary.from_array(u), wall, par)
    return run, steps


def _stance_samples(step: DenseStep, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The stance state (4, n) at times ``tau`` after touchdown and the push-off force there."""
    xs = np.empty((4, tau.size))
    push = np.empty(tau.size)
    t_mc = float(step.res[K.TO_T_MC])
    if len(step.sols) == 2:
        before = tau < t_mc
        if before.any():
            xs[:, before] = step.sols[0].sol(tau[before])
        if (~before).any():
            xs[:, ~before] = step.sols[1].sol(tau[~before])
        push[:] = np.where(before, 0.0, step.f_in_n)
    else:  # extending at touchdown: the push is on from the start
        if tau.size:
            xs[:] = step.sols[0].sol(tau)
        push[:] = step.f_in_n
    return xs, push


def sample_steps(steps: list[DenseStep], par: np.ndarray, rate_hz: float) -> dict[str, np.ndarray]:
    """Stage 2: the dense run sampled at ``rate_hz`` (the arrays of :data:`TRAJECTORY_FIELDS`)."""
    g, l0, c = float(par[K.P_G]), float(par[K.P_L0]), float(par[K.P_C])
    t_end = steps[-1].t_next_apex_s if steps else 0.0
    n_samp = int(math.floor(t_end * rate_hz + 1e-9)) + 1
    t = np.arange(n_samp) / rate_hz
    out: dict[str, Any] = {name: np.zeros(n_samp) for name in TRAJECTORY_FIELDS}
    out["time_s"] = t
    out["in_stance"] = np.zeros(n_samp, dtype=bool)
    cop = out["cop_x_m"]
    last_foot = float(steps[0].td[K.TD_FOOT]) if steps else 0.0
    cop[:] = last_foot
    for i, step in enumerate(steps):
        td, res = step.td, step.res
        t_td = float(td[K.TD_T])
        t_lo = t_td + float(res[K.TO_DUR])
        foot = float(td[K.TD_FOOT])
        last = i == len(steps) - 1
        i_a = int(np.searchsorted(t, step.apex[0], side="left"))
        i_td = int(np.searchsorted(t, t_td, side="left"))
        i_lo = int(np.searchsorted(t, t_lo, side="right"))
        i_n = n_samp if last else int(np.searchsorted(t, step.t_next_apex_s, side="left"))
        # flight from the apex down to touchdown
        sl = slice(i_a, i_td)
        _flight(t[sl], *step.apex, g, out, sl)
        cop[sl] = last_foot
        # stance: dense interpolants, one per phase (no push, then push from maximum compression)
        sl = slice(i_td, i_lo)
        xs, push = _stance_samples(step, t[sl] - t_td)
        xr, y, vx, vy = xs
        ll = np.sqrt(xr * xr + y * y)
        ld = (xr * vx + y * vy) / ll
        f_leg = step.k_n_per_m * (l0 - ll) - c * ld + push
        out["cog_x_m"][sl] = foot + xr
        out["cog_y_m"][sl] = y
        out["cog_vx_mps"][sl] = vx
        out["cog_vy_mps"][sl] = vy
        out["grf_x_n"][sl] = f_leg * xr / ll
        out["grf_y_n"][sl] = f_leg * y / ll
        cop[sl] = foot
        out["in_stance"][sl] = True
        last_foot = foot
        # flight from take-off up to the next apex
        sl = slice(i_lo, i_n)
        _flight(t[sl], t_lo, foot + float(res[K.TO_X]), float(res[K.TO_Y]), float(res[K.TO_VX]), float(res[K.TO_VY]),
                g, out, sl)
        cop[sl] = foot
    return out


def sample_trajectory(participant: str | Participant = "P1", weights: Sequence[float] | None = None,
                      e_ref_j: float | None = None, *, duration_s: float = DEFAULT_DURATION_S,
                      options: ModelOptions = DEFAULT_OPTIONS, rate_hz: float = 1000.0,
                      **overrides: Any) -> dict[str, Any]:
    """Simulate one run (reference integrator) and sample it densely.

    Args:
        participant, weights, e_ref_j, duration_s, options, **overrides: as
            :func:`slip_env.simulate.simulate` (weights in [0, 2], ``None`` = Table 4; E_ref in J;
            duration in s, (0, 3600]).
        rate_hz: sampling rate (Hz), [1, 1e5]. Samples are ``t_i = i / rate_hz`` from 0 to the
            last complete step's apex (the run ends at the first apex at or after ``duration_s``,
            or at a fall: then the failing step is not sampled).

    Returns:
        dict with the arrays of :data:`TRAJECTORY_FIELDS` (all the same length; SI units: s, m,
        m/s, N) and ``"run"``: the :class:`~slip_env.simulate.RunResult` (records, summary).
    """
    rate = check_range("rate_hz", rate_hz, *RATE_RANGE_HZ)
    p = get_participant(participant, **overrides)
    nt = options.n_tactics
    w = p.table4_weights + (1.0,) * (nt - 3) if weights is None else check_weights(weights, labels=options.weight_labels)
    run, steps = dense_run(p, w, e_ref_j, duration_s, options)
    out: dict[str, Any] = sample_steps(steps, run.params, rate)
    out["run"] = run
    return out


def leg_geometry(traj: dict[str, Any]) -> dict[str, np.ndarray]:
    """Leg length l = |COG - COP| (m) and its rate l' (m/s) of a sampled trajectory (any frame
    where the foot is still during stance; NaN in flight)."""
    dx = traj["cog_x_m"] - traj["cop_x_m"]
    y = traj["cog_y_m"]
    ll = np.hypot(dx, y)
    ld = (dx * traj["cog_vx_mps"] + y * traj["cog_vy_mps"]) / ll
    st = traj["in_stance"]
    return {"l_m": np.where(st, ll, np.nan), "l_dot_mps": np.where(st, ld, np.nan)}


__all__ = ["sample_trajectory", "leg_geometry", "TRAJECTORY_FIELDS", "RATE_RANGE_HZ"]
