"""One running step of the compiled kernel (:mod:`slip_env.model.kernel`): the tactics applied at
the apex (``update_controls``), the flight to touchdown (``pre_stance``), the stance with the
run's scheme (:mod:`slip_env.model.integrator`, :mod:`slip_env.model.integrator_dense`) and the
measurements from take-off to the next apex (``post_stance``). Physics only; the kernel re-exports
every name (``kernel.update_controls``, ...).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import dop853, dop853_steps, dynamics, indices, integrator, integrator_dense, layout, options, tactics
from .jit import refresh_stale_cache, source_stamp
# the index constants this module uses (slip_env.model.layout)
from .indices import (P_M, P_C, P_L0, P_G, P_VREF, P_EREF, P_FLOOR, P_MAXST, P_DT, P_SPEED, P_EVINIT,
                      P_TAKEOFF, P_AMP, P_DUR, P_PMODE, P_AREF, P_SCHEME, P_NTAC, P_TACTICS, TC_SIG, TC_ACT,
                      TC_GAIN, TC_SCALE, TC_FROM, NTC, S_T, S_X, S_Y, S_VX, S_VY, S_K, S_TH, S_F, S_EVL,
                      S_EVP, S_EL, S_N, S_TDT, S_TDX, S_STATUS, S_P, S_AL, R_TD_T, R_TD_X, R_LO_T, R_APEX_T,
                      R_APEX_X, R_APEX_Y, R_APEX_VX, R_MIN_Y, R_SPEED, R_E, R_K, R_TH, R_F, R_STRIDE,
                      R_PERIOD, R_AMP, R_TD_Y, R_MC_T, R_START_Y, TD_XREL, TD_Y, TD_VX, TD_VY, TD_FOOT, TD_T,
                      TD_X, TO_DUR, TO_X, TO_Y, TO_VX, TO_VY, TO_T_MC, TO_Y_MIN, ST_OK, ST_APEX_LOW, ST_BACK,
                      ST_NONFINITE, ST_ZERO_TIME, ST_STEP_LIMIT, ST_TOO_STIFF, NR, NTD, NTO)
# the stance
from .integrator import (WORK_ROWS, STIFF_STEP, MAX_LEG_RATE_RAD_S, DENSE_STEP_FACTOR, MAX_CADENCE_HZ,
                         STEP_ALLOWANCE, stance)
from .integrator_dense import stance_dense


PM_OFF, PM_LANDING_ANGLE, PM_REST_LENGTH, PM_PUSH_ANGLE = 0.0, 1.0, 2.0, 3.0
"""Codes of ``ModelOptions.potential_tactic`` (``par[P_PMODE]``): what T_p's control p offsets."""


@njit(cache=True)
def init_state(par, k0, theta0_rad, f_in0, x0, y0, vx0, state):
    """Fill ``state`` for a run starting at a flight apex (vy = 0)."""
    state[:] = 0.0
    state[S_X] = x0
    state[S_Y] = y0
    state[S_VX] = vx0
    state[S_K] = k0
    state[S_TH] = theta0_rad
    state[S_F] = f_in0
    if par[P_EVINIT] == 2.0:  # "initial": e_v(-1) = v_ref - vx0
        state[S_EVP] = par[P_VREF] - vx0


SIG_SPEED, SIG_SPEED_CHANGE, SIG_ENERGY, SIG_POTENTIAL = 0.0, 1.0, 2.0, 3.0
"""Codes of ``tactics.SIGNALS`` (a tactic row's ``TC_SIG``)."""
ACT_STIFFNESS, ACT_LANDING_ANGLE, ACT_PUSH_OFF, ACT_POTENTIAL = 0.0, 1.0, 2.0, 3.0
"""Codes of ``tactics.ACTUATORS`` (a tactic row's ``TC_ACT``)."""
assert tactics.SIGNALS == ("speed_error", "speed_error_change", "energy_error", "potential_error")
assert tactics.ACTUATORS == ("stiffness", "landing_angle", "push_off_force", "potential_control")


@njit(cache=True)
def update_controls(state, par):
    """Apply the run's tactics once (``u += K e`` per row of ``par``'s tactic table, in order;
    :mod:`slip_env.model.tactics`: the paper's Eq. 5-10 with K_j = w_j K_j_base, and the fourth,
    potential-energy tactic T_p), using the measurements of the last simulated step. No-op
    before the first step; a row acts from its ``first_update`` on."""
    n = state[S_N]
    if n < 1.0:
        return
    ev = state[S_EVL]
    evp = state[S_EVP]
    if n == 1.0 and par[P_EVINIT] == 1.0:  # "first": e_v(-1) = e_v(0)
        evp = ev
    for j in range(int(par[P_NTAC])):
        row = P_TACTICS + j * NTC
        if n < par[row + TC_FROM]:  # T_p waits a step: the first step's amplitude is measured from
            continue  # the initial apex (Table 2's y0), and would make its first correction an artifact
        sig = par[row + TC_SIG]
        if sig == SIG_SPEED:
            e = ev
        elif sig == SIG_SPEED_CHANGE:
            e = ev - evp
        elif sig == SIG_ENERGY:
            e = par[P_EREF] - state[S_EL]
        else:  # e_P(i) = m g (A_ref - A(i)) (J)
            e = par[P_M] * par[P_G] * (par[P_AREF] - state[S_AL])
        d = par[row + TC_GAIN] * e * par[row + TC_SCALE]
        act = par[row + TC_ACT]
        if act == ACT_STIFFNESS:
            state[S_K] += d
        elif act == ACT_LANDING_ANGLE:
            state[S_TH] += d
        elif act == ACT_PUSH_OFF:
            state[S_F] += d
        else:
            state[S_P] += d
    state[S_EVP] = ev


@njit(cache=True)
def max_run_steps(duration_s):
    """Running steps a run of ``duration_s`` may take: MAX_CADENCE_HZ * duration + STEP_ALLOWANCE;
    the step after them ends the run as ``step_limit`` (a runner whose steps take almost no time)."""
    return int(duration_s * MAX_CADENCE_HZ) + STEP_ALLOWANCE


@njit(cache=True, inline="always")
def leg_rate(par, k):
    """The leg's rate sqrt(|k|/m) + c/m (rad/s) with stiffness k (see STIFF_STEP)."""
    m = par[P_M]
    return math.sqrt(abs(k) / m) + par[P_C] / m


@njit(cache=True, inline="always")
def landing_angle(state, par):
    """The landing angle of the next step (rad): theta, plus T_p's control p when T_p drives the
    landing angle."""
    if par[P_PMODE] == PM_LANDING_ANGLE:
        return state[S_TH] + state[S_P]
    return state[S_TH]


@njit(cache=True, inline="always")
def rest_length(state, par):
    """The leg's rest length for the next step (m): L0, plus T_p's control p when T_p drives the
    rest length."""
    if par[P_PMODE] == PM_REST_LENGTH:
        return par[P_L0] + state[S_P]
    return par[P_L0]


@njit(cache=True, inline="always")
def push_angle(state, par):
    """The push-off's forward angle from the leg's axis for the next step (rad): T_p's control p
    when T_p drives the push-off's direction, else 0 (the paper's push along the leg)."""
    if par[P_PMODE] == PM_PUSH_ANGLE:
        return state[S_P]
    return 0.0


@njit(cache=True)
def pre_stance(state, par, rec, td):
    """Flight from the current apex to touchdown. Fills ``td`` (see TD_*) and the step's
    control entries of ``rec``. Returns a status (ST_OK to go on with the stance): besides the
    falls, ``step_limit`` once the run has taken :func:`max_run_steps` steps and ``too_stiff``
    if the leg's rate exceeds MAX_LEG_RATE_RAD_S (checked last, so that every other status is
    decided before it)."""
    k = state[S_K]
    th = landing_angle(state, par)
    f_in = state[S_F]
    vy = state[S_VY]
    g = par[P_G]
    l0 = rest_length(state, par)
    rec[:] = 0.0
    rec[R_K] = k
    rec[R_TH] = th
    rec[R_F] = f_in
    rec[R_START_Y] = state[S_Y]
    if state[S_N] >= max_run_steps(par[P_DUR]):
        state[S_STATUS] = ST_STEP_LIMIT
        return ST_STEP_LIMIT
    if not (math.isfinite(k) and math.isfinite(th) and math.isfinite(f_in)):
        state[S_STATUS] = ST_NONFINITE
        return ST_NONFINITE
    y_td = l0 * math.cos(th)
    rec[R_TD_Y] = y_td
    disc = vy * vy + 2.0 * g * (state[S_Y] - y_td)
    if state[S_Y] < y_td or disc < 0.0 or y_td <= 0.0:
        state[S_STATUS] = ST_APEX_LOW
        return ST_APEX_LOW
    tf = (vy + math.sqrt(disc)) / g
    td[TD_T] = state[S_T] + tf
    td[TD_X] = state[S_X] + state[S_VX] * tf
    td[TD_FOOT] = td[TD_X] + l0 * math.sin(th)
    td[TD_XREL] = td[TD_X] - td[TD_FOOT]
    td[TD_Y] = y_td
    td[TD_VX] = state[S_VX]
    td[TD_VY] = vy - g * tf
    rec[R_TD_T] = td[TD_T]
    rec[R_TD_X] = td[TD_X]
    if not (leg_rate(par, k) <= MAX_LEG_RATE_RAD_S):
        state[S_STATUS] = ST_TOO_STIFF
        return ST_TOO_STIFF
    return ST_OK


@njit(cache=True)
def post_stance(state, par, rec, td, res):
    """From the take-off state ``res`` (see :func:`stance`) to the next apex: measurements
    (speed v_ave, energy E, stride, period, amplitude), the record, and the new state. Returns a
    status: ``backwards``, ``zero_time_step`` (the step, or the time since the last touchdown,
    took no time), ``nonfinite`` or ST_OK."""
    m = par[P_M]
    g = par[P_G]
    t0 = state[S_T]
    x0 = state[S_X]
    y0 = state[S_Y]
    n = state[S_N]
    t_td = td[TD_T]
    x_td = td[TD_X]
    t_lo = t_td + res[TO_DUR]
    x_lo = td[TD_FOOT] + res[TO_X]
    y_lo = res[TO_Y]
    vx_lo = res[TO_VX]
    vy_lo = res[TO_VY]
    if vx_lo <= 0.0:
        state[S_STATUS] = ST_BACK
        return ST_BACK
    if vy_lo > 0.0:
        ta = vy_lo / g
        y_ap = y_lo + vy_lo * vy_lo / (2.0 * g)
        vy_ap = 0.0
    else:  # leaves the ground descending: the highest point of this flight is the take-off
        ta = 0.0
        y_ap = y_lo
        vy_ap = vy_lo
    t_ap = t_lo + ta
    x_ap = x_lo + vx_lo * ta
    energy = 0.5 * m * (vx_lo * vx_lo + vy_lo * vy_lo) + m * g * y_lo
    # a step that takes no time (touchdown at the apex, take-off at once, no flight up) has no
    # speed, and a period of 0 no cadence: both denominators are checked before they are used
    if t_ap - t0 <= 0.0 or (n >= 1.0 and t_td - state[S_TDT] <= 0.0):
        state[S_STATUS] = ST_ZERO_TIME
        return ST_ZERO_TIME
    if par[P_SPEED] == 0.0 or n < 1.0:  # apex to apex (touchdown mode: first step likewise)
        speed = (x_ap - x0) / (t_ap - t0)
    else:  # touchdown to touchdown
        speed = (x_td - state[S_TDX]) / (t_td - state[S_TDT])
    if speed <= 0.0:
        state[S_STATUS] = ST_BACK
        return ST_BACK
    ymin = res[TO_Y_MIN]
    top = y0 if y0 > y_ap else y_ap
    amp_mode = par[P_AMP]
    if amp_mode == 0.0:
        amp = 0.5 * (top - ymin)
    elif amp_mode == 1.0:
        amp = top - ymin
    else:
        amp = y_ap - rec[R_TD_Y]
    rec[R_LO_T] = t_lo
    rec[R_APEX_T] = t_ap
    rec[R_APEX_X] = x_ap
    rec[R_APEX_Y] = y_ap
    rec[R_APEX_VX] = vx_lo
    rec[R_MIN_Y] = ymin
    rec[R_SPEED] = speed
    rec[R_E] = energy
    rec[R_AMP] = amp
    rec[R_MC_T] = t_td + res[TO_T_MC]
    if n >= 1.0:
        rec[R_STRIDE] = x_td - state[S_TDX]
        rec[R_PERIOD] = t_td - state[S_TDT]
    for i in range(NR):
        if not math.isfinite(rec[i]):
            state[S_STATUS] = ST_NONFINITE
            return ST_NONFINITE
    state[S_T] = t_ap
    state[S_X] = x_ap
    state[S_Y] = y_ap
    state[S_VX] = vx_lo
    state[S_VY] = vy_ap
    state[S_EVL] = par[P_VREF] - speed
    state[S_EL] = energy
    state[S_N] = n + 1.0
    state[S_TDT] = t_td
    state[S_TDX] = x_td
    if par[P_PMODE] != PM_OFF:  # the fourth tactic's measurement (the state is unchanged without it)
        state[S_AL] = amp
    return ST_OK


@njit(cache=True)
def stance_dt(par, k):
    """Step of the fast integrator for a stance with stiffness k (see STIFF_STEP); at least
    MIN_STEP_S, since :func:`pre_stance` ends a run whose leg rate exceeds MAX_LEG_RATE_RAD_S."""
    rate = leg_rate(par, k)
    h = STIFF_STEP / rate if rate > 0.0 else par[P_DT]
    return h if h < par[P_DT] else par[P_DT]


@njit(cache=True)
def simulate_step(state, par, rec):
    """Simulate one running step from the current apex to the next with the current controls
    (k, theta, f_in); write its record into ``rec`` and advance ``state``. Returns a status."""
    return simulate_step_with(state, par, rec, np.empty((WORK_ROWS, 4)), np.empty(NTD + NTO))


@njit(cache=True, inline="always")
def stance_inputs(state, par, td):
    """The arguments of the exact scheme's stance for the step whose touchdown is ``td``:
    (x, y, vx, vy, k, c, l0, m, g, f_in, dt, takeoff_rule, floor_y, max_st, push_angle)."""
    return (td[TD_XREL], td[TD_Y], td[TD_VX], td[TD_VY], state[S_K], par[P_C], rest_length(state, par), par[P_M],
            par[P_G], state[S_F], stance_dt(par, state[S_K]), int(par[P_TAKEOFF]), par[P_FLOOR], par[P_MAXST],
            push_angle(state, par))


@njit(cache=True)
def step_stance(state, par, td, res, work):
    """The stance of the step whose touchdown is ``td``, with the run's scheme, into ``res``;
    returns its status (the state's status is set if it ends the run)."""
    if par[P_SCHEME] == 1.0:
        st = stance_dense(td[TD_XREL], td[TD_Y], td[TD_VX], td[TD_VY], state[S_K], par[P_C], rest_length(state, par), par[P_M],
                          par[P_G], state[S_F], DENSE_STEP_FACTOR * stance_dt(par, state[S_K]), int(par[P_TAKEOFF]),
                          par[P_FLOOR], par[P_MAXST], res, work)
    else:
        x, y, vx, vy, k, c, l0, m, g, f_in, dt, rule, floor_y, max_st, angle = stance_inputs(state, par, td)
        st = stance(x, y, vx, vy, k, c, l0, m, g, f_in, dt, rule, floor_y, max_st, res, work, angle)
    if st != ST_OK:
        state[S_STATUS] = st
    return st


@njit(cache=True)
def simulate_step_with(state, par, rec, work, buf):
    """:func:`simulate_step` with its scratch arrays (``work`` (WORK_ROWS, 4), ``buf`` NTD + NTO)
    given, so that a run allocates them once (``kernel.run_until``)."""
    td = buf[:NTD]
    res = buf[NTD:]
    st = pre_stance(state, par, rec, td)
    if st != ST_OK:
        return st
    st = step_stance(state, par, td, res, work)
    if st != ST_OK:
        return st
    return post_stance(state, par, rec, td, res)


# --------------------------------------------------------------------------- cache guard
DEPENDENCY_STAMP = source_stamp(layout, indices, options, tactics, dop853, dynamics, dop853_steps, integrator,
                                integrator_dense)
"""Fingerprint of the sources this module's machine code depends on (:mod:`slip_env.model.jit`)."""


@njit(cache=True)
def dependency_stamp():
    return DEPENDENCY_STAMP


refresh_stale_cache(dependency_stamp, globals(), DEPENDENCY_STAMP)
