"""Hostile input, second pass (continued from test_hostile_input.py): train.py runs and their
resume, CSV limits, failures after the checks, and the bounded reads of store, checkpoint and
hyperparameter files.

Each case is validation only (no simulation, no training), so the file runs in seconds."""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

import pytest

from slip_env import get_participant
from slip_env.files import check_csv_input

from cli_capture import assert_one_line as _one_line, call_main as _call, small_store as _store

REPO = Path(__file__).resolve().parents[1]


# --------------------------------------------------------------------------- train.py runs
@pytest.fixture
def run_dir(tmp_path):
    """A run directory with its config.json, as train.py writes it (no work done)."""
    from agents import train

    args = train.parse_args(["--log-folder", str(tmp_path / "logs"), "--grid-dir", str(tmp_path / "g"),
                             "--no-progress"])
    return train.start_run(args, get_participant(args.participant))


def test_resume_json_onto_its_config_is_refused(run_dir):
    from agents.train import main

    before = (run_dir / "config.json").read_text()
    _one_line(*_call(main, ["--resume", str(run_dir), "--json", str(run_dir / "config.json")]), "--json")
    assert (run_dir / "config.json").read_text() == before


@pytest.mark.parametrize("extra, words", [(["--participant", "P1"], "--participant cannot be given with --resume"),
                                          (["--timesteps", "5"], "--timesteps cannot be given with --resume")])
def test_resume_refuses_new_settings(run_dir, extra, words):
    from agents.train import main

    _one_line(*_call(main, ["--resume", str(run_dir), *extra]), words)


def test_resume_refuses_unknown_config_keys_nan_rows_and_a_rows_file(run_dir):
    from agents.train import main

    cfg = run_dir / "config.json"
    good = json.loads(cfg.read_text())
    cfg.write_text(json.dumps({**good, "args": {**good["args"], "colour": "red"}}))
    _one_line(*_call(main, ["--resume", str(run_dir)]), "unknown setting(s) args.colour")
    cfg.write_text(json.dumps(good))
    (run_dir / "rows").mkdir()
    (run_dir / "rows" / "base.json").write_text('{"method": "base", "stride_m": NaN}')
    _one_line(*_call(main, ["--resume", str(run_dir)]), "NaN is not a JSON number", "base.json")
    shutil.rmtree(run_dir / "rows")
    (run_dir / "rows").write_text("")
    _one_line(*_call(main, ["--resume", str(run_dir)]), "rows", "is not a directory")


def test_resume_config_naming_a_device_is_refused(run_dir):
    from agents.train import main

    cfg = run_dir / "config.json"
    good = json.loads(cfg.read_text())
    cfg.write_text(json.dumps({**good, "args": {**good["args"], "participant": "/dev/zero"}}))
    t0 = time.perf_counter()
    _one_line(*_call(main, ["--resume", str(run_dir)]), "not a regular file")
    cfg.unlink()
    cfg.symlink_to("/dev/zero")
    _one_line(*_call(main, ["--resume", str(run_dir)]), "not a regular file")
    assert time.perf_counter() - t0 < 2.0


def test_two_runs_sharing_a_grid_dir(tmp_path):
    """The second run is refused in one line, before it makes a run directory."""
    from agents.grid import GridSpec
    from slip_env.sweep.store import ShardStore
    from agents.train import main

    spec = GridSpec.build("P3", w_step=0.5, e_step=1.0)  # train.py's default coarse grid
    holder = ShardStore(spec.root(tmp_path / "g"), spec.n_shards, spec.rows_of)
    holder.acquire()
    try:
        _one_line(*_call(main, ["--log-folder", str(tmp_path / "logs"), "--grid-dir", str(tmp_path / "g"),
                                "--no-progress"]), "is being written by another process")
    finally:
        holder.release()
    assert not (tmp_path / "logs").exists()


def test_paths_that_are_files(tmp_path):
    from agents.train import main

    (tmp_path / "L").mkdir()
    (tmp_path / "L" / "ppo").write_text("")
    (tmp_path / "G").mkdir()
    (tmp_path / "G" / "P3").write_text("")
    _one_line(*_call(main, ["--log-folder", str(tmp_path / "L")]), "--log-folder", "is a file")
    _one_line(*_call(main, ["--population", "--log-folder", str(tmp_path / "L")]), "--log-folder", "is a file")
    _one_line(*_call(main, ["--log-folder", str(tmp_path / "logs"), "--grid-dir", str(tmp_path / "G")]),
              "--grid-dir", "is a file")
    assert not (tmp_path / "logs").exists()


# --------------------------------------------------------------------------- CSV limits
def test_csv_line_and_field_caps(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("time_s,fz_n\n" + ",".join(["1"] * 3_000_000) + "\n")
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="line 2 is 5999999 bytes"):
        check_csv_input(path, "--csv")
    path.write_text("a\n" + ",".join(["1"] * 1001) + "\n")
    with pytest.raises(ValueError, match="more than 1000 fields"):
        check_csv_input(path, "--csv")
    assert time.perf_counter() - t0 < 2.0
    path.write_text("a,b\n1,2\n")
    assert check_csv_input(path, "--csv") == b"a,b\n1,2\n"
    path.write_text("time_s,fz_n, fz_n\n1,2,3\n")
    with pytest.raises(ValueError, match="column\\(s\\) 'fz_n' appear more than once"):
        check_csv_input(path, "--csv")


def test_identify_refuses_a_6mb_line_quickly(tmp_path):
    from slip_env.cli import main

    path = tmp_path / "t.csv"
    path.write_text("time_s,fz_n\n" + ",".join(["1"] * 3_000_000) + "\n")
    t0 = time.perf_counter()
    _one_line(*_call(main, ["identify", "--csv", str(path), "--out", str(tmp_path / "r.toml")]), "line 2")
    assert time.perf_counter() - t0 < 2.0


def test_failures_after_the_checks_are_one_line(tmp_path, monkeypatch):
    """A failure during the run (a full disk, the grid's lock taken by a run that started at the
    same moment) is one line: before the grid row the fresh run directory is removed, after it the
    directory is kept and the line says how to continue."""
    import errno

    from agents import train
    from slip_env.sweep.store import StoreLockedError

    argv = ["--log-folder", str(tmp_path / "logs"), "--grid-dir", str(tmp_path / "g"), "--no-progress"]
    monkeypatch.setattr(train, "paper_rows", lambda study: [])

    def locked(study):
        raise StoreLockedError("grid_out/P3/x is being written by another process (pid 1)")

    monkeypatch.setattr(train, "grid_row", locked)
    _one_line(*_call(train.main, argv), "being written by another process")
    assert list((tmp_path / "logs" / "ppo").iterdir()) == []

    def full(study):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(train, "grid_row", lambda study: {"method": "grid"})
    monkeypatch.setattr(train, "cmaes_row", full)
    rc, err = _call(train.main, argv)
    (run,) = (tmp_path / "logs" / "ppo").iterdir()
    _one_line(rc, err, "No space left on device", f"--resume {run}")
    assert (run / "rows" / "grid.json").is_file()


# --------------------------------------------------------------------------- store, checkpoint and hyperparameter files
def test_a_shard_that_is_a_fifo_is_reported_not_read(tmp_path):
    """A shard swapped for a FIFO is reported as unreadable at once (no blocking read)."""
    from slip_env.sweep.store import ShardWarning

    store = _store(tmp_path, {"shard-000000.parquet": "0" * 64})
    os.mkfifo(store.root / "shard-000000.parquet")
    t0 = time.perf_counter()
    with pytest.warns(ShardWarning, match="is unreadable .*not a regular file"):
        assert store.finished() == set()
    assert time.perf_counter() - t0 < 2.0


def test_checkpoint_files_are_bounded(tmp_path):
    """A checkpoint file over the 100 MB cap is refused by its size, before it is read."""
    from agents.ppo.checkpoint import check_json_file, load_progress

    big = tmp_path / "progress.json"
    with open(big, "wb") as f:
        f.truncate(100 * 1024 * 1024 + 1)  # sparse: nothing is written
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="progress.json' is 104857601 bytes, more than the 100 MB allowed"):
        load_progress(tmp_path)
    with pytest.raises(ValueError, match="more than the 100 MB allowed"):
        check_json_file(big)
    assert time.perf_counter() - t0 < 2.0


@pytest.mark.parametrize("kind", ["dev_zero", "fifo"])
def test_hyperparameter_file_is_bounded(tmp_path, kind):
    from agents.ppo.hyperparams import load_hyperparams

    path = Path("/dev/zero")
    if kind == "fifo":
        path = tmp_path / "hp.yml"
        os.mkfifo(path)
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="hyperparameter file .* is not a regular file"):
        load_hyperparams(path)
    assert time.perf_counter() - t0 < 2.0


def test_a_coarse_grid_without_a_feasible_run_is_one_line(tmp_path):
    """Both steps in range, but no run of the 16 meets the speed objective: one line that says
    what to change, and the fresh run leaves no directory to resume (a resume would repeat it)."""
    from agents.train import main

    rc, err = _call(main, ["--coarse-w-step", "2", "--coarse-e-step", "300", "--log-folder", str(tmp_path / "logs"),
                           "--grid-dir", str(tmp_path / "g"), "--no-progress"])
    _one_line(rc, err, "no run meets the speed objective", "among 16 runs",
              "start a new run with a finer grid (--coarse-w-step below 2 or --coarse-e-step below 300)")
    assert list((tmp_path / "logs" / "ppo").iterdir()) == []


def test_model_archives_are_bounded(tmp_path):
    """A model.zip that is a FIFO is refused at once; a member that unpacks to more than 100 MB is
    refused by its recorded size, before it is unpacked."""
    import zipfile

    from agents.ppo.checkpoint import model_weights

    fifo = tmp_path / "model.zip"
    os.mkfifo(fifo)
    bomb = tmp_path / "bomb.zip"
    with zipfile.ZipFile(bomb, "w", compression=zipfile.ZIP_DEFLATED) as z:
        for name in ("data", "policy.optimizer.pth", "pytorch_variables.pth"):
            z.writestr(name, b"")
        with z.open("policy.pth", "w", force_zip64=True) as f:
            block = bytes(1 << 20)
            for _ in range(101):
                f.write(block)
    assert bomb.stat().st_size < 1_000_000
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="not a regular file"):
        model_weights(fifo)
    with pytest.raises(ValueError, match="member 'policy.pth' unpacks to more than 100 MB"):
        model_weights(bomb)
    assert time.perf_counter() - t0 < 2.0
