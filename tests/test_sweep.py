"""The resumable sweep loop (slip_env.sweep.run_sweep) on a sweep that is not a grid: every shard
reduced once, an interrupted sweep resumed into the same files, a different sweep refused."""

from __future__ import annotations

import json
import re

import pyarrow as pa
import pytest

from slip_env.sweep import ShardStore, run_sweep

N_SHARDS, ROWS = 5, 4


def _table(i: int) -> pa.Table:
    x = list(range(i * ROWS, (i + 1) * ROWS))
    return pa.table({"x": x, "x2": [v * v for v in x]})


def _store(root) -> ShardStore:
    return ShardStore(root, N_SHARDS, lambda i: ROWS)


def _sweep(root, *, stop_after: int | None = None, manifest=None):
    """Run the toy sweep; the computation raises KeyboardInterrupt after ``stop_after`` shards."""
    seen: list[int] = []
    asked: list[list[int]] = []

    def compute(todo):
        asked.append(list(todo))
        for n, i in enumerate(todo):
            if stop_after is not None and n == stop_after:
                raise KeyboardInterrupt
            yield i, _table(i), 0.0, 0.0, None

    m = manifest or {"what": "squares", "n_shards": N_SHARDS}
    out = run_sweep(_store(root), m, {"what": m["what"]}, compute=compute, columns=["x2"],
                    reduce=lambda t: seen.extend(t.column("x2").to_pylist()),
                    log_fields=lambda t: {"first": t.column("x")[0].as_py()},
                    totals=lambda: {"sum_x2": sum(seen)}, session={"session": "s"}, progress=None)
    return out, seen, asked


def _files(root) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(root.iterdir())
            if p.name not in ("log.jsonl", "complete.json", ".lock")}


def test_every_shard_is_reduced_once_and_sealed(tmp_path):
    out, seen, asked = _sweep(tmp_path / "a")
    assert out.n_new == N_SHARDS and asked == [list(range(N_SHARDS))]
    assert sorted(seen) == [v * v for v in range(N_SHARDS * ROWS)]
    manifest = json.loads((tmp_path / "a" / "manifest.json").read_text())
    assert len(manifest["shard_sha256"]) == N_SHARDS and not (tmp_path / "a" / "checksums.jsonl").exists()
    complete = json.loads((tmp_path / "a" / "complete.json").read_text())
    assert complete["sum_x2"] == sum(seen) and complete["last_session"]["shards_computed"] == N_SHARDS
    log = [json.loads(line) for line in (tmp_path / "a" / "log.jsonl").read_text().splitlines()]
    assert [r["first"] for r in log] == [i * ROWS for i in range(N_SHARDS)]
    again, seen2, asked2 = _sweep(tmp_path / "a")  # finished: nothing computed, everything reduced
    assert again.n_new == 0 and asked2 == [] and sorted(seen2) == sorted(seen)


def test_an_interrupted_sweep_resumes_into_the_same_files(tmp_path):
    _sweep(tmp_path / "whole")
    with pytest.raises(KeyboardInterrupt):
        _sweep(tmp_path / "cut", stop_after=2)
    assert not (tmp_path / "cut" / "complete.json").exists()
    out, seen, asked = _sweep(tmp_path / "cut")
    assert asked == [[2, 3, 4]] and out.n_new == 3
    assert sorted(seen) == [v * v for v in range(N_SHARDS * ROWS)]  # the stored shards reduced too
    assert _files(tmp_path / "cut") == _files(tmp_path / "whole")


def test_a_store_of_another_sweep_is_refused_before_any_work(tmp_path):
    _sweep(tmp_path / "a")
    with pytest.raises(ValueError, match="holds a different sweep"):
        _sweep(tmp_path / "a", manifest={"what": "cubes", "n_shards": N_SHARDS})


def _sweep_with(root, compute, **kw):
    return run_sweep(_store(root), {"what": "squares", "n_shards": N_SHARDS, **kw.pop("extra", {})},
                     kw.pop("signature", {"what": "squares"}), compute=compute, columns=["x2"],
                     reduce=lambda t: None, progress=None)


@pytest.mark.parametrize("yields, words", [
    ([0, 0], "gave shard 0, which it had given already"),
    ([0, N_SHARDS + 3], f"gave shard {N_SHARDS + 3}, which it was not asked for"),
    ([-1], "gave shard -1, which it was not asked for"),
    ([0, 1], f"ended without {N_SHARDS - 2} of the shards it was asked for (first: 2)"),
])
def test_a_computation_that_gives_the_wrong_shards_leaves_a_resumable_store(yields, words, tmp_path):
    """A shard given twice, one not asked for (a negative index damaged the checksum log for good)
    or one missing is refused as it comes, before it is stored or reduced; the next run finishes
    the sweep into the files of an uninterrupted one."""
    def bad(todo):
        for i in yields:
            yield i, _table(i % N_SHARDS), 0.0, 0.0, None

    with pytest.raises(RuntimeError, match=re.escape(words)):
        _sweep_with(tmp_path / "cut", bad)
    names = sorted(p.name for p in (tmp_path / "cut").glob("shard-*"))
    assert all(n in {f"shard-{i:06d}.parquet" for i in range(N_SHARDS)} for n in names), names
    _sweep(tmp_path / "whole")
    out, _, asked = _sweep(tmp_path / "cut")
    assert _files(tmp_path / "cut") == _files(tmp_path / "whole")


def test_a_store_write_outside_its_shards_is_refused(tmp_path):
    store = _store(tmp_path / "s")
    with store:
        store.create({"what": "squares"})
        for i in (-1, N_SHARDS, 1.0, True):
            with pytest.raises(ValueError, match=rf"shard index must be an integer in \[0, {N_SHARDS - 1}\]"):
                store.write(i, _table(0))
    assert not list((tmp_path / "s").glob("shard*")) and not (tmp_path / "s" / "checksums.jsonl").exists()


@pytest.mark.parametrize("signature, extra, words", [
    ({"nokey": 1}, {}, "signature names 'nokey', which is not in its manifest"),
    ({"x": float("nan")}, {"x": float("nan")}, "signature entry 'x' does not come back from JSON as it is"),
    ({"what": "squares"}, {"p": object()}, "manifest cannot be written as JSON"),
])
def test_a_signature_no_resume_could_match_is_refused_before_any_work(signature, extra, words, tmp_path):
    """A store made with such a signature was refused by every later run ("a different sweep")."""
    def never(todo):
        raise AssertionError("the work started")

    with pytest.raises(ValueError, match=words):
        _sweep_with(tmp_path / "s", never, signature=signature, extra=extra)
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize("name", ["log.jsonl", "complete.json"])
@pytest.mark.parametrize("kind", ["fifo", "link", "dir"])
def test_a_history_file_that_is_no_file_is_refused_before_any_work(name, kind, tmp_path):
    """A FIFO at log.jsonl hung the run for ever (its open waits for a reader); a link wrote
    outside the store."""
    import os

    root = tmp_path / "s"
    root.mkdir()
    path = root / name
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "link":
        path.symlink_to(tmp_path / "elsewhere")
    else:
        path.mkdir()

    def never(todo):
        raise AssertionError("the work started")

    with pytest.raises(ValueError, match=f"cannot write the sweep's {name}"):
        _sweep_with(root, never)
    assert not (tmp_path / "elsewhere").exists()
