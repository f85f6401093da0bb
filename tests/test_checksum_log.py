"""The grid store's append-only checksum log: constant bytes per shard, crash-safe, folded into
the manifest when the sweep finishes (slip_env.sweep.checksum_log, ShardStore.write/seal)."""

from __future__ import annotations

import json
import warnings

import pyarrow as pa
import pytest

from slip_env.sweep.checksum_log import NAME, ChecksumLog, record_line
from slip_env.sweep.store import CHECKSUM_KEY, ShardStore, ShardWarning, shard_digest, encode_shard


def _store(root, n=6):
    s = ShardStore(root, n, lambda i: 2)
    s.acquire()
    if s.read_manifest() is None:
        s.create({"what": "test", "n_shards": n})
    return s


def _table(i):
    return pa.table({"run": [2 * i, 2 * i + 1], "x": [float(i), float(i) + 0.5]})


def test_a_shard_costs_one_log_line_and_the_manifest_is_not_rewritten(tmp_path):
    s = _store(tmp_path / "a")
    manifest = s.manifest_path.read_bytes()
    sizes = []
    for i in (4, 0, 2):
        s.write(i, _table(i))
        sizes.append(s.log.path.stat().st_size)
        assert s.manifest_path.read_bytes() == manifest  # untouched while the sweep runs
    per_shard = [sizes[0]] + [b - a for a, b in zip(sizes, sizes[1:])]
    assert per_shard == [len(record_line(s.name(i), "0" * 64)) for i in (4, 0, 2)]  # constant
    assert s.checksums() == {i: shard_digest(s.path(i).read_bytes()) for i in (0, 2, 4)}
    assert s.finished() == {0, 2, 4}
    s.release()


def test_seal_folds_the_log_into_the_manifest_whatever_the_order(tmp_path):
    files = []
    for root, order in ((tmp_path / "a", range(6)), (tmp_path / "b", (5, 1, 3, 0, 4, 2))):
        s = _store(root)
        for i in order:
            s.write(i, _table(i))
        s.seal()
        s.release()
        assert not (root / NAME).exists()
        m = json.loads(s.manifest_path.read_text())
        assert list(m[CHECKSUM_KEY]) == [f"shard-{i:06d}.parquet" for i in range(6)]
        files.append(s.manifest_path.read_bytes())
        assert ShardStore(root, 6, lambda i: 2).finished() == set(range(6))
    assert files[0] == files[1]


def test_a_torn_last_line_is_ignored_and_cut_off_by_the_next_writer(tmp_path):
    s = _store(tmp_path / "a")
    s.write(0, _table(0))
    s.release()
    whole = s.log.path.read_bytes()
    torn = record_line(s.name(1), shard_digest(encode_shard(_table(1))))[:-9]
    s.log.path.write_bytes(whole + torn)  # a writer killed in the middle of its append
    r = ShardStore(tmp_path / "a", 6, lambda i: 2)
    assert r.checksums() == {0: shard_digest(s.path(0).read_bytes())}
    r.acquire()
    assert r.log.path.read_bytes() == whole
    r.write(1, _table(1))
    assert r.finished() == {0, 1}
    r.release()


def test_a_listed_shard_that_was_never_renamed_is_reported_and_recomputed(tmp_path):
    s = _store(tmp_path / "a")
    s.write(0, _table(0))
    s.log.append(s.name(3), shard_digest(encode_shard(_table(3))))  # killed after the line, before the rename
    with pytest.warns(ShardWarning, match=r"shard-000003.parquet was not stored: the run stopped after its checksum "
                                          r"went into the checksum log \(checksums.jsonl\); it will be recomputed"):
        assert s.finished() == {0}
    s.write(3, _table(3))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert s.finished() == {0, 3}
    s.release()


@pytest.mark.parametrize("line", [b"not json\n", b'{"shard": "shard-000001.parquet"}\n',
                                  b'{"shard": "x.parquet", "sha256": "' + b"0" * 64 + b'"}\n',
                                  b'{"shard": "shard-000001.parquet", "sha256": "abc"}\n'])
def test_a_damaged_line_is_an_error_naming_the_file_and_the_line(tmp_path, line):
    s = _store(tmp_path / "a")
    s.write(0, _table(0))
    s.release()
    s.log.path.write_bytes(line + s.log.path.read_bytes())
    with pytest.raises(ValueError, match=r"checksums.jsonl' line 1 is not a shard record"):
        ShardStore(tmp_path / "a", 6, lambda i: 2).checksums()


def test_the_log_is_bounded_and_a_regular_file(tmp_path, monkeypatch):
    import slip_env.sweep.checksum_log as L

    (tmp_path / NAME).mkdir()
    with pytest.raises(ValueError, match="not a regular file"):
        ChecksumLog(tmp_path / NAME).read()
    p = tmp_path / "big.jsonl"
    p.write_bytes(b"x" * 100)
    monkeypatch.setattr(L, "MAX_BYTES", 99)
    with pytest.raises(ValueError, match="100 bytes"):
        ChecksumLog(p).read()
