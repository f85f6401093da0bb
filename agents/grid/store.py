"""Crash-safe, checksummed store of Parquet shards for long sweeps (one table per shard,
pandas-readable).

A sweep of ``n_shards`` shards lives in one directory::

    <root>/manifest.json          what the sweep is, and the SHA-256 of every finished shard
    <root>/checksums.jsonl        while it runs: one line per shard finished since (append-only)
    <root>/shard-000000.parquet   one table per finished shard
    <root>/.lock                  held (flock) by the process that writes the sweep
    <root>/complete.json          written after the last shard (totals; informational)

Durability and integrity contract (what makes resume safe):

* A shard is written to a hidden temporary name and ``fsync``-ed; its checksum (SHA-256 of the
  file's bytes) is appended to ``checksums.jsonl`` and ``fsync``-ed (:mod:`agents.grid.checksum_log`:
  constant bytes per shard, a torn last line ignored); then the shard is renamed onto its final
  name with :func:`os.replace` (atomic on POSIX) and the directory ``fsync``-ed. A run killed
  mid-write leaves only temporary files, which are never read and are removed on restart, or a
  listed shard that is missing, which is reported and recomputed; never a shard without its
  checksum. When the sweep finishes (:meth:`ShardStore.seal`)
  the log is folded into the manifest's ``"shard_sha256"`` table (file name -> SHA-256, sorted) and
  removed, so a finished store is one manifest as before.
* A shard is *finished* iff its file's SHA-256 equals its checksum (the log's last line for it,
  else the manifest's entry). Anything else
  (unreadable, truncated, byte-flipped, replaced by another valid table, listed but missing,
  present but not listed) is reported in one line (:class:`ShardWarning`) and is not finished:
  a resumed run recomputes it, and :meth:`ShardStore.read` (so ``load_grid`` and
  ``read_complete``) never returns rows that do not match their checksum.
* A manifest written before checksums were kept (no ``"shard_sha256"``) is upgraded on its first
  verification: each shard is checked as far as its own bytes allow (every page decoded, row
  count, the table check given to the store: for a grid, its column names and run indices; and,
  if the file was written by this same pyarrow version, whose writer is deterministic, that
  re-encoding its rows gives its bytes back exactly), its SHA-256 is recorded and the manifest is
  written back atomically (if the store can be locked; otherwise the checksums are kept for this
  store object only). A shard rewritten with altered values by a Parquet writer before that
  upgrade, or a byte flip in a shard written by another pyarrow version that still decodes,
  cannot be told from a genuine one; every change after the upgrade can.
* Only one process writes a store at a time (an ``flock`` on ``.lock``, released by the
  kernel when the holder dies, even on ``kill -9``).
"""

from __future__ import annotations

import fcntl
import functools
import hashlib
import json
import os
import re
import warnings
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Mapping, Sequence

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from slip_env.checks import one_line
from slip_env.files import atomic_write_json, fsync_dir, is_temp, read_input_json, write_together
from slip_env.model.options import STATUS_NAMES
from slip_env.model.participants import get_participant

from . import spec as _spec
from .checksum_log import NAME as CHECKSUM_LOG_NAME, ChecksumLog
from .spec import GRID_COLUMNS, GridSpec, as_spec, participant_dir


def _read_bytes(path: Path) -> bytes:
    """A store file's bytes, bounded (:func:`slip_env.files.read_input_file`: a regular file of at most
    100 MB, never blocking on a FIFO); OSError (as the callers handle) otherwise."""
    from slip_env.files import read_input_file

    try:
        return read_input_file(path, "store file")
    except ValueError as e:
        raise OSError(str(e)) from None


SHARD_RE = re.compile(r"^shard-(\d{6})\.parquet$")
CHECKSUM_KEY = "shard_sha256"
"""Manifest entry: ``{shard file name: SHA-256 (hex) of the file's bytes}``."""

MANIFEST_MAX_BYTES = 100 * 1024 * 1024
"""Largest manifest.json read (100 MB: about a million shards' checksums)."""

_SHA256_RE = re.compile(r"^[0-9a-f]{64}$")


def _is_int(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


def manifest_problem(m: Any) -> str | None:
    """What is wrong with a grid manifest's structure (one phrase), or None. The checksum table,
    when present, is an object ``{shard file name: 64 hex digits}`` (null, a list or a string is
    refused: it never switches verification off); ``n_runs``, ``shard_runs`` and ``n_shards`` are
    positive integers with ``n_shards = ceil(n_runs / shard_runs)`` and ``n_runs`` the product of
    ``shape`` (so an edited count cannot make a partial grid read as complete). A manifest
    without a checksum table (written before they were kept) is upgraded by reading its shards."""
    if not isinstance(m, dict):
        return "is not a JSON object"
    if CHECKSUM_KEY in m:
        table = m[CHECKSUM_KEY]
        if not isinstance(table, dict):
            return f"{CHECKSUM_KEY} must be an object {{shard file name: SHA-256}}, got {type(table).__name__}"
        for name, digest in table.items():
            if not SHARD_RE.match(name) or not isinstance(digest, str) or not _SHA256_RE.match(digest):
                return f"{CHECKSUM_KEY} entry {name!r}: {digest!r} is not a shard's SHA-256 (64 hex digits)"
    counts = [k for k in ("n_runs", "shard_runs", "n_shards") if k in m]
    for k in counts:
        if not _is_int(m[k]) or m[k] < (0 if k == "n_shards" else 1):
            return f"{k} must be a positive integer, got {m[k]!r}"
    if len(counts) == 3 and m["n_shards"] != -(-m["n_runs"] // m["shard_runs"]):
        return (f"n_shards {m['n_shards']} is not ceil(n_runs / shard_runs) = "
                f"{-(-m['n_runs'] // m['shard_runs'])} (edited?)")
    shape = m.get("shape")
    if "n_runs" in m and shape is not None:
        if not isinstance(shape, dict) or not all(_is_int(v) and v >= 1 for v in shape.values()):
            return f"shape must be an object of positive integers, got {shape!r}"
        if int(np.prod(list(shape.values()), dtype=object)) != m["n_runs"]:
            return f"n_runs {m['n_runs']} is not the product of shape {shape} (edited?)"
    return None


def lock_holder(root: str | Path) -> str | None:
    """The pid (as the lock file records it) of another process holding the writer lock of the store
    in ``root``, or None if it is free or there is no store (nothing is created). A check before
    work; :meth:`ShardStore.acquire` is still what takes the lock."""
    path = Path(root) / ".lock"
    try:
        fh = open(path, "r")
    except OSError:
        return None
    with fh:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return fh.read(64).strip() or "?"
        except OSError:
            return None
        fcntl.flock(fh.fileno(), fcntl.LOCK_UN)
    return None


TableCheck = Callable[[int, pa.Table], "str | None"]
"""``check(i, table)``: what is wrong with shard ``i``'s table (one phrase), or None."""


class StoreLockedError(RuntimeError):
    """Another live process is writing the same store."""


class ShardWarning(UserWarning):
    """A shard that is damaged, altered, missing or not listed in the manifest (it is not
    finished and will be recomputed), or a manifest upgraded to checksums. One line."""


def shard_digest(data: bytes) -> str:
    """SHA-256 (hex) of a shard file's bytes: the checksum the manifest keeps."""
    return hashlib.sha256(data).hexdigest()


def encode_shard(table: pa.Table) -> bytes:
    """A shard file's bytes: ``table`` as Parquet (zstd), the one format of every shard."""
    buf = pa.BufferOutputStream()
    pq.write_table(table, buf, compression="zstd")
    return buf.getvalue().to_pybytes()


def _created_by(data: bytes) -> str | None:
    try:
        return pq.read_metadata(pa.BufferReader(data)).created_by
    except Exception:  # noqa: BLE001 (an unreadable footer)
        return None


@functools.lru_cache(maxsize=1)
def _writer_id() -> str | None:
    """``created_by`` of the Parquet files this process writes (the pyarrow version)."""
    return _created_by(encode_shard(pa.table({"x": [0]})))


class ShardStore:
    """Directory of numbered Parquet shards with atomic, checksummed writes.

    Args:
        root: the store's directory (created by :meth:`acquire` if missing).
        n_shards: number of shards of the complete sweep.
        rows_of: ``rows_of(i)`` = number of rows shard ``i`` must hold.
        check_table: extra check of a shard's table, used when a manifest without checksums is
            upgraded (:data:`TableCheck`; a grid's checks its columns and run indices).
    """

    def __init__(self, root: str | Path, n_shards: int, rows_of: Callable[[int], int],
                 check_table: TableCheck | None = None):
        self.root = Path(root)
        self.n_shards = int(n_shards)
        self.rows_of = rows_of
        self.check_table = check_table
        self._lock_fh: Any = None
        self._upgraded: dict[int, str] | None = None  # checksums of an upgrade not written back
        self.log = ChecksumLog(self.root / CHECKSUM_LOG_NAME)
        self._appending = False  # the manifest is known to have a checksum table: write() only appends

    # ------------------------------------------------------------------ names
    @staticmethod
    def name(i: int) -> str:
        return f"shard-{i:06d}.parquet"

    def path(self, i: int) -> Path:
        return self.root / self.name(i)

    @property
    def manifest_path(self) -> Path:
        return self.root / "manifest.json"

    @property
    def complete_path(self) -> Path:
        return self.root / "complete.json"

    # ------------------------------------------------------------------ locking
    def acquire(self) -> None:
        """Create the directory, take the writer lock and remove stale temporary files.

        Raises :class:`StoreLockedError` if another process holds the lock, ValueError if the
        directory cannot be written.
        """
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            fh = open(self.root / ".lock", "a+")
        except OSError as e:
            raise ValueError(f"cannot write the store {str(self.root)!r}: {e.strerror or e}") from None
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
        self.log.repair()  # a line torn by a killed writer

    def release(self) -> None:
        if self._lock_fh is not None:
            fcntl.flock(self._lock_fh.fileno(), fcntl.LOCK_UN)
            self._lock_fh.close()
            self._lock_fh = None
        self._appending = False

    @property
    def locked(self) -> bool:
        """True while this object holds the writer lock."""
        return self._lock_fh is not None

    def __enter__(self) -> "ShardStore":
        self.acquire()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.release()

    # ------------------------------------------------------------------ manifest
    def read_manifest(self) -> dict[str, Any] | None:
        """The manifest, or None if there is none (ValueError if it is not a JSON object)."""
        if not os.path.lexists(self.manifest_path):
            return None
        try:
            m = read_input_json(self.manifest_path, "grid manifest", MANIFEST_MAX_BYTES)
        except ValueError as e:
            raise ValueError(f"{e}; remove the directory to start over") from None
        problem = manifest_problem(m)
        if problem is not None:
            raise ValueError(f"grid manifest {str(self.manifest_path)!r}: {problem}; remove the directory to start over")
        return m

    def create(self, manifest: Mapping[str, Any]) -> None:
        """Write a new sweep's manifest (``manifest`` plus an empty checksum table), atomically."""
        self.log.remove()  # (a log without a manifest lists no shard of this sweep)
        atomic_write_json(self.manifest_path, {**manifest, CHECKSUM_KEY: {}})

    def _write_manifest_with(self, manifest: dict[str, Any], sums: Mapping[int, str]) -> None:
        m = {**manifest, CHECKSUM_KEY: {self.name(i): sums[i] for i in sorted(sums)}}
        write_together([(self.manifest_path, json.dumps(m, indent=2) + "\n")])

    def checksums(self) -> dict[int, str] | None:
        """``{shard index: SHA-256}`` as the manifest lists them, updated by the checksum log (an
        upgrade's if not written back; empty without a manifest); None for a manifest without
        checksums not yet upgraded."""
        m = self.read_manifest()
        if m is None:
            return {}
        listed = m.get(CHECKSUM_KEY)
        if listed is None and self._upgraded is None:
            return None
        out: dict[int, str] = dict(self._upgraded or {}) if listed is None else {}
        for name, digest in (listed or {}).items():
            mm = SHARD_RE.match(name)
            if mm and int(mm.group(1)) < self.n_shards:
                out[int(mm.group(1))] = str(digest)
        out.update({i: d for i, d in self.log.read().items() if i < self.n_shards})
        return out

    # ------------------------------------------------------------------ shards
    def _present(self) -> dict[int, Path]:
        found: dict[int, Path] = {}
        if self.root.is_dir():
            for p in self.root.iterdir():
                m = SHARD_RE.match(p.name)
                if m and int(m.group(1)) < self.n_shards:
                    found[int(m.group(1))] = p
        return found

    def _report(self, i: int, problem: str) -> None:
        warnings.warn(ShardWarning(f"shard {self.path(i)} {problem}; it will be recomputed"), stacklevel=3)

    def finished(self, verify: bool = True) -> set[int]:
        """Indices of the finished shards: stored under their final name and (``verify``, the
        default) whose bytes match the manifest's SHA-256. Every other shard file, and every
        listed shard that is missing, is reported (:class:`ShardWarning`, one line each).
        ``verify=False`` only lists the final names (a quick count)."""
        present = self._present()
        if not verify:
            return set(present)
        listed = self.checksums()
        if listed is None:
            return self._upgrade(present)
        done: set[int] = set()
        for i in sorted(set(present) | set(listed)):
            if i not in present:
                self._report(i, "is missing (the manifest lists its checksum)")
            elif i not in listed:
                self._report(i, "has no checksum in the manifest")
            else:
                try:
                    digest = shard_digest(_read_bytes(present[i]))
                except OSError as e:
                    self._report(i, f"is unreadable ({e.strerror or e})")
                    continue
                if digest != listed[i]:
                    self._report(i, "does not match its checksum in the manifest (damaged or altered)")
                else:
                    done.add(i)
        return done

    def _legacy_problem(self, i: int, data: bytes) -> str | None:
        """What is wrong with shard ``i`` as far as its own bytes tell (no checksum to compare)."""
        try:
            table = pq.read_table(pa.BufferReader(data))  # decodes every page
        except Exception as e:  # noqa: BLE001 (pyarrow raises OSError, ArrowInvalid, ...)
            return f"is unreadable ({one_line(e)})"
        if table.num_rows != self.rows_of(i):
            return f"has {table.num_rows} rows, expected {self.rows_of(i)}"
        problem = self.check_table(i, table) if self.check_table is not None else None
        if problem is None and _created_by(data) == _writer_id() and encode_shard(table) != data:
            # this writer is deterministic: bytes it did not make from these rows are damaged
            problem = "is not what this Parquet writer makes of its own rows (damaged)"
        return problem

    def _upgrade(self, present: Mapping[int, Path]) -> set[int]:
        """Verify the shards of a manifest without checksums as far as they allow, record their
        SHA-256 and write the manifest back (when the lock is ours or free); returns the good ones."""
        sums: dict[int, str] = {}
        for i in sorted(present):
            try:
                data = _read_bytes(present[i])
            except OSError as e:
                self._report(i, f"is unreadable ({e.strerror or e})")
                continue
            problem = self._legacy_problem(i, data)
            if problem is not None:
                self._report(i, problem)
            else:
                sums[i] = shard_digest(data)
        self._upgraded = sums
        held = self.locked
        try:
            if not held:
                self.acquire()
            manifest = self.read_manifest()
            if manifest is not None and CHECKSUM_KEY not in manifest:
                self._write_manifest_with(manifest, sums)
                self._upgraded = None
                warnings.warn(ShardWarning(f"{self.manifest_path} had no shard checksums (written before they were "
                                           f"kept): {len(sums)} shards verified by reading them, their SHA-256 "
                                           "recorded"), stacklevel=3)
        except (StoreLockedError, ValueError):
            pass  # another writer, or a read-only store: the checksums stay with this object
        finally:
            if not held:
                self.release()
        return set(sums)

    def write(self, i: int, table: pa.Table | pd.DataFrame) -> Path:
        """Store shard ``i`` atomically, then append its checksum to the log (the module docstring);
        constant work per shard. Needs the manifest (:meth:`create`) and the writer lock."""
        if isinstance(table, pd.DataFrame):
            table = pa.Table.from_pandas(table, preserve_index=False)
        if table.num_rows != self.rows_of(i):
            raise ValueError(f"shard {i} has {table.num_rows} rows, expected {self.rows_of(i)}")
        data = encode_shard(table)
        if not self._appending:
            manifest = self.read_manifest()
            if manifest is None:
                raise ValueError(f"{self.root} has no manifest.json; create the store first")
            if CHECKSUM_KEY not in manifest:  # a manifest without checksums: upgrade it first, or its
                self.finished()               # shards would be unlisted
                manifest = self.read_manifest() or {}
                if CHECKSUM_KEY not in manifest:
                    self._write_manifest_with(manifest, self._upgraded or {})
                    self._upgraded = None
            self._appending = self.locked
        name, digest = self.name(i), shard_digest(data)

        def put(tmp: Path) -> None:  # the bytes on disk under the temporary name, then the log line
            with open(tmp, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
            self.log.append(name, digest)

        write_together([(self.path(i), put)])  # renamed onto its final name after the log line
        return self.path(i)

    def seal(self) -> None:
        """Fold the checksum log into the manifest (sorted by shard name) and remove the log: the
        finished store's files, whatever the order the shards finished in. Atomic (the manifest is
        replaced in one rename; a run killed before the log is removed folds the same lines again)."""
        if not self.log.exists():
            return
        manifest = self.read_manifest()
        if manifest is None:
            raise ValueError(f"{self.root} has no manifest.json; create the store first")
        self._write_manifest_with(manifest, self.checksums() or {})
        self.log.remove()
        fsync_dir(self.root)

    def mark_incomplete(self) -> None:
        """Remove ``complete.json`` (a shard is about to be (re)computed): the directory no longer
        claims to hold a finished sweep until the last shard is stored again."""
        if self.complete_path.exists():
            self.complete_path.unlink()
            fsync_dir(self.root)

    def iter_tables(self, indices: Iterable[int] | None = None,
                    columns: Sequence[str] | None = None) -> Iterator[tuple[int, pa.Table]]:
        """``(i, table)`` for each shard (all by default) in index order, one at a time, only
        ``columns`` if given (Parquet reads just those). Each shard's bytes are checked against
        its checksum as it is read: ValueError names the first shard that is missing, damaged
        or altered. At most one shard's bytes and table are held at a time."""
        idx = range(self.n_shards) if indices is None else sorted(indices)
        listed = self.checksums()
        if listed is None:
            self.finished()
            listed = self.checksums() or {}
        for i in idx:
            try:
                data = _read_bytes(self.path(i))
            except OSError as e:
                raise ValueError(f"cannot read shard {str(self.path(i))!r}: {e.strerror or e}") from None
            if listed.get(i) != shard_digest(data):
                raise ValueError(f"shard {self.path(i)} does not match its checksum (damaged or altered); "
                                 "run the grid again to recompute it")
            yield i, pq.read_table(pa.BufferReader(data), columns=None if columns is None else list(columns))

    def read(self, indices: Iterable[int] | None = None, columns: Sequence[str] | None = None) -> pd.DataFrame:
        """The shards (all by default), concatenated in index order, as one DataFrame (only
        ``columns`` if given); checked as :meth:`iter_tables` does. This holds every row it
        returns: for a large sweep read a few columns, or a sample (:func:`read_sample`)."""
        tables = [t for _, t in self.iter_tables(indices, columns)]
        if not tables:
            raise ValueError(f"no shards to read in {self.root}")
        return pa.concat_tables(tables, promote_options="permissive").to_pandas()


def _check_sample(sample: int | float | None) -> int | float | None:
    if sample is None:
        return None
    if isinstance(sample, (bool, np.bool_)) or not isinstance(sample, (int, float, np.integer, np.floating)):
        raise ValueError(f"sample must be a number of rows >= 1 or a fraction in (0, 1], got {sample!r}")
    if isinstance(sample, (int, np.integer)):
        if sample < 1:
            raise ValueError(f"sample must be a number of rows >= 1 or a fraction in (0, 1], got {sample}")
        return int(sample)
    if not 0.0 < float(sample) <= 1.0:
        raise ValueError(f"sample must be a number of rows >= 1 or a fraction in (0, 1], got {sample}")
    return float(sample)


def _check_statuses(statuses: Sequence[str] | None) -> None:
    if statuses is None:
        return
    if isinstance(statuses, str):
        raise ValueError(f"statuses must be a list of status names (one of {', '.join(STATUS_NAMES)}), got {statuses!r}")
    bad = sorted(set(map(str, statuses)) - set(STATUS_NAMES))
    if bad:
        raise ValueError(f"statuses must be among {', '.join(STATUS_NAMES)}; got {', '.join(bad)}")


def read_sample(store: ShardStore, first_row: Callable[[int], int], columns: Sequence[str] | None = None,
                sample: int | float | None = None, seed: int = 0,
                statuses: Sequence[str] | None = None) -> pd.DataFrame:
    """Rows of a store read shard by shard, holding only what is returned plus one shard.

    Args:
        first_row: ``first_row(i)`` = global position of shard ``i``'s first row (for a grid,
            its first run index); the rows come back in that order.
        columns: only these columns (all by default); Parquet reads only these (and ``status``
            if ``statuses`` is given).
        sample: ``None`` (every row), a number of rows N >= 1, or a fraction f in (0, 1]
            (N = round(f x the rows that match ``statuses``)): a uniform sample without
            replacement of N rows (all of them if fewer match). Each row gets a random key from
            ``numpy.random.default_rng([seed, shard index])`` and the N smallest keys are kept,
            so the sample depends on ``seed`` and the rows, not on the reading order.
        statuses: only rows whose ``status`` is one of these.

    The DataFrame's ``attrs["rows_matched"]`` is the number of rows that matched ``statuses``
    (all rows without it) before sampling.
    """
    sample = _check_sample(sample)
    _check_statuses(statuses)
    seed = int(seed)
    want = None if columns is None else list(columns)
    read_cols = want if want is None or statuses is None or "status" in want else [*want, "status"]
    wanted = None if statuses is None else np.array(sorted(set(map(str, statuses))), dtype=object)
    n_take: int | None
    if isinstance(sample, float):  # a fraction of the matching rows: count them first (status only)
        if wanted is None:
            matched = sum(store.rows_of(i) for i in range(store.n_shards))
        else:
            matched = sum(int(_status_mask(t, wanted).sum()) for _, t in store.iter_tables(columns=["status"]))
        n_take = int(round(sample * matched))
    else:
        n_take = sample
    kept: list[pa.Table] = []
    kept_pos: list[np.ndarray] = []
    kept_keys: list[np.ndarray] = []
    n_kept = 0
    matched = 0
    for i, t in store.iter_tables(columns=read_cols):
        mask = None if wanted is None else _status_mask(t, wanted)
        pos = first_row(i) + np.arange(t.num_rows, dtype=np.int64)
        keys = np.random.default_rng([seed, i]).random(t.num_rows) if n_take is not None else None
        if mask is not None:
            t, pos = t.filter(pa.array(mask)), pos[mask]
            keys = None if keys is None else keys[mask]
        matched += t.num_rows
        if want is not None and read_cols != want:
            t = t.select(want)
        kept.append(t)
        kept_pos.append(pos)
        if keys is not None:
            kept_keys.append(keys)
        n_kept += t.num_rows
        if n_take is not None and n_kept > 2 * max(n_take, 4096):  # keep the n_take smallest keys
            kept, kept_pos, kept_keys = _smallest(kept, kept_pos, kept_keys, n_take)
            n_kept = kept[0].num_rows
    if n_take is not None and n_kept > n_take:
        kept, kept_pos, kept_keys = _smallest(kept, kept_pos, kept_keys, n_take)
    if not kept:
        raise ValueError(f"no shards to read in {store.root}")
    table = pa.concat_tables(kept, promote_options="permissive")
    pos = np.concatenate(kept_pos)
    order = np.argsort(pos, kind="stable")
    if not np.array_equal(order, np.arange(len(order))):
        table = table.take(pa.array(order))
    df = table.to_pandas()
    df.attrs["rows_matched"] = matched
    return df


def _status_mask(t: pa.Table, wanted: np.ndarray) -> np.ndarray:
    col = t.column("status").combine_chunks()
    if pa.types.is_dictionary(col.type):
        names = np.asarray(col.dictionary.to_pylist(), dtype=object)
        codes = col.indices.to_numpy(zero_copy_only=False)
        return np.isin(names, wanted)[codes] if len(names) else np.zeros(len(col), bool)
    return np.isin(np.asarray(col.to_pylist(), dtype=object), wanted)


def _smallest(tables: list[pa.Table], pos: list[np.ndarray], keys: list[np.ndarray],
              n: int) -> tuple[list[pa.Table], list[np.ndarray], list[np.ndarray]]:
    """The ``n`` rows of smallest key (ties: the lower position) of the given pieces, as one piece."""
    t = pa.concat_tables(tables, promote_options="permissive")
    p, k = np.concatenate(pos), np.concatenate(keys)
    if len(k) > n:
        pick = np.lexsort((p, k))[:n]
        t, p, k = t.take(pa.array(pick)), p[pick], k[pick]
    return [t], [p], [k]


# --------------------------------------------------------------------------- a grid's store
def grid_table_check(shard_runs: int, columns: tuple[str, ...] = GRID_COLUMNS) -> TableCheck:
    """The check of a grid shard's table when no checksum vouches for it: the columns are
    ``columns`` (:data:`GRID_COLUMNS`, or a four-tactic grid's) and shard ``i`` holds runs
    ``i * shard_runs, ...`` in order."""
    def check(i: int, table: pa.Table) -> str | None:
        if table.column_names != list(columns):
            return f"has columns {table.column_names}, expected {list(columns)}"
        start = i * shard_runs
        if not np.array_equal(table.column("run").to_numpy(), np.arange(start, start + table.num_rows)):
            return f"does not hold runs {start}..{start + table.num_rows - 1} in order"
        return None

    return check


def grid_store(spec: GridSpec, out_dir: str | Path) -> ShardStore:
    """The :class:`ShardStore` of a grid."""
    return ShardStore(spec.root(out_dir), spec.n_shards, spec.rows_of, grid_table_check(spec.shard_runs, spec.columns))


def _manifest_store(root: str | Path, m: Mapping[str, Any]) -> ShardStore:
    """The :class:`ShardStore` of the grid a manifest describes."""
    runs, shard_runs = int(m["n_runs"]), int(m["shard_runs"])
    return ShardStore(root, int(m["n_shards"]), lambda i: min(shard_runs, runs - i * shard_runs),
                      grid_table_check(shard_runs, tuple(m.get("columns", GRID_COLUMNS))))


def grid_dir(out_dir: str | Path, spec_or_participant: Any, *spec_args: Any, **spec_kwargs: Any) -> Path:
    """Directory in which :func:`agents.grid.run_grid` stores that grid (a GridSpec, or the
    participant and ``GridSpec.build``'s settings)."""
    return as_spec(spec_or_participant, *spec_args, **spec_kwargs).root(out_dir)


def load_grid(out_dir: str | Path, spec_or_participant: Any, *spec_args: Any, columns: Sequence[str] | None = None,
              sample: int | float | None = None, seed: int = 0, statuses: Sequence[str] | None = None,
              **spec_kwargs: Any) -> pd.DataFrame | None:
    """The stored grid as a DataFrame in run order, or ``None`` unless every shard of it is
    finished (checksums verified; a damaged or altered shard is reported and makes the grid
    incomplete until ``run_grid`` recomputes it).

    Read shard by shard (:func:`read_sample`): only ``columns`` if given, only the runs whose
    ``status`` is in ``statuses`` if given, and only a uniform ``sample`` of them if given (a
    number of runs, or a fraction in (0, 1]; reproducible with ``seed``), so the memory used is
    that of the rows returned plus one shard, whatever the grid's size. ``attrs["rows_matched"]``
    counts the runs that matched ``statuses`` before sampling."""
    spec = as_spec(spec_or_participant, *spec_args, **spec_kwargs)
    _check_sample(sample)
    _check_statuses(statuses)
    store = grid_store(spec, out_dir)
    if not store.manifest_path.exists() or len(store.finished()) != spec.n_shards:
        return None
    return read_sample(store, lambda i: i * spec.shard_runs, columns, sample, seed, statuses)


def read_complete(root: str | Path, columns: Sequence[str] | None = None, sample: int | float | None = None,
                  seed: int = 0, statuses: Sequence[str] | None = None) -> pd.DataFrame:
    """Every shard of the finished grid stored in ``root`` (as its manifest describes it), read
    as :func:`load_grid` reads (``columns``, ``sample``, ``seed``, ``statuses``); ValueError if a
    shard is missing, damaged or altered."""
    _check_sample(sample)
    _check_statuses(statuses)
    store = ShardStore(root, 0, lambda i: 0)
    m = store.read_manifest()
    if m is None:
        raise ValueError(f"{root} holds no grid (no manifest.json)")
    shard_runs = int(m["shard_runs"])
    return read_sample(_manifest_store(root, m), lambda i: i * shard_runs, columns, sample, seed, statuses)


def find_complete_grids(out_dir: str | Path, participant: Any) -> list[dict[str, Any]]:
    """Manifests (without their checksum table) of the complete grids stored for a participant,
    plus ``"path"`` and ``"current_code"`` (made by the simulator sources as they are now, see
    :func:`agents.grid.spec.code_fingerprint`); current ones first, then the largest first. A
    grid with a shard that is missing, damaged or altered is not complete. Read one with
    :func:`read_complete` or, if current, :func:`load_grid` with its settings."""
    p = get_participant(participant)
    base = participant_dir(out_dir, p)
    found = []
    if base.is_dir():
        for d in sorted(base.iterdir()):
            if not (d / "manifest.json").is_file():
                continue
            try:
                m = ShardStore(d, 0, lambda i: 0).read_manifest() or {}
                store = _manifest_store(d, m)
            except (KeyError, ValueError, TypeError):  # not a grid's manifest
                continue
            if store.n_shards > 0 and len(store.finished()) == store.n_shards:
                info = {k: v for k, v in m.items() if k != CHECKSUM_KEY}
                found.append({**info, "path": str(d), "current_code": m.get("code") == _spec.code_fingerprint()})
    return sorted(found, key=lambda m: (not m["current_code"], -m["n_runs"]))


def stored_wall_s(root: str | Path) -> float:
    """Compute time of a stored grid: the wall time of the session that computed all of it
    (``complete.json``), else the sum of its shards' wall times (``log.jsonl``) divided by the
    workers."""
    root = Path(root)
    try:
        c = json.loads(_read_bytes(root / "complete.json").decode())
        last = c.get("last_session", {})
        if int(last.get("shards_computed", -1)) == int(c.get("n_shards", -2)):
            return float(last["wall_s"])
    except (OSError, ValueError, KeyError):
        pass
    total, workers = 0.0, 1
    try:
        for line in _read_bytes(root / "log.jsonl").decode().splitlines():
            rec = json.loads(line)
            total += float(rec.get("wall_s", 0.0))
        workers = max(int(json.loads(_read_bytes(root / "complete.json").decode())["last_session"].get("workers", 1)), 1)
    except (OSError, ValueError, KeyError):
        pass
    return total / workers
