"""Simulator benchmark: reference vs fast integrator, single runs and parallel batches.

Run ``python -m benchmarks.bench_sim [--json FILE]``. Everything is measured in ONE process,
side by side, each measurement repeated and reported as the median:

1. **Reference vs fast, same runs**: P1-P4 with Table 4 weights and E_ref, 60 s each, default
   options. Cost per simulated step (us) = integration wall time (``RunResult.wall_s``, the
   integrator loop only) / steps simulated, summed over the four runs. Ratio = speed-up.
2. **Fast single 60 s run** (P1, Table 4): the integrator loop (``wall_s``) and the whole
   ``simulate()`` call (parameter set-up, records, summary) in ms.
3. **Fast batch throughput on 1 and 2 numba threads**: ``simulate_batch`` over a batch of
   random (participant, weights, E_ref) combinations: participants drawn from P1-P4, weights
   uniform in [0, 2]^3, E_ref uniform in [E_min, E_min + 300 J] (the paper's grid ranges),
   60 s each. Throughput = simulated steps (``n_steps`` summed, a falling run counts the steps
   it simulated) / wall time of the whole call. The 1- and 2-thread repetitions alternate so
   that background load hits both alike. Ratio = 2-core speed-up.

Targets: fast <= 5 us per step amortised over a batch on one core; fast >= 300 x
faster than the reference in the same runs; 2-core batch >= 1.8 x the 1-core one.

The machine is shared: the JSON records the load average before and after, and the script
says so when the load was high enough to spoil the 2-core number.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from dataclasses import asdict, dataclass

import numba
import numpy as np

from slip_env import PARTICIPANTS, simulate, simulate_batch


@dataclass(frozen=True)
class Settings:
    duration_s: float = 60.0
    """simulated time of every run (s)"""
    ref_repeats: int = 3
    """repetitions of the four reference runs (each ~0.4 s)"""
    fast_repeats: int = 25
    """repetitions of the four fast runs and of the single run"""
    batch_size: int = 2000
    """random (participant, weights, E_ref) combinations per batch"""
    batch_repeats: int = 5
    """repetitions of each batch measurement (1 and 2 threads, alternating)"""
    seed: int = 20250321
    """seed of the random batch (same seed, same batch)"""


def med(xs: list[float]) -> float:
    return float(statistics.median(xs))


def same_runs(settings: Settings, integrator: str, repeats: int) -> tuple[list[float], int]:
    """us per step of the four Table 4 runs, one value per repetition; and the step count."""
    per_rep = []
    steps = 0
    for _ in range(repeats):
        wall = 0.0
        steps = 0
        for name in PARTICIPANTS:
            run = simulate(name, duration_s=settings.duration_s, integrator=integrator)
            assert run.status == "ok", (name, integrator, run.status)
            wall += run.wall_s
            steps += len(run.records)
        per_rep.append(wall / steps * 1e6)
    return per_rep, steps


def random_batch(settings: Settings) -> tuple[list[str], np.ndarray, np.ndarray]:
    rng = np.random.default_rng(settings.seed)
    names = list(PARTICIPANTS)
    who = [names[i] for i in rng.integers(0, len(names), settings.batch_size)]
    weights = rng.uniform(0.0, 2.0, size=(settings.batch_size, 3))
    e_ref = np.array([PARTICIPANTS[n].e_min_j for n in who]) + rng.uniform(0.0, 300.0, settings.batch_size)
    return who, weights, e_ref


def batch_once(settings: Settings, batch, threads: int) -> tuple[float, int, float]:
    """Wall time (s), simulated steps and fraction of runs that did not fall, for one batch."""
    who, weights, e_ref = batch
    t0 = time.perf_counter()
    out = simulate_batch(who, weights, e_ref, duration_s=settings.duration_s, threads=threads)
    wall = time.perf_counter() - t0
    return wall, int(out["n_steps"].sum()), float(np.mean(out["status_name"] == "ok"))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", help="write the results to this JSON file")
    ap.add_argument("--batch-size", type=int, default=Settings.batch_size)
    ap.add_argument("--batch-repeats", type=int, default=Settings.batch_repeats)
    ap.add_argument("--ref-repeats", type=int, default=Settings.ref_repeats)
    args = ap.parse_args(argv)
    if args.batch_size < 1 or args.batch_repeats < 1 or args.ref_repeats < 1:
        print("error: --batch-size, --batch-repeats and --ref-repeats must be >= 1", file=sys.stderr)
        return 2
    settings = Settings(batch_size=args.batch_size, batch_repeats=args.batch_repeats, ref_repeats=args.ref_repeats)
    max_threads = numba.config.NUMBA_NUM_THREADS
    load_before = os.getloadavg()
    print(f"settings: {asdict(settings)}; numba threads available: {max_threads}; "
          f"load average {load_before[0]:.2f}")

    # warm-up: load the compiled kernels (numba cache) and scipy
    simulate("P1", duration_s=2.0)
    simulate("P1", duration_s=2.0, integrator="reference")
    batch = random_batch(settings)
    warm = (batch[0][:64], batch[1][:64], batch[2][:64])
    for th in (1, min(2, max_threads)):
        batch_once(settings, warm, th)

    # 1. reference vs fast, same runs
    ref_us, ref_steps = same_runs(settings, "reference", settings.ref_repeats)
    fast_us, fast_steps = same_runs(settings, "fast", settings.fast_repeats)
    assert ref_steps == fast_steps, (ref_steps, fast_steps)
    ref_med, fast_med = med(ref_us), med(fast_us)
    print(f"\n1. P1-P4 Table 4, {settings.duration_s:g} s, {fast_steps} steps per repetition")
    print(f"   reference: {ref_med:10.1f} us/step   (median of {len(ref_us)}: "
          + ", ".join(f"{x:.1f}" for x in ref_us) + ")")
    print(f"   fast:      {fast_med:10.3f} us/step   (median of {len(fast_us)}; min {min(fast_us):.3f}, "
          f"max {max(fast_us):.3f})")
    print(f"   fast / reference speed-up: {ref_med / fast_med:.0f} x")

    # 2. fast single 60 s run
    kern, call = [], []
    for _ in range(settings.fast_repeats):
        t0 = time.perf_counter()
        run = simulate("P1", duration_s=settings.duration_s)
        call.append(time.perf_counter() - t0)
        kern.append(run.wall_s)
    single_steps = len(run.records)
    print(f"\n2. fast single {settings.duration_s:g} s run (P1, Table 4, {single_steps} steps): integrator "
          f"{med(kern) * 1e3:.3f} ms, whole simulate() call {med(call) * 1e3:.3f} ms (medians of {len(kern)})")

    # 3. batch throughput, 1 and 2 threads, alternating
    res: dict[int, list[float]] = {1: [], 2: []}
    steps_batch = 0
    ok_frac = 0.0
    thread_counts = (1, 2) if max_threads >= 2 else (1,)
    for _ in range(settings.batch_repeats):
        for th in thread_counts:
            wall, steps_batch, ok_frac = batch_once(settings, batch, th)
            res[th].append(steps_batch / wall)
    one = med(res[1])
    two = med(res[2]) if res[2] else float("nan")
    print(f"\n3. batch of {settings.batch_size} random (participant, weights, E_ref), {settings.duration_s:g} s each, "
          f"{steps_batch} steps per batch ({100 * ok_frac:.0f} % of the runs last the full duration, the rest fall)")
    print(f"   1 thread:  {one:12.0f} steps/s = {1e6 / one:.3f} us/step   (" +
          ", ".join(f"{x:.0f}" for x in res[1]) + ")")
    if res[2]:
        print(f"   2 threads: {two:12.0f} steps/s = {1e6 / two:.3f} us/step   (" +
              ", ".join(f"{x:.0f}" for x in res[2]) + ")")
        print(f"   2-core / 1-core: {two / one:.2f} x")
    load_after = os.getloadavg()

    result = {
        "reference_us_per_stride": ref_med,
        "fast_us_per_stride": fast_med,
        "batch_strides_per_s_1core": one,
        "batch_strides_per_s_2cores": two if res[2] else None,
        "speedup_fast_vs_reference": ref_med / fast_med,
        "speedup_2cores_vs_1core": (two / one) if res[2] else None,
        "batch_us_per_stride_1core": 1e6 / one,
        "fast_single_run_60s_integrator_ms": med(kern) * 1e3,
        "fast_single_run_60s_call_ms": med(call) * 1e3,
        "samples": {"reference_us_per_stride": ref_us, "fast_us_per_stride": fast_us,
                    "batch_strides_per_s_1core": res[1], "batch_strides_per_s_2cores": res[2]},
        "steps": {"same_runs": fast_steps, "single_run": single_steps, "batch": steps_batch},
        "batch_ok_fraction": ok_frac,
        "targets": {
            "batch_1core_le_5us_per_stride": 1e6 / one <= 5.0,
            "fast_ge_300x_reference": ref_med / fast_med >= 300.0,
            "two_cores_ge_1_8x": bool(res[2]) and two / one >= 1.8,
        },
        "settings": asdict(settings),
        "machine": {"cpu_count": os.cpu_count(), "numba_threads": max_threads, "python": platform.python_version(),
                    "numba": numba.__version__, "numpy": np.__version__,
                    "loadavg_before": load_before, "loadavg_after": load_after},
    }
    print("\ntargets:", result["targets"])
    if max(load_before[0], load_after[0]) > 1.0:
        print(f"note: load average {load_before[0]:.2f} before / {load_after[0]:.2f} after on "
              f"{os.cpu_count()} cores: other processes shared the CPUs; the 2-core ratio is a lower bound")
    if args.json:
        from slip_env.files import atomic_write_json

        atomic_write_json(args.json, result, indent=2)  # valid JSON: NaN/inf as null
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
