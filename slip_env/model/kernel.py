"""Compiled (numba) kernel of the SLIP + motion-tactics model: the fast integrator.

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
  falls on a step boundary. The step is spelled out with the constant tableau (``_dop853``, the
  same operations as the loop of ``rk_step``) and the acceleration at the current state is
  evaluated once per state (issue 13: the results are those of the loop, bit for bit).
* Option ``stance_scheme="dense"`` (off by default): steps DENSE_STEP_FACTOR times as long, the
  events and the lowest point found on each step's 7th-order dense output (``stance_dense``).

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
from scipy.integrate._ivp import dop853_coefficients as _dop853_coef

from . import layout, options
from .jit import announce_compilation, refresh_stale_cache, source_stamp
from .layout import *  # noqa: F401,F403  (the P_, S_, R_, U_, TD_, TO_ and ST_ constants)
from .options import MIN_STEP_S

# --------------------------------------------------------------------------- tableau
N_STAGES = DOP853.n_stages
"""Stages of the 8th-order Dormand-Prince step (12; SciPy's DOP853 tableau)."""
RK_A = np.ascontiguousarray(DOP853.A, dtype=np.float64)
RK_B = np.ascontiguousarray(DOP853.B, dtype=np.float64)
RK_C = np.ascontiguousarray(DOP853.C, dtype=np.float64)
N_DENSE = _dop853_coef.N_STAGES_EXTENDED
"""Stages of DOP853 with its dense output (16: the 12 of the step, the derivative at its end, 3 more)."""
DENSE_A = np.ascontiguousarray(_dop853_coef.A, dtype=np.float64)
DENSE_D = np.ascontiguousarray(_dop853_coef.D, dtype=np.float64)
N_INTERP = _dop853_coef.INTERPOLATOR_POWER
"""Coefficients of the 7th-order interpolant, per component (SciPy's ``Dop853DenseOutput``)."""
WORK_ROWS = N_DENSE + N_INTERP
"""Rows (of 4) of :func:`stance`'s scratch ``work``: the dense scheme's stages and interpolant."""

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
:func:`_dop853` hands such steps (in practice a located event at tau = 0) to that loop."""


@njit(**INTEGRATOR_JIT)
def _dop853(x, y, vx, vy, ax, ay, h, k, c, l0, m, g, push, pperp):
    """:func:`rk_step` unrolled: one DOP853 step of size h from (x, y, vx, vy), whose acceleration
    (ax, ay) (the first stage) the caller has; returns the new (x, y, vx, vy).

    The same IEEE operations in the same order as the loop (bit for bit: tests/test_kernel_speed.py),
    with the tableau's zero entries of A skipped at compile time instead of at run time and the
    stages in registers instead of a (12, 4) array.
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
    # stage 1 (c = 0.0526002): the nonzero A[1, j] of the tableau, j in order
    a0 = h * 0.05260015195876773
    x1 = x + a0 * vx
    y1 = y + a0 * vy
    vx1 = vx + a0 * ax
    vy1 = vy + a0 * ay
    ax1, ay1, _, _, _ = stance_accel(x1, y1, vx1, vy1, k, c, l0, m, g, push, pperp)
    # stage 2 (c = 0.0789002): the nonzero A[2, j] of the tableau, j in order
    a0 = h * 0.0197250569845379
    a1 = h * 0.0591751709536137
    x2 = x + a0 * vx + a1 * vx1
    y2 = y + a0 * vy + a1 * vy1
    vx2 = vx + a0 * ax + a1 * ax1
    vy2 = vy + a0 * ay + a1 * ay1
    ax2, ay2, _, _, _ = stance_accel(x2, y2, vx2, vy2, k, c, l0, m, g, push, pperp)
    # stage 3 (c = 0.11835): the nonzero A[3, j] of the tableau, j in order
    a0 = h * 0.02958758547680685
    a2 = h * 0.08876275643042054
    x3 = x + a0 * vx + a2 * vx2
    y3 = y + a0 * vy + a2 * vy2
    vx3 = vx + a0 * ax + a2 * ax2
    vy3 = vy + a0 * ay + a2 * ay2
    ax3, ay3, _, _, _ = stance_accel(x3, y3, vx3, vy3, k, c, l0, m, g, push, pperp)
    # stage 4 (c = 0.28165): the nonzero A[4, j] of the tableau, j in order
    a0 = h * 0.2413651341592667
    a2 = h * -0.8845494793282861
    a3 = h * 0.924834003261792
    x4 = x + a0 * vx + a2 * vx2 + a3 * vx3
    y4 = y + a0 * vy + a2 * vy2 + a3 * vy3
    vx4 = vx + a0 * ax + a2 * ax2 + a3 * ax3
    vy4 = vy + a0 * ay + a2 * ay2 + a3 * ay3
    ax4, ay4, _, _, _ = stance_accel(x4, y4, vx4, vy4, k, c, l0, m, g, push, pperp)
    # stage 5 (c = 0.333333): the nonzero A[5, j] of the tableau, j in order
    a0 = h * 0.037037037037037035
    a3 = h * 0.17082860872947386
    a4 = h * 0.12546768756682242
    x5 = x + a0 * vx + a3 * vx3 + a4 * vx4
    y5 = y + a0 * vy + a3 * vy3 + a4 * vy4
    vx5 = vx + a0 * ax + a3 * ax3 + a4 * ax4
    vy5 = vy + a0 * ay + a3 * ay3 + a4 * ay4
    ax5, ay5, _, _, _ = stance_accel(x5, y5, vx5, vy5, k, c, l0, m, g, push, pperp)
    # stage 6 (c = 0.25): the nonzero A[6, j] of the tableau, j in order
    a0 = h * 0.037109375
    a3 = h * 0.17025221101954405
    a4 = h * 0.06021653898045596
    a5 = h * -0.017578125
    x6 = x + a0 * vx + a3 * vx3 + a4 * vx4 + a5 * vx5
    y6 = y + a0 * vy + a3 * vy3 + a4 * vy4 + a5 * vy5
    vx6 = vx + a0 * ax + a3 * ax3 + a4 * ax4 + a5 * ax5
    vy6 = vy + a0 * ay + a3 * ay3 + a4 * ay4 + a5 * ay5
    ax6, ay6, _, _, _ = stance_accel(x6, y6, vx6, vy6, k, c, l0, m, g, push, pperp)
    # stage 7 (c = 0.307692): the nonzero A[7, j] of the tableau, j in order
    a0 = h * 0.03709200011850479
    a3 = h * 0.17038392571223998
    a4 = h * 0.10726203044637328
    a5 = h * -0.015319437748624402
    a6 = h * 0.008273789163814023
    x7 = x + a0 * vx + a3 * vx3 + a4 * vx4 + a5 * vx5 + a6 * vx6
    y7 = y + a0 * vy + a3 * vy3 + a4 * vy4 + a5 * vy5 + a6 * vy6
    vx7 = vx + a0 * ax + a3 * ax3 + a4 * ax4 + a5 * ax5 + a6 * ax6
    vy7 = vy + a0 * ay + a3 * ay3 + a4 * ay4 + a5 * ay5 + a6 * ay6
    ax7, ay7, _, _, _ = stance_accel(x7, y7, vx7, vy7, k, c, l0, m, g, push, pperp)
    # stage 8 (c = 0.651282): the nonzero A[8, j] of the tableau, j in order
    a0 = h * 0.6241109587160757
    a3 = h * -3.3608926294469414
    a4 = h * -0.868219346841726
    a5 = h * 27.59209969944671
    a6 = h * 20.154067550477894
    a7 = h * -43.48988418106996
    x8 = x + a0 * vx + a3 * vx3 + a4 * vx4 + a5 * vx5 + a6 * vx6 + a7 * vx7
    y8 = y + a0 * vy + a3 * vy3 + a4 * vy4 + a5 * vy5 + a6 * vy6 + a7 * vy7
    vx8 = vx + a0 * ax + a3 * ax3 + a4 * ax4 + a5 * ax5 + a6 * ax6 + a7 * ax7
    vy8 = vy + a0 * ay + a3 * ay3 + a4 * ay4 + a5 * ay5 + a6 * ay6 + a7 * ay7
    ax8, ay8, _, _, _ = stance_accel(x8, y8, vx8, vy8, k, c, l0, m, g, push, pperp)
    # stage 9 (c = 0.6): the nonzero A[9, j] of the tableau, j in order
    a0 = h * 0.47766253643826434
    a3 = h * -2.4881146199716677
    a4 = h * -0.590290826836843
    a5 = h * 21.230051448181193
    a6 = h * 15.279233632882423
    a7 = h * -33.28821096898486
    a8 = h * -0.020331201708508627
    x9 = x + a0 * vx + a3 * vx3 + a4 * vx4 + a5 * vx5 + a6 * vx6 + a7 * vx7 + a8 * vx8
    y9 = y + a0 * vy + a3 * vy3 + a4 * vy4 + a5 * vy5 + a6 * vy6 + a7 * vy7 + a8 * vy8
    vx9 = vx + a0 * ax + a3 * ax3 + a4 * ax4 + a5 * ax5 + a6 * ax6 + a7 * ax7 + a8 * ax8
    vy9 = vy + a0 * ay + a3 * ay3 + a4 * ay4 + a5 * ay5 + a6 * ay6 + a7 * ay7 + a8 * ay8
    ax9, ay9, _, _, _ = stance_accel(x9, y9, vx9, vy9, k, c, l0, m, g, push, pperp)
    # stage 10 (c = 0.857143): the nonzero A[10, j] of the tableau, j in order
    a0 = h * -0.9371424300859873
    a3 = h * 5.186372428844064
    a4 = h * 1.0914373489967295
    a5 = h * -8.149787010746927
    a6 = h * -18.52006565999696
    a7 = h * 22.739487099350505
    a8 = h * 2.4936055526796523
    a9 = h * -3.0467644718982196
    x10 = x + a0 * vx + a3 * vx3 + a4 * vx4 + a5 * vx5 + a6 * vx6 + a7 * vx7 + a8 * vx8 + a9 * vx9
    y10 = y + a0 * vy + a3 * vy3 + a4 * vy4 + a5 * vy5 + a6 * vy6 + a7 * vy7 + a8 * vy8 + a9 * vy9
    vx10 = vx + a0 * ax + a3 * ax3 + a4 * ax4 + a5 * ax5 + a6 * ax6 + a7 * ax7 + a8 * ax8 + a9 * ax9
    vy10 = vy + a0 * ay + a3 * ay3 + a4 * ay4 + a5 * ay5 + a6 * ay6 + a7 * ay7 + a8 * ay8 + a9 * ay9
    ax10, ay10, _, _, _ = stance_accel(x10, y10, vx10, vy10, k, c, l0, m, g, push, pperp)
    # stage 11 (c = 1): the nonzero A[11, j] of the tableau, j in order
    a0 = h * 2.273310147516538
    a3 = h * -10.53449546673725
    a4 = h * -2.0008720582248625
    a5 = h * -17.9589318631188
    a6 = h * 27.94888452941996
    a7 = h * -2.8589982771350235
    a8 = h * -8.87285693353063
    a9 = h * 12.360567175794303
    a10 = h * 0.6433927460157636
    x11 = x + a0 * vx + a3 * vx3 + a4 * vx4 + a5 * vx5 + a6 * vx6 + a7 * vx7 + a8 * vx8 + a9 * vx9 + a10 * vx10
    y11 = y + a0 * vy + a3 * vy3 + a4 * vy4 + a5 * vy5 + a6 * vy6 + a7 * vy7 + a8 * vy8 + a9 * vy9 + a10 * vy10
    vx11 = vx + a0 * ax + a3 * ax3 + a4 * ax4 + a5 * ax5 + a6 * ax6 + a7 * ax7 + a8 * ax8 + a9 * ax9 + a10 * ax10
    vy11 = vy + a0 * ay + a3 * ay3 + a4 * ay4 + a5 * ay5 + a6 * ay6 + a7 * ay7 + a8 * ay8 + a9 * ay9 + a10 * ay10
    ax11, ay11, _, _, _ = stance_accel(x11, y11, vx11, vy11, k, c, l0, m, g, push, pperp)
    # s + h * sum_i B_i k_i: every term in order from 0.0, the zero weights too (as rk_step's loop)
    xn = x + h * (0.0 + 0.054293734116568765 * vx + 0.0 * vx1 + 0.0 * vx2 + 0.0 * vx3 + 0.0 * vx4
                  + 4.450312892752409 * vx5 + 1.8915178993145003 * vx6 + -5.801203960010585 * vx7
                  + 0.3111643669578199 * vx8 + -0.1521609496625161 * vx9 + 0.20136540080403034 * vx10
                  + 0.04471061572777259 * vx11)
    yn = y + h * (0.0 + 0.054293734116568765 * vy + 0.0 * vy1 + 0.0 * vy2 + 0.0 * vy3 + 0.0 * vy4
                  + 4.450312892752409 * vy5 + 1.8915178993145003 * vy6 + -5.801203960010585 * vy7
                  + 0.3111643669578199 * vy8 + -0.1521609496625161 * vy9 + 0.20136540080403034 * vy10
                  + 0.04471061572777259 * vy11)
    vxn = vx + h * (0.0 + 0.054293734116568765 * ax + 0.0 * ax1 + 0.0 * ax2 + 0.0 * ax3 + 0.0 * ax4
                    + 4.450312892752409 * ax5 + 1.8915178993145003 * ax6 + -5.801203960010585 * ax7
                    + 0.3111643669578199 * ax8 + -0.1521609496625161 * ax9 + 0.20136540080403034 * ax10
                    + 0.04471061572777259 * ax11)
    vyn = vy + h * (0.0 + 0.054293734116568765 * ay + 0.0 * ay1 + 0.0 * ay2 + 0.0 * ay3 + 0.0 * ay4
                    + 4.450312892752409 * ay5 + 1.8915178993145003 * ay6 + -5.801203960010585 * ay7
                    + 0.3111643669578199 * ay8 + -0.1521609496625161 * ay9 + 0.20136540080403034 * ay10
                    + 0.04471061572777259 * ay11)
    return xn, yn, vxn, vyn



# event kinds
EV_MAXCOMP, EV_TAKEOFF_LEN, EV_TAKEOFF_FORCE, EV_VY = 0, 1, 2, 3


@njit(**INTEGRATOR_JIT)
def _event(kind, x, y, vx, vy, k, c, l0, m, g, push, pperp):
    """(g, dg/dt, ax, ay) at state (x, y, vx, vy): :func:`event_value` and the acceleration there."""
    ax, ay, l, ld, f = stance_accel(x, y, vx, vy, k, c, l0, m, g, push, pperp)
    if kind == EV_VY:
        return vy, ay, ax, ay
    ldd = (vx * vx + vy * vy + x * ax + y * ay) / l - ld * ld / l
    if kind == EV_MAXCOMP:
        return ld, ldd, ax, ay
    g_len = l - l0
    if kind == EV_TAKEOFF_LEN:
        return g_len, ld, ax, ay
    # force rule: first of zero leg force (g = -f >= 0) and l = L0
    g_f = -f
    if g_f > g_len:
        return g_f, k * ld + c * ldd, ax, ay
    return g_len, ld, ax, ay


@njit(**INTEGRATOR_JIT)
def event_value(kind, s, k, c, l0, m, g, push, pperp):
    """(g, dg/dt) of an event function at state s; the event fires when g crosses 0 upwards."""
    gv, dg, _, _ = _event(kind, s[0], s[1], s[2], s[3], k, c, l0, m, g, push, pperp)
    return gv, dg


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
def _nudge(x, y, vx, vy, a1x, a1y, d, k, c, l0, m, g, push, pperp):
    """:func:`rk4_nudge` from (x, y, vx, vy), whose acceleration (a1x, a1y) the caller has."""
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
def rk4_nudge(s, d, k, c, l0, m, g, push, pperp):
    """Advance s in place by a tiny time d (|d| << dt) with one classical RK4 step."""
    a1x, a1y, _, _, _ = stance_accel(s[0], s[1], s[2], s[3], k, c, l0, m, g, push, pperp)
    s[0], s[1], s[2], s[3] = _nudge(s[0], s[1], s[2], s[3], a1x, a1y, d, k, c, l0, m, g, push, pperp)


@njit(**INTEGRATOR_JIT)
def _locate(kind, x, y, vx, vy, ax, ay, h, g0, d0, g1, d1, k, c, l0, m, g, push, pperp):
    """:func:`locate_event` from (x, y, vx, vy) with acceleration (ax, ay): returns tau, the state
    there and the acceleration at that state (the event function's last evaluation)."""
    tau = _hermite_root(h, g0, d0, g1, d1)
    ox, oy, ovx, ovy = _dop853(x, y, vx, vy, ax, ay, tau, k, c, l0, m, g, push, pperp)
    oax = 0.0
    oay = 0.0
    for _ in range(6):
        gv, dg, oax, oay = _event(kind, ox, oy, ovx, ovy, k, c, l0, m, g, push, pperp)
        if dg == 0.0:
            break
        d = -gv / dg
        if abs(d) <= 1e-13:
            return tau, ox, oy, ovx, ovy, oax, oay
        if tau + d < 0.0 or tau + d > h or abs(d) > 1e-3 * h:
            break
        ox, oy, ovx, ovy = _nudge(ox, oy, ovx, ovy, oax, oay, d, k, c, l0, m, g, push, pperp)
        tau += d
    lo = 0.0
    hi = h
    for _ in range(60):
        ox, oy, ovx, ovy = _dop853(x, y, vx, vy, ax, ay, tau, k, c, l0, m, g, push, pperp)
        gv, dg, oax, oay = _event(kind, ox, oy, ovx, ovy, k, c, l0, m, g, push, pperp)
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


@njit(**INTEGRATOR_JIT)
def locate_event(kind, s, h, g0, d0, g1, d1, kst, out, k, c, l0, m, g, push, pperp):
    """Length tau in [0, h] of the step from s at which the event function is 0; ``out`` holds
    the state there (``kst``: unused, kept for callers).

    One DOP853 step to the cubic Hermite root (accurate to ~1e-6 s), then Newton corrections
    applied as RK4 micro-steps of the correction's length (local error ~ (omega d)^5, below
    1e-20 for d ~ 1e-6 s), until the correction is below 1e-13 s. Falls back to Newton with
    full steps, safeguarded by bisection, if a correction leaves [0, h].
    """
    ax, ay, _, _, _ = stance_accel(s[0], s[1], s[2], s[3], k, c, l0, m, g, push, pperp)
    tau, out[0], out[1], out[2], out[3], _, _ = _locate(kind, s[0], s[1], s[2], s[3], ax, ay, h, g0, d0, g1, d1,
                                                        k, c, l0, m, g, push, pperp)
    return tau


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
    """
    x = x0
    y = y0
    vx = vx0
    vy = vy0
    t = 0.0
    phase = 0
    push = 0.0
    pperp = 0.0
    f_along = f_in
    f_perp = 0.0
    if push_angle != 0.0:
        f_along = f_in * math.cos(push_angle)
        f_perp = f_in * math.sin(push_angle)
    ymin = y0
    t_mc = 0.0
    to_kind = EV_TAKEOFF_LEN if takeoff_rule == 0 else EV_TAKEOFF_FORCE
    g0, d0, ax, ay = _event(EV_MAXCOMP, x, y, vx, vy, k, c, l0, m, g, push, pperp)
    if g0 >= 0.0:  # not compressing at touchdown: push from the start
        phase = 1
        push = f_along
        pperp = f_perp
        g0, d0, ax, ay = _event(to_kind, x, y, vx, vy, k, c, l0, m, g, push, pperp)
    while True:
        kind = EV_MAXCOMP if phase == 0 else to_kind
        h = dt
        xn, yn, vxn, vyn = _dop853(x, y, vx, vy, ax, ay, h, k, c, l0, m, g, push, pperp)
        g1, d1, axn, ayn = _event(kind, xn, yn, vxn, vyn, k, c, l0, m, g, push, pperp)
        fired = g1 >= 0.0
        if fired:
            h, xn, yn, vxn, vyn, axn, ayn = _locate(kind, x, y, vx, vy, ax, ay, h, g0, d0, g1, d1, k, c, l0, m, g,
                                                    push, pperp)
        # lowest COG point: vy crosses zero upwards inside this step. The Hermite root of vy is
        # accurate to ~1e-9 s and y is stationary there, so one RK step to it gives y_min.
        if vy < 0.0 and vyn >= 0.0 and h > 0.0:
            tv = _hermite_root(h, vy, ay, vyn, ayn)
            ty = _dop853(x, y, vx, vy, ax, ay, tv, k, c, l0, m, g, push, pperp)[1]
            if ty < ymin:
                ymin = ty
        if yn < ymin:
            ymin = yn
        x = xn
        y = yn
        vx = vxn
        vy = vyn
        ax = axn
        ay = ayn
        t += h
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(vx) and math.isfinite(vy)):
            return ST_NONFINITE
        if ymin < floor_y:
            return ST_FLOOR
        if fired:
            if phase == 0:
                phase = 1
                push = f_along
                pperp = f_perp
                t_mc = t
                g0, d0, ax, ay = _event(to_kind, x, y, vx, vy, k, c, l0, m, g, push, pperp)
            else:
                break
        else:
            g0 = g1
            d0 = d1
        if t > max_st:
            return ST_NOLIFT
    res[TO_DUR] = t
    res[TO_X] = x
    res[TO_Y] = y
    res[TO_VX] = vx
    res[TO_VY] = vy
    res[TO_T_MC] = t_mc
    res[TO_Y_MIN] = ymin
    return ST_OK


# --------------------------------------------------------------------------- the dense scheme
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


@njit(**INTEGRATOR_JIT)
def _event_dense(kind, x, y, vx, vy, k, c, l0, m, g, push, al, bk, cc):
    """:func:`_event` with :func:`stance_accel_dense`'s acceleration: (g, dg/dt, ax, ay)."""
    ax, ay = stance_accel_dense(x, y, vx, vy, al, bk, cc, g)
    if kind == EV_VY:
        return vy, ay, ax, ay
    l = math.sqrt(x * x + y * y)
    ld = (x * vx + y * vy) / l
    ldd = (vx * vx + vy * vy + x * ax + y * ay) / l - ld * ld / l
    if kind == EV_MAXCOMP:
        return ld, ldd, ax, ay
    g_len = l - l0
    if kind == EV_TAKEOFF_LEN:
        return g_len, ld, ax, ay
    g_f = -(k * (l0 - l) - c * ld + push)
    if g_f > g_len:
        return g_f, k * ld + c * ldd, ax, ay
    return g_len, ld, ax, ay


@njit(**INTEGRATOR_JIT)
def _dop853_stages(x, y, vx, vy, ax, ay, h, al, bk, cc, g, kst):
    """One DOP853 step (as :func:`_dop853`, with :func:`stance_accel_dense`) that also leaves its
    stages (vx, vy, ax, ay) in ``kst[4 j:4 j + 4]``, j < 12, for the dense output."""
    kst[0] = vx
    kst[1] = vy
    kst[2] = ax
    kst[3] = ay
    # stage 1 (c = 0.0526002): the nonzero A[1, j] of the tableau, j in order
    a0 = h * 0.05260015195876773
    x1 = x + a0 * vx
    y1 = y + a0 * vy
    vx1 = vx + a0 * ax
    vy1 = vy + a0 * ay
    ax1, ay1 = stance_accel_dense(x1, y1, vx1, vy1, al, bk, cc, g)
    kst[4] = vx1
    kst[5] = vy1
    kst[6] = ax1
    kst[7] = ay1
    # stage 2 (c = 0.0789002): the nonzero A[2, j] of the tableau, j in order
    a0 = h * 0.0197250569845379
    a1 = h * 0.0591751709536137
    x2 = x + a0 * vx + a1 * vx1
    y2 = y + a0 * vy + a1 * vy1
    vx2 = vx + a0 * ax + a1 * ax1
    vy2 = vy + a0 * ay + a1 * ay1
    ax2, ay2 = stance_accel_dense(x2, y2, vx2, vy2, al, bk, cc, g)
    kst[8] = vx2
    kst[9] = vy2
    kst[10] = ax2
    kst[11] = ay2
    # stage 3 (c = 0.11835): the nonzero A[3, j] of the tableau, j in order
    a0 = h * 0.02958758547680685
    a2 = h * 0.08876275643042054
    x3 = x + a0 * vx + a2 * vx2
    y3 = y + a0 * vy + a2 * vy2
    vx3 = vx + a0 * ax + a2 * ax2
    vy3 = vy + a0 * ay + a2 * ay2
    ax3, ay3 = stance_accel_dense(x3, y3, vx3, vy3, al, bk, cc, g)
    kst[12] = vx3
    kst[13] = vy3
    kst[14] = ax3
    kst[15] = ay3
    # stage 4 (c = 0.28165): the nonzero A[4, j] of the tableau, j in order
    a0 = h * 0.2413651341592667
    a2 = h * -0.8845494793282861
    a3 = h * 0.924834003261792
    x4 = x + a0 * vx + a2 * vx2 + a3 * vx3
    y4 = y + a0 * vy + a2 * vy2 + a3 * vy3
    vx4 = vx + a0 * ax + a2 * ax2 + a3 * ax3
    vy4 = vy + a0 * ay + a2 * ay2 + a3 * ay3
    ax4, ay4 = stance_accel_dense(x4, y4, vx4, vy4, al, bk, cc, g)
    kst[16] = vx4
    kst[17] = vy4
    kst[18] = ax4
    kst[19] = ay4
    # stage 5 (c = 0.333333): the nonzero A[5, j] of the tableau, j in order
    a0 = h * 0.037037037037037035
    a3 = h * 0.17082860872947386
    a4 = h * 0.12546768756682242
    x5 = x + a0 * vx + a3 * vx3 + a4 * vx4
    y5 = y + a0 * vy + a3 * vy3 + a4 * vy4
    vx5 = vx + a0 * ax + a3 * ax3 + a4 * ax4
    vy5 = vy + a0 * ay + a3 * ay3 + a4 * ay4
    ax5, ay5 = stance_accel_dense(x5, y5, vx5, vy5, al, bk, cc, g)
    kst[20] = vx5
    kst[21] = vy5
    kst[22] = ax5
    kst[23] = ay5
    # stage 6 (c = 0.25): the nonzero A[6, j] of the tableau, j in order
    a0 = h * 0.037109375
    a3 = h * 0.17025221101954405
    a4 = h * 0.06021653898045596
    a5 = h * -0.017578125
    x6 = x + a0 * vx + a3 * vx3 + a4 * vx4 + a5 * vx5
    y6 = y + a0 * vy + a3 * vy3 + a4 * vy4 + a5 * vy5
    vx6 = vx + a0 * ax + a3 * ax3 + a4 * ax4 + a5 * ax5
    vy6 = vy + a0 * ay + a3 * ay3 + a4 * ay4 + a5 * ay5
    ax6, ay6 = stance_accel_dense(x6, y6, vx6, vy6, al, bk, cc, g)
    kst[24] = vx6
    kst[25] = vy6
    kst[26] = ax6
    kst[27] = ay6
    # stage 7 (c = 0.307692): the nonzero A[7, j] of the tableau, j in order
    a0 = h * 0.03709200011850479
    a3 = h * 0.17038392571223998
    a4 = h * 0.10726203044637328
    a5 = h * -0.015319437748624402
    a6 = h * 0.008273789163814023
    x7 = x + a0 * vx + a3 * vx3 + a4 * vx4 + a5 * vx5 + a6 * vx6
    y7 = y + a0 * vy + a3 * vy3 + a4 * vy4 + a5 * vy5 + a6 * vy6
    vx7 = vx + a0 * ax + a3 * ax3 + a4 * ax4 + a5 * ax5 + a6 * ax6
    vy7 = vy + a0 * ay + a3 * ay3 + a4 * ay4 + a5 * ay5 + a6 * ay6
    ax7, ay7 = stance_accel_dense(x7, y7, vx7, vy7, al, bk, cc, g)
    kst[28] = vx7
    kst[29] = vy7
    kst[30] = ax7
    kst[31] = ay7
    # stage 8 (c = 0.651282): the nonzero A[8, j] of the tableau, j in order
    a0 = h * 0.6241109587160757
    a3 = h * -3.3608926294469414
    a4 = h * -0.868219346841726
    a5 = h * 27.59209969944671
    a6 = h * 20.154067550477894
    a7 = h * -43.48988418106996
    x8 = x + a0 * vx + a3 * vx3 + a4 * vx4 + a5 * vx5 + a6 * vx6 + a7 * vx7
    y8 = y + a0 * vy + a3 * vy3 + a4 * vy4 + a5 * vy5 + a6 * vy6 + a7 * vy7
    vx8 = vx + a0 * ax + a3 * ax3 + a4 * ax4 + a5 * ax5 + a6 * ax6 + a7 * ax7
    vy8 = vy + a0 * ay + a3 * ay3 + a4 * ay4 + a5 * ay5 + a6 * ay6 + a7 * ay7
    ax8, ay8 = stance_accel_dense(x8, y8, vx8, vy8, al, bk, cc, g)
    kst[32] = vx8
    kst[33] = vy8
    kst[34] = ax8
    kst[35] = ay8
    # stage 9 (c = 0.6): the nonzero A[9, j] of the tableau, j in order
    a0 = h * 0.47766253643826434
    a3 = h * -2.4881146199716677
    a4 = h * -0.590290826836843
    a5 = h * 21.230051448181193
    a6 = h * 15.279233632882423
    a7 = h * -33.28821096898486
    a8 = h * -0.020331201708508627
    x9 = x + a0 * vx + a3 * vx3 + a4 * vx4 + a5 * vx5 + a6 * vx6 + a7 * vx7 + a8 * vx8
    y9 = y + a0 * vy + a3 * vy3 + a4 * vy4 + a5 * vy5 + a6 * vy6 + a7 * vy7 + a8 * vy8
    vx9 = vx + a0 * ax + a3 * ax3 + a4 * ax4 + a5 * ax5 + a6 * ax6 + a7 * ax7 + a8 * ax8
    vy9 = vy + a0 * ay + a3 * ay3 + a4 * ay4 + a5 * ay5 + a6 * ay6 + a7 * ay7 + a8 * ay8
    ax9, ay9 = stance_accel_dense(x9, y9, vx9, vy9, al, bk, cc, g)
    kst[36] = vx9
    kst[37] = vy9
    kst[38] = ax9
    kst[39] = ay9
    # stage 10 (c = 0.857143): the nonzero A[10, j] of the tableau, j in order
    a0 = h * -0.9371424300859873
    a3 = h * 5.186372428844064
    a4 = h * 1.0914373489967295
    a5 = h * -8.149787010746927
    a6 = h * -18.52006565999696
    a7 = h * 22.739487099350505
    a8 = h * 2.4936055526796523
    a9 = h * -3.0467644718982196
    x10 = x + a0 * vx + a3 * vx3 + a4 * vx4 + a5 * vx5 + a6 * vx6 + a7 * vx7 + a8 * vx8 + a9 * vx9
    y10 = y + a0 * vy + a3 * vy3 + a4 * vy4 + a5 * vy5 + a6 * vy6 + a7 * vy7 + a8 * vy8 + a9 * vy9
    vx10 = vx + a0 * ax + a3 * ax3 + a4 * ax4 + a5 * ax5 + a6 * ax6 + a7 * ax7 + a8 * ax8 + a9 * ax9
    vy10 = vy + a0 * ay + a3 * ay3 + a4 * ay4 + a5 * ay5 + a6 * ay6 + a7 * ay7 + a8 * ay8 + a9 * ay9
    ax10, ay10 = stance_accel_dense(x10, y10, vx10, vy10, al, bk, cc, g)
    kst[40] = vx10
    kst[41] = vy10
    kst[42] = ax10
    kst[43] = ay10
    # stage 11 (c = 1): the nonzero A[11, j] of the tableau, j in order
    a0 = h * 2.273310147516538
    a3 = h * -10.53449546673725
    a4 = h * -2.0008720582248625
    a5 = h * -17.9589318631188
    a6 = h * 27.94888452941996
    a7 = h * -2.8589982771350235
    a8 = h * -8.87285693353063
    a9 = h * 12.360567175794303
    a10 = h * 0.6433927460157636
    x11 = x + a0 * vx + a3 * vx3 + a4 * vx4 + a5 * vx5 + a6 * vx6 + a7 * vx7 + a8 * vx8 + a9 * vx9 + a10 * vx10
    y11 = y + a0 * vy + a3 * vy3 + a4 * vy4 + a5 * vy5 + a6 * vy6 + a7 * vy7 + a8 * vy8 + a9 * vy9 + a10 * vy10
    vx11 = vx + a0 * ax + a3 * ax3 + a4 * ax4 + a5 * ax5 + a6 * ax6 + a7 * ax7 + a8 * ax8 + a9 * ax9 + a10 * ax10
    vy11 = vy + a0 * ay + a3 * ay3 + a4 * ay4 + a5 * ay5 + a6 * ay6 + a7 * ay7 + a8 * ay8 + a9 * ay9 + a10 * ay10
    ax11, ay11 = stance_accel_dense(x11, y11, vx11, vy11, al, bk, cc, g)
    kst[44] = vx11
    kst[45] = vy11
    kst[46] = ax11
    kst[47] = ay11
    # s + h * sum_i B_i k_i: every term in order from 0.0, the zero weights too (as rk_step's loop)
    xn = x + h * (0.0 + 0.054293734116568765 * vx + 0.0 * vx1 + 0.0 * vx2 + 0.0 * vx3 + 0.0 * vx4
                  + 4.450312892752409 * vx5 + 1.8915178993145003 * vx6 + -5.801203960010585 * vx7
                  + 0.3111643669578199 * vx8 + -0.1521609496625161 * vx9 + 0.20136540080403034 * vx10
                  + 0.04471061572777259 * vx11)
    yn = y + h * (0.0 + 0.054293734116568765 * vy + 0.0 * vy1 + 0.0 * vy2 + 0.0 * vy3 + 0.0 * vy4
                  + 4.450312892752409 * vy5 + 1.8915178993145003 * vy6 + -5.801203960010585 * vy7
                  + 0.3111643669578199 * vy8 + -0.1521609496625161 * vy9 + 0.20136540080403034 * vy10
                  + 0.04471061572777259 * vy11)
    vxn = vx + h * (0.0 + 0.054293734116568765 * ax + 0.0 * ax1 + 0.0 * ax2 + 0.0 * ax3 + 0.0 * ax4
                    + 4.450312892752409 * ax5 + 1.8915178993145003 * ax6 + -5.801203960010585 * ax7
                    + 0.3111643669578199 * ax8 + -0.1521609496625161 * ax9 + 0.20136540080403034 * ax10
                    + 0.04471061572777259 * ax11)
    vyn = vy + h * (0.0 + 0.054293734116568765 * ay + 0.0 * ay1 + 0.0 * ay2 + 0.0 * ay3 + 0.0 * ay4
                    + 4.450312892752409 * ay5 + 1.8915178993145003 * ay6 + -5.801203960010585 * ay7
                    + 0.3111643669578199 * ay8 + -0.1521609496625161 * ay9 + 0.20136540080403034 * ay10
                    + 0.04471061572777259 * ay11)
    return xn, yn, vxn, vyn


@njit(**INTEGRATOR_JIT)
def _dense_coefficients(x, y, vx, vy, xn, yn, vxn, vyn, axn, ayn, h, al, bk, cc, g, kst, dense):
    """The 7th-order interpolant of the step of size h from (x, y, vx, vy) to (xn, yn, vxn, vyn),
    whose stages :func:`_dop853_stages` left in ``kst`` and whose end has acceleration (axn, ayn):
    three more stages (unrolled, the tableau's nonzero entries), then ``dense[4 i + d]``, i < N_INTERP
    (SciPy's DOP853 dense output)."""
    kst[48] = vxn
    kst[49] = vyn
    kst[50] = axn
    kst[51] = ayn
    # stage 13 (c = 0.1)
    sx = x + h * (0.056167502283047954 * kst[0] + 0.25350021021662483 * kst[24] + -0.2462390374708025 * kst[28]
                 + -0.12419142326381637 * kst[32] + 0.15329179827876568 * kst[36] + 0.00820105229563469 * kst[40]
                 + 0.007567897660545699 * kst[44] + -0.008298 * kst[48])
    sy = y + h * (0.056167502283047954 * kst[1] + 0.25350021021662483 * kst[25] + -0.2462390374708025 * kst[29]
                 + -0.12419142326381637 * kst[33] + 0.15329179827876568 * kst[37] + 0.00820105229563469 * kst[41]
                 + 0.007567897660545699 * kst[45] + -0.008298 * kst[49])
    svx = vx + h * (0.056167502283047954 * kst[2] + 0.25350021021662483 * kst[26] + -0.2462390374708025 * kst[30]
                   + -0.12419142326381637 * kst[34] + 0.15329179827876568 * kst[38] + 0.00820105229563469 * kst[42]
                   + 0.007567897660545699 * kst[46] + -0.008298 * kst[50])
    svy = vy + h * (0.056167502283047954 * kst[3] + 0.25350021021662483 * kst[27] + -0.2462390374708025 * kst[31]
                   + -0.12419142326381637 * kst[35] + 0.15329179827876568 * kst[39] + 0.00820105229563469 * kst[43]
                   + 0.007567897660545699 * kst[47] + -0.008298 * kst[51])
    sax, say = stance_accel_dense(sx, sy, svx, svy, al, bk, cc, g)
    kst[52] = svx
    kst[53] = svy
    kst[54] = sax
    kst[55] = say
    # stage 14 (c = 0.2)
    sx = x + h * (0.03183464816350214 * kst[0] + 0.028300909672366776 * kst[20] + 0.053541988307438566 * kst[24]
                 + -0.05492374857139099 * kst[28] + -0.00010834732869724932 * kst[40]
                 + 0.0003825710908356584 * kst[44] + -0.00034046500868740456 * kst[48]
                 + 0.1413124436746325 * kst[52])
    sy = y + h * (0.03183464816350214 * kst[1] + 0.028300909672366776 * kst[21] + 0.053541988307438566 * kst[25]
                 + -0.05492374857139099 * kst[29] + -0.00010834732869724932 * kst[41]
                 + 0.0003825710908356584 * kst[45] + -0.00034046500868740456 * kst[49]
                 + 0.1413124436746325 * kst[53])
    svx = vx + h * (0.03183464816350214 * kst[2] + 0.028300909672366776 * kst[22] + 0.053541988307438566 * kst[26]
                   + -0.05492374857139099 * kst[30] + -0.00010834732869724932 * kst[42]
                   + 0.0003825710908356584 * kst[46] + -0.00034046500868740456 * kst[50]
                   + 0.1413124436746325 * kst[54])
    svy = vy + h * (0.03183464816350214 * kst[3] + 0.028300909672366776 * kst[23] + 0.053541988307438566 * kst[27]
                   + -0.05492374857139099 * kst[31] + -0.00010834732869724932 * kst[43]
                   + 0.0003825710908356584 * kst[47] + -0.00034046500868740456 * kst[51]
                   + 0.1413124436746325 * kst[55])
    sax, say = stance_accel_dense(sx, sy, svx, svy, al, bk, cc, g)
    kst[56] = svx
    kst[57] = svy
    kst[58] = sax
    kst[59] = say
    # stage 15 (c = 0.777778)
    sx = x + h * (-0.42889630158379194 * kst[0] + -4.697621415361164 * kst[20] + 7.683421196062599 * kst[24]
                 + 4.06898981839711 * kst[28] + 0.3567271874552811 * kst[32] + -0.0013990241651590145 * kst[48]
                 + 2.9475147891527724 * kst[52] + -9.15095847217987 * kst[56])
    sy = y + h * (-0.42889630158379194 * kst[1] + -4.697621415361164 * kst[21] + 7.683421196062599 * kst[25]
                 + 4.06898981839711 * kst[29] + 0.3567271874552811 * kst[33] + -0.0013990241651590145 * kst[49]
                 + 2.9475147891527724 * kst[53] + -9.15095847217987 * kst[57])
    svx = vx + h * (-0.42889630158379194 * kst[2] + -4.697621415361164 * kst[22] + 7.683421196062599 * kst[26]
                   + 4.06898981839711 * kst[30] + 0.3567271874552811 * kst[34] + -0.0013990241651590145 * kst[50]
                   + 2.9475147891527724 * kst[54] + -9.15095847217987 * kst[58])
    svy = vy + h * (-0.42889630158379194 * kst[3] + -4.697621415361164 * kst[23] + 7.683421196062599 * kst[27]
                   + 4.06898981839711 * kst[31] + 0.3567271874552811 * kst[35] + -0.0013990241651590145 * kst[51]
                   + 2.9475147891527724 * kst[55] + -9.15095847217987 * kst[59])
    sax, say = stance_accel_dense(sx, sy, svx, svy, al, bk, cc, g)
    kst[60] = svx
    kst[61] = svy
    kst[62] = sax
    kst[63] = say
    # the interpolant's coefficients (SciPy's Dop853DenseOutput: F[0..2] from the ends, F[3:] = h D K)
    dlt = xn - x
    dense[0] = dlt
    dense[4] = h * kst[0] - dlt
    dense[8] = 2.0 * dlt - h * (kst[48] + kst[0])
    dense[12] = h * (-8.428938276109013 * kst[0] + 0.5667149535193777 * kst[20] + -3.0689499459498917 * kst[24]
                    + 2.38466765651207 * kst[28] + 2.117034582445028 * kst[32] + -0.871391583777973 * kst[36]
                    + 2.2404374302607883 * kst[40] + 0.6315787787694688 * kst[44] + -0.08899033645133331 * kst[48]
                    + 18.148505520854727 * kst[52] + -9.194632392478356 * kst[56] + -4.436036387594894 * kst[60])
    dense[16] = h * (10.427508642579134 * kst[0] + 242.28349177525817 * kst[20] + 165.20045171727028 * kst[24]
                    + -374.5467547226902 * kst[28] + -22.113666853125306 * kst[32] + 7.733432668472264 * kst[36]
                    + -30.674084731089398 * kst[40] + -9.332130526430229 * kst[44] + 15.697238121770845 * kst[48]
                    + -31.139403219565178 * kst[52] + -9.35292435884448 * kst[56] + 35.81684148639408 * kst[60])
    dense[20] = h * (19.985053242002433 * kst[0] + -387.0373087493518 * kst[20] + -189.17813819516758 * kst[24]
                    + 527.8081592054236 * kst[28] + -11.57390253995963 * kst[32] + 6.8812326946963 * kst[36]
                    + -1.0006050966910838 * kst[40] + 0.7777137798053443 * kst[44] + -2.778205752353508 * kst[48]
                    + -60.19669523126412 * kst[52] + 84.32040550667716 * kst[56] + 11.99229113618279 * kst[60])
    dense[24] = h * (-25.69393346270375 * kst[0] + -154.18974869023643 * kst[20] + -231.5293791760455 * kst[24]
                    + 357.6391179106141 * kst[28] + 93.40532418362432 * kst[32] + -37.45832313645163 * kst[36]
                    + 104.0996495089623 * kst[40] + 29.8402934266605 * kst[44] + -43.53345659001114 * kst[48]
                    + 96.32455395918828 * kst[52] + -39.17726167561544 * kst[56] + -149.72683625798564 * kst[60])
    dlt = yn - y
    dense[1] = dlt
    dense[5] = h * kst[1] - dlt
    dense[9] = 2.0 * dlt - h * (kst[49] + kst[1])
    dense[13] = h * (-8.428938276109013 * kst[1] + 0.5667149535193777 * kst[21] + -3.0689499459498917 * kst[25]
                    + 2.38466765651207 * kst[29] + 2.117034582445028 * kst[33] + -0.871391583777973 * kst[37]
                    + 2.2404374302607883 * kst[41] + 0.6315787787694688 * kst[45] + -0.08899033645133331 * kst[49]
                    + 18.148505520854727 * kst[53] + -9.194632392478356 * kst[57] + -4.436036387594894 * kst[61])
    dense[17] = h * (10.427508642579134 * kst[1] + 242.28349177525817 * kst[21] + 165.20045171727028 * kst[25]
                    + -374.5467547226902 * kst[29] + -22.113666853125306 * kst[33] + 7.733432668472264 * kst[37]
                    + -30.674084731089398 * kst[41] + -9.332130526430229 * kst[45] + 15.697238121770845 * kst[49]
                    + -31.139403219565178 * kst[53] + -9.35292435884448 * kst[57] + 35.81684148639408 * kst[61])
    dense[21] = h * (19.985053242002433 * kst[1] + -387.0373087493518 * kst[21] + -189.17813819516758 * kst[25]
                    + 527.8081592054236 * kst[29] + -11.57390253995963 * kst[33] + 6.8812326946963 * kst[37]
                    + -1.0006050966910838 * kst[41] + 0.7777137798053443 * kst[45] + -2.778205752353508 * kst[49]
                    + -60.19669523126412 * kst[53] + 84.32040550667716 * kst[57] + 11.99229113618279 * kst[61])
    dense[25] = h * (-25.69393346270375 * kst[1] + -154.18974869023643 * kst[21] + -231.5293791760455 * kst[25]
                    + 357.6391179106141 * kst[29] + 93.40532418362432 * kst[33] + -37.45832313645163 * kst[37]
                    + 104.0996495089623 * kst[41] + 29.8402934266605 * kst[45] + -43.53345659001114 * kst[49]
                    + 96.32455395918828 * kst[53] + -39.17726167561544 * kst[57] + -149.72683625798564 * kst[61])
    dlt = vxn - vx
    dense[2] = dlt
    dense[6] = h * kst[2] - dlt
    dense[10] = 2.0 * dlt - h * (kst[50] + kst[2])
    dense[14] = h * (-8.428938276109013 * kst[2] + 0.5667149535193777 * kst[22] + -3.0689499459498917 * kst[26]
                    + 2.38466765651207 * kst[30] + 2.117034582445028 * kst[34] + -0.871391583777973 * kst[38]
                    + 2.2404374302607883 * kst[42] + 0.6315787787694688 * kst[46] + -0.08899033645133331 * kst[50]
                    + 18.148505520854727 * kst[54] + -9.194632392478356 * kst[58] + -4.436036387594894 * kst[62])
    dense[18] = h * (10.427508642579134 * kst[2] + 242.28349177525817 * kst[22] + 165.20045171727028 * kst[26]
                    + -374.5467547226902 * kst[30] + -22.113666853125306 * kst[34] + 7.733432668472264 * kst[38]
                    + -30.674084731089398 * kst[42] + -9.332130526430229 * kst[46] + 15.697238121770845 * kst[50]
                    + -31.139403219565178 * kst[54] + -9.35292435884448 * kst[58] + 35.81684148639408 * kst[62])
    dense[22] = h * (19.985053242002433 * kst[2] + -387.0373087493518 * kst[22] + -189.17813819516758 * kst[26]
                    + 527.8081592054236 * kst[30] + -11.57390253995963 * kst[34] + 6.8812326946963 * kst[38]
                    + -1.0006050966910838 * kst[42] + 0.7777137798053443 * kst[46] + -2.778205752353508 * kst[50]
                    + -60.19669523126412 * kst[54] + 84.32040550667716 * kst[58] + 11.99229113618279 * kst[62])
    dense[26] = h * (-25.69393346270375 * kst[2] + -154.18974869023643 * kst[22] + -231.5293791760455 * kst[26]
                    + 357.6391179106141 * kst[30] + 93.40532418362432 * kst[34] + -37.45832313645163 * kst[38]
                    + 104.0996495089623 * kst[42] + 29.8402934266605 * kst[46] + -43.53345659001114 * kst[50]
                    + 96.32455395918828 * kst[54] + -39.17726167561544 * kst[58] + -149.72683625798564 * kst[62])
    dlt = vyn - vy
    dense[3] = dlt
    dense[7] = h * kst[3] - dlt
    dense[11] = 2.0 * dlt - h * (kst[51] + kst[3])
    dense[15] = h * (-8.428938276109013 * kst[3] + 0.5667149535193777 * kst[23] + -3.0689499459498917 * kst[27]
                    + 2.38466765651207 * kst[31] + 2.117034582445028 * kst[35] + -0.871391583777973 * kst[39]
                    + 2.2404374302607883 * kst[43] + 0.6315787787694688 * kst[47] + -0.08899033645133331 * kst[51]
                    + 18.148505520854727 * kst[55] + -9.194632392478356 * kst[59] + -4.436036387594894 * kst[63])
    dense[19] = h * (10.427508642579134 * kst[3] + 242.28349177525817 * kst[23] + 165.20045171727028 * kst[27]
                    + -374.5467547226902 * kst[31] + -22.113666853125306 * kst[35] + 7.733432668472264 * kst[39]
                    + -30.674084731089398 * kst[43] + -9.332130526430229 * kst[47] + 15.697238121770845 * kst[51]
                    + -31.139403219565178 * kst[55] + -9.35292435884448 * kst[59] + 35.81684148639408 * kst[63])
    dense[23] = h * (19.985053242002433 * kst[3] + -387.0373087493518 * kst[23] + -189.17813819516758 * kst[27]
                    + 527.8081592054236 * kst[31] + -11.57390253995963 * kst[35] + 6.8812326946963 * kst[39]
                    + -1.0006050966910838 * kst[43] + 0.7777137798053443 * kst[47] + -2.778205752353508 * kst[51]
                    + -60.19669523126412 * kst[55] + 84.32040550667716 * kst[59] + 11.99229113618279 * kst[63])
    dense[27] = h * (-25.69393346270375 * kst[3] + -154.18974869023643 * kst[23] + -231.5293791760455 * kst[27]
                    + 357.6391179106141 * kst[31] + 93.40532418362432 * kst[35] + -37.45832313645163 * kst[39]
                    + 104.0996495089623 * kst[43] + 29.8402934266605 * kst[47] + -43.53345659001114 * kst[51]
                    + 96.32455395918828 * kst[55] + -39.17726167561544 * kst[59] + -149.72683625798564 * kst[63])


@njit(**INTEGRATOR_JIT)
def _dense_state(x, y, vx, vy, dense, theta):
    """The interpolant of :func:`_dense_coefficients` at theta = t / h in [0, 1] (from the step's start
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
    tau = _hermite_root(hb, g0, d0, g1, d1)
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
        xn, yn, vxn, vyn = _dop853_stages(x, y, vx, vy, ax, ay, h, al, bk, cc, g, kst)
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
            _dense_coefficients(x, y, vx, vy, xn, yn, vxn, vyn, axn, ayn, h, al, bk, cc, g, kst, dense)
            have_dense = True
            tm, gm = _dense_max(kind, x, y, vx, vy, h, dense, k, c, l0, m, g, push, al, bk, cc)
            if gm >= 0.0:
                fired = True
                hb = tm
                gb = gm
                db = 0.0
        if (fired or low) and not have_dense:
            _dense_coefficients(x, y, vx, vy, xn, yn, vxn, vyn, axn, ayn, h, al, bk, cc, g, kst, dense)
        if fired:
            tau, xe, ye, vxe, vye, axe, aye = _dense_locate(kind, x, y, vx, vy, h, hb, g0, d0, gb, db, dense,
                                                            k, c, l0, m, g, push, al, bk, cc)
            # lowest COG point before the event: vy crosses zero upwards in [0, tau]
            if vy < 0.0 and vye >= 0.0 and tau > 0.0:
                tv = _hermite_root(tau, vy, ay, vye, aye)
                ty = _dense_state(x, y, vx, vy, dense, tv / h)[1]
                if ty < ymin:
                    ymin = ty
            h = tau
            xn, yn, vxn, vyn, axn, ayn = xe, ye, vxe, vye, axe, aye
        elif low:
            # y is stationary where vy = 0, so the Hermite root of vy (~1e-9 s) is accurate enough
            tv = _hermite_root(h, vy, ay, vyn, ayn)
            ty = _dense_state(x, y, vx, vy, dense, tv / h)[1]
            if ty < ymin:
                ymin = ty
        if yn < ymin:
            ymin = yn
        x = xn
        y = yn
        vx = vxn
        vy = vyn
        ax = axn
        ay = ayn
        t += h
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(vx) and math.isfinite(vy)):
            return ST_NONFINITE
        if ymin < floor_y:
            return ST_FLOOR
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
    res[TO_DUR] = t
    res[TO_X] = x
    res[TO_Y] = y
    res[TO_VX] = vx
    res[TO_VY] = vy
    res[TO_T_MC] = t_mc
    res[TO_Y_MIN] = ymin
    return ST_OK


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


@njit(cache=True)
def update_controls(state, par):
    """Apply the three tactics (Eq. 5-7 with K_j = w_j K_j_base, Eq. 8-10) once, using the
    measurements of the last simulated step, and the fourth (potential-energy) tactic T_p when
    ``par[P_PMODE]`` is not 0 (docs/MODEL.md, "The fourth tactic"). No-op before the first step."""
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
    pm = par[P_PMODE]
    # T_p acts from the second update: the first step's amplitude is measured from the initial
    # apex (Table 2's y0), not from a step's own apex, and would make its first correction an artifact
    if pm != PM_OFF and n >= 2.0:  # T_p: p(i+1) = p(i) +- K_p e_P(i), e_P(i) = m g (A_ref - A(i)) (J)
        e_p = par[P_M] * par[P_G] * (par[P_AREF] - state[S_AL])
        if pm == PM_LANDING_ANGLE:  # a steeper landing (smaller theta) lowers the amplitude
            state[S_P] += par[P_KP] * e_p
        else:  # a longer rest length, or a push-off turned forward, lowers it
            state[S_P] -= par[P_KP] * e_p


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
DEPENDENCY_STAMP = source_stamp(layout, options)
"""Fingerprint of the sources this module's machine code depends on (:mod:`slip_env.model.jit`)."""


@njit(cache=True)
def _dependency_stamp():
    return DEPENDENCY_STAMP


_STALE = refresh_stale_cache(_dependency_stamp, globals(), DEPENDENCY_STAMP)
announce_compilation((run_batch, step_batch, step_batch_serial), _STALE)  # (first run after an install: one line while numba compiles)
