"""Grid search (agents.grid): stored rows equal direct simulations, crash-safe resume, Ray
backend equals local (the best-match criterion and the command line: tests/test_grid_select_cli.py)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from agents import grid as G
from slip_env.sweep.store import CHECKSUM_KEY, ShardStore, ShardWarning, StoreLockedError, shard_digest
from slip_env import DEFAULT_OPTIONS, PARTICIPANTS, simulate
from slip_env.simulate import max_threads

# tiny grid: weights {0, 1, 2}, E_ref in {E_min, E_min + 20, E_min + 40} -> 81 runs
TINY = dict(w_step=1.0, e_step=20.0, e_span=40.0)


def _shard_stats(root: Path) -> dict[str, tuple[int, int]]:
    return {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in sorted(root.glob("shard-*.parquet"))}


def _log_shards(root: Path) -> list[list[int]]:
    """Shards computed per session, in log order."""
    sessions: dict[str, list[int]] = {}
    for line in (root / "log.jsonl").read_text().splitlines():
        d = json.loads(line)
        sessions.setdefault(d["session"], []).append(d["shard"])
    return list(sessions.values())


@pytest.fixture(scope="module")
def tiny_ref(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref")
    df = G.run_grid("P1", out, **TINY, workers=1, progress=False, shard_runs=10).load()
    return out, df


# --------------------------------------------------------------------------- axes
def test_paper_axes_and_size():
    w, e = G.grid_axes("P1")
    assert w.tolist() == [round(0.1 * i, 1) for i in range(21)]
    assert e[0] == PARTICIPANTS["P1"].e_min_j == 900.0 and e[-1] == 1200.0 and len(e) == 301
    assert np.all(np.diff(e) == 1.0)
    spec = G.GridSpec.build("P3")
    assert spec.n_runs == 2_787_561 == 21 * 21 * 21 * 301  # the issue text says 2,787,621: an arithmetic slip
    w2, e2 = G.grid_axes("P4", w_step=0.3, e_step=7.0, e_span=20.0)
    assert w2.tolist() == [0.0, 0.3, 0.6, 0.9, 1.2, 1.5, 1.8]
    assert e2.tolist() == [660.0, 667.0, 674.0]


@pytest.mark.parametrize("kw, name", [
    (dict(w_step=0.0), "w_step"), (dict(w_step=-0.1), "w_step"), (dict(w_step=2.5), "w_step"),
    (dict(e_step=0.0), "e_step"), (dict(e_step=float("nan")), "e_step"), (dict(e_span=-1.0), "e_span"),
])
def test_axes_reject_bad_steps(kw, name):
    with pytest.raises(ValueError, match=name):
        G.grid_axes("P1", **kw)


def test_run_grid_rejects_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="unknown participant"):
        G.run_grid("P9", tmp_path, **TINY)
    with pytest.raises(ValueError, match="workers"):
        G.run_grid("P1", tmp_path, **TINY, workers=0)
    with pytest.raises(ValueError, match="backend"):
        G.run_grid("P1", tmp_path, **TINY, backend="dask")
    with pytest.raises(ValueError, match="shard_runs"):
        G.run_grid("P1", tmp_path, **TINY, shard_runs=0)
    assert not any(tmp_path.iterdir())  # nothing written on bad input


def test_signature_separates_settings(tmp_path):
    base = G.grid_dir(tmp_path, "P1", **TINY)
    others = [
        G.grid_dir(tmp_path, "P1", w_step=1.0, e_step=10.0, e_span=40.0),
        G.grid_dir(tmp_path, "P1", **TINY, duration_s=30.0),
        G.grid_dir(tmp_path, "P1", **TINY, options=DEFAULT_OPTIONS.replace(ev_init="zero")),
        G.grid_dir(tmp_path, PARTICIPANTS["P1"].replace(k=30000.0), **TINY),
        G.grid_dir(tmp_path, "P1", **TINY, shard_runs=7),
    ]
    assert base.parent.name == "P1"
    assert len({base, *others}) == 6
    assert G.grid_dir(tmp_path, "p1", **TINY) == base


def test_simulator_edit_starts_a_new_grid(tiny_ref, monkeypatch):
    """A change of the simulator sources changes the signature: old results are never mixed in."""
    out, _ = tiny_ref
    before = G.grid_dir(out, "P1", **TINY, shard_runs=10)
    assert json.loads((before / "manifest.json").read_text())["code"] == G.code_fingerprint()
    monkeypatch.setattr(G.spec, "code_fingerprint", lambda: "0123456789abcdef")
    assert G.grid_dir(out, "P1", **TINY, shard_runs=10) != before
    assert G.load_grid(out, "P1", **TINY, shard_runs=10) is None
    found = G.find_complete_grids(out, "P1")
    assert [f["current_code"] for f in found] == [False] and found[0]["path"] == str(before)


# --------------------------------------------------------------------------- content
def test_tiny_grid_rows_equal_direct_simulations(tiny_ref, tmp_path):
    out, ref = tiny_ref
    # the same grid over 2 numba threads in this process gives the identical table, and so do 2 worker
    # processes: the same shard bytes
    df = G.run_grid("P1", tmp_path, **TINY, workers=2, progress=False, shard_runs=10).load()
    pd.testing.assert_frame_equal(df, ref)
    procs = tmp_path / "processes"
    pd.testing.assert_frame_equal(G.run_grid("P1", procs, **TINY, workers=2, backend="processes", progress=False,
                                             shard_runs=10).load(), ref)
    assert (_manifest(G.grid_dir(procs, "P1", **TINY, shard_runs=10))[CHECKSUM_KEY]
            == _manifest(G.grid_dir(tmp_path, "P1", **TINY, shard_runs=10))[CHECKSUM_KEY]
            == _manifest(G.grid_dir(out, "P1", **TINY, shard_runs=10))[CHECKSUM_KEY])
    assert list(df.columns) == list(G.GRID_COLUMNS)
    assert len(df) == 81 and df["run"].tolist() == list(range(81))
    assert set(df["status"].astype(str)) - {"ok"}, "the tiny grid should contain falls too"
    assert (df["status"].astype(str) == "ok").sum() > 0
    for r in df.itertuples():
        run = simulate("P1", weights=(r.w_k, r.w_theta, r.w_f), e_ref_j=r.e_ref_j, duration_s=60.0)
        s = run.summary
        assert r.status == s.status
        assert r.n_steps == s.n_steps == len(run.records)
        for col in ("stride_m", "stride_sd_m", "cadence_hz", "cadence_sd_hz", "speed_mps", "speed_sd_mps",
                    "amplitude_mm", "amplitude_sd_mm", "settling_time_s"):
            assert getattr(r, col) == pytest.approx(getattr(s, col), rel=1e-12, abs=1e-12), col
        assert r.settled == s.settled
    # grid order is C order over (w_k, w_theta, w_f, e_ref_j)
    w, e = G.grid_axes("P1", **TINY)
    row = df.iloc[((2 * 3 + 0) * 3 + 1) * 3 + 2]
    assert (row.w_k, row.w_theta, row.w_f, row.e_ref_j) == (w[2], w[0], w[1], e[2])
    # pandas reads one shard directly
    root = G.grid_dir(tmp_path, "P1", **TINY, shard_runs=10)
    one = pd.read_parquet(root / "shard-000003.parquet")
    assert one["run"].tolist() == list(range(30, 40))
    manifest = json.loads((root / "manifest.json").read_text())
    assert manifest["n_runs"] == 81 and manifest["n_shards"] == 9 and manifest["w_step"] == 1.0
    assert json.loads((root / "complete.json").read_text())["status_counts"] == G.status_counts(df)


def test_load_grid(tiny_ref, tmp_path):
    out, ref = tiny_ref
    pd.testing.assert_frame_equal(G.load_grid(out, "P1", **TINY, shard_runs=10), ref)
    assert G.load_grid(out, "P1", w_step=1.0, e_step=10.0, e_span=40.0, shard_runs=10) is None  # not run
    found = G.find_complete_grids(out, "P1")
    assert len(found) == 1 and found[0]["n_runs"] == 81
    assert G.find_complete_grids(tmp_path, "P1") == []


# --------------------------------------------------------------------------- crash safety
def test_interrupt_mid_write_then_resume(tiny_ref, tmp_path, monkeypatch):
    """An interrupt arriving while shard 4 is being written: shards 0-3 survive, the
    half-written one is never taken as finished, the restart computes exactly the rest."""
    _, ref = tiny_ref
    real_write = ShardStore.write
    calls = []

    def flaky_write(self, i, table):
        calls.append(i)
        if len(calls) == 5:  # leave a half-written temp file, as a kill during the write would
            (self.root / f".tmp-shard-{i:06d}.parquet.{os.getpid()}").write_bytes(b"PAR1 half a shard")
            raise KeyboardInterrupt
        return real_write(self, i, table)

    monkeypatch.setattr(ShardStore, "write", flaky_write)
    with pytest.raises(KeyboardInterrupt):
        G.run_grid("P1", tmp_path, **TINY, workers=1, progress=False, shard_runs=10)
    monkeypatch.setattr(ShardStore, "write", real_write)
    root = G.grid_dir(tmp_path, "P1", **TINY, shard_runs=10)
    before = _shard_stats(root)
    assert sorted(before) == [f"shard-{i:06d}.parquet" for i in range(4)]
    assert G.load_grid(tmp_path, "P1", **TINY, shard_runs=10) is None  # incomplete
    df = G.run_grid("P1", tmp_path, **TINY, workers=1, progress=False, shard_runs=10).load()
    pd.testing.assert_frame_equal(df, ref)
    after = _shard_stats(root)
    assert all(after[name] == st for name, st in before.items())  # not rewritten
    assert _log_shards(root) == [[0, 1, 2, 3], [4, 5, 6, 7, 8]]
    assert not list(root.glob(".tmp-*"))


def test_damaged_shard_is_recomputed(tiny_ref, tmp_path):
    _, ref = tiny_ref
    G.run_grid("P1", tmp_path, **TINY, workers=1, progress=False, shard_runs=10)
    root = G.grid_dir(tmp_path, "P1", **TINY, shard_runs=10)
    victim = root / "shard-000002.parquet"
    victim.write_bytes(victim.read_bytes()[:100])  # truncated under its final name
    with pytest.warns(UserWarning, match="shard-000002"):
        assert G.load_grid(tmp_path, "P1", **TINY, shard_runs=10) is None
    with pytest.warns(UserWarning, match="shard-000002"):
        df = G.run_grid("P1", tmp_path, **TINY, workers=1, progress=False, shard_runs=10).load()
    pd.testing.assert_frame_equal(df, ref)
    assert _log_shards(root)[-1] == [2]


def _tiny(out):
    """The tiny grid in ``out`` (computed or resumed there) and its directory."""
    df = G.run_grid("P1", out, **TINY, workers=1, progress=False, shard_runs=10).load()
    return df, G.grid_dir(out, "P1", **TINY, shard_runs=10)


def _manifest(root: Path) -> dict:
    return json.loads((root / "manifest.json").read_text())


def test_manifest_lists_each_shards_sha256(tiny_ref, tmp_path):
    """Each shard's checksum (SHA-256 of the file's bytes) is in the manifest; the shard bytes are
    what pyarrow writes for that table (the file format is unchanged)."""
    _, root = _tiny(tmp_path)
    sums = _manifest(root)[CHECKSUM_KEY]
    assert sorted(sums) == [f"shard-{i:06d}.parquet" for i in range(9)]
    for name, digest in sums.items():
        data = (root / name).read_bytes()
        assert digest == hashlib.sha256(data).hexdigest() == shard_digest(data)
    table = pq.read_table(root / "shard-000004.parquet")
    pq.write_table(table, tmp_path / "again.parquet", compression="zstd")
    assert (tmp_path / "again.parquet").read_bytes() == (root / "shard-000004.parquet").read_bytes()


def _flip_byte(path: Path, at: float = 0.5) -> None:
    b = bytearray(path.read_bytes())
    b[int(len(b) * at)] ^= 0xFF
    path.write_bytes(bytes(b))


def _flip_undecoded_byte(path: Path) -> None:
    """Flip the first data-page byte (before the footer) after which the file still decodes, with
    its schema and run indices, to other values, but is not what the writer makes of those values: the damage only re-encoding
    can see. (Which byte that is depends on the shard's content; a fixed offset may land in a
    plain-encoded float, whose flip re-encodes to the same bytes and is undetectable without a
    checksum, or in the footer, whose flips can crash the reader.)"""
    from slip_env.sweep.store import encode_shard

    data = path.read_bytes()
    original = pq.read_table(pa.BufferReader(data))
    footer_start = len(data) - 8 - int.from_bytes(data[-8:-4], "little")
    for at in range(4, footer_start):
        b = bytearray(data)
        b[at] ^= 0xFF
        try:
            table = pq.read_table(pa.BufferReader(bytes(b)))
            if (table.equals(original) or table.schema != original.schema
                    or not table.column("run").equals(original.column("run")) or encode_shard(table) == bytes(b)):
                continue
        except Exception:  # noqa: BLE001 (the decoder noticed: not this case)
            continue
        path.write_bytes(bytes(b))
        return
    raise AssertionError(f"no such byte in {path}")


def _alter_values(path: Path) -> None:
    """Replace a shard by valid Parquet with one value changed (a plausible stride)."""
    df = pd.read_parquet(path)
    df.loc[3, "stride_m"] = 0.797
    df.to_parquet(path, index=False)
    assert len(pd.read_parquet(path)) == len(df)  # still a readable table


@pytest.mark.parametrize("damage", ["byte_flip", "altered_values", "deleted"])
def test_damaged_altered_or_missing_shard_is_reported_and_recomputed(tiny_ref, tmp_path, damage):
    """Issue case 6: a byte-flipped shard (which made resume fail with a decompression
    traceback), a shard replaced by valid Parquet with altered values (which was trusted and
    changed the best match) and a deleted one: each is reported in one warning, makes the
    finished grid incomplete, and resume recomputes exactly that shard."""
    _, ref = tiny_ref
    _, root = _tiny(tmp_path)
    victim = root / "shard-000005.parquet"
    {"byte_flip": _flip_byte, "altered_values": _alter_values, "deleted": Path.unlink}[damage](victim)
    needle = "is missing" if damage == "deleted" else "does not match its checksum"
    with pytest.warns(ShardWarning, match=f"shard-000005.parquet {needle}") as rec:
        assert G.load_grid(tmp_path, "P1", **TINY, shard_runs=10) is None
    assert len(rec) == 1 and "\n" not in str(rec[0].message)
    with pytest.warns(ShardWarning, match="shard-000005"):
        assert G.find_complete_grids(tmp_path, "P1") == []  # no longer complete
    if damage != "deleted":
        with pytest.raises(ValueError, match="shard-000005.parquet does not match its checksum"):
            G.read_complete(root)
    with pytest.warns(ShardWarning, match=f"shard-000005.parquet {needle}"):
        df, _ = _tiny(tmp_path)
    pd.testing.assert_frame_equal(df, ref)
    assert _log_shards(root)[-1] == [5]
    pd.testing.assert_frame_equal(G.load_grid(tmp_path, "P1", **TINY, shard_runs=10), ref)  # no warning now
    assert len(G.find_complete_grids(tmp_path, "P1")) == 1


def test_altered_shard_changes_no_best_match(tiny_ref, tmp_path):
    """An altered shard that would win the best match is not trusted."""
    _, ref = tiny_ref
    df, root = _tiny(tmp_path)
    best = G.best_match(df, "P1", require_settled=False, speed_tol_mps=1.0)
    # forge a perfect run in a shard that is not the best's
    i = next(i for i in range(9) if not (i * 10 <= best.run < i * 10 + 10))
    forged = pd.read_parquet(root / f"shard-{i:06d}.parquet").copy()
    p = PARTICIPANTS["P1"]
    forged.loc[0, ["status", "stride_m", "cadence_hz", "speed_mps", "settled"]] = \
        ["ok", p.experiment.stride_m, p.experiment.cadence_hz, p.v_ref_mps, True]
    forged.to_parquet(root / f"shard-{i:06d}.parquet", index=False)
    trusted = pd.concat([df[df["run"] // 10 != i], forged]).sort_values("run", ignore_index=True)
    assert G.best_match(trusted, "P1", require_settled=False, speed_tol_mps=1.0).run == i * 10  # had it been trusted
    with pytest.warns(ShardWarning, match=f"shard-{i:06d}"):
        again, _ = _tiny(tmp_path)
    assert G.best_match(again, "P1", require_settled=False, speed_tol_mps=1.0).run == best.run
    pd.testing.assert_frame_equal(again, ref)


def test_shard_without_checksum_is_recomputed(tiny_ref, tmp_path):
    """A shard file the manifest does not list (e.g. a run killed between the two renames of
    one write) is not trusted."""
    _, ref = tiny_ref
    _, root = _tiny(tmp_path)
    m = _manifest(root)
    del m[CHECKSUM_KEY]["shard-000007.parquet"]
    (root / "manifest.json").write_text(json.dumps(m, indent=2) + "\n")
    with pytest.warns(ShardWarning, match="shard-000007.parquet has no checksum"):
        df, _ = _tiny(tmp_path)
    pd.testing.assert_frame_equal(df, ref)
    assert _log_shards(root)[-1] == [7]


def test_interrupted_recompute_leaves_the_grid_incomplete(tiny_ref, tmp_path, monkeypatch):
    """complete.json goes before a damaged shard is recomputed, so a run stopped meanwhile
    does not leave a directory that claims to be finished; the next run completes it."""
    _, ref = tiny_ref
    _, root = _tiny(tmp_path)
    assert (root / "complete.json").exists()
    _flip_byte(root / "shard-000001.parquet")

    def stop(self, i, table):
        raise KeyboardInterrupt

    monkeypatch.setattr(ShardStore, "write", stop)
    with pytest.warns(ShardWarning), pytest.raises(KeyboardInterrupt):
        _tiny(tmp_path)
    monkeypatch.undo()
    assert not (root / "complete.json").exists()
    with pytest.warns(ShardWarning):
        assert G.load_grid(tmp_path, "P1", **TINY, shard_runs=10) is None
    with pytest.warns(ShardWarning):
        df, _ = _tiny(tmp_path)
    pd.testing.assert_frame_equal(df, ref)
    assert json.loads((root / "complete.json").read_text())["last_session"]["shards_computed"] == 1


def _make_legacy(root: Path) -> dict:
    """Turn a store into what the code before checksums wrote: the manifest without them."""
    m = _manifest(root)
    sums = m.pop(CHECKSUM_KEY)
    (root / "manifest.json").write_text(json.dumps(m, indent=2) + "\n")
    return sums


def test_legacy_manifest_is_verified_and_upgraded(tiny_ref, tmp_path):
    """A grid stored before checksums were kept stays loadable: its shards are verified by
    reading them (pages, rows, columns, run indices), their SHA-256 is recorded and the
    manifest written back; nothing is recomputed."""
    _, ref = tiny_ref
    _, root = _tiny(tmp_path)
    sums = _make_legacy(root)
    stats = _shard_stats(root)
    with pytest.warns(ShardWarning, match="had no shard checksums .* 9 shards verified by reading them"):
        pd.testing.assert_frame_equal(G.load_grid(tmp_path, "P1", **TINY, shard_runs=10), ref)
    m = _manifest(root)
    assert m[CHECKSUM_KEY] == sums and {k: v for k, v in m.items() if k != CHECKSUM_KEY} == \
        json.loads(json.dumps(G.GridSpec.build("P1", **TINY, shard_runs=10).manifest()))
    assert _shard_stats(root) == stats
    df, _ = _tiny(tmp_path)  # resume: nothing to do
    pd.testing.assert_frame_equal(df, ref)
    assert len(_log_shards(root)) == 1


@pytest.mark.parametrize("damage, needle", [
    ("byte_flip", "is not what this Parquet writer makes of its own rows"),
    ("truncated", "is unreadable"),
    ("wrong_runs", "does not hold runs 20..29 in order"),
    ("wrong_rows", "has 5 rows, expected 10"),
])
def test_legacy_store_with_a_bad_shard(tiny_ref, tmp_path, damage, needle):
    """Upgrading a manifest without checksums: a shard that fails the checks its own bytes
    allow is reported, left unlisted and recomputed by the resume (no traceback). (A shard
    rewritten with altered values by this same Parquet writer passes them: without a checksum
    nothing can tell it from a genuine one; docs/GRID.md says so.)"""
    _, ref = tiny_ref
    _, root = _tiny(tmp_path)
    _make_legacy(root)
    victim = root / "shard-000002.parquet"
    if damage == "byte_flip":  # where the decoder does not notice it (pages decode; values change)
        _flip_undecoded_byte(victim)
    elif damage == "truncated":
        victim.write_bytes(victim.read_bytes()[:-100])
    else:
        df = pq.read_table(victim).to_pandas()
        df = df.assign(run=df["run"] + 10) if damage == "wrong_runs" else df.iloc[:5]
        pq.write_table(pa.Table.from_pandas(df, preserve_index=False), victim, compression="zstd")
    with pytest.warns(ShardWarning, match=f"shard-000002.parquet {needle}"):
        df, _ = _tiny(tmp_path)
    pd.testing.assert_frame_equal(df, ref)
    assert _log_shards(root)[-1] == [2]
    assert sorted(_manifest(root)[CHECKSUM_KEY]) == [f"shard-{i:06d}.parquet" for i in range(9)]


def test_cli_reports_a_damaged_shard_in_one_line(tiny_ref, tmp_path, repo):
    args = ("--participant", "P1", "--w-step", "1", "--e-step", "20", "--e-span", "40", "--workers", "1",
            "--shard-runs", "10", "--out", str(tmp_path), "--no-progress")
    assert subprocess.run(_cli(*args), cwd=repo, capture_output=True, timeout=300).returncode == 0
    root = G.grid_dir(tmp_path, "P1", **TINY, shard_runs=10)
    _flip_byte(root / "shard-000003.parquet")
    res = subprocess.run(_cli(*args), cwd=repo, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert res.stderr.splitlines() == [f"python -m agents.grid: warning: shard {root / 'shard-000003.parquet'} does "
                                       "not match its checksum in the manifest (damaged or altered); it will be "
                                       "recomputed"]
    assert _log_shards(root)[-1] == [3] and "81 runs" in res.stdout


def test_writer_lock(tmp_path):
    store = ShardStore(tmp_path / "s", 1, lambda i: 1)
    store.acquire()
    try:
        with pytest.raises(StoreLockedError, match="another process"):
            ShardStore(tmp_path / "s", 1, lambda i: 1).acquire()
    finally:
        store.release()
    ShardStore(tmp_path / "s", 1, lambda i: 1).acquire()  # free again


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "agents.grid", *args]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGKILL])
def test_signal_then_resume_loses_and_repeats_nothing(tmp_path, sig, repo):
    """A real process killed mid-grid (SIGTERM, Ctrl-C to the process group, or kill -9),
    then restarted with the same command: nothing finished is lost or recomputed."""
    # ~6,500 runs of 60 s (seconds of work even on an idle machine), so the signal, sent once 3 shards
    # exist, always lands mid-grid (a smaller grid could finish before the signal on a fast machine)
    args = ["--participant", "P2", "--w-step", "0.25", "--e-step", "5", "--e-span", "40", "--duration", "60",
            "--shard-runs", "20", "--workers", str(min(2, max_threads())), "--out", str(tmp_path), "--no-progress"]
    spec = G.GridSpec.build("P2", 0.25, 5.0, 40.0, 60.0, shard_runs=20)
    root = spec.root(tmp_path)
    # preexec: SIGINT at its default, as in a terminal (a job started in the background by a
    # non-interactive shell inherits SIGINT *ignored*, and Python keeps that)
    proc = subprocess.Popen(_cli(*args), cwd=repo, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=_default_sigint)
    deadline = time.monotonic() + 120
    while len(list(root.glob("shard-*.parquet"))) < 3:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no shard appeared"
        time.sleep(0.005)
    if sig == signal.SIGINT:
        os.killpg(proc.pid, sig)  # what Ctrl-C in a terminal does
    else:
        proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    if sig == signal.SIGKILL:
        assert proc.returncode == -signal.SIGKILL
        time.sleep(0.5)  # orphaned workers see the closed pipe and exit
    else:
        assert proc.returncode == 130, err
        # the driver's one-line report; workers hit by the same Ctrl-C while they start up may print
        # their KeyboardInterrupt on the shared stderr, interleaved with it
        assert "interrupted: " in err and " shards are stored in " in err, err
    before = _shard_stats(root)
    assert 3 <= len(before) < spec.n_shards, "the grid should have been stopped mid-way"
    res = subprocess.run(_cli(*args), cwd=repo, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    after = _shard_stats(root)
    assert len(after) == spec.n_shards
    assert all(after[name] == st for name, st in before.items())
    sessions = _log_shards(root)
    first_done = {int(n[6:12]) for n in before}
    assert set(sessions[-1]) == set(range(spec.n_shards)) - first_done  # exactly the missing ones
    # the checksum log folded into the manifest: the finished store's files, as an uninterrupted run's
    assert not (root / "checksums.jsonl").exists()
    assert list(_manifest(root)[CHECKSUM_KEY]) == [f"shard-{i:06d}.parquet" for i in range(spec.n_shards)]
    assert len(sessions[-1]) == len(set(sessions[-1]))
    df = G.load_grid(tmp_path, "P2", 0.25, 5.0, 40.0, 60.0, shard_runs=20)
    assert df is not None and df["run"].tolist() == list(range(spec.n_runs))
    probe = df.iloc[[0, 137, spec.n_runs - 1]]
    for r in probe.itertuples():
        s = simulate("P2", weights=(r.w_k, r.w_theta, r.w_f), e_ref_j=r.e_ref_j, duration_s=60.0).summary
        assert (r.status, r.n_steps) == (s.status, s.n_steps) and r.stride_m == pytest.approx(s.stride_m, rel=1e-12)


# --------------------------------------------------------------------------- Ray
def test_ray_backend_equals_local(tiny_ref, tmp_path, monkeypatch):
    pytest.importorskip("ray")
    from ray._private import ray_constants

    from agents.grid.run import RAY_LOOPBACK_ENV

    monkeypatch.delenv(RAY_LOOPBACK_ENV, raising=False)
    _, ref = tiny_ref
    df = G.run_grid("P1", tmp_path, **TINY, workers=2, backend="ray", progress=False, shard_runs=10).load()
    pd.testing.assert_frame_equal(df, ref)
    import ray

    assert not ray.is_initialized()  # the local Ray it started is shut down again
    # its loopback-only setting ends with it: a cluster driven later from this process, or a
    # `ray start --address` launched from it, would otherwise refuse to leave 127.0.0.1
    assert RAY_LOOPBACK_ENV not in os.environ and ray_constants.ENABLE_RAY_CLUSTER


def _closed_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])  # nothing listens there once the socket is closed


@pytest.mark.parametrize("address, needle", [
    ("nohost", "address must be host:port"),
    ("10.0.0.1:0", "address must be host:port"),
    ("ray://10.0.0.1:port", "address must be host:port"),
    ("closed", "no Ray cluster answers there"),
])
def test_ray_address_checked_before_work(address, needle, capsys, tmp_path):
    """--backend ray --address: a malformed address, or one where nothing listens, is one line
    and exit status 2 within seconds, before any work (ray.init would wait minutes)."""
    pytest.importorskip("ray")
    if address == "closed":
        address = f"127.0.0.1:{_closed_port()}"
    t0 = time.perf_counter()
    with pytest.raises(SystemExit) as exc:
        G.main(["--participant", "P1", "--backend", "ray", "--address", address, "--out", str(tmp_path)])
    assert time.perf_counter() - t0 < 10.0
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err and err.startswith("python -m agents.grid: error: address")
    assert not any(tmp_path.iterdir())
    with pytest.raises(ValueError, match=needle):
        G.run_grid("P1", tmp_path, **TINY, backend="ray", address=address, progress=False)
    assert not any(tmp_path.iterdir())


def test_shard_refuses_other_simulator_code():
    """A worker whose simulator sources differ from the driver's (a cluster node with another
    version installed) refuses the shard instead of storing results of other code."""
    from agents.grid.run import CodeMismatchError, ShardTask, run_shard

    spec = G.GridSpec.build("P1", **TINY, shard_runs=10)
    task = ShardTask.of(spec, 0)
    assert task.code == G.code_fingerprint()
    assert run_shard(task)[1].num_rows == 10
    other = dataclasses.replace(task, code="0" * 16)
    with pytest.raises(CodeMismatchError, match=r"differs from the driver's \(0{16}\); install the same sliprun"):
        run_shard(other)


def test_cluster_recipe_is_a_valid_ray_cluster_config(repo):
    """docs/ray-cluster.yaml passes Ray's own cluster-launcher checks (what ``ray up`` runs
    first): the on-premise defaults filled in, then Ray's JSON schema (a misspelt key fails)."""
    pytest.importorskip("ray")
    import yaml
    from ray.autoscaler._private.util import prepare_config, validate_config

    cfg = yaml.safe_load((repo / "docs" / "ray-cluster.yaml").read_text())
    prepared = prepare_config(cfg)
    validate_config(prepared)
    node_type = prepared["available_node_types"][prepared["head_node_type"]]
    assert node_type["min_workers"] == node_type["max_workers"] == len(cfg["provider"]["worker_ips"])
    head_port = next(a.split("=")[1] for c in cfg["head_start_ray_commands"] for a in c.split() if a.startswith("--port="))
    assert any(f"--address=$RAY_HEAD_IP:{head_port}" in c for c in cfg["worker_start_ray_commands"])
