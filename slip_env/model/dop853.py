"""The DOP853 tableau (8th-order Dormand-Prince with its 7th-order dense output) and the generator of
the unrolled step the compiled kernel spells out.

Source of the coefficients: E. Hairer, S. P. Norsett and G. Wanner, *Solving Ordinary Differential
Equations I*, 2nd ed., Springer 1993, section II.10, as coded in Hairer and Wanner's ``dop853.f``;
the values are those of SciPy's ``scipy.integrate.DOP853`` (its class attributes ``A``, ``B``, ``C``,
``A_EXTRA``, ``C_EXTRA`` and ``D``, SciPy 1.17.1), written out here as the float64 numbers SciPy
evaluates them to, so that the kernel needs no private SciPy module. tests/test_dop853.py checks them
against SciPy's public attributes and against the order conditions.

:func:`steps_module_source` writes the unrolled steps the kernel runs, straight-line code from this
tableau (zero entries of A skipped), as the module :mod:`slip_env.model.dop853_steps`: the exact
scheme's step (:func:`unrolled_lines`), the dense scheme's step with its stages, and the dense output
(:func:`dense_coefficient_lines`). ``python -m slip_env.regenerate`` rewrites that module;
tests/test_layouts.py checks that this changes nothing, and tests/test_kernel_speed.py that the
unrolled step is the loop ``integrator.rk_step``, bit for bit.
"""

from __future__ import annotations

import numpy as np

N_STAGES = 12
"""Stages of the 8th-order step."""
N_STAGES_EXTENDED = 16
"""Stages with the dense output: the 12 of the step, the derivative at its end, 3 more."""
INTERPOLATOR_POWER = 7
"""Coefficients of the 7th-order interpolant, per component."""

A_ROWS = (
    (),  # stage 0
    (0.05260015195876773,),  # stage 1
    (0.0197250569845379, 0.0591751709536137),  # stage 2
    (0.02958758547680685, 0.0, 0.08876275643042054),  # stage 3
    (0.2413651341592667, 0.0, -0.8845494793282861, 0.924834003261792),  # stage 4
    (0.037037037037037035, 0.0, 0.0, 0.17082860872947386, 0.12546768756682242),  # stage 5
    (0.037109375, 0.0, 0.0, 0.17025221101954405, 0.06021653898045596, -0.017578125),  # stage 6
    (0.03709200011850479, 0.0, 0.0, 0.17038392571223998, 0.10726203044637328, -0.015319437748624402,
     0.008273789163814023),  # stage 7
    (0.6241109587160757, 0.0, 0.0, -3.3608926294469414, -0.868219346841726, 27.59209969944671,
     20.154067550477894, -43.48988418106996),  # stage 8
    (0.47766253643826434, 0.0, 0.0, -2.4881146199716677, -0.590290826836843, 21.230051448181193,
     15.279233632882423, -33.28821096898486, -0.020331201708508627),  # stage 9
    (-0.9371424300859873, 0.0, 0.0, 5.186372428844064, 1.0914373489967295, -8.149787010746927,
     -18.52006565999696, 22.739487099350505, 2.4936055526796523, -3.0467644718982196),  # stage 10
    (2.273310147516538, 0.0, 0.0, -10.53449546673725, -2.0008720582248625, -17.9589318631188,
     27.94888452941996, -2.8589982771350235, -8.87285693353063, 12.360567175794303, 0.6433927460157636),  # stage 11
    (0.054293734116568765, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003, -5.801203960010585,
     0.3111643669578199, -0.1521609496625161, 0.20136540080403034, 0.04471061572777259),  # stage 12
    (0.056167502283047954, 0.0, 0.0, 0.0, 0.0, 0.0, 0.25350021021662483, -0.2462390374708025,
     -0.12419142326381637, 0.15329179827876568, 0.00820105229563469, 0.007567897660545699, -0.008298),  # stage 13
    (0.03183464816350214, 0.0, 0.0, 0.0, 0.0, 0.028300909672366776, 0.053541988307438566,
     -0.05492374857139099, 0.0, 0.0, -0.00010834732869724932, 0.0003825710908356584, -0.00034046500868740456,
     0.1413124436746325),  # stage 14
    (-0.42889630158379194, 0.0, 0.0, 0.0, 0.0, -4.697621415361164, 7.683421196062599, 4.06898981839711,
     0.3567271874552811, 0.0, 0.0, 0.0, -0.0013990241651590145, 2.9475147891527724, -9.15095847217987),  # stage 15
)
"""The Runge-Kutta matrix, row i = a_ij for j < i: stages 0-11 are the step, stage 12 the derivative at
its end (a_12j = b_j), stages 13-15 the dense output's extra stages."""
C = (0.0, 0.05260015195876773, 0.0789002279381516, 0.1183503419072274, 0.2816496580927726, 0.3333333333333333,
     0.25, 0.3076923076923077, 0.6512820512820513, 0.6, 0.8571428571428571, 1.0, 1.0, 0.1, 0.2,
     0.7777777777777778)
"""The nodes c_i of the 16 stages (c_i = sum_j a_ij)."""
B = (0.054293734116568765, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003, -5.801203960010585,
     0.3111643669578199, -0.1521609496625161, 0.20136540080403034, 0.04471061572777259)
"""The weights of the 8th-order solution (12 stages)."""
D_ROWS = (
    (-8.428938276109013, 0.0, 0.0, 0.0, 0.0, 0.5667149535193777, -3.0689499459498917, 2.38466765651207,
     2.117034582445028, -0.871391583777973, 2.2404374302607883, 0.6315787787694688, -0.08899033645133331,
     18.148505520854727, -9.194632392478356, -4.436036387594894),
    (10.427508642579134, 0.0, 0.0, 0.0, 0.0, 242.28349177525817, 165.20045171727028, -374.5467547226902,
     -22.113666853125306, 7.733432668472264, -30.674084731089398, -9.332130526430229, 15.697238121770845,
     -31.139403219565178, -9.35292435884448, 35.81684148639408),
    (19.985053242002433, 0.0, 0.0, 0.0, 0.0, -387.0373087493518, -189.17813819516758, 527.8081592054236,
     -11.57390253995963, 6.8812326946963, -1.0006050966910838, 0.7777137798053443, -2.778205752353508,
     -60.19669523126412, 84.32040550667716, 11.99229113618279),
    (-25.69393346270375, 0.0, 0.0, 0.0, 0.0, -154.18974869023643, -231.5293791760455, 357.6391179106141,
     93.40532418362432, -37.45832313645163, 104.0996495089623, 29.8402934266605, -43.53345659001114,
     96.32455395918828, -39.17726167561544, -149.72683625798564),
)
"""The dense output's coefficients: row r gives the interpolant's coefficient r + 3 from the 16 stages
(SciPy's ``Dop853DenseOutput``; coefficients 0-2 come from the step's ends)."""


def _lower(rows, n: int) -> np.ndarray:
    a = np.zeros((n, n))
    for i, row in enumerate(rows):
        a[i, : len(row)] = row
    return a


A_EXTENDED = _lower(A_ROWS, N_STAGES_EXTENDED)
"""A_ROWS as a 16 x 16 matrix (zeros on and above the diagonal)."""
A = np.ascontiguousarray(A_EXTENDED[:N_STAGES, :N_STAGES])
"""The step's Runge-Kutta matrix (12 x 12)."""
C_STEP = np.array(C[:N_STAGES])
"""The step's nodes (12)."""
D = np.array(D_ROWS)
"""D_ROWS as a 4 x 16 matrix."""


NAMES = ("vx", "vy", "ax", "ay")
"""The stage's derivative components k_j, d = 0..3 (stage j > 0 adds its number: vx3)."""
COMPONENTS = ("x", "y", "vx", "vy")
"""The state's components, d = 0..3."""


def _stage(d: int, j: int) -> str:
    return NAMES[d] if j == 0 else f"{NAMES[d]}{j}"


def unrolled_lines(with_stages: bool) -> list[str]:
    """The DOP853 step as straight-line code, one logical line each, comments included
    (``x1 = x + a0 * vx + ...``, then the stage's acceleration): with ``with_stages``
    (``dop853_step_stages``) the stages are also kept in ``kst`` and the acceleration is
    ``stance_accel_dense``'s, else (``dop853_core``) ``stance_accel``'s."""
    accel = "stance_accel_dense({s}, al, bk, cc, g)" if with_stages else "stance_accel({s}, k, c, l0, m, g, push, pperp)"
    out = []
    if with_stages:
        out += [f"kst[o + {d} * s] = {v}" for d, v in enumerate(NAMES)]
    for i in range(1, N_STAGES):
        js = [j for j in range(i) if A[i, j] != 0.0]
        out.append(f"# stage {i} (c = {C[i]:.6g}): the nonzero A[{i}, j] of the tableau, j in order")
        out += [f"a{j} = h * {float(A[i, j])!r}" for j in js]
        for d, comp in enumerate(COMPONENTS):
            out.append(f"{comp}{i} = {comp} + " + " + ".join(f"a{j} * {_stage(d, j)}" for j in js))
        args = f"x{i}, y{i}, vx{i}, vy{i}"
        lhs = f"ax{i}, ay{i}" if with_stages else f"ax{i}, ay{i}, _, _, _"
        out.append(f"{lhs} = " + accel.format(s=args))
        if with_stages:
            out += [f"kst[o + {4 * i + d} * s] = {v}{i}" for d, v in enumerate(NAMES)]
    out.append("# s + h * sum_i B_i k_i: every term in order from 0.0, the zero weights too (as rk_step's loop)")
    for d, comp in enumerate(COMPONENTS):
        terms = [f"{float(B[i])!r} * {_stage(d, i)}" for i in range(N_STAGES)]
        out.append(f"{comp}n = {comp} + h * (0.0 + " + " + ".join(terms) + ")")
    out.append("return xn, yn, vxn, vyn")
    return out


def unrolled_source(with_stages: bool) -> str:
    """:func:`unrolled_lines` without its comments and its ``return``, one line each."""
    return "\n".join(line for line in unrolled_lines(with_stages) if not line.startswith(("#", "return")))


def _sum_of_stages(coefficients, d: int) -> str:
    """sum_j c_j kst[4 j + d] over the nonzero c_j, j in order, as one parenthesised expression."""
    return "(" + " + ".join(f"{float(a)!r} * kst[o + {4 * j + d} * s]" for j, a in enumerate(coefficients)
                            if a != 0.0) + ")"


def dense_coefficient_lines() -> list[str]:
    """The dense output's straight-line code (``dense_coefficients``): the derivative at the step's end
    into ``kst``, the three extra stages, then the interpolant's coefficients ``dense[4 i + d]``."""
    n = N_STAGES
    out = [f"kst[o + {4 * n + d} * s] = {v}n" for d, v in enumerate(NAMES)]
    for i in range(n + 1, N_STAGES_EXTENDED):
        out.append(f"# stage {i} (c = {C[i]:.6g})")
        for d, comp in enumerate(COMPONENTS):
            out.append(f"s{comp} = {comp} + h * " + _sum_of_stages(A_EXTENDED[i], d))
        out.append("sax, say = stance_accel_dense(sx, sy, svx, svy, al, bk, cc, g)")
        out += [f"kst[o + {4 * i + d} * s] = s{v}" for d, v in enumerate(NAMES)]
    out.append("# the interpolant's coefficients (SciPy's Dop853DenseOutput: F[0..2] from the ends, F[3:] = h D K)")
    for d, comp in enumerate(COMPONENTS):
        out += [f"dlt = {comp}n - {comp}", f"dense[od + {d} * s] = dlt",
                f"dense[od + {4 + d} * s] = h * kst[o + {d} * s] - dlt",
                f"dense[od + {8 + d} * s] = 2.0 * dlt - h * (kst[o + {4 * n + d} * s] + kst[o + {d} * s])"]
        out += [f"dense[od + {12 + 4 * r + d} * s] = h * " + _sum_of_stages(D[r], d) for r in range(len(D))]
    return out


WIDTH = 120
"""Longest line of the generated module."""


def _wrapped(line: str, indent: str) -> list[str]:
    """A generated line, broken before its ``+`` terms inside the first parenthesis so that no line
    is longer than WIDTH."""
    if len(indent + line) <= WIDTH or "(" not in line:
        return [indent + line]
    cut = line.index("(") + 1
    cont = " " * (len(indent) + cut)
    terms = line[cut:].split(" + ")
    lines = [indent + line[:cut] + terms[0]]
    for t in terms[1:]:
        if len(lines[-1] + " + " + t) <= WIDTH:
            lines[-1] += " + " + t
        else:
            lines.append(cont + "+ " + t)
    return lines


STEPS_HEADER = '''"""The unrolled DOP853 steps of the compiled kernel, written out from the tableau of
:mod:`slip_env.model.dop853` (its zero entries skipped). GENERATED by ``python -m slip_env.regenerate``;
do not edit by hand: tests/test_layouts.py checks that regenerating it changes nothing."""

from __future__ import annotations

from numba import njit

from . import dynamics
from .dynamics import INTEGRATOR_JIT, stance_accel, stance_accel_dense
from .jit import refresh_stale_cache, source_stamp
'''

STEPS_FUNCTIONS = (
    ("dop853_core", '@njit(inline="always", **INTEGRATOR_JIT)', "x, y, vx, vy, ax, ay, h, k, c, l0, m, g, push, pperp",
     "One DOP853 step of size h > 0 from (x, y, vx, vy), whose acceleration (ax, ay) (the first stage)\n"
     "    the caller has, with :func:`stance_accel`; returns the new (x, y, vx, vy). ``integrator.dop853_step``\n"
     "    calls it for h > TINY_STEP. Straight-line code with no branch, so that ``integrator.dop853_lanes``\n"
     "    compiles to SIMD instructions over its lanes.", lambda: unrolled_lines(False)),
    ("dop853_step_stages", '@njit(inline="always", **INTEGRATOR_JIT)',
     "x, y, vx, vy, ax, ay, h, al, bk, cc, g, kst, o, s",
     "One DOP853 step (as :func:`dop853_core`, with :func:`stance_accel_dense`) that also leaves its\n"
     "    stages (vx, vy, ax, ay) for the dense output: component d of stage j < 12 in ``kst[o + (4 j + d) s]``\n"
     "    (o = 0, s = 1: ``kst[4 j:4 j + 4]``; ``integrator_dense.dense_lanes`` passes a lane's column of\n"
     "    its flat buffer). Straight-line code with no branch, so that ``dense_lanes`` compiles to SIMD\n"
     "    instructions over its lanes.",
     lambda: unrolled_lines(True)),
    ("dense_coefficients", '@njit(inline="always", **INTEGRATOR_JIT)',
     "x, y, vx, vy, xn, yn, vxn, vyn, axn, ayn, h, al, bk, cc, g, kst, dense, o, od, s",
     "The 7th-order interpolant of the step of size h from (x, y, vx, vy) to (xn, yn, vxn, vyn),\n"
     "    whose stages :func:`dop853_step_stages` left in ``kst`` and whose end has acceleration (axn, ayn):\n"
     "    three more stages (the tableau's nonzero entries), then ``dense[od + (4 i + d) s]``, i <\n"
     "    INTERPOLATOR_POWER (SciPy's DOP853 dense output); the stages in ``kst[o + (4 j + d) s]``, as\n"
     "    :func:`dop853_step_stages` leaves them. Straight-line code with no branch, as ``dense_lanes``\n"
     "    needs.", dense_coefficient_lines),
)
"""The generated module's functions: name, decorator, arguments, docstring, body."""

STEPS_FOOTER = '''

# --------------------------------------------------------------------------- cache guard
DEPENDENCY_STAMP = source_stamp(dynamics)
"""Fingerprint of the sources this module's machine code depends on (:mod:`slip_env.model.jit`)."""


@njit(cache=True)
def dependency_stamp():
    return DEPENDENCY_STAMP


refresh_stale_cache(dependency_stamp, globals(), DEPENDENCY_STAMP)
'''


def steps_module_source() -> str:
    """The text of :mod:`slip_env.model.dop853_steps` (see :mod:`slip_env.regenerate`)."""
    parts = [STEPS_HEADER]
    for name, decorator, args, doc, body in STEPS_FUNCTIONS:
        parts.append(f"\n\n{decorator}\ndef {name}({args}):\n    \"\"\"{doc}\"\"\"\n")
        parts += [w + "\n" for line in body() for w in _wrapped(line, "    ")]
    parts.append(STEPS_FOOTER)
    return "".join(parts)
