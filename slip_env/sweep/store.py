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
  file's bytes) is appended to ``checksums.jsonl`` and ``fsync``-ed (:mod:`slip_env.sweep.checksum_log`:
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

from .checksum_log import NAME as CHECKSUM_LOG_NAME, ChecksumLog


def read_store_file(path: Path) -> bytes:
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
        sums = self._checksums_and_logged()
        return None if sums is None else sums[0]

    def _checksums_and_logged(self) -> tuple[dict[int, str], set[int]] | None:
        """:meth:`checksums`, and the shards whose checksum comes from the checksum log."""
        m = self.read_manifest()
        if m is None:
            return {}, set()
        listed = m.get(CHECKSUM_KEY)
        if listed is None and self._upgraded is None:
            return None
        out: dict[int, str] = dict(self._upgraded or {}) if listed is None else {}
        for name, digest in (listed or {}).items():
            mm = SHARD_RE.match(name)
            if mm and int(mm.group(1)) < self.n_shards:
                out[int(mm.group(1))] = str(digest)
        logged = {i: d for i, d in self.log.read().items() if i < self.n_shards}
        out.update(logged)
        return out, set(logged)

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
        sums = self._checksums_and_logged()
        if sums is None:
            return self._upgrade(present)
        listed, logged = sums
        done: set[int] = set()
        for i in sorted(set(present) | set(listed)):
            where = f"the checksum log ({self.log.path.name})" if i in logged else "the manifest"
            if i not in present and i in logged:
                self._report(i, f"was not stored: the run stopped after its checksum went into {where}")
            elif i not in present:
                self._report(i, "is missing (the manifest lists its checksum)")
            elif i not in listed:
                self._report(i, "has no checksum in the manifest")
            else:
                try:
                    digest = shard_digest(read_store_file(present[i]))
                except OSError as e:
                    self._report(i, f"is unreadable ({e.strerror or e})")
                    continue
                if digest != listed[i]:
                    self._report(i, f"does not match its checksum in {where} (damaged or altered)")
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
                data = read_store_file(present[i])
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
        if not (isinstance(i, (int, np.integer)) and not isinstance(i, bool) and 0 <= i < self.n_shards):
            # (a name outside the store's would damage its checksum log)
            raise ValueError(f"shard index must be an integer in [0, {self.n_shards - 1}], got {i!r}")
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
                data = read_store_file(self.path(i))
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
