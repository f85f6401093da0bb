"""Settings defined once: the PPO hyperparameter file (RL Zoo format) and its overrides, flags
generated from settings dataclasses, and the one atomic write."""

from __future__ import annotations

import json
import os
from dataclasses import MISSING, dataclass

import pytest

from agents.ppo.hyperparams import (HYPERPARAMS, PHASE_ENTRIES, YAML_PATH, apply_overrides, load_hyperparams,
                                    normalize_arguments, parse_mapping, parse_overrides, ppo_arguments)
from slip_env.cli.args import add_flags, check_settings, flag_of, from_flags, setting
from slip_env.cli.common import Parser
from slip_env.files import (NAME_MAX_BYTES, atomic_write, atomic_write_json, is_temp, json_text, temp_path,
                            writable_error, write_together)


def test_the_yaml_is_rl_zoo_format_and_holds_train_pys_phases():
    entries = load_hyperparams(YAML_PATH)
    for phase, env_id in PHASE_ENTRIES.items():
        hp = entries[env_id]
        assert HYPERPARAMS[phase] == hp
        assert hp["policy"] == "MlpPolicy" and isinstance(hp["policy_kwargs"], str)
        args = ppo_arguments(hp)
        assert set(args) >= {"n_steps", "batch_size", "learning_rate", "gamma", "policy_kwargs"}
        assert "n_envs" not in args and "env_kwargs" not in args and "lr_power" not in args
        assert args["policy_kwargs"]["net_arch"] == [64, 64]
    assert normalize_arguments(HYPERPARAMS["step"]) == {"norm_obs": True, "norm_reward": False}
    assert normalize_arguments(HYPERPARAMS["episode"]) == {"norm_obs": False, "norm_reward": True}
    assert "env_kwargs" not in HYPERPARAMS["step"]  # SlipRun-v1 as registered: no env workaround
    assert PHASE_ENTRIES["step"] == "SlipRun-v1"


def test_the_sliprun_v1_entry_is_what_rl_zoo_can_read():
    """RL Zoo passes every key that is not its own to PPO: the SlipRun-v1 entry holds only RL Zoo's
    keys and PPO's arguments (no train.py-only key), and its schedule is RL Zoo's ``lin_``."""
    import inspect

    from stable_baselines3 import PPO

    from agents.ppo.hyperparams import ZOO_KEYS, LinearSchedule, check_hyperparams

    entry = load_hyperparams(YAML_PATH)["SlipRun-v1"]
    ppo_params = set(inspect.signature(PPO.__init__).parameters)
    assert set(entry) <= set(ZOO_KEYS) | ppo_params, set(entry) - set(ZOO_KEYS) - ppo_params
    assert entry["learning_rate"] == "lin_3e-4" and entry["n_timesteps"] == 1e6
    lr = ppo_arguments(entry)["learning_rate"]
    assert isinstance(lr, LinearSchedule) and lr(1.0) == pytest.approx(3e-4) and lr(0.25) == pytest.approx(7.5e-5)
    for bad, words in (("lin_fast", "lin_<number>"), ("exp_3e-4", "lin_<number>"), ("lin_2.0", "learning_rate")):
        with pytest.raises(ValueError, match=words):
            check_hyperparams({"step": {**entry, "learning_rate": bad}})
    with pytest.raises(ValueError, match="n_timesteps must be an integer"):
        check_hyperparams({"step": {**entry, "n_timesteps": 1.5}})


def test_overrides_apply_per_phase_and_unknown_keys_are_refused():
    ov = parse_overrides(["learning_rate:1e-3", "step.n_epochs:5", "episode.policy_kwargs:dict(net_arch=[32])"],
                         ["step", "episode"])
    assert ov == {"step": {"learning_rate": 1e-3, "n_epochs": 5},
                  "episode": {"learning_rate": 1e-3, "policy_kwargs": "dict(net_arch=[32])"}}
    hp = apply_overrides(HYPERPARAMS, ov)
    assert hp["step"]["n_epochs"] == 5 and hp["episode"]["n_epochs"] == HYPERPARAMS["episode"]["n_epochs"]
    assert ppo_arguments(hp["episode"])["policy_kwargs"] == {"net_arch": [32]}
    assert HYPERPARAMS["step"]["n_epochs"] == 10  # the loaded table is untouched
    with pytest.raises(ValueError, match="not a PPO, RL Zoo or train.py hyperparameter"):
        apply_overrides(HYPERPARAMS, {"step": {"learning_rat": 1.0}})
    for bad, words in ((["lr"], "key:value"), (["walk.n_steps:3"], "unknown phase"), (["n_steps:[1"], "YAML")):
        with pytest.raises(ValueError, match=words):
            parse_overrides(bad, ["step", "episode"])


def test_rl_zoo_mapping_strings_are_read_without_executing_anything():
    import torch.nn as nn

    assert parse_mapping("dict(log_std_init=-1, activation_fn=nn.Tanh, net_arch=dict(pi=[8], vf=[8]))", "p") == \
        {"log_std_init": -1, "activation_fn": nn.Tanh, "net_arch": {"pi": [8], "vf": [8]}}
    assert parse_mapping("{'norm_obs': False}", "n") == {"norm_obs": False}
    with pytest.raises(ValueError, match="cannot read"):
        parse_mapping("__import__('os').system('true')", "p")


def test_train_py_copies_the_hyperparameters_it_used():
    from agents import train

    args = train.parse_args(["--hyperparams", "step.n_epochs:3", "--n-envs", "4"])
    assert args.hyperparams["step"]["n_epochs"] == 3 and args.hyperparams["step"]["n_envs"] == 4
    assert args.hyperparams["episode"]["n_envs"] == 4
    assert json.loads(json.dumps(args.hyperparams))["episode"]["learning_rate"] == 3e-3


@pytest.mark.parametrize("item, words", [("step.gama:0.9", "gama"), ("n_steps:0", "step.n_steps must be an integer"),
                                         ("episode.gamma:1.5", "episode.gamma must be finite and in [0, 1]"),
                                         ("policy_kwargs:dict(net_arch=", "policy_kwargs")])
def test_bad_override_is_one_line_before_any_work(item, words, capsys):
    from agents import train

    with pytest.raises(SystemExit) as e:
        train.parse_args(["--hyperparams", item])
    err = capsys.readouterr().err.strip()
    assert e.value.code == 2 and len(err.splitlines()) == 1 and err.startswith("train.py: error:") and words in err


@dataclass
class _Demo:
    path: str = setting(MISSING, "a required path")
    count: int = setting(3, "how many", low=1, high=9)
    rate: float | None = setting(None, "a rate", low=0.0, low_inclusive=False)
    mode: str = setting("a", "which", choices=("a", "b"))
    triple: tuple[float, float, float] = setting((1.0, 2.0, 3.0), "three numbers", nargs=3)
    quiet: bool = setting(False, "less output")
    progress: bool = setting(True, "bars", negate="--no-progress")

    def __post_init__(self) -> None:
        check_settings(self, label=flag_of)


def test_flags_are_generated_from_the_fields():
    ap = Parser(prog="demo")
    add_flags(ap, _Demo)
    d = from_flags(_Demo, ap.parse_args(["--path", "x", "--count", "5", "--rate", "0.5", "--triple", "4", "5", "6",
                                         "--quiet", "--no-progress"]))
    assert d == _Demo("x", 5, 0.5, "a", (4.0, 5.0, 6.0), True, False)
    assert from_flags(_Demo, ap.parse_args(["--path", "y"])) == _Demo("y")
    with pytest.raises(ValueError, match=r"--count must be an integer in \[1, 9\]"):
        from_flags(_Demo, ap.parse_args(["--path", "y", "--count", "10"]))
    with pytest.raises(ValueError, match=r"--rate must be finite and in \(0, inf\]"):
        from_flags(_Demo, ap.parse_args(["--path", "y", "--rate", "0"]))
    for argv, words in ((["--count", "1"], "required: --path"), (["--path", "y", "--mode", "c"], "invalid choice"),
                        (["--path", "y", "--count", "x"], r"argument --count: must be an integer in \[1, 9\], got 'x'"),
                        (["--path", "y", "--count", "2.5"], r"must be an integer in \[1, 9\], got '2.5'"),
                        (["--path", "y", "--rate", "fast"], r"argument --rate: must be a number in \(0, inf\], got 'fast'")):
        with pytest.raises(ValueError, match=words):
            ap.parse_args(argv)


def test_atomic_write_names_the_target_and_leaves_no_temporary_file(tmp_path):
    target = tmp_path / "a.json"
    atomic_write(target, "{}\n")
    assert target.read_text() == "{}\n"
    with pytest.raises(ValueError, match=f"cannot write '{tmp_path / 'no' / 'b.json'}'"):
        atomic_write(tmp_path / "no" / "b.json", "x")

    def broken(path):
        path.write_text("half")
        raise OSError(28, "No space left on device")

    with pytest.raises(ValueError, match="No space left"):
        write_together([(tmp_path / "c.txt", "c"), (tmp_path / "d.png", broken)])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]  # neither c.txt nor d.png nor a temp
    assert not any(is_temp(p) for p in tmp_path.iterdir())


def test_write_together_makes_directories_and_removes_them_when_a_write_fails(tmp_path):
    def broken(path):
        path.write_text("half")
        raise OSError(28, "No space left on device")

    with pytest.raises(ValueError, match=r"cannot write '.*b\.png': No space left"):
        write_together([(tmp_path / "figs" / "deep" / "a.png", "a"), (tmp_path / "figs" / "deep" / "b.png", broken)],
                       make_parents=True)
    assert list(tmp_path.iterdir()) == []  # neither the files nor the directories made for them
    (tmp_path / "kept").mkdir()
    with pytest.raises(ValueError):
        write_together([(tmp_path / "kept" / "new" / "a.txt", broken)], make_parents=True)
    assert [p.name for p in tmp_path.iterdir()] == ["kept"] and list((tmp_path / "kept").iterdir()) == []
    out = write_together([(tmp_path / "figs" / "a.txt", "a"), (tmp_path / "b.txt", "b")], make_parents=True)
    assert [p.read_text() for p in out] == ["a", "b"]


def test_a_valid_long_name_writes_and_a_too_long_one_names_the_target(tmp_path):
    """The temporary name of a target is never longer than the target allows: a 250-byte name
    writes; a 256-byte name fails naming the user's path, not the temporary one."""
    ok = tmp_path / ("a" * 245 + ".json")
    atomic_write(ok, "{}\n")
    assert ok.read_text() == "{}\n" and len(temp_path(ok).name.encode()) <= NAME_MAX_BYTES
    bad = tmp_path / ("b" * 251 + ".json")
    with pytest.raises(ValueError) as e:
        atomic_write(bad, "{}\n")
    assert str(e.value).startswith(f"cannot write '{bad}'") and ".tmp-" not in str(e.value)
    assert writable_error(bad) == f"the file name is longer than {NAME_MAX_BYTES} bytes"
    assert sorted(p.name for p in tmp_path.iterdir()) == [ok.name]


def test_writable_error_tries_the_directory(tmp_path):
    assert writable_error(tmp_path / "x.json") is None
    assert writable_error(tmp_path / "new" / "deeper" / "x.json") is None  # to be created: its ancestor is tried
    (tmp_path / "f").write_text("")
    assert "is not a directory" in writable_error(tmp_path / "f" / "x.json")
    assert list(p.name for p in tmp_path.iterdir()) == ["f"]  # the probe is gone
    from pathlib import Path

    if Path("/proc/self").is_dir():  # Linux: root passes os.access on /proc, a write does not
        assert "does not accept new files" in writable_error("/proc/x.json")


def test_no_write_replaces_a_device_a_pipe_or_a_link(tmp_path, capsys):
    """An output path at a FIFO, a symbolic link (``/dev/stdout``) or a device (``/dev/null``,
    which root may rename onto) is refused, by the commands' check before any work and by the
    write itself, and is left as it was; before, the write renamed a regular file onto it."""
    import stat

    from agents.tune import main as tune_main

    fifo, link, target = tmp_path / "fifo", tmp_path / "link.json", tmp_path / "real.json"
    os.mkfifo(fifo)
    target.write_text("{}")
    link.symlink_to(target)
    for path, words in ((fifo, "not a regular file"), (link, "symbolic link"), ("/dev/null", "not a regular file")):
        assert words in writable_error(path)
        with pytest.raises(ValueError, match=f"cannot write '{path}': it is .*{words}"):
            atomic_write(path, "x")
        with pytest.raises(SystemExit) as e:
            tune_main(["--participant", "P3", "--json", str(path)])
        err = capsys.readouterr().err
        assert e.value.code == 2 and words in err and err.count("\n") == 1, err
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode) and link.is_symlink() and target.read_text() == "{}"
    assert stat.S_ISCHR(os.lstat("/dev/null").st_mode)
    assert writable_error(target) is None and writable_error(tmp_path) is None  # a file, or a directory


def test_json_is_always_valid_json_with_null_for_non_finite_numbers(tmp_path):
    import math

    import numpy as np

    data = {"a": math.inf, "b": [1.5, -math.inf, (math.nan, 2)], "c": {"d": np.float64("nan"), "e": 3},
            "f": np.float32(np.inf), "g": "NaN", "h": True}
    text = json_text(data, default=float)

    def refuse(token):
        raise ValueError(f"not JSON: {token}")

    assert json.loads(text, parse_constant=refuse) == {"a": None, "b": [1.5, None, [None, 2]],
                                                        "c": {"d": None, "e": 3}, "f": None, "g": "NaN", "h": True}
    finite = {"x": [0.1, 2.0, 1e-300], "y": {"z": -0.0}}
    assert json_text(finite) == json.dumps(finite, indent=2) + "\n"  # finite data: byte for byte as before
    atomic_write_json(tmp_path / "a.json", {"score": math.inf}, indent=1)
    assert json.loads((tmp_path / "a.json").read_text(), parse_constant=refuse) == {"score": None}
