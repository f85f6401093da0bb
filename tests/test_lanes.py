"""Several runs per thread (``kernel.run_batch``: LANES runs at a time, their stances' DOP853 steps
in one SIMD loop, ``integrator.dop853_lanes``) give each run's result of one run at a time
(``kernel.run_batch_rows``, each row's ``run_until``) bit for bit: with falls, mixed schemes and
options in one batch, the fourth tactic pushing at an angle, records kept or not, a preset stop,
and batches smaller than the lanes."""

from __future__ import annotations

import numpy as np
import pytest

from slip_env.model import integrator as I
from slip_env.model import kernel as K
from slip_env.model.options import DEFAULT_OPTIONS
from slip_env.model.participants import get_participant
from slip_env.simulate import make_params, make_state, set_tactics
from slip_env.testing import batch_arrays, random_batch


def _both(params, states, store=True, stop=0):
    """(nsteps, summaries, records, final states) of run_batch and of run_batch_rows."""
    max_steps = K.max_steps_for(float(params[:, K.P_DUR].max(initial=20.0)))
    outs = []
    for fn in (K.run_batch, K.run_batch_rows):
        st = states.copy()
        summaries = np.full((len(params), K.NU), -1.0)
        recs = np.zeros((len(params), max_steps, K.NR) if store else (1, 1, K.NR))
        n = fn(params, st, max_steps, summaries, recs, store, np.array([stop], dtype=np.uint8))
        outs.append((n, summaries, recs, st))
    return outs


def _assert_same(a, b):
    for x, y in zip(a, b):
        assert x.shape == y.shape and x.tobytes() == y.tobytes()


def _mixed_batch(n: int, seed: int):
    """Rows of the default options, the force take-off rule with touchdown speed, a coarse dt, and
    the dense scheme, interleaved in one batch (each row carries its options in its params)."""
    option_sets = [DEFAULT_OPTIONS, DEFAULT_OPTIONS.replace(takeoff="force", speed_measure="touchdown"),
                   DEFAULT_OPTIONS.replace(dt_s=0.05, floor_frac=0.8), DEFAULT_OPTIONS.replace(stance_scheme="dense")]
    who, w, e = random_batch(n, seed)
    parts = [batch_arrays(who, w, e, opt, duration_s=20.0) for opt in option_sets]
    params = np.array([parts[i % 4][0][i] for i in range(n)])
    states = np.array([parts[i % 4][1][i] for i in range(n)])
    return params, states


@pytest.mark.parametrize("store", [True, False])
def test_lanes_give_each_run_alone_bit_for_bit(store):
    params, states = _mixed_batch(150, seed=3)
    lanes, rows = _both(params, states, store=store)
    _assert_same(lanes, rows)
    statuses = set(lanes[1][:, K.U_STATUS].astype(int))
    assert K.ST_OK in statuses and len(statuses) >= 3  # runs that finish and runs that fall, in one batch


def test_the_fourth_tactic_pushing_at_an_angle_bit_for_bit():
    """The push-off turned forward (a perpendicular force in the lanes' stance) as alone."""
    opt = DEFAULT_OPTIONS.replace(potential_tactic="push_angle")
    rng = np.random.default_rng(5)
    params = np.empty((40, K.NP))
    states = np.empty((40, K.NS))
    for i in range(40):
        p = get_participant(("P1", "P2", "P3", "P4")[i % 4])
        params[i] = make_params(p, (1.0, 1.0, 1.0, 1.0), p.table4_e_ref_j, opt, 20.0)
        states[i] = make_state(p, params[i])
        set_tactics(params[i], p, rng.uniform(0.0, 2.0, 4), opt)
    lanes, rows = _both(params, states)
    _assert_same(lanes, rows)
    assert np.count_nonzero(lanes[3][:, K.S_P]) >= 20  # the push turned (pperp != 0 in the stances)


@pytest.mark.parametrize("n_runs", [0, 1, 3, K.LANES + 1])
def test_batches_smaller_than_the_lanes(n_runs):
    params, states = _mixed_batch(max(n_runs, 1), seed=11)
    lanes, rows = _both(params[:n_runs], states[:n_runs])
    _assert_same(lanes, rows)


def test_a_preset_stop_runs_nothing():
    params, states = _mixed_batch(20, seed=2)
    (n, summaries, _, st), _ = _both(params, states, stop=1)
    assert not n.any() and np.all(summaries == -1.0) and st.tobytes() == states.tobytes()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_dop853_lanes_is_dop853_step_and_stance_accel_lane_by_lane(seed):
    rng = np.random.default_rng(seed)
    n = I.LANES
    lanes = np.full((I.LANE_BUF_ROWS, n), np.nan)
    lanes[I.LN_X] = rng.uniform(-0.5, 0.5, n)
    lanes[I.LN_Y] = rng.uniform(0.6, 1.0, n)
    lanes[I.LN_VX] = rng.uniform(1.0, 5.0, n)
    lanes[I.LN_VY] = rng.uniform(-1.0, 1.0, n)
    lanes[I.LN_AX] = rng.uniform(-30.0, 30.0, n)
    lanes[I.LN_AY] = rng.uniform(-30.0, 30.0, n)
    lanes[I.LN_H] = rng.uniform(1e-6, 0.03, n)
    lanes[I.LN_K] = rng.uniform(1e4, 1e5, n)
    lanes[I.LN_C] = rng.uniform(0.0, 500.0, n)
    lanes[I.LN_L0] = rng.uniform(0.9, 1.1, n)
    lanes[I.LN_M] = rng.uniform(40.0, 90.0, n)
    lanes[I.LN_G] = 9.81
    lanes[I.LN_PUSH] = rng.uniform(0.0, 300.0, n)
    lanes[I.LN_PPERP] = np.where(rng.random(n) < 0.5, 0.0, rng.uniform(-100.0, 100.0, n))
    buf = lanes.ravel().copy()  # the flat buffer: row r of lane j at r * LANES + j
    I.dop853_lanes(buf)
    out = buf.reshape(lanes.shape)
    assert out[:I.LANE_ROWS].tobytes() == lanes[:I.LANE_ROWS].tobytes()  # the inputs untouched
    for j in range(n):
        step = I.dop853_step(*lanes[:I.LANE_ROWS, j])
        accel = I.stance_accel(*step, *lanes[I.LN_K:I.LANE_ROWS, j])
        assert np.array(step + accel).tobytes() == out[I.LO_X:I.LANE_BUF_ROWS, j].tobytes()


@pytest.mark.parametrize("seed", [0, 1])
def test_dense_lanes_is_the_dense_step_and_its_dense_output_lane_by_lane(seed):
    from slip_env.model import integrator_dense as D

    rng = np.random.default_rng(seed)
    n = I.LANES
    lanes = np.full((D.DENSE_BUF_ROWS, n), np.nan)
    lanes[D.DN_X] = rng.uniform(-0.5, 0.5, n)
    lanes[D.DN_Y] = rng.uniform(0.6, 1.0, n)
    lanes[D.DN_VX] = rng.uniform(1.0, 5.0, n)
    lanes[D.DN_VY] = rng.uniform(-1.0, 1.0, n)
    lanes[D.DN_AX] = rng.uniform(-30.0, 30.0, n)
    lanes[D.DN_AY] = rng.uniform(-30.0, 30.0, n)
    lanes[D.DN_H] = rng.uniform(1e-6, 0.03, n)
    lanes[D.DN_AL] = rng.uniform(200.0, 2000.0, n)
    lanes[D.DN_BK] = rng.uniform(200.0, 2000.0, n)
    lanes[D.DN_CC] = rng.uniform(0.0, 10.0, n)
    lanes[D.DN_G] = 9.81
    buf = lanes.ravel().copy()
    D.dense_lanes(buf)
    out = buf.reshape(lanes.shape)
    assert out[:D.DENSE_IN_ROWS].tobytes() == lanes[:D.DENSE_IN_ROWS].tobytes()  # the inputs untouched
    for j in range(n):
        kst = np.full(4 * I.N_DENSE, np.nan)
        want = D.dop853_step_stages(*lanes[:D.DENSE_IN_ROWS, j], kst, 0, 1)
        assert np.array(want).tobytes() == out[D.DO_X:D.DO_VY + 1, j].tobytes()
        al, bk, cc, g = lanes[D.DN_AL:D.DN_G + 1, j]
        axn, ayn = D.stance_accel_dense(*want, al, bk, cc, g)
        dense = np.full(4 * I.N_INTERP, np.nan)
        D.dense_coefficients(*lanes[:4, j], *want, axn, ayn, lanes[D.DN_H, j], al, bk, cc, g, kst, dense, 0, 0, 1)
        got = np.full(4 * I.N_INTERP, np.nan)
        D.lane_dense(buf, j, got)
        assert np.isfinite(dense).all() and got.tobytes() == dense.tobytes()


def test_the_group_counter_hands_out_every_group_exactly_once():
    """``run_batch``'s threads take groups with ``kernel._take_next`` (one atomic increment): with 2
    threads racing for 200,000 values, each value is taken by exactly one call, and every loop
    iteration's last call finds the counter past the end (a plain load and store would hand some
    values out twice and skip none, or leave the counter short)."""
    import numba
    from numba import njit, prange

    take = K._take_next

    @njit(parallel=True)
    def hand_out(n, n_loops, counter, hits):
        for _ in prange(n_loops):
            g = take(counter)
            while g < n:
                hits[g] += 1
                g = take(counter)

    n, n_loops = 200_000, 8
    before = numba.get_num_threads()
    numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
    try:
        for _ in range(3):
            counter = np.zeros(1, dtype=np.int64)
            hits = np.zeros(n, dtype=np.int64)
            hand_out(n, n_loops, counter, hits)
            assert np.array_equal(hits, np.ones(n, dtype=np.int64))
            assert counter[0] == n + n_loops
    finally:
        numba.set_num_threads(before)


def test_run_batch_with_more_groups_than_threads_is_each_run_alone():
    """Many more groups than threads (the counter's common case, each thread taking several): the same
    bits as each row's run alone."""
    params, states = batch_arrays(*random_batch(3 * K.MIN_GROUPS * I.LANES + 5, 7), duration_s=3.0)
    lanes, rows = _both(params, states, store=False)
    _assert_same(lanes, rows)
