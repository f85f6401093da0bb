"""The append-only log of finished shards' checksums: what a store writes per shard while a sweep runs.

One line per finished shard, appended (and ``fsync``-ed) once the shard's bytes are on disk under
their temporary name, before the shard is renamed onto its final name::

    {"shard": "shard-000012.parquet", "sha256": "<64 hex digits>"}

So the bytes written per shard are constant (about 110 bytes, whatever the shard count), where a
manifest that lists every checksum and is rewritten at each shard grows with the square of the
shard count (``benchmarks/bench_manifest.py`` prints both).

Crash safety (``kill -9`` at any point):

* killed before the line is complete: the log ends in a torn line (no newline). It is ignored when
  read and cut off when a writer takes the store's lock (:meth:`ChecksumLog.repair`); the shard was
  never renamed onto its final name, so it is simply computed again;
* killed after the line, before the rename: the shard is listed but missing; it is reported and
  recomputed (with the same bytes, so the same line is appended again);
* a shard recomputed later is logged again; the last line of a shard wins;
* any other malformed line (not the last one, or a complete line that is not a record) is damage,
  not a crash: an error that names the file and the line, before any work.

When a sweep finishes, the store folds the log into the manifest (sorted by shard name, the format
of a manifest written in one piece) and removes the log (:meth:`ShardStore.seal
<slip_env.sweep.store.ShardStore.seal>`), so a finished store's files do not depend on the order in
which its shards finished, or on whether the sweep was interrupted and resumed.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

NAME = "checksums.jsonl"
"""The log's file name in the store's directory."""

MAX_BYTES = 100 * 1024 * 1024
"""Largest log read (100 MB: about 900,000 shard records)."""

_SHARD_RE = re.compile(r"^shard-(\d{6})\.parquet$")
_SHA256_RE = re.compile(r"^[0-9a-f]{64}$")


def record_line(name: str, digest: str) -> bytes:
    """The log line of one finished shard (a JSON object and a newline)."""
    return (json.dumps({"shard": name, "sha256": digest}) + "\n").encode()


class ChecksumLog:
    """The log at ``path`` (see the module docstring)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)

    def exists(self) -> bool:
        return os.path.lexists(self.path)

    def _read(self) -> tuple[dict[int, str], int]:
        """``({shard index: SHA-256}, length of the complete lines in bytes)``; ValueError on damage."""
        try:
            st = os.stat(self.path)
        except FileNotFoundError:
            return {}, 0
        except OSError as e:
            raise ValueError(f"cannot read the checksum log {str(self.path)!r}: {e.strerror or e}") from None
        if not os.path.isfile(self.path):
            raise ValueError(f"checksum log {str(self.path)!r} is not a regular file; remove the directory to start over")
        if st.st_size > MAX_BYTES:
            raise ValueError(f"checksum log {str(self.path)!r} is {st.st_size:,} bytes (at most {MAX_BYTES:,}); "
                             "remove the directory to start over")
        try:
            with open(self.path, "rb") as fh:
                data = fh.read(MAX_BYTES + 1)
        except OSError as e:
            raise ValueError(f"cannot read the checksum log {str(self.path)!r}: {e.strerror or e}") from None
        complete = data.rfind(b"\n") + 1  # a torn last line (a writer killed mid-append) is not a record
        sums: dict[int, str] = {}
        for n, line in enumerate(data[:complete].split(b"\n")[:-1], 1):
            try:
                rec = json.loads(line)
                name, digest = rec["shard"], rec["sha256"]
                m = _SHARD_RE.match(name)
                if set(rec) != {"shard", "sha256"} or m is None or not _SHA256_RE.match(digest):
                    raise ValueError
            except (ValueError, KeyError, TypeError, UnicodeDecodeError):
                raise ValueError(f"checksum log {str(self.path)!r} line {n} is not a shard record "
                                 "{\"shard\": name, \"sha256\": 64 hex digits} (damaged or edited); "
                                 "remove the directory to start over") from None
            sums[int(m.group(1))] = digest
        return sums, complete

    def read(self) -> dict[int, str]:
        """``{shard index: SHA-256}`` of the complete records (the last one of a shard wins)."""
        return self._read()[0]

    def repair(self) -> None:
        """Cut off a torn last line (only the store's lock holder calls this, before appending)."""
        if not self.exists():
            return
        _, complete = self._read()
        if os.path.getsize(self.path) != complete:
            with open(self.path, "r+b") as fh:
                fh.truncate(complete)
                fh.flush()
                os.fsync(fh.fileno())

    def append(self, name: str, digest: str) -> None:
        """Append one shard's record, flushed and ``fsync``-ed (the directory too when the log is new)."""
        new = not self.exists()
        try:
            with open(self.path, "ab") as fh:
                fh.write(record_line(name, digest))
                fh.flush()
                os.fsync(fh.fileno())
            if new:
                from slip_env.files import fsync_dir

                fsync_dir(self.path.parent)
        except OSError as e:
            raise ValueError(f"cannot write {str(self.path)!r}: {e.strerror or e}") from None

    def remove(self) -> None:
        try:
            os.unlink(self.path)
        except FileNotFoundError:
            pass


__all__ = ["NAME", "MAX_BYTES", "ChecksumLog", "record_line"]
