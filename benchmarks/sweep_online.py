"""How the online integral tuner's gain and start were chosen (agents.baseline.IntegralTuner).

    python -m benchmarks.sweep_online                 # g in {5, 10, 20} x start in {50, 75, 100} J: ~10 s
    python -m benchmarks.sweep_online --gains 10 --starts 75

For each (g, E_ref start = E_min + s) it runs one deterministic 60 s SlipRun-v0 episode per runner
and prints how many met the accuracy target (|stride error| <= 2 mm, |cadence error| <= 0.01
steps/s over the steady window), the falls, the worst |stride error| and the time to target
(slip_env.measure.time_to_target: the apex time from which every step's stride stays within 2 mm):

* P1-P4 (the choice is made on these);
* 12 held-out perturbed runners (m +-10 %, k +-15 %, c +-30 %, L0 +-3 % around P1-P4, E_min by
  the formula of section 3.2.3), each with a feasible target: the stride and cadence of a
  weights-1 run at E_min + U(20, 80) J that did not fall (seeded: --seed);
* the same runners with init_noise = 1, 3 episodes each.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from typing import Any

import numpy as np


from agents.baseline import IntegralTuner
from agents.evaluate import evaluate_policy
from slip_env.measure import meets_target
from slip_env.model.participants import GaitStats, get_participant
from slip_env.simulate import simulate

BASES = ("P1", "P2", "P3", "P4")


def perturbed_body(b: Any, rng: np.random.Generator) -> Any:
    """``b`` with m +-10 %, k +-15 %, c +-30 % and L0 +-3 % (uniform draws of ``rng``, in that
    order) and E_min from the formula (section 3.2.3)."""
    q = b.replace(mass_kg=b.mass_kg * rng.uniform(0.9, 1.1), k_n_per_m=b.k_n_per_m * rng.uniform(0.85, 1.15),
                  c_ns_per_m=b.c_ns_per_m * rng.uniform(0.7, 1.3), l0_m=b.l0_m * rng.uniform(0.97, 1.03))
    return q.replace(e_min_j=q.e_min_formula_j())


def held_out_runners(n: int, seed: int) -> list:
    """``n`` perturbed runners around P1-P4 (cycled), each with a feasible target."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        b = get_participant(BASES[len(out) % 4])
        q = perturbed_body(b, rng)
        s = simulate(q, weights=(1.0, 1.0, 1.0), e_ref_j=q.e_min_j + rng.uniform(20.0, 80.0)).summary
        if s.status != "ok" or not np.isfinite(s.stride_m):
            continue
        out.append(dataclasses.replace(q, name=f"{b.name}-heldout{len(out)}",
                                       experiment=GaitStats(s.stride_m, 0.0, s.cadence_hz, 0.0, s.amplitude_mm, 0.0)))
    return out


def score(gain: float, start: float, runners: list, init_noise: float, n_episodes: int) -> str:
    met = falls = total = 0
    errs: list[float] = []
    times: list[float] = []
    for q in runners:
        ev = evaluate_policy(IntegralTuner(q, gain, start), participant=q, n_episodes=n_episodes,
                             init_noise=init_noise, seed=7)
        for ep in ev.episodes:
            total += 1
            if ep.status != "ok":
                falls += 1
                continue
            es, ec = ep.stride_m - ev.target_stride_m, ep.cadence_hz - ev.target_cadence_hz
            met += int(meets_target(es, ec))
            errs.append(abs(es))
            if ep.time_to_target_s is not None:
                times.append(ep.time_to_target_s)
    worst = f"{1e3 * max(errs):5.2f}" if errs else "  nan"
    ttt = f"{np.median(times):4.1f} s (max {max(times):4.1f} s)" if times else "never"
    return f"met {met:2d}/{total:2d}  falls {falls:2d}  max|stride error| {worst} mm  time to target median {ttt}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--gains", default="5,10,20", help="g values (J/m), comma-separated")
    ap.add_argument("--starts", default="50,75,100", help="start offsets above E_min (J), comma-separated")
    ap.add_argument("--seed", type=int, default=12345, help="seed of the held-out runners")
    a = ap.parse_args(argv)
    gains = [float(x) for x in a.gains.split(",")]
    starts = [float(x) for x in a.starts.split(",")]
    named = [get_participant(p) for p in BASES]
    held = held_out_runners(12, a.seed)
    for g in gains:
        for s in starts:
            for label, group, noise, n in (("P1-P4", named, 0.0, 1), ("held-out", held, 0.0, 1),
                                           ("held-out, init_noise 1", held, 1.0, 3)):
                print(f"g = {g:4g} J/m  start = E_min + {s:3g} J  {label:24s} {score(g, s, group, noise, n)}",
                      flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
