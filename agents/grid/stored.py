"""Grids in a :class:`~slip_env.sweep.store.ShardStore`: a grid's store and its table check, loading
a complete grid (all rows, a sample, or some statuses), and finding the complete grids of a
participant. The store itself (shards, checksums, locking, resume) knows nothing of grids."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np
import pandas as pd
import pyarrow as pa

from slip_env.model.options import STATUS_NAMES
from slip_env.model.participants import get_participant

from . import spec as _spec
from .spec import GRID_COLUMNS, GridSpec, as_spec, participant_dir
from slip_env.sweep.store import CHECKSUM_KEY, ShardStore, TableCheck, read_store_file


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
    check = grid_table_check(spec.shard_runs, spec.columns)
    root = spec.root(out_dir)
    return ShardStore(root, spec.n_shards, spec.rows_of, check)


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
        c = json.loads(read_store_file(root / "complete.json").decode())
        last = c.get("last_session", {})
        if int(last.get("shards_computed", -1)) == int(c.get("n_shards", -2)):
            return float(last["wall_s"])
    except (OSError, ValueError, KeyError):
        pass
    total, workers = 0.0, 1
    try:
        for line in read_store_file(root / "log.jsonl").decode().splitlines():
            rec = json.loads(line)
            total += float(rec.get("wall_s", 0.0))
        workers = max(int(json.loads(read_store_file(root / "complete.json").decode())["last_session"].get("workers", 1)), 1)
    except (OSError, ValueError, KeyError):
        pass
    return total / workers
