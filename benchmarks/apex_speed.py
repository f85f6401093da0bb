"""The apex speed of the real runners by both rules of ``identify --apex-speed`` (docs/MODEL.md,
"Real runners", "The apex speed of a marker COG").

    python -m benchmarks.apex_speed --data DIR [--search] [--swap]

``--data`` holds the Fukuchi et al. 2017 trials (PeerJ 5:e3298; ``RBDS008runT35forces.txt``,
``RBDS008runT35markers.txt``, ``RBDS002runT45forces.txt``, ``RBDS002runT45markers.txt``). For each
trial, COG method (``pelvis``, ``grf``) and apex-speed rule (``cog``, ``impulse``) it prints the
identified apex speed vx0 (mean over the flights, and its SD over them), the COG's mean speed over the belt, the COG's horizontal speed over the
first and the second half of each flight (a line fitted to each half, mean over the flights: the
centre of mass keeps one speed in flight), the flight energy E_ref and its margin over E_min (the
energy of standing at the touchdown height at v_ref). With ``--search`` it also runs the base-gain
search of ``benchmarks/real_runners.py`` (41,943 runs) and 60 s with the default strategy (weights 1,
E_ref = the measured flight energy) from the measured apex, with the gains found. With ``--swap``,
for runner 2 with the pelvis COG, the same search and run with one quantity of ``impulse`` at a
time: its E_ref with the ``cog`` vx0, and its vx0 with the ``cog`` E_ref.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

TRIALS = (("RBDS008runT35", 3.5), ("RBDS002runT45", 4.5))
"""(trial, belt speed m/s) of Fukuchi et al. 2017."""


def half_flight_speeds(ident) -> tuple[float, float]:
    """Mean over the flights of the COG's horizontal speed in the first and the second half."""
    d = ident.diagnostics
    sig = d.signals
    early, late = [], []
    for s0, s1 in zip(d.stances[:-1], d.stances[1:]):
        a, b = s0.b, s1.a
        m = (a + b) // 2
        early.append(np.polyfit(sig.t[a:m] - sig.t[a], sig.gx[a:m], 1)[0])
        late.append(np.polyfit(sig.t[m:b] - sig.t[m], sig.gx[m:b], 1)[0])
    return float(np.mean(early)), float(np.mean(late))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True, help="directory of the Fukuchi et al. 2017 trials")
    ap.add_argument("--search", action="store_true", help="also search base gains and run 60 s with them")
    ap.add_argument("--swap", action="store_true", help="runner 2, pelvis: the impulse E_ref or vx0 alone")
    a = ap.parse_args(argv)
    from slip_env.identify import IdentifyConfig, identify, to_participant
    from slip_env.identify.cog import PELVIS_MARKERS, assemble_trial
    from slip_env.identify.readers import read_forces, read_markers

    data = Path(a.data)
    made = {}
    print("| trial | COG | apex speed | vx0 m/s (SD) | mean speed m/s | COG speed, 1st / 2nd half of flight m/s | "
          "E_ref J | E_ref - E_min J |" + (" gains found K_k/K_theta/K_f (runs without a fall) | 60 s |"
                                          if a.search else ""))
    print("|---|---|---|---|---|---|---|---|" + ("---|---|" if a.search else ""))
    for trial, v in TRIALS:
        forces = read_forces(str(data / f"{trial}forces.txt"), None, "+x,+y")
        markers = read_markers(str(data / f"{trial}markers.txt"), None, "+x,+y")
        for cog in ("pelvis", "grf"):
            cols, _ = assemble_trial(forces, markers, cog, list(PELVIS_MARKERS), None)
            for rule in ("cog", "impulse"):
                ident = identify(cols, belt_speed_mps=v, v_ref_mps=v, config=IdentifyConfig(apex_speed=rule))
                p = to_participant(ident, name=f"{trial}_{cog}_{rule}")
                made[trial, cog, rule] = p
                e1, e2 = half_flight_speeds(ident)
                sd = float(np.std([fl.vx_mps for fl in ident.diagnostics.flights], ddof=1))
                line = (f"| {trial} | {cog} | {rule} | {ident.vx0_mps:.4f} ({sd:.4f}) | {ident.speed_mps:.4f} | {e1:.4f} / {e2:.4f} "
                        f"| {p.table4_e_ref_j:.2f} | {p.table4_e_ref_j - p.e_min_j:.1f} |")
                if a.search:
                    line += search_and_run(p)
                print(line, flush=True)
    if a.swap:
        c, i = made["RBDS002runT45", "pelvis", "cog"], made["RBDS002runT45", "pelvis", "impulse"]
        print("\n| runner 2, pelvis, cog with | vx0 m/s | E_ref J | gains found (runs without a fall) | 60 s |")
        print("|---|---|---|---|---|")
        for label, q in (("the impulse E_ref", c.replace(table4_e_ref_j=i.table4_e_ref_j)),
                         ("the impulse vx0", c.replace(vx0_mps=i.vx0_mps))):
            print(f"| {label} | {q.vx0_mps:.4f} | {q.table4_e_ref_j:.2f} |" + search_and_run(q), flush=True)
    return 0


def search_and_run(p) -> str:
    from agents.base_gains import search, with_gains
    from slip_env import simulate

    from .real_runners import GAIN_GRID

    res = search(p, **GAIN_GRID, progress=False)
    ok = res.status_counts.get("ok", 0)
    if res.best is None:
        return f" none ({ok} of {res.n_runs:,}) | - |"
    b, q = res.best, with_gains(p, res)
    s = simulate(q, weights=(1.0, 1.0, 1.0), e_ref_j=q.table4_e_ref_j, duration_s=60.0).summary
    return (f" {b.k_k_base:g}/{b.k_theta_base:g}/{b.k_f_base:g} ({ok} of {res.n_runs:,}) | {s.status}, {s.n_steps} steps, "
            f"stride {s.stride_m:.4f} m{', settled' if s.settled else ''} |")


if __name__ == "__main__":
    sys.exit(main())
