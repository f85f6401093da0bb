"""Real runners end to end: identify, base gains at the runner's speed, simulate, every tuner of
``train.py`` and ``python -m agents.tune``, and the region the model can reach (docs/MODEL.md,
"Real runners").

    python -m benchmarks.real_runners --data DIR [--out OUT] [--timesteps 20000] [--runs 10000]
        [--cmaes-start middle|table4] [--apex-speed auto|cog|impulse] [--trials T,...] [--cogs C,...]

``--data`` holds the Fukuchi et al. 2017 trials (PeerJ 5:e3298; the files
``RBDS008runT35forces.txt``, ``RBDS008runT35markers.txt``, ``RBDS002runT45forces.txt``,
``RBDS002runT45markers.txt`` of the data set, 30 s each). For each trial and each COG method that
applies (``pelvis``, ``grf``; the files have no COG columns):

1. ``python -m slip_env identify --grf ... --markers ... --belt-speed V --cog C`` (timed, start-up
   included; ``--apex-speed`` is passed on when given); the reported body mass (participants.csv of the data set) beside the identified one;
2. 60 s with the default strategy (weights 1, E_ref = the measured flight energy) and the base gains
   ``identify`` writes (Table 3 of the paper's participant nearest in mass);
3. ``agents.base_gains.search`` at the runner's own v_ref (= belt speed) on a grid of K_k in
   [-8000, 0] step 250, K_theta in [0, 0.6] step 0.02, K_f in [0, 80] step 2 (41,943 runs),
   written with ``--out``; 60 s with the default strategy again;
4. ``python train.py --participant RUNNER.toml --timesteps T`` (every tuner: base, paper_table4,
   grid, cmaes, online, ppo_step, ppo_episode; one criterion, stride within 2 mm and cadence within
   0.01 steps/s of the measured, and each row's cost in simulated steps) and ``python -m
   agents.tune`` (the shipped generalist);
5. the reachable region: ``--runs`` strategies drawn uniformly from the paper's box (weights in
   [0, 2], E_ref in [E_min, E_min + 300 J]) with the searched gains, a run counting if it does not
   fall, holds v_ref within 0.002 m/s and is steady (the rule of benchmarks/reachable_region.py);
   the shortest and longest reachable stride and the measured stride's distance from that range;
   and, looser, the stride range of the runs that only do not fall and hold v_ref.

Prints one table per stage (Markdown) and writes ``OUT/real_runners.json``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from slip_env.files import atomic_write_json

ROOT = Path(__file__).resolve().parents[1]

TRIALS = (("RBDS008runT35", 3.5, 69.0), ("RBDS002runT45", 4.5, 80.0))
"""(trial, belt speed m/s, reported body mass kg: participants.csv of Fukuchi et al. 2017)."""
COGS = ("pelvis", "grf")
GAIN_GRID = dict(kk=(-8000.0, 0.0, 250.0), kth=(0.0, 0.6, 0.02), kf=(0.0, 80.0, 2.0))


def sh(cmd: list[str], timeout: float = 1800) -> tuple[subprocess.CompletedProcess, float]:
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    return r, time.perf_counter() - t0


def run60(p):
    from slip_env import simulate

    s = simulate(p, weights=(1.0, 1.0, 1.0), e_ref_j=p.table4_e_ref_j, duration_s=60.0).summary
    return dict(status=s.status, settled=bool(s.settled), stride_m=s.stride_m, cadence_hz=s.cadence_hz,
                speed_mps=s.speed_mps, amplitude_mm=s.amplitude_mm,
                n_steps=int(s.n_steps))


def reach(p, n_runs: int, seed: int = 0):
    from benchmarks.reachable_region import reachable
    from slip_env import simulate_batch
    from slip_env.strategy import E_REF_SPAN_J

    t = p.targets()
    rng = np.random.default_rng(seed)
    w = rng.uniform(0.0, 2.0, (n_runs, 3))
    e = p.e_min_j + rng.uniform(0.0, E_REF_SPAN_J, n_runs)
    b = simulate_batch(p, w, e)
    ok = reachable(b, p.v_ref_mps)
    st = b["stride_m"][ok]
    from slip_env.measure import speed_ok

    at_v = (b["status"] == 0) & (b["n_window"] >= 2) & speed_ok(b["speed_mps"], p.v_ref_mps)
    out = dict(runs=n_runs, no_fall=int((b["status"] == 0).sum()), no_fall_at_v_ref=int(at_v.sum()),
               reachable=int(ok.sum()))
    if at_v.any():  # no fall, at v_ref, not necessarily steady: the widest stride range the model runs
        sv = b["stride_m"][at_v]
        out.update(no_fall_stride_range_m=[float(sv.min()), float(sv.max())],
                   no_fall_distance_mm=1e3 * max(float(sv.min()) - t.stride_m, t.stride_m - float(sv.max()), 0.0))
    if ok.any():
        lo, hi = float(st.min()), float(st.max())
        out.update(stride_range_m=[lo, hi], cadence_range_hz=[float(b["cadence_hz"][ok].min()),
                                                              float(b["cadence_hz"][ok].max())],
                   amplitude_range_mm=[float(b["amplitude_m"][ok].min() * 1e3), float(b["amplitude_m"][ok].max() * 1e3)],
                   distance_mm=1e3 * max(lo - t.stride_m, t.stride_m - hi, 0.0),
                   runs_within_2mm=int((np.abs(st - t.stride_m) <= 0.002).sum()))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True, help="directory of the Fukuchi et al. 2017 trials")
    ap.add_argument("--out", default="real_runners_out")
    ap.add_argument("--timesteps", type=int, default=20000, help="PPO budget per PPO row of train.py [20000]")
    ap.add_argument("--runs", type=int, default=10000, help="strategies of the reachable region [10000]")
    ap.add_argument("--cmaes-start", default="middle", choices=("middle", "table4"),
                    help="train.py --cmaes-start: middle (its default) or table4 (weights 1, the measured E_ref)")
    ap.add_argument("--apex-speed", default="auto", choices=("auto", "cog", "impulse"),
                    help="identify --apex-speed: auto (its default), cog or impulse (from the horizontal GRF)")
    ap.add_argument("--trials", default=",".join(t for t, _, _ in TRIALS))
    ap.add_argument("--cogs", default=",".join(COGS))
    a = ap.parse_args(argv)
    from agents.base_gains import search, with_gains
    from slip_env.model.participants import load_participant, save_participant

    data, out = Path(a.data), Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    py = sys.executable
    rows = []
    for trial, v, mass_rep in TRIALS:
        if trial not in a.trials.split(","):
            continue
        for cog in a.cogs.split(","):
            name = f"{trial}_{cog}"
            toml = out / f"{name}.toml"
            r, wall = sh([py, "-m", "slip_env", "identify", "--grf", str(data / f"{trial}forces.txt"), "--markers",
                          str(data / f"{trial}markers.txt"), "--belt-speed", str(v), "--cog", cog, "--out", str(toml),
                          "--name", name] + ([] if a.apex_speed == "auto" else ["--apex-speed", a.apex_speed]))
            print(r.stdout, r.stderr, end="", flush=True)
            row = dict(trial=trial, cog=cog, apex_speed=a.apex_speed, belt_speed_mps=v, identify_rc=r.returncode,
                       identify_wall_s=wall,
                       identify_stdout=r.stdout)
            rows.append(row)
            if r.returncode != 0:
                continue
            p = load_participant(toml)
            t = p.targets()
            row.update(mass_kg=p.mass_kg, mass_reported_kg=mass_rep, k_n_per_m=p.k_n_per_m, c_ns_per_m=p.c_ns_per_m,
                       l0_m=p.l0_m, f_in0_n=p.f_in0_n, theta0_deg=p.theta0_deg, target=t.as_dict(),
                       default_table3=run60(p))
            res = search(p, **GAIN_GRID, progress=False)
            row["gain_search"] = dict(n_runs=res.n_runs, status_counts=res.status_counts, wall_s=res.wall_s,
                                      best=res.best.as_dict() if res.best else None, error=res.best_error)
            if res.best is None:
                continue
            q = with_gains(p, res)
            gtoml = out / f"{name}_gains.toml"
            save_participant(q, gtoml, f"{name}: identified, base gains by agents.base_gains ({q.base_gains_source})")
            row["default_searched"] = run60(q)
            row["reachable"] = reach(q, a.runs)
            print(f"{name}: gains {res.best.k_k_base:g}/{res.best.k_theta_base:g}/{res.best.k_f_base:g}, default "
                  f"{row['default_searched']}, reachable {row['reachable']}", flush=True)
            tj = out / f"{name}_train.json"
            r, wall = sh([py, "train.py", "--participant", str(gtoml), "--timesteps", str(a.timesteps), "--log-folder",
                          str(out / "logs"), "--grid-dir", str(out / "grid"), "--no-progress", "--json", str(tj),
                          "--cmaes-start", a.cmaes_start])
            print(r.stdout[-6000:], r.stderr[-2000:] if r.returncode else "", end="", flush=True)
            row["train_rc"], row["train_wall_s"] = r.returncode, wall
            if r.returncode == 0:
                row["train"] = json.loads(tj.read_text())["rows"]
            uj = out / f"{name}_tune.json"
            r, wall = sh([py, "-m", "agents.tune", "--participant", str(gtoml), "--json", str(uj)])
            print(r.stdout, end="", flush=True)
            if r.returncode == 0:
                row["tune"] = json.loads(uj.read_text())
    atomic_write_json(out / "real_runners.json", rows, indent=1, default=str)
    report(rows)
    return 0


def _f(x, fmt):
    return "-" if x is None else format(x, fmt)


def report(rows) -> None:
    print("\n| trial | COG | identify s | m kg (reported) | k N/m | c N s/m | L0 m | f_push N | stride m | cadence /s "
          "| amplitude mm |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if "target" not in r:
            print(f"| {r['trial']} | {r['cog']} | failed | | | | | | | | |")
            continue
        t = r["target"]
        print(f"| {r['trial']} | {r['cog']} | {r['identify_wall_s']:.2f} | {r['mass_kg']:.2f} ({r['mass_reported_kg']:g}) "
              f"| {r['k_n_per_m']:.0f} | {r['c_ns_per_m']:.3g} | {r['l0_m']:.4f} | {r['f_in0_n']:.1f} | "
              f"{t['stride_m']:.4f} | {t['cadence_hz']:.4f} | {t['amplitude_mm']:.2f} |")
    print("\n| trial | COG | default, Table 3 gains | searched gains K_k/K_theta/K_f | default, searched gains | "
          "reachable stride m (runs) | measured stride's distance mm | no fall at v_ref: stride m (runs) | distance mm |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if "target" not in r:
            continue
        d3 = r["default_table3"]
        b = r["gain_search"]["best"]
        ds = r.get("default_searched")
        rc = r.get("reachable", {})
        print(f"| {r['trial']} | {r['cog']} | {d3['status']}, {d3['n_steps']} steps | "
              + (f"{b['k_k_base']:g}/{b['k_theta_base']:g}/{b['k_f_base']:g} (settles {b['settling_time_s']:.1f} s) | "
                 if b else f"none ({r['gain_search']['error']}) | ")
              + (f"{ds['status']}, stride {ds['stride_m']:.4f} m, settled {ds['settled']} | " if ds else "- | ")
              + (f"{rc['stride_range_m'][0]:.4f}-{rc['stride_range_m'][1]:.4f} ({rc['reachable']}/{rc['runs']}) | "
                 f"{rc['distance_mm']:.1f} |" if rc.get("stride_range_m") else f"none (of {rc.get('runs')}) | - |")
              + (f" {rc['no_fall_stride_range_m'][0]:.4f}-{rc['no_fall_stride_range_m'][1]:.4f} "
                 f"({rc['no_fall_at_v_ref']}) | {rc['no_fall_distance_mm']:.1f} |" if rc.get("no_fall_stride_range_m")
                 else " none | - |"))
    print("\n| trial | COG | method | stride - measured mm | cadence - measured /s | amplitude - measured mm | "
          "met | status | cost (simulated steps) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        for m in r.get("train", []):
            se, ce, ae = m.get("stride_error_m"), m.get("cadence_error_hz"), m.get("amplitude_error_mm")
            print(f"| {r['trial']} | {r['cog']} | {m['method']} | {_f(se and se * 1e3, '+.1f')} | {_f(ce, '+.4f')} | "
                  f"{_f(ae, '+.1f')} | {'yes' if m.get('meets_target') else 'no'} | {m.get('status')} | "
                  f"{m.get('strides_simulated'):,} |")
        u = r.get("tune")
        if u:
            se = u.get("stride_error_m")
            print(f"| {r['trial']} | {r['cog']} | agents.tune | {_f(se and se * 1e3, '+.1f')} | "
                  f"{_f(u.get('cadence_error_hz'), '+.4f')} | {_f(u.get('amplitude_error_mm'), '+.1f')} | "
                  f"{'yes' if u['status'] == 'met' else 'no'} | {u['status']} | {u['strides_simulated']:,} |")


if __name__ == "__main__":
    sys.exit(main())
