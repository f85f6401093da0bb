"""Crash-safe store of Parquet shards for long sweeps (one table per shard, pandas-readable).

A sweep of ``n_shards`` shards lives in one directory::

    <root>/manifest.json          what the sweep is (written once, atomically)
    <root>/shard-000000.parquet   one table per finished shard (final name = finished)
    <root>/.lock                  held (flock) by the process that writes the sweep
    <root>/complete.json          written after the last shard (totals; informational)

Durability contract (what makes resume safe):

* A shard is written with :func:`slip_env.files.atomic_write`: a hidden temporary name, flushed
  and ``fsync``-ed, renamed onto its final name with :func:`os.replace` (atomic on POSIX), the
  directory ``fsync``-ed. A file under a final name is therefore always a whole shard; a run
  killed mid-write leaves only a temporary file, which is never read and is removed on restart.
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
from typing import Any, Callable, Iterable, Sequence

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from slip_env.files import atomic_write, is_temp
from slip_env.model.participants import get_participant

from . import spec as _spec
from .spec import GridSpec, as_spec

SHARD_RE = re.compile(r"^shard-(\d{6})\.parquet$")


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
            if is_temp(p):  # left by a killed writer: never a finished shard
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
        return atomic_write(self.path(i), lambda tmp: pq.write_table(table, tmp, compression="zstd"))

    def read(self, indices: Iterable[int] | None = None, columns: Sequence[str] | None = None) -> pd.DataFrame:
        """The shards (all by default), concatenated in index order, as one DataFrame (only
        ``columns`` if given)."""
        idx = range(self.n_shards) if indices is None else sorted(indices)
        tables = [pq.read_table(self.path(i), columns=None if columns is None else list(columns)) for i in idx]
        if not tables:
            raise ValueError(f"no shards to read in {self.root}")
        return pa.concat_tables(tables, promote_options="permissive").to_pandas()


# --------------------------------------------------------------------------- a grid's store
def grid_store(spec: GridSpec, out_dir: str | Path) -> ShardStore:
    """The :class:`ShardStore` of a grid."""
    return ShardStore(spec.root(out_dir), spec.n_shards, spec.rows_of)


def grid_dir(out_dir: str | Path, spec_or_participant: Any, *spec_args: Any, **spec_kwargs: Any) -> Path:
    """Directory in which :func:`agents.grid.run_grid` stores that grid (a GridSpec, or the
    participant and ``GridSpec.build``'s settings)."""
    return as_spec(spec_or_participant, *spec_args, **spec_kwargs).root(out_dir)


def load_grid(out_dir: str | Path, spec_or_participant: Any, *spec_args: Any, columns: Sequence[str] | None = None,
              **spec_kwargs: Any) -> pd.DataFrame | None:
    """The stored grid as a DataFrame (only ``columns`` if given), or ``None`` unless every shard
    of it is finished."""
    spec = as_spec(spec_or_participant, *spec_args, **spec_kwargs)
    store = grid_store(spec, out_dir)
    if not store.manifest_path.exists() or len(store.finished()) != spec.n_shards:
        return None
    return store.read(columns=columns)


def read_complete(root: str | Path, columns: Sequence[str] | None = None) -> pd.DataFrame:
    """Every shard of the finished grid stored in ``root`` (as its manifest describes it)."""
    m = json.loads((Path(root) / "manifest.json").read_text())
    runs, shard_runs = int(m["n_runs"]), int(m["shard_runs"])
    return ShardStore(root, int(m["n_shards"]), lambda i: min(shard_runs, runs - i * shard_runs)).read(columns=columns)


def find_complete_grids(out_dir: str | Path, participant: Any) -> list[dict[str, Any]]:
    """Manifests of the complete grids stored for a participant, plus ``"path"`` and
    ``"current_code"`` (made by the simulator sources as they are now, see
    :func:`agents.grid.spec.code_fingerprint`); current ones first, then the largest first. Read
    one with :func:`read_complete` or, if current, :func:`load_grid` with its settings."""
    p = get_participant(participant)
    base = Path(out_dir) / p.name
    found = []
    if base.is_dir():
        for d in sorted(base.iterdir()):
            mpath = d / "manifest.json"
            if not mpath.is_file():
                continue
            m = json.loads(mpath.read_text())
            n = int(m.get("n_shards", -1))
            runs, shard_runs = int(m.get("n_runs", 0)), int(m.get("shard_runs", 1))
            store = ShardStore(d, n, lambda i: min(shard_runs, runs - i * shard_runs))
            if n > 0 and len(store.finished()) == n:
                found.append({**m, "path": str(d), "current_code": m.get("code") == _spec.code_fingerprint()})
    return sorted(found, key=lambda m: (not m["current_code"], -m["n_runs"]))


def stored_wall_s(root: str | Path) -> float:
    """Compute time of a stored grid: the wall time of the session that computed all of it
    (``complete.json``), else the sum of its shards' wall times (``log.jsonl``) divided by the
    workers."""
    root = Path(root)
    try:
        c = json.loads((root / "complete.json").read_text())
        last = c.get("last_session", {})
        if int(last.get("shards_computed", -1)) == int(c.get("n_shards", -2)):
            return float(last["wall_s"])
    except (OSError, ValueError, KeyError):
        pass
    total, workers = 0.0, 1
    try:
        for line in (root / "log.jsonl").read_text().splitlines():
            rec = json.loads(line)
            total += float(rec.get("wall_s", 0.0))
        workers = max(int(json.loads((root / "complete.json").read_text())["last_session"].get("workers", 1)), 1)
    except (OSError, ValueError, KeyError):
        pass
    return total / workers
