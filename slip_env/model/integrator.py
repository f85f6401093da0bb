"""The stance phase of the compiled kernel (:mod:`slip_env.model.kernel`), default scheme: the
DOP853 tableau as arrays, the bounds of the work, the DOP853 step (``rk_step``, the loop, and
``dop853_step``, the same operations unrolled: :mod:`slip_env.model.dop853_steps`), the events located
by Newton iteration and ``stance``, one stance from touchdown to take-off at the fixed step ``dt_s``.
The dynamics (``stance_accel``) are in :mod:`slip_env.model.dynamics`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import dop853, dop853_steps, dynamics, indices, layout, options
from .dop853_steps import dop853_core
from .dynamics import INTEGRATOR_JIT, stance_accel
from .jit import refresh_stale_cache, source_stamp
from .indices import (TO_DUR, TO_X, TO_Y, TO_VX, TO_VY, TO_T_MC, TO_Y_MIN, ST_OK, ST_FLOOR, ST_NOLIFT, ST_NONFINITE)
from .options import MIN_STEP_S

# --------------------------------------------------------------------------- tableau
N_STAGES = dop853.N_STAGES
"""Stages of the 8th-order Dormand-Prince step (12; the tableau of :mod:`slip_env.model.dop853`)."""
RK_A = np.ascontiguousarray(dop853.A, dtype=np.float64)
RK_B = np.ascontiguousarray(dop853.B, dtype=np.float64)
RK_C = np.ascontiguousarray(dop853.C_STEP, dtype=np.float64)
N_DENSE = dop853.N_STAGES_EXTENDED
"""Stages of DOP853 with its dense output (16: the 12 of the step, the derivative at its end, 3 more)."""
DENSE_A = np.ascontiguousarray(dop853.A_EXTENDED, dtype=np.float64)
DENSE_D = np.ascontiguousarray(dop853.D, dtype=np.float64)
N_INTERP = dop853.INTERPOLATOR_POWER
"""Coefficients of the 7th-order interpolant, per component (SciPy's ``Dop853DenseOutput``)."""
WORK_ROWS = N_DENSE + N_INTERP
"""Rows (of 4) of :func:`stance`'s scratch ``work``: the dense scheme's stages and interpolant."""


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

DENSE_STEP_FACTOR = 1.25
"""The dense scheme (``ModelOptions.stance_scheme = "dense"``) takes steps DENSE_STEP_FACTOR times
as long as the exact scheme's (:func:`stance_dt`): 25 ms for the paper's participants. Its error
grows about as the 8th power of the step: measured on 30 random 20 s runs, 1.4e-8 m at 1.0,
1.6e-7 m at 1.25, 7e-7 m at 1.5 and 7e-6 m at 2.0 (benchmarks/scale_kernels.py measures it). Tried
and rejected: a step set by the leg's rate alone, S / (sqrt(k/m) + c/m) (S = 0.6: 25-30 ms for P1-P4,
6.0e-7 m on those runs; S = 0.65: 8.8e-7 m)."""

DENSE_EVENT_TOL_S = 1e-11
"""The dense scheme stops its Newton iteration for an event when the correction is below this (s):
from the Hermite root's ~1e-6 s that is usually the second iterate (the exact scheme: 1e-13 s, the
third). An event 1e-11 s off moves the take-off state along its trajectory and the push-off's start
by that much: below 1e-10 m at the next apex."""

MAX_CADENCE_HZ = 12.0
"""Running steps per simulated second a run may take on average (humans run at 2.5-5 steps/s),
plus STEP_ALLOWANCE: see :func:`max_run_steps`."""

STEP_ALLOWANCE = 16
"""Running steps a run may take beyond MAX_CADENCE_HZ * duration."""


# --------------------------------------------------------------------------- dynamics
@njit(**INTEGRATOR_JIT)
def rk_step(s, h, kst, out, k, c, l0, m, g, push, pperp):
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
        ax, ay, _, _, _ = stance_accel(x, y, vx, vy, k, c, l0, m, g, push, pperp)
        kst[i, 0] = vx
        kst[i, 1] = vy
        kst[i, 2] = ax
        kst[i, 3] = ay
    for d in range(4):
        acc = 0.0
        for i in range(N_STAGES):
            acc += RK_B[i] * kst[i, d]
        out[d] = s[d] + h * acc


TINY_STEP = 1e-300
"""Below this step length ``h * RK_A[i, j]`` may underflow to 0, which :func:`rk_step`'s loop skips:
:func:`dop853_step` hands such steps (in practice a located event at tau = 0) to that loop."""


@njit(**INTEGRATOR_JIT)
def dop853_step(x, y, vx, vy, ax, ay, h, k, c, l0, m, g, push, pperp):
    """:func:`rk_step` unrolled: one DOP853 step of size h from (x, y, vx, vy), whose acceleration
    (ax, ay) (the first stage) the caller has; returns the new (x, y, vx, vy).

    The same IEEE operations in the same order as the loop (bit for bit: tests/test_kernel_speed.py),
    with the tableau's zero entries of A skipped at compile time instead of at run time and the
    stages in registers instead of a (12, 4) array (:func:`dop853_core`).
    """
    if not (h > TINY_STEP):  # also NaN and h <= 0: the loop, exactly
        s = np.empty(4)
        s[0] = x
        s[1] = y
        s[2] = vx
        s[3] = vy
        kst = np.empty((N_STAGES, 4))
        out = np.empty(4)
        rk_step(s, h, kst, out, k, c, l0, m, g, push, pperp)
        return out[0], out[1], out[2], out[3]
    return dop853_core(x, y, vx, vy, ax, ay, h, k, c, l0, m, g, push, pperp)



# event kinds
EV_MAXCOMP, EV_TAKEOFF_LEN, EV_TAKEOFF_FORCE, EV_VY = 0, 1, 2, 3


@njit(**INTEGRATOR_JIT)
def stance_event(kind, x, y, vx, vy, k, c, l0, m, g, push, pperp):
    """(g, dg/dt, ax, ay) at state (x, y, vx, vy): the event function of ``kind`` (EV_*; the event
    fires when g crosses 0 upwards), its time derivative, and the acceleration there."""
    ax, ay, l, ld, f = stance_accel(x, y, vx, vy, k, c, l0, m, g, push, pperp)
    if kind == EV_VY:
        return vy, ay, ax, ay
    return leg_event(kind, x, y, vx, vy, ax, ay, l, ld, f, k, c, l0)


@njit(inline="always", **INTEGRATOR_JIT)
def leg_event(kind, x, y, vx, vy, ax, ay, l, ld, f, k, c, l0):
    """The leg's events for :func:`stance_event` (every scheme's), from the state, its acceleration, the
    leg's length l, its rate ld and its force f: (g, dg/dt, ax, ay) of maximum compression (g = l'),
    take-off at l = L0, or, by the force rule, the first of zero leg force (g = -f) and l = L0."""
    ldd = (vx * vx + vy * vy + x * ax + y * ay) / l - ld * ld / l
    if kind == EV_MAXCOMP:
        return ld, ldd, ax, ay
    g_len = l - l0
    if kind == EV_TAKEOFF_LEN:
        return g_len, ld, ax, ay
    g_f = -f
    if g_f > g_len:
        return g_f, k * ld + c * ldd, ax, ay
    return g_len, ld, ax, ay


@njit(**INTEGRATOR_JIT)
def hermite_root(h, g0, d0, g1, d1):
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
def _nudge(x, y, vx, vy, a1x, a1y, d, k, c, l0, m, g, push, pperp):
    """Advance (x, y, vx, vy), whose acceleration (a1x, a1y) the caller has, by a tiny time d
    (|d| << dt) with one classical RK4 step; returns the new state."""
    h2 = 0.5 * d
    a2x, a2y, _, _, _ = stance_accel(x + h2 * vx, y + h2 * vy, vx + h2 * a1x, vy + h2 * a1y, k, c, l0, m, g, push, pperp)
    v2x = vx + h2 * a1x
    v2y = vy + h2 * a1y
    a3x, a3y, _, _, _ = stance_accel(x + h2 * v2x, y + h2 * v2y, vx + h2 * a2x, vy + h2 * a2y, k, c, l0, m, g, push, pperp)
    v3x = vx + h2 * a2x
    v3y = vy + h2 * a2y
    v4x = vx + d * a3x
    v4y = vy + d * a3y
    a4x, a4y, _, _, _ = stance_accel(x + d * v3x, y + d * v3y, v4x, v4y, k, c, l0, m, g, push, pperp)
    return (x + d / 6.0 * (vx + 2.0 * v2x + 2.0 * v3x + v4x),
            y + d / 6.0 * (vy + 2.0 * v2y + 2.0 * v3y + v4y),
            vx + d / 6.0 * (a1x + 2.0 * a2x + 2.0 * a3x + a4x),
            vy + d / 6.0 * (a1y + 2.0 * a2y + 2.0 * a3y + a4y))


@njit(**INTEGRATOR_JIT)
def _locate(kind, x, y, vx, vy, ax, ay, h, g0, d0, g1, d1, k, c, l0, m, g, push, pperp):
    """Length tau in [0, h] of the step from (x, y, vx, vy) (acceleration (ax, ay)) at which the event
    function of ``kind`` is 0: returns tau, the state there and the acceleration at that state (the
    event function's last evaluation).

    One DOP853 step to the cubic Hermite root (accurate to ~1e-6 s), then Newton corrections
    applied as RK4 micro-steps of the correction's length (:func:`_nudge`; local error
    ~ (omega d)^5, below 1e-20 for d ~ 1e-6 s), until the correction is below 1e-13 s. Falls back to
    Newton with full steps, safeguarded by bisection, if a correction leaves [0, h]
    (:func:`locate_refine`)."""
    tau = hermite_root(h, g0, d0, g1, d1)
    ox, oy, ovx, ovy = dop853_step(x, y, vx, vy, ax, ay, tau, k, c, l0, m, g, push, pperp)
    return locate_refine(kind, x, y, vx, vy, ax, ay, h, tau, ox, oy, ovx, ovy, k, c, l0, m, g, push, pperp)


@njit(**INTEGRATOR_JIT)
def locate_refine(kind, x, y, vx, vy, ax, ay, h, tau, ox, oy, ovx, ovy, k, c, l0, m, g, push, pperp):
    """The rest of :func:`_locate` once the step of length tau (the Hermite root) from (x, y, vx, vy)
    has reached (ox, oy, ovx, ovy): the Newton corrections, or the safeguarded fallback."""
    gv, dg, oax, oay = stance_event(kind, ox, oy, ovx, ovy, k, c, l0, m, g, push, pperp)
    return locate_newton(kind, x, y, vx, vy, ax, ay, h, tau, ox, oy, ovx, ovy, gv, dg, oax, oay,
                         k, c, l0, m, g, push, pperp)


@njit(**INTEGRATOR_JIT)
def locate_newton(kind, x, y, vx, vy, ax, ay, h, tau, ox, oy, ovx, ovy, gv, dg, oax, oay, k, c, l0, m, g, push, pperp):
    """:func:`locate_refine` given the event function (gv, its slope dg) and the acceleration (oax, oay)
    at (ox, oy, ovx, ovy), as :func:`stance_event` gives them (``kernel.run_group`` has them from
    :func:`dop853_lanes`). Each Newton correction is followed by the event function at its result,
    so the corrections and their order are those of an evaluation at the start of each iteration; the
    evaluation after the sixth is not used (the fallback evaluates afresh)."""
    for _ in range(6):
        if dg == 0.0:
            break
        d = -gv / dg
        if abs(d) <= 1e-13:
            return tau, ox, oy, ovx, ovy, oax, oay
        if tau + d < 0.0 or tau + d > h or abs(d) > 1e-3 * h:
            break
        ox, oy, ovx, ovy = _nudge(ox, oy, ovx, ovy, oax, oay, d, k, c, l0, m, g, push, pperp)
        tau += d
        gv, dg, oax, oay = stance_event(kind, ox, oy, ovx, ovy, k, c, l0, m, g, push, pperp)
    lo = 0.0
    hi = h
    for _ in range(60):
        ox, oy, ovx, ovy = dop853_step(x, y, vx, vy, ax, ay, tau, k, c, l0, m, g, push, pperp)
        gv, dg, oax, oay = stance_event(kind, ox, oy, ovx, ovy, k, c, l0, m, g, push, pperp)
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
    return tau, ox, oy, ovx, ovy, oax, oay


@njit(cache=True, inline="always")
def stance_result(res, t, x, y, vx, vy, t_mc, ymin):
    """A finished stance into ``res``: its duration ``t``, the take-off state, the time of maximum
    compression and the lowest point; returns ``ST_OK``. Every stance integrator ends with it."""
    res[TO_DUR] = t
    res[TO_X] = x
    res[TO_Y] = y
    res[TO_VX] = vx
    res[TO_VY] = vy
    res[TO_T_MC] = t_mc
    res[TO_Y_MIN] = ymin
    return ST_OK


STANCE_GOES_ON = -1
"""What :func:`stance_advance` returns while the stance goes on (the ``ST_*`` codes are >= 0)."""


@njit(inline="always", **INTEGRATOR_JIT)
def stance_begin(x, y, vx, vy, k, c, l0, m, g, f_in, takeoff_rule, push_angle):
    """The start of :func:`stance` at touchdown state (x, y, vx, vy): returns (phase, push, pperp,
    f_along, f_perp, to_kind, g0, d0, ax, ay): the phase (0 compressing, 1 pushing), the push-off
    along and perpendicular to the leg now and from maximum compression on, the take-off event's
    kind, the current event function's value and slope, and the acceleration."""
    phase = 0
    push = 0.0
    pperp = 0.0
    f_along = f_in
    f_perp = 0.0
    if push_angle != 0.0:
        f_along = f_in * math.cos(push_angle)
        f_perp = f_in * math.sin(push_angle)
    to_kind = EV_TAKEOFF_LEN if takeoff_rule == 0 else EV_TAKEOFF_FORCE
    g0, d0, ax, ay = stance_event(EV_MAXCOMP, x, y, vx, vy, k, c, l0, m, g, push, pperp)
    if g0 >= 0.0:  # not compressing at touchdown: push from the start
        phase = 1
        push = f_along
        pperp = f_perp
        g0, d0, ax, ay = stance_event(to_kind, x, y, vx, vy, k, c, l0, m, g, push, pperp)
    return phase, push, pperp, f_along, f_perp, to_kind, g0, d0, ax, ay


@njit(inline="always", **INTEGRATOR_JIT)
def stance_step_event(xn, yn, vxn, vyn, phase, to_kind, k, c, l0, m, g, push, pperp):
    """The event function of the current phase after a step, at its end (xn, yn, vxn, vyn): returns
    (kind, g1, d1, axn, ayn, fired), the acceleration there too; fired: the event happened in the step."""
    axn, ayn, l, ld, f = stance_accel(xn, yn, vxn, vyn, k, c, l0, m, g, push, pperp)
    return step_event_at(xn, yn, vxn, vyn, axn, ayn, l, ld, f, phase, to_kind, k, c, l0)


@njit(inline="always", **INTEGRATOR_JIT)
def step_event_at(xn, yn, vxn, vyn, axn, ayn, l, ld, f, phase, to_kind, k, c, l0):
    """:func:`stance_step_event` given :func:`stance_accel` at the step's end (as :func:`dop853_lanes`
    computes it). The phase's event is maximum compression or take-off, never EV_VY, so
    :func:`stance_event` is :func:`leg_event` of that acceleration: the same bits."""
    kind = EV_MAXCOMP if phase == 0 else to_kind
    g1, d1, axn, ayn = leg_event(kind, xn, yn, vxn, vyn, axn, ayn, l, ld, f, k, c, l0)
    return kind, g1, d1, axn, ayn, g1 >= 0.0


@njit(inline="always", **INTEGRATOR_JIT)
def lowest_point_in_step(vy, vyn, h):
    """Does the lowest COG point (vy crossing zero upwards) fall inside this step of length h?"""
    return vy < 0.0 and vyn >= 0.0 and h > 0.0


@njit(inline="always", **INTEGRATOR_JIT)
def stance_step_end(xn, yn, vxn, vyn, h, t, ymin, floor_y):
    """The checks at the end (xn, yn, vxn, vyn) of one step of length h of any stance scheme (its event
    located, its lowest point in ``ymin``): returns (status, t + h, ymin), with the step's end in ymin
    too; status STANCE_GOES_ON, ST_NONFINITE or ST_FLOOR."""
    if yn < ymin:
        ymin = yn
    t += h
    status = STANCE_GOES_ON
    if not (math.isfinite(xn) and math.isfinite(yn) and math.isfinite(vxn) and math.isfinite(vyn)):
        status = ST_NONFINITE
    elif ymin < floor_y:
        status = ST_FLOOR
    return status, t, ymin


@njit(inline="always", **INTEGRATOR_JIT)
def stance_finish(xn, yn, vxn, vyn, axn, ayn, h, fired, t, phase, push, pperp, f_along, f_perp, to_kind, g0, d0,
                  g1, d1, ymin, t_mc, k, c, l0, m, g, floor_y, max_st):
    """The end of one step of :func:`stance` (its event located, its lowest point in ``ymin``): the new
    state, the phase change and the checks. Returns (status, x, y, vx, vy, ax, ay, t, phase, push,
    pperp, g0, d0, ymin, t_mc); status STANCE_GOES_ON, ST_OK (take-off) or the status that ends the run."""
    status, t, ymin = stance_step_end(xn, yn, vxn, vyn, h, t, ymin, floor_y)
    x, y, vx, vy, ax, ay = xn, yn, vxn, vyn, axn, ayn
    if status == STANCE_GOES_ON:
        if fired and phase != 0:
            status = ST_OK
        else:
            if fired:
                phase = 1
                push = f_along
                pperp = f_perp
                t_mc = t
                g0, d0, ax, ay = stance_event(to_kind, x, y, vx, vy, k, c, l0, m, g, push, pperp)
            else:
                g0 = g1
                d0 = d1
            if t > max_st:
                status = ST_NOLIFT
    return status, x, y, vx, vy, ax, ay, t, phase, push, pperp, g0, d0, ymin, t_mc


@njit(inline="always", **INTEGRATOR_JIT)
def stance_advance(x, y, vx, vy, ax, ay, xn, yn, vxn, vyn, h, t, phase, push, pperp, f_along, f_perp, to_kind,
                   g0, d0, ymin, t_mc, k, c, l0, m, g, floor_y, max_st):
    """One step of :func:`stance` after its DOP853 step of length h from (x, y, vx, vy) to
    (xn, yn, vxn, vyn): the event located if it fired in the step (:func:`_locate`), the lowest
    point, then :func:`stance_finish` (whose result it returns)."""
    kind, g1, d1, axn, ayn, fired = stance_step_event(xn, yn, vxn, vyn, phase, to_kind, k, c, l0, m, g, push, pperp)
    if fired:
        h, xn, yn, vxn, vyn, axn, ayn = _locate(kind, x, y, vx, vy, ax, ay, h, g0, d0, g1, d1, k, c, l0, m, g,
                                                push, pperp)
    # lowest COG point: vy crosses zero upwards inside this step. The Hermite root of vy is
    # accurate to ~1e-9 s and y is stationary there, so one RK step to it gives y_min.
    if lowest_point_in_step(vy, vyn, h):
        tv = hermite_root(h, vy, ay, vyn, ayn)
        ty = dop853_step(x, y, vx, vy, ax, ay, tv, k, c, l0, m, g, push, pperp)[1]
        if ty < ymin:
            ymin = ty
    return stance_finish(xn, yn, vxn, vyn, axn, ayn, h, fired, t, phase, push, pperp, f_along, f_perp, to_kind,
                         g0, d0, g1, d1, ymin, t_mc, k, c, l0, m, g, floor_y, max_st)


@njit(**INTEGRATOR_JIT)
def stance(x0, y0, vx0, vy0, k, c, l0, m, g, f_in, dt, takeoff_rule, floor_y, max_st, res, work, push_angle=0.0):
    """Integrate one stance from touchdown (foot at the origin) to take-off.

    ``res`` receives the take-off (layout ``TO_*``); ``work``: unused (the stages live in
    registers), kept for callers. ``push_angle`` (rad) turns the push-off forward from the leg's
    axis: f_in cos(angle) along the leg, f_in sin(angle) perpendicular to it (the fourth tactic's
    ``push_angle`` actuator; 0: the paper's push along the leg). Returns a status code.

    The acceleration at the current state is evaluated once and reused: it is the first stage of
    the next step, of a located event's step and of the lowest point's step, and the ``vy`` slope
    of the lowest point's Hermite root (each was a separate evaluation, with the same result).
    The stance is :func:`stance_begin`, then DOP853 steps of length dt, each followed by
    :func:`stance_advance` (a batch of runs takes the steps of several stances at once:
    :func:`dop853_lanes`).
    """
    x = x0
    y = y0
    vx = vx0
    vy = vy0
    t = 0.0
    ymin = y0
    t_mc = 0.0
    phase, push, pperp, f_along, f_perp, to_kind, g0, d0, ax, ay = stance_begin(x, y, vx, vy, k, c, l0, m, g, f_in,
                                                                              takeoff_rule, push_angle)
    while True:
        xn, yn, vxn, vyn = dop853_step(x, y, vx, vy, ax, ay, dt, k, c, l0, m, g, push, pperp)
        status, x, y, vx, vy, ax, ay, t, phase, push, pperp, g0, d0, ymin, t_mc = stance_advance(
            x, y, vx, vy, ax, ay, xn, yn, vxn, vyn, dt, t, phase, push, pperp, f_along, f_perp, to_kind, g0, d0,
            ymin, t_mc, k, c, l0, m, g, floor_y, max_st)
        if status != STANCE_GOES_ON:
            break
    if status != ST_OK:
        return status
    return stance_result(res, t, x, y, vx, vy, t_mc, ymin)


LANES = 4
"""Stances one :func:`dop853_lanes` call steps together (4 float64 per AVX2 instruction)."""
LANE_ROWS = 14
"""Input rows of :func:`dop853_lanes`: x, y, vx, vy, ax, ay, h, k, c, l0, m, g, push, pperp."""
LN_X, LN_Y, LN_VX, LN_VY, LN_AX, LN_AY, LN_H, LN_K, LN_C, LN_L0, LN_M, LN_G, LN_PUSH, LN_PPERP = range(LANE_ROWS)
LO_X, LO_Y, LO_VX, LO_VY, LO_AX, LO_AY, LO_L, LO_LD, LO_F = range(LANE_ROWS, LANE_ROWS + 9)
"""Output rows of :func:`dop853_lanes`: the step's end x, y, vx, vy and :func:`stance_accel` there
(ax, ay, the leg's length, its rate and its force)."""
LANE_BUF_ROWS = LANE_ROWS + 9
"""Rows of a lane buffer: inputs, then outputs."""


@njit(**INTEGRATOR_JIT)
def dop853_lanes(lanes):
    """:func:`dop853_core` for each of LANES stances at once, and :func:`stance_accel` at each step's
    end. ``lanes`` is a flat lane buffer of LANE_BUF_ROWS * LANES floats, row r of lane j at
    r * LANES + j: inputs in rows LN_*, outputs written to rows LO_*. Each lane's result is that of
    :func:`dop853_step` and :func:`stance_accel` at its end, bit for bit, for h > TINY_STEP.

    One loop over the lanes with no branch the compiler keeps, so that it becomes SIMD instructions.
    The row stride is the constant LANES, so the compiler sees that the output rows do not overlap the
    input rows. With a (rows, n) array it could not: it checked every pair of rows at run time, and
    past 4 output rows it gave up on SIMD instructions (measured: the step and the acceleration at its
    end, 9 output rows, ran 1.7 x slower per running step than the step alone; in this buffer the two
    together take about as long as the step alone did).

    Tried and measured no faster: two groups of 4 lanes in one loop iteration, written out so that their
    dependency chains interleave (so the step is not bound by its chain's latency)."""
    for j in range(LANES):
        k = lanes[LN_K * LANES + j]
        c = lanes[LN_C * LANES + j]
        l0 = lanes[LN_L0 * LANES + j]
        m = lanes[LN_M * LANES + j]
        g = lanes[LN_G * LANES + j]
        push = lanes[LN_PUSH * LANES + j]
        pperp = lanes[LN_PPERP * LANES + j]
        xn, yn, vxn, vyn = dop853_core(lanes[LN_X * LANES + j], lanes[LN_Y * LANES + j], lanes[LN_VX * LANES + j],
                                       lanes[LN_VY * LANES + j], lanes[LN_AX * LANES + j], lanes[LN_AY * LANES + j],
                                       lanes[LN_H * LANES + j], k, c, l0, m, g, push, pperp)
        axn, ayn, l, ld, f = stance_accel(xn, yn, vxn, vyn, k, c, l0, m, g, push, pperp)
        lanes[LO_X * LANES + j] = xn
        lanes[LO_Y * LANES + j] = yn
        lanes[LO_VX * LANES + j] = vxn
        lanes[LO_VY * LANES + j] = vyn
        lanes[LO_AX * LANES + j] = axn
        lanes[LO_AY * LANES + j] = ayn
        lanes[LO_L * LANES + j] = l
        lanes[LO_LD * LANES + j] = ld
        lanes[LO_F * LANES + j] = f


# --------------------------------------------------------------------------- cache guard
DEPENDENCY_STAMP = source_stamp(layout, indices, options, dop853, dynamics, dop853_steps)
"""Fingerprint of the sources this module's machine code depends on (:mod:`slip_env.model.jit`)."""


@njit(cache=True)
def dependency_stamp():
    return DEPENDENCY_STAMP


refresh_stale_cache(dependency_stamp, globals(), DEPENDENCY_STAMP)
