"""The dense stance scheme of the compiled kernel (``ModelOptions(stance_scheme="dense")``, off by
default): steps DENSE_STEP_FACTOR times as long, the events and the lowest point found on each
step's 7th-order dense output (``stance_dense``).
"""

from __future__ import annotations

import math

from numba import njit

from . import dop853, indices, integrator, layout, options
from .jit import refresh_stale_cache, source_stamp
from .indices import (ST_FLOOR, ST_NOLIFT, ST_NONFINITE)
from .integrator import (DENSE_EVENT_TOL_S, EV_MAXCOMP, EV_TAKEOFF_FORCE, EV_TAKEOFF_LEN, EV_VY, INTEGRATOR_JIT, N_DENSE,
                         N_INTERP, hermite_root, stance_result)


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
    """:func:`stance_event` with :func:`stance_accel_dense`'s acceleration: (g, dg/dt, ax, ay)."""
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
def dop853_step_stages(x, y, vx, vy, ax, ay, h, al, bk, cc, g, kst):
    """One DOP853 step (as :func:`dop853_step`, with :func:`stance_accel_dense`) that also leaves its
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
    whose stages :func:`dop853_step_stages` left in ``kst`` and whose end has acceleration (axn, ayn):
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
    return stance_result(res, t, x, y, vx, vy, t_mc, ymin)


# --------------------------------------------------------------------------- cache guard
DEPENDENCY_STAMP = source_stamp(layout, indices, options, dop853, integrator)
"""Fingerprint of the sources this module's machine code depends on (:mod:`slip_env.model.jit`)."""


@njit(cache=True)
def dependency_stamp():
    return DEPENDENCY_STAMP


refresh_stale_cache(dependency_stamp, globals(), DEPENDENCY_STAMP)
