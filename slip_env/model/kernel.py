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

from . import dop853, indices, integrator, integrator_dense, layout, options, tactics
from .jit import CompileNotice, refresh_stale_cache, source_stamp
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
                         EV_TAKEOFF_FORCE, stance_event, hermite_root, stance, stance_result)
from .integrator_dense import (dop853_step_stages, stance_dense)


# --------------------------------------------------------------------------- one step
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
    return _simulate_step(state, par, rec, np.empty((WORK_ROWS, 4)), np.empty(NTD + NTO))


@njit(cache=True)
def _simulate_step(state, par, rec, work, buf):
    """:func:`simulate_step` with its scratch arrays (``work`` (WORK_ROWS, 4), ``buf`` NTD + NTO)
    given, so that a run allocates them once (:func:`run_until`)."""
    td = buf[:NTD]
    res = buf[NTD:]
    st = pre_stance(state, par, rec, td)
    if st != ST_OK:
        return st
    if par[P_SCHEME] == 1.0:
        st = stance_dense(td[TD_XREL], td[TD_Y], td[TD_VX], td[TD_VY], state[S_K], par[P_C], rest_length(state, par), par[P_M],
                          par[P_G], state[S_F], DENSE_STEP_FACTOR * stance_dt(par, state[S_K]), int(par[P_TAKEOFF]),
                          par[P_FLOOR], par[P_MAXST], res, work)
    else:
        st = stance(td[TD_XREL], td[TD_Y], td[TD_VX], td[TD_VY], state[S_K], par[P_C], rest_length(state, par), par[P_M],
                    par[P_G], state[S_F], stance_dt(par, state[S_K]), int(par[P_TAKEOFF]), par[P_FLOOR],
                    par[P_MAXST], res, work, push_angle(state, par))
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


@njit(cache=True)
def run_one(par, state, recs):
    """Run from ``state`` until the apex time reaches par[P_DUR], a fall, or len(recs) steps
    (:func:`max_steps_for` holds every step a run can take). Returns (status, number of steps
    recorded)."""
    return run_until(par, state, recs, 0, par[P_DUR], np.zeros(1, dtype=np.uint8))


@njit(cache=True)
def summarize(recs, n, status, par, state, out):
    """Steady-state summary over the last ``window_s`` of the run (steps with a stride, i.e.
    from the second step on, whose apex time is >= t_end - window_s); settling time."""
    out[:] = 0.0
    out[U_STATUS] = status
    out[U_NSTEPS] = n
    n_ok = n if status == ST_OK else n - 1  # the failing step has no complete record
    t_end = recs[n_ok - 1, R_APEX_T] if n_ok > 0 else 0.0
    out[U_T_END] = t_end
    out[U_K_END] = state[S_K]
    out[U_TH_END] = landing_angle(state, par)
    out[U_F_END] = state[S_F]
    t_start = t_end - par[P_WINDOW]
    cnt = 0
    s_str = 0.0
    s_cad = 0.0
    s_spd = 0.0
    s_amp = 0.0
    s_e = 0.0
    for i in range(1, n_ok):
        if recs[i, R_APEX_T] >= t_start:
            cnt += 1
            s_str += recs[i, R_STRIDE]
            s_cad += 1.0 / recs[i, R_PERIOD]
            s_spd += recs[i, R_SPEED]
            s_amp += recs[i, R_AMP]
            s_e += recs[i, R_E]
    out[U_NWIN] = cnt
    if cnt == 0:
        return
    m_str = s_str / cnt
    m_cad = s_cad / cnt
    m_spd = s_spd / cnt
    m_amp = s_amp / cnt
    q_str = 0.0
    q_cad = 0.0
    q_spd = 0.0
    q_amp = 0.0
    for i in range(1, n_ok):
        if recs[i, R_APEX_T] >= t_start:
            q_str += (recs[i, R_STRIDE] - m_str) ** 2
            q_cad += (1.0 / recs[i, R_PERIOD] - m_cad) ** 2
            q_spd += (recs[i, R_SPEED] - m_spd) ** 2
            q_amp += (recs[i, R_AMP] - m_amp) ** 2
    dd = cnt - 1 if cnt > 1 else 1
    out[U_STRIDE] = m_str
    out[U_STRIDE_SD] = math.sqrt(q_str / dd)
    out[U_CAD] = m_cad
    out[U_CAD_SD] = math.sqrt(q_cad / dd)
    out[U_SPEED] = m_spd
    out[U_SPEED_SD] = math.sqrt(q_spd / dd)
    out[U_AMP] = m_amp
    out[U_AMP_SD] = math.sqrt(q_amp / dd)
    out[U_E_MEAN] = s_e / cnt
    # settling: the apex time of the last step outside the band (speed vs v_ref, stride vs mean)
    tol = par[P_SETTLE]
    vref = par[P_VREF]
    last_bad = -1
    amp_too = par[P_PMODE] != PM_OFF  # with T_p, the amplitude settles too (within tol of A_ref)
    aref = par[P_AREF]
    for i in range(1, n_ok):
        if abs(recs[i, R_SPEED] - vref) > tol * vref or abs(recs[i, R_STRIDE] - m_str) > tol * m_str:
            last_bad = i
        elif amp_too and abs(recs[i, R_AMP] - aref) > tol * aref:
            last_bad = i
    if status != ST_OK or last_bad == n_ok - 1:
        out[U_SETTLE] = t_end
        out[U_SETTLED] = 0.0
    else:
        out[U_SETTLE] = recs[last_bad, R_APEX_T] if last_bad >= 0 else 0.0
        out[U_SETTLED] = 1.0


def max_steps_for(duration_s: float) -> int:
    """Record capacity for a run of ``duration_s``: its :func:`max_run_steps` complete steps and
    the step that fails (``step_limit`` at the latest)."""
    return int(max_run_steps(duration_s)) + 1


@njit(cache=True, parallel=True, nogil=True)
def run_batch(params, states, max_steps, summaries, records, store, stop):
    """Run every row of ``params`` from ``states`` (modified in place) to its duration.

    summaries: (N, NU) output; a row's summary is written only when its run is complete, so a
    row whose U_STATUS the caller preset to -1 and still finds there did not run (interrupted by
    ``stop[0] != 0``, or lost to an exception inside a thread). records: (N, max_steps, NR)
    output when ``store`` else any (1, 1, NR) array. Rows run in parallel over numba's threads
    (``numba.set_num_threads``); the GIL is released, so another thread can set ``stop``.
    """
    n_runs = params.shape[0]
    nsteps = np.zeros(n_runs, dtype=np.int64)
    for i in prange(n_runs):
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
DEPENDENCY_STAMP = source_stamp(layout, indices, options, tactics, dop853, integrator, integrator_dense)
"""Fingerprint of the sources this module's machine code depends on (:mod:`slip_env.model.jit`)."""


@njit(cache=True)
def dependency_stamp():
    return DEPENDENCY_STAMP


_STALE = refresh_stale_cache(dependency_stamp, globals(), DEPENDENCY_STAMP)
COMPILE_NOTICE = CompileNotice(_STALE)
"""Says, before an entry point (run_until, run_batch, step_batch, step_batch_serial) is first
called, that numba compiles it (the first run after an install: one line)."""
