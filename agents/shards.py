"""Crash-safe store of Parquet shards for long sweeps (one table per shard, pandas-readable).

A sweep of ``n_shards`` shards lives in one directory::

    <root>/manifest.json          what the sweep is (written once, atomically)
    <root>/shard-000000.parquet   one table per finished shard (final name = finished)
    <root>/.lock                  held (flock) by the process that writes the sweep
    <root>/complete.json          written after the last shard (totals; informational)

Durability contract (what makes resume safe):

* A shard is written to a hidden temporary name, flushed and ``fsync``-ed, then renamed
  onto its final name with :func:`os.replace` (atomic on POSIX) and the directory is
  ``fsync``-ed. A file under a final name is therefore always a whole shard; a run killed
  mid-write leaves only a temporary file, which is never read and is removed on restart.
* :meth:`ShardStore.finished` also checks each final file's Parquet footer (row count), so
  a damaged file (e.g. disk trouble) is reported and recomputed instead of being trusted.
* Only one process writes a store at a time (an ``flock`` on ``.lock``, released by the
  kernel when the holder dies, even on ``kill -9``).
"""

from __future__ import annotations

import fcntl
import json
import os
import re
import warnings
from pathlib import Path
from typing import Any, Callable, Iterable

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

SHARD_RE = re.compile(r"^shard-(\d{6})\.parquet$")
TMP_PREFIX = ".tmp-"


def fsync_dir(path: Path) -> None:
    """fsync a directory so that a rename inside it survives a crash."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temp name in the same directory, fsync, replace)."""
    path = Path(path)
    tmp = path.with_name(f"{TMP_PREFIX}{path.name}.{os.getpid()}")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    fsync_dir(path.parent)


def atomic_write_json(path: Path, obj: Any) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=True) + "\n").encode())


class StoreLockedError(RuntimeError):
    """Another live process is writing the same store."""


class ShardStore:
    """Directory of numbered Parquet shards with atomic writes.

    Args:
        root: the store's directory (created if missing).
        n_shards: number of shards of the complete sweep.
        rows_of: ``rows_of(i)`` = number of rows shard ``i`` must hold.
    """

    def __init__(self, root: str | Path, n_shards: int, rows_of: Callable[[int], int]):
        self.root = Path(root)
        self.n_shards = int(n_shards)
        self.rows_of = rows_of
        self._lock_fh: Any = None

    # ------------------------------------------------------------------ names
    def path(self, i: int) -> Path:
        return self.root / f"shard-{i:06d}.parquet"

    @property
    def manifest_path(self) -> Path:
        return self.root / "manifest.json"

    @property
    def complete_path(self) -> Path:
        return self.root / "complete.json"

    # ------------------------------------------------------------------ locking
    def acquire(self) -> None:
        """Create the directory, take the writer lock and remove stale temporary files.

        Raises :class:`StoreLockedError` if another process holds the lock.
        """
        self.root.mkdir(parents=True, exist_ok=True)
        fh = open(self.root / ".lock", "a+")
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            holder = fh.read().strip() or "?"
            fh.close()
            raise StoreLockedError(f"{self.root} is being written by another process (pid {holder})") from None
        fh.seek(0)
        fh.truncate()
        fh.write(str(os.getpid()))
        fh.flush()
        self._lock_fh = fh
        for p in self.root.iterdir():
            if p.name.startswith(TMP_PREFIX):  # left by a killed writer: never a finished shard
                p.unlink(missing_ok=True)

    def release(self) -> None:
        if self._lock_fh is not None:
            fcntl.flock(self._lock_fh.fileno(), fcntl.LOCK_UN)
            self._lock_fh.close()
            self._lock_fh = None

    def __enter__(self) -> "ShardStore":
        self.acquire()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.release()

    # ------------------------------------------------------------------ shards
    def finished(self, verify: bool = True) -> set[int]:
        """Indices of the shards stored under their final name (and, with ``verify``, whose
        Parquet footer reads and holds the expected number of rows)."""
        done: set[int] = set()
        if not self.root.is_dir():
            return done
        for p in self.root.iterdir():
            m = SHARD_RE.match(p.name)
            if not m:
                continue
            i = int(m.group(1))
            if i >= self.n_shards:
                continue
            if verify:
                try:
                    rows = pq.read_metadata(p).num_rows
                except Exception as e:  # unreadable footer: recompute it
                    warnings.warn(f"shard {p} is unreadable ({e}); it will be recomputed", stacklevel=2)
                    continue
                if rows != self.rows_of(i):
                    warnings.warn(f"shard {p} has {rows} rows, expected {self.rows_of(i)}; it will be recomputed",
                                  stacklevel=2)
                    continue
            done.add(i)
        return done

    def write(self, i: int, table: pa.Table | pd.DataFrame) -> Path:
        """Store shard ``i`` atomically (temp name, fsync, ``os.replace``, fsync dir)."""
        if isinstance(table, pd.DataFrame):
            table = pa.Table.from_pandas(table, preserve_index=False)
        if table.num_rows != self.rows_of(i):
            raise ValueError(f"shard {i} has {table.num_rows} rows, expected {self.rows_of(i)}")
        final = self.path(i)
        tmp = final.with_name(f"{TMP_PREFIX}{final.name}.{os.getpid()}")
        with open(tmp, "wb") as fh:
            pq.write_table(table, fh, compression="zstd")
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, final)
        fsync_dir(self.root)
        return final

    def read(self, indices: Iterable[int] | None = None) -> pd.DataFrame:
        """The shards (all by default), concatenated in index order, as one DataFrame."""
        idx = range(self.n_shards) if indices is None else sorted(indices)
        tables = [pq.read_table(self.path(i)) for i in idx]
        if not tables:
            raise ValueError(f"no shards to read in {self.root}")
        return pa.concat_tables(tables, promote_options="permissive").to_pandas()
