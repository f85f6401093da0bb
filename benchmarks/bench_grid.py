"""Time the full paper grid (section 3.2.3: 21 x 21 x 21 x 301 = 2,787,621 runs of 60 s) for one
participant, from scratch, and say how busy the machine was meanwhile.

    python -m benchmarks.bench_grid --participant P1                   # temp dir, deleted after
    python -m benchmarks.bench_grid --participant P1 --out grid_out    # keep the grid
    python -m benchmarks.bench_grid --participant P1 --w-step 0.5 --json bench.json

Target: the full grid of one participant in <= 15 minutes on the 2-core machine.
Reported: wall time, runs/s, simulated steps, CPU seconds of this benchmark (driver + workers),
microseconds per simulated step per core, the 1-minute load average (sampled every 5 s) and the
CPU used by *other* processes meanwhile (from /proc/stat minus our own CPU time).
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import sys
import tempfile
import threading
import time
from pathlib import Path

from agents.grid import (BACKENDS, DEFAULT_E_SPAN_J, DEFAULT_E_STEP_J, DEFAULT_W_STEP, GridSpec, ShardStore, default_workers,
                         run_grid)


def proc_stat() -> tuple[int, int] | None:
    """(busy, total) jiffies over all CPUs, or None off Linux."""
    try:
        fields = [int(x) for x in Path("/proc/stat").read_text().splitlines()[0].split()[1:]]
    except (OSError, ValueError):
        return None
    idle = fields[3] + (fields[4] if len(fields) > 4 else 0)
    return sum(fields) - idle, sum(fields)


def _cpu_s() -> float:
    s = resource.getrusage(resource.RUSAGE_SELF)
    c = resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


class _LoadSampler(threading.Thread):
    def __init__(self, every_s: float = 5.0):
        super().__init__(daemon=True)
        self.every_s = every_s
        self.samples: list[float] = []
        self._halt = threading.Event()

    def run(self) -> None:
        while not self._halt.is_set():
            self.samples.append(os.getloadavg()[0])
            self._halt.wait(self.every_s)

    def stop(self) -> None:
        self._halt.set()
        self.join()


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:
        self.exit(2, f"{self.prog}: error: {message}\n")


def main(argv: list[str] | None = None) -> int:
    ap = _Parser(prog="bench_grid.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--participant", default="P1")
    ap.add_argument("--w-step", type=float, default=DEFAULT_W_STEP)
    ap.add_argument("--e-step", type=float, default=DEFAULT_E_STEP_J)
    ap.add_argument("--e-span", type=float, default=DEFAULT_E_SPAN_J)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--backend", choices=BACKENDS, default="local")
    ap.add_argument("--out", default=None, help="keep the grid here (default: a temp dir, deleted afterwards)")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--json", default=None, help="write the measurement to this JSON file")
    args = ap.parse_args(argv)
    try:
        spec = GridSpec.build(args.participant, args.w_step, args.e_step, args.e_span)
        if args.workers is not None and args.workers < 1:
            raise ValueError(f"workers must be >= 1, got {args.workers}")
    except ValueError as e:
        ap.error(str(e))
    tmp = None
    out = args.out
    if out is None:
        tmp = tempfile.mkdtemp(prefix="bench_grid_")
        out = tmp
    root = spec.root(out)
    already = len(ShardStore(root, spec.n_shards, spec.rows_of).finished(verify=False))
    if already:
        ap.error(f"{root} already holds {already} finished shards; time from scratch with a fresh --out")
    workers = args.workers or default_workers()
    sampler = _LoadSampler()
    load_before = os.getloadavg()
    st0, cpu0, t0 = proc_stat(), _cpu_s(), time.perf_counter()
    sampler.start()
    try:
        result = run_grid(spec.participant, out, args.w_step, args.e_step, args.e_span, workers=args.workers,
                          backend=args.backend, progress=not args.no_progress)
    finally:
        wall = time.perf_counter() - t0
        sampler.stop()
    cpu = _cpu_s() - cpu0
    st1 = proc_stat()
    n_cores = os.cpu_count() or 1
    s = result.summary
    res: dict = {
        "participant": spec.participant.name, "n_runs": spec.n_runs, "shape": list(spec.shape),
        "workers": workers, "backend": args.backend, "cores": n_cores,
        "wall_s": round(wall, 2), "runs_per_s": round(spec.n_runs / wall, 1),
        "total_steps": s["total_steps"], "cpu_s": round(cpu, 1),
        "us_per_step_core": round(cpu / s["total_steps"] * 1e6, 3),
        "loadavg_1min_before": round(load_before[0], 2),
        "loadavg_1min_mean": round(sum(sampler.samples) / max(len(sampler.samples), 1), 2),
        "loadavg_1min_max": round(max(sampler.samples, default=0.0), 2),
        "status_counts": s["status_counts"], "path": str(root) if tmp is None else None,
    }
    if st0 and st1 and st1[1] > st0[1]:
        tick = os.sysconf("SC_CLK_TCK")
        busy_cores = (st1[0] - st0[0]) / (st1[1] - st0[1]) * n_cores
        res["machine_busy_cores_mean"] = round(busy_cores, 3)
        res["other_processes_cores_mean"] = round(max(busy_cores - cpu / wall, 0.0), 3)
        res["clk_tck"] = tick
    b = s.get("best")
    if b:
        res["best"] = {k: b[k] for k in ("weights", "e_ref_j", "stride_m", "cadence_hz", "speed_mps",
                                         "stride_error_m", "cadence_error_hz", "amplitude_error_mm")}
    print(f"bench_grid {res['participant']}: {res['n_runs']:,} runs ({'x'.join(map(str, res['shape']))}) "
          f"in {res['wall_s']:.1f} s wall = {res['wall_s'] / 60:.2f} min, {res['runs_per_s']:,} runs/s, "
          f"{workers} workers ({args.backend})")
    print(f"  {res['total_steps']:,} simulated steps, {res['cpu_s']:.0f} CPU s, "
          f"{res['us_per_step_core']:.2f} us/step/core")
    print(f"  load avg (1 min): {res['loadavg_1min_before']} before, mean {res['loadavg_1min_mean']}, "
          f"max {res['loadavg_1min_max']}" + (f"; machine busy {res['machine_busy_cores_mean']} of {n_cores} cores, "
                                              f"other processes {res['other_processes_cores_mean']} cores"
                                              if "machine_busy_cores_mean" in res else ""))
    print(f"  target <= 15 min: {'met' if wall <= 900 else 'MISSED'}")
    if args.json:
        from slip_env.files import atomic_write_json

        atomic_write_json(args.json, res, default=str)
    if tmp is not None:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
