"""Two-core scaling of ``simulate_batch``: the same batch (two shards from the middle of P1's paper
grid, 8,192 runs of 60 s) on 1 and on 2 numba threads, alternated, medians and pair ratios, in one
process.

    python -m benchmarks.bench_batch_scaling

Target: >= 1.8x on 2 cores."""
import statistics
import time

import numpy as np

from agents.grid import GridSpec
from agents.grid.spec import combos
from slip_env.simulate import simulate_batch

def main() -> int:
    spec = GridSpec.build("P1")
    i0 = spec.n_shards // 2
    runs = []
    for i in (i0, i0 + 1):
        a, b = spec.shard_range(i)
        run, w, e = combos(spec.w_values, spec.e_values, a, b, 3)
        runs.append((w, e))
    w = np.concatenate([r[0] for r in runs]); e = np.concatenate([r[1] for r in runs])
    simulate_batch("P1", w[:4], e[:4], threads=1); simulate_batch("P1", w[:4], e[:4], threads=2)
    t = {1: [], 2: []}
    steps = None
    for rep in range(5):
        for th in (1, 2):
            t0 = time.perf_counter(); out = simulate_batch("P1", w, e, threads=th); t[th].append(time.perf_counter() - t0)
            steps = int(out["n_steps"].sum())
    m1, m2 = statistics.median(t[1]), statistics.median(t[2])
    ratios = [a / b for a, b in zip(t[1], t[2])]
    print(f"{len(e):,} runs of 60 s ({steps:,} steps), 5 alternated repetitions: 1 thread median {m1:.3f} s, "
          f"2 threads median {m2:.3f} s, median pair ratio {statistics.median(ratios):.3f}x "
          f"(pairs {', '.join(f'{r:.2f}' for r in ratios)}); {m1 / steps * 1e6:.3f} us/step on 1 thread")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
