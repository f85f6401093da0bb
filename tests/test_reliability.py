"""Property tests (hypothesis) over the participant TOML and the command-line flag space, and one
sweep of every CLI entry point over bad inputs.

Every generated case is validation only: it either passes the checks (then no work is done: the
simulation or the grid is replaced by a marker that stops the command at its first step of work)
or fails with a ValueError / exit status 2 and one line. Never another exception, a traceback or a
second line. 2,050 cases in the default run (1,100 + 200 + 250 + 400 + 100); ``-m slow`` runs ten times as many."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cli_capture import call_main

from slip_env.model.participants import (ALIASES, RANGES, Participant, load_participant, participant_from_dict)

REPO = Path(__file__).resolve().parents[1]


def fast(examples: int) -> settings:
    """Settings of a property: no deadline (the first case imports), no example database."""
    return settings(max_examples=examples, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


def n(default: int) -> int:
    """Examples of a property: ``default`` normally, 10x under ``-m slow`` (SLIPRUN_SLOW=1)."""
    return default * 10 if os.environ.get("SLIPRUN_SLOW") == "1" else default


# --------------------------------------------------------------------------- values
NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**7, 10**7),
                    st.sampled_from([0, 0.0, -0.0, 1e-300, 1e300, 28500.0, 0.5, 2.0, 2.0001]))
TEXT = st.one_of(st.text(max_size=12), st.sampled_from(["", "0.5", "012", "1111", "nan", "P1", "../x", "1e3"]))
SCALARS = st.one_of(NUMBERS, TEXT, st.booleans())
VALUES = st.one_of(SCALARS, st.lists(SCALARS, max_size=5), st.dictionaries(TEXT, SCALARS, max_size=3))
GAIT = st.dictionaries(st.sampled_from(["stride_m", "stride_sd_m", "cadence_hz", "cadence_sd_hz", "amplitude_mm",
                                        "amplitude_sd_mm", "speed"]), st.one_of(NUMBERS, TEXT), max_size=7)
KEYS = st.sampled_from(sorted(set(ALIASES) | set(RANGES) | {"table4_weights", "base_gains_source", "bogus", "Name"}))
TOML_DICTS = st.fixed_dictionaries(
    {}, optional={"base": st.one_of(st.sampled_from(["P1", "P3", "p2", "P9", "x.toml", ""]), NUMBERS),
                  "name": st.one_of(st.sampled_from(["runner", "", ".hidden", "a/b", "x" * 65]), NUMBERS),
                  "experiment": GAIT, "table4_weights": st.one_of(st.lists(NUMBERS, max_size=5), TEXT)},
).flatmap(lambda d: st.dictionaries(KEYS, VALUES, max_size=4).map(lambda extra: {**extra, **d}))


def _check_participant(p: Participant) -> None:
    for fname, (lo, hi, li, hi_inc) in RANGES.items():
        v = getattr(p, fname)
        assert isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
        assert (v >= lo if li else v > lo) and (v <= hi if hi_inc else v < hi)
    assert all(isinstance(w, (int, float)) and not isinstance(w, bool) and 0.0 <= w <= 2.0 for w in p.table4_weights)
    assert isinstance(p.name, str) and p.name


def _one_line_value_error(fn, *args):
    try:
        return fn(*args)
    except ValueError as e:
        msg = str(e)
        assert msg and "\n" not in msg and len(msg) < 2000, msg
        return None


@fast(n(1100))
@given(TOML_DICTS)
def test_participant_mapping_property(data):
    p = _one_line_value_error(participant_from_dict, data)
    if p is not None:
        _check_participant(p)
        for key, value in data.items():  # a value that was taken is the number given, never text
            if key in ALIASES or key in RANGES:
                assert not isinstance(value, (str, bool))


@pytest.fixture(scope="module")
def toml_dir():
    with tempfile.TemporaryDirectory() as d:
        yield Path(d)


@fast(n(200))
@given(TOML_DICTS)
def test_participant_file_property(toml_dir, data):
    path = toml_dir / "p.toml"
    try:
        path.write_text(tomli_w.dumps(data))
    except (TypeError, ValueError):  # not expressible in TOML (NaN keys and the like)
        return
    p = _one_line_value_error(load_participant, path)
    if p is not None:
        _check_participant(p)


# --------------------------------------------------------------------------- flags
class ReachedWork(Exception):
    """Raised where a command would start its work: the checks before it all passed."""


def _stop(*args, **kwargs):
    raise ReachedWork


FLAG_VALUES = st.one_of(st.sampled_from(["0", "-1", "nan", "inf", "-inf", "1e400", "0.5", "2", "3", "abc", "",
                                         "1,1,1", "1,1", "1,1,1,1", "P1", "P9", "/dev/zero", "m=0", "k=abc",
                                         "1e-3", "1e5", "100000", "8", "x=1"]),
                        st.floats(allow_nan=True).map(repr), st.integers(-10**9, 10**9).map(str))


def _argv(flags):
    return st.lists(st.tuples(st.sampled_from(flags), FLAG_VALUES), max_size=4).map(
        lambda pairs: [x for pair in pairs for x in pair])


def _run_cli(main, argv):
    return call_main(main, argv, stop_at=ReachedWork)


SIMULATE_FLAGS = ["--participant", "--weights", "--e-ref", "--duration", "--set", "--integrator",
                  "--floor-frac", "--dt-s", "--window-s", "--potential-tactic", "--k-p-base", "--theta-sign"]


@fast(n(250))
@given(_argv(SIMULATE_FLAGS))
def test_simulate_flag_property(monkeypatch, tmp_path, argv):
    from slip_env.cli import main
    from slip_env.cli import simulate as sim

    monkeypatch.setattr(sim, "simulate", _stop)
    rc, err = _run_cli(main, ["simulate", *argv, "--json", str(tmp_path / "o.json")])
    assert rc == "work" or (rc == 2 and err.count("\n") == 1 and "Traceback" not in err), (argv, rc, err)


GRID_FLAGS = ["--participant", "--w-step", "--e-step", "--e-span", "--duration", "--shard-runs", "--workers",
              "--speed-tol", "--backend", "--match"]


@fast(n(400))
@given(_argv(GRID_FLAGS))
def test_grid_flag_property(monkeypatch, tmp_path, argv):
    from agents.grid import cli

    monkeypatch.setattr(cli, "run_grid", _stop)
    rc, err = _run_cli(cli.main, [*argv, "--out", str(tmp_path / "g"), "--no-progress"])
    assert rc == "work" or (rc == 2 and err.count("\n") == 1 and "Traceback" not in err), (argv, rc, err)


TRAIN_FLAGS = ["--participant", "--timesteps", "--seed", "--n-envs", "--decision", "--eval-freq", "--device",
               "--coarse-w-step", "--coarse-e-step", "--grid-workers", "--cmaes-evals", "--match",
               "--potential-tactic", "--hyperparams"]
HP_ITEMS = st.sampled_from(["step.seed:1", "n_steps:0", "batch_size:1", "gamma:2", "learning_rate:lin_x",
                            "step.env_kwargs:{'participant': 'P1'}", "normalize:{'norm_obs': 'false'}",
                            "policy_kwargs:dict(net_arch=[-5])", "step.env_kwargs:{'control_filter': 0.5}",
                            "ent_coef:0.01", "step.policy:CnnPolicy", "episode.n_epochs:3", "bogus:1"])


@fast(n(100))
@given(_argv(TRAIN_FLAGS[:-1]), st.lists(HP_ITEMS, max_size=2))
def test_train_flag_property(monkeypatch, tmp_path, argv, items):
    from agents import train

    monkeypatch.setattr(train, "start_run", _stop)
    extra = ["--hyperparams", *items] if items else []
    rc, err = _run_cli(train.main, [*argv, *extra, "--log-folder", str(tmp_path / "l"),
                                    "--grid-dir", str(tmp_path / "g"), "--no-progress"])
    assert rc == "work" or (rc == 2 and err.count("\n") == 1 and "Traceback" not in err), (argv, items, rc, err)
    assert not (tmp_path / "l").exists()


@pytest.mark.slow
def test_properties_at_ten_times_the_examples():
    """The properties above with 10x the examples (a subprocess, so that their settings are read anew)."""
    env = {**os.environ, "SLIPRUN_SLOW": "1", "PYTHONPATH": str(REPO)}
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", __file__, "-k", "property"],
                       cwd=REPO, env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-3000:]


# --------------------------------------------------------------------------- every entry point
def _bad_inputs(tmp: Path) -> list[tuple[str, list[str]]]:
    """(entry point, argv) pairs of bad input, one or more per entry point."""
    (tmp / "loop.toml").symlink_to(tmp / "loop2.toml")
    (tmp / "loop2.toml").symlink_to(tmp / "loop.toml")
    (tmp / "w.toml").write_text('base = "P1"\ntable4_weights = "012"\n')
    (tmp / "s.json").write_text('{"P1": 1}')
    (tmp / "csv.csv").write_text("time_s\n" + "1," * 5000 + "\n")
    fifo = tmp / "fifo.toml"
    os.mkfifo(fifo)
    return [
        ("slip_env", ["simulate", "--participant", "/dev/zero"]),
        ("slip_env", ["simulate", "--participant", str(fifo)]),
        ("slip_env", ["simulate", "--participant", str(tmp / "loop.toml")]),
        ("slip_env", ["simulate", "--participant", str(tmp / "w.toml")]),
        ("slip_env", ["simulate", "--json", str(tmp / "c.json"), "--csv", str(tmp / "c.json")]),
        ("slip_env", ["simulate", "--weights", "1,1,1,1"]),
        ("slip_env", ["reproduce", "--tactics", "4", "--strategies", str(tmp / "s.json")]),
        ("slip_env", ["reproduce", "--tactics", "4", "--strategies", "/dev/zero"]),
        ("slip_env", ["identify", "--csv", "/dev/zero", "--out", str(tmp / "r.toml")]),
        ("slip_env", ["identify", "--csv", str(tmp / "csv.csv"), "--out", str(tmp / "r.toml")]),
        ("slip_env", ["calibrate", "--duration", "0"]),
        ("slip_env", ["calibrate", "--json", str(tmp)]),
        ("grid", ["--participant", "P1", "--e-step", "1e-3", "--e-span", "1e5", "--shard-runs", "8",
                  "--out", str(tmp / "g")]),
        ("grid", ["--participant", str(fifo), "--out", str(tmp / "g")]),
        ("base_gains", ["--participant", "/dev/zero"]),
        ("base_gains", ["--participant", "P1", "--json", str(tmp)]),
        ("tune", ["--participant", "P3", "--policy", str(tmp)]),
        ("tune", ["--participant", str(tmp / "loop.toml")]),
        ("train", ["--participant", "P3", "--hyperparams", "step.env_kwargs:{'participant': 'P1'}",
                   "--log-folder", str(tmp / "l")]),
        ("train", ["--participant", "/dev/zero", "--log-folder", str(tmp / "l")]),
        ("train", ["--resume", str(tmp)]),
        ("train", ["--population", "--hyperparams", "env_kwargs:{'participant': 'P3'}", "--log-folder", str(tmp / "l")]),
        ("train", ["--population", "--resume", str(tmp)]),
    ]


def _mains():
    from agents.base_gains import main as base_gains
    from agents.grid.cli import main as grid
    from agents.train import main as train
    from agents.tune import main as tune
    from slip_env.cli import main as slip_env

    return {"slip_env": slip_env, "grid": grid, "base_gains": base_gains, "tune": tune, "train": train}


def test_every_entry_point_one_line_exit_2(tmp_path):
    mains = _mains()
    for name, argv in _bad_inputs(tmp_path):
        rc, err = _run_cli(mains[name], argv)
        assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err, (name, argv, rc, err)
        assert err.split(": error: ")[-1].strip() and "error:" in err, (name, argv, err)
    assert not (tmp_path / "l").exists() and not (tmp_path / "g").exists()


def test_entry_point_as_a_process():
    """The same as a real process (the module's own ``__main__``): one line, exit 2 (one process;
    the in-process sweep above covers every entry point's ``main``)."""
    argv = ["-m", "slip_env", "simulate", "--participant", "/dev/zero"]
    r = subprocess.run([sys.executable, *argv], cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)},
                       capture_output=True, text=True, timeout=120)
    lines = [ln for ln in r.stderr.splitlines() if not ln.startswith("compiling the simulator")]
    assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
