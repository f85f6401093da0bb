"""Does ``identify --refine simulate`` stop in a local minimum? Random starts in its box
(docs/MODEL.md, "Real runners", "Simulation-based fit").

    python -m benchmarks.simfit_starts --data DIR [--trial RBDS008runT35] [--speed 3.5] [--cog pelvis]
        [--starts 20] [--evals 150]

``--data`` holds the Fukuchi et al. 2017 trials (PeerJ 5:e3298). The trial is identified as
``identify`` does, then the refinement's least squares runs from ``--starts`` points drawn
uniformly (seed 0) from the middle 90 % of each parameter's normalised box, ``--evals``
simulations each. Prints one line per start, sorted by cost: the cost, the parameters and the
one-step gait's stride / cadence / amplitude errors and GRF curve RMS difference (or the status
of the failed step).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np



def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--trial", default="RBDS008runT35")
    ap.add_argument("--speed", type=float, default=3.5, help="belt speed (m/s)")
    ap.add_argument("--cog", default="pelvis", choices=("pelvis", "grf"))
    ap.add_argument("--starts", type=int, default=20)
    ap.add_argument("--evals", type=int, default=150)
    a = ap.parse_args(argv)
    from scipy.optimize import least_squares

    from slip_env.identify import identify, to_participant
    from slip_env.identify.cog import assemble_trial
    from slip_env.identify.readers import read_forces, read_markers
    from slip_env.identify.simfit import DIFF_STEP, SimulationBudgetSpent, RefineProblem

    data = Path(a.data)
    cols, _ = assemble_trial(read_forces(data / f"{a.trial}forces.txt"), read_markers(data / f"{a.trial}markers.txt"),
                             a.cog)
    ident = identify(cols, v_ref_mps=a.speed, belt_speed_mps=a.speed)
    p, e = to_participant(ident, "runner"), ident.experiment
    rng = np.random.default_rng(0)
    lines = []
    t0 = time.perf_counter()
    for _ in range(a.starts):
        pr = RefineProblem(ident, p, a.evals)
        x0 = rng.uniform(0.05, 0.95, 5)
        try:
            least_squares(pr.fun, x0, bounds=(0.0, 1.0), method="trf", diff_step=DIFF_STEP, x_scale=1.0,
                          max_nfev=a.evals)
        except SimulationBudgetSpent:
            pass
        q = pr.to_q(pr.best_x)
        _, g = pr.simulate(q)
        head = f"{pr.best_cost:10.4g}"
        if g.stride_m is None:
            lines.append((pr.best_cost, f"{head} {g.status}"))
        else:
            lines.append((pr.best_cost, f"{head} k {q[0]:.0f} c {q[1]:.1f} L0 {q[2]:.4f} f_push {q[3]:.1f} theta0 "
                                        f"{q[4]:.2f} | {1e3 * (g.stride_m - e.stride_m):+.1f} mm "
                                        f"{g.cadence_hz - e.cadence_hz:+.4f} /s {g.amplitude_mm - e.amplitude_mm:+.2f} mm "
                                        f"GRF {g.grf_rms_n:.0f} N"))
    for _, line in sorted(lines, key=lambda x: x[0]):
        print(line)
    print(f"{a.starts} starts in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
