"""Reference integrator: the stance by scipy ``solve_ivp`` (DOP853, tight tolerances) with
event location; everything else (flight, tactics, measurements) is the kernel's own code,
so the two integrators differ only in how the stance ODE is solved.

Slow (milliseconds per step): it exists to validate the fast kernel.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from . import kernel as K


def stance_rhs(k: float, c: float, l0: float, m: float, g: float, push: float, pperp: float = 0.0):
    """The stance equations of motion as ``solve_ivp`` takes them, ``rhs(t, (x, y, vx, vy))``, for
    one phase (push-off ``push`` along the leg, ``pperp`` perpendicular to it)."""
    def rhs(_t: float, s: np.ndarray) -> list[float]:
        x, y, vx, vy = s
        l = math.sqrt(x * x + y * y)
        ld = (x * vx + y * vy) / l
        f = (k * (l0 - l) - c * ld + push) / (l * m)
        if pperp == 0.0:
            return [vx, vy, f * x, f * y - g]
        q = pperp / (l * m)  # push-off perpendicular to the leg, forward (fourth tactic, push_angle)
        return [vx, vy, f * x + q * y, f * y - q * x - g]

    return rhs


def stance_reference(x0: float, y0: float, vx0: float, vy0: float, k: float, c: float, l0: float, m: float,
                     g: float, f_in: float, takeoff_rule: int, floor_y: float, max_st: float, res: np.ndarray,
                     rtol: float = 1e-11, dense: bool = False, push_angle: float = 0.0) -> tuple[int, list]:
    """Reference twin of :func:`slip_env.model.kernel.stance` (same ``res`` layout and
    ``push_angle``).

    Returns (status, list of solve_ivp solutions, one per phase; dense output if ``dense``).
    """
    atol = rtol * 1e-2
    s0 = np.array([x0, y0, vx0, vy0], dtype=float)
    sols = []
    ymin = y0
    t = 0.0
    t_mc = 0.0
    for phase in (0, 1):
        push = 0.0 if phase == 0 else (f_in * math.cos(push_angle) if push_angle != 0.0 else f_in)
        pperp = 0.0 if phase == 0 or push_angle == 0.0 else f_in * math.sin(push_angle)
        rhs = stance_rhs(k, c, l0, m, g, push, pperp)

        def ev_main(_t, s, phase=phase, push=push):
            x, y, vx, vy = s
            l = math.sqrt(x * x + y * y)
            ld = (x * vx + y * vy) / l
            if phase == 0:
                return ld
            if takeoff_rule == 0:
                return l - l0
            return max(l - l0, -(k * (l0 - l) - c * ld + push))

        ev_main.terminal = True
        ev_main.direction = 1

        def ev_floor(_t, s):
            return s[1] - floor_y

        ev_floor.terminal = True
        ev_floor.direction = -1

        def ev_vy(_t, s):
            return s[3]

        ev_vy.terminal = False
        ev_vy.direction = 1

        if phase == 0 and ev_main(0.0, s0) >= 0.0:
            continue  # already extending at touchdown: the push is on from the start
        sol = solve_ivp(rhs, (t, max_st + 1e-9), s0, method="DOP853", rtol=rtol, atol=atol,
                        events=(ev_main, ev_floor, ev_vy), dense_output=dense)
        sols.append(sol)
        if not np.all(np.isfinite(sol.y)):
            return K.ST_NONFINITE, sols
        ymin = min(ymin, float(sol.y[1].min()))
        if sol.y_events[2].size:
            ymin = min(ymin, float(sol.y_events[2][:, 1].min()))
        if sol.t_events[1].size:
            return K.ST_FLOOR, sols
        if not sol.t_events[0].size:
            return K.ST_NOLIFT, sols
        t = float(sol.t_events[0][0])
        s0 = sol.y_events[0][0].copy()
        if phase == 0:
            t_mc = t
    res[K.TO_DUR] = t
    res[K.TO_X:K.TO_VY + 1] = s0
    res[K.TO_T_MC] = t_mc
    res[K.TO_Y_MIN] = ymin
    if ymin < floor_y:
        return K.ST_FLOOR, sols
    return K.ST_OK, sols


def simulate_step_reference(state: np.ndarray, par: np.ndarray, rec: np.ndarray, rtol: float = 1e-11) -> int:
    """Reference twin of :func:`slip_env.model.kernel.simulate_step`."""
    td = np.empty(K.NTD)
    st = K.pre_stance(state, par, rec, td)
    if st != K.ST_OK:
        return int(st)
    res = np.empty(K.NTO)
    st, _ = stance_reference(td[K.TD_XREL], td[K.TD_Y], td[K.TD_VX], td[K.TD_VY], state[K.S_K], par[K.P_C],
                             K.rest_length(state, par), par[K.P_M], par[K.P_G], state[K.S_F], int(par[K.P_TAKEOFF]),
                             par[K.P_FLOOR], par[K.P_MAXST], res, rtol, push_angle=float(K.push_angle(state, par)))
    if st != K.ST_OK:
        state[K.S_STATUS] = st
        return int(st)
    return int(K.post_stance(state, par, rec, td, res))


def run_one_reference(par: np.ndarray, state: np.ndarray, recs: np.ndarray, rtol: float = 1e-11) -> tuple[int, int]:
    """Reference twin of :func:`slip_env.model.kernel.run_one`."""
    n = 0
    status = K.ST_OK
    while n < recs.shape[0] and state[K.S_T] < par[K.P_DUR]:
        K.update_controls(state, par)
        status = simulate_step_reference(state, par, recs[n], rtol)
        n += 1
        if status != K.ST_OK:
            break
    return status, n
