"""The loop of a resumable sweep: lock the store, check or create its manifest, compute the shards
not yet finished, store each one as it arrives, reduce every table, seal the store.

The crash-safety contract is the store's (:mod:`.store`): a shard is on disk with its checksum, or
it is computed again. This loop adds the order of the steps, so that a run interrupted at any point
(Ctrl-C, SIGTERM, ``kill -9``) and resumed gives the same final files as an uninterrupted one, and
the two files of the sweep's own history: ``log.jsonl`` (one line per shard computed, by which
session) and ``complete.json`` (written after the last shard; informational)."""

from __future__ import annotations

import contextlib
import json
import signal
import threading
import time
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Mapping, Sequence

import pyarrow as pa

from slip_env.files import atomic_write_json, json_text, replace_error

from .store import ShardStore

ShardResult = tuple[int, pa.Table, float, float, "str | None"]
"""``(shard index, table, wall seconds, CPU seconds, node IP or None)`` as a sweep's shards arrive."""


def raise_interrupt(signum: int, frame: Any) -> None:
    """A signal handler that raises KeyboardInterrupt (what :func:`sigterm_as_interrupt` installs)."""
    raise KeyboardInterrupt(f"signal {signum}")


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Turn SIGTERM into KeyboardInterrupt in the main thread (restored on exit)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGTERM, raise_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


@dataclass(frozen=True)
class SweepOutcome:
    """What :func:`run_sweep` did: the shards it computed and its wall time (s), from the first
    shard asked for to the last table reduced."""

    n_new: int
    wall_s: float


def _progress_bar(total: int, initial: int, label: str | None) -> Any:
    if label is None:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="run", unit_scale=True, dynamic_ncols=True,
                desc=label, mininterval=0.5, smoothing=0.05)


def _check_signature(manifest: Mapping[str, Any], signature: Mapping[str, Any], what: str) -> Any:
    """The signature as a resume compares it (its JSON form), after checking, before any work, that
    the store can ever be resumed: every entry of ``signature`` is an entry of ``manifest`` that
    comes back from the manifest's JSON as it is (not a NaN, which JSON writes as null), and the
    manifest can be written as JSON. ValueError otherwise."""
    missing = [k for k in signature if k not in manifest]
    if missing:
        raise ValueError(f"the {what}'s signature names {missing[0]!r}, which is not in its manifest")
    try:
        written = json.loads(json_text(dict(manifest)))  # what the store's manifest will hold
    except (TypeError, ValueError) as e:
        raise ValueError(f"the {what}'s manifest cannot be written as JSON: {e}") from None
    wanted = json.loads(json.dumps(signature, default=str))
    for k in signature:
        if written[k] != wanted[k]:
            raise ValueError(f"the {what}'s signature entry {k!r} does not come back from JSON as it is "
                             f"({signature[k]!r}); a store made with it could never be resumed")
    return wanted


def run_sweep(store: ShardStore, manifest: Mapping[str, Any], signature: Mapping[str, Any], *,
              compute: Callable[[list[int]], Iterator[ShardResult]],
              reduce: Callable[[pa.Table], None], columns: Sequence[str],
              log_fields: Callable[[pa.Table], Mapping[str, Any]] = lambda table: {},
              totals: Callable[[], Mapping[str, Any]] = dict,
              session: Mapping[str, Any] | None = None, session_end: Mapping[str, Any] | None = None,
              progress: str | None = None, what: str = "sweep") -> SweepOutcome:
    """Run (or resume) the sweep stored in ``store``.

    Args:
        store: the sweep's :class:`ShardStore` (its lock is held for the whole call).
        manifest: what the sweep is; written when the store is new.
        signature: the entries of ``manifest`` that must agree with a stored manifest for a resume
            (else ValueError: the store holds a different sweep).
        compute: ``compute(indices)`` yields a :data:`ShardResult` for each shard index given (in
            any order); it is closed when the loop stops, so it can stop its workers.
        reduce: called with each table's ``columns``, every shard once: first the new shards as
            they arrive, then the shards stored before, read back one at a time.
        columns: the columns ``reduce`` needs.
        log_fields: extra entries of a new shard's ``log.jsonl`` line.
        totals: the entries of ``complete.json`` before ``last_session``, asked for once every
            table is reduced.
        session: entries that name this session in ``log.jsonl`` and ``complete.json``.
        session_end: entries of ``last_session`` after its count and wall time.
        progress: the label of a tqdm progress bar on stderr (rows, with ETA); None for none.
        what: what the sweep is called in the mismatch error.

    Interrupting (Ctrl-C, SIGTERM) raises ``KeyboardInterrupt``; every shard stored before it is
    kept and not recomputed on restart.
    """
    session = dict(session or {})
    wanted = _check_signature(manifest, signature, what)
    with sigterm_as_interrupt(), store:
        log_path = store.root / "log.jsonl"
        for path in (log_path, store.complete_path):  # (a FIFO would block the open, a link lead elsewhere)
            problem = "it is a directory" if path.is_dir() else replace_error(path)
            if problem is not None:
                raise ValueError(f"cannot write the {what}'s {path.name} at {str(path)!r}: {problem}; remove it")
        old = store.read_manifest()
        if old is not None:
            if {k: old.get(k) for k in signature} != wanted:
                raise ValueError(f"{store.root} holds a different {what} (manifest mismatch); remove it or change --out")
        else:
            store.create(manifest)
        done = store.finished()  # checksums verified; a damaged or altered shard is reported
        todo = [i for i in range(store.n_shards) if i not in done]
        if todo:
            store.mark_incomplete()  # until its last shard is stored (again)
        n_total = sum(store.rows_of(i) for i in range(store.n_shards))
        bar = _progress_bar(n_total, sum(store.rows_of(i) for i in done), progress)
        t0 = time.perf_counter()
        n_new = n_rows = 0
        try:
            if todo:
                pending = set(todo)
                with contextlib.closing(compute(todo)) as it, open(log_path, "a") as log:
                    for i, table, wall, cpu, node in it:
                        if i not in pending:  # (before it is stored or reduced: a store stays resumable)
                            raise RuntimeError(f"{store.root}: the computation gave shard {i!r}, which "
                                               + ("it had given already" if i in todo else "it was not asked for"))
                        pending.discard(i)
                        store.write(i, table)
                        n_new += 1
                        where = {} if node is None else {"node": node}
                        log.write(json.dumps({**session, "shard": i, "rows": table.num_rows, **log_fields(table),
                                              "wall_s": round(wall, 4), "cpu_s": round(cpu, 4), **where}) + "\n")
                        log.flush()
                        reduce(table.select(list(columns)))
                        n_rows += table.num_rows
                        if bar is not None:
                            bar.update(table.num_rows)
                        del table  # the driver keeps no shard
                if pending:
                    raise RuntimeError(f"{store.root}: the computation ended without {len(pending)} of the shards it "
                                       f"was asked for (first: {min(pending)}); run again to compute them")
        finally:
            if bar is not None:
                bar.close()
        for _, table in store.iter_tables(sorted(done), columns=columns):  # stored before: one at a time
            reduce(table)
            n_rows += table.num_rows
        if n_rows != n_total:  # pragma: no cover (every shard is stored once, with its rows_of rows)
            raise RuntimeError(f"{store.root}: {n_rows} rows reduced, expected {n_total}")
        wall_s = time.perf_counter() - t0
        store.seal()  # the checksum log folded into the manifest: the finished store's files
        if not store.complete_path.exists() or n_new:
            atomic_write_json(store.complete_path, {
                **totals(),
                "last_session": {**session, "shards_computed": n_new, "wall_s": round(wall_s, 3),
                                 **(session_end or {})},
            })
    return SweepOutcome(n_new, wall_s)
