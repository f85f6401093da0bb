"""CMA-ES from a participant's own Table 4 strategy at several step sizes (evidence for
``agents.train.CMAES_TABLE4_SIGMA0``; docs/MODEL.md, "Real runners").

    python -m benchmarks.cmaes_start_sigma RUNNER.toml [RUNNER.toml ...] [--sigma 0.05,0.1,0.3]

For each runner (a participant TOML, e.g. written by ``python -m agents.base_gains --out``) and
each sigma0: ``agents.cmaes.run_cmaes`` with 1,200 runs of 60 s from x0 = Table 4's weights and
E_ref in action units; prints the best run's errors against the runner's targets and the cost.
"""

from __future__ import annotations

import argparse
import sys



def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runners", nargs="+")
    ap.add_argument("--sigma", default="0.05,0.1,0.3")
    ap.add_argument("--evals", type=int, default=1200)
    a = ap.parse_args(argv)
    from agents.cmaes import CMAESConfig, run_cmaes
    from slip_env.model.participants import load_participant
    from slip_env.strategy import strategy_to_action

    for f in a.runners:
        p = load_participant(f)
        x0 = tuple(float(min(max(v, -1.0), 1.0)) for v in strategy_to_action(p.table4_weights, p.table4_e_ref_j,
                                                                              p.e_min_j))
        for s0 in (float(s) for s in a.sigma.split(",")):
            r = run_cmaes(p, CMAESConfig(x0=x0, sigma0=s0, max_evals=a.evals))
            print(f"{p.name} sigma0 {s0:g}: {r.status}, stride {r.stride_error_m * 1e3:+.2f} mm, cadence "
                  f"{r.cadence_error_hz:+.4f} /s, amplitude {r.amplitude_error_mm:+.2f} mm, E_ref {r.e_ref_j:.2f} J, "
                  f"{r.evals} runs, {r.strides_simulated:,} steps, to target {r.strides_to_target}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
