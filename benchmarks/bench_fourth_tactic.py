"""The fourth tactic's targets, measured (docs/MODEL.md, "The fourth
tactic").

    python -m benchmarks.bench_fourth_tactic [--out DIR] [--evals 1200] [--json FILE]

Runners: P1-P4; the identified P2 (a synthetic NOISY trial -> ``identify``, whose TOML
carries the trial's amplitude); 12 perturbed runners, three around each of P1-P4 (m +-10 %, k +-15 %,
c +-30 %, L0 +-3 %, seeded), each with its base participant's experimental targets (Table 5: the same
human gait asked of a slightly different body).

Every runner is tuned by CMA-ES (:func:`agents.cmaes.run_cmaes`, seed 0, ``--evals`` 60 s runs)
matching stride, cadence and amplitude together (``match="stride,cadence,amplitude"``):

* ``3 tactics``: the paper's model (weights and E_ref);
* ``4 tactics (<actuator>)``: with T_p on each candidate actuator (w_p as a fifth dimension).

Printed per runner and model: the errors of the best run against the targets, whether it lasted
60 s and settled, the 95 % Welch CI of the amplitude difference (simulation steps of the steady
window vs the target's mean and SD, ``analysis.metrics.welch_ci``; runners without an SD use the
P-base's), whether all three targets are met (|stride| <= 2 mm, |cadence| <= 0.01 steps/s,
|amplitude| <= 2 mm) and the cost in simulated strides.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from slip_env.files import atomic_write


MODELS = ("off", "landing_angle", "rest_length", "push_angle")
BASES = ("P1", "P2", "P3", "P4")


def perturbed_runners(n: int = 12, seed: int = 2025) -> list:
    """``n`` perturbed runners around P1-P4 (cycled) with their base's experimental targets; a draw
    whose three-tactic Table 4 run falls is redrawn."""
    from slip_env import simulate
    from slip_env.model.participants import get_participant
    from benchmarks.sweep_online import perturbed_body

    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        b = get_participant(BASES[len(out) % 4])
        q = perturbed_body(b, rng)
        if simulate(q).status != "ok":
            continue
        out.append(dataclasses.replace(q, name=f"{b.name}-perturbed{len(out)}", experiment=b.experiment))
    return out


def tune(p: Any, model: str, evals: int) -> dict[str, Any]:
    from agents.cmaes import CMAESConfig, run_cmaes
    from slip_env import simulate
    from slip_env.analysis.metrics import experimental_n, welch_ci, window_samples
    from slip_env.measure import meets_target
    from slip_env.model.options import ModelOptions

    o = ModelOptions(potential_tactic=model)
    t0 = time.perf_counter()
    r = run_cmaes(p, CMAESConfig(seed=0, max_evals=evals, threads=1), options=o, match="stride,cadence,amplitude")
    tgt = p.targets()
    run = simulate(p, r.strategy, options=o)
    s = run.summary
    ci = None
    if s.n_window >= 2:
        amps = window_samples(run)["amplitude_mm"]
        ci = welch_ci(float(np.mean(amps)), float(np.std(amps, ddof=1)), len(amps), tgt.amplitude_mm,
                      tgt.amplitude_sd_mm, experimental_n(p))
    es, ec, ea = s.stride_m - tgt.stride_m, s.cadence_hz - tgt.cadence_hz, (s.amplitude_mm - tgt.amplitude_mm) * 1e-3
    met = s.status == "ok" and s.settled and meets_target(es, ec, amplitude_error_m=ea)
    return dict(participant=p.name, model=model, weights=list(r.weights), e_ref_j=r.e_ref_j, status=s.status,
                settled=s.settled, stride_error_mm=es * 1e3, cadence_error_hz=ec, amplitude_error_mm=ea * 1e3,
                amplitude_ci_mm=None if ci is None else [ci.lo, ci.hi], met=bool(met),
                ci_within_3mm=bool(ci is not None and -3.0 <= ci.lo and ci.hi <= 3.0),
                strides_simulated=r.strides_simulated, wall_s=time.perf_counter() - t0)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="bench_fourth_tactic", help="directory for the identified runner's files")
    ap.add_argument("--evals", type=int, default=1200, help="CMA-ES budget in 60 s runs per runner and model")
    ap.add_argument("--json", help="write the rows as JSON")
    ap.add_argument("--runners", default="paper,identified,perturbed", help="groups to run")
    a = ap.parse_args(argv)
    if a.evals < 8:
        ap.error("--evals must be >= 8 (one CMA-ES generation)")
    from benchmarks.bench_v1 import identified_p2
    from slip_env.model.participants import get_participant

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    groups = set(a.runners.split(","))
    runners = []
    if "paper" in groups:
        runners += [("paper", get_participant(n)) for n in BASES]
    if "identified" in groups:
        runners.append(("identified", get_participant(identified_p2(out))))
    if "perturbed" in groups:
        runners += [("perturbed", q) for q in perturbed_runners()]
    rows = []
    print(f"{'group':10} {'runner':16} {'model':14} {'status':>8} {'settled':>7} {'stride mm':>9} {'cad Hz':>8} "
          f"{'amp mm':>7} {'amp 95% CI mm':>17} {'met':>4} {'strides':>9}")
    for group, p in runners:
        for model in MODELS:
            r = tune(p, model, a.evals)
            r["group"] = group
            rows.append(r)
            ci = "-" if r["amplitude_ci_mm"] is None else "[{:+.2f}, {:+.2f}]".format(*r["amplitude_ci_mm"])
            print(f"{group:10} {p.name:16} {'3 tactics' if model == 'off' else model:14} {r['status'][:8]:>8} "
                  f"{str(r['settled']):>7} {r['stride_error_mm']:+9.2f} {r['cadence_error_hz']:+8.4f} "
                  f"{r['amplitude_error_mm']:+7.2f} {ci:>17} {'yes' if r['met'] else 'no':>4} {r['strides_simulated']:9,d}",
                  flush=True)
    print("met all three targets (stable 60 s, settled, |stride| <= 2 mm, |cadence| <= 0.01, |amplitude| <= 2 mm):")
    for group in ("paper", "identified", "perturbed"):
        for model in MODELS:
            sel = [r for r in rows if r["group"] == group and r["model"] == model]
            if sel:
                print(f"  {group:10} {'3 tactics' if model == 'off' else model:14} {sum(r['met'] for r in sel)}/{len(sel)}"
                      f"   amplitude CI within +-3 mm: {sum(r['ci_within_3mm'] for r in sel)}/{len(sel)}"
                      f"   median |amplitude error| {np.median([abs(r['amplitude_error_mm']) for r in sel]):.2f} mm")
    if a.json:
        atomic_write(a.json, json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
