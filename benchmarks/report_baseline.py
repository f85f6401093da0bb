"""Baseline report: TacticsPolicy on SlipRun-v0 for every participant, base gains and Table 4.

    python -m benchmarks.report_baseline                # all four participants
    python -m benchmarks.report_baseline --json baseline.json --participants P1 P3

For each participant two constant policies run through the shared evaluation
(:func:`agents.evaluate.evaluate_policy`, one deterministic 60 s episode from Table 2's start):

* ``base``: weights (1, 1, 1), i.e. the base gains of Table 3, with Table 4's E_ref;
* ``table4``: Table 4's weights and E_ref.

Printed: mean return under the default reward, steady stride / cadence (last
``ModelOptions.window_s`` = 20 s) against the Table 5 experimental targets, speed, amplitude,
and a cross-check that the env's steady state equals ``simulate()``'s summary.
"""

from __future__ import annotations

import argparse
import sys

from agents.baseline import TacticsPolicy
from agents.evaluate import evaluate_policy
from slip_env import PARTICIPANTS, simulate


def report(names: list[str]) -> list[dict]:
    rows = []
    for name in names:
        for label, pi in (("base", TacticsPolicy.base_gains(name)), ("table4", TacticsPolicy.table4(name))):
            ev = evaluate_policy(pi, participant=name)
            s = simulate(name, weights=ev.weights, e_ref_j=ev.e_ref_j).summary
            agree = abs(ev.stride_m - s.stride_m) <= 1e-12 and abs(ev.cadence_hz - s.cadence_hz) <= 1e-12
            rows.append({"participant": name, "policy": label, **ev.as_dict(), "matches_simulate": agree})
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="TacticsPolicy baseline on SlipRun-v0 (base gains and Table 4)")
    ap.add_argument("--participants", nargs="+", default=list(PARTICIPANTS))
    ap.add_argument("--json", default=None, help="also write the rows to this JSON file")
    args = ap.parse_args(argv)
    unknown = [p for p in args.participants if p.upper() not in PARTICIPANTS]
    if unknown:
        print(f"error: unknown participant(s) {unknown}; known: {', '.join(PARTICIPANTS)}", file=sys.stderr)
        return 2
    rows = report([p.upper() for p in args.participants])
    head = (f"{'P':<3}{'policy':<8}{'w_k':>5}{'w_th':>5}{'w_f':>5}{'E_ref J':>9}{'return':>11}{'stride m':>10}"
            f"{'target':>8}{'err mm':>8}{'cadence':>9}{'target':>8}{'err':>8}{'speed':>7}{'amp mm':>8}{'falls':>6}"
            f"{'=sim':>5}")
    print(head)
    print("-" * len(head))
    for r in rows:
        w = r["weights"]
        print(f"{r['participant']:<3}{r['policy']:<8}{w[0]:>5.2f}{w[1]:>5.2f}{w[2]:>5.2f}{r['e_ref_j']:>9.1f}"
              f"{r['mean_return']:>11.1f}{r['stride_m']:>10.4f}{r['target_stride_m']:>8.3f}"
              f"{r['stride_error_m'] * 1e3:>8.1f}{r['cadence_hz']:>9.4f}{r['target_cadence_hz']:>8.2f}"
              f"{r['cadence_error_hz']:>8.4f}{r['speed_mps']:>7.3f}{r['amplitude_mm']:>8.1f}{r['n_falls']:>6}"
              f"{'yes' if r['matches_simulate'] else 'NO':>5}")
    print("return: default reward (scales 5 mm, 0.02 steps/s, 0.02 m/s; term clip 100), one 60 s episode; "
          "steady values over the last 20 s; targets = Table 5 experimental means")
    if args.json:
        from slip_env.files import atomic_write_json

        atomic_write_json(args.json, rows, indent=2)  # valid JSON: NaN/inf as null
        print("wrote", args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
