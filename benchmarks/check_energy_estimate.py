"""How close SlipRun-v1's energy estimate E* is (slip_env.strategy.feasible_energy_j; docs/MODEL.md,
"SlipRun-v1's energy estimate").

    python -m benchmarks.check_energy_estimate          # ~30 s

For P1-P4 and the 12 held-out perturbed runners of benchmarks/sweep_online.py it prints E_min, E*,
the E_ref at which weights-1 runs meet the target stride (bisection, 40 halvings of
[E_min, E_min + 150 J]), their difference and the stride error of a weights-1 run at E*.
"""

from __future__ import annotations

import sys


from benchmarks.sweep_online import held_out_runners

from slip_env.model.participants import get_participant
from slip_env.simulate import simulate
from slip_env.strategy import feasible_energy_j


def e_ref_at_target(q, target_m: float) -> float:
    """The E_ref (J) whose weights-1 run has the target stride (a run that falls counts as short)."""
    lo, hi = q.e_min_j, q.e_min_j + 150.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        s = simulate(q, weights=(1.0, 1.0, 1.0), e_ref_j=mid).summary
        lo, hi = (mid, hi) if s.status != "ok" or s.stride_m < target_m else (lo, mid)
    return 0.5 * (lo + hi)


def main() -> int:
    runners = [get_participant(p) for p in ("P1", "P2", "P3", "P4")] + held_out_runners(12, 12345)
    gaps = []
    for q in runners:
        target = q.targets().stride_m
        e_star = feasible_energy_j(q, target)
        e = e_ref_at_target(q, target)
        s = simulate(q, weights=(1.0, 1.0, 1.0), e_ref_j=e_star).summary
        gaps.append(e - e_star)
        print(f"{q.name:14s} E_min {q.e_min_j:7.1f} J  E* {e_star:7.1f} J  E_ref at target {e:7.1f} J  "
              f"E_ref - E* {e - e_star:+5.1f} J  stride error at E* {1e3 * (s.stride_m - target):+7.1f} mm ({s.status})")
    print(f"E_ref - E*: P1-P4 {min(gaps[:4]):+.1f} .. {max(gaps[:4]):+.1f} J, held-out {min(gaps[4:]):+.1f} .. "
          f"{max(gaps[4:]):+.1f} J")
    return 0


if __name__ == "__main__":
    sys.exit(main())
