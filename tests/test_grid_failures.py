"""A grid never stores a row that simulate() would not give: the issue's TOML (whose runs used to
raise inside the compiled batch), and an exception in a shard, whether raised or lost inside a
numba thread."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from agents import grid as G
from slip_env import simulate
from slip_env.model import kernel as K

ISSUE_TOML = """base = "P1"
f_in0_n = 1e5
c_ns_per_m = 1e5
k_theta_base = 10
vx0_mps = 2.235
theta0_deg = 4.648
y0_m = 1.194
"""
ISSUE_GRID = dict(w_step=0.1, e_span=0.0)
"""The issue's command: ``--w-step 0.1 --e-span 0`` (21^3 runs at E_min = 900 J)."""
TINY = dict(w_step=1.0, e_step=20.0, e_span=40.0, shard_runs=10)


def _same_as_simulate(df: pd.DataFrame, participant, rows) -> None:
    for r in df.iloc[rows].itertuples():
        s = simulate(participant, weights=(r.w_k, r.w_theta, r.w_f), e_ref_j=r.e_ref_j, duration_s=60.0).summary
        assert (r.status, r.n_steps) == (s.status, s.n_steps), r.run
        assert (r.stride_m, r.cadence_hz, r.speed_mps, r.settled) == (s.stride_m, s.cadence_hz, s.speed_mps, s.settled)


def test_issue_toml_grid_stores_what_simulate_gives(tmp_path, capsys):
    toml = tmp_path / "that.toml"
    toml.write_text(ISSUE_TOML)
    argv = ["--participant", str(toml), "--w-step", "0.1", "--e-span", "0", "--workers", "1", "--out",
            str(tmp_path / "grids"), "--no-progress"]
    assert G.main(argv) == 0
    df = G.load_grid(tmp_path / "grids", str(toml), **ISSUE_GRID)
    assert df is not None and len(df) == 21**3
    status = df["status"].astype(str)
    assert (df["n_steps"] > 0).all()  # the issue: 3,697 (then 8,445) "ok" rows with n_steps 0
    assert not ((status == "ok") & (df["n_steps"] == 0)).any()
    zero = np.flatnonzero(status == "zero_time_step")
    assert zero.size > 0  # the runs that used to raise ZeroDivisionError
    _same_as_simulate(df, str(toml), sorted(set(range(0, len(df), 97)) | set(zero[:: max(1, zero.size // 20)])))
    # a rerun finds the grid complete, computes nothing and succeeds (it used to add a bad shard)
    root = G.grid_dir(tmp_path / "grids", str(toml), **ISSUE_GRID)
    log_lines = (root / "log.jsonl").read_text().count("\n")
    capsys.readouterr()
    assert G.main(argv) == 0
    assert (root / "log.jsonl").read_text().count("\n") == log_lines


def test_exception_in_a_shard_stores_no_row(tmp_path, monkeypatch):
    """A shard whose simulation raises (e.g. numba's SystemError) stores nothing; the grid run
    raises and a later run computes the shard in full."""
    import agents.grid.run as grid_run

    calls = []

    def broken(*args, **kwargs):
        calls.append(1)
        raise SystemError("<numba function> returned a result with an exception set")

    monkeypatch.setattr(grid_run, "simulate_batch", broken)
    with pytest.raises(SystemError):
        G.run_grid("P1", tmp_path, **TINY, workers=1, progress=False)
    assert calls and not list(G.grid_dir(tmp_path, "P1", **TINY).glob("shard-*"))
    monkeypatch.undo()
    df = G.run_grid("P1", tmp_path, **TINY, workers=1, progress=False).load()
    _same_as_simulate(df, "P1", range(len(df)))


def test_rows_lost_inside_the_compiled_batch_raise(tmp_path, monkeypatch):
    """An exception inside a numba thread is lost (the thread's rows are simply not computed) and
    the batch returns normally: such rows used to come back as ('ok', 0 steps). simulate_batch
    now finds them unfinished and raises, so the grid stores no shard."""
    real = K.run_batch

    def loses_rows(params, states, max_steps, summaries, records, store, stop):
        h = params.shape[0] // 2  # rows from h on are "lost", as after an exception in a thread
        nsteps = np.zeros(params.shape[0], dtype=np.int64)
        nsteps[:h] = real(params[:h], states[:h], max_steps, summaries[:h], records, store, stop)
        return nsteps

    monkeypatch.setattr(K, "run_batch", loses_rows)
    with pytest.raises(RuntimeError, match=r"did not finish 5 of 10 rows \(first: row 5\)"):
        G.run_grid("P1", tmp_path, **TINY, workers=1, progress=False)
    assert not list(G.grid_dir(tmp_path, "P1", **TINY).glob("shard-*"))
