"""Hostile input, second pass: every input file bounded in size and time, strict typed values,
settings a run owns kept by the run, outputs checked before work, one-line errors instead of
tracebacks, and work limits checked before anything is allocated.

Each case is validation only (no simulation, no training), so the file runs in seconds."""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from slip_env import ModelOptions, get_participant, load_participant, simulate_batch
from slip_env.files import output_conflict, read_input_file, read_input_json
from slip_env.model.participants import BASE_CHAIN_MAX

from cli_capture import assert_one_line as _one_line, call_main as _call, small_store as _store

REPO = Path(__file__).resolve().parents[1]


# --------------------------------------------------------------------------- input files
@pytest.fixture
def fifo(tmp_path):
    path = tmp_path / "fifo.toml"
    os.mkfifo(path)
    return path


@pytest.mark.parametrize("kind", ["dev_zero", "fifo", "directory", "loop", "too_big", "missing"])
def test_read_input_file_refuses_without_blocking(tmp_path, kind):
    path = {"dev_zero": Path("/dev/zero"), "directory": tmp_path, "missing": tmp_path / "none.toml"}.get(kind)
    if kind == "fifo":
        path = tmp_path / "f"
        os.mkfifo(path)
    elif kind == "loop":
        path = tmp_path / "a.toml"
        os.symlink(tmp_path / "b.toml", path)
        os.symlink(path, tmp_path / "b.toml")
    elif kind == "too_big":
        path = tmp_path / "big.json"
        path.write_bytes(b" " * 2049)
    words = {"dev_zero": "not a regular file", "fifo": "not a regular file", "directory": "is a directory",
             "loop": "symlink loop", "too_big": "more than the 2048 bytes", "missing": "does not exist"}[kind]
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=words):
        read_input_file(path, "input", 2048)
    assert time.perf_counter() - t0 < 2.0


def test_read_input_json_is_strict(tmp_path):
    path = tmp_path / "x.json"
    for text, words in [('{"a": NaN}', "NaN is not a JSON number"), ('{"a": 1, "a": 2}', "duplicate key 'a'"),
                        ("[" * 100_000, "nested too deeply|not valid JSON"), (b"\xff", "not UTF-8")]:
        path.write_bytes(text if isinstance(text, bytes) else text.encode())
        with pytest.raises(ValueError, match=words):
            read_input_json(path, "x")


@pytest.mark.parametrize("base", ["/dev/zero", "FIFO"])
def test_participant_base_device_or_fifo_is_refused_at_once(tmp_path, fifo, base):
    path = tmp_path / "p.toml"
    path.write_text(f'base = "{fifo if base == "FIFO" else base}"\n')
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="not a regular file"):
        load_participant(path)
    with pytest.raises(ValueError, match="not a regular file"):
        get_participant(str(fifo))
    assert time.perf_counter() - t0 < 2.0


def test_base_is_resolved_against_the_naming_file(tmp_path, monkeypatch):
    (tmp_path / "runners").mkdir()
    (tmp_path / "runners" / "parent.toml").write_text('base = "P2"\nname = "parent"\nm = 60.0\n')
    (tmp_path / "runners" / "child.toml").write_text('base = "parent.toml"\nname = "child"\n')
    (tmp_path / "parent.toml").write_text('base = "P4"\nname = "decoy"\nm = 90.0\n')  # the working directory's
    for cwd in (tmp_path, tmp_path / "runners", Path("/")):
        monkeypatch.chdir(cwd)
        p = load_participant(tmp_path / "runners" / "child.toml")
        assert (p.name, p.mass_kg, p.k_n_per_m) == ("child", 60.0, get_participant("P2").k_n_per_m)


def test_symlink_loop_and_deep_chain_are_one_line(tmp_path):
    from slip_env.cli import main

    (tmp_path / "a.toml").symlink_to(tmp_path / "b.toml")
    (tmp_path / "b.toml").symlink_to(tmp_path / "a.toml")
    _one_line(*_call(main, ["simulate", "--participant", str(tmp_path / "a.toml")]), "symlink loop")
    (tmp_path / "c0.toml").write_text('base = "P1"\n')
    for i in range(1, 1200):
        (tmp_path / f"c{i}.toml").write_text(f'base = "c{i - 1}.toml"\n')
    _one_line(*_call(main, ["simulate", "--participant", str(tmp_path / "c1199.toml")]),
              f"{str(tmp_path / 'c1199.toml')!r}: its base chain is longer than {BASE_CHAIN_MAX} files")
    assert load_participant(tmp_path / f"c{BASE_CHAIN_MAX - 1}.toml").name == "P1"  # 32 files: allowed
    with pytest.raises(ValueError, match="longer than"):
        load_participant(tmp_path / f"c{BASE_CHAIN_MAX}.toml")
    # the envs give the same one-line ValueError
    import gymnasium as gym

    import slip_env  # noqa: F401

    with pytest.raises(ValueError, match="symlink loop"):
        gym.make("SlipRun-v1", participant=str(tmp_path / "a.toml"))


# --------------------------------------------------------------------------- strict values
@pytest.mark.parametrize("text, words", [
    ('table4_weights = "012"\n', "table4_weights must be 3 numbers"),
    ("table4_weights = [0, 1, true]\n", "table4_weights must be 3 numbers"),
    ('k = "30000"\n', "k_n_per_m must be a number in (0, 1e+06], got '30000'"),
    ('m = "62"\n', "mass_kg must be a number"),
    ("k = 30000\nk_n_per_m = 30000\n", "k_n_per_m is given twice ('k', 'k_n_per_m')"),
    ("m = 60\nmass = 61\n", "mass_kg is given twice"),
    ('name = ""\n', "participant name must be 1 to 64 characters"),
    ("name = 5\n", "participant name must be"),
    ("base_gains_source = 5\n", "base_gains_source must be a string"),
    ("[experiment]\nstride_m = 0\nstride_sd_m = 0\ncadence_hz = 2\ncadence_sd_hz = 0\namplitude_mm = 40\n"
     "amplitude_sd_mm = 1\n", "experiment.stride_m must be finite and in (0, 10000], got 0"),
    ("[experiment]\nstride_m = 0.8\nstride_sd_m = 0\ncadence_hz = 0\ncadence_sd_hz = 0\namplitude_mm = 40\n"
     "amplitude_sd_mm = 1\n", "experiment.cadence_hz must be finite and in (0, 10000]"),
])
def test_participant_values_are_strict(tmp_path, text, words):
    path = tmp_path / "p.toml"
    path.write_text('base = "P1"\n' + text)
    with pytest.raises(ValueError, match=None) as e:
        load_participant(path)
    assert words in str(e.value) and str(path) in str(e.value)


def test_base_must_be_text(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text("base = 1\n")
    with pytest.raises(ValueError, match="base must be a participant name"):
        load_participant(path)


def test_replace_refuses_duplicate_aliases_and_text():
    p = get_participant("P1")
    with pytest.raises(ValueError, match="given twice"):
        p.replace(k=1000.0, k_n_per_m=2000.0)
    with pytest.raises(ValueError, match="must be a number"):
        p.replace(m="70")


@pytest.mark.parametrize("kwargs", [{"control_filter": "0.5"}, {"init_noise": "0.5"}, {"action_increment": "0.1"},
                                    {"control_filter": 5}])
def test_env_numbers_are_not_text(kwargs):
    import gymnasium as gym

    import slip_env  # noqa: F401

    with pytest.raises(ValueError, match=next(iter(kwargs))):
        gym.make("SlipRun-v1", participant="P1", **kwargs)


@pytest.mark.filterwarnings("ignore:.*SlipRun-v0 is out of date")
def test_model_options_strict_and_numpy_bools():
    import gymnasium as gym

    with pytest.raises(ValueError, match="floor_frac must be a number"):
        ModelOptions(floor_frac="0.5")
    with pytest.raises(ValueError, match="k_p_base must be a number"):
        ModelOptions(potential_tactic="landing_angle", k_p_base="1")
    assert ModelOptions(floor_frac=np.float64(0.4)).floor_frac == 0.4
    env = gym.make("SlipRun-v0", participant="P1", energy_action=np.bool_(False))
    assert env.action_space.shape == (3,)


def test_simulate_batch_refuses_flat_and_text_weights():
    with pytest.raises(ValueError, match=r"\(N, 3\) array"):
        simulate_batch("P1", np.ones(6), np.full(2, 900.0), duration_s=1.0)
    with pytest.raises(ValueError, match="array of numbers"):
        simulate_batch("P1", np.array([["1", "1", "1"]]), np.full(1, 900.0), duration_s=1.0)
    with pytest.raises(ValueError, match="e_ref_j must be numbers"):
        simulate_batch("P1", np.ones((1, 3)), np.array(["900"]), duration_s=1.0)


# --------------------------------------------------------------------------- --strategies
@pytest.mark.parametrize("doc, words", [
    ({"P1": 1}, "got a JSON dict"), ([1, 2, 3], "row 0 must be an object"),
    ([{"participant": "P1", "model": "landing_angle", "weights": "1111", "e_ref_j": 900}], "weights must be a list"),
    ([{"participant": "P1", "model": "landing_angle", "weights": [1, 1, 1, "1"], "e_ref_j": 900}], "weights must be"),
    ([{"participant": "P1", "model": "landing_angle", "weights": [1, 1, 1, 1], "e_ref_j": "900"}], "e_ref_j must be"),
    ([{"participant": 1, "model": "landing_angle", "weights": [1, 1, 1, 1], "e_ref_j": 900}], "participant must be"),
])
def test_reproduce_strategies_are_strict(tmp_path, doc, words):
    from slip_env.cli import main

    path = tmp_path / "s.json"
    path.write_text(json.dumps(doc))
    _one_line(*_call(main, ["reproduce", "--tactics", "4", "--strategies", str(path)]), words, "--strategies")


# --------------------------------------------------------------------------- hyperparameters
@pytest.mark.parametrize("item, words", [
    ("step.env_kwargs:{'participant': 'P1'}", "'participant' is set by the run itself"),
    ("step.env_kwargs:{'target_stride_m': 0.9}", "'target_stride_m' is set by the run itself"),
    ("step.seed:3", "step.seed: set by the run itself"), ("step.env:x", "step.env: set by the run itself"),
    ("step.device:cuda", "step.device: set by the run itself"), ("step.verbose:2", "step.verbose: set by the run"),
    ("step.policy:CnnPolicy", "policy must be one of MlpPolicy"),
    ("step.policy_kwargs:dict(net_arch=[-5])", "net_arch must be a list of layer widths"),
    ("step.policy_kwargs:dict(foo=1)", "unknown key(s) foo"),
    ("step.batch_size:1", "batch_size must be an integer >= 2"),
    ("step.env_kwargs:{'control_filter': 5}", "control_filter must be finite and in (0, 1]"),
    ("step.env_kwargs:{'control_filter': '0.5'}", "control_filter must be a number"),
    ("step.env_kwargs:{'bogus': 1}", "step.env_kwargs"),
    ("step.env_kwargs:5", "env_kwargs must be a mapping"),
    ("step.normalize:{'norm_obs': 'false'}", "normalize.norm_obs must be True or False"),
])
def test_train_hyperparams_refused_before_any_work(tmp_path, item, words):
    from agents.train import main

    _one_line(*_call(main, ["--log-folder", str(tmp_path / "logs"), "--grid-dir", str(tmp_path / "g"),
                            "--hyperparams", item]), words)
    assert not (tmp_path / "logs").exists() and not (tmp_path / "g").exists()


@pytest.mark.parametrize("item, words", [("env_kwargs:{'participant':'P3'}", "'participant' is set by the run"),
                                         ("policy_kwargs:dict(activation_fn=nn.ReLU)", "runs its actor with tanh"),
                                         ("env_kwargs:{'init_noise': 0.0}", "'init_noise' is set by the run")])
def test_population_hyperparams_refused_before_any_work(tmp_path, item, words):
    from agents.train import main

    _one_line(*_call(main, ["--population", "--log-folder", str(tmp_path), "--hyperparams", item]), words)
    assert not (tmp_path / "ppo").exists()


def test_env_kwargs_override_keeps_the_entry_run_settings():
    from agents.generalist import generalist_hyperparams
    from agents.ppo.hyperparams import apply_overrides

    hp = apply_overrides({"population": generalist_hyperparams()}, {"population": {"env_kwargs": {"action_increment": 0.2}}})
    assert hp["population"]["env_kwargs"] == {"action_increment": 0.2, "participant": "population", "init_noise": 1.0}


# --------------------------------------------------------------------------- policy files
@pytest.fixture
def policy_dir(tmp_path):
    d = tmp_path / "pol"
    shutil.copytree(REPO / "agents" / "models" / "generalist", d)
    return d


def _edit_npz(d, **arrays):
    z = dict(np.load(d / "policy.npz"))
    z.update(arrays)
    np.savez(d / "policy.npz", **z)


@pytest.mark.parametrize("edit, words", [
    (lambda r: {}, "lacks env_id, env_kwargs"), (lambda r: [1, 2, 3], "must hold a JSON object"),
    (lambda r: {**r, "env_kwargs": {**r["env_kwargs"], "target_stride_m": 0.9}}, "env_kwargs.target_stride_m is set"),
    (lambda r: {**r, "env_kwargs": 5}, "env_kwargs must be an object"),
    (lambda r: {**r, "env_kwargs": {**r["env_kwargs"], "action_increment": "0.1"}}, "action_increment must be a number"),
    (lambda r: {**r, "env_id": "SlipRun-v0"}, "env_id must be 'SlipRun-v1'"),
    (lambda r: {**r, "env_kwargs": {**r["env_kwargs"], "population": "martian"}}, "env_kwargs.population must be one of"),
    (lambda r: {**r, "env_kwargs": {**r["env_kwargs"], "init_noise": 3}}, "env_kwargs.init_noise must be a number in [0, 1]"),
    (lambda r: {**r, "env_kwargs": {**r["env_kwargs"], "no_such_setting": 1}}, "no_such_setting"),
])
def test_policy_json_is_checked(policy_dir, edit, words):
    from agents.tune import main

    rec = json.loads((policy_dir / "policy.json").read_text())
    (policy_dir / "policy.json").write_text(json.dumps(edit(rec)))
    _one_line(*_call(main, ["--participant", "P3", "--policy", str(policy_dir)]), words, "policy.json")


@pytest.mark.parametrize("arrays, words", [
    ({"clip_obs": np.array([1.0, 2.0])}, "clip_obs must be finite numbers of shape ()"),
    ({"obs_mean": np.array(0.0)}, "obs_mean must be finite numbers of shape (19,)"),
    ({"obs_var": np.full(19, -1.0)}, "obs_var must be >= 0"),
    ({"action_net.weight": np.zeros((3, 64))}, "action_net.weight must be finite numbers of shape (4, 64)"),
    ({"epsilon": np.array(np.nan)}, "epsilon must be finite"),
])
def test_policy_arrays_are_checked(policy_dir, arrays, words):
    from agents.tune import main

    _edit_npz(policy_dir, **arrays)
    _one_line(*_call(main, ["--participant", "P3", "--policy", str(policy_dir)]), words, "policy.npz")


def test_policy_files_are_bounded(policy_dir):
    from agents.generalist import GeneralistPolicy

    (policy_dir / "policy.json").unlink()
    (policy_dir / "policy.json").symlink_to("/dev/zero")
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="not a regular file"):
        GeneralistPolicy(policy_dir)
    assert time.perf_counter() - t0 < 2.0


# --------------------------------------------------------------------------- grid manifest
@pytest.mark.parametrize("table, words", [
    (None, "shard_sha256 must be an object"), ([], "shard_sha256 must be an object"),
    ("abc", "shard_sha256 must be an object"), ({"shard-000000.parquet": "abc"}, "is not a shard's SHA-256"),
    ({"shard-000000.parquet": 5}, "is not a shard's SHA-256"), ({"x.parquet": "0" * 64}, "is not a shard's SHA-256"),
])
def test_manifest_checksum_table_is_checked(tmp_path, table, words):
    store = _store(tmp_path, table)
    with pytest.raises(ValueError, match=words):
        store.read_manifest()
    with pytest.raises(ValueError, match=words):
        store.finished()  # never "no checksums, trust the shards"


@pytest.mark.parametrize("edit, words", [({"n_shards": 2}, "n_shards 2 is not ceil"), ({"n_shards": "4"}, "n_shards must be"),
                                         ({"n_runs": 12, "n_shards": 3}, "n_runs 12 is not the product of shape"),
                                         ({"n_runs": True}, "n_runs must be a positive integer")])
def test_manifest_counts_are_checked(tmp_path, edit, words):
    store = _store(tmp_path, {})
    m = json.loads(store.manifest_path.read_text())
    store.manifest_path.write_text(json.dumps({**m, **edit}))
    with pytest.raises(ValueError, match=words):
        store.read_manifest()


def test_grid_size_refused_before_anything(tmp_path):
    from agents.grid.cli import main

    t0 = time.perf_counter()
    _one_line(*_call(main, ["--participant", "P1", "--e-step", "1e-3", "--e-span", "1e5", "--shard-runs", "8",
                            "--out", str(tmp_path / "g")]), "E_ref values")
    _one_line(*_call(main, ["--participant", "P1", "--e-step", "1", "--e-span", "1e5", "--shard-runs", "8",
                            "--out", str(tmp_path / "g")]), "shards, more than", "--shard-runs")
    assert not (tmp_path / "g").exists() and time.perf_counter() - t0 < 2.0


# --------------------------------------------------------------------------- outputs
def test_output_conflicts(tmp_path):
    a = tmp_path / "a.json"
    assert "same file" in output_conflict([("--json", a), ("--csv", tmp_path / "." / "a.json")])
    assert "is the input" in output_conflict([("--json", a)], inputs=[("--participant", a)])
    assert "inside" in output_conflict([("--json", tmp_path / "s" / "manifest.json")], owned_dirs=[("store", tmp_path / "s")])
    assert output_conflict([("--json", a), ("--csv", None)], owned_dirs=[("x", None)]) is None


def test_simulate_same_output_twice_is_refused_before_work(tmp_path):
    from slip_env.cli import main

    out = tmp_path / "c.json"
    _one_line(*_call(main, ["simulate", "--json", str(out), "--csv", str(out)]), "same file")
    assert not out.exists()
    toml = tmp_path / "p.toml"
    toml.write_text('base = "P1"\n')
    _one_line(*_call(main, ["simulate", "--participant", str(toml), "--json", str(toml)]), "is the input")
    assert toml.read_text() == 'base = "P1"\n'


def test_grid_json_inside_its_store_is_refused(tmp_path):
    from agents.grid import GridSpec
    from agents.grid.cli import main

    spec = GridSpec.build("P1", w_step=2.0, e_step=300.0)
    root = spec.root(tmp_path)
    root.mkdir(parents=True)  # a store that exists (its manifest would be overwritten)
    _one_line(*_call(main, ["--participant", "P1", "--w-step", "2", "--e-step", "300", "--out", str(tmp_path),
                            "--json", str(root / "manifest.json")]), "inside the grid store")
    assert not (root / "manifest.json").exists()
