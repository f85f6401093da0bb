"""The tactics as a table: a tactic defined in the test suite alone (tests/toy_tactic.py) runs
through simulate, the env, CMA-ES and the grid, with one more weight; with its weight 0 every
output is the three tactics' run, bit for bit."""

import math

import gymnasium as gym
import numpy as np
import pytest

import slip_env  # noqa: F401  (registers the envs)
from slip_env import simulate
from slip_env.model import kernel as K
from slip_env.model import tactics as T
from slip_env.model.options import ModelOptions
from slip_env.simulate import simulate_batch

from toy_tactic import TOY, TOY_BASE_GAIN_N_PER_MPS, TOY_NAME

FIVE = ModelOptions(potential_tactic="landing_angle", extra_tactics=(TOY_NAME,))
FOUR = ModelOptions(extra_tactics=(TOY_NAME,))


def test_the_built_in_table_is_the_paper_plus_the_fourth():
    assert [t.label for t in T.PAPER_TACTICS] == ["w_k", "w_theta", "w_f"]
    assert ModelOptions().weight_labels == ("w_k", "w_theta", "w_f")
    assert ModelOptions(potential_tactic="rest_length").weight_labels == ("w_k", "w_theta", "w_f", "w_p")
    assert FIVE.weight_labels == ("w_k", "w_theta", "w_f", "w_p", "w_s") and FIVE.n_tactics == 5
    assert FOUR.tactics[-1] is TOY
    # an options value without extra tactics writes the same JSON as before they existed
    assert "extra_tactics" not in ModelOptions().as_dict()
    assert ModelOptions(**{**FOUR.as_dict()}) == FOUR  # read back from its JSON (a list)


def test_the_kernel_rows_are_the_table():
    run = simulate("P3", (0.7, 1.2, 0.9, 1.5), 930.0, options=FOUR, duration_s=2)
    par = run.params
    assert par[K.P_NTAC] == 4
    row = par[K.P_TACTICS + 3 * K.NTC: K.P_TACTICS + 4 * K.NTC]
    assert tuple(row) == (T.SIGNALS.index("speed_error"), T.ACTUATORS.index("push_off_force"),
                          1.5 * TOY_BASE_GAIN_N_PER_MPS, 1.0, 1.0)
    theta = par[K.P_TACTICS + 1 * K.NTC: K.P_TACTICS + 2 * K.NTC]  # reversed sign by default
    assert theta[K.TC_GAIN] == -1.2 * run.participant.k_theta_base
    deg = simulate("P3", (1, 1, 1), options=ModelOptions(angle_units="deg"), duration_s=1).params
    assert deg[K.P_TACTICS + K.NTC + K.TC_SCALE] == math.pi / 180.0


@pytest.mark.parametrize("integrator", ["fast", "reference"])
def test_weight_zero_is_the_three_tactics_bit_for_bit(integrator):
    three = simulate("P2", (0.6, 1.3, 0.8), 925.0, duration_s=10, integrator=integrator)
    toy = simulate("P2", (0.6, 1.3, 0.8, 0.0), 925.0, duration_s=10, options=FOUR, integrator=integrator)
    assert np.array_equal(three.records, toy.records)


def test_its_control_law_is_the_documented_one():
    w = (0.6, 1.3, 0.8, 1.0)
    run = simulate("P2", w, 925.0, duration_s=20, options=FOUR)
    p = run.participant
    f_in, energy, speed = run.column("f_in_n"), run.column("energy_j"), run.column("speed_mps")
    # f_in(i+1) - f_in(i) = K_f (E_ref - E(i)) + w_s K_s (v_ref - v_ave(i))
    expected = w[2] * p.k_f_base * (925.0 - energy[:-1]) + w[3] * TOY_BASE_GAIN_N_PER_MPS * (p.v_ref_mps - speed[:-1])
    assert np.allclose(np.diff(f_in), expected, rtol=1e-12, atol=1e-9)
    three = simulate("P2", w[:3], 925.0, duration_s=20)
    n = min(len(f_in), len(three.column("stride_m")))
    assert not np.array_equal(run.column("stride_m")[:n], three.column("stride_m")[:n])


def test_batches_and_five_tactics():
    rng = np.random.default_rng(0)
    W = rng.uniform(0.0, 2.0, (6, 5))
    E = rng.uniform(900.0, 960.0, 6)
    b = simulate_batch("P1", W, E, duration_s=5, options=FIVE)
    for i in range(6):
        one = simulate("P1", tuple(W[i]), float(E[i]), duration_s=5, options=FIVE).summary
        assert b["stride_m"][i] == one.stride_m and b["n_steps"][i] == one.n_steps
    with pytest.raises(ValueError, match=r"w_k, w_theta, w_f, w_p, w_s"):
        simulate_batch("P1", W[:, :4], E, duration_s=5, options=FIVE)


def test_the_env_takes_one_more_action_entry_and_runs_as_simulate():
    env = gym.make("SlipRun-v1", participant="P3", options=FOUR, control_filter=1.0, init_noise=0.0)
    assert env.action_space.shape == (5,)  # w_k, w_theta, w_f, E_ref, then w_s
    action = np.array([-0.2, 0.3, 0.1, 0.0, 0.5])
    weights, e_ref = env.unwrapped.action_to_controls(action)
    assert weights == pytest.approx((0.8, 1.3, 1.1, 1.5))
    env.reset(seed=0)
    strides = []
    for _ in range(40):
        _, _, term, trunc, info = env.step(action)
        assert not term
        strides.append(info["stride_m"])
    run = simulate("P3", weights, e_ref, duration_s=60, options=FOUR)
    assert strides[1:] == run.column("stride_m")[1:40].tolist()  # (step 0 has no stride yet)
    env.close()


def test_the_env_with_weight_zero_is_the_three_tactics_env():
    def rollout(options, action):
        env = gym.make("SlipRun-v1", participant="P1", options=options, control_filter=1.0)  # w_s = 0 at once
        obs, _ = env.reset(seed=4)
        out = [obs]
        rng = np.random.default_rng(2)
        for _ in range(40):
            a = np.append(rng.uniform(-0.1, 0.1, 4), action)
            obs, r, term, trunc, _ = env.step(a)
            out.append(np.append(obs, [r, term]))
            if term or trunc:
                break
        return np.concatenate(out)

    three = rollout(ModelOptions(), [])
    assert len(three) > 20 * 20 and np.array_equal(three, rollout(FOUR, [-1.0]))  # w_s = 1 + a = 0


def test_cmaes_tunes_five_weights():
    from agents.cmaes import CMAESConfig, run_cmaes

    r = run_cmaes("P3", CMAESConfig(max_evals=16, duration_s=10, popsize=8), options=FOUR)
    assert len(r.weights) == 4 and all(0.0 <= w <= 2.0 for w in r.weights)
    assert r.evals == 16 and math.isfinite(r.loss)
    again = simulate("P3", r.weights, r.e_ref_j, duration_s=10, options=FOUR).summary
    assert again.status == r.status


def test_the_grid_has_one_axis_per_tactic(tmp_path):
    from agents.grid import run_grid

    s = run_grid("P3", tmp_path, w_step=2.0, e_step=150.0, e_span=150.0, duration_s=2.0, options=FOUR,
                 progress=False, workers=1)
    df = s.load()
    assert s.n_runs == 2**4 * 2 == len(df)
    assert list(df.columns[1:6]) == ["w_k", "w_theta", "w_f", "w_s", "e_ref_j"]
    for r in df.sample(4, random_state=0).itertuples():
        one = simulate("P3", (r.w_k, r.w_theta, r.w_f, r.w_s), r.e_ref_j, duration_s=2.0, options=FOUR).summary
        assert one.stride_m == r.stride_m and one.n_steps == r.n_steps


def test_registration_and_options_are_checked():
    with pytest.raises(ValueError, match="already registered"):
        T.register_tactic(TOY)
    with pytest.raises(ValueError, match="weight label 'w_k'"):
        T.register_tactic(T.Tactic("another", "w_k", "speed_error", "stiffness", lambda p, o: 1.0))
    with pytest.raises(ValueError, match="signal must be one of"):
        T.Tactic("bad", "w_bad", "jerk", "stiffness", lambda p, o: 1.0)
    with pytest.raises(ValueError, match="no tactic named 'nope' is registered"):
        ModelOptions(extra_tactics=("nope",))
    with pytest.raises(ValueError, match="built-in"):
        ModelOptions(extra_tactics=("stiffness",))
    with pytest.raises(ValueError, match="twice"):
        ModelOptions(extra_tactics=(TOY_NAME, TOY_NAME))
    with pytest.raises(ValueError, match="SlipRun-v1 option"):
        gym.make("SlipRun-v0", participant="P1", options=FOUR)


def test_a_strategy_travels_from_a_tuner_to_simulate():
    from slip_env import Strategy

    run = simulate("P3", (0.7, 1.2, 0.9), 930.0, duration_s=5)
    assert run.strategy == Strategy((0.7, 1.2, 0.9), 930.0)
    again = simulate("P3", run.strategy, duration_s=5)
    assert np.array_equal(again.records, run.records)
    assert run.strategy.as_dict(ModelOptions().weight_labels) == {"w_k": 0.7, "w_theta": 1.2, "w_f": 0.9,
                                                                  "e_ref_j": 930.0}
    with pytest.raises(ValueError, match="e_ref_j is given twice"):
        simulate("P3", run.strategy, 930.0)


def test_the_table_is_part_of_a_grid_signature():
    from agents.grid.spec import CODE_FILES

    assert "model/tactics.py" in CODE_FILES  # its base gains and signs decide every run's result
    import slip_env
    from pathlib import Path

    model = Path(slip_env.__file__).parent / "model"
    compiled = {f"model/{p.name}" for p in model.glob("*.py") if "@njit" in p.read_text()}
    assert compiled - {"model/jit.py"} <= set(CODE_FILES), "every compiled model module enters the fingerprint"


def test_an_installed_package_offers_a_tactic_through_an_entry_point(monkeypatch, capsys):
    """A package's ``sliprun.tactics`` entry point is loaded when its name is first asked for,
    so the command line's --extra-tactics reaches it."""
    import importlib.metadata as md

    from slip_env.cli import main

    plugin = T.Tactic("stiffness_from_energy", "w_ke", "energy_error", "stiffness", lambda p, o: 2.0)

    class EP:
        name, value = "stiffness_from_energy", "a_package:TACTIC"

        def load(self):
            return plugin

    monkeypatch.setattr(T, "_plugins_loaded", False)
    monkeypatch.setattr(md, "entry_points", lambda group: [EP()] if group == T.ENTRY_POINT_GROUP else [])
    monkeypatch.setattr(T, "_REGISTRY", dict(T._REGISTRY))
    assert main(["simulate", "--participant", "P3", "--duration", "5", "--weights", "1,1,1,0.5",
                 "--extra-tactics", "stiffness_from_energy"]) == 0
    assert "stride" in capsys.readouterr().out
    assert T.registered_tactic("stiffness_from_energy") is plugin
