"""Kernel speed, the kernel vs a naive RK4, interleaved in one process on one numba thread.

Run ``python -m benchmarks.scale_kernels [--runs N] [--repeats R] [--seed S] [--json FILE]``, or call
:func:`kernel_speed` (benchmarks/bench_scale.py does). Measured, each repetition in turn so that
background load hits all alike, and reported as medians:

* ``exact``: today's kernel, default options (``stance_scheme="exact"``: bit for bit the results of the
  kernel before the unrolled step, whose recorded outputs tests/test_kernel_speed.py compares with; that
  kernel's speed is in docs/BENCHMARKS.md as measured when it was replaced), ``kernel.LANES`` runs at
  a time, their stances' DOP853 steps in one SIMD loop;
* ``one_lane``: the same kernel one run at a time (``kernel.run_batch_rows``, the kernel before the
  lanes; the same bits);
* ``dense``: today's kernel with ``ModelOptions(stance_scheme="dense")`` (its stances are not in the
  lanes);
* ``rk4``: :func:`slip_env.testing.rk4_run_batch`, a naive numba RK4 at a fixed 2 ms step (events at the
  cubic Hermite root of the last step, reached by one more RK4 step: no iteration), with the kernel's
  flight, tactics and measurements.

The ratios (rk4/this) are medians over the repetitions of each repetition's ratio (its kernels
ran back to back, under the same background load).

Cost = wall time of one compiled ``run_batch`` call over a random batch of (participant, weights,
E_ref) combinations, drawn as benchmarks/bench_sim.py draws its batch (participants P1-P4, weights
uniform in [0, 2]^3, E_ref uniform in [E_min, E_min + 300 J], 60 s), / running steps simulated. The
same arrays as ``simulate_batch`` builds; ``numba.set_num_threads(1)``.

Accuracy = the largest |difference| of touchdown x and apex height (m) from the reference integrator
(scipy solve_ivp, DOP853, rtol 1e-11: ``simulate(..., integrator="reference")``) over every complete
step of the first ``n_ref`` runs of the batch (a run whose status or step count differs is counted in
``status_mismatches`` and compared on the steps both have).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numba
import numpy as np

from slip_env import simulate
from slip_env.model import kernel as K
from slip_env.model.options import DEFAULT_OPTIONS, STATUS_NAMES
from slip_env.testing import RK4_DT_S, batch_arrays, random_batch, rk4_run_batch

DURATION_S = 60.0
TARGET_US = 1.8
"""The target: <= 1.8 us per running step on one core ..."""
TARGET_VS_RK4 = 4.0
"""... and >= 4 x faster than the naive RK4; agreement with the reference within 1e-6 m."""
TARGET_M = 1e-6


def _run(kind: str, params: np.ndarray, states: np.ndarray, store: bool = False):
    """(wall s, steps, summaries, records) of one batch with kernel ``kind``."""
    st = states.copy()
    max_steps = K.max_steps_for(float(params[0, K.P_DUR]))
    summaries = np.zeros((len(params), K.NU))
    recs = np.zeros((len(params), max_steps, K.NR)) if store else np.zeros((1, 1, K.NR))
    stop = np.zeros(1, dtype=np.uint8)
    t0 = time.perf_counter()
    if kind == "rk4":
        nsteps = rk4_run_batch(params, st, max_steps, summaries, recs, store)
    elif kind == "one_lane":
        nsteps = K.run_batch_rows(params, st, max_steps, summaries, recs, store, stop)
    else:
        nsteps = K.run_batch(params, st, max_steps, summaries, recs, store, stop)
    wall = time.perf_counter() - t0
    return wall, int(nsteps.sum()), summaries, recs


KINDS = ("exact", "one_lane", "dense", "rk4")
"""The kernels measured (see the module docstring)."""


def _max_diff_vs_reference(kind: str, params, states, refs):
    _, _, summ, recs = _run(kind, params, states, store=True)
    worst = 0.0
    mismatches = 0
    compared = 0
    for i, ref in enumerate(refs):
        status = int(summ[i, K.U_STATUS])
        n_fast = int(summ[i, K.U_NSTEPS]) - (0 if status == K.ST_OK else 1)
        if ref.status != STATUS_NAMES[status] or ref.n_complete != n_fast:
            mismatches += 1
        n = min(ref.n_complete, n_fast)
        compared += n
        for col in (K.R_TD_X, K.R_APEX_Y):
            d = np.abs(recs[i, :n, col] - ref.records[:n, col])
            worst = max(worst, float(d.max(initial=0.0)))
    return worst, mismatches, compared


def kernel_speed(n_runs: int = 2000, repeats: int = 5, seed: int = 0, n_ref: int = 24,
                 duration_s: float = DURATION_S) -> dict:
    """us per running step of the kernels (:data:`KINDS`) on one numba thread, measured in turn
    ``repeats`` times over one random batch of ``n_runs`` runs (medians), the ratios, and each
    kernel's largest difference from the reference integrator over the first ``n_ref`` runs."""
    prev_threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        who, weights, e_ref = random_batch(n_runs, seed)
        arrays = {
            "exact": batch_arrays(who, weights, e_ref, DEFAULT_OPTIONS, duration_s),
            "dense": batch_arrays(who, weights, e_ref, DEFAULT_OPTIONS.replace(stance_scheme="dense"), duration_s),
        }
        arrays["rk4"] = arrays["one_lane"] = arrays["exact"]
        warm = min(n_runs, 16)
        for kind in KINDS:  # compile / load the caches
            p, s = arrays[kind]
            _run(kind, p[:warm], s[:warm])
        samples: dict[str, list[float]] = {k: [] for k in KINDS}
        steps: dict[str, int] = {}
        load_before = os.getloadavg()[0]
        for _ in range(repeats):
            for kind in KINDS:
                p, s = arrays[kind]
                wall, n, _, _ = _run(kind, p, s)
                samples[kind].append(wall / n * 1e6)
                steps[kind] = n
        load_after = os.getloadavg()[0]
        us = {k: float(statistics.median(v)) for k, v in samples.items()}
        accuracy = {}
        m = min(n_ref, n_runs)
        refs = [simulate(who[i], weights=weights[i], e_ref_j=e_ref[i], duration_s=duration_s, integrator="reference")
                for i in range(m)]
        for kind in KINDS:
            p, s = arrays[kind]
            worst, mism, compared = _max_diff_vs_reference(kind, p[:m], s[:m], refs)
            accuracy[kind] = {"max_diff_m": worst, "status_mismatches": mism, "steps_compared": compared}
    finally:
        numba.set_num_threads(prev_threads)
    def ratio(a: str, b: str) -> float:  # median over the repetitions of each one's a / b (same load)
        return float(statistics.median(x / y for x, y in zip(samples[a], samples[b])))

    ratios = {f"{a}_over_{b}": ratio(a, b) for a, b in (("rk4", "exact"), ("rk4", "one_lane"), ("rk4", "dense"),
                                                         ("one_lane", "exact"))}
    targets = {}
    for kind in ("exact", "one_lane", "dense"):
        targets[kind] = {
            f"le_{TARGET_US}_us": us[kind] <= TARGET_US,
            f"ge_{TARGET_VS_RK4:g}x_rk4": ratios[f"rk4_over_{kind}"] >= TARGET_VS_RK4,
            "within_1e-6_m": accuracy[kind]["max_diff_m"] <= TARGET_M and accuracy[kind]["status_mismatches"] == 0,
        }
    return {
        "us_per_step": us, "samples_us_per_step": samples, "ratios": ratios, "steps": steps,
        "accuracy_vs_reference": accuracy, "targets": targets,
        "settings": {"n_runs": n_runs, "repeats": repeats, "seed": seed, "n_ref": m, "duration_s": duration_s,
                     "rk4_dt_s": RK4_DT_S, "numba_threads": 1},
        "loadavg": [load_before, load_after],
    }


def format_table(r: dict) -> str:
    s = r["settings"]
    lines = [f"{s['n_runs']} random runs of {s['duration_s']:g} s (seed {s['seed']}), 1 numba thread, "
             f"medians of {s['repeats']} interleaved repetitions; load average {r['loadavg'][0]:.2f} -> "
             f"{r['loadavg'][1]:.2f}",
             f"{'kernel':8s} {'us/step':>8s} {'steps':>8s} {'rk4/this':>9s}  max |diff| vs reference "
             f"(first {s['n_ref']} runs)"]
    us = r["us_per_step"]
    rat = dict(r["ratios"], rk4_over_rk4=1.0)
    for kind in KINDS:
        a = r["accuracy_vs_reference"][kind]
        lines.append(f"{kind:8s} {us[kind]:8.3f} {r['steps'][kind]:8d} "
                     f"{rat[f'rk4_over_{kind}']:9.2f}  {a['max_diff_m']:.2e} m over {a['steps_compared']} steps, "
                     f"{a['status_mismatches']} status mismatches")
    lines.append(f"lanes: one_lane/exact {r['ratios']['one_lane_over_exact']:.3f} x (median of the repetitions' ratios)")
    lines.append("samples (us/step): " + "; ".join(
        f"{k} " + ", ".join(f"{x:.3f}" for x in v) for k, v in r["samples_us_per_step"].items()))
    lines.append(f"targets (<= {TARGET_US} us/step, >= {TARGET_VS_RK4:g} x rk4, within 1e-6 m): {r['targets']}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--ref-runs", type=int, default=24)
    ap.add_argument("--json", help="write the result to this JSON file")
    args = ap.parse_args(argv)
    r = kernel_speed(args.runs, args.repeats, args.seed, args.ref_runs)
    print(format_table(r))
    if args.json:
        from slip_env.files import atomic_write_json

        atomic_write_json(args.json, r, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
