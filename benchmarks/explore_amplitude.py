"""Which model parameter can move the vertical amplitude at the target stride? (the
first step toward a fourth tactic: the actuator's reach).

    python -m benchmarks.explore_amplitude [--participants P1,P2,P3,P4]

A once-per-step tactic that settles acts, in steady state, like a constant change of the parameter
it drives. So the reach of each candidate actuator is bounded by what a *static* change of that
parameter does: for each runner and each candidate (leg rest length L0, stiffness k, damping c,
the push-off's base force F_in0), scale it over a range, bisect E_ref (weights at Table 4) back onto
the runner's experimental stride, and print the steady amplitude (the project's default
definition) against Table 5's experimental amplitude. A candidate that cannot bring the amplitude
to the experiment at the target stride, within its physical range, cannot be the fourth tactic's
actuator.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any


CANDIDATES = {
    "l0_m": (0.90, 0.95, 1.0, 1.05, 1.10),
    "k_n_per_m": (0.6, 0.8, 1.0, 1.25, 1.5),
    "c_ns_per_m": (0.0, 0.5, 1.0, 2.0, 4.0),
    "f_in0_n": (0.0, 0.5, 1.0, 1.5, 2.0),
}
"""Each candidate parameter and the factors it is scaled by (1 = the runner's own)."""


def at_stride(p: Any, stride_m: float, lo: float, hi: float) -> tuple[float, Any] | None:
    """E_ref in [lo, hi] whose steady stride is ``stride_m`` (bisection; the stride grows with E_ref
    near the target) and its summary; None if the bracket does not hold it or a run falls."""
    from slip_env import simulate

    def run(e: float) -> Any:
        return simulate(p, p.table4_weights, e).summary

    centre, step = 0.5 * (lo + hi), 2.0  # bracket the stride by stepping out from the centre
    lo = hi = centre
    s_lo = s_hi = run(centre)
    while s_lo.status == "ok" and s_lo.stride_m > stride_m and lo - step >= centre - 60.0:
        lo -= step
        s_lo = run(lo)
    while s_hi.status == "ok" and s_hi.stride_m < stride_m and hi + step <= centre + 60.0:
        hi += step
        s_hi = run(hi)
    if s_lo.status != "ok" or s_hi.status != "ok" or not (s_lo.stride_m <= stride_m <= s_hi.stride_m):
        return None
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        s = run(mid)
        if s.status != "ok":
            return None
        if s.stride_m < stride_m:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-3:
            break
    return mid, s


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--participants", default="P1,P2,P3,P4")
    a = ap.parse_args(argv)
    from slip_env.model.participants import get_participant

    print(f"{'runner':6} {'parameter':11} {'factor':>6} {'E_ref J':>8} {'stride m':>9} {'amp mm':>7} "
          f"{'exp mm':>7} {'amp - exp':>9}")
    for name in a.participants.split(","):
        base = get_participant(name)
        t = base.targets()
        for param, factors in CANDIDATES.items():
            for f in factors:
                p = base.replace(**{param: getattr(base, param) * f})
                e0 = p.table4_e_ref_j
                found = at_stride(p, t.stride_m, e0 - 60.0, e0 + 60.0)
                if found is None:
                    print(f"{name:6} {param:11} {f:6.2f} {'':>8} {'(no stable run at the target stride)':>30}")
                    continue
                e, s = found
                print(f"{name:6} {param:11} {f:6.2f} {e:8.2f} {s.stride_m:9.4f} {s.amplitude_mm:7.1f} "
                      f"{t.amplitude_mm:7.1f} {s.amplitude_mm - t.amplitude_mm:+9.1f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
