"""train.py and agents.ppo: a smoke run writes every artifact and a schema-valid comparison,
resume recomputes nothing, bad arguments exit 2 with one line, the PPO helpers do what they say."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from agents import train
from agents import compare
from agents.ppo import (HYPERPARAMS, EpisodeBandit, LRSchedule, NormalizedPolicy, TrainingMonitor, env_kwargs_for,
                        evaluate_phase, train_ppo)
from slip_env.env import SlipRunEnv, SlipRunV1Env
from slip_env.simulate import simulate

SMOKE = ["--participant", "P3", "--timesteps", "3000", "--eval-freq", "1000", "--coarse-w-step", "1.0",
         "--coarse-e-step", "50", "--grid-workers", "1", "--cmaes-evals", "16", "--no-progress"]
PHASE_FILES = ("model.zip", "vecnormalize.pkl", "best_model.zip", "best_vecnormalize.pkl", "evaluations.csv",
               "evaluations.json", "progress.json")


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    """One tiny end-to-end run of train.py (empty grid folder, so it runs its coarse grid)."""
    tmp = tmp_path_factory.mktemp("train")
    out = tmp / "cmp.json"
    argv = SMOKE + ["--log-folder", str(tmp / "logs"), "--grid-dir", str(tmp / "grids"), "--json", str(out)]
    assert train.main(argv) == 0
    run_dir = tmp / "logs" / "ppo" / "SlipRun-v1_P3_1"
    return {"tmp": tmp, "run_dir": run_dir, "json": out, "argv": argv}


def test_smoke_run_writes_every_artifact(smoke):
    run_dir = smoke["run_dir"]
    for name in ("config.json", "comparison.json", "comparison.txt", "comparison.png", "cmaes.json"):
        assert (run_dir / name).is_file(), name
    for phase in ("ppo_episode", "ppo_step"):
        for name in PHASE_FILES:
            assert (run_dir / phase / name).is_file(), f"{phase}/{name}"
    for m in compare.METHODS:
        assert (run_dir / "rows" / f"{m}.json").is_file()
    assert (run_dir / "comparison.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    cfg = json.loads((run_dir / "config.json").read_text())
    assert cfg["args"]["timesteps"] == 3000 and cfg["args"]["seed"] == 0
    assert cfg["args"]["hyperparams"]["episode"]["learning_rate"] == HYPERPARAMS["episode"]["learning_rate"]
    # the saved model and statistics load and act
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    model = PPO.load(str(run_dir / "ppo_step" / "model.zip"), device="cpu")
    vn = VecNormalize.load(str(run_dir / "ppo_step" / "vecnormalize.pkl"),
                           DummyVecEnv([lambda: SlipRunV1Env("P3")]))
    obs = SlipRunV1Env("P3").reset(seed=0)[0]  # ppo_step trains on SlipRun-v1 (19 observations)
    assert model.observation_space.shape == (19,)
    act, _ = NormalizedPolicy(model, vn).predict(obs[None])
    assert act.shape == (1, 4) and np.all(np.isfinite(act))
    curve = (run_dir / "ppo_episode" / "evaluations.csv").read_text().splitlines()
    assert curve[0].startswith("env_steps,") and len(curve) >= 3  # header + evaluations at 1000, 2000, ... and end


def test_smoke_comparison_json_is_schema_valid(smoke):
    doc = json.loads(smoke["json"].read_text())
    assert doc == json.loads((smoke["run_dir"] / "comparison.json").read_text())
    compare.validate_comparison(doc)  # raises on any schema problem
    assert doc["participant"] == "P3"
    assert doc["target"]["stride_m"] == 0.817 and doc["target"]["cadence_hz"] == 2.71  # Table 5 (Exp), P3
    rows = {r["method"]: r for r in doc["rows"]}
    assert list(rows) == list(compare.METHODS)
    for r in rows.values():
        for key in ("weights", "e_ref_j", "stride_m", "cadence_hz", "speed_mps", "amplitude_mm", "stride_error_m",
                    "cadence_error_hz", "amplitude_error_mm", "strides_simulated", "wall_s"):
            assert key in r
    assert rows["grid"]["grid_kind"] == "coarse" and "coarse grid" in rows["grid"]["note"]
    assert rows["grid"]["strides_simulated"] > 0 and rows["cmaes"]["strides_simulated"] > 0
    assert rows["base"]["strides_simulated"] == 0
    # the online tuner's cost is the one run it took
    assert 100 <= rows["online"]["strides_simulated"] <= 200 and rows["online"]["status"] == "ok"
    assert "online integral tuner" in rows["online"]["note"]
    # PPO rows cost what was simulated, evaluation runs included, and stay within the budget
    for m in ("ppo_episode", "ppo_step"):
        assert 1000 <= rows[m]["strides_simulated"] <= 3000
    # base row = a direct simulation of weights 1 with Table 4's E_ref
    s = simulate("P3", weights=(1, 1, 1), e_ref_j=804).summary
    assert rows["base"]["stride_m"] == pytest.approx(s.stride_m, abs=1e-12)
    assert rows["base"]["stride_error_m"] == pytest.approx(s.stride_m - 0.817, abs=1e-12)


def test_ppo_rows_are_the_best_evaluation_and_count_evaluation_steps(smoke):
    run_dir = smoke["run_dir"]
    rows = {r["method"]: r for r in json.loads((run_dir / "comparison.json").read_text())["rows"]}
    for m in ("ppo_episode", "ppo_step"):
        curve = json.loads((run_dir / m / "evaluations.json").read_text())
        best = max(curve, key=lambda r: r["window_reward"])
        assert rows[m]["e_ref_j"] == pytest.approx(best["e_ref_j"], abs=1e-12)
        assert rows[m]["stride_m"] == pytest.approx(best["stride_m"], abs=1e-12)
        last = curve[-1]
        assert last["cost_steps"] == last["env_steps"] + last["eval_steps"] == rows[m]["strides_simulated"]
        assert last["eval_steps"] == sum(r["steps"] for r in curve)
    step_curve = json.loads((run_dir / "ppo_step" / "evaluations.json").read_text())
    assert step_curve[0]["env_steps"] <= 1000 + 8  # from scratch: its count starts at 0, not at a copy


def test_resume_recomputes_nothing(smoke):
    run_dir = smoke["run_dir"]
    before = {p: p.stat().st_mtime_ns for p in (run_dir / "rows").glob("*.json")}
    models = {ph: (run_dir / ph / "model.zip").stat().st_mtime_ns for ph in ("ppo_episode", "ppo_step")}
    old = json.loads((run_dir / "comparison.json").read_text())
    assert train.main(["--resume", str(run_dir), "--no-progress"]) == 0
    assert {p: p.stat().st_mtime_ns for p in (run_dir / "rows").glob("*.json")} == before
    assert {ph: (run_dir / ph / "model.zip").stat().st_mtime_ns for ph in models} == models
    new = json.loads((run_dir / "comparison.json").read_text())
    assert new["rows"] == old["rows"]
    assert not (run_dir.parent / "SlipRun-v1_P3_2").exists()


def test_next_run_gets_next_number(tmp_path):
    a = train.new_run_dir(str(tmp_path), "P1")
    b = train.new_run_dir(str(tmp_path), "P1")
    assert (a.name, b.name) == ("SlipRun-v1_P1_1", "SlipRun-v1_P1_2")


@pytest.mark.parametrize("extra, words", [
    (["--participant", "P9"], "unknown participant"),
    (["--timesteps", "0"], "--timesteps"),
    (["--n-envs", "0"], "--n-envs"),
    (["--eval-freq", "-1"], "--eval-freq"),
    (["--coarse-w-step", "0"], "--coarse-w-step"),
    (["--coarse-e-step", "-1"], "--coarse-e-step"),
    (["--decision", "sometimes"], "--decision"),
    (["--resume", "/nonexistent/run"], "--resume"),
    (["--seed", "-3"], "--seed"),
    (["--timesteps", "many"], "--timesteps"),
    (["--coarse-e-step", "inf"], "--coarse-e-step must be finite and in [1, 300], got inf"),
    (["--coarse-e-step", "1e6"], "--coarse-e-step must be finite and in [1, 300]"),
    (["--coarse-e-step", "1e-9"], "--coarse-e-step must be finite and in [1, 300]"),
    (["--coarse-w-step", "0.01"], "--coarse-w-step must be finite and in [0.1, 2]"),
    (["--json", "/nonexistent/dir/x.json"], "--json"),
])
def test_bad_arguments_exit_2_with_one_line(extra, words, capsys):
    with pytest.raises(SystemExit) as e:
        train.parse_args(extra)
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err and err.startswith("train.py: error:")


def _train_error(capsys, argv):
    with pytest.raises(SystemExit) as e:
        train.parse_args(argv)
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and len(err.splitlines()) == 1 and err.startswith("train.py: error:"), err
    return err


def test_participant_without_targets_fails_before_any_work(tmp_path, capsys):
    toml = tmp_path / "r1.toml"
    toml.write_text('name = "R1"\nheight_m = 1.8\nmass_kg = 70.0\nk_n_per_m = 25000.0\nc_ns_per_m = 100.0\n'
                    "l0_m = 1.0\ntheta0_deg = 11.0\nvx0_mps = 2.25\ny0_m = 1.05\nk_k_base = -1000.0\n"
                    "k_theta_base = 0.15\nk_f_base = 10.0\ne_min_j = 850.0\ntable4_weights = [1.0, 1.0, 1.0]\n"
                    "table4_e_ref_j = 880.0\n")
    logs = tmp_path / "logs"
    err = _train_error(capsys, ["--participant", str(toml), "--log-folder", str(logs)])
    assert "--participant" in err and "no experimental targets" in err
    assert not logs.exists()


def test_unwritable_output_folders_fail_before_any_work(tmp_path, capsys):
    a_file = tmp_path / "file"
    a_file.write_text("")
    for flag in ("--log-folder", "--grid-dir"):
        err = _train_error(capsys, [flag, str(a_file)])
        assert f"cannot write {flag} '{a_file}': it is a file, not a directory" in err
        err = _train_error(capsys, [flag, str(a_file / "sub")])
        assert flag in err and "is not a directory" in err
    if Path("/proc/self").is_dir():  # accepts no new file, even for root
        for flag in ("--log-folder", "--grid-dir", "--json"):
            assert f"cannot write {flag} '/proc/x'" in _train_error(capsys, [flag, "/proc/x"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


@pytest.fixture()
def saved_run(tmp_path):
    """A run directory as train.py starts it: config.json with every setting (no work done)."""
    args = train.parse_args(["--participant", "P2", "--seed", "4", "--log-folder", str(tmp_path / "logs"),
                             "--grid-dir", str(tmp_path / "grids"), "--no-progress"])
    run_dir = tmp_path / "run"
    (run_dir / "rows").mkdir(parents=True)
    config = {"env_id": train.ENV_ID, "args": dataclasses.asdict(args)}
    (run_dir / "config.json").write_text(json.dumps(config, indent=2))
    return run_dir, args, config


def test_resume_takes_every_saved_setting(saved_run):
    run_dir, args, _ = saved_run
    resumed = train.parse_args(["--resume", str(run_dir), "--no-progress"])
    assert resumed == dataclasses.replace(args, resume=str(run_dir))
    row = {k: None for k in compare.ROW_FIELDS} | {"method": "base"}
    (run_dir / "rows" / "base.json").write_text(json.dumps(row))
    assert train.parse_args(["--resume", str(run_dir), "--no-progress"]) == resumed  # a well-formed row passes


@pytest.mark.parametrize("edit, words", [
    (lambda c: "{bad", "cannot read '{cfg}' as JSON"),
    (lambda c: "[1, 2]", "'{cfg}' must hold a JSON object, got list"),
    (lambda c: {"env_id": "SlipRun-v1"}, "'{cfg}' has no 'args' object"),
    (lambda c: {**c, "args": {k: v for k, v in c["args"].items() if k != "seed"}}, "'{cfg}' lacks args.seed"),
    (lambda c: {**c, "args": {**c["args"], "seed": "x"}}, "--seed must be an integer >= 0, got 'x'"),
    (lambda c: {**c, "args": {**c["args"], "participant": 3}}, "--participant must be text, got 3"),
    (lambda c: {**c, "args": {**c["args"], "coarse_e_step": 1e-9}}, "--coarse-e-step must be finite and in [1, 300]"),
    (lambda c: {**c, "args": {**c["args"], "hyperparams": {}}}, "args.hyperparams lacks the phase"),
    (lambda c: {**c, "args": {**c["args"], "hyperparams": {**c["args"]["hyperparams"], "step": {
        k: v for k, v in c["args"]["hyperparams"]["step"].items() if k != "n_steps"}}}},
     "args.hyperparams.step lacks n_steps"),
    (lambda c: {**c, "args": {**c["args"], "hyperparams": {**c["args"]["hyperparams"], "step": {
        **c["args"]["hyperparams"]["step"], "gamma": 3}}}}, "hyperparameter step.gamma must be finite and in [0, 1]"),
])
def test_resume_with_a_bad_config_is_one_line(saved_run, capsys, edit, words):
    run_dir, _, config = saved_run
    cfg = run_dir / "config.json"
    new = edit(config)
    cfg.write_text(new if isinstance(new, str) else json.dumps(new))
    err = _train_error(capsys, ["--resume", str(run_dir)])
    assert "--resume" in err and words.format(cfg=cfg) in err


@pytest.mark.parametrize("text, words", [("{", "cannot read '{path}' as JSON"),
                                         ('{"method": "grid"}', "is not a 'cmaes' row (is the row of 'grid')"),
                                         ('{"method": "cmaes"}', "is not a 'cmaes' row (lacks weights")])
def test_resume_with_a_malformed_row_is_one_line(saved_run, capsys, text, words):
    run_dir, _, _ = saved_run
    path = run_dir / "rows" / "cmaes.json"
    path.write_text(text)
    err = _train_error(capsys, ["--resume", str(run_dir)])
    assert words.format(path=path) in err
    assert path.read_text() == text  # left for the user to look at


def test_bad_argument_from_the_shell(repo):
    r = subprocess.run([sys.executable, str(repo / "train.py"), "--participant", "P9"], capture_output=True,
                       text=True, cwd=repo, timeout=120)
    assert r.returncode == 2 and r.stdout == ""
    assert len(r.stderr.strip().splitlines()) == 1 and "unknown participant 'P9'" in r.stderr


# --------------------------------------------------------------------------- agents.ppo
def test_bandit_reward_is_the_mean_env_reward_over_the_steady_window():
    a = np.array([-0.4, 0.2, 0.1, -0.75])
    kw = env_kwargs_for("P3", "episode")
    bandit = EpisodeBandit(SlipRunEnv(**kw), transform="mean")
    obs0, _ = bandit.reset(seed=0)
    obs, r, term, trunc, info = bandit.step(a)
    assert term and not trunc and np.array_equal(obs, obs0)
    env = SlipRunEnv(**kw)
    env.reset(seed=0)
    total, n = 0.0, 0
    while True:  # independent recomputation: later actions are ignored by decision="episode"
        _, ri, te, tr, inf = env.step(a if n == 0 else -a)
        n += 1
        if inf["apex_time_s"] >= 60.0 - 20.0 and inf["cadence_hz"] > 0:
            total += ri
        if te or tr:
            break
    assert info["env_steps"] == n and not info["fell"]
    assert r == pytest.approx(total / (20.0 * 2.71), rel=1e-12)
    log_bandit = EpisodeBandit(SlipRunEnv(**kw), transform="log")
    log_bandit.reset(seed=0)
    assert log_bandit.step(a)[1] == pytest.approx(-np.log(-r + 1e-3), rel=1e-12)


def test_bandit_fall_is_worse_than_any_finished_run():
    kw = env_kwargs_for("P1", "episode")
    bandit = EpisodeBandit(SlipRunEnv(**kw), transform="mean")
    bandit.reset(seed=0)
    _, r_fall, _, _, info = bandit.step(np.array([0.0, -1.0, 0.0, -1.0]))  # w_theta = 0, E_min: falls
    assert info["fell"] and info["env_steps"] < 100
    bandit.reset(seed=0)
    _, r_far, _, _, info2 = bandit.step(np.array([0.0, 0.0, 0.0, 1.0]))  # E_min + 300 J: far off, no fall
    assert not info2["fell"] and r_fall < r_far


def test_evaluate_run_matches_a_direct_simulation_and_the_shared_evaluation():
    from agents.baseline import TacticsPolicy
    from agents.evaluate import evaluate_policy

    pi = TacticsPolicy((0.4, 1.0, 0.4), 804.0, participant="P3")
    ev = evaluate_phase(pi, "P3", "episode")  # SlipRun-v0, decision="episode"
    s = simulate("P3", weights=(0.4, 1.0, 0.4), e_ref_j=804.0).summary
    assert ev["status"] == "ok" and ev["n_window"] == s.n_window
    assert ev["stride_m"] == pytest.approx(s.stride_m, rel=1e-12)
    assert ev["cadence_hz"] == pytest.approx(s.cadence_hz, rel=1e-12)
    assert ev["amplitude_mm"] == pytest.approx(s.amplitude_mm, rel=1e-12)
    shared = evaluate_policy(pi, participant="P3", term_clip=1e6)
    assert ev["stride_m"] == pytest.approx(shared.stride_m, rel=1e-12)
    assert ev["return"] == pytest.approx(shared.mean_return, rel=1e-9)
    assert ev["weights_range"][0][0] == ev["weights_range"][0][1] == pytest.approx(0.4)
    assert ev["e_ref_range_j"][0] == pytest.approx(804.0)
    assert ev["stride_error_m"] == pytest.approx(s.stride_m - 0.817, rel=1e-12)


def test_step_phase_trains_sliprun_v1_from_the_yaml():
    from agents.ppo import make_train_env, new_model
    from agents.ppo.hyperparams import LinearSchedule

    hp = HYPERPARAMS["step"]
    venv = make_train_env("P2", "step", 2, 0, hp)
    model = new_model(venv, hp, 0)
    assert venv.observation_space.shape == (19,) and venv.action_space.shape == (4,)
    assert venv.get_attr("config")[0].version == 1
    assert venv.norm_obs and not venv.norm_reward  # the yaml's normalize
    assert isinstance(model.learning_rate, LinearSchedule) and model.learning_rate(0.5) == pytest.approx(1.5e-4)
    assert float(np.exp(model.policy.log_std.detach().numpy()).mean()) == pytest.approx(np.exp(-1.0), rel=1e-6)
    venv.close()


def test_learning_rate_decays_linearly_in_simulated_steps():
    mon = TrainingMonitor(evaluate=lambda: {}, schedule=LRSchedule(lr0=1e-3, from_steps=100, to_steps=1100, power=1.0),
                          stop_at=1100, eval_freq=0, start_steps=100)
    assert mon.lr_now() == pytest.approx(1e-3)
    mon.steps_done = 600
    assert mon.lr_now() == pytest.approx(5e-4)
    mon.steps_done = 5000
    assert mon.lr_now() == 0.0


def test_same_seed_same_result(tmp_path):
    a = train_ppo("P4", tmp_path / "a", seed=3, timesteps=2500, decision="episode", eval_freq=0, progress=False)
    b = train_ppo("P4", tmp_path / "b", seed=3, timesteps=2500, decision="episode", eval_freq=0, progress=False)
    c = train_ppo("P4", tmp_path / "c", seed=4, timesteps=2500, decision="episode", eval_freq=0, progress=False)
    fa, fb, fc = (x["ppo_episode"]["final"] for x in (a, b, c))
    assert fa["weights"] == fb["weights"] and fa["e_ref_j"] == fb["e_ref_j"] and fa["stride_m"] == fb["stride_m"]
    assert fa["e_ref_j"] != fc["e_ref_j"]


def test_cmaes_start_table4_starts_at_the_participants_own_strategy(tmp_path):
    """--cmaes-start table4: CMA-ES's first mean is Table 4's strategy (P3: its weights and E_ref),
    so its first generation already holds runs near Table 4's stride; the default start is not."""
    import json as _json

    from agents import train as T
    from slip_env.model.participants import get_participant

    p = get_participant("P3")
    rows = {}
    for start in ("middle", "table4"):
        args = T.parse_args(["--participant", "P3", "--cmaes-evals", "8", "--cmaes-start", start, "--no-progress"])
        study = T.Study(participant=p, target=p.targets(), args=args, run_dir=tmp_path)
        rows[start] = (T.cmaes_row(study), _json.loads((tmp_path / "cmaes.json").read_text()))
    row, res = rows["table4"]
    assert "from Table 4's weights and E_ref" in row["note"] and res["config"]["sigma0"] == T.CMAES_TABLE4_SIGMA0
    assert res["config"]["x0"][:3] == pytest.approx([w - 1.0 for w in p.table4_weights])
    assert "from weights 1, E_min + 150 J (sigma0 0.3" in rows["middle"][0]["note"]
    assert rows["middle"][1]["config"]["x0"] is None
    assert abs(row["stride_error_m"]) < abs(rows["middle"][0]["stride_error_m"])
