"""The simulation-based refinement (``identify --refine simulate``) on the real runners, against the
default least-squares fit (docs/MODEL.md, "Real runners", "Simulation-based fit").

    python -m benchmarks.simfit_real --data DIR [--evals 300]

``--data`` holds the Fukuchi et al. 2017 trials (PeerJ 5:e3298; ``RBDS008runT35forces.txt``,
``RBDS008runT35markers.txt``, ``RBDS002runT45forces.txt``, ``RBDS002runT45markers.txt``, 30 s each).
For each trial and COG method (pelvis, grf), with and without the refinement:

1. ``python -m slip_env identify ... [--refine simulate]`` timed (start-up included);
2. the same in-process: the parameters, and the open-loop simulated gait the refinement fits (the
   tactics off, one step from the measured apex) against the measured stride, cadence, amplitude;
3. 60 s with the default strategy (weights 1, E_ref = the measured flight energy) and the base
   gains ``identify`` writes (Table 3, nearest in mass);
4. ``agents.base_gains.search`` at v_ref (the grid of benchmarks/real_runners.py) and 60 s with the
   default strategy and the gains found;
5. with those gains, CMA-ES from Table 4's strategy (``train.py --cmaes-start table4``: weights 1,
   the measured E_ref, step 0.1; 1,200 runs of 60 s) tuned to the measured stride and cadence: the
   amplitude then is the model's amplitude at the measured gait (the paper's Table 5 comparison).

Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

TRIALS = (("RBDS008runT35", 3.5), ("RBDS002runT45", 4.5))
COGS = ("pelvis", "grf")
GAIN_GRID = dict(kk=(-8000.0, 0.0, 250.0), kth=(0.0, 0.6, 0.02), kf=(0.0, 80.0, 2.0))


def run60(p):
    from slip_env import simulate

    s = simulate(p, weights=(1.0, 1.0, 1.0), e_ref_j=p.table4_e_ref_j, duration_s=60.0).summary
    return s


def err(s, t) -> str:
    if s.n_window == 0:
        return f"{s.status} ({s.n_steps} steps)"
    return (f"{(s.stride_m - t.stride_m) * 1e3:+.1f} / {s.cadence_hz - t.cadence_hz:+.4f} / "
            f"{s.amplitude_mm - t.amplitude_mm:+.1f}" + ("" if s.status == "ok" else f" ({s.status}, {s.n_steps} steps)")
            + ("" if s.status != "ok" or s.settled else " (not settled)"))


def gait_err(g, t) -> str:
    if g.stride_m is None:
        return g.status
    return (f"{(g.stride_m - t.stride_m) * 1e3:+.1f} / {g.cadence_hz - t.cadence_hz:+.4f} / "
            f"{g.amplitude_mm - t.amplitude_mm:+.1f}; GRF {g.grf_rms_n:.0f} N")


def cmaes_table4(q, t) -> str:
    """CMA-ES as ``train.py --cmaes-start table4`` (agents.train's start and step), 1,200 runs."""
    import dataclasses

    import numpy as np

    from agents.cmaes import CMAESConfig, run_cmaes
    from agents.train import CMAES_TABLE4_SIGMA0
    from slip_env import simulate
    from slip_env.strategy import strategy_to_action

    x0 = [float(np.clip(v, -1.0, 1.0)) for v in strategy_to_action(q.table4_weights, q.table4_e_ref_j, q.e_min_j)]
    cfg = dataclasses.replace(CMAESConfig(seed=0, max_evals=1200), x0=tuple(x0), sigma0=CMAES_TABLE4_SIGMA0)
    r = run_cmaes(q, cfg)
    s = simulate(q, r.strategy).summary
    met = abs(s.stride_m - t.stride_m) <= 0.002 and abs(s.cadence_hz - t.cadence_hz) <= 0.01 and s.settled
    return err(s, t) + (" (met)" if met else "")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True, help="directory of the Fukuchi et al. 2017 trials")
    ap.add_argument("--evals", type=int, default=300, help="--refine-evals [300]")
    ap.add_argument("--no-gains", action="store_true", help="skip the base-gain searches")
    a = ap.parse_args(argv)
    from agents.base_gains import search, with_gains
    from slip_env.identify import identify, to_participant
    from slip_env.identify.cog import assemble_trial
    from slip_env.identify.readers import read_forces, read_markers
    from slip_env.identify.simfit import apply, refine_by_simulation

    data = Path(a.data)
    tmp = tempfile.mkdtemp(prefix="simfit_")
    rows = []
    for trial, v in TRIALS:
        f, m = read_forces(data / f"{trial}forces.txt"), read_markers(data / f"{trial}markers.txt")
        for cog in COGS:
            cols, _ = assemble_trial(f, m, cog)
            ident = identify(cols, belt_speed_mps=v, v_ref_mps=v)
            t = ident.experiment
            p0 = to_participant(ident, "runner")
            fit = refine_by_simulation(ident, p0, a.evals)
            for refine in ("none", "simulate"):
                cmd = [sys.executable, "-m", "slip_env", "identify", "--grf", str(data / f"{trial}forces.txt"),
                       "--markers", str(data / f"{trial}markers.txt"), "--belt-speed", str(v), "--cog", cog,
                       "--out", str(Path(tmp) / f"simfit_{trial}_{cog}_{refine}.toml"),
                       "--refine", refine] + (["--refine-evals", str(a.evals)] if refine == "simulate" else [])
                t0 = time.perf_counter()
                r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
                wall = time.perf_counter() - t0
                idn = ident if refine == "none" else apply(ident, fit)
                p = to_participant(idn, "runner")
                g = fit.start_gait if refine == "none" else fit.best_gait
                s3 = run60(p)
                srch, tuned = "-", "-"
                if not a.no_gains:
                    res = search(p, **GAIN_GRID, progress=False)
                    if res.best is None:
                        srch = "no gains settle"
                    else:
                        b = res.best
                        q = with_gains(p, res)
                        srch = f"{b.k_k_base:g}/{b.k_theta_base:g}/{b.k_f_base:g}: " + err(run60(q), t)
                        tuned = cmaes_table4(q, t)
                rows.append((trial[:7], cog, refine, f"{idn.k_n_per_m:.0f}", f"{idn.c_ns_per_m:.1f}", f"{idn.l0_m:.4f}",
                             f"{idn.f_push_n:.1f}", f"{idn.theta0_deg:.2f}", gait_err(g, t), err(s3, t), srch, tuned,
                             f"{wall:.1f}" + ("" if r.returncode == 0 else f" (rc {r.returncode})"),
                             f"{fit.n_evals}, {fit.wall_s:.1f} s, cost {fit.start_cost:.4g} -> {fit.best_cost:.4g}"
                             if refine == "simulate" else "-"))
                print(" | ".join(rows[-1]), flush=True)
    print("\n| trial | COG | refine | k N/m | c N s/m | L0 m | f_push N | theta0 deg | one open-loop step: stride mm / "
          "cadence /s / amplitude mm | 60 s, Table 3 gains | 60 s, searched gains K_k/K_theta/K_f | CMA-ES from "
          "Table 4, searched gains | identify s | simulations, refine s, cost |")
    print("|" + "---|" * 14)
    for row in rows:
        print("| " + " | ".join(row) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
