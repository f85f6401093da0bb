"""Compiled (numba) kernel of the SLIP + motion-tactics model: the fast integrator.

Physics only; no Gymnasium here. Everything works on flat float64 arrays so that one
compiled call can advance a whole batch of runners (``run_batch``, parallel over cores)
or a single runner by one step (``update_controls`` + ``simulate_step``, used by the env).

Model (Kitagawa et al. 2025, Eq. 4-10; see docs/MODEL.md):

* Flight: ballistic, closed form. Touchdown when y = L0 cos(theta); foot at x + L0 sin(theta).
* Stance, foot at the origin, r = (x, y), l = |r|, u = r / l, l' = r.v / l:
  ``m a = [k (L0 - l) - c l' + f_push] u - m g e_y`` with ``f_push = f_in`` from maximum
  compression (l' = 0) to take-off, 0 before.
* Integrated with the 8th-order Dormand-Prince tableau (:mod:`slip_env.model.dop853`, SciPy's ``DOP853``) at a
  fixed step ``dt_s``; the events (maximum compression, take-off, lowest COG point) are located
  exactly by Newton iteration on the length of the last step, so the push-off discontinuity
  falls on a step boundary. The step is spelled out with the constant tableau (``dop853_step``, the
  same operations as the loop of ``rk_step``) and the acceleration at the current state is
  evaluated once per state (the results are those of the loop, bit for bit).
* Option ``stance_scheme="dense"`` (off by default): steps DENSE_STEP_FACTOR times as long, the
  events and the lowest point found on each step's 7th-order dense output (``stance_dense``).

Modules: the stance with the default scheme (tableau, dynamics, events) is
:mod:`slip_env.model.integrator`, the dense scheme :mod:`slip_env.model.integrator_dense`; this
module holds the flight, the tactics, one step and the runs, and re-exports the integrators' names
(``kernel.stance``, ``kernel.dop853_step``, ...).

Array layouts (``P_*`` parameters, ``S_*`` runner state, ``R_*`` per-step record, ``U_*`` run
summary, ``TD_*`` touchdown, ``TO_*`` take-off, ``ST_*`` status codes) are declared in
:mod:`slip_env.model.layout`.

Failures (docs/MODEL.md, "Falls and failures"): no input in the documented ranges makes the kernel
raise, return a non-finite value or run without bound. Every quotient whose denominator can be 0
is guarded by a status before it is computed (a step that takes no time: ``zero_time_step``); the
integrator's functions (``INTEGRATOR_JIT``) are compiled with numba's ``error_model="numpy"``, so
an arithmetic failure inside a stage (e.g. a zero leg length for a leg of L0 ~ 1e-300 m) gives
inf/NaN, which the finiteness check after every step reports as ``nonfinite``; the work of a run
is bounded by ``MAX_LEG_RATE_RAD_S`` (``too_stiff``) and :func:`max_run_steps` (``step_limit``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from . import actuators, dop853, dop853_lanes, indices, integrator, integrator_dense, layout, options, summary, tactics
from .jit import announce_compilation, refresh_stale_cache, source_stamp
# the index constants of the layouts (slip_env.model.layout; also read as kernel.P_M etc. outside)
from .indices import (P_M, P_C, P_L0, P_G, P_VREF, P_EREF, P_FLOOR, P_MAXST, P_DT, P_SPEED, P_EVINIT, P_TAKEOFF,
                      P_AMP, P_DUR, P_WINDOW, P_SETTLE, P_PMODE, P_AREF, P_SCHEME, P_NTAC, P_TACTICS, TC_SIG, TC_ACT,
                      TC_GAIN, TC_SCALE, TC_FROM, NTC, S_T, S_X, S_Y, S_VX, S_VY, S_K, S_TH, S_F, S_EVL, S_EVP, S_EL, S_N, S_TDT, S_TDX,
                      S_STATUS, S_P, S_AL, R_TD_T, R_TD_X, R_LO_T, R_APEX_T, R_APEX_X, R_APEX_Y, R_APEX_VX, R_MIN_Y,
                      R_SPEED, R_E, R_K, R_TH, R_F, R_STRIDE, R_PERIOD, R_AMP, R_TD_Y, R_MC_T, R_START_Y, U_STATUS,
                      U_NSTEPS, U_T_END, U_NWIN, U_STRIDE, U_STRIDE_SD, U_CAD, U_CAD_SD, U_SPEED, U_SPEED_SD, U_AMP,
                      U_AMP_SD, U_SETTLE, U_SETTLED, U_K_END, U_TH_END, U_F_END, U_E_MEAN, TD_XREL, TD_Y, TD_VX,
                      TD_VY, TD_FOOT, TD_T, TD_X, TO_DUR, TO_X, TO_Y, TO_VX, TO_VY, TO_T_MC, TO_Y_MIN, ST_OK,
                      ST_APEX_LOW, ST_FLOOR, ST_BACK, ST_NOLIFT, ST_NONFINITE, ST_ZERO_TIME, ST_STEP_LIMIT,
                      ST_TOO_STIFF, NP, NS, NR, NU, NTD, NTO)
# the stance (re-exported: also read as kernel.<name> outside)
from .integrator import (N_STAGES, WORK_ROWS, STIFF_STEP, MAX_LEG_RATE_RAD_S, DENSE_STEP_FACTOR, MAX_CADENCE_HZ,
                         STEP_ALLOWANCE, stance_accel, rk_step, dop853_step, EV_MAXCOMP, EV_TAKEOFF_LEN,
                         EV_TAKEOFF_FORCE, stance_event, hermite_root, stance, stance_result, STANCE_GOES_ON,
                         stance_advance, stance_end, stance_kind, stance_start)
from .integrator_dense import (dop853_step_stages, stance_dense)
from .dop853_lanes import dop853_step_lanes
from .actuators import PM_OFF, PM_LANDING_ANGLE, PM_REST_LENGTH, PM_PUSH_ANGLE, landing_angle, push_angle, rest_length
from .summary import summarize

LANES = 1
"""Runs a thread of :func:`run_batch` takes at a time by default: 1, or 2 (``simulate_batch(lanes=2)``:
their stances' DOP853 steps interleaved, :mod:`slip_env.model.dop853_lanes`). The results are the
same bits either way. Two lanes measured 0.88-1.15 x one lane's speed on this 2-core machine, depending on
what else its host ran (docs/BENCHMARKS.md), so the default stays one."""

LANE_BLOCK_RUNS = 8
"""Rows a thread of :func:`run_batch` takes at a time with two lanes: when one lane's run ends it
takes the block's next row, so that both lanes stay busy while runs of very different lengths
(falls after a few steps, 60 s runs) finish."""


# --------------------------------------------------------------------------- one step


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
    return _simulate_step(state, par, rec, np.empty((WORK_ROWS, 4)), np.empty(NTD + NTO))


@njit(cache=True)
def _simulate_step(state, par, rec, work, buf):
    """:func:`simulate_step` with its scratch arrays (``work`` (WORK_ROWS, 4), ``buf`` NTD + NTO)
    given, so that a run allocates them once (:func:`run_until`)."""
    td = buf[:NTD]
    st = pre_stance(state, par, rec, td)
    if st != ST_OK:
        return st
    return _stance_and_post(state, par, rec, td, buf[NTD:], work)


@njit(cache=True, inline="always")
def _stance_and_post(state, par, rec, td, res, work):
    """The stance (scheme ``par[P_SCHEME]``) and :func:`post_stance` of a step whose
    :func:`pre_stance` went on."""
    if par[P_SCHEME] == 1.0:
        st = stance_dense(td[TD_XREL], td[TD_Y], td[TD_VX], td[TD_VY], state[S_K], par[P_C], rest_length(state, par), par[P_M],
                          par[P_G], state[S_F], DENSE_STEP_FACTOR * stance_dt(par, state[S_K]), int(par[P_TAKEOFF]),
                          par[P_FLOOR], par[P_MAXST], res, work)
    else:
        st = stance(td[TD_XREL], td[TD_Y], td[TD_VX], td[TD_VY], state[S_K], par[P_C], rest_length(state, par), par[P_M],
                    par[P_G], state[S_F], stance_dt(par, state[S_K]), int(par[P_TAKEOFF]), par[P_FLOOR],
                    par[P_MAXST], res, work, push_angle(state, par))
    return _after_stance(state, par, rec, td, res, st)


@njit(cache=True, inline="always")
def _after_stance(state, par, rec, td, res, st):
    if st != ST_OK:
        state[S_STATUS] = st
        return st
    return post_stance(state, par, rec, td, res)


# --------------------------------------------------------------------------- runs
@njit(cache=True, nogil=True)
def run_until(par, state, recs, n, t_stop_s, stop):
    """Continue a run whose first ``n`` steps are in ``recs`` until the apex time reaches
    par[P_DUR] or ``t_stop_s``, a fall, len(recs) steps, or ``stop[0] != 0`` (set by another
    thread to interrupt). Returns (status, number of steps recorded).

    Calls with increasing ``t_stop_s`` run exactly the steps of one call to the end, so a long
    run can return to Python between chunks (Ctrl-C) with a bit-for-bit identical result."""
    max_steps = recs.shape[0]
    status = ST_OK
    work = np.empty((WORK_ROWS, 4))
    buf = np.empty(NTD + NTO)
    while n < max_steps and state[S_T] < par[P_DUR] and state[S_T] < t_stop_s and stop[0] == 0:
        update_controls(state, par)
        status = _simulate_step(state, par, recs[n], work, buf)
        n += 1
        if status != ST_OK:
            break
    return status, n


@njit(cache=True, inline="always")
def _goes_on(par, state, recs, n, t_stop_s, stop):
    """:func:`run_until`'s condition for another step."""
    return n < recs.shape[0] and state[S_T] < par[P_DUR] and state[S_T] < t_stop_s and stop[0] == 0


@njit(cache=True, inline="always")
def _next_stance(par, state, rec, td, s, q):
    """Begin the next step of a run: the tactics' update and the flight to touchdown. Returns
    (status, the stance's state and constants (``integrator.stance_start``; ``s, q`` unchanged if
    the flight ended the run) and its parameters k, c, l0, m, g, dt, floor, max stance)."""
    update_controls(state, par)
    st = pre_stance(state, par, rec, td)
    k = state[S_K]
    l0 = rest_length(state, par)
    if st == ST_OK:
        s, q = stance_start(td[TD_XREL], td[TD_Y], td[TD_VX], td[TD_VY], k, par[P_C], l0, par[P_M], par[P_G],
                            state[S_F], int(par[P_TAKEOFF]), push_angle(state, par))
    return st, s, q, (k, par[P_C], l0, par[P_M], par[P_G], stance_dt(par, k), par[P_FLOOR], par[P_MAXST])


@njit(cache=True)
def _lane_next_row(params, states, rows, nxt, records, store, scratch, stop, nsteps, summaries, r, n, st, par, state,
                   recs):
    """A lane whose run has ended (or that has none yet): the run's step count and summary, then
    the block's next row. Returns (row or -1, next index, steps, status, goes on, par, state, recs)."""
    on = False
    while not on:
        if r >= 0:
            nsteps[r] = n
            if stop[0] == 0:
                summarize(recs, n, st, par, state, summaries[r])
        r = -1
        if nxt >= rows.shape[0] or stop[0] != 0:
            break
        r = rows[nxt]
        nxt += 1
        par, state = params[r], states[r]
        recs = records[r] if store else scratch
        n = 0
        st = ST_OK
        on = _goes_on(par, state, recs, n, par[P_DUR], stop)
    return r, nxt, n, st, on, par, state, recs


@njit(cache=True)
def _lane_begin(par, state, recs, n, td, s, q, p, on):
    """A lane between stances: its run's next step up to touchdown (a fall in the flight ends the
    run). Returns (status, in a stance, steps, goes on, stance state and constants, its parameters)."""
    in_stance = False
    st = ST_OK
    while on and not in_stance:
        st, s, q, p = _next_stance(par, state, recs[n], td, s, q)
        in_stance = st == ST_OK
        if not in_stance:
            n += 1
            on = False
    return st, in_stance, n, on, s, q, p


@njit(cache=True, inline="always")
def _lane_advance(s, q, p, kind, xn, yn, vxn, vyn):
    """A lane in a stance after its DOP853 step to (xn, yn, vxn, vyn): the event there and the
    stance's next state (``integrator.stance_advance``). Returns (stance state, code)."""
    k, c, l0, m, g, dt, floor_y, max_st = p
    g1, d1, axn, ayn = stance_event(kind, xn, yn, vxn, vyn, k, c, l0, m, g, s[8], s[9])
    return stance_advance(s, q, kind, dt, xn, yn, vxn, vyn, g1, d1, axn, ayn, k, c, l0, m, g, floor_y, max_st)


@njit(cache=True)
def _lane_stance_end(par, state, recs, n, td, res, s, code, stop):
    """A lane whose stance ended: the take-off to the next apex. Returns (status, steps, goes on)."""
    st = _after_stance(state, par, recs[n], td, res, stance_end(s, code, res))
    n += 1
    return st, n, st == ST_OK and _goes_on(par, state, recs, n, par[P_DUR], stop)


@njit(cache=True, nogil=True)
def run_rows_lanes(params, states, rows, max_steps, summaries, records, store, stop, nsteps):
    """:func:`run_batch`'s work on ``rows`` (runs with the default stance scheme), two runs at a
    time. Each run is a state machine: between stances it takes its step's update, flight and
    take-off alone; in a stance it takes one DOP853 step per turn, together with the other lane's
    run when both are in a stance (``dop853_lanes.dop853_step_lanes``). A lane whose run ends
    takes the next row. Every run's records, summary and step count are what :func:`run_until`
    gives it, bit for bit."""
    buf_a = np.empty(NTD + NTO)
    buf_b = np.empty(NTD + NTO)
    td_a, res_a, td_b, res_b = buf_a[:NTD], buf_a[NTD:], buf_b[:NTD], buf_b[NTD:]
    scratch_a = np.empty((max_steps, NR))
    scratch_b = np.empty((max_steps, NR))
    s_a, q_a = stance_start(0.0, 1.0, 1.0, 0.0, 1.0, 0.0, 1.0, 1.0, 1.0, 0.0, 0, 0.0)  # (typed; unused until set)
    s_b, q_b = s_a, q_a
    p_a = p_b = (1.0, 0.0, 1.0, 1.0, 1.0, 1.0, 0.0, 1.0)
    par_a, state_a, recs_a = params[rows[0]], states[rows[0]], scratch_a
    par_b, state_b, recs_b = par_a, state_a, scratch_b
    r_a = r_b = -1  # each lane's row (-1: none)
    nxt = 0
    n_a = n_b = 0
    st_a = st_b = ST_OK
    on_a = on_b = in_a = in_b = False
    while True:
        if not (on_a or in_a):
            r_a, nxt, n_a, st_a, on_a, par_a, state_a, recs_a = _lane_next_row(
                params, states, rows, nxt, records, store, scratch_a, stop, nsteps, summaries, r_a, n_a, st_a, par_a,
                state_a, recs_a)
        if not (on_b or in_b):
            r_b, nxt, n_b, st_b, on_b, par_b, state_b, recs_b = _lane_next_row(
                params, states, rows, nxt, records, store, scratch_b, stop, nsteps, summaries, r_b, n_b, st_b, par_b,
                state_b, recs_b)
        if not in_a:
            st_a, in_a, n_a, on_a, s_a, q_a, p_a = _lane_begin(par_a, state_a, recs_a, n_a, td_a, s_a, q_a, p_a, on_a)
        if not in_b:
            st_b, in_b, n_b, on_b, s_b, q_b, p_b = _lane_begin(par_b, state_b, recs_b, n_b, td_b, s_b, q_b, p_b, on_b)
        if not (in_a or in_b):
            if r_a < 0 and r_b < 0:
                break
            continue  # a run ended in its flight: its lane takes the next row
        kind_a = stance_kind(s_a, q_a)
        kind_b = stance_kind(s_b, q_b)
        if in_a and in_b:
            xa, ya, vxa, vya, xb, yb, vxb, vyb = dop853_step_lanes(
                s_a[0], s_a[1], s_a[2], s_a[3], s_a[4], s_a[5], p_a[5], p_a[0], p_a[1], p_a[2], p_a[3], p_a[4], s_a[8],
                s_a[9],
                s_b[0], s_b[1], s_b[2], s_b[3], s_b[4], s_b[5], p_b[5], p_b[0], p_b[1], p_b[2], p_b[3], p_b[4], s_b[8],
                s_b[9])
        else:  # one lane in a stance: its step alone
            s1, p1 = (s_a, p_a) if in_a else (s_b, p_b)
            xa, ya, vxa, vya = dop853_step(s1[0], s1[1], s1[2], s1[3], s1[4], s1[5], p1[5], p1[0], p1[1], p1[2], p1[3],
                                           p1[4], s1[8], s1[9])
            xb, yb, vxb, vyb = xa, ya, vxa, vya
        if in_a:
            s_a, code_a = _lane_advance(s_a, q_a, p_a, kind_a, xa, ya, vxa, vya)
            if code_a != STANCE_GOES_ON:
                in_a = False
                st_a, n_a, on_a = _lane_stance_end(par_a, state_a, recs_a, n_a, td_a, res_a, s_a, code_a, stop)
        if in_b:
            s_b, code_b = _lane_advance(s_b, q_b, p_b, kind_b, xb, yb, vxb, vyb)
            if code_b != STANCE_GOES_ON:
                in_b = False
                st_b, n_b, on_b = _lane_stance_end(par_b, state_b, recs_b, n_b, td_b, res_b, s_b, code_b, stop)


@njit(cache=True)
def run_one(par, state, recs):
    """Run from ``state`` until the apex time reaches par[P_DUR], a fall, or len(recs) steps
    (:func:`max_steps_for` holds every step a run can take). Returns (status, number of steps
    recorded)."""
    return run_until(par, state, recs, 0, par[P_DUR], np.zeros(1, dtype=np.uint8))


def max_steps_for(duration_s: float) -> int:
    """Record capacity for a run of ``duration_s``: its :func:`max_run_steps` complete steps and
    the step that fails (``step_limit`` at the latest)."""
    return int(max_run_steps(duration_s)) + 1


@njit(cache=True, parallel=True, nogil=True)
def run_batch(params, states, max_steps, summaries, records, store, stop, lanes=LANES):
    """Run every row of ``params`` from ``states`` (modified in place) to its duration.

    summaries: (N, NU) output; a row's summary is written only when its run is complete, so a
    row whose U_STATUS the caller preset to -1 and still finds there did not run (interrupted by
    ``stop[0] != 0``, or lost to an exception inside a thread). records: (N, max_steps, NR)
    output when ``store`` else any (1, 1, NR) array. Rows run in parallel over numba's threads
    (``numba.set_num_threads``); the GIL is released, so another thread can set ``stop``.
    """
    n_runs = params.shape[0]
    nsteps = np.zeros(n_runs, dtype=np.int64)
    if lanes == 2:  # blocks of LANE_BLOCK_RUNS rows, each run two at a time (run_rows_lanes)
        exact = np.flatnonzero(params[:, P_SCHEME] == 0.0)
        n_blocks = (exact.shape[0] + LANE_BLOCK_RUNS - 1) // LANE_BLOCK_RUNS
        for j in prange(n_blocks):
            rows = exact[j * LANE_BLOCK_RUNS: min((j + 1) * LANE_BLOCK_RUNS, exact.shape[0])]
            run_rows_lanes(params, states, rows, max_steps, summaries, records, store, stop, nsteps)
        todo = np.flatnonzero(params[:, P_SCHEME] != 0.0)  # the dense scheme: one run at a time
    else:
        todo = np.arange(n_runs)
    for j in prange(todo.shape[0]):
        i = todo[j]
        if store:
            recs = records[i]
        else:
            recs = np.empty((max_steps, NR))
        status, n = run_until(params[i], states[i], recs, 0, params[i, P_DUR], stop)
        nsteps[i] = n
        if stop[0] == 0:
            summarize(recs, n, status, params[i], states[i], summaries[i])
    return nsteps


@njit(cache=True, parallel=True)
def step_batch(params, states, records, active):
    """Advance every active runner by one step (tactic update, then one simulated step).
    Returns the status of each row; inactive rows are left unchanged with status -1."""
    n_runs = params.shape[0]
    status = np.full(n_runs, -1, dtype=np.int64)
    for i in prange(n_runs):
        if active[i]:
            update_controls(states[i], params[i])
            status[i] = simulate_step(states[i], params[i], records[i])
    return status


@njit(cache=True)
def step_batch_serial(params, states, records, active):
    """Serial twin of :func:`step_batch` (cheaper for small batches: no thread launch)."""
    n_runs = params.shape[0]
    status = np.full(n_runs, -1, dtype=np.int64)
    for i in range(n_runs):
        if active[i]:
            update_controls(states[i], params[i])
            status[i] = simulate_step(states[i], params[i], records[i])
    return status


# --------------------------------------------------------------------------- cache guard
DEPENDENCY_STAMP = source_stamp(layout, indices, options, tactics, dop853, integrator, integrator_dense, dop853_lanes,
                                actuators, summary)
"""Fingerprint of the sources this module's machine code depends on (:mod:`slip_env.model.jit`)."""


@njit(cache=True)
def dependency_stamp():
    return DEPENDENCY_STAMP


_STALE = refresh_stale_cache(dependency_stamp, globals(), DEPENDENCY_STAMP)
announce_compilation((run_batch, step_batch, step_batch_serial), _STALE)  # (first run after an install: one line while numba compiles)
