"""The fourth, potential-energy tactic T_p (ModelOptions.potential_tactic; docs/MODEL.md, "The fourth
tactic"): off leaves every output as it was; on, it is the kernel's documented feedback, the same in
the fast and the reference integrator, and bad input is refused before any work."""

from __future__ import annotations

import numpy as np
import pytest

from slip_env import simulate, simulate_batch
from slip_env.model import kernel as K
from slip_env.model.layout import RECORD
from slip_env.model.options import K_P_BASE, POTENTIAL_TACTICS, ModelOptions
from slip_env.model.participants import get_participant

ACTUATORS = [a for a in POTENTIAL_TACTICS if a != "off"]


def test_off_is_the_default_and_its_json_has_no_new_keys():
    o = ModelOptions()
    assert o.potential_tactic == "off" and o.n_tactics == 3 and o.k_p_base_value == 0.0
    assert "potential_tactic" not in o.as_dict() and "k_p_base" not in o.as_dict()
    assert "potential_tactic" in ModelOptions(potential_tactic="push_angle").as_dict()


@pytest.mark.parametrize("actuator", ACTUATORS)
def test_w_p_zero_runs_the_three_tactic_model_bit_for_bit(actuator):
    # K_p = 0: the control p stays 0, so every record is the three-tactic run's
    a = simulate("P2", None, None)
    b = simulate("P2", get_participant("P2").table4_weights + (0.0,), None,
                 options=ModelOptions(potential_tactic=actuator))
    assert a.status == b.status == "ok"
    assert np.array_equal(a.records, b.records)


@pytest.mark.parametrize("actuator", ACTUATORS)
def test_the_control_is_the_documented_sum_of_feedbacks(actuator):
    o = ModelOptions(potential_tactic=actuator)
    run = simulate("P3", None, None, options=o, duration_s=5)
    par = run.params
    amps = run.column("amplitude_m")
    e_p = par[K.P_M] * par[K.P_G] * (par[K.P_AREF] - amps)
    sign = 1.0 if actuator == "landing_angle" else -1.0
    k_p = sign * par[K.P_TACTICS + 3 * K.NTC + K.TC_GAIN]  # T_p is the fourth row of the tactic table
    # the first update (after step 0, whose amplitude starts at the initial apex) is skipped
    expected_p = sign * k_p * np.concatenate([[0.0, 0.0], np.cumsum(e_p[1:-1])])
    three = simulate("P3", None, None, duration_s=5)  # the three tactics alone, for the landing angle's part
    assert k_p == K_P_BASE[actuator] and par[K.P_AREF] == pytest.approx(0.0468)
    if actuator == "landing_angle":  # the recorded landing angle is theta + p
        theta_tactic = run.column("theta_rad") - expected_p
        assert abs(theta_tactic[0] - three.column("theta_rad")[0]) < 1e-15
        assert np.abs(expected_p).max() > 1e-4
    else:  # the landing height L0 cos(theta) shows the rest length in effect
        l0 = run.column("touchdown_height_m") / np.cos(run.column("theta_rad"))
        if actuator == "rest_length":
            assert np.allclose(l0, par[K.P_L0] + expected_p, rtol=0, atol=1e-12)
        else:
            assert np.allclose(l0, par[K.P_L0], rtol=0, atol=1e-12)
    assert not np.array_equal(run.column("amplitude_m"), three.column("amplitude_m")[: len(amps)])


@pytest.mark.parametrize("actuator", ACTUATORS)
def test_fast_and_reference_integrators_agree_with_the_tactic_on(actuator):
    o = ModelOptions(potential_tactic=actuator)
    a = simulate("P3", None, None, options=o, duration_s=4)
    b = simulate("P3", None, None, options=o, duration_s=4, integrator="reference")
    assert a.status == b.status == "ok" and len(a.records) == len(b.records)
    cols = [RECORD.index(f) for f in ("apex_x_m", "apex_height_m", "touchdown_x_m", "min_height_m")]
    assert np.abs(a.records[:, cols] - b.records[:, cols]).max() < 1e-6


@pytest.mark.parametrize("actuator", ACTUATORS)
def test_batch_rows_are_single_runs(actuator):
    o = ModelOptions(potential_tactic=actuator)
    w = np.array([[1.0, 1.0, 1.0, 1.0], [0.6, 1.2, 0.6, 0.5], [1.5, 0.3, 1.0, 2.0]])
    e = np.array([805.0, 810.0, 800.0])
    batch = simulate_batch("P3", w, e, options=o, duration_s=10, threads=1)
    for i in range(3):
        s = simulate("P3", w[i], e[i], options=o, duration_s=10).summary
        assert batch["stride_m"][i] == s.stride_m and batch["amplitude_m"][i] * 1e3 == s.amplitude_mm


@pytest.mark.parametrize("call, message", [
    (lambda: simulate("P1", (1, 1, 1, 1), None), "w_p is given only with the potential_tactic option on"),
    (lambda: simulate("P1", (1, 1, 1), None, options=ModelOptions(potential_tactic="landing_angle")), "must have 4"),
    (lambda: simulate("P1", (1, 1, 1, 2.5), None, options=ModelOptions(potential_tactic="landing_angle")),
     "weights.w_p"),
    (lambda: simulate("P1", None, None, amplitude_ref_m=0.04), "only with the potential_tactic option on"),
    (lambda: simulate("P1", None, None, options=ModelOptions(potential_tactic="landing_angle"), amplitude_ref_m=-1),
     "amplitude_ref_m"),
    (lambda: ModelOptions(potential_tactic="hip"), "potential_tactic must be one of"),
    (lambda: ModelOptions(k_p_base=1e-4), "only with potential_tactic on"),
    (lambda: ModelOptions(potential_tactic="push_angle", k_p_base=5.0), "k_p_base"),
    (lambda: simulate_batch("P1", np.ones((2, 3)), np.array([900.0, 900.0]),
                            options=ModelOptions(potential_tactic="rest_length")), r"\(N, 4\)"),
])
def test_bad_input_is_one_clear_error(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_a_participant_without_an_experiment_needs_an_amplitude_reference():
    import dataclasses

    p = dataclasses.replace(get_participant("P3"), name="noexp", experiment=None)
    with pytest.raises(ValueError, match="amplitude_ref_m is needed"):
        simulate(p, None, None, options=ModelOptions(potential_tactic="landing_angle"))
    run = simulate(p, None, None, options=ModelOptions(potential_tactic="landing_angle"), amplitude_ref_m=0.05,
                   duration_s=2)
    assert run.status == "ok" and run.params[K.P_AREF] == 0.05


# --------------------------------------------------------------------------- SlipRun-v1 with T_p
def _env(**kw):
    import gymnasium as gym

    import slip_env  # noqa: F401  (registers the envs)

    return gym.make("SlipRun-v1", participant="P3", **kw).unwrapped


@pytest.mark.parametrize("actuator", ACTUATORS)
def test_a_constant_action_is_simulate_with_four_weights_bit_for_bit(actuator):
    o = ModelOptions(potential_tactic=actuator)
    env = _env(options=o, control_filter=1.0, w_amplitude=1.0)
    assert env.action_space.shape == (5,) and env.observation_space.shape == (22,)
    env.reset(seed=0)
    act = np.array([-0.2, 0.1, -0.1, 0.1, 0.3])
    weights, e_ref = env.action_to_controls(act)
    assert weights == pytest.approx((0.8, 1.1, 0.9, 1.3))
    recs, rewards = [], []
    while True:
        obs, r, term, trunc, info = env.step(act)
        recs.append(env.last_record.copy())
        rewards.append(r)
        if term or trunc:
            break
    run = simulate("P3", weights, e_ref, options=o)
    assert np.array_equal(np.array(recs), run.records)
    assert {"w_p", "p_control", "reward_amplitude"} <= set(info) and info["w_p"] == pytest.approx(1.3)
    assert obs.shape == (22,) and env.observation_space.contains(obs)
    # the amplitude term's share: w_a c(e_a) / (w_s + w_c + w_v + w_a)
    e_a = (run.records[-1, RECORD.index("amplitude_m")] - 0.0468) / 0.002
    assert info["reward_amplitude"] == pytest.approx(1.0 / (1.0 + abs(e_a)) / 4.0, rel=1e-12)


def test_the_tactic_off_leaves_v1_as_it_was():
    a, b = _env(), _env(options=ModelOptions())
    assert a.action_space.shape == b.action_space.shape == (4,) and a.observation_space.shape == (19,)
    a.reset(seed=3)
    b.reset(seed=3)
    for _ in range(20):
        oa, ra, *_, ia = a.step(np.array([0.1, -0.2, 0.3, 0.05]))
        ob, rb, *_, ib = b.step(np.array([0.1, -0.2, 0.3, 0.05]))
        assert np.array_equal(oa, ob) and ra == rb and ia == ib and "w_p" not in ia


def test_the_vector_env_rows_are_single_envs_with_the_tactic_on():
    import gymnasium as gym

    o = ModelOptions(potential_tactic="landing_angle")
    venv = gym.make_vec("SlipRun-v1", num_envs=3, vectorization_mode="vector_entry_point", participant="P3",
                        options=o, w_amplitude=1.0)
    single = [_env(options=o, w_amplitude=1.0) for _ in range(3)]
    obs, _ = venv.reset(seed=5)
    for i, e in enumerate(single):
        assert np.array_equal(obs[i], e.reset(seed=5 + i)[0])
    rng = np.random.default_rng(0)
    for _ in range(15):
        acts = rng.uniform(-0.3, 0.3, (3, 5))
        vo, vr, vt, vtr, vinfo = venv.step(acts)
        for i, e in enumerate(single):
            so, sr, st, *_rest, sinfo = e.step(acts[i])
            assert np.array_equal(vo[i], so) and vr[i] == sr
            assert vinfo["p_control"][i] == sinfo["p_control"]


@pytest.mark.parametrize("kwargs, message", [
    ({"target_amplitude_m": 0.05}, "target_amplitude_m is used only with"),
    ({"options": ModelOptions(potential_tactic="landing_angle"), "target_amplitude_m": 2.0}, "target_amplitude_m"),
    ({"w_amplitude": -1.0}, "w_amplitude"),
    ({"w_amplitude": 1.0, "scale_amplitude_m": 0.0}, "scale_amplitude_m"),
])
def test_bad_env_arguments_are_one_clear_error(kwargs, message):
    with pytest.raises(ValueError, match=message):
        _env(**kwargs)


def test_v0_refuses_the_fourth_tactic():
    import gymnasium as gym

    with pytest.raises(ValueError, match="SlipRun-v1 option"):
        gym.make("SlipRun-v0", options=ModelOptions(potential_tactic="push_angle"))


# --------------------------------------------------------------------------- train.py --match / --potential-tactic
def test_train_py_matches_the_amplitude_with_the_fourth_tactic(tmp_path):
    import json

    from agents import compare
    from agents.train import main

    argv = ["--participant", "P3", "--match", "stride,cadence,amplitude", "--potential-tactic", "rest_length",
            "--timesteps", "600", "--decision", "step", "--eval-freq", "0", "--cmaes-evals", "8",
            "--coarse-w-step", "1.0", "--coarse-e-step", "50", "--log-folder", str(tmp_path / "logs"),
            "--grid-dir", str(tmp_path / "grid"), "--no-progress", "--json", str(tmp_path / "c.json")]
    assert main(argv) == 0
    doc = json.loads((tmp_path / "c.json").read_text())
    compare.validate_comparison(doc, methods=[m for m in compare.METHODS if m != "ppo_episode"])
    assert doc["target"]["match"] == ["stride", "cadence", "amplitude"] and doc["target"]["amplitude_tol_m"] == 0.002
    rows = {r["method"]: r for r in doc["rows"]}
    assert len(rows["cmaes"]["weights"]) == 4 and len(rows["ppo_step"]["weights"]) == 4
    assert len(rows["grid"]["weights"]) == 4 and "w_p axis" in rows["grid"]["note"]
    assert len(rows["paper_table4"]["weights"]) == 3
    for r in rows.values():  # the target includes the amplitude: a row can only meet it within 2 mm
        if r["meets_target"]:
            assert abs(r["amplitude_error_mm"]) <= 2.0
    # Table 4's run is 7.6 mm off in amplitude (and 10.7 mm in stride): it cannot meet a target with amplitude
    assert not rows["paper_table4"]["meets_target"] and abs(rows["paper_table4"]["amplitude_error_mm"]) > 2.0


def test_the_comparison_checks_meets_target_with_the_amplitude():
    from agents import compare
    from slip_env.model.participants import get_participant

    p = get_participant("P3")
    t = p.targets()
    kw = dict(weights=(1, 1, 1), e_ref_j=800.0, stride_m=t.stride_m, cadence_hz=t.cadence_hz, speed_mps=2.22,
              amplitude_mm=t.amplitude_mm + 5.0, target=t, strides_simulated=0, wall_s=0.0)
    assert compare.make_row("base", **kw).meets_target  # stride and cadence only (the default)
    assert not compare.make_row("base", **kw, match=("stride", "cadence", "amplitude")).meets_target
    row = compare.make_row("base", **kw).as_dict()
    doc = compare.comparison_document(p, [row], match=("stride", "cadence", "amplitude"))
    with pytest.raises(ValueError, match="meets_target disagrees"):
        compare.validate_comparison(doc, methods=["base"])


@pytest.mark.parametrize("value", ["stride", "amplitude,stride,cadence,x", "cadence,amplitude"])
def test_train_py_refuses_a_bad_match(value, capsys):
    from agents.train import parse_args

    with pytest.raises(SystemExit) as e:
        parse_args(["--match", value])
    assert e.value.code == 2 and "--match" in capsys.readouterr().err


# --------------------------------------------------------------------------- reproduce --tactics 4
def test_reproduce_four_tactics_runs_the_given_strategies(tmp_path, capsys):
    import json

    from slip_env.cli import main

    rows = [{"participant": n, "model": "rest_length", "weights": [1.0, 1.0, 1.0, 0.5], "e_ref_j": e}
            for n, e in (("P1", 936.0), ("P2", 926.0), ("P3", 804.0), ("P4", 710.0))]
    f = tmp_path / "s.json"
    f.write_text(json.dumps(rows))
    out = tmp_path / "r.json"
    assert main(["reproduce", "--tactics", "4", "--potential-tactic", "rest_length", "--strategies", str(f),
                 "--duration", "20", "--json", str(out), "--window", "5"]) == 0
    text = capsys.readouterr().out
    assert "4 tactics - exp, 95 % Welch CI" in text and "rest_length" in text
    doc = json.loads(out.read_text())
    want = simulate("P3", (1.0, 1.0, 1.0, 0.5), 804.0, duration_s=20,
                    options=ModelOptions(potential_tactic="rest_length", window_s=5)).summary
    assert doc["P3"]["table4"]["stride_m"] == want.stride_m
    assert doc["P3"]["table5_comparison"][2]["metric"] == "amplitude_mm"


@pytest.mark.parametrize("argv, message", [
    (["reproduce", "--strategies", "x.json"], "--strategies is used only with --tactics 4"),
    (["reproduce", "--tactics", "4", "--strategies", "/nonexistent.json"],
     "--strategies '/nonexistent.json' does not exist"),
])
def test_reproduce_four_tactics_bad_input(argv, message, capsys):
    from slip_env.cli import main

    assert main(argv) == 2
    assert message in capsys.readouterr().err


# --------------------------------------------------------------------------- the four-tactic grid
def test_the_four_tactic_grid_runs_through_the_same_store(tmp_path):
    from agents import grid

    o = ModelOptions(potential_tactic="rest_length")
    spec = grid.GridSpec.build("P3", w_step=1.0, e_step=20, e_span=40, options=o, shard_runs=40)
    assert spec.weight_columns == ("w_k", "w_theta", "w_f", "w_p") and spec.shape == (3, 3, 3, 3, 3)
    r = grid.run_grid(spec, tmp_path, workers=2, progress=False, match="stride,cadence,amplitude")
    df = r.load()
    assert list(df.columns) == list(spec.columns) and len(df) == 243 and df["run"].tolist() == list(range(243))
    for i in (0, 101, 242):  # a row is what simulate gives for it
        row = df.iloc[i]
        s = simulate("P3", (row.w_k, row.w_theta, row.w_f, row.w_p), row.e_ref_j, options=o).summary
        assert (row.status, row.stride_m, row.amplitude_mm) == (s.status, s.stride_m, s.amplitude_mm)
    # the shard-by-shard best match is the whole-DataFrame one, the amplitude matched too
    whole = grid.best_match(df, "P3", match="stride,cadence,amplitude")
    assert r.best() == whole and len(whole.weights) == 4
    assert abs(whole.amplitude_error_mm) < 0.5  # T_p on the rest length holds A_ref in every settled run
    # the three-tactic grid of the same axes is another store, with three weight columns
    r3 = grid.run_grid("P3", tmp_path, 1.0, 20, 40, shard_runs=40, workers=2, progress=False)
    assert r3.root != r.root and "w_p" not in r3.load().columns and r3.summary.n_runs == 81
    # a stored four-tactic grid is summarized again, shard by shard, with the same result
    again = grid.summarize_stored(tmp_path, spec, match="stride,cadence,amplitude")
    assert again is not None and again.summary() == r.summary
