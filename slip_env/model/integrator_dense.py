"""The dense stance scheme of the compiled kernel (``ModelOptions(stance_scheme="dense")``, off by
default): steps DENSE_STEP_FACTOR times as long, the events and the lowest point found on each
step's 7th-order dense output (``stance_dense``). Its step and interpolant are written out from the
tableau in :mod:`slip_env.model.dop853_steps`.
"""

from __future__ import annotations

import math

from numba import njit

from . import dop853, dop853_steps, dynamics, indices, integrator, layout, options
from .dop853_steps import dense_coefficients, dop853_step_stages
from .dynamics import INTEGRATOR_JIT, stance_accel_dense
from .jit import refresh_stale_cache, source_stamp
from .indices import ST_NOLIFT, ST_OK
from .integrator import (DENSE_EVENT_TOL_S, EV_MAXCOMP, EV_TAKEOFF_FORCE, EV_TAKEOFF_LEN, EV_VY, LANES, N_DENSE,
                         N_INTERP, STANCE_GOES_ON, hermite_root, leg_event, stance_result, stance_step_end)


# --------------------------------------------------------------------------- the dense scheme
@njit(**INTEGRATOR_JIT)
def _event_dense(kind, x, y, vx, vy, k, c, l0, m, g, push, al, bk, cc):
    """:func:`stance_event` with :func:`stance_accel_dense`'s acceleration: (g, dg/dt, ax, ay)."""
    ax, ay = stance_accel_dense(x, y, vx, vy, al, bk, cc, g)
    if kind == EV_VY:
        return vy, ay, ax, ay
    l = math.sqrt(x * x + y * y)
    ld = (x * vx + y * vy) / l
    return leg_event(kind, x, y, vx, vy, ax, ay, l, ld, k * (l0 - l) - c * ld + push, k, c, l0)


@njit(**INTEGRATOR_JIT)
def _dense_state(x, y, vx, vy, dense, theta):
    """The interpolant of :func:`dense_coefficients` at theta = t / h in [0, 1] (from the step's start
    (x, y, vx, vy)); theta = 0 and 1 give the step's ends."""
    rx = 0.0
    ry = 0.0
    rvx = 0.0
    rvy = 0.0
    for r in range(N_INTERP):
        i = N_INTERP - 1 - r
        rx += dense[4 * i]
        ry += dense[4 * i + 1]
        rvx += dense[4 * i + 2]
        rvy += dense[4 * i + 3]
        f = theta if r % 2 == 0 else 1.0 - theta
        rx *= f
        ry *= f
        rvx *= f
        rvy *= f
    return x + rx, y + ry, vx + rvx, vy + rvy


@njit(**INTEGRATOR_JIT)
def _dense_locate(kind, x, y, vx, vy, h, hb, g0, d0, g1, d1, dense, k, c, l0, m, g, push, al, bk, cc):
    """The event in [0, hb] of the step of size h (g0 < 0 <= g1 = g(hb), slopes d0, d1) on its dense
    output: Newton iteration on g(interpolant(tau)), started from the cubic Hermite root, with the
    slope dg/dt of the ODE at the interpolated state, until the correction is below
    DENSE_EVENT_TOL_S (bisection if an iterate leaves [0, hb]). Returns tau, the state there and the
    acceleration at that state."""
    tau = hermite_root(hb, g0, d0, g1, d1)
    lo = 0.0
    hi = hb
    ox, oy, ovx, ovy = _dense_state(x, y, vx, vy, dense, tau / h)
    gv, dg, oax, oay = _event_dense(kind, ox, oy, ovx, ovy, k, c, l0, m, g, push, al, bk, cc)
    for _ in range(60):
        if gv < 0.0:
            lo = tau
        else:
            hi = tau
        new = tau - gv / dg if dg != 0.0 else 0.5 * (lo + hi)
        if abs(new - tau) <= DENSE_EVENT_TOL_S:
            break
        if not (lo < new < hi):
            new = 0.5 * (lo + hi)
        tau = new
        ox, oy, ovx, ovy = _dense_state(x, y, vx, vy, dense, tau / h)
        gv, dg, oax, oay = _event_dense(kind, ox, oy, ovx, ovy, k, c, l0, m, g, push, al, bk, cc)
    return tau, ox, oy, ovx, ovy, oax, oay


@njit(**INTEGRATOR_JIT)
def _dense_max(kind, x, y, vx, vy, h, dense, k, c, l0, m, g, push, al, bk, cc):
    """(t, g(t)) at the maximum in (0, h) of an event function whose slope goes from > 0 to < 0
    over the step (bisection on the sign of its slope on the dense output, to ~1e-12 h)."""
    lo = 0.0
    hi = h
    gv = -1.0
    t = 0.5 * h
    for _ in range(40):
        t = 0.5 * (lo + hi)
        ox, oy, ovx, ovy = _dense_state(x, y, vx, vy, dense, t / h)
        gv, dg, _, _ = _event_dense(kind, ox, oy, ovx, ovy, k, c, l0, m, g, push, al, bk, cc)
        if dg > 0.0:
            lo = t
        else:
            hi = t
    return t, gv


@njit(**INTEGRATOR_JIT)
def _step_stages(x, y, vx, vy, ax, ay, h, al, bk, cc, g, kst):
    """:func:`dop853_step_stages` into ``kst[:4 N_STAGES]``, for :func:`stance_dense` (a call of its own,
    as before the lanes: inlined there, one run at a time was about 1.1 x slower)."""
    return dop853_step_stages(x, y, vx, vy, ax, ay, h, al, bk, cc, g, kst, 0, 1)


@njit(**INTEGRATOR_JIT)
def _coefficients(x, y, vx, vy, xn, yn, vxn, vyn, axn, ayn, h, al, bk, cc, g, kst, dense):
    """:func:`dense_coefficients` from ``kst`` into ``dense``, for :func:`stance_dense` (as
    :func:`_step_stages`)."""
    dense_coefficients(x, y, vx, vy, xn, yn, vxn, vyn, axn, ayn, h, al, bk, cc, g, kst, dense, 0, 0, 1)


@njit(inline="always", **INTEGRATOR_JIT)
def dense_begin(x, y, vx, vy, k, c, l0, m, g, f_in, takeoff_rule):
    """The start of :func:`stance_dense` at touchdown state (x, y, vx, vy): returns (phase, push, al,
    bk, cc, to_kind, g0, d0, ax, ay), as :func:`integrator.stance_begin` for the exact scheme, with
    :func:`stance_accel_dense`'s coefficients al = (k L0 + push) / m, bk = k / m and cc = c / m."""
    phase = 0
    push = 0.0
    to_kind = EV_TAKEOFF_LEN if takeoff_rule == 0 else EV_TAKEOFF_FORCE
    bk = k / m
    cc = c / m
    al = k * l0 / m
    g0, d0, ax, ay = _event_dense(EV_MAXCOMP, x, y, vx, vy, k, c, l0, m, g, push, al, bk, cc)
    if g0 >= 0.0:  # not compressing at touchdown: push from the start
        phase = 1
        push = f_in
        al = (k * l0 + push) / m
        g0, d0, ax, ay = _event_dense(to_kind, x, y, vx, vy, k, c, l0, m, g, push, al, bk, cc)
    return phase, push, al, bk, cc, to_kind, g0, d0, ax, ay


@njit(inline="always", **INTEGRATOR_JIT)
def dense_step_event(xn, yn, vxn, vyn, vy, phase, to_kind, d0, k, c, l0, m, g, push, al, bk, cc):
    """After a step of :func:`stance_dense` to (xn, yn, vxn, vyn): (kind, g1, d1, axn, ayn, fired, low,
    peaked): the phase's event function at the step's end and the acceleration there; fired: the
    event happened in the step; low: vy crossed zero upwards in it (vy: at its start); peaked: the
    take-off function has a maximum inside the step. The step needs its dense output if any of the
    three holds (:func:`dense_step_located`)."""
    kind = EV_MAXCOMP if phase == 0 else to_kind
    g1, d1, axn, ayn = _event_dense(kind, xn, yn, vxn, vyn, k, c, l0, m, g, push, al, bk, cc)
    fired = g1 >= 0.0
    low = vy < 0.0 and vyn >= 0.0
    peaked = not fired and kind != EV_MAXCOMP and d0 > 0.0 and d1 < 0.0
    return kind, g1, d1, axn, ayn, fired, low, peaked


@njit(**INTEGRATOR_JIT)
def dense_step_located(kind, x, y, vx, vy, ax, ay, xn, yn, vxn, vyn, axn, ayn, h, g0, d0, g1, d1, fired, low, peaked,
                       ymin, k, c, l0, m, g, push, al, bk, cc, dense):
    """The part of a step of :func:`stance_dense` that needs its dense output (:func:`dense_coefficients`'s
    ``dense``): a take-off at the take-off function's maximum inside the step, the located event, the
    lowest point. Returns (h, xn, yn, vxn, vyn, axn, ayn, fired, ymin): the step cut at the event if it
    fired."""
    hb = h
    gb = g1
    db = d1
    if peaked:
        # the take-off function has a maximum inside the step: a take-off that the step's ends do
        # not see (the leg reaches L0 and is compressed again) is found on the dense output
        tm, gm = _dense_max(kind, x, y, vx, vy, h, dense, k, c, l0, m, g, push, al, bk, cc)
        if gm >= 0.0:
            fired = True
            hb = tm
            gb = gm
            db = 0.0
    if fired:
        tau, xe, ye, vxe, vye, axe, aye = _dense_locate(kind, x, y, vx, vy, h, hb, g0, d0, gb, db, dense,
                                                        k, c, l0, m, g, push, al, bk, cc)
        # lowest COG point before the event: vy crosses zero upwards in [0, tau]
        if vy < 0.0 and vye >= 0.0 and tau > 0.0:
            tv = hermite_root(tau, vy, ay, vye, aye)
            ty = _dense_state(x, y, vx, vy, dense, tv / h)[1]
            if ty < ymin:
                ymin = ty
        return tau, xe, ye, vxe, vye, axe, aye, fired, ymin
    if low:
        # y is stationary where vy = 0, so the Hermite root of vy (~1e-9 s) is accurate enough
        tv = hermite_root(h, vy, ay, vyn, ayn)
        ty = _dense_state(x, y, vx, vy, dense, tv / h)[1]
        if ty < ymin:
            ymin = ty
    return h, xn, yn, vxn, vyn, axn, ayn, fired, ymin


@njit(inline="always", **INTEGRATOR_JIT)
def dense_step_end(xn, yn, vxn, vyn, axn, ayn, h, t, fired, phase, push, al, g0, d0, g1, d1, ymin, t_mc,
                   k, c, l0, m, g, f_in, to_kind, bk, cc, floor_y, max_st):
    """The end of a step of :func:`stance_dense` (its event located, its lowest point in ``ymin``):
    returns (status, t, phase, push, al, g0, d0, ax, ay, ymin, t_mc), the new step's start; status
    STANCE_GOES_ON, ST_OK (take-off: the state is the step's end), or the status that ends the run."""
    status, t, ymin = stance_step_end(xn, yn, vxn, vyn, h, t, ymin, floor_y)
    ax = axn
    ay = ayn
    if status == STANCE_GOES_ON:
        if fired:
            if phase == 0:
                phase = 1
                push = f_in
                al = (k * l0 + push) / m
                t_mc = t
                g0, d0, ax, ay = _event_dense(to_kind, xn, yn, vxn, vyn, k, c, l0, m, g, push, al, bk, cc)
            else:
                status = ST_OK
        else:
            g0 = g1
            d0 = d1
        if status == STANCE_GOES_ON and t > max_st:
            status = ST_NOLIFT
    return status, t, phase, push, al, g0, d0, ax, ay, ymin, t_mc


@njit(**INTEGRATOR_JIT)
def stance_dense(x0, y0, vx0, vy0, k, c, l0, m, g, f_in, dt, takeoff_rule, floor_y, max_st, res, work):
    """:func:`stance` with the dense scheme (``ModelOptions.stance_scheme = "dense"``): DOP853 steps of
    ``dt`` (the caller passes DENSE_STEP_FACTOR times the exact scheme's step); a step in which an
    event fires, or vy crosses zero upwards (the lowest COG point), gets its 7th-order dense output
    (three more stages), on which the event or the lowest point is found without further steps. A
    take-off inside a step whose ends both have the leg shorter than L0 (the leg's length has a
    maximum inside the step, :func:`_dense_max`) is found too; the exact scheme sees only the ends.
    Same arguments, ``res`` and statuses as :func:`stance`; ``work`` is (WORK_ROWS, 4) scratch.
    Its steps are :func:`dense_begin`, then :func:`dop853_step_stages`, :func:`dense_step_event`,
    :func:`dense_step_located` when the step needs its dense output, and :func:`dense_step_end`,
    which ``kernel.run_group`` also runs, LANES stances at a time (:func:`dense_lanes`)."""
    flat = work.reshape(-1)
    kst = flat[:4 * N_DENSE]
    dense = flat[4 * N_DENSE:]
    x = x0
    y = y0
    vx = vx0
    vy = vy0
    t = 0.0
    ymin = y0
    t_mc = 0.0
    phase, push, al, bk, cc, to_kind, g0, d0, ax, ay = dense_begin(x, y, vx, vy, k, c, l0, m, g, f_in, takeoff_rule)
    while True:
        h = dt
        xn, yn, vxn, vyn = _step_stages(x, y, vx, vy, ax, ay, h, al, bk, cc, g, kst)
        kind, g1, d1, axn, ayn, fired, low, peaked = dense_step_event(xn, yn, vxn, vyn, vy, phase, to_kind, d0,
                                                                      k, c, l0, m, g, push, al, bk, cc)
        if fired or low or peaked:
            _coefficients(x, y, vx, vy, xn, yn, vxn, vyn, axn, ayn, h, al, bk, cc, g, kst, dense)
            h, xn, yn, vxn, vyn, axn, ayn, fired, ymin = dense_step_located(
                kind, x, y, vx, vy, ax, ay, xn, yn, vxn, vyn, axn, ayn, h, g0, d0, g1, d1, fired, low, peaked,
                ymin, k, c, l0, m, g, push, al, bk, cc, dense)
        status, t, phase, push, al, g0, d0, ax, ay, ymin, t_mc = dense_step_end(
            xn, yn, vxn, vyn, axn, ayn, h, t, fired, phase, push, al, g0, d0, g1, d1, ymin, t_mc,
            k, c, l0, m, g, f_in, to_kind, bk, cc, floor_y, max_st)
        x, y, vx, vy = xn, yn, vxn, vyn
        if status == ST_OK:
            break
        if status != STANCE_GOES_ON:
            return status
    return stance_result(res, t, x, y, vx, vy, t_mc, ymin)


DENSE_IN_ROWS = 11
"""Input rows of :func:`dense_lanes`: x, y, vx, vy, ax, ay, h, al, bk, cc, g."""
DN_X, DN_Y, DN_VX, DN_VY, DN_AX, DN_AY, DN_H, DN_AL, DN_BK, DN_CC, DN_G = range(DENSE_IN_ROWS)
DO_X, DO_Y, DO_VX, DO_VY = range(DENSE_IN_ROWS, DENSE_IN_ROWS + 4)
"""Output rows of :func:`dense_lanes`: the step's end x, y, vx, vy."""
DENSE_KST_ROW = DENSE_IN_ROWS + 4
"""First of the 4 * N_DENSE rows in which :func:`dense_lanes` leaves each step's stages."""
DENSE_COEF_ROW = DENSE_KST_ROW + 4 * N_DENSE
"""First of the 4 * N_INTERP rows in which :func:`dense_lanes` leaves each step's dense output."""
DENSE_BUF_ROWS = DENSE_COEF_ROW + 4 * N_INTERP
"""Rows of a dense lane buffer."""


@njit(**INTEGRATOR_JIT)
def dense_lanes(lanes):
    """:func:`dop853_step_stages`, then :func:`dense_coefficients` with :func:`stance_accel_dense` at the
    step's end, for each of LANES stances of the dense scheme at once. ``lanes`` is a flat buffer of
    DENSE_BUF_ROWS * LANES floats, row r of lane j at r * LANES + j (as for ``integrator.dop853_lanes``):
    inputs in rows DN_*, the step's end written to rows DO_*, its stages from row DENSE_KST_ROW on,
    its dense output from row DENSE_COEF_ROW on (:func:`lane_dense` copies a lane's out). Each lane's
    results are those of the two functions, bit for bit. The dense output is computed for every step,
    though a stance needs it for about 3 of its 8 steps: in the SIMD loop that costs less than one
    lane's dense output alone."""
    for j in range(LANES):
        x = lanes[DN_X * LANES + j]
        y = lanes[DN_Y * LANES + j]
        vx = lanes[DN_VX * LANES + j]
        vy = lanes[DN_VY * LANES + j]
        h = lanes[DN_H * LANES + j]
        al = lanes[DN_AL * LANES + j]
        bk = lanes[DN_BK * LANES + j]
        cc = lanes[DN_CC * LANES + j]
        g = lanes[DN_G * LANES + j]
        xn, yn, vxn, vyn = dop853_step_stages(x, y, vx, vy, lanes[DN_AX * LANES + j], lanes[DN_AY * LANES + j], h,
                                              al, bk, cc, g, lanes, DENSE_KST_ROW * LANES + j, LANES)
        axn, ayn = stance_accel_dense(xn, yn, vxn, vyn, al, bk, cc, g)
        dense_coefficients(x, y, vx, vy, xn, yn, vxn, vyn, axn, ayn, h, al, bk, cc, g, lanes, lanes,
                           DENSE_KST_ROW * LANES + j, DENSE_COEF_ROW * LANES + j, LANES)
        lanes[DO_X * LANES + j] = xn
        lanes[DO_Y * LANES + j] = yn
        lanes[DO_VX * LANES + j] = vxn
        lanes[DO_VY * LANES + j] = vyn


@njit(**INTEGRATOR_JIT)
def lane_dense(lanes, j, dense):
    """Lane ``j``'s dense output of :func:`dense_lanes`'s last step into ``dense[:4 N_INTERP]``, as
    :func:`dense_coefficients` leaves it with od = 0, s = 1."""
    for i in range(4 * N_INTERP):
        dense[i] = lanes[(DENSE_COEF_ROW + i) * LANES + j]


# --------------------------------------------------------------------------- cache guard
DEPENDENCY_STAMP = source_stamp(layout, indices, options, dop853, dynamics, dop853_steps, integrator)
"""Fingerprint of the sources this module's machine code depends on (:mod:`slip_env.model.jit`)."""


@njit(cache=True)
def dependency_stamp():
    return DEPENDENCY_STAMP


refresh_stale_cache(dependency_stamp, globals(), DEPENDENCY_STAMP)
