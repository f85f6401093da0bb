"""A frozen copy of the compiled kernel as it was before issue 13's speed-up (slip_env/model/kernel.py at
commit 1472fe8), kept only so that benchmarks/scale_kernels.py can time the old and the new kernel side by
side in one process. Nothing in the package imports it. Its physics and layouts are the package's
(``slip_env.model.layout``); only the integrator's code is the old one.

The original module docstring follows.

Compiled (numba) kernel of the SLIP + motion-tactics model: the fast integrator.

Physics only; no Gymnasium here. Everything works on flat float64 arrays so that one
compiled call can advance a whole batch of runners (``run_batch``, parallel over cores)
or a single runner by one step (``update_controls`` + ``simulate_step``, used by the env).

Model (Kitagawa et al. 2025, Eq. 4-10; see docs/MODEL.md):

* Flight: ballistic, closed form. Touchdown when y = L0 cos(theta); foot at x + L0 sin(theta).
* Stance, foot at the origin, r = (x, y), l = |r|, u = r / l, l' = r.v / l:
  ``m a = [k (L0 - l) - c l' + f_push] u - m g e_y`` with ``f_push = f_in`` from maximum
  compression (l' = 0) to take-off, 0 before.
* Integrated with the 8th-order Dormand-Prince tableau (``scipy.integrate.DOP853``'s) at a
  fixed step ``dt_s``; the events (maximum compression, take-off, lowest COG point) are located
  exactly by Newton iteration on the length of the last step, so the push-off discontinuity
  falls on a step boundary.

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
from scipy.integrate import DOP853

from slip_env.model import layout, options
from slip_env.model.jit import refresh_stale_cache, source_stamp
from slip_env.model.layout import *  # noqa: F401,F403  (the P_, S_, R_, U_, TD_, TO_ and ST_ constants)
from slip_env.model.options import MIN_STEP_S

# --------------------------------------------------------------------------- tableau
N_STAGES = DOP853.n_stages
"""Stages of the 8th-order Dormand-Prince step (12; SciPy's DOP853 tableau)."""
RK_A = np.ascontiguousarray(DOP853.A, dtype=np.float64)
RK_B = np.ascontiguousarray(DOP853.B, dtype=np.float64)
RK_C = np.ascontiguousarray(DOP853.C, dtype=np.float64)

INTEGRATOR_JIT = dict(cache=True, error_model="numpy")
"""numba options of the stance integrator's functions: ``error_model="numpy"`` makes a division by
zero give inf/NaN (caught by the finiteness check after each step, status ``nonfinite``) instead
of raising ZeroDivisionError, which a parallel batch cannot report (numba issue #2811). The
arithmetic is the same IEEE operations either way."""

# --------------------------------------------------------------------------- bounds of the work
STIFF_STEP = 0.6
"""The fast integrator's step is min(dt_s, STIFF_STEP / (sqrt(|k|/m) + c/m)): for the paper's
participants (omega = sqrt(k/m) + c/m = 22-27 rad/s) that is dt_s = 20 ms; much stiffer or more
damped legs get proportionally shorter steps, so the accuracy does not depend on k and c."""

MAX_LEG_RATE_RAD_S = STIFF_STEP / MIN_STEP_S
"""Largest leg rate sqrt(|k|/m) + c/m the model simulates (6000 rad/s, so that the stiffness-scaled
step is never below ``options.MIN_STEP_S`` = 0.1 ms, which bounds the work per simulated second);
a stance with a faster leg ends the run as ``too_stiff``. The paper's legs have 22-27 rad/s; a
runner of 20 kg or more stays below it for every k <= 1e6 N/m and c <= 1e5 N s/m of the documented
ranges (at most 5224 rad/s). What exceeds it is a very light runner (m = 1e-7 kg: 2e9 rad/s with
P1's damper) or a stiffness the tactics drove above ~1e9 N/m."""

MAX_CADENCE_HZ = 12.0
"""Running steps per simulated second a run may take on average (humans run at 2.5-5 steps/s),
plus STEP_ALLOWANCE: see :func:`max_run_steps`."""

STEP_ALLOWANCE = 16
"""Running steps a run may take beyond MAX_CADENCE_HZ * duration."""


# --------------------------------------------------------------------------- dynamics
@njit(cache=True, inline="always")
def stance_accel(x, y, vx, vy, k, c, l0, m, g, push):
    """Acceleration in stance (foot at the origin); returns (ax, ay, l, l_dot, leg_force)."""
    l = math.sqrt(x * x + y * y)
    ld = (x * vx + y * vy) / l
    f = k * (l0 - l) - c * ld + push
    s = f / (l * m)
    return s * x, s * y - g, l, ld, f


@njit(**INTEGRATOR_JIT)
def rk_step(s, h, kst, out, k, c, l0, m, g, push):
    """One DOP853 step of size h from s (x, y, vx, vy) into out; kst is (12, 4) work space."""
    for i in range(N_STAGES):
        x = s[0]
        y = s[1]
        vx = s[2]
        vy = s[3]
        for j in range(i):
            a = h * RK_A[i, j]
            if a != 0.0:
                x += a * kst[j, 0]
                y += a * kst[j, 1]
                vx += a * kst[j, 2]
                vy += a * kst[j, 3]
        ax, ay, _, _, _ = stance_accel(x, y, vx, vy, k, c, l0, m, g, push)
        kst[i, 0] = vx
        kst[i, 1] = vy
        kst[i, 2] = ax
        kst[i, 3] = ay
    for d in range(4):
        acc = 0.0
        for i in range(N_STAGES):
            acc += RK_B[i] * kst[i, d]
        out[d] = s[d] + h * acc


# event kinds
EV_MAXCOMP, EV_TAKEOFF_LEN, EV_TAKEOFF_FORCE, EV_VY = 0, 1, 2, 3


@njit(**INTEGRATOR_JIT)
def event_value(kind, s, k, c, l0, m, g, push):
    """(g, dg/dt) of an event function at state s; the event fires when g crosses 0 upwards."""
    x, y, vx, vy = s[0], s[1], s[2], s[3]
    ax, ay, l, ld, f = stance_accel(x, y, vx, vy, k, c, l0, m, g, push)
    if kind == EV_VY:
        return vy, ay
    ldd = (vx * vx + vy * vy + x * ax + y * ay) / l - ld * ld / l
    if kind == EV_MAXCOMP:
        return ld, ldd
    g_len = l - l0
    if kind == EV_TAKEOFF_LEN:
        return g_len, ld
    # force rule: first of zero leg force (g = -f >= 0) and l = L0
    g_f = -f
    if g_f > g_len:
        return g_f, k * ld + c * ldd
    return g_len, ld


@njit(**INTEGRATOR_JIT)
def _hermite_root(h, g0, d0, g1, d1):
    """Root in [0, h] of the cubic Hermite interpolant of g (values g0, g1; slopes d0, d1)."""
    tau = h * g0 / (g0 - g1) if g0 != g1 else h
    for _ in range(8):
        u = tau / h
        h00 = 2 * u**3 - 3 * u**2 + 1
        h10 = u**3 - 2 * u**2 + u
        h01 = -2 * u**3 + 3 * u**2
        h11 = u**3 - u**2
        p = h00 * g0 + h10 * h * d0 + h01 * g1 + h11 * h * d1
        dp = ((6 * u**2 - 6 * u) * g0 + (3 * u**2 - 4 * u + 1) * h * d0 + (-6 * u**2 + 6 * u) * g1
              + (3 * u**2 - 2 * u) * h * d1) / h
        if dp == 0.0:
            break
        step = p / dp
        tau -= step
        if tau < 0.0 or tau > h:
            tau = h * g0 / (g0 - g1) if g0 != g1 else h
            break
        if abs(step) < 1e-14:
            break
    return tau


@njit(**INTEGRATOR_JIT)
def rk4_nudge(s, d, k, c, l0, m, g, push):
    """Advance s in place by a tiny time d (|d| << dt) with one classical RK4 step."""
    x, y, vx, vy = s[0], s[1], s[2], s[3]
    a1x, a1y, _, _, _ = stance_accel(x, y, vx, vy, k, c, l0, m, g, push)
    h2 = 0.5 * d
    a2x, a2y, _, _, _ = stance_accel(x + h2 * vx, y + h2 * vy, vx + h2 * a1x, vy + h2 * a1y, k, c, l0, m, g, push)
    v2x = vx + h2 * a1x
    v2y = vy + h2 * a1y
    a3x, a3y, _, _, _ = stance_accel(x + h2 * v2x, y + h2 * v2y, vx + h2 * a2x, vy + h2 * a2y, k, c, l0, m, g, push)
    v3x = vx + h2 * a2x
    v3y = vy + h2 * a2y
    v4x = vx + d * a3x
    v4y = vy + d * a3y
    a4x, a4y, _, _, _ = stance_accel(x + d * v3x, y + d * v3y, v4x, v4y, k, c, l0, m, g, push)
    s[0] = x + d / 6.0 * (vx + 2.0 * v2x + 2.0 * v3x + v4x)
    s[1] = y + d / 6.0 * (vy + 2.0 * v2y + 2.0 * v3y + v4y)
    s[2] = vx + d / 6.0 * (a1x + 2.0 * a2x + 2.0 * a3x + a4x)
    s[3] = vy + d / 6.0 * (a1y + 2.0 * a2y + 2.0 * a3y + a4y)


@njit(**INTEGRATOR_JIT)
def locate_event(kind, s, h, g0, d0, g1, d1, kst, out, k, c, l0, m, g, push):
    """Length tau in [0, h] of the step from s at which the event function is 0; ``out`` holds
    the state there.

    One DOP853 step to the cubic Hermite root (accurate to ~1e-6 s), then Newton corrections
    applied as RK4 micro-steps of the correction's length (local error ~ (omega d)^5, below
    1e-20 for d ~ 1e-6 s), until the correction is below 1e-13 s. Falls back to Newton with
    full steps, safeguarded by bisection, if a correction leaves [0, h].
    """
    tau = _hermite_root(h, g0, d0, g1, d1)
    rk_step(s, tau, kst, out, k, c, l0, m, g, push)
    for _ in range(6):
        gv, dg = event_value(kind, out, k, c, l0, m, g, push)
        if dg == 0.0:
            break
        d = -gv / dg
        if abs(d) <= 1e-13:
            return tau
        if tau + d < 0.0 or tau + d > h or abs(d) > 1e-3 * h:
            break
        rk4_nudge(out, d, k, c, l0, m, g, push)
        tau += d
    lo = 0.0
    hi = h
    for _ in range(60):
        rk_step(s, tau, kst, out, k, c, l0, m, g, push)
        gv, dg = event_value(kind, out, k, c, l0, m, g, push)
        if gv < 0.0:
            lo = tau
        else:
            hi = tau
        new = tau - gv / dg if dg != 0.0 else 0.5 * (lo + hi)
        if abs(new - tau) <= 1e-13:
            break
        if new <= lo or new >= hi:
            new = 0.5 * (lo + hi)
        tau = new
    return tau


@njit(**INTEGRATOR_JIT)
def stance(x0, y0, vx0, vy0, k, c, l0, m, g, f_in, dt, takeoff_rule, floor_y, max_st, res, work):
    """Integrate one stance from touchdown (foot at the origin) to take-off.

    ``res`` receives the take-off (layout ``TO_*``); ``work`` is (N_STAGES + 3, 4) scratch.
    Returns a status code.
    """
    kst = work[:N_STAGES]
    s = work[N_STAGES]
    sn = work[N_STAGES + 1]
    tmp = work[N_STAGES + 2]
    s[0] = x0
    s[1] = y0
    s[2] = vx0
    s[3] = vy0
    t = 0.0
    phase = 0
    push = 0.0
    ymin = y0
    t_mc = 0.0
    to_kind = EV_TAKEOFF_LEN if takeoff_rule == 0 else EV_TAKEOFF_FORCE
    g0, d0 = event_value(EV_MAXCOMP, s, k, c, l0, m, g, push)
    if g0 >= 0.0:  # not compressing at touchdown: push from the start
        phase = 1
        push = f_in
        g0, d0 = event_value(to_kind, s, k, c, l0, m, g, push)
    ay0 = stance_accel(s[0], s[1], s[2], s[3], k, c, l0, m, g, push)[1]
    while True:
        kind = EV_MAXCOMP if phase == 0 else to_kind
        h = dt
        rk_step(s, h, kst, sn, k, c, l0, m, g, push)
        g1, d1 = event_value(kind, sn, k, c, l0, m, g, push)
        fired = g1 >= 0.0
        if fired:
            h = locate_event(kind, s, h, g0, d0, g1, d1, kst, sn, k, c, l0, m, g, push)
        # lowest COG point: vy crosses zero upwards inside this step. The Hermite root of vy is
        # accurate to ~1e-9 s and y is stationary there, so one RK step to it gives y_min.
        if s[3] < 0.0 and sn[3] >= 0.0 and h > 0.0:
            ay1 = stance_accel(sn[0], sn[1], sn[2], sn[3], k, c, l0, m, g, push)[1]
            tv = _hermite_root(h, s[3], ay0, sn[3], ay1)
            rk_step(s, tv, kst, tmp, k, c, l0, m, g, push)
            if tmp[1] < ymin:
                ymin = tmp[1]
        if sn[1] < ymin:
            ymin = sn[1]
        for d in range(4):
            s[d] = sn[d]
        t += h
        if not (math.isfinite(s[0]) and math.isfinite(s[1]) and math.isfinite(s[2]) and math.isfinite(s[3])):
            return ST_NONFINITE
        if ymin < floor_y:
            return ST_FLOOR
        if fired:
            if phase == 0:
                phase = 1
                push = f_in
                t_mc = t
                g0, d0 = event_value(to_kind, s, k, c, l0, m, g, push)
            else:
                break
        else:
            g0 = g1
            d0 = d1
        ay0 = stance_accel(s[0], s[1], s[2], s[3], k, c, l0, m, g, push)[1]
        if t > max_st:
            return ST_NOLIFT
    res[TO_DUR] = t
    res[TO_X] = s[0]
    res[TO_Y] = s[1]
    res[TO_VX] = s[2]
    res[TO_VY] = s[3]
    res[TO_T_MC] = t_mc
    res[TO_Y_MIN] = ymin
    return ST_OK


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


@njit(cache=True)
def update_controls(state, par):
    """Apply the three tactics (Eq. 5-7 with K_j = w_j K_j_base, Eq. 8-10) once, using the
    measurements of the last simulated step. No-op before the first step."""
    n = state[S_N]
    if n < 1.0:
        return
    ev = state[S_EVL]
    evp = state[S_EVP]
    if n == 1.0 and par[P_EVINIT] == 1.0:  # "first": e_v(-1) = e_v(0)
        evp = ev
    state[S_K] += par[P_KK] * ev
    dth = par[P_THSIGN] * par[P_KTH] * (ev - evp)
    if par[P_DEG] == 1.0:
        dth = dth * (math.pi / 180.0)
    state[S_TH] += dth
    state[S_F] += par[P_KF] * (par[P_EREF] - state[S_EL])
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
    th = state[S_TH]
    f_in = state[S_F]
    vy = state[S_VY]
    g = par[P_G]
    l0 = par[P_L0]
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
    work = np.empty((N_STAGES + 3, 4))
    buf = np.empty(NTD + NTO)
    td = buf[:NTD]
    res = buf[NTD:]
    st = pre_stance(state, par, rec, td)
    if st != ST_OK:
        return st
    st = stance(td[TD_XREL], td[TD_Y], td[TD_VX], td[TD_VY], state[S_K], par[P_C], par[P_L0], par[P_M],
                par[P_G], state[S_F], stance_dt(par, state[S_K]), int(par[P_TAKEOFF]), par[P_FLOOR],
                par[P_MAXST], res, work)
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
    while n < max_steps and state[S_T] < par[P_DUR] and state[S_T] < t_stop_s and stop[0] == 0:
        update_controls(state, par)
        status = simulate_step(state, par, recs[n])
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
    out[U_TH_END] = state[S_TH]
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
    for i in range(1, n_ok):
        if abs(recs[i, R_SPEED] - vref) > tol * vref or abs(recs[i, R_STRIDE] - m_str) > tol * m_str:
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
DEPENDENCY_STAMP = source_stamp(layout, options)
"""Fingerprint of the sources this module's machine code depends on (:mod:`slip_env.model.jit`)."""


@njit(cache=True)
def _dependency_stamp():
    return DEPENDENCY_STAMP


refresh_stale_cache(_dependency_stamp, globals(), DEPENDENCY_STAMP)
