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
from .indices import ST_NOLIFT
from .integrator import (DENSE_EVENT_TOL_S, EV_MAXCOMP, EV_TAKEOFF_FORCE, EV_TAKEOFF_LEN, EV_VY, N_DENSE, N_INTERP,
                         STANCE_GOES_ON, hermite_root, leg_event, stance_result, stance_step_end)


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
def stance_dense(x0, y0, vx0, vy0, k, c, l0, m, g, f_in, dt, takeoff_rule, floor_y, max_st, res, work):
    """:func:`stance` with the dense scheme (``ModelOptions.stance_scheme = "dense"``): DOP853 steps of
    ``dt`` (the caller passes DENSE_STEP_FACTOR times the exact scheme's step); a step in which an
    event fires, or vy crosses zero upwards (the lowest COG point), gets its 7th-order dense output
    (three more stages), on which the event or the lowest point is found without further steps. A
    take-off inside a step whose ends both have the leg shorter than L0 (the leg's length has a
    maximum inside the step, :func:`_dense_max`) is found too; the exact scheme sees only the ends.
    Same arguments, ``res`` and statuses as :func:`stance`; ``work`` is (WORK_ROWS, 4) scratch."""
    flat = work.reshape(-1)
    kst = flat[:4 * N_DENSE]
    dense = flat[4 * N_DENSE:]
    x = x0
    y = y0
    vx = vx0
    vy = vy0
    t = 0.0
    phase = 0
    push = 0.0
    ymin = y0
    t_mc = 0.0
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
    while True:
        kind = EV_MAXCOMP if phase == 0 else to_kind
        h = dt
        xn, yn, vxn, vyn = dop853_step_stages(x, y, vx, vy, ax, ay, h, al, bk, cc, g, kst)
        g1, d1, axn, ayn = _event_dense(kind, xn, yn, vxn, vyn, k, c, l0, m, g, push, al, bk, cc)
        fired = g1 >= 0.0
        low = vy < 0.0 and vyn >= 0.0
        hb = h
        gb = g1
        db = d1
        have_dense = False
        if not fired and kind != EV_MAXCOMP and d0 > 0.0 and d1 < 0.0:
            # the take-off function has a maximum inside the step: a take-off that the step's ends do
            # not see (the leg reaches L0 and is compressed again) is found on the dense output
            dense_coefficients(x, y, vx, vy, xn, yn, vxn, vyn, axn, ayn, h, al, bk, cc, g, kst, dense)
            have_dense = True
            tm, gm = _dense_max(kind, x, y, vx, vy, h, dense, k, c, l0, m, g, push, al, bk, cc)
            if gm >= 0.0:
                fired = True
                hb = tm
                gb = gm
                db = 0.0
        if (fired or low) and not have_dense:
            dense_coefficients(x, y, vx, vy, xn, yn, vxn, vyn, axn, ayn, h, al, bk, cc, g, kst, dense)
        if fired:
            tau, xe, ye, vxe, vye, axe, aye = _dense_locate(kind, x, y, vx, vy, h, hb, g0, d0, gb, db, dense,
                                                            k, c, l0, m, g, push, al, bk, cc)
            # lowest COG point before the event: vy crosses zero upwards in [0, tau]
            if vy < 0.0 and vye >= 0.0 and tau > 0.0:
                tv = hermite_root(tau, vy, ay, vye, aye)
                ty = _dense_state(x, y, vx, vy, dense, tv / h)[1]
                if ty < ymin:
                    ymin = ty
            h = tau
            xn, yn, vxn, vyn, axn, ayn = xe, ye, vxe, vye, axe, aye
        elif low:
            # y is stationary where vy = 0, so the Hermite root of vy (~1e-9 s) is accurate enough
            tv = hermite_root(h, vy, ay, vyn, ayn)
            ty = _dense_state(x, y, vx, vy, dense, tv / h)[1]
            if ty < ymin:
                ymin = ty
        status, t, ymin = stance_step_end(xn, yn, vxn, vyn, h, t, ymin, floor_y)
        x, y, vx, vy, ax, ay = xn, yn, vxn, vyn, axn, ayn
        if status != STANCE_GOES_ON:
            return status
        if fired:
            if phase == 0:
                phase = 1
                push = f_in
                al = (k * l0 + push) / m
                t_mc = t
                g0, d0, ax, ay = _event_dense(to_kind, x, y, vx, vy, k, c, l0, m, g, push, al, bk, cc)
            else:
                break
        else:
            g0 = g1
            d0 = d1
        if t > max_st:
            return ST_NOLIFT
    return stance_result(res, t, x, y, vx, vy, t_mc, ymin)


# --------------------------------------------------------------------------- cache guard
DEPENDENCY_STAMP = source_stamp(layout, indices, options, dop853, dynamics, dop853_steps, integrator)
"""Fingerprint of the sources this module's machine code depends on (:mod:`slip_env.model.jit`)."""


@njit(cache=True)
def dependency_stamp():
    return DEPENDENCY_STAMP


refresh_stale_cache(dependency_stamp, globals(), DEPENDENCY_STAMP)
