"""Scale, side by side in one run: the kernel, the grid's memory, and the four-tactic
grid's time on one and on two Ray nodes.

    python -m benchmarks.bench_scale [--json FILE] [--quick]

1. **Kernel** (:func:`scale_kernels.kernel_speed`): us per running step on one numba thread, in
   one process, interleaved repetitions, medians: today's kernel with the default
   ``stance_scheme="exact"`` (bit for bit the old one's results: tests/test_kernel_speed.py) and with
   ``"dense"``, and a naive numba RK4 (fixed 2 ms step). Each
   kernel's largest distance from the reference integrator is printed beside it. Targets: <= 1.8
   us/step, >= 4x the RK4, within 1e-6 m.
2. **Grid memory** (:func:`scale_grid.grid_memory`): peak RSS of the grid command (the driver and
   its largest worker) at about 0.3 M, 2.8 M and 10 M runs, each grid from scratch in a fresh
   process (1 s runs: a row's memory does not depend on the simulated time). Target: <= 500 MB.
3. **The four-tactic grid** (T_p on the landing angle; 21^4 x 301 = 58.5 M runs of 60 s at the
   paper's resolution), *extrapolated* from a measured slice: every 20th E_ref value (21^4 x 16 =
   3.1 M runs, 5.3 % of the grid) on the emulated Ray cluster (agents/grid/testing.py) with one
   node (1 CPU) and with two (1 CPU each); the full grid's time = the slice's x 301 / 16.
   Targets: <= 60 min on 2 cores; two nodes >= 1.8x one.

``--quick``: small sizes, to check the script (not the targets).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from slip_env.files import atomic_write


FULL_E_VALUES = 301
"""E_ref values of the paper's grid (section 3.2.3: E_min .. E_min + 300 J in 1 J steps)."""
SLICE_E_STEP_J = 20.0
"""The slice's E_ref step: every 20th value of the paper's axis (16 values)."""
TARGET_FOUR_MIN = 60.0
TARGET_RAY = 1.8


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", help="write every measurement as JSON")
    ap.add_argument("--quick", action="store_true", help="small sizes (checks the script, not the targets)")
    a = ap.parse_args(argv)
    from benchmarks import scale_grid
    from benchmarks import scale_kernels
    from agents.grid import GridSpec
    from slip_env.model.options import ModelOptions

    out: dict = {"load_1min_start": os.getloadavg()[0], "cores": os.cpu_count()}
    t0 = time.perf_counter()
    print("== 1. kernel (1 numba thread, medians of interleaved repetitions)", flush=True)
    k = scale_kernels.kernel_speed(n_runs=200 if a.quick else 2000, repeats=3 if a.quick else 7)
    out["kernel"] = k
    print(scale_kernels.format_table(k), flush=True)

    print("== 2. grid memory (peak RSS, MB; 1 s runs; each grid from scratch in a fresh process)", flush=True)
    sizes = (20_000, 60_000) if a.quick else (300_000, 2_800_000, 10_000_000)
    mem = scale_grid.grid_memory(sizes=sizes)
    out["memory"] = mem
    scale_grid.print_memory(mem)
    worst = max(max(r["driver_peak_rss_mb"], r["worker_peak_rss_mb"]) for r in mem)
    print(f"largest process: {worst:.1f} MB (target <= 500 MB per process: {'met' if worst <= 500 else 'MISSED'}); "
          f"driver + 2 workers at most {max(r['driver_plus_workers_mb'] for r in mem):.1f} MB", flush=True)

    print("== 3. the four-tactic grid (T_p on the landing angle), extrapolated from a measured slice", flush=True)
    o = ModelOptions(potential_tactic="landing_angle")
    full = GridSpec.build("P1", options=o)
    w_step, e_step = (0.5, 100.0) if a.quick else (0.1, SLICE_E_STEP_J)
    sl = GridSpec.build("P1", w_step, e_step, 300.0, options=o)
    frac = sl.n_runs / full.n_runs
    r = scale_grid.ray_speedup("P1", w_step=w_step, e_step=e_step, e_span=300.0, repeats=1, options=o,
                               check_local=False)
    out["four_tactic_slice"] = r
    scale = full.n_runs / sl.n_runs
    one_min, two_min = r["one_node_median_s"] * scale / 60.0, r["two_nodes_median_s"] * scale / 60.0
    out["four_tactic_full_extrapolated_min"] = {"one_node": one_min, "two_nodes": two_min}
    print(f"slice: {sl.n_runs:,} of {full.n_runs:,} runs ({100 * frac:.1f} %; E_ref step {e_step:g} J, "
          f"w step {w_step:g}); one node {r['one_node_median_s']:.1f} s, two nodes {r['two_nodes_median_s']:.1f} s "
          f"-> speed-up {r['speedup']:.3f} x (target >= {TARGET_RAY}: {'met' if r['speedup'] >= TARGET_RAY else 'MISSED'}); "
          f"CPU the shards got: {r['shard_cores_median']}", flush=True)
    print(f"the full four-tactic grid for P1 (EXTRAPOLATED x {scale:.2f} from the slice): one node {one_min:.1f} min, "
          f"two nodes (2 cores) {two_min:.1f} min (target <= {TARGET_FOUR_MIN:g} min on 2 cores: "
          f"{'met' if two_min <= TARGET_FOUR_MIN else 'MISSED'})", flush=True)
    out["wall_s"] = time.perf_counter() - t0
    out["load_1min_end"] = os.getloadavg()[0]
    print(f"load average {out['load_1min_start']:.2f} -> {out['load_1min_end']:.2f}; {out['wall_s']:.0f} s in all")
    if a.json:
        atomic_write(a.json, json.dumps(out, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
