"""The paper's exhaustive grid search over tactic weights and reference energy (section 3.2.3).

Kitagawa et al. (Appl. Sci. 2025, 15(6), 3221), section 3.2.3: with the base gains of Table 3,
each weight w_k, w_theta, w_f is varied over 0.0..2.0 in steps of 0.1 and E_ref from E_min
(Table 3) to E_min + 300 J in steps of 1 J: 21 x 21 x 21 x 301 = 2,787,621 runs of 60 s. Each
run's steady state (stride, cadence) is compared with the experiment (Table 5) and the best
match is kept (the paper's Table 4).

Usage::

    python -m agents.grid --participant P3                      # full paper grid, all cores
    python -m agents.grid --participant P3 --w-step 0.5 --e-step 10 --workers 2
    python -m agents.grid --participant P3 --backend ray --address <head-ip>:6379

Python API (used by the comparison in ``train.py``)::

    from agents.grid import grid_axes, run_grid, load_grid, best_match
    df = run_grid("P1", "grid_out")            # resumes if interrupted; DataFrame of all runs
    best = best_match(df, "P1")                # dict: weights, e_ref_j, stride_m, errors, ...

Storage (see docs/GRID.md): ``<out>/<participant>/<signature>/shard-NNNNNN.parquet``, one table
per shard of ``shard_runs`` consecutive runs, plus ``manifest.json`` (all arguments),
``log.jsonl`` (which session computed which shard) and ``complete.json``. The signature is a
hash of everything that changes a result (participant parameters, axes, duration, model
options, shard size, package version), so different settings never mix. Shards are written
atomically (:mod:`agents.shards`), so an interrupted run (Ctrl-C, SIGTERM, ``kill -9``)
restarted with the same arguments loses and recomputes nothing.

Runs are flattened in C order over (w_k, w_theta, w_f, e_ref_j): run index
``r = ((i_k * n_w + i_theta) * n_w + i_f) * n_e + i_e``.

Execution: local multiprocessing (spawned workers, one core each, ``simulate_batch(...,
threads=1)``) by default; ``backend="ray"`` runs the same shard function as Ray tasks (Ray is
imported only then). Either way the driver alone writes shards, so workers need no shared disk.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import functools
import hashlib
import json
import math
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import numpy as np
import pandas as pd
import pyarrow as pa

import slip_env
from slip_env.model.options import DEFAULT_OPTIONS, STATUS_NAMES, ModelOptions
from slip_env.checks import check_range
from slip_env.model.participants import GaitStats, Participant, get_participant
from slip_env.measure import CADENCE_TOL_HZ, SPEED_TOL_MPS, STRIDE_TOL_M, match_error, speed_ok, within_tolerance
from slip_env.simulate import DURATION_RANGE, simulate_batch
from slip_env.strategy import E_REF_SPAN_J

from .shards import ShardStore, StoreLockedError, atomic_write_json

# Section 3.2.3 of the paper: weights 0.0 <= w <= 2.0 in steps of 0.1; E_ref every 1 J
# ("1 Nm") from E_min up to E_min + 300 J.
W_MAX = 2.0
DEFAULT_W_STEP = 0.1
DEFAULT_E_STEP_J = 1.0
DEFAULT_E_SPAN_J = E_REF_SPAN_J
DEFAULT_DURATION_S = 60.0
DEFAULT_SHARD_RUNS = 4096
MAX_RUNS = 10**10
BACKENDS = ("local", "ray")
SCHEMA_VERSION = 1

RAY_OBJECT_STORE_BYTES = 100 * 1024**2
"""Object store of the local Ray started by ``backend="ray"`` without an address (a shard
result is about 1 MB)."""

GRID_COLUMNS = ("run", "w_k", "w_theta", "w_f", "e_ref_j", "status", "stride_m", "stride_sd_m",
                "cadence_hz", "cadence_sd_hz", "speed_mps", "speed_sd_mps", "amplitude_mm",
                "amplitude_sd_mm", "settling_time_s", "settled", "n_steps")
"""Columns of a grid table. Units: weights dimensionless, J, m, steps/s (``cadence_hz``), m/s,
mm, s; ``status`` is one of ``slip_env.model.options.STATUS_NAMES``; ``n_steps`` counts the simulated
steps of the run (its cost). Means/SDs are over the last ``window_s`` (20 s) of the run."""


# --------------------------------------------------------------------------- axes
def _check_steps(w_step: float, e_step: float, e_span: float) -> tuple[float, float, float]:
    w_step = check_range("w_step", w_step, 0.0, W_MAX, False, True)
    e_step = check_range("e_step", e_step, 0.0, 1e5, False, True)
    e_span = check_range("e_span", e_span, 0.0, 1e5, True, True)
    return w_step, e_step, e_span


def _count(span: float, step: float) -> int:
    return int(math.floor(span / step + 1e-9)) + 1


def grid_axes(participant: str | Participant, w_step: float = DEFAULT_W_STEP, e_step: float = DEFAULT_E_STEP_J,
              e_span: float = DEFAULT_E_SPAN_J) -> tuple[np.ndarray, np.ndarray]:
    """The grid's axes: ``(w_values, e_values)``.

    ``w_values`` = 0, w_step, ... up to 2.0 (section 3.2.3; the same axis for w_k, w_theta and
    w_f); ``e_values`` (J) = E_min, E_min + e_step, ... up to E_min + e_span, with E_min the
    participant's ``e_min_j`` (Table 3). Defaults are the paper's: 21 weights and 301 energies.

    Args:
        w_step: weight step, (0, 2].
        e_step: energy step (J), > 0.
        e_span: energy span above E_min (J), >= 0.
    """
    p = get_participant(participant)
    w_step, e_step, e_span = _check_steps(w_step, e_step, e_span)
    n_w = _count(W_MAX, w_step)
    n_e = _count(e_span, e_step)
    if n_w**3 * n_e > MAX_RUNS:
        raise ValueError(f"grid of {n_w}^3 x {n_e} = {n_w**3 * n_e:,} runs is too large (max {MAX_RUNS:,}); "
                         "increase w_step or e_step")
    w = np.round(np.arange(n_w) * w_step, 10)
    e = np.round(p.e_min_j + np.arange(n_e) * e_step, 9)
    return w, e


# --------------------------------------------------------------------------- spec
CODE_FILES = ("model/kernel.py", "model/layout.py", "model/options.py", "simulate.py")
"""Simulator sources whose bytes enter a grid's signature (:func:`code_fingerprint`)."""


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """SHA-256 (first 16 hex digits) of the simulator sources that determine a run's result
    (:data:`CODE_FILES` of ``slip_env``). Any edit there starts a new grid instead of mixing
    results of two simulator versions; the old grid stays on disk."""
    h = hashlib.sha256()
    base = Path(slip_env.__file__).parent
    for name in CODE_FILES:
        h.update(name.encode() + b"\0" + (base / name).read_bytes())
    return h.hexdigest()[:16]


@dataclass(frozen=True)
class GridSpec:
    """Everything that defines one grid (and so its storage signature)."""

    participant: Participant
    w_step: float
    e_step: float
    e_span: float
    duration_s: float
    options: ModelOptions
    shard_runs: int
    w_values: np.ndarray = dataclasses.field(repr=False, compare=False)
    e_values: np.ndarray = dataclasses.field(repr=False, compare=False)

    @classmethod
    def build(cls, participant: str | Participant, w_step: float = DEFAULT_W_STEP,
              e_step: float = DEFAULT_E_STEP_J, e_span: float = DEFAULT_E_SPAN_J,
              duration_s: float = DEFAULT_DURATION_S, options: ModelOptions = DEFAULT_OPTIONS,
              shard_runs: int = DEFAULT_SHARD_RUNS) -> "GridSpec":
        p = get_participant(participant)
        w_step, e_step, e_span = _check_steps(w_step, e_step, e_span)
        duration_s = check_range("duration_s", duration_s, *DURATION_RANGE, False, True)
        if not isinstance(options, ModelOptions):
            raise ValueError(f"options must be a slip_env.model.options.ModelOptions, got {type(options).__name__}")
        if isinstance(shard_runs, bool) or not isinstance(shard_runs, (int, np.integer)) or not 1 <= shard_runs <= 10**7:
            raise ValueError(f"shard_runs must be an integer in [1, 10000000], got {shard_runs!r}")
        w, e = grid_axes(p, w_step, e_step, e_span)
        return cls(p, w_step, e_step, e_span, duration_s, options, int(shard_runs), w, e)

    @property
    def shape(self) -> tuple[int, int, int, int]:
        n_w = len(self.w_values)
        return (n_w, n_w, n_w, len(self.e_values))

    @property
    def n_runs(self) -> int:
        return int(np.prod(self.shape, dtype=np.int64))

    @property
    def n_shards(self) -> int:
        return -(-self.n_runs // self.shard_runs)

    def shard_range(self, i: int) -> tuple[int, int]:
        start = i * self.shard_runs
        return start, min(start + self.shard_runs, self.n_runs)

    def rows_of(self, i: int) -> int:
        a, b = self.shard_range(i)
        return b - a

    def signature(self) -> dict[str, Any]:
        return {
            "schema": SCHEMA_VERSION,
            "sliprun_version": slip_env.__version__,
            "code": code_fingerprint(),
            "participant": self.participant.to_toml_dict(),
            "w_step": self.w_step, "e_step_j": self.e_step, "e_span_j": self.e_span,
            "duration_s": self.duration_s,
            "options": dataclasses.asdict(self.options),
            "shard_runs": self.shard_runs,
        }

    def digest(self) -> str:
        text = json.dumps(self.signature(), sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    def dirname(self) -> str:
        return f"w{self.w_step:g}_e{self.e_step:g}_s{self.e_span:g}_d{self.duration_s:g}_{self.digest()}"

    def root(self, out_dir: str | Path) -> Path:
        return Path(out_dir) / self.participant.name / self.dirname()

    def manifest(self) -> dict[str, Any]:
        return {
            **self.signature(),
            "participant_name": self.participant.name,
            "e_min_j": self.participant.e_min_j,
            "shape": {"w_k": self.shape[0], "w_theta": self.shape[1], "w_f": self.shape[2], "e_ref_j": self.shape[3]},
            "w_values": self.w_values.tolist(),
            "e_values_j": [float(self.e_values[0]), float(self.e_values[-1])],
            "n_runs": self.n_runs, "n_shards": self.n_shards,
            "order": "C order over (w_k, w_theta, w_f, e_ref_j); run = ((i_k*n_w + i_theta)*n_w + i_f)*n_e + i_e",
            "columns": list(GRID_COLUMNS),
        }


def combos(w_values: np.ndarray, e_values: np.ndarray, start: int, stop: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Runs ``start..stop-1`` of the grid: ``(run index, weights (n, 3), e_ref_j (n,))``."""
    n_w, n_e = len(w_values), len(e_values)
    run = np.arange(start, stop, dtype=np.int64)
    i_k, i_th, i_f, i_e = np.unravel_index(run, (n_w, n_w, n_w, n_e))
    weights = np.stack([w_values[i_k], w_values[i_th], w_values[i_f]], axis=1)
    return run, weights, e_values[i_e]


# --------------------------------------------------------------------------- one shard
def run_shard(task: tuple) -> tuple[int, pa.Table, float]:
    """Simulate one shard; returns ``(shard index, table, wall seconds)``.

    ``task = (index, participant, w_values, e_values, start, stop, duration_s, options)``.
    Runs on one core (``simulate_batch(..., threads=1)``). Module-level so that both
    multiprocessing and Ray can ship it.
    """
    i, p, w_values, e_values, start, stop, duration_s, options = task
    t0 = time.perf_counter()
    run, weights, e_ref = combos(np.asarray(w_values), np.asarray(e_values), start, stop)
    out = simulate_batch(p, weights, e_ref, duration_s, options, threads=1)
    status = pd.Categorical(out["status_name"], categories=list(STATUS_NAMES))
    cols = {
        "run": run,
        "w_k": weights[:, 0], "w_theta": weights[:, 1], "w_f": weights[:, 2], "e_ref_j": e_ref,
        "status": pa.DictionaryArray.from_arrays(pa.array(status.codes.astype(np.int8)),
                                                 pa.array(list(STATUS_NAMES))),
        "stride_m": out["stride_m"], "stride_sd_m": out["stride_sd_m"],
        "cadence_hz": out["cadence_hz"], "cadence_sd_hz": out["cadence_sd_hz"],
        "speed_mps": out["speed_mps"], "speed_sd_mps": out["speed_sd_mps"],
        "amplitude_mm": out["amplitude_m"] * 1e3, "amplitude_sd_mm": out["amplitude_sd_m"] * 1e3,
        "settling_time_s": out["settling_time_s"], "settled": out["settled"] > 0.5,
        "n_steps": out["n_steps"].astype(np.int32),
    }
    table = pa.table({name: cols[name] for name in GRID_COLUMNS})
    return i, table, time.perf_counter() - t0


def _worker_init() -> None:
    # Ctrl-C goes to the whole process group: only the driver handles it (and stops workers).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # If the driver is killed outright (kill -9) nobody terminates the pool: exit as soon as
    # this process is re-parented, instead of lingering on a shared machine.
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="parent-watch").start()


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """Turn SIGTERM into KeyboardInterrupt in the main thread (restored on exit)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


# --------------------------------------------------------------------------- backends
def _iter_local(tasks: list[tuple], workers: int) -> Iterator[tuple[int, pa.Table, float]]:
    if workers == 1 or len(tasks) <= 1:
        for t in tasks:
            yield run_shard(t)
        return
    ctx = mp.get_context("spawn")  # numba's threading layer is not fork-safe
    with ctx.Pool(min(workers, len(tasks)), initializer=_worker_init) as pool:
        yield from pool.imap_unordered(run_shard, tasks, chunksize=1)
    # leaving the with-block (normally or by an exception) terminates the workers


def _import_ray(local: bool) -> Any:
    if local:
        # Keep a local Ray on loopback: with this set, Ray's node address is 127.0.0.1
        # (instead of the first routable interface) and all its servers bind there.
        os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")
    try:
        import ray
    except ImportError:
        raise ValueError("--backend ray needs Ray: pip install '.[ray]'") from None
    if local and os.environ.get("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER") == "0":
        from ray._private import ray_constants

        ray_constants.ENABLE_RAY_CLUSTER = False  # same effect if ray was imported earlier
    return ray


def _iter_ray(tasks: list[tuple], workers: int | None, address: str | None) -> Iterator[tuple[int, pa.Table, float]]:
    ray = _import_ray(address is None)
    started = False
    if not ray.is_initialized():
        if address is None:
            ray.init(address="local", num_cpus=workers or os.cpu_count(), include_dashboard=False,
                     object_store_memory=RAY_OBJECT_STORE_BYTES, _node_ip_address="127.0.0.1",
                     log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
        started = True
        if threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGTERM, _raise_interrupt)  # ray.init installs its own
    pending: dict[Any, int] = {}
    try:
        remote = ray.remote(num_cpus=1, max_retries=3)(run_shard)
        cpus = int(ray.cluster_resources().get("CPU", 1))
        cap = 2 * (workers or cpus)
        queue = iter(tasks)
        for t in queue:
            pending[remote.remote(t)] = t[0]
            if len(pending) >= cap:
                break
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            ref = ready[0]
            pending.pop(ref)
            result = ray.get(ref)
            nxt = next(queue, None)
            if nxt is not None:
                pending[remote.remote(nxt)] = nxt[0]
            yield result
    finally:
        for ref in pending:
            with contextlib.suppress(Exception):
                ray.cancel(ref, force=True)
        if started:
            ray.shutdown()


# --------------------------------------------------------------------------- run / load
def _check_backend(backend: str, workers: int | None, address: str | None) -> int | None:
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}; got {backend!r}")
    if workers is not None:
        if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
        workers = int(workers)
    if address is not None and backend != "ray":
        raise ValueError("address is only used with backend='ray'")
    return workers


def default_workers() -> int:
    """Cores available to this process."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover (not Linux)
        return os.cpu_count() or 1


def run_grid(participant: str | Participant, out_dir: str | Path = "grid_out", w_step: float = DEFAULT_W_STEP,
             e_step: float = DEFAULT_E_STEP_J, e_span: float = DEFAULT_E_SPAN_J, workers: int | None = None,
             backend: str = "local", address: str | None = None, progress: bool = True,
             duration_s: float = DEFAULT_DURATION_S, options: ModelOptions = DEFAULT_OPTIONS,
             shard_runs: int = DEFAULT_SHARD_RUNS) -> pd.DataFrame:
    """Run (or resume) a grid and return every run as a DataFrame (columns :data:`GRID_COLUMNS`).

    Args:
        participant: ``"P1"``..``"P4"``, a TOML path or a :class:`Participant`.
        out_dir: root of the store; shards go to ``out_dir/<participant>/<signature>/``.
        w_step, e_step, e_span: grid axes (:func:`grid_axes`); defaults are the paper's.
        workers: parallel workers (default: the cores available; with Ray: the cluster's CPUs).
        backend: ``"local"`` (multiprocessing) or ``"ray"``.
        address: Ray cluster address for ``backend="ray"`` (default: start a local Ray on loopback).
        progress: show a tqdm progress bar (runs, with ETA) on stderr.
        duration_s: simulated time per run (s), (0, 3600].
        options: modelling options (:class:`slip_env.model.options.ModelOptions`).
        shard_runs: runs per shard (part of the signature).

    Interrupting (Ctrl-C, SIGTERM) raises ``KeyboardInterrupt`` after the workers are
    stopped; every shard finished before that is on disk and is not recomputed on restart.
    Raises ``ValueError`` on bad arguments and :class:`agents.shards.StoreLockedError` if
    another process is writing the same grid.
    """
    spec = GridSpec.build(participant, w_step, e_step, e_span, duration_s, options, shard_runs)
    workers = _check_backend(backend, workers, address)
    root = spec.root(out_dir)
    store = ShardStore(root, spec.n_shards, spec.rows_of)
    with _sigterm_as_interrupt(), store:
        manifest = spec.manifest()
        if store.manifest_path.exists():
            old = json.loads(store.manifest_path.read_text())
            if {k: old.get(k) for k in spec.signature()} != json.loads(json.dumps(spec.signature(), default=str)):
                raise ValueError(f"{root} holds a different grid (manifest mismatch); remove it or change --out")
        else:
            atomic_write_json(store.manifest_path, manifest)
        done = store.finished()
        todo = [i for i in range(spec.n_shards) if i not in done]
        session = {"session": uuid.uuid4().hex[:12], "pid": os.getpid(),
                   "started": time.strftime("%Y-%m-%dT%H:%M:%S"), "backend": backend}
        tasks = []
        for i in todo:
            a, b = spec.shard_range(i)
            tasks.append((i, spec.participant, spec.w_values, spec.e_values, a, b, spec.duration_s, spec.options))
        n_workers = workers or (None if backend == "ray" else default_workers())
        bar = _progress_bar(spec, sum(spec.rows_of(i) for i in done), progress)
        t0 = time.perf_counter()
        n_new = 0
        try:
            if tasks:
                it = _iter_local(tasks, n_workers) if backend == "local" else _iter_ray(tasks, n_workers, address)
                with contextlib.closing(it), open(root / "log.jsonl", "a") as log:
                    for i, table, wall in it:
                        store.write(i, table)
                        n_new += 1
                        log.write(json.dumps({**session, "shard": i, "rows": table.num_rows,
                                              "steps": int(np.sum(table.column("n_steps").to_numpy())),
                                              "wall_s": round(wall, 4)}) + "\n")
                        log.flush()
                        if bar is not None:
                            bar.update(table.num_rows)
        finally:
            if bar is not None:
                bar.close()
        df = store.read()
        if not store.complete_path.exists() or n_new:
            atomic_write_json(store.complete_path, {
                "n_runs": spec.n_runs, "n_shards": spec.n_shards,
                "status_counts": status_counts(df), "total_steps": int(df["n_steps"].sum()),
                "last_session": {**session, "shards_computed": n_new, "wall_s": round(time.perf_counter() - t0, 3),
                                 "workers": n_workers},
            })
    return df


def _progress_bar(spec: GridSpec, initial: int, enabled: bool) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=spec.n_runs, initial=initial, unit="run", unit_scale=True, dynamic_ncols=True,
                desc=f"grid {spec.participant.name}", mininterval=0.5, smoothing=0.05)


def grid_dir(out_dir: str | Path, participant: str | Participant, w_step: float = DEFAULT_W_STEP,
             e_step: float = DEFAULT_E_STEP_J, e_span: float = DEFAULT_E_SPAN_J,
             duration_s: float = DEFAULT_DURATION_S, options: ModelOptions = DEFAULT_OPTIONS,
             shard_runs: int = DEFAULT_SHARD_RUNS) -> Path:
    """Directory in which :func:`run_grid` stores that grid."""
    return GridSpec.build(participant, w_step, e_step, e_span, duration_s, options, shard_runs).root(out_dir)


def load_grid(out_dir: str | Path, participant: str | Participant, w_step: float = DEFAULT_W_STEP,
              e_step: float = DEFAULT_E_STEP_J, e_span: float = DEFAULT_E_SPAN_J,
              duration_s: float = DEFAULT_DURATION_S, options: ModelOptions = DEFAULT_OPTIONS,
              shard_runs: int = DEFAULT_SHARD_RUNS) -> pd.DataFrame | None:
    """The stored grid as a DataFrame, or ``None`` unless every shard of it is finished."""
    spec = GridSpec.build(participant, w_step, e_step, e_span, duration_s, options, shard_runs)
    store = ShardStore(spec.root(out_dir), spec.n_shards, spec.rows_of)
    if not store.manifest_path.exists() or len(store.finished()) != spec.n_shards:
        return None
    return store.read()


def find_complete_grids(out_dir: str | Path, participant: str | Participant) -> list[dict[str, Any]]:
    """Manifests of the complete grids stored for a participant, plus ``"path"`` and
    ``"current_code"`` (made by the simulator sources as they are now, see
    :func:`code_fingerprint`); current ones first, then the largest first. Read one with
    ``ShardStore``/``pandas.read_parquet`` or, if current, :func:`load_grid` with its settings."""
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
                found.append({**m, "path": str(d), "current_code": m.get("code") == code_fingerprint()})
    return sorted(found, key=lambda m: (not m["current_code"], -m["n_runs"]))


# --------------------------------------------------------------------------- best match
def status_counts(df: pd.DataFrame) -> dict[str, int]:
    """Runs per status (every name of ``STATUS_NAMES``, zeros included)."""
    counts = df["status"].astype(str).value_counts()
    return {name: int(counts.get(name, 0)) for name in STATUS_NAMES}


def _targets(t: Any) -> tuple[float, float, float, float | None]:
    """(stride_m, cadence_hz, v_ref_mps, amplitude_mm or None) from a participant, GaitStats or mapping."""
    if isinstance(t, (str, Participant)):
        p = get_participant(t)
        g = p.targets()
        return g.stride_m, g.cadence_hz, p.v_ref_mps, g.amplitude_mm
    if isinstance(t, GaitStats):
        return t.stride_m, t.cadence_hz, slip_env.model.participants.V_REF_MPS, t.amplitude_mm
    if isinstance(t, Mapping):
        try:
            return (float(t["stride_m"]), float(t["cadence_hz"]),
                    float(t.get("v_ref_mps", slip_env.model.participants.V_REF_MPS)),
                    None if t.get("amplitude_mm") is None else float(t["amplitude_mm"]))
        except KeyError as e:
            raise ValueError(f"targets need stride_m and cadence_hz (and optionally v_ref_mps); missing {e}") from None
    raise ValueError(f"targets must be a participant, GaitStats or mapping, got {type(t).__name__}")


def speed_objective(df: pd.DataFrame, v_ref_mps: float, speed_tol_mps: float = SPEED_TOL_MPS,
                    require_settled: bool = True) -> np.ndarray:
    """Mask of the runs that meet the speed objective: ``status == "ok"`` (no fall), ``settled``
    (unless ``require_settled=False``) and ``|speed_mps - v_ref| <= speed_tol_mps``."""
    tol = check_range("speed_tol_mps", speed_tol_mps, 0.0, 10.0, True, True)
    m = (df["status"].astype(str) == "ok").to_numpy() & speed_ok(df["speed_mps"].to_numpy(), v_ref_mps, tol)
    if require_settled:
        m &= df["settled"].to_numpy(dtype=bool)
    return m


def best_match(df: pd.DataFrame, participant_or_targets: Any, speed_tol_mps: float = SPEED_TOL_MPS,
               require_settled: bool = True) -> dict[str, Any]:
    """The grid's best match to the experiment (the paper's Table 4 choice, section 3.2.3).

    Criterion (docs/GRID.md):

    1. speed objective met (:func:`speed_objective`): ``status == "ok"`` (no fall in 60 s),
       ``settled`` (steady state reached within the run, ``slip_env.model.kernel.summarize``) and
       ``|speed_mps - v_ref| <= speed_tol_mps`` (default 0.002 m/s; mean over the last 20 s);
    2. among those, the smallest :func:`slip_env.measure.match_error`, i.e. the root of the summed squared
       *relative* errors of stride and cadence against the experimental means (Table 5).
       Relative errors make the two terms commensurable without a tuning constant;
       ties go to the lowest run index.

    Returns a dict: ``run, weights, w_k, w_theta, w_f, e_ref_j, status, stride_m, cadence_hz,
    speed_mps, amplitude_mm, settling_time_s, settled, stride_error_m, cadence_error_hz,
    amplitude_error_mm`` (errors = simulation - experiment), ``match_error``, ``n_runs``,
    ``n_ok``, ``n_speed_ok``, ``speed_tol_mps``, ``target``. Raises ``ValueError`` if no run
    meets the speed objective.
    """
    s_t, c_t, v_ref, a_t = _targets(participant_or_targets)
    tol = check_range("speed_tol_mps", speed_tol_mps, 0.0, 10.0, True, True)
    ok = (df["status"].astype(str) == "ok").to_numpy()
    speed_ok = speed_objective(df, v_ref, tol, require_settled)
    if not speed_ok.any():
        raise ValueError(f"no run meets the speed objective (status ok{', settled' if require_settled else ''} and "
                         f"|speed - {v_ref}| <= {tol} m/s) among {len(df)} runs ({int(ok.sum())} ok)")
    cand = df[speed_ok]
    err = match_error(cand["stride_m"].to_numpy(), cand["cadence_hz"].to_numpy(), s_t, c_t)
    order = np.lexsort((cand["run"].to_numpy() if "run" in cand else np.arange(len(cand)), err))
    row = cand.iloc[order[0]]
    w = (float(row["w_k"]), float(row["w_theta"]), float(row["w_f"]))
    out = {
        "run": int(row["run"]) if "run" in row else int(cand.index[order[0]]),
        "weights": w, "w_k": w[0], "w_theta": w[1], "w_f": w[2], "e_ref_j": float(row["e_ref_j"]),
        "status": str(row["status"]),
        "stride_m": float(row["stride_m"]), "cadence_hz": float(row["cadence_hz"]),
        "speed_mps": float(row["speed_mps"]), "amplitude_mm": float(row["amplitude_mm"]),
        "settling_time_s": float(row["settling_time_s"]), "settled": bool(row["settled"]),
        "stride_error_m": float(row["stride_m"]) - s_t, "cadence_error_hz": float(row["cadence_hz"]) - c_t,
        "amplitude_error_mm": None if a_t is None else float(row["amplitude_mm"]) - a_t,
        "match_error": float(err[order[0]]),
        "n_runs": int(len(df)), "n_ok": int(ok.sum()), "n_speed_ok": int(speed_ok.sum()),
        "speed_tol_mps": tol, "require_settled": bool(require_settled),
        "target": {"stride_m": s_t, "cadence_hz": c_t, "v_ref_mps": v_ref, "amplitude_mm": a_t},
    }
    return out


def nearest_table4(best: Mapping[str, Any], participant: str | Participant) -> dict[str, Any]:
    """How a result compares with the paper's Table 4 rows.

    E_ref is compared as the energy above each runner's own E_min (Table 3), since E_min
    differs by up to 240 J between participants. ``"own"``: the difference to the
    participant's own Table 4 row; ``"nearest"``: the row (of any participant) with the
    smallest max-norm weight difference, then the smallest |E_ref - E_min| difference.
    """
    p = get_participant(participant)
    above = float(best["e_ref_j"]) - p.e_min_j
    rows = []
    for name, q in slip_env.PARTICIPANTS.items():
        dw = np.subtract(best["weights"], q.table4_weights)
        rows.append({"participant": name, "table4_weights": q.table4_weights, "table4_e_ref_j": q.table4_e_ref_j,
                     "table4_e_above_min_j": q.table4_e_ref_j - q.e_min_j,
                     "weight_diff": [round(float(x), 6) for x in dw],
                     "max_weight_diff": round(float(np.abs(dw).max()), 6),
                     "e_above_min_diff_j": round(above - (q.table4_e_ref_j - q.e_min_j), 6)})
    own = next((r for r in rows if r["participant"] == p.name), None)
    rows.sort(key=lambda r: (r["max_weight_diff"], abs(r["e_above_min_diff_j"])))
    return {"e_above_min_j": above, "own": own, "nearest": rows[0], "all": rows}


def within_target(df: pd.DataFrame, participant_or_targets: Any, stride_tol_m: float = STRIDE_TOL_M,
                  cadence_tol_hz: float = CADENCE_TOL_HZ, speed_tol_mps: float = SPEED_TOL_MPS) -> np.ndarray:
    """Mask of the runs that meet the speed objective and the issue's accuracy target
    (|stride error| <= 2 mm and |cadence error| <= 0.01 steps/s by default)."""
    s_t, c_t, v_ref, _ = _targets(participant_or_targets)
    ok = speed_objective(df, v_ref, speed_tol_mps)
    return ok & within_tolerance(df["stride_m"].to_numpy() - s_t, df["cadence_hz"].to_numpy() - c_t, stride_tol_m,
                                 cadence_tol_hz)


# --------------------------------------------------------------------------- CLI
class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def _build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="python -m agents.grid", description=__doc__.split("\n\n")[0],
                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--participant", required=True, help="P1..P4 or a participant TOML file")
    ap.add_argument("--w-step", type=float, default=DEFAULT_W_STEP, help="weight step, (0, 2] (default 0.1)")
    ap.add_argument("--e-step", type=float, default=DEFAULT_E_STEP_J, help="E_ref step in J, > 0 (default 1)")
    ap.add_argument("--e-span", type=float, default=DEFAULT_E_SPAN_J,
                    help="E_ref span above E_min in J, >= 0 (default 300)")
    ap.add_argument("--duration", type=float, default=DEFAULT_DURATION_S, help="seconds per run (default 60)")
    ap.add_argument("--workers", type=int, default=None, help="parallel workers, >= 1 (default: cores)")
    ap.add_argument("--backend", choices=BACKENDS, default="local")
    ap.add_argument("--address", default=None, help="Ray cluster address (--backend ray; default: local Ray)")
    ap.add_argument("--out", default="grid_out", help="output root (default grid_out/)")
    ap.add_argument("--shard-runs", type=int, default=DEFAULT_SHARD_RUNS, help="runs per shard (default 4096)")
    ap.add_argument("--speed-tol", type=float, default=SPEED_TOL_MPS, help="speed objective in m/s (default 0.002)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--json", default=None, help="also write the summary (counts, best match) to this JSON file")
    return ap


def summarize_grid(df: pd.DataFrame, participant: str | Participant, speed_tol_mps: float = SPEED_TOL_MPS) -> dict[str, Any]:
    """Counts per status, total simulated steps, best match and nearest Table 4 row."""
    p = get_participant(participant)
    out: dict[str, Any] = {"participant": p.name, "n_runs": int(len(df)), "status_counts": status_counts(df),
                           "total_steps": int(df["n_steps"].sum())}
    try:
        best = best_match(df, p, speed_tol_mps)
    except ValueError as e:
        out["best"] = None
        out["best_error"] = str(e)
        return out
    out["best"] = best
    out["table4"] = nearest_table4(best, p)
    hit = within_target(df, p, speed_tol_mps=speed_tol_mps)
    out["n_within_target"] = int(hit.sum())
    if hit.any():
        sub = df[hit]
        out["within_target_ranges"] = {c: [float(sub[c].min()), float(sub[c].max())]
                                       for c in ("w_k", "w_theta", "w_f", "e_ref_j")}
    t4 = df[np.isclose(df["w_k"], p.table4_weights[0]) & np.isclose(df["w_theta"], p.table4_weights[1])
            & np.isclose(df["w_f"], p.table4_weights[2]) & np.isclose(df["e_ref_j"], p.table4_e_ref_j)]
    if len(t4):
        r = t4.iloc[0]
        out["table4_run"] = {k: (str(r[k]) if k == "status" else float(r[k]))
                             for k in ("status", "stride_m", "cadence_hz", "speed_mps", "amplitude_mm")}
    return out


def _print_summary(s: dict[str, Any], wall_s: float, root: Path) -> None:
    print(f"grid {s['participant']}: {s['n_runs']:,} runs, {s['total_steps']:,} simulated steps, "
          f"wall {wall_s:.1f} s, stored in {root}")
    print("status: " + ", ".join(f"{k} {v:,}" for k, v in s["status_counts"].items()))
    b = s.get("best")
    if b is None:
        print(f"best match: none ({s.get('best_error')})")
        return
    print(f"best match (run {b['run']}): w = ({b['w_k']:g}, {b['w_theta']:g}, {b['w_f']:g}), "
          f"E_ref = {b['e_ref_j']:g} J -> stride {b['stride_m']:.4f} m, cadence {b['cadence_hz']:.4f} steps/s, "
          f"speed {b['speed_mps']:.4f} m/s, amplitude {b['amplitude_mm']:.1f} mm, settling {b['settling_time_s']:.1f} s")
    print(f"vs experiment (Table 5): stride error {b['stride_error_m'] * 1e3:+.2f} mm, cadence error "
          f"{b['cadence_error_hz']:+.4f} steps/s, amplitude error {b['amplitude_error_mm']:+.1f} mm "
          f"({b['n_speed_ok']:,} of {b['n_ok']:,} ok runs are settled with |speed - v_ref| <= {b['speed_tol_mps']:g} m/s)")
    t4 = s["table4"]
    o, n = t4["own"], t4["nearest"]
    print(f"vs its Table 4 row w = {o['table4_weights']}, E_ref = {o['table4_e_ref_j']:g} J: weight diff "
          f"{tuple(o['weight_diff'])}, E_ref diff {o['e_above_min_diff_j']:+g} J; nearest Table 4 row by weights: "
          f"{n['participant']} w = {n['table4_weights']} (max weight diff {n['max_weight_diff']:g}, "
          f"E_ref - E_min diff {n['e_above_min_diff_j']:+g} J)")
    print(f"runs within the target (|stride err| <= 2 mm, |cadence err| <= 0.01 steps/s, speed objective): "
          f"{s['n_within_target']:,}" + (f"; their ranges: {s['within_target_ranges']}" if s["n_within_target"] else ""))
    if "table4_run" in s:
        r = s["table4_run"]
        print(f"this participant's Table 4 setting in the grid: {r['status']}, stride {r['stride_m']:.4f} m, "
              f"cadence {r['cadence_hz']:.4f} steps/s, speed {r['speed_mps']:.4f} m/s")


def main(argv: Sequence[str] | None = None) -> int:
    ap = _build_parser()
    args = ap.parse_args(argv)
    try:
        spec = GridSpec.build(args.participant, args.w_step, args.e_step, args.e_span, args.duration,
                              DEFAULT_OPTIONS, args.shard_runs)
        _check_backend(args.backend, args.workers, args.address)
        check_range("speed_tol", args.speed_tol, 0.0, 10.0, True, True)
    except ValueError as e:
        ap.error(str(e))
    root = spec.root(args.out)
    t0 = time.perf_counter()
    try:
        df = run_grid(spec.participant, args.out, args.w_step, args.e_step, args.e_span, args.workers,
                      args.backend, args.address, not args.no_progress, args.duration, DEFAULT_OPTIONS,
                      args.shard_runs)
    except KeyboardInterrupt:
        store = ShardStore(root, spec.n_shards, spec.rows_of)
        n = len(store.finished(verify=False))
        print(f"interrupted: {n} of {spec.n_shards} shards are stored in {root}; run the same command to resume",
              file=sys.stderr)
        return 130
    except StoreLockedError as e:
        print(f"{ap.prog}: error: {e}", file=sys.stderr)
        return 1
    except ValueError as e:
        ap.error(str(e))
    wall = time.perf_counter() - t0
    s = summarize_grid(df, spec.participant, args.speed_tol)
    _print_summary(s, wall, root)
    if args.json:
        Path(args.json).write_text(json.dumps({**s, "wall_s": wall, "path": str(root)}, indent=2, default=str) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
