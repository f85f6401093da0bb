"""The generalist: training on the population (train.py --population), its exported policy
(numpy, no pickle), the shipped policy and python -m agents.tune."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from agents.generalist import (SHIPPED_DIR, VALIDATION, GeneralistPolicy, export_policy, summarize,
                               validation_row)
from agents.train import main as train_main

TINY = ["--timesteps", "1024", "--eval-freq", "0", "--no-progress",
        "--hyperparams", "n_envs:4", "n_steps:64", "batch_size:64", "n_epochs:2"]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    logs = tmp_path_factory.mktemp("logs")
    assert train_main(["--population", "--log-folder", str(logs), "--seed", "3", *TINY]) == 0
    return logs / "ppo" / "SlipRun-v1-population_1"


def test_population_run_layout_and_record(tiny_run):
    assert (tiny_run / "config.json").is_file()
    for f in ("progress.json", "best_model.zip", "best_vecnormalize.npz", "evaluations.json"):
        assert (tiny_run / "generalist" / f).is_file(), f
    rec = json.loads((tiny_run / "policy" / "policy.json").read_text())
    assert rec["command"].startswith("python train.py --population --seed 3 --timesteps 1024")
    assert rec["config"]["hyperparams"]["n_envs"] == 4
    assert rec["env_kwargs"]["participant"] == "population" and rec["env_kwargs"]["init_noise"] == 1.0
    assert rec["validation"]["steps"] > 0 and 0 <= rec["validation"]["met"] <= VALIDATION["n"]


def test_exported_policy_equals_the_sb3_model(tiny_run):
    """numpy's forward pass of the exported actor = SB3's deterministic predict (with VecNormalize)."""
    from agents.ppo import load_policy

    ref = load_policy(tiny_run / "generalist", "population")
    gen = GeneralistPolicy(tiny_run / "policy")
    obs = np.random.default_rng(0).normal(scale=2.0, size=(64, 19)).astype(np.float32)
    np.testing.assert_allclose(gen.predict(obs)[0], ref.predict(obs, deterministic=True)[0], atol=1e-5)
    a1, _ = gen.predict(obs[0])
    assert a1.shape == (4,) and np.all(np.abs(a1) <= 1.0)


def test_same_seed_same_policy(tiny_run, tmp_path):
    assert train_main(["--population", "--log-folder", str(tmp_path), "--seed", "3", *TINY]) == 0
    a = np.load(tiny_run / "policy" / "policy.npz")
    b = np.load(tmp_path / "ppo" / "SlipRun-v1-population_1" / "policy" / "policy.npz")
    assert sorted(a.files) == sorted(b.files)
    for k in a.files:
        np.testing.assert_array_equal(a[k], b[k])


def test_export_refuses_damaged_policy(tiny_run, tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        GeneralistPolicy(tmp_path / "nothing")
    d = tmp_path / "bad"
    export_policy(tiny_run / "generalist", d, {"command": "x"})
    (d / "policy.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="is not a generalist policy"):
        GeneralistPolicy(d)


def test_shipped_policy():
    """The shipped generalist: < 2 MB, with the command and config that made it, loads without
    pickle and acts in the box."""
    size = sum(f.stat().st_size for f in SHIPPED_DIR.iterdir())
    assert size < 2_000_000
    rec = json.loads((SHIPPED_DIR / "policy.json").read_text())
    assert rec["command"].startswith("python train.py --population")
    assert rec["config"]["hyperparams"]["env_kwargs"]["participant"] == "population"
    pol = GeneralistPolicy()
    a, _ = pol.predict(np.zeros((5, 19), dtype=np.float32))
    assert a.shape == (5, 4) and np.all(np.abs(a) <= 1.0)


def test_validation_row_and_summary():
    class Neutral:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.zeros((len(obs), 4), dtype=np.float32), None

    row = validation_row(Neutral())
    assert 0 <= row["met"] <= VALIDATION["n"] and row["falls"] >= 1  # init_noise 1: some runners fall
    assert row["window_reward"] <= row["success_rate"]
    from agents.evaluate import evaluate_runners

    evals = evaluate_runners(Neutral(), ["P1", "P2"], env_id="SlipRun-v1")
    r = summarize(evals)
    assert r.n == 2 and r.falls == 0 and r.steps == sum(e.episodes[0].steps for e in evals)


def test_tune_cli_reports_and_writes_json(tmp_path, capsys):
    from agents.tune import main

    js = tmp_path / "t.json"
    assert main(["--participant", "P3", "--json", str(js)]) == 0
    out = capsys.readouterr().out
    for needle in ("steady strategy: w_k", "stride (m)", "cadence (1/s)", "amplitude (mm)", "time to target:",
                   "cost:", "status:"):
        assert needle in out
    r = json.loads(js.read_text())
    for key in ("status", "weights", "e_ref_j", "stride_m", "cadence_hz", "amplitude_mm", "stride_error_m",
                "cadence_error_hz", "time_to_target_s", "strides_simulated"):
        assert key in r, key
    assert r["participant"] == "P3" and r["strides_simulated"] > 100 and len(r["weights"]) == 3
    assert r["status"] in ("met", "not_met") or r["time_to_target_s"] is None
    assert abs(r["stride_error_m"] - (r["stride_m"] - r["target_stride_m"])) < 1e-12
    assert r["out_of_distribution"] == [] and "out of distribution" not in out  # P3 is a base of the population


def test_tune_report_counts_one_of_a_kind_in_the_singular(tmp_path):
    """The cost line says "1 stride" and "1 step", not "1 strides" (a one-stride look-ahead)."""
    from agents.tune import main, report

    js = tmp_path / "t.json"
    assert main(["--participant", "P3", "--lookahead-strides", "1", "--json", str(js)]) == 0
    r = json.loads(js.read_text())
    cost = next(line for line in report(r).splitlines() if line.startswith("cost: "))
    assert ", 1 stride: " in cost and "1 strides" not in cost, cost
    assert f"{r['strides_simulated']} strides simulated" in cost and r["strides_simulated"] > 1
    one = next(line for line in report({**r, "lookahead_replaced": 1}).splitlines() if line.startswith("cost: "))
    assert "; 1 step ran another action" in one, one


def test_tune_names_a_runner_outside_the_population_before_the_run(tmp_path, capsys):
    import tomli_w

    from agents.tune import main
    from slip_env.model.participants import PARTICIPANTS
    from slip_env.population import population_support

    hi = population_support()["mass_kg"][1]
    toml = tmp_path / "heavy.toml"
    toml.write_text(tomli_w.dumps({**PARTICIPANTS["P3"].to_toml_dict(), "name": "heavy", "mass_kg": 95.0}))
    js = tmp_path / "t.json"
    assert main(["--participant", str(toml), "--policy", "paper", "--json", str(js)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("out of distribution: mass_kg 95 (") and "above the trained" in lines[0]
    assert lines[1].startswith("runner heavy:") and lines[-1].startswith("status: ")
    (o,) = json.loads(js.read_text())["out_of_distribution"]
    assert o["parameter"] == "mass_kg" and o["value"] == 95.0 and o["high"] == hi
    assert abs(o["beyond"] - (95.0 - hi)) < 1e-12 and abs(o["beyond_relative"] - (95.0 - hi) / hi) < 1e-12


def test_tune_auto_takes_the_adult_policy_outside_the_papers_population(tmp_path, capsys):
    """``--policy auto`` (the default): P3 lies inside the paper's population and gets the shipped
    generalist; a 95 kg runner lies outside it and gets the adult one, and the out-of-distribution
    line is then against the adult population's ranges."""
    import tomli_w

    from agents.generalist import ADULT_DIR, SHIPPED_DIR
    from agents.tune import main
    from slip_env.model.participants import PARTICIPANTS
    from slip_env.population import population_support

    js = tmp_path / "p3.json"
    assert main(["--participant", "P3", "--json", str(js), "--lookahead-strides", "0"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "policy: the paper's generalist (the runner lies inside the paper's population)"
    assert json.loads(js.read_text())["policy"] == str(SHIPPED_DIR)
    toml = tmp_path / "heavy.toml"
    toml.write_text(tomli_w.dumps({**PARTICIPANTS["P3"].to_toml_dict(), "name": "heavy", "mass_kg": 95.0}))
    assert main(["--participant", str(toml), "--json", str(js), "--lookahead-strides", "0"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("policy: the adult generalist (the runner lies outside the paper's population in ")
    assert "mass_kg" in out[0]
    r = json.loads(js.read_text())
    assert r["policy"] == str(ADULT_DIR)
    hi = population_support("adult")["mass_kg"][1]
    assert [o["high"] for o in r["out_of_distribution"] if o["parameter"] == "mass_kg"] == [hi]


@pytest.mark.parametrize("argv, needle", [
    (["--participant", "P3", "--init-noise", "2"], "--init-noise must be"),
    (["--participant", "nowhere.toml"], "nowhere.toml"),
    (["--participant", "P3", "--json", "/proc/x.json"], "--json"),
    (["--participant", "P3", "--policy", "/nonexistent"], "--policy"),
    (["--participant", "P3", "--seed", "-1"], "--seed"),
])
def test_tune_cli_bad_input_one_line(argv, needle):
    r = subprocess.run([sys.executable, "-m", "agents.tune", *argv], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stdout == ""
    assert len(r.stderr.strip().splitlines()) == 1 and needle in r.stderr, r.stderr


def test_tune_cli_runner_without_targets(tmp_path):
    import tomli_w

    from slip_env.model.participants import PARTICIPANTS

    d = {k: v for k, v in PARTICIPANTS["P1"].to_toml_dict().items() if k not in ("experiment", "paper_sim")}
    toml = tmp_path / "r.toml"
    toml.write_text(tomli_w.dumps({**d, "name": "notarget"}))
    r = subprocess.run([sys.executable, "-m", "agents.tune", "--participant", str(toml)], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "experimental targets" in r.stderr


def test_distill_rounds_flag_and_its_record():
    """--distill-rounds N is logged and in the command only when given (a run without it logs what
    it always did); out of range it is refused before any work."""
    from agents.train_population import command_line, config_of, parse_args
    from slip_env.cli.common import CLIError

    a = parse_args(["--population-name", "adult", "--distill-rounds", "2", "--timesteps", "100"])
    assert command_line(a).endswith("--distill-rounds 2") and config_of(a)["distill_rounds"] == 2
    b = parse_args(["--timesteps", "100"])
    assert "distill_rounds" not in config_of(b) and "--distill-rounds" not in command_line(b)
    for bad in ("9", "-1", "x"):
        with pytest.raises((CLIError, ValueError), match="--distill-rounds"):
            parse_args(["--distill-rounds", bad])


def test_population_name_flag_and_its_record():
    from agents.generalist import GeneralistPolicy, generalist_hyperparams
    from agents.train_population import command_line, config_of, parse_args

    a = parse_args(["--population-name", "adult", "--timesteps", "100"])
    assert a.hyperparams["env_kwargs"]["population"] == "adult" and a.hyperparams["env_kwargs"]["normalize_obs"]
    assert "--population-name adult" in command_line(a) and config_of(a)["population_name"] == "adult"
    b = parse_args(["--timesteps", "100"])
    assert b.hyperparams == generalist_hyperparams() and "population_name" not in config_of(b)
    assert "--population-name" not in command_line(b)
    from slip_env.cli.common import CLIError

    with pytest.raises(CLIError, match="population-name"):
        parse_args(["--population-name", "kids"])
    assert "population" not in GeneralistPolicy().env_kwargs


def test_adult_policy_ships_beside_the_default():
    from agents.generalist import ADULT_DIR, SHIPPED_DIR, GeneralistPolicy

    a, d = GeneralistPolicy(ADULT_DIR), GeneralistPolicy()
    assert a.population == "adult" and d.population == "paper"
    assert a.env_kwargs == {"normalize_obs": True, "action_increment": 0.1}
    assert d.env_kwargs == {"action_increment": 0.1}
    assert sum(f.stat().st_size for f in ADULT_DIR.rglob("*") if f.is_file()) < 2_000_000  # (its distilled rounds too)
    assert SHIPPED_DIR != ADULT_DIR and a.obs_mean.shape == d.obs_mean.shape == (19,)
