"""The stance's dynamics, for the compiled kernel's integrators: the acceleration of the point mass on
its leg (:func:`stance_accel`, the exact scheme's; :func:`stance_accel_dense`, the dense scheme's, the
same value to rounding) and the numba options of the stance integrator's functions.
"""

from __future__ import annotations

import math

from numba import njit

INTEGRATOR_JIT = dict(cache=True, error_model="numpy")
"""numba options of the stance integrator's functions: ``error_model="numpy"`` makes a division by
zero give inf/NaN (caught by the finiteness check after each step, status ``nonfinite``) instead
of raising ZeroDivisionError, which a parallel batch cannot report (numba issue #2811). The
arithmetic is the same IEEE operations either way."""


@njit(cache=True, inline="always")
def stance_accel(x, y, vx, vy, k, c, l0, m, g, push, pperp):
    """Acceleration in stance (foot at the origin); returns (ax, ay, l, l_dot, leg_force)."""
    l = math.sqrt(x * x + y * y)
    ld = (x * vx + y * vy) / l
    f = k * (l0 - l) - c * ld + push
    s = f / (l * m)
    if pperp == 0.0:
        return s * x, s * y - g, l, ld, f
    q = pperp / (l * m)  # a push-off perpendicular to the leg, forward (the fourth tactic's push_angle)
    return s * x + q * y, s * y - q * x - g, l, ld, f


@njit(cache=True, inline="always")
def stance_accel_dense(x, y, vx, vy, al, bk, cc, g):
    """:func:`stance_accel`'s (ax, ay) for the dense scheme, with al = (k L0 + f_push) / m, bk = k / m
    and cc = c / m: f / (l m) = al / l - bk - cc l' / l, where 1 / l = l / r^2 and l' / l = r.v / r^2.
    The same value to rounding, on a shorter chain of dependent operations than stance_accel's: the
    square root and the one division depend on the position only, and the velocity (the latest
    stage's result) enters through one multiply-add, not two divisions."""
    r2 = x * x + y * y
    l = math.sqrt(r2)
    q = 1.0 / r2
    s = l * (al * q) - (bk + (cc * q) * (x * vx + y * vy))
    return s * x, s * y - g
