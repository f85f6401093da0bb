"""Running a grid: one shard per task, in this process over numba threads, on local worker
processes or on Ray, written by the driver alone into the crash-safe store and resumable after any interruption
(:func:`slip_env.sweep.run_sweep`: the grid gives it its manifest, the computation of its shards
and its running summary)."""

from __future__ import annotations

import concurrent.futures
import contextlib
import functools
import importlib.util
import multiprocessing as mp
import os
import queue
import signal
import socket
import threading
import time
import uuid
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import pandas as pd
import pyarrow as pa

import slip_env
from slip_env.checks import check_choice, check_int, one_line
from slip_env.measure import DEFAULT_MATCH, SPEED_TOL_MPS
from slip_env.model.options import STATUS_NAMES, ModelOptions
from slip_env.model import kernel
from slip_env.model.participants import Participant
from slip_env.simulate import check_threads, simulate_batch

from .select import BestMatch, GridReducer, GridSummary, reducer_columns
from .spec import GridSpec, as_spec, code_fingerprint, combos, grid_columns, weight_columns
from .stored import grid_store, load_grid
from slip_env.sweep.run import ShardResult, raise_interrupt, run_sweep
from slip_env.sweep.store import ShardWarning

BACKENDS = ("local", "processes", "ray")
"""Where the shards run: this process (one shard at a time over ``workers`` numba threads), local
worker processes (one shard each, one thread), or Ray tasks."""

RAY_OBJECT_STORE_BYTES = 100 * 1024**2
"""Object store of the local Ray started by ``backend="ray"`` without an address (a shard
result is about 1 MB)."""


# --------------------------------------------------------------------------- one shard
@dataclass(frozen=True)
class ShardTask:
    """One shard's work: runs ``start..stop-1`` of the grid with these axes (picklable, so that
    multiprocessing and Ray can ship it)."""

    index: int
    participant: Participant
    w_values: np.ndarray
    e_values: np.ndarray
    start: int
    stop: int
    duration_s: float
    options: ModelOptions
    code: str = ""
    """The driver's :func:`agents.grid.spec.code_fingerprint` ("": not checked)."""

    @classmethod
    def of(cls, spec: GridSpec, i: int) -> "ShardTask":
        a, b = spec.shard_range(i)
        return cls(i, spec.participant, spec.w_values, spec.e_values, a, b, spec.duration_s, spec.options,
                   code_fingerprint())


class CodeMismatchError(ValueError):
    """A worker's simulator sources differ from the driver's (their results would not belong
    to the grid's signature)."""


def run_shard(task: ShardTask, threads: int = 1, *, stop: threading.Event | None = None) -> tuple[int, pa.Table, float]:
    """Simulate one shard on ``threads`` numba threads (``simulate_batch(..., threads=threads)``:
    the runs are independent, so the rows are the same bits for any thread count); returns
    ``(shard index, table, wall seconds)``. Raises :class:`CodeMismatchError` if this process's
    simulator sources are not the driver's (``task.code``), e.g. a cluster node with another
    version installed."""
    if task.code and task.code != code_fingerprint():
        raise CodeMismatchError(f"this worker's simulator code ({code_fingerprint()}, slip_env in "
                                f"{Path(slip_env.__file__).parent}) differs from the driver's ({task.code}); "
                                "install the same sliprun on every node")
    t0 = time.perf_counter()
    wcols = weight_columns(task.options)
    run, weights, e_ref = combos(np.asarray(task.w_values), np.asarray(task.e_values), task.start, task.stop,
                                 len(wcols))
    out = simulate_batch(task.participant, weights, e_ref, duration_s=task.duration_s, options=task.options,
                         threads=threads, stop=stop)
    status = pd.Categorical(out["status_name"], categories=list(STATUS_NAMES))
    cols = {
        "run": run,
        **{c: weights[:, j] for j, c in enumerate(wcols)}, "e_ref_j": e_ref,
        "status": pa.DictionaryArray.from_arrays(pa.array(status.codes.astype(np.int8)),
                                                 pa.array(list(STATUS_NAMES))),
        "stride_m": out["stride_m"], "stride_sd_m": out["stride_sd_m"],
        "cadence_hz": out["cadence_hz"], "cadence_sd_hz": out["cadence_sd_hz"],
        "speed_mps": out["speed_mps"], "speed_sd_mps": out["speed_sd_mps"],
        "amplitude_mm": out["amplitude_m"] * 1e3, "amplitude_sd_mm": out["amplitude_sd_m"] * 1e3,
        "settling_time_s": out["settling_time_s"], "settled": out["settled"] > 0.5,
        "n_steps": out["n_steps"].astype(np.int32),
    }
    table = pa.table({name: cols[name] for name in grid_columns(wcols)})
    return task.index, table, time.perf_counter() - t0


def timed_shard(task: ShardTask, threads: int = 1) -> tuple[int, pa.Table, float, float]:
    """:func:`run_shard` plus the CPU seconds this process spent on it (``time.process_time``;
    with one numba thread, less than the wall time when the core was shared with other work)."""
    c0 = time.process_time()
    i, table, wall = run_shard(task, threads)
    return i, table, wall, time.process_time() - c0


def worker_init() -> None:
    # Ctrl-C goes to the whole process group: only the driver handles it (and stops workers).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    kernel.COMPILE_NOTICE.enabled = False  # (the driver says it once, for every worker)
    # If the driver is killed outright (kill -9) nobody terminates the pool: exit as soon as
    # this process is re-parented, instead of lingering on a shared machine.
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="parent-watch").start()


# --------------------------------------------------------------------------- backends
LOCAL_IN_FLIGHT_PER_WORKER = 2
"""Shards submitted to the local pool per worker and not yet consumed by the driver: enough to
keep every worker busy while the driver writes, and a bound on the results waiting in memory
(``imap_unordered`` queued every shard and kept every result the driver had not taken yet)."""


def _iter_local(tasks: list[ShardTask], workers: int) -> Iterator[ShardResult]:
    """``backend="local"``: every shard in this process, one after the other, each over ``workers``
    numba threads (no process imports the stack a second time). The next shard is computed on a
    helper thread while the driver stores the one before (the kernel releases the GIL), so the
    set-up, encoding and ``fsync`` of a shard overlap the next shard's batch; when the driver stops
    (Ctrl-C, an error), the shard in flight is stopped within one running step and dropped."""
    if not tasks:
        return
    stop = threading.Event()

    def compute(t: ShardTask) -> tuple[int, pa.Table, float, float]:
        c0 = time.process_time()
        i, table, wall = run_shard(t, workers, stop=stop)
        return i, table, wall, time.process_time() - c0  # (the whole process's CPU meanwhile)

    with concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="grid-shard") as ex:
        try:
            ahead = ex.submit(compute, tasks[0])
            for nxt in [*tasks[1:], None]:
                result = ahead.result()
                if nxt is not None:
                    ahead = ex.submit(compute, nxt)
                yield (*result, None)
        finally:
            stop.set()  # a shard still in flight stops at once; the pool's exit waits for it


def _iter_processes(tasks: list[ShardTask], workers: int) -> Iterator[ShardResult]:
    """``backend="processes"``: a pool of ``workers`` processes, one shard and one thread each."""
    if workers == 1 or len(tasks) <= 1:
        for t in tasks:
            yield (*timed_shard(t), None)
        return
    kernel.COMPILE_NOTICE.before(kernel.run_batch)  # (once here, not once per worker)
    ctx = mp.get_context("spawn")  # numba's threading layer is not fork-safe
    done: queue.SimpleQueue = queue.SimpleQueue()
    todo = iter(tasks)
    with ctx.Pool(min(workers, len(tasks)), initializer=worker_init) as pool:
        pending = 0

        def submit() -> None:
            nonlocal pending
            t = next(todo, None)
            if t is not None:
                pool.apply_async(timed_shard, (t,), callback=done.put,
                                 error_callback=lambda e: done.put(_ShardFailed(e)))
                pending += 1

        for _ in range(LOCAL_IN_FLIGHT_PER_WORKER * workers):
            submit()
        while pending:
            try:
                result = done.get(timeout=1.0)
            except queue.Empty:
                continue
            pending -= 1
            if isinstance(result, _ShardFailed):
                raise result.error
            submit()
            yield (*result, None)
    # leaving the with-block (normally or by an exception) terminates the workers


@dataclass(frozen=True)
class _ShardFailed:
    error: BaseException


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise ValueError("--backend ray needs Ray: pip install '.[ray]'") from None
    return ray


RAY_LOOPBACK_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
"""Ray's switch for clusters ("0": node address 127.0.0.1, every server bound there, as Ray
does on Windows and macOS); read by Ray at import (``ray_constants.ENABLE_RAY_CLUSTER``) and
by the processes a local Ray starts."""


@contextlib.contextmanager
def _ray_on_loopback() -> Iterator[None]:
    """While a private local Ray starts and runs, keep it on loopback: Ray's node address is
    127.0.0.1 (instead of the first routable interface) and all its servers bind there. Both
    :data:`RAY_LOOPBACK_ENV` and Ray's flag are restored on exit, so that a cluster driven later
    from this process (or a ``ray start`` it launches) is not confined to loopback; a value of
    :data:`RAY_LOOPBACK_ENV` set by the user is left as it is."""
    from ray._private import ray_constants

    old_env, old_flag = os.environ.get(RAY_LOOPBACK_ENV), ray_constants.ENABLE_RAY_CLUSTER
    if old_env is None:
        os.environ[RAY_LOOPBACK_ENV] = "0"
    if os.environ[RAY_LOOPBACK_ENV] == "0":
        ray_constants.ENABLE_RAY_CLUSTER = False  # Ray read the variable at import
    try:
        yield
    finally:
        if old_env is None:
            os.environ.pop(RAY_LOOPBACK_ENV, None)
        ray_constants.ENABLE_RAY_CLUSTER = old_flag


RAY_TASK_RETRIES = 3
"""Ray's own retries of a shard task whose worker or node died (``max_retries``; also what
lineage reconstruction of a result lost with its node may use)."""

RAY_RESUBMITS = 3
"""Further submissions of a shard by the driver after Ray gave up on it (its retries spent)."""

RAY_NO_CPU_TIMEOUT_S = 120.0
"""How long the driver waits with shards pending and no CPU left in the cluster before it gives
up (:class:`ClusterLostError`); the shards finished until then are stored."""

RAY_WAIT_S = 10.0
"""How long the driver waits for a shard result before it checks that the cluster still has
a CPU."""

RAY_LOGGING_LEVEL = "WARNING"
"""Ray's own log level in the driver: its INFO lines on stderr ("Connecting to existing Ray
cluster ...") would break the one-line error contract."""

RAY_ADDRESS_TIMEOUT_S = 5.0
"""How long :func:`check_ray_address` tries to reach the cluster's GCS port."""


class ClusterLostError(RuntimeError):
    """The Ray cluster can no longer run the grid (no CPU left, or a shard failed too often);
    every shard finished before is stored, and the same command resumes."""


def check_ray_address(address: str) -> str:
    """``address`` if it is ``auto`` or ``[ray://]host:port`` and, for the latter, a TCP
    connection to it opens within :data:`RAY_ADDRESS_TIMEOUT_S` (else ValueError, one line):
    ``ray.init`` would otherwise wait minutes for a cluster that is not there."""
    if address == "auto":
        return address
    hostport = address[len("ray://"):] if address.startswith("ray://") else address
    host, sep, port = hostport.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"address must be host:port (the head's GCS port, e.g. 10.0.0.1:6379), ray://host:port "
                         f"or auto; got {address!r}")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=RAY_ADDRESS_TIMEOUT_S).close()
    except OSError as e:
        raise ValueError(f"address {address!r}: no Ray cluster answers there ({e.strerror or e}); start it with "
                         "ray start --head (docs/GRID.md)") from None
    return address


def _ray_shard(task: ShardTask) -> tuple[int, pa.Table, float, float, str]:
    """:func:`timed_shard` as a Ray task: also returns the node's IP (for the log)."""
    import ray

    return (*timed_shard(task), ray.util.get_node_ip_address())


def _iter_ray(tasks: list[ShardTask], workers: int | None, address: str | None) -> Iterator[ShardResult]:
    """Run the shards as Ray tasks; yield each shard's result once, in completion order.

    Faults: a task whose worker or node dies is retried by Ray (:data:`RAY_TASK_RETRIES`), a
    result lost with its node is reconstructed by Ray, and a shard Ray gives up on is submitted
    again by the driver (:data:`RAY_RESUBMITS`). The driver is the only writer and yields a shard
    at most once (a second result for a stored shard is dropped), so every shard is stored
    exactly once. Up to 2 x (workers or the cluster's CPUs now) tasks are in flight, so nodes that
    join mid-grid get work and a lost node's share moves to the others.
    """
    ray = _import_ray()
    with contextlib.ExitStack() as session:
        if not ray.is_initialized():
            if address is None:
                session.enter_context(_ray_on_loopback())
                ray.init(address="local", num_cpus=workers or os.cpu_count(), include_dashboard=False,
                         object_store_memory=RAY_OBJECT_STORE_BYTES, _node_ip_address="127.0.0.1",
                         log_to_driver=False, logging_level=RAY_LOGGING_LEVEL)
            else:
                ray.init(address=address, log_to_driver=False, logging_level=RAY_LOGGING_LEVEL)
            session.callback(ray.shutdown)  # before _ray_on_loopback's restore
            if threading.current_thread() is threading.main_thread():
                signal.signal(signal.SIGTERM, raise_interrupt)  # ray.init installs its own
        yield from _ray_results(ray, tasks, workers)


def _ray_results(ray: Any, tasks: list[ShardTask], workers: int | None) -> Iterator[ShardResult]:
    """:func:`_iter_ray`'s scheduling on an initialised Ray: submit, collect, resubmit."""
    retryable = (ray.exceptions.WorkerCrashedError, ray.exceptions.NodeDiedError, ray.exceptions.ObjectLostError,
                 ray.exceptions.OutOfMemoryError)
    remote = ray.remote(num_cpus=1, max_retries=RAY_TASK_RETRIES, retry_exceptions=False)(_ray_shard)
    pending: dict[Any, ShardTask] = {}
    submissions: dict[int, int] = {}
    yielded: set[int] = set()
    queue = list(reversed(tasks))  # pop() takes them in order; failed shards go back on top

    def cluster_cpus() -> int:
        return int(ray.cluster_resources().get("CPU", 0))

    def fill() -> None:
        cap = 2 * (workers or max(cluster_cpus(), 1))
        while queue and len(pending) < cap:
            t = queue.pop()
            submissions[t.index] = submissions.get(t.index, 0) + 1
            pending[remote.remote(t)] = t

    try:
        fill()
        no_cpu_since: float | None = None
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=RAY_WAIT_S)
            if not ready:  # nothing finished for a while: is there still a CPU to run on?
                if cluster_cpus() > 0:
                    no_cpu_since = None
                elif no_cpu_since is None:
                    no_cpu_since = time.monotonic()
                elif time.monotonic() - no_cpu_since > RAY_NO_CPU_TIMEOUT_S:
                    raise ClusterLostError(f"no Ray node with a CPU for {RAY_NO_CPU_TIMEOUT_S:.0f} s, "
                                           f"{len(pending) + len(queue)} shards left")
                continue
            ref = ready[0]
            task = pending.pop(ref)
            try:
                i, table, wall, cpu, node = ray.get(ref)
            except ray.exceptions.RayTaskError as e:  # the shard function itself raised: not a fault
                cause = e.cause if getattr(e, "cause", None) is not None else e
                raise ValueError(f"shard {task.index} failed on a Ray worker: {one_line(cause)}") from None
            except retryable as e:
                if submissions[task.index] > RAY_RESUBMITS:
                    raise ClusterLostError(f"shard {task.index} failed {submissions[task.index]} times; last: "
                                           f"{type(e).__name__}: {one_line(e)[:300]}") from None
                warnings.warn(ShardWarning(f"shard {task.index}: its Ray task failed ({type(e).__name__}: "
                                           f"{one_line(e)[:200]}); it will be recomputed (submission "
                                           f"{submissions[task.index] + 1} of {RAY_RESUBMITS + 1})"), stacklevel=2)
                queue.append(task)  # Ray gave up on it: submit it again
                fill()
                continue
            if i not in yielded:  # exactly once
                yielded.add(i)
                yield i, table, wall, cpu, node
            fill()
    finally:
        for ref in pending:
            with contextlib.suppress(Exception):
                ray.cancel(ref, force=True)


# --------------------------------------------------------------------------- run / load
def check_backend(backend: str, workers: int | None, address: str | None, *, name: str = "workers") -> int | None:
    """Validate the execution settings; returns ``workers`` as an int (or None). With
    ``backend="ray"``: Ray must be installed, and an ``address`` must answer
    (:func:`check_ray_address`).

    ``workers`` is bounded by this machine, except on a Ray cluster (whose scheduler bounds it):
    ``local``, by numba's threads (:func:`slip_env.simulate.check_threads`); ``processes`` and a
    local Ray, by the cores available (:func:`default_workers`), since each worker is a process
    that imports the whole stack (about 250 MB) and a 1,000-worker pool would exhaust the memory.
    ``name`` is what an error calls the setting (``--workers`` on the command line)."""
    check_choice("backend", backend, BACKENDS)
    if workers is not None:
        if backend == "local":
            workers = check_threads(name, workers)
        elif backend == "processes" or address is None:
            cores = default_workers()
            try:
                workers = check_int(name, workers, 1, cores)
            except ValueError as e:
                raise ValueError(f"{e} (one process each, on this machine's {cores} cores: more would only add "
                                 "memory)") from None
        else:
            workers = check_int(name, workers, 1)
    if address is not None and backend != "ray":
        raise ValueError("address is only used with backend='ray'")
    if backend == "ray":
        if importlib.util.find_spec("ray") is None:
            raise ValueError("--backend ray needs Ray: pip install '.[ray]'")
        if address is not None:
            check_ray_address(address)
    return workers


def default_workers() -> int:
    """Cores available to this process."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover (not Linux)
        return os.cpu_count() or 1


@dataclass(frozen=True)
class GridRun:
    """What :func:`run_grid` returns: the grid's summary, computed shard by shard (the rows stay
    on disk; :meth:`load` reads them back)."""

    spec: GridSpec
    out_dir: Path
    reducer: GridReducer
    """The running summary, updated with every shard."""
    shards_computed: int
    """Shards computed by this call (the others were stored already)."""
    wall_s: float

    @functools.cached_property
    def summary(self) -> GridSummary:
        """:func:`agents.grid.summarize_grid` of every run (counts, best match, Table 4, ...)."""
        return self.reducer.summary()

    @property
    def root(self) -> Path:
        return self.spec.root(self.out_dir)

    @property
    def n_runs(self) -> int:
        return self.summary.n_runs

    @property
    def status_counts(self) -> dict[str, int]:
        return self.summary.status_counts

    @property
    def total_steps(self) -> int:
        return self.summary.total_steps

    def best(self) -> BestMatch:
        """:func:`agents.grid.best_match` of the grid (ValueError if no run meets the speed objective)."""
        return self.reducer.best()

    def load(self, columns: Any = None, *, sample: int | float | None = None, seed: int = 0,
             statuses: Any = None) -> pd.DataFrame:
        """The stored runs (:func:`agents.grid.load_grid`: ``columns``, ``sample``, ``statuses``).
        Without ``columns`` or ``sample`` this holds the whole grid in memory."""
        df = load_grid(self.out_dir, self.spec, columns=columns, sample=sample, seed=seed, statuses=statuses)
        if df is None:
            raise ValueError(f"{self.root} is no longer complete")
        return df


def run_grid(spec_or_participant: GridSpec | str | Participant, out_dir: str | Path = "grid_out", *spec_args: Any,
             workers: int | None = None, backend: str = "local", address: str | None = None, progress: bool = True,
             speed_tol_mps: float = SPEED_TOL_MPS, match: Any = DEFAULT_MATCH, **spec_kwargs: Any) -> GridRun:
    """Run (or resume) a grid; returns its :class:`GridRun` (summary and best match).

    Memory is flat in the grid's size: the driver writes each shard as it arrives and keeps only
    the running summary (:class:`agents.grid.select.GridReducer`, updated with that shard); the
    shards stored before (a resume) are read back one at a time, only the columns the summary
    needs. Read the rows with :meth:`GridRun.load` or :func:`agents.grid.load_grid`.

    Args:
        spec_or_participant: a :class:`GridSpec`, or the participant (``"P1"``..``"P4"``, a TOML
            path or a :class:`Participant`) with :meth:`GridSpec.build`'s settings in
            ``spec_args`` / ``spec_kwargs`` (``w_step, e_step, e_span, duration_s, options,
            shard_runs``; defaults are the paper's grid).
        out_dir: root of the store; shards go to ``out_dir/<participant>/<signature>/``.
        workers: parallel workers (default: the cores available; with Ray: the cluster's CPUs).
        backend: ``"local"`` (multiprocessing) or ``"ray"``.
        address: Ray cluster address for ``backend="ray"`` (default: start a local Ray on loopback).
        progress: show a tqdm progress bar (runs, with ETA) on stderr.
        speed_tol_mps: the speed objective of the summary's best match, [0, 10] m/s.
        match: what the best match matches (:func:`slip_env.measure.check_match`): stride and
            cadence, or the amplitude too.

    A grid whose ``options`` turn the fourth tactic on (``potential_tactic``) has a fifth axis,
    ``w_p``, on the same weight values (``spec.weight_columns``), through the same store and resume.

    Interrupting (Ctrl-C, SIGTERM) raises ``KeyboardInterrupt`` after the workers are
    stopped; every shard finished before that is on disk and is not recomputed on restart.
    With Ray, a lost worker or node costs only its shards' recomputation (:func:`_iter_ray`);
    :class:`ClusterLostError` if the cluster cannot go on (finished shards stay stored).
    Raises ``ValueError`` on bad arguments (an unwritable ``out_dir`` included) and
    :class:`slip_env.sweep.store.StoreLockedError` if another process is writing the same grid.
    """
    spec = as_spec(spec_or_participant, *spec_args, **spec_kwargs)
    workers = check_backend(backend, workers, address)
    reducer = GridReducer(spec.participant, speed_tol_mps, match=match)
    columns = reducer_columns(spec.weight_columns)
    manifest, signature = spec.manifest(), spec.signature()
    store = grid_store(spec, out_dir)
    n_workers = workers or (None if backend == "ray" else default_workers())

    def compute(todo: list[int]) -> Iterator[ShardResult]:
        tasks = [ShardTask.of(spec, i) for i in todo]
        return (_iter_local(tasks, n_workers) if backend == "local" else
                _iter_processes(tasks, n_workers) if backend == "processes" else
                _iter_ray(tasks, n_workers, address))

    outcome = run_sweep(
        store, manifest, signature, compute=compute, reduce=reducer.update, columns=columns,
        log_fields=lambda table: {"steps": int(np.sum(table.column("n_steps").to_numpy()))},
        totals=lambda: {"n_runs": spec.n_runs, "n_shards": spec.n_shards,
                        "status_counts": dict(reducer.status_counts), "total_steps": reducer.total_steps},
        session={"session": uuid.uuid4().hex[:12], "pid": os.getpid(),
                 "started": time.strftime("%Y-%m-%dT%H:%M:%S"), "backend": backend},
        session_end={"workers": n_workers}, progress=f"grid {spec.participant.name}" if progress else None,
        what="grid")
    return GridRun(spec, Path(out_dir), reducer, outcome.n_new, outcome.wall_s)
