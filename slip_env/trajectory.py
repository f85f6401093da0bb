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
from typing import Any, Sequence

import numpy as np

from .model import kernel as K
from .model.options import DEFAULT_OPTIONS, ModelOptions
from .checks import check_range
from .model.participants import Participant, check_weights, get_participant
from .model.reference import stance_reference
from .simulate import RunResult, Summary, make_params, make_state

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


def sample_trajectory(participant: str | Participant = "P1", weights: Sequence[float] | None = None,
                      e_ref_j: float | None = None, duration_s: float = 60.0,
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
    w = p.table4_weights if weights is None else check_weights(weights)
    par = make_params(p, w, e_ref_j, options, duration_s)
    state = make_state(p, par)
    recs = np.zeros((K.max_steps_for(duration_s), K.NR))
    g = float(par[K.P_G])
    l0 = float(par[K.P_L0])
    c = float(par[K.P_C])
    rtol = options.rtol
    steps: list[tuple] = []  # (apex (t, x, y, vx, vy), td buffer, res, sols, k, f_in, apex_next)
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
        res = np.empty(7)
        k_now = float(state[K.S_K])
        f_now = float(state[K.S_F])
        status, sols = stance_reference(td[K.TD_XREL], td[K.TD_Y], td[K.TD_VX], td[K.TD_VY], k_now, c, l0,
                                        float(par[K.P_M]), g, f_now, int(par[K.P_TAKEOFF]),
                                        float(par[K.P_FLOOR]), float(par[K.P_MAXST]), res, rtol, dense=True)
        status = int(status)
        if status != K.ST_OK:
            state[K.S_STATUS] = status
            break
        status = int(K.post_stance(state, par, recs[n - 1], td, res))
        if status != K.ST_OK:
            break
        steps.append((apex, td.copy(), res.copy(), sols, k_now, f_now, float(state[K.S_T])))
    wall = time.perf_counter() - t_wall
    u = np.zeros(K.NU)
    K.summarize(recs, n, status, par, state, u)
    run = RunResult(p, tuple(w), float(par[K.P_EREF]), float(duration_s), options, "reference",
                    recs[:n].copy(), Summary.from_array(u), wall, par)

    t_end = steps[-1][6] if steps else 0.0
    n_samp = int(math.floor(t_end * rate + 1e-9)) + 1
    t = np.arange(n_samp) / rate
    out: dict[str, Any] = {name: np.zeros(n_samp) for name in TRAJECTORY_FIELDS}
    out["time_s"] = t
    out["in_stance"] = np.zeros(n_samp, dtype=bool)
    cop = out["cop_x_m"]
    last_foot = float(steps[0][1][K.TD_FOOT]) if steps else 0.0
    cop[:] = last_foot
    for i, (apex, td, res, sols, k_now, f_now, t_next) in enumerate(steps):
        t_td = float(td[K.TD_T])
        t_lo = t_td + float(res[0])
        foot = float(td[K.TD_FOOT])
        last = i == len(steps) - 1
        i_a = int(np.searchsorted(t, apex[0], side="left"))
        i_td = int(np.searchsorted(t, t_td, side="left"))
        i_lo = int(np.searchsorted(t, t_lo, side="right"))
        i_n = n_samp if last else int(np.searchsorted(t, t_next, side="left"))
        # flight from the apex down to touchdown
        sl = slice(i_a, i_td)
        _flight(t[sl], *apex, g, out, sl)
        cop[sl] = last_foot
        # stance: dense interpolants, one per phase (no push, then push from maximum compression)
        sl = slice(i_td, i_lo)
        tau = t[sl] - t_td
        xs = np.empty((4, tau.size))
        push = np.empty(tau.size)
        t_mc = float(res[5])
        if len(sols) == 2:
            before = tau < t_mc
            if before.any():
                xs[:, before] = sols[0].sol(tau[before])
            if (~before).any():
                xs[:, ~before] = sols[1].sol(tau[~before])
            push[:] = np.where(before, 0.0, f_now)
        else:  # extending at touchdown: the push is on from the start
            if tau.size:
                xs[:] = sols[0].sol(tau)
            push[:] = f_now
        xr, y, vx, vy = xs
        ll = np.sqrt(xr * xr + y * y)
        ld = (xr * vx + y * vy) / ll
        f_leg = k_now * (l0 - ll) - c * ld + push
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
        _flight(t[sl], t_lo, foot + float(res[1]), float(res[2]), float(res[3]), float(res[4]), g, out, sl)
        cop[sl] = foot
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
