"""The look-ahead safety filter (agents.lookahead) and its use by agents.tune."""

from __future__ import annotations

import json

import numpy as np
import pytest

from agents.generalist import ADULT_DIR, GeneralistPolicy, run_generalist
from agents.lookahead import LOOKAHEAD_STRIDES, LookaheadFilter, fallback_actions


def same_run(a, b) -> bool:
    ea, eb = a.episodes[0], b.episodes[0]
    return (a.status == b.status and ea.steps == eb.steps and a.stride_m == b.stride_m
            and a.cadence_hz == b.cadence_hz and a.weights == b.weights and a.e_ref_j == b.e_ref_j
            and ea.time_to_target_s == eb.time_to_target_s and a.mean_return == b.mean_return)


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
    assert main(["--participant", "P1", "--json", str(on)]) == 0
    assert main(["--participant", "P1", "--lookahead-strides", "0", "--json", str(off)]) == 0
    a, b = json.loads(on.read_text()), json.loads(off.read_text())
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
