"""The look-ahead filters (agents.lookahead: safety and rollout), the env copies they step, and
their use by agents.tune."""

from __future__ import annotations

import json

import numpy as np
import pytest

from agents.generalist import ADULT_DIR, GeneralistPolicy, run_generalist
from agents.lookahead import (LOOKAHEAD_STRIDES, LookaheadFilter, RolloutFilter, fallback_actions, make_filter,
                              rollout_candidates)
from conftest import same_run


def test_fallback_actions_are_the_81_smallest_first():
    g = fallback_actions(4)
    assert g.shape == (81, 4) and len({tuple(r) for r in g}) == 81
    assert set(np.unique(g)) == {-1.0, 0.0, 1.0}
    assert (g[0] == 0).all()
    size = (g ** 2).sum(axis=1)
    assert (np.diff(size) >= 0).all() and size[-1] == 4


def test_a_run_that_does_not_fall_is_unchanged_by_the_filter():
    """Where no look-ahead falls, the filtered run is the policy's run bit for bit (the env's state is
    restored exactly after each look-ahead); the look-ahead's strides are counted."""
    pol = GeneralistPolicy()
    plain = run_generalist(pol, ["P1", "P3"], seed=0, init_noise=0.0)
    la = LookaheadFilter(pol, 4)
    filtered = run_generalist(pol, ["P1", "P3"], seed=0, init_noise=0.0, lookahead=la)
    assert all(same_run(a, b) for a, b in zip(plain, filtered))
    assert (la.replaced == 0).all()
    steps = np.array([e.episodes[0].steps for e in plain])
    assert ((la.strides_simulated > 3 * steps) & (la.strides_simulated <= 4 * steps)).all()


def test_the_filter_keeps_a_runner_on_its_feet():
    """Adult test runner 10 from its init_noise-1 start (seed 10): the adult generalist alone falls
    after 9 strides; with the default look-ahead a step runs a fallback and the run lasts its 60 s."""
    from slip_env.population import draw_runner

    pol = GeneralistPolicy(ADULT_DIR)
    p = draw_runner("test", 10, population="adult").participant
    (plain,) = run_generalist(pol, [p], seed=10, init_noise=1.0)
    assert plain.n_falls == 1 and plain.status == "apex_below_touchdown"
    la = LookaheadFilter(pol, LOOKAHEAD_STRIDES)
    (safe,) = run_generalist(pol, [p], seed=10, init_noise=1.0, lookahead=la)
    assert safe.n_falls == 0 and safe.episodes[0].status == "ok" and safe.episodes[0].steps > 100
    assert la.replaced[0] >= 1 and la.strides_simulated[0] > safe.episodes[0].steps


def test_the_filter_refuses_what_it_cannot_do():
    from agents.baseline import IntegralTuner
    from agents.evaluate import evaluate_runners

    with pytest.raises(ValueError, match=r"lookahead strides must be an integer in \[1, 100\]"):
        LookaheadFilter(GeneralistPolicy(), 0)
    tuner = IntegralTuner("P1")
    with pytest.raises(ValueError, match="without recurrent state"):
        evaluate_runners(tuner, ["P1"], env_id="SlipRun-v0", action_filter=LookaheadFilter(tuner, 2))
    with pytest.raises(ValueError, match="must be of the policy that runs"):
        run_generalist(GeneralistPolicy(), ["P1"], lookahead=LookaheadFilter(GeneralistPolicy(ADULT_DIR), 2))


def test_tune_with_and_without_the_filter(tmp_path):
    from agents.tune import main

    on, off = tmp_path / "on.json", tmp_path / "off.json"
    assert main(["--participant", "P1", "--lookahead", "safety", "--json", str(on)]) == 0
    assert main(["--participant", "P1", "--lookahead-strides", "0", "--json", str(off)]) == 0
    a, b = json.loads(on.read_text()), json.loads(off.read_text())
    assert a["lookahead"] == "safety" and b["lookahead"] is None
    assert a["lookahead_strides"] == LOOKAHEAD_STRIDES and b["lookahead_strides"] == 0
    assert b["lookahead_strides_simulated"] == 0 and b["lookahead_replaced"] == 0
    assert a["strides_simulated"] == b["strides_simulated"] + a["lookahead_strides_simulated"]
    assert a["lookahead_strides_simulated"] > 0 and a["lookahead_replaced"] == 0
    for k in ("status", "weights", "e_ref_j", "stride_m", "cadence_hz", "time_to_target_s"):
        assert a[k] == b[k], k


def test_tune_refuses_a_bad_lookahead(capsys):
    from agents.tune import main

    with pytest.raises(SystemExit) as e:
        main(["--participant", "P1", "--lookahead-strides", "101"])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--lookahead-strides" in err[0] and "100" in err[0]


def test_the_filter_keeps_the_policys_own_actions_and_dtype():
    """A constant float64 action (the paper's Table 4 strategy on SlipRun-v0) runs the same with
    the filter as without: the filter copies the actions, it does not round them to float32."""
    from agents.baseline import TacticsPolicy
    from agents.evaluate import evaluate_runners

    pol = TacticsPolicy.table4("P1")
    assert pol.action.dtype == np.float64
    (plain,) = evaluate_runners(pol, ["P1"], env_id="SlipRun-v0")
    la = LookaheadFilter(pol, 2)
    (filtered,) = evaluate_runners(pol, ["P1"], env_id="SlipRun-v0", action_filter=la)
    assert same_run(plain, filtered) and la.replaced[0] == 0


# --------------------------------------------------------------------------- env copies
def _env(n_rows=3):
    from slip_env.env import SlipRunV1VectorEnv

    env = SlipRunV1VectorEnv(n_rows, participant=["P1", "P2", "P3"][:n_rows], init_noise=0.5)
    env.reset(seed=7)
    return env


def _actions(n, seed):
    return np.random.default_rng(seed).uniform(-1, 1, (n, 4))


def test_a_copy_of_rows_steps_as_those_rows_do_and_leaves_the_env_alone():
    env = _env()
    env.step_arrays(_actions(3, 0))
    rows = [2, 0, 2]
    copy = env.copy_rows(rows)
    before = env.get_state()
    for s in range(1, 6):
        obs_c, info_c, _, _ = copy.step_arrays(_actions(3, s)[rows])
    after = env.get_state()
    assert all(np.array_equal(before[1][k], after[1][k], equal_nan=True) for k in before[1])
    for s in range(1, 6):
        obs, info, _, _ = env.step_arrays(_actions(3, s))
    assert np.array_equal(obs_c, obs[rows]) and np.array_equal(info_c, info[rows], equal_nan=True)
    assert [c.participant.name for c in copy.configs] == ["P3", "P1", "P3"]
    copy.load_rows(env, rows)  # brought up to date: it now steps as the env's rows again
    obs_c, info_c, _, _ = copy.step_arrays(_actions(3, 9)[rows])
    obs, info, _, _ = env.step_arrays(_actions(3, 9))
    assert np.array_equal(obs_c, obs[rows]) and np.array_equal(info_c, info[rows], equal_nan=True)


def test_a_copy_of_many_rows_steps_over_threads_as_those_rows_do():
    """A copy of THREADED_COPY_ROWS rows or more steps over numba's threads, bit for bit as its rows;
    its generators are its own (loading it again leaves the source's alone)."""
    from slip_env.env.vector import THREADED_COPY_ROWS

    env = _env()
    env.step_arrays(_actions(3, 0))
    rows = [i % 3 for i in range(THREADED_COPY_ROWS + 2)]
    copy = env.copy_rows(rows)
    assert copy._batch.threaded and not env._batch.threaded and not env.copy_rows([0, 1])._batch.threaded
    for s in range(1, 4):
        obs_c, info_c, _, _ = copy.step_arrays(_actions(3, s)[rows])
    for s in range(1, 4):
        obs, info, _, _ = env.step_arrays(_actions(3, s))
    assert np.array_equal(obs_c, obs[rows]) and np.array_equal(info_c, info[rows], equal_nan=True)
    copy.load_rows(env, rows)
    assert all(copy._rngs[j] is not env._rngs[i] for j, i in enumerate(rows))
    assert len({id(g) for g in copy._rngs}) == len(rows)
    assert all(copy._rngs[j].bit_generator.state == env._rngs[i].bit_generator.state for j, i in enumerate(rows))


def test_copy_rows_and_load_rows_refuse_what_does_not_fit():
    env = _env()
    for bad in ([], [3], [-1], [0.5], [[0]], [True]):
        with pytest.raises(ValueError, match=r"rows must be a non-empty list of row indices in 0\.\.2"):
            env.copy_rows(bad)
    copy = env.copy_rows([0, 1])
    with pytest.raises(ValueError, match="is not source.copy_rows"):
        copy.load_rows(env, [1, 0])
    with pytest.raises(ValueError, match="is not source.copy_rows"):
        copy.load_rows(env, [0, 1, 2])


# --------------------------------------------------------------------------- rollout
def test_rollout_candidates_are_the_policys_action_then_its_nudges():
    a = np.array([[0.0, 0.9, -1.0], [0.5, 0.5, 0.5]])
    c = rollout_candidates(a, (0.25,))
    assert c.shape == (7, 2, 3) and np.array_equal(c[0], a)
    assert np.allclose(c[1, 0], [0.25, 0.9, -1.0]) and np.allclose(c[2, 0], [-0.25, 0.9, -1.0])
    assert np.allclose(c[3, 0], [0.0, 1.0, -1.0])  # (clipped to the action space)
    assert np.allclose(c[6, 0], [0.0, 0.9, -1.0]) and np.allclose(c[6, 1], [0.5, 0.5, 0.25])
    assert rollout_candidates(a, (0.25, 1.0)).shape == (13, 2, 3)


def test_the_rollout_meets_where_the_safety_filter_misses():
    """Adult test runner 1 from its init_noise-1 start (seed 1): with the safety filter the adult
    generalist runs the 60 s but misses the target; the rollout look-ahead meets it, and counts the
    strides of every candidate's look-ahead."""
    from agents.generalist import met_in_run
    from slip_env.population import draw_runner

    pol = GeneralistPolicy(ADULT_DIR)
    p = draw_runner("test", 1, population="adult").participant
    (safe,) = run_generalist(pol, [p], seed=1, init_noise=1.0, lookahead=make_filter(pol, "safety", 16))
    assert safe.n_falls == 0 and not met_in_run(safe)
    ro = make_filter(pol, "rollout", 16)
    assert isinstance(ro, RolloutFilter)
    (run,) = run_generalist(pol, [p], seed=1, init_noise=1.0, lookahead=ro)
    assert run.n_falls == 0 and met_in_run(run)
    steps = run.episodes[0].steps
    assert ro.replaced[0] >= 1 and 9 * 16 * (steps - 16) < ro.strides_simulated[0] <= 9 * 16 * steps


def test_the_rollout_refuses_bad_nudges_and_make_filter_a_bad_mode():
    for bad in ((), (0.0,), (2.5,), (True,), ("0.1",)):
        with pytest.raises(ValueError, match=r"rollout deltas must be one or more numbers in \(0, 2\]"):
            RolloutFilter(GeneralistPolicy(), 4, deltas=bad)
    with pytest.raises(ValueError, match="look-ahead must be one of rollout, safety"):
        make_filter(GeneralistPolicy(), "greedy", 4)
    assert make_filter(GeneralistPolicy(), "rollout", 0) is None


def test_tune_takes_the_rollout_by_default(tmp_path):
    """P1 with agents.tune's defaults: the rollout look-ahead, named in the JSON, its strides counted
    in the run's cost; the target met, no later than the policy alone meets it."""
    from agents.tune import main

    on, off = tmp_path / "on.json", tmp_path / "off.json"
    assert main(["--participant", "P1", "--json", str(on)]) == 0
    assert main(["--participant", "P1", "--lookahead-strides", "0", "--json", str(off)]) == 0
    a, b = json.loads(on.read_text()), json.loads(off.read_text())
    assert a["lookahead"] == "rollout" and a["lookahead_strides"] == LOOKAHEAD_STRIDES
    own = a["strides_simulated"] - a["lookahead_strides_simulated"]
    assert 9 * 16 * (own - 16) < a["lookahead_strides_simulated"] <= 9 * 16 * own
    assert a["status"] == b["status"] == "met" and a["time_to_target_s"] <= b["time_to_target_s"]
    assert a["lookahead_replaced"] >= 1
