"""agents.cmaes: the action map, the grid's criterion as the loss, and the tuner itself."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from agents import grid
from agents.cmaes import FEASIBLE_BELOW, CMAESConfig, batch_loss, run_cmaes
from slip_env.model.participants import get_participant
from slip_env.measure import match_error, meets_target
from slip_env.simulate import simulate, simulate_batch
from slip_env.strategy import actions_to_strategies, strategy_to_action


def test_action_map_matches_the_env_and_round_trips():
    from slip_env.env import SlipRunEnv

    env = SlipRunEnv("P2")
    z = np.array([[-1.0, 0.0, 1.0, -1.0], [0.3, -0.2, 0.5, 0.1], [2.0, -3.0, 0.0, 5.0]])
    w, e = actions_to_strategies(z, 890.0)
    for i in range(len(z)):
        ww, ee = env.action_to_controls(z[i])
        assert np.allclose(w[i], ww, atol=1e-12) and e[i] == pytest.approx(ee, abs=1e-9)
    assert np.allclose(strategy_to_action(w[1], e[1], 890.0), z[1])


def test_loss_is_the_grids_criterion_and_ranks_falls_last():
    p = get_participant("P1")
    weights = np.array([[0.6, 1.2, 0.6], [1.0, 1.0, 1.0], [0.0, 0.0, 1.0], [1.0, 1.0, 1.0], [0.02, 1.0, 1.0]])
    e_ref = np.array([936.0, 933.0, 900.0, 1200.0, 950.0])
    b = simulate_batch(p, weights, e_ref)
    loss = batch_loss(b, p, p.targets(), 60.0)
    df = pd.DataFrame({"status": b["status_name"], "settled": b["settled"].astype(bool), "speed_mps": b["speed_mps"]})
    feasible = grid.speed_objective(df, p.v_ref_mps)
    assert feasible[:2].all() and not feasible[2]  # index 2 falls (w_theta = 0, E_min)
    want = match_error(b["stride_m"], b["cadence_hz"], 0.797, 2.79) ** 2
    assert np.allclose(loss[feasible], want[feasible], rtol=1e-12)
    assert (loss[feasible] < FEASIBLE_BELOW).all() and (loss[~feasible] >= FEASIBLE_BELOW).all()
    assert loss[2] >= 100.0 > loss[~feasible & (b["status"] == 0)].max()


def test_meets_target_is_the_issue_box():
    assert meets_target(0.002, -0.01) and meets_target(-0.0019, 0.0)
    assert not meets_target(0.0021, 0.0) and not meets_target(0.0, 0.0101)


@pytest.fixture(scope="module")
def p3_run():
    return run_cmaes("P3", CMAESConfig(seed=1, max_evals=400))


def test_cmaes_reaches_the_target_and_reports_its_cost(p3_run):
    r = p3_run
    assert r.status == "ok" and r.loss < FEASIBLE_BELOW
    assert meets_target(r.stride_error_m, r.cadence_error_hz)
    assert abs(r.speed_mps - 2.22) <= grid.SPEED_TOL_MPS
    assert r.evals_to_target is not None and r.strides_to_target <= r.strides_simulated
    assert r.evals == 400 == r.history[-1]["evals"]
    assert 100 * r.evals < r.strides_simulated < 250 * r.evals  # 60 s runs have ~130-170 steps
    # the reported outcome is what the simulator gives for the reported strategy
    s = simulate("P3", weights=r.weights, e_ref_j=r.e_ref_j).summary
    assert s.stride_m == pytest.approx(r.stride_m, abs=2e-6) and s.cadence_hz == pytest.approx(r.cadence_hz, abs=1e-5)
    assert all(0.0 <= w <= 2.0 for w in r.weights) and 770.0 <= r.e_ref_j <= 1070.0
    best = [h["best_loss"] for h in r.history]
    assert best == sorted(best, reverse=True)  # best-so-far never gets worse


def test_same_seed_same_result(p3_run):
    again = run_cmaes("P3", CMAESConfig(seed=1, max_evals=400))
    assert again.weights == p3_run.weights and again.e_ref_j == p3_run.e_ref_j
    other = run_cmaes("P3", CMAESConfig(seed=2, max_evals=80))
    assert other.e_ref_j != p3_run.e_ref_j


def test_stop_at_target_stops_early():
    r = run_cmaes("P4", CMAESConfig(seed=0, max_evals=1200, stop_at_target=True))
    assert r.stop_reason == "target" and r.evals == r.evals_to_target and r.evals < 1200


@pytest.mark.parametrize("budget, runs", [(8, 8), (12, 8), (16, 16), (20, 16)])
def test_the_budget_is_never_exceeded(monkeypatch, budget, runs):
    """At most ``max_evals`` simulations, in whole generations of 8 (cma's own maxfevals check
    lets one more generation run: a budget of 8 ran 16)."""
    import agents.cmaes as C

    simulated = []

    def counting(p, weights, *a, **kw):
        simulated.append(len(weights))
        return simulate_batch(p, weights, *a, **kw)

    monkeypatch.setattr(C, "simulate_batch", counting)
    r = run_cmaes("P3", CMAESConfig(seed=0, max_evals=budget, duration_s=2.0))
    assert sum(simulated) == r.evals == runs and r.stop_reason == "maxfevals"
    assert len(r.history) == runs // 8


@pytest.mark.parametrize("kw, name", [
    ({"seed": -1}, "seed"), ({"max_evals": 7}, r"max_evals must be an integer >= popsize \(8\)"),
    ({"sigma0": 0.0}, "sigma0"), ({"sigma0": 3.0}, "sigma0"),
    ({"x0": (0.0, 0.0, 0.0)}, "x0"), ({"x0": (0.0, 0.0, 0.0, 1.5)}, "x0[3]"), ({"popsize": 1}, "popsize"),
    ({"max_evals": 1}, "max_evals"), ({"duration_s": 0.0}, "duration_s"), ({"speed_tol_mps": -1.0}, "speed_tol_mps"),
])
def test_bad_config_names_the_parameter(kw, name):
    with pytest.raises(ValueError, match=name.replace("[", r"\[").replace("]", r"\]")):
        CMAESConfig(**kw)
