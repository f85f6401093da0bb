"""How the grid scales: peak memory against the number of runs, the full paper grid's wall time,
and the Ray speed-up from one node to two.

    python -m benchmarks.scale_grid                          # memory at ~0.3 M, 2.8 M, 10 M runs
    python -m benchmarks.scale_grid memory --sizes 300000 --baseline 1472fe8
    python -m benchmarks.scale_grid time --participant P1    # the full paper grid (about 5 min)
    python -m benchmarks.scale_grid time --fraction 0.1      # every 10th shard, extrapolated
    python -m benchmarks.scale_grid ray --w-step 0.2 --e-step 1 --repeats 3

**Memory** (:func:`grid_memory`). Each grid runs in a fresh process, the real command
(``python -m agents.grid ... --workers 2``), from scratch. A row's memory does not depend on how
long the run was simulated, so the memory grids use a short ``duration_s`` (the default 1 s;
documented in the result) and reach their size by finer axes (w step 0.1 as the paper, the E_ref
step chosen so that 21^3 x n_e is close to the size asked; the E_ref span stays 300 J). The
sizes are those of grids, not of a simulated workload: a 10 M-run grid of 60 s runs would take
about 35 minutes here. Reported per grid: rows, shards, wall time, the driver's peak RSS
(``getrusage(RUSAGE_SELF)`` in the driver process at its end), the largest worker's
(``getrusage(RUSAGE_CHILDREN)`` there: the workers are waited for when the pool ends, so this is
the maximum over them), and their sum with both workers (driver + 2 x largest worker), an upper
bound of what the three held at once. ``baseline=<commit>`` measures that commit's code (a
``git archive`` of it in a temporary directory) the same way.

**Time** (:func:`grid_time`). The full paper grid (21^3 x 301 runs of 60 s) on 2 worker
processes, from scratch, in a fresh process; or, with ``fraction < 1``, every k-th shard of it
run through the same shard function on the same 2 workers and the wall time scaled by
n_shards / shards run (labelled *extrapolated*). Reported: wall, runs/s, simulated steps,
us/step per core (the shards' compute time / their steps), the load average.

**Ray** (:func:`ray_speedup`). The grid command against a Ray cluster emulated on this machine
(agents/grid/testing.py): the head alone (1 CPU) and the head plus a second node (1 CPU each),
alternated, ``repeats`` times each; medians. See docs/GRID.md for what limits it on this
shared 2-core machine.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Sequence

from agents.grid import DEFAULT_SHARD_RUNS, WEIGHT_COLUMNS, GridSpec
from benchmarks.bench_grid import proc_stat  # (busy, total) jiffies of /proc/stat
from slip_env.files import atomic_write

REPO = Path(__file__).resolve().parents[1]

_CHILD = r"""
import json, resource, runpy, sys, time
sys.argv = ["agents.grid", *json.loads(sys.argv[1])]
t0 = time.perf_counter()
code = 0
try:
    runpy.run_module("agents.grid", run_name="__main__", alter_sys=True)
except SystemExit as e:
    code = e.code or 0
wall = time.perf_counter() - t0
s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
print("SCALE_GRID " + json.dumps({"exit": code, "wall_s": wall, "driver_maxrss_kb": s.ru_maxrss,
                                  "workers_maxrss_kb": c.ru_maxrss}), flush=True)
"""


def memory_axes(size: int, w_step: float = 0.1, e_span: float = 300.0) -> tuple[float, float, float]:
    """``(w_step, e_step, e_span)`` of a grid of about ``size`` runs: the paper's weight axis and
    as many E_ref values over ``e_span`` as make n_w^k x n_e closest to ``size``."""
    if size < 1:
        raise ValueError(f"size must be >= 1, got {size}")
    n_w = int(math.floor(2.0 / w_step + 1e-9)) + 1
    n_e = max(2, round(size / n_w ** len(WEIGHT_COLUMNS)))
    return w_step, e_span / (n_e - 1), e_span


def _source_tree(baseline: str | None, tmp: Path) -> Path:
    """This checkout, or ``baseline``'s tree unpacked in ``tmp`` (git archive: nothing else touched)."""
    if baseline is None:
        return REPO
    dest = tmp / f"src-{baseline}"
    dest.mkdir(parents=True, exist_ok=True)
    archive = subprocess.run(["git", "-C", str(REPO), "archive", baseline], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return dest


def _run_child(argv: list[str], src: Path, env_extra: dict[str, str] | None = None) -> dict[str, Any]:
    env = {**os.environ, "PYTHONPATH": str(src), "PYTHONDONTWRITEBYTECODE": "1", **(env_extra or {})}
    proc = subprocess.Popen([sys.executable, "-c", _CHILD, json.dumps(argv)], cwd=src, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = proc.communicate()
    line = next((ln for ln in out.splitlines() if ln.startswith("SCALE_GRID ")), None)
    if proc.returncode != 0 or line is None:
        raise RuntimeError(f"grid process failed ({proc.returncode}): {err.strip()[-1500:]}")
    res = json.loads(line[len("SCALE_GRID "):])
    if res["exit"] != 0:
        raise RuntimeError(f"grid command exited {res['exit']}: {err.strip()[-1500:]}")
    res["stdout"] = out
    return res


def grid_memory(sizes: Sequence[int] = (300_000, 2_800_000, 10_000_000), duration_s: float = 1.0,
                out_dir: str | Path | None = None, participant: str = "P1", workers: int = 2,
                shard_runs: int = DEFAULT_SHARD_RUNS, baseline: str | None = None,
                backend: str = "local") -> list[dict[str, Any]]:
    """Peak RSS of grids of about ``sizes`` runs, each run from scratch by the grid command in a
    fresh process (see the module's docstring); one dict per grid. ``out_dir``: where the grids
    are stored (default: a temporary directory, deleted afterwards; each grid is deleted once
    measured). ``baseline``: a git commit whose code is measured instead of this checkout's.
    ``backend``: the grid command's ``--backend`` (``local``: one process; ``processes``: the driver
    and ``workers`` worker processes, whose peak RSS is counted once each)."""
    tmp = Path(tempfile.mkdtemp(prefix="scale_grid_"))
    out_root = Path(out_dir) if out_dir is not None else tmp / "grids"
    rows = []
    try:
        src = _source_tree(baseline, tmp)
        numba_cache = {"NUMBA_CACHE_DIR": str(tmp / "numba")} if baseline is not None else {}
        # a tiny grid first, so that numba's cache is warm and the wall times are the grids' own
        _run_child(["--participant", participant, "--w-step", "1", "--e-step", "100", "--e-span", "0",
                    "--duration", repr(duration_s), "--workers", str(workers), "--out", str(tmp / "warm"),
                    "--no-progress"], src, numba_cache)
        for size in sizes:
            w_step, e_step, e_span = memory_axes(int(size))
            spec = GridSpec.build(participant, w_step, e_step, e_span, duration_s, shard_runs=shard_runs)
            out = out_root / f"mem-{spec.n_runs}"
            argv = ["--participant", participant, "--w-step", repr(w_step), "--e-step", repr(e_step),
                    "--e-span", repr(e_span), "--duration", repr(duration_s), "--shard-runs", str(shard_runs),
                    "--workers", str(workers), "--out", str(out), "--no-progress",
                    *(["--backend", backend] if baseline is None else [])]
            load0 = os.getloadavg()[0]
            res = _run_child(argv, src, numba_cache)
            driver, worker = res["driver_maxrss_kb"] / 1024, res["workers_maxrss_kb"] / 1024
            n_procs = workers if (backend == "processes" or baseline is not None) else 0
            rows.append({"code": baseline or f"this ({backend})", "rows": spec.n_runs, "shards": spec.n_shards,
                         "shape": "x".join(map(str, spec.shape)), "duration_s": duration_s, "workers": workers,
                         "wall_s": round(res["wall_s"], 1), "driver_peak_rss_mb": round(driver, 1),
                         "worker_peak_rss_mb": round(worker, 1),
                         "driver_plus_workers_mb": round(driver + n_procs * worker, 1),
                         "load_1min": [round(load0, 2), round(os.getloadavg()[0], 2)],
                         "summary": [ln for ln in res["stdout"].splitlines() if ln.startswith(("status", "best"))]})
            shutil.rmtree(out, ignore_errors=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return rows


def _slice_shard(task: Any) -> tuple[int, float, int, float]:
    from agents.grid.run import timed_shard

    i, table, wall, cpu = timed_shard(task)
    return i, wall, int(table.column("n_steps").to_numpy().sum()), cpu


def grid_time(participant: str = "P1", fraction: float = 1.0, workers: int = 2,
              out_dir: str | Path | None = None) -> dict[str, Any]:
    """Wall time of the full paper grid (21^3 x 301 runs of 60 s) on ``workers`` processes;
    measured in full (``fraction=1``: the grid command from scratch in a fresh process) or from
    every k-th shard (k = round(1 / fraction)), scaled to all shards and labelled extrapolated."""
    spec = GridSpec.build(participant)
    load0 = os.getloadavg()[0]
    if fraction >= 1.0:
        tmp = Path(tempfile.mkdtemp(prefix="grid_time_"))
        try:
            out = Path(out_dir) if out_dir is not None else tmp
            res = _run_child(["--participant", participant, "--workers", str(workers), "--out", str(out),
                              "--no-progress"], REPO)
            log = [json.loads(ln) for ln in (spec.root(out) / "log.jsonl").read_text().splitlines()]
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        wall, steps, task_s, n = res["wall_s"], sum(r["steps"] for r in log), sum(r["wall_s"] for r in log), len(log)
        cpu_s, steps_done = sum(r.get("cpu_s", 0.0) for r in log), steps
        measured_s = wall
        kind = "measured"
        runs = spec.n_runs
    else:
        from agents.grid.run import ShardTask, worker_init

        k = max(1, round(1.0 / fraction))
        idx = list(range(k // 2, spec.n_shards, k))
        tasks = [ShardTask.of(spec, i) for i in idx]
        ctx = mp.get_context("spawn")
        with ctx.Pool(workers, initializer=worker_init) as pool:
            pool.map(_slice_shard, [ShardTask.of(GridSpec.build(participant, 1.0, 100.0, 0.0), 0)] * workers)  # import, load
            t0 = time.perf_counter()
            got = pool.map(_slice_shard, tasks, chunksize=1)
            t_slice = time.perf_counter() - t0
        steps, task_s, n = sum(g[2] for g in got), sum(g[1] for g in got), len(got)
        cpu_s, steps_done, measured_s = sum(g[3] for g in got), steps, t_slice
        runs_done = sum(spec.rows_of(i) for i in idx)
        wall = t_slice * spec.n_runs / runs_done
        runs = spec.n_runs
        kind = f"extrapolated from {n} of {spec.n_shards} shards (every {k}th; {runs_done:,} runs in {t_slice:.1f} s)"
        steps = round(steps * spec.n_runs / runs_done)
    return {"participant": spec.participant.name, "runs": runs, "workers": workers, "kind": kind,
            "wall_s": round(wall, 1), "runs_per_s": round(runs / wall), "steps": steps,
            "us_per_step_core": round(task_s / steps_done * 1e6, 3),
            "us_per_step_cpu": round(cpu_s / steps_done * 1e6, 3),
            "cores_obtained": round(cpu_s / measured_s, 2),
            "wall_if_cores_free_s": round(cpu_s / steps_done * steps / workers, 1),
            "target_s": 120.0, "met": wall <= 120.0, "shards": n,
            "load_1min": [round(load0, 2), round(os.getloadavg()[0], 2)]}


def ray_speedup(participant: str = "P1", w_step: float = 0.2, e_step: float = 1.0, e_span: float = 300.0,
                shard_runs: int = DEFAULT_SHARD_RUNS, repeats: int = 3, duration_s: float = 60.0,
                options: Any = None, check_local: bool = True) -> dict[str, Any]:
    """The grid on 1 and on 2 emulated Ray nodes (1 CPU each), alternated 1, 2, 2, 1, ...,
    ``repeats`` times each; medians of the wall times and their ratio. Every run must store the
    local backend's shards byte for byte (else RuntimeError; ``check_local=False``: the first Ray
    run's shards are the reference instead of a local run's). ``options``: the grid's model options
    (e.g. the fourth tactic's)."""
    from agents.grid import testing as bench_ray
    from agents.grid.testing import EmulatedCluster
    from slip_env.model.options import DEFAULT_OPTIONS

    spec = GridSpec.build(participant, w_step, e_step, e_span, duration_s, shard_runs=shard_runs,
                          options=DEFAULT_OPTIONS if options is None else options)
    root = Path(tempfile.mkdtemp(prefix="ray_speedup_"))
    walls: dict[int, list[float]] = {1: [], 2: []}
    phases = []
    try:
        ref_phase = bench_ray.run_phase(spec, root / "local", None, None, "local, 2 workers") if check_local else None
        ref = bench_ray.checksums(spec, root / "local") if check_local else None
        with EmulatedCluster(root / "cluster", cpus=1) as cluster:
            for r in range(repeats):
                for n_nodes in ((1, 2) if r % 2 == 0 else (2, 1)):
                    extra = cluster.add_node() if n_nodes == 2 else None
                    st0 = proc_stat()
                    p = bench_ray.run_phase(spec, root / f"n{n_nodes}_{r}", cluster.address, ref,
                                            f"{n_nodes} node(s), run {r + 1}")
                    if ref is None:
                        ref = bench_ray.checksums(spec, root / f"n{n_nodes}_{r}")
                    busy = _busy_cores(st0, proc_stat())
                    if extra is not None:
                        extra.stop()
                    if not p.ok:
                        raise RuntimeError(f"{p.name}: not the local backend's shards: {p}")
                    walls[n_nodes].append(p.wall_s)
                    phases.append({"nodes": n_nodes, "wall_s": p.wall_s, "task_s": p.task_s, "task_cpu_s": p.task_cpu_s,
                                   "shard_cores": round(p.task_cpu_s / p.wall_s, 2), "machine_busy_cores": busy,
                                   "shards_per_node": p.shards_per_node, "load_1min": p.load_1min})
                    shutil.rmtree(root / f"n{n_nodes}_{r}", ignore_errors=True)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    one, two = statistics.median(walls[1]), statistics.median(walls[2])
    cores = {n: statistics.median([p["shard_cores"] for p in phases if p["nodes"] == n]) for n in (1, 2)}
    return {"runs": spec.n_runs, "shards": spec.n_shards, "shard_runs": shard_runs, "repeats": repeats,
            "local_2_workers_s": None if ref_phase is None else ref_phase.wall_s, "one_node_s": walls[1],
            "two_nodes_s": walls[2],
            "one_node_median_s": one, "two_nodes_median_s": two, "speedup": round(one / two, 3),
            "shard_cores_median": cores, "cpu_ratio": round(cores[2] / cores[1], 3) if cores[1] > 0 else None,
            "phases": phases}


def _busy_cores(a: tuple[int, int] | None, b: tuple[int, int] | None) -> float | None:
    """Mean number of busy cores of the machine (every process) between two :func:`proc_stat`."""
    if a is None or b is None or b[1] <= a[1]:
        return None
    return round((b[0] - a[0]) / (b[1] - a[1]) * (os.cpu_count() or 1), 2)


def print_memory(rows: list[dict[str, Any]]) -> None:
    print(f"{'code':>14} {'rows':>11} {'shards':>6} {'shape':>17} {'dur s':>5} {'wall s':>7} {'driver MB':>9} "
          f"{'worker MB':>9} {'all procs MB':>12}  load 1 min")
    for r in rows:
        print(f"{r['code']:>14} {r['rows']:>11,} {r['shards']:>6,} {r['shape']:>17} {r['duration_s']:>5g} "
              f"{r['wall_s']:>7.1f} {r['driver_peak_rss_mb']:>9.1f} {r['worker_peak_rss_mb']:>9.1f} "
              f"{r['driver_plus_workers_mb']:>12.1f}  {r['load_1min'][0]} -> {r['load_1min'][1]}", flush=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="what")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--json", default=None, help="also write the result to this JSON file")
    m = sub.add_parser("memory", parents=[common])
    m.add_argument("--sizes", type=int, nargs="+", default=[300_000, 2_800_000, 10_000_000])
    m.add_argument("--duration", type=float, default=1.0)
    m.add_argument("--backends", nargs="+", default=["local", "processes"], help="grid --backend values to measure")
    m.add_argument("--baseline", default=None, help="also measure this git commit's code (first)")
    m.add_argument("--baseline-sizes", type=int, nargs="+", default=[300_000, 2_800_000],
                   help="the baseline's sizes (it holds the whole grid: 10 M runs would need ~4.5 GB)")
    t = sub.add_parser("time", parents=[common])
    t.add_argument("--participant", default="P1")
    t.add_argument("--fraction", type=float, default=1.0)
    r = sub.add_parser("ray", parents=[common])
    r.add_argument("--w-step", type=float, default=0.2)
    r.add_argument("--e-step", type=float, default=1.0)
    r.add_argument("--shard-runs", type=int, default=DEFAULT_SHARD_RUNS)
    r.add_argument("--repeats", type=int, default=3)
    r.add_argument("--potential-tactic", default="off",
                   help="the fourth tactic's actuator (off, landing_angle, ...): its four-tactic grid")
    args = ap.parse_args(argv)
    what = args.what or "memory"
    if what == "memory":
        sizes = getattr(args, "sizes", [300_000, 2_800_000, 10_000_000])
        duration = getattr(args, "duration", 1.0)
        rows = []
        if getattr(args, "baseline", None):
            rows += grid_memory(args.baseline_sizes, duration, baseline=args.baseline)
            print_memory(rows)
        for backend in getattr(args, "backends", ["local"]):
            rows += (new := grid_memory(sizes, duration, backend=backend))
            print_memory(new)
        result: Any = rows
    elif what == "time":
        result = grid_time(args.participant, args.fraction)
        print(f"paper grid {result['participant']}: {result['runs']:,} runs of 60 s, {result['workers']} workers: "
              f"{result['wall_s']:.1f} s ({result['kind']}), {result['runs_per_s']:,} runs/s, {result['steps']:,} steps, "
              f"{result['us_per_step_core']:.3f} us/step/core (wall in the shards), {result['us_per_step_cpu']:.3f} us/step "
              f"of CPU, {result['cores_obtained']} cores obtained; target <= 120 s: {'met' if result['met'] else 'missed'}; load {result['load_1min'][0]} -> "
              f"{result['load_1min'][1]}; the same CPU on {result['workers']} free cores: "
              f"{result['wall_if_cores_free_s']:.1f} s (projection)")
    else:
        from slip_env.model.options import ModelOptions

        options = ModelOptions(potential_tactic=args.potential_tactic)
        result = ray_speedup(w_step=args.w_step, e_step=args.e_step, shard_runs=args.shard_runs, repeats=args.repeats,
                             options=options)
        print(f"ray: {result['runs']:,} runs in {result['shards']} shards of {result['shard_runs']}; local 2 workers "
              f"{result['local_2_workers_s']:.1f} s; one node {result['one_node_s']} s, two nodes {result['two_nodes_s']} s; "
              f"medians of {result['repeats']}: {result['one_node_median_s']:.1f} s vs {result['two_nodes_median_s']:.1f} s "
              f"= {result['speedup']:.2f} x; CPU the shards got (cores, medians): one node {result['shard_cores_median'][1]}, "
              f"two nodes {result['shard_cores_median'][2]} = {result['cpu_ratio']:.2f} x")
        for p in result["phases"]:
            print(f"    {p}")
    if getattr(args, "json", None):
        atomic_write(args.json, json.dumps(result, indent=1, default=str) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
