"""The DOP853 tableau written out in :mod:`slip_env.model.dop853`: SciPy's (public ``DOP853`` class
attributes) to the bit, and a tableau that satisfies the order conditions it claims, independently of
SciPy."""

from __future__ import annotations

import math
from itertools import product

import numpy as np
import pytest
from scipy.integrate import DOP853

from slip_env.model import dop853 as T


def test_tableau_is_scipys_bit_for_bit():
    n = T.N_STAGES
    assert (n, T.N_STAGES_EXTENDED, T.INTERPOLATOR_POWER) == (DOP853.n_stages, 16, DOP853.D.shape[0] + 3)
    assert np.array_equal(T.A, DOP853.A)
    assert np.array_equal(np.array(T.B), DOP853.B)
    assert np.array_equal(T.C_STEP, DOP853.C)
    assert np.array_equal(T.A_EXTENDED[n + 1:], DOP853.A_EXTRA)
    assert np.array_equal(np.array(T.C[n + 1:]), DOP853.C_EXTRA)
    assert np.array_equal(T.D, DOP853.D)
    # stage 12 is the derivative at the step's end (first same as last): a_12j = b_j, c_12 = 1
    assert np.array_equal(T.A_EXTENDED[n, :n], DOP853.B) and T.C[n] == 1.0


def test_tableau_is_explicit_and_consistent():
    a = T.A_EXTENDED
    assert [len(r) for r in T.A_ROWS] == list(range(T.N_STAGES_EXTENDED))
    assert np.all(np.triu(a) == 0.0)
    assert np.allclose(a.sum(axis=1), T.C, rtol=0, atol=1e-14)  # c_i = sum_j a_ij


def _trees(order: int):
    """Rooted trees up to ``order`` nodes as nested tuples of children (Butcher's trees)."""
    by_order = {1: [()]}
    for n in range(2, order + 1):
        out = set()

        def partitions(rest, smallest):  # multisets of subtree orders summing to rest
            if rest == 0:
                yield []
                return
            for k in range(smallest, rest + 1):
                for tail in partitions(rest - k, k):
                    yield [k, *tail]

        for parts in partitions(n - 1, 1):
            for choice in product(*(by_order[k] for k in parts)):
                out.add(tuple(sorted(choice)))
        by_order[n] = sorted(out)
    return [t for n in range(1, order + 1) for t in by_order[n]]


def _size(t) -> int:
    return 1 + sum(_size(c) for c in t)


def _gamma(t) -> int:
    return _size(t) * math.prod(_gamma(c) for c in t)


def _phi(t, a) -> np.ndarray:
    """Stage vector of tree t: prod over children of (A phi(child)) (the elementary weight's inner part)."""
    v = np.ones(a.shape[0])
    for c in t:
        v = v * (a @ _phi(c, a))
    return v


def test_step_satisfies_the_order_8_conditions():
    """b . phi(t) = 1 / gamma(t) for every rooted tree with at most 8 nodes (200 conditions): the step is
    of order 8 (Hairer, Norsett and Wanner, Solving ODEs I, section II.2)."""
    trees = _trees(8)
    assert len(trees) == 1 + 1 + 2 + 4 + 9 + 20 + 48 + 115
    b = np.array(T.B)
    worst = max(abs(b @ _phi(t, T.A) * _gamma(t) - 1.0) for t in trees)
    assert worst < 1e-12, worst


def test_step_is_not_of_order_9():
    """The check above can fail: the same conditions for 9 nodes do not all hold."""
    b = np.array(T.B)
    nine = [t for t in _trees(9) if _size(t) == 9]
    assert max(abs(b @ _phi(t, T.A) * _gamma(t) - 1.0) for t in nine) > 1e-6


def test_dense_output_is_of_order_7():
    """The interpolant built from the 16 stages, as the kernel builds it, reproduces y(t) = exp(t)
    (y' = y) over one step to the 7th order: the error at mid-step falls ~2^8 x per halving of h."""

    def mid_error(h: float) -> float:
        a, c = T.A_EXTENDED, np.array(T.C)
        k = np.zeros(T.N_STAGES_EXTENDED)
        for i in range(T.N_STAGES_EXTENDED):
            k[i] = 1.0 + h * (a[i, :i] @ k[:i])  # y' = y from y0 = 1
        y1 = 1.0 + h * (np.array(T.B) @ k[: T.N_STAGES])
        f_old = k[0]
        delta = y1 - 1.0
        f_new = k[T.N_STAGES]  # the derivative at the end (stage 12)
        r = np.empty(T.INTERPOLATOR_POWER)
        r[0] = delta
        r[1] = h * f_old - delta
        r[2] = 2.0 * delta - h * (f_new + f_old)
        r[3:] = h * (T.D @ k)
        x = 0.5  # SciPy's Dop853DenseOutput: y(t0 + x h) = y0 + sum_j r_j * p_j(x), p alternating x, 1 - x
        y, p = 1.0, 1.0
        for j in range(T.INTERPOLATOR_POWER):
            p *= x if j % 2 == 0 else 1.0 - x
            y += r[j] * p
        assert np.allclose(c[: T.N_STAGES], DOP853.C)
        return abs(y - math.exp(0.5 * h))

    e1, e2 = mid_error(0.4), mid_error(0.2)
    assert e1 > 0.0 and 2.0 ** 7.5 < e1 / e2 < 2.0 ** 9.5, (e1, e2, e1 / e2)


@pytest.mark.parametrize("with_stages", [False, True])
def test_unrolled_source_skips_the_zero_entries(with_stages):
    src = T.unrolled_source(with_stages)
    assert src.count("stance_accel") == T.N_STAGES - 1
    n_nonzero = int(np.count_nonzero(T.A))
    assert src.count(" = h * ") == n_nonzero
    assert ("kst[" in src) == with_stages
