"""The simulator's physics and agreement targets, measured and printed.

    python -m benchmarks.validate_sim [--json FILE]

* Energy: c = 0, f_in = 0, all tactics off (weights 0): the flight energy of the first 10 steps
  against the initial apex energy, reference (target 1e-9 relative) and fast (1e-7). P1-P4 start from
  Table 2 except that theta0 is moved to an angle at which the passive runner lasts 10 steps (the
  passive SLIP is not self-stable, MODEL-NOTES point 1).
* Agreement: fast vs reference over the first 50 steps of each participant's Table 4 run: per-step
  touchdown x and apex height (target 1e-6 m) and the summaries (target 1e-5 relative).
"""

from __future__ import annotations

import argparse

import numpy as np

from slip_env import PARTICIPANTS, simulate
from slip_env.model import kernel as K

PASSIVE_THETA0_DEG = {"P1": 10.6, "P2": 11.25, "P3": 10.25, "P4": 11.55}
SUMMARY_KEYS = ("stride_m", "cadence_hz", "speed_mps", "amplitude_mm", "stride_sd_m", "cadence_sd_hz")


def energy_drift(name: str, integrator: str) -> tuple[float, int]:
    p = PARTICIPANTS[name]
    run = simulate(p, weights=(0, 0, 0), duration_s=6.0, integrator=integrator, c=0,
                   theta0=PASSIVE_THETA0_DEG[name])
    e = run.column("energy_j")[:10]
    e0 = 0.5 * p.mass_kg * p.vx0_mps**2 + p.mass_kg * run.params[K.P_G] * p.y0_m  # initial apex energy
    return float(np.abs(e / e0 - 1).max()), len(e)


def agreement(name: str) -> dict[str, float]:
    fast = simulate(name)
    ref = simulate(name, integrator="reference")
    n = min(50, fast.n_complete, ref.n_complete)
    out = {
        "touchdown_x_m": float(np.abs(fast.records[:n, K.R_TD_X] - ref.records[:n, K.R_TD_X]).max()),
        "apex_height_m": float(np.abs(fast.records[:n, K.R_APEX_Y] - ref.records[:n, K.R_APEX_Y]).max()),
        "steps": n,
    }
    fs, rs = fast.summary, ref.summary
    out["summary_rel"] = max(abs(getattr(fs, k) - getattr(rs, k)) / abs(getattr(rs, k)) for k in SUMMARY_KEYS)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", help="write the measurements here")
    args = ap.parse_args(argv)
    res: dict[str, dict] = {"energy": {}, "agreement": {}}
    print("energy drift, 10 steps, c = 0, f_in = 0, weights 0 (max |E/E0 - 1|):")
    for name in PARTICIPANTS:
        row = {integ: energy_drift(name, integ) for integ in ("reference", "fast")}
        res["energy"][name] = {k: v[0] for k, v in row.items()}
        print(f"  {name}: reference {row['reference'][0]:.2e} ({row['reference'][1]} steps, target 1e-9)   "
              f"fast {row['fast'][0]:.2e} ({row['fast'][1]} steps, target 1e-7)")
    print("fast vs reference, Table 4 runs, first 50 steps:")
    for name in PARTICIPANTS:
        a = agreement(name)
        res["agreement"][name] = a
        print(f"  {name}: touchdown x {a['touchdown_x_m']:.2e} m, apex height {a['apex_height_m']:.2e} m "
              f"(target 1e-6 m); summaries {a['summary_rel']:.2e} relative (target 1e-5)")
    ok = (all(v["reference"] <= 1e-9 and v["fast"] <= 1e-7 for v in res["energy"].values())
          and all(a["touchdown_x_m"] <= 1e-6 and a["apex_height_m"] <= 1e-6 and a["summary_rel"] <= 1e-5
                  for a in res["agreement"].values()))
    print("all targets met:", "yes" if ok else "NO")
    if args.json:
        from slip_env.files import atomic_write_json

        atomic_write_json(args.json, res, indent=1)  # valid JSON: NaN/inf as null
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
