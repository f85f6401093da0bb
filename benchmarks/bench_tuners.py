"""Accuracy and cost of the tuners: PPO (train.py's pipeline), CMA-ES and the online tuner against the full paper grid.

    python -m benchmarks.bench_tuners                       # P1-P4 x seeds 0, 1, 2: ~1.5 hours
    python -m benchmarks.bench_tuners --participants P3 --seeds 0 --json p3.json
    python -m benchmarks.bench_tuners --report-only         # print what is on disk, run nothing

For every (participant, seed) it runs exactly what ``python train.py --participant P --seed s``
runs for its ``cmaes``, ``online``, ``ppo_episode`` and ``ppo_step`` rows (``agents.cmaes.run_cmaes``
with train.py's budget; ``agents.baseline.IntegralTuner`` in one 60 s run, the same for every seed;
``agents.ppo.train_ppo`` with its defaults: the yaml's n_timesteps, 500,000 simulated steps for
ppo_episode and 1,000,000 for ppo_step on SlipRun-v1) and records each method's steady-window stride/cadence/amplitude errors against Table 5's
experimental means, whether it met the accuracy target (|stride error| <= 2 mm and |cadence error|
<= 0.01 steps/s), its cost in simulated running steps (total and at the first evaluation that met
the target) and its wall time.

**Resumable**: each finished (participant, seed) is written to ``<out>/<P>_seed<s>.json``
(atomically) as soon as it is done and skipped when the command is run again; PPO's own
checkpoints (``<out>/runs/<P>_seed<s>/``) let an interrupted pair continue mid-training.

The grid's cost comes from the grid developer's stored full grids (``agents.grid`` in
``--grid-dir``: the sum of every run's ``n_steps``, i.e. ``complete.json``'s ``total_steps``) when
one is there; otherwise it is estimated by simulating a uniform random sample of the grid's
2,787,561 combinations with ``simulate_batch`` (``--sample``, flagged as an estimate). The
report gives each method's cost as a fraction of that (target: PPO <= 5 %).

The machine is shared by several developers: wall times are noisy; the 1-minute load average is
recorded with each result.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np


PARTICIPANTS = ("P1", "P2", "P3", "P4")
METHODS = ("cmaes", "online", "ppo_episode", "ppo_step")
PPO_BUDGET = None  # each PPO row's n_timesteps in agents/hyperparams/ppo.yml
GRID_SHARE_TARGET = 0.05  # the target: "simulating <= 5 % of the steps the full grid simulates"


def write_json_atomic(path: Path, obj: Any) -> None:
    from slip_env.files import atomic_write_json

    atomic_write_json(path, obj, indent=1, default=float)


def method_record(stride_error_m: float, cadence_error_hz: float, amplitude_error_mm: float, speed_mps: float,
                  status: str, strides: int, strides_to_target: int | None, wall_s: float, **extra: Any) -> dict:
    from slip_env.measure import meets_target

    ok = status == "ok" and np.isfinite(stride_error_m)
    return {"stride_error_mm": float(stride_error_m) * 1e3, "cadence_error_hz": float(cadence_error_hz),
            "amplitude_error_mm": float(amplitude_error_mm), "speed_mps": float(speed_mps), "status": status,
            "meets_target": bool(ok and meets_target(stride_error_m, cadence_error_hz)),
            "strides_simulated": int(strides), "strides_to_target": strides_to_target, "wall_s": float(wall_s),
            **extra}


def run_pair(participant: str, seed: int, out: Path, timesteps: int | None, cmaes_evals: int, progress: bool) -> dict:
    """CMA-ES, the online tuner and train.py's PPO pipeline for one (participant, seed)."""
    from agents.baseline import IntegralTuner
    from agents.cmaes import CMAESConfig, run_cmaes
    from agents.evaluate import evaluate_policy
    from agents.ppo import train_ppo

    import torch

    torch.set_num_threads(1)  # (two threads on the shared 2-core machine: 12x slower updates)

    rec: dict[str, Any] = {"participant": participant, "seed": seed, "load_1min": os.getloadavg()[0],
                           "started": time.strftime("%Y-%m-%dT%H:%M:%S")}
    c = run_cmaes(participant, CMAESConfig(seed=seed, max_evals=cmaes_evals))
    rec["cmaes"] = method_record(c.stride_error_m, c.cadence_error_hz, c.amplitude_error_mm, c.speed_mps, c.status,
                                 c.strides_simulated, c.strides_to_target, c.wall_s, weights=list(c.weights),
                                 e_ref_j=c.e_ref_j, evals=c.evals, evals_to_target=c.evals_to_target)
    t0 = time.perf_counter()
    f = evaluate_policy(IntegralTuner(participant), participant=participant).curve_row()
    rec["online"] = method_record(f["stride_error_m"], f["cadence_error_hz"], f["amplitude_error_mm"], f["speed_mps"],
                                  f["status"], f["steps"], f["steps_to_target"], time.perf_counter() - t0,
                                  weights=f["weights"], e_ref_j=f["e_ref_j"], e_ref_range_j=f["e_ref_range_j"],
                                  time_to_target_s=f["time_to_target_s"])
    ppo = train_ppo(participant, out / "runs" / f"{participant}_seed{seed}", seed=seed, timesteps=timesteps,
                    progress=progress)
    for m in ("ppo_episode", "ppo_step"):
        r, f = ppo[m], ppo[m].final
        rec[m] = method_record(f["stride_error_m"], f["cadence_error_hz"], f["amplitude_error_mm"], f["speed_mps"],
                               f["status"], r.strides_simulated, r.strides_to_target, r.wall_s,
                               weights=f["weights"], weights_range=f["weights_range"], e_ref_j=f["e_ref_j"],
                               e_ref_range_j=f["e_ref_range_j"],
                               curve=[(row["env_steps"], row["stride_error_m"], row["cadence_error_hz"],
                                       row["meets_target"]) for row in r.curve])
    rec["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S")
    return rec


def grid_cost(participant: str, grid_dir: str, sample: int) -> dict[str, Any]:
    """Steps the full paper grid simulates: stored (exact) or a random-sample estimate; plus the
    stored grid's best match when there is one."""
    from agents import grid
    from slip_env.simulate import simulate_batch

    n_runs = len(grid.grid_axes(participant)[0]) ** 3 * len(grid.grid_axes(participant)[1])
    for m in grid.find_complete_grids(grid_dir, participant):
        if m.get("w_step") == grid.DEFAULT_W_STEP and m.get("e_step_j") == grid.DEFAULT_E_STEP_J and \
                m.get("e_span_j") == grid.DEFAULT_E_SPAN_J:
            root = Path(m["path"])
            complete = json.loads((root / "complete.json").read_text())
            out = {"source": f"stored full grid {root}", "exact": True, "n_runs": int(complete["n_runs"]),
                   "total_steps": int(complete["total_steps"]), "current_code": bool(m["current_code"])}
            red = grid.summarize_stored(grid_dir, participant) if m["current_code"] else None
            if red is not None:  # read shard by shard, not the whole grid at once
                b = red.best()
                out["best"] = method_record(b.stride_error_m, b.cadence_error_hz, b.amplitude_error_mm,
                                            b.speed_mps, b.status, out["total_steps"], None,
                                            0.0, weights=list(b.weights), e_ref_j=b.e_ref_j)
            return out
    w, e = grid.grid_axes(participant)
    rng = np.random.default_rng(0)
    idx = rng.integers(0, n_runs, size=sample)
    n_e, n_w = len(e), len(w)
    ie, rest = idx % n_e, idx // n_e
    i_f, rest = rest % n_w, rest // n_w
    i_th, i_k = rest % n_w, rest // n_w
    weights = np.stack([w[i_k], w[i_th], w[i_f]], axis=1)
    b = simulate_batch(participant, weights, e[ie])
    mean = float(b["n_steps"].mean())
    sem = float(b["n_steps"].std(ddof=1) / np.sqrt(sample))
    return {"source": f"estimate from {sample:,} random grid runs (simulate_batch)", "exact": False, "n_runs": n_runs,
            "total_steps": int(round(mean * n_runs)), "total_steps_sem": int(round(sem * n_runs))}


def summarize(results: dict[tuple[str, int], dict], grids: dict[str, dict]) -> dict[str, Any]:
    """Per participant and method: target met (count of seeds), errors, costs and grid shares."""
    out: dict[str, Any] = {"participants": {}, "all": {}}
    for p in sorted({k[0] for k in results}):
        per: dict[str, Any] = {"grid": grids.get(p)}
        g_steps = grids[p]["total_steps"] if p in grids else None
        for m in METHODS:
            recs = [results[k][m] for k in sorted(results) if k[0] == p]
            share = [r["strides_simulated"] / g_steps for r in recs] if g_steps else []
            per[m] = {
                "seeds": [k[1] for k in sorted(results) if k[0] == p],
                "met": int(sum(r["meets_target"] for r in recs)), "n": len(recs),
                "stride_error_mm": [round(r["stride_error_mm"], 3) for r in recs],
                "cadence_error_hz": [round(r["cadence_error_hz"], 5) for r in recs],
                "amplitude_error_mm": [round(r["amplitude_error_mm"], 2) for r in recs],
                "speed_mps": [round(r["speed_mps"], 5) for r in recs],
                "strides_simulated": [r["strides_simulated"] for r in recs],
                "strides_to_target": [r["strides_to_target"] for r in recs],
                "grid_share": [round(x, 6) for x in share],
                "wall_s": [round(r["wall_s"], 1) for r in recs],
            }
        out["participants"][p] = per
    for m in METHODS:
        cells = [out["participants"][p][m] for p in out["participants"]]
        shares = [s for c in cells for s in c["grid_share"]]
        out["all"][m] = {"met": sum(c["met"] for c in cells), "n": sum(c["n"] for c in cells),
                         "max_grid_share": max(shares) if shares else None,
                         "max_abs_stride_error_mm": max(abs(x) for c in cells for x in c["stride_error_mm"]),
                         "max_abs_cadence_error_hz": max(abs(x) for c in cells for x in c["cadence_error_hz"])}
    return out


def print_report(summary: dict[str, Any]) -> None:
    from slip_env.model.participants import get_participant

    print(f"{'P':<3} {'method':<12} {'met':>5} {'stride error mm (per seed)':<28} {'cadence error /s':<28} "
          f"{'amplitude error mm':<22} {'steps (total)':<26} {'steps to target':<26} {'% of grid':<16}")
    for p, per in summary["participants"].items():
        paper = get_participant(p)
        amp_paper = paper.paper_sim.amplitude_mm - paper.experiment.amplitude_mm
        g = per["grid"]
        if g:
            best = g.get("best")
            tag = "" if g["exact"] else " (estimate)"
            line = f"{p:<3} {'grid (full)':<12} "
            if best:
                line += (f"{'1/1' if best['meets_target'] else '0/1':>5} {best['stride_error_mm']:+.2f}"
                         f"{'':<22} {best['cadence_error_hz']:+.4f}{'':<21} {best['amplitude_error_mm']:+.1f}"
                         f"{'':<17} ")
            else:
                line += f"{'-':>5} {'':<28} {'':<28} {'':<22} "
            print(line + f"{g['total_steps']:,}{tag}")
        for m in METHODS:
            c = per[m]
            fmt = lambda xs, f: " ".join(f.format(x) for x in xs)  # noqa: E731
            tt = " ".join("-" if x is None else f"{x:,}" for x in c["strides_to_target"])
            share = " ".join(f"{100 * x:.3f}" for x in c["grid_share"]) if c["grid_share"] else "-"
            print(f"{p:<3} {m:<12} {c['met']:>2}/{c['n']:<2} {fmt(c['stride_error_mm'], '{:+.2f}'):<28} "
                  f"{fmt(c['cadence_error_hz'], '{:+.4f}'):<28} {fmt(c['amplitude_error_mm'], '{:+.1f}'):<22} "
                  f"{' '.join(f'{x:,}' for x in c['strides_simulated']):<26} {tt:<26} {share:<16}")
        print(f"{p:<3} {'paper':<12} {'':>5} {'':<28} {'':<28} {amp_paper:+.1f} (Table 5, sim - exp)")
    for m, a in summary["all"].items():
        share = "-" if a["max_grid_share"] is None else f"{100 * a['max_grid_share']:.3f} %"
        print(f"all {m:<12} target met {a['met']}/{a['n']}; max |stride error| {a['max_abs_stride_error_mm']:.2f} mm, "
              f"max |cadence error| {a['max_abs_cadence_error_hz']:.4f} /s; max share of the full grid's steps {share} "
              f"(target <= {100 * GRID_SHARE_TARGET:g} %)")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench_tuners.py", description="PPO vs CMA-ES vs grid: accuracy and cost")
    ap.add_argument("--participants", nargs="+", default=list(PARTICIPANTS))
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--out", default="logs/bench_tuners", help="results directory (one JSON per participant/seed)")
    ap.add_argument("--grid-dir", default="grid_out")
    ap.add_argument("--timesteps", type=int, default=PPO_BUDGET, help="PPO budget per row (default: the yaml's)")
    ap.add_argument("--cmaes-evals", type=int, default=1200)
    ap.add_argument("--sample", type=int, default=20_000, help="grid runs simulated to estimate a missing grid's cost")
    ap.add_argument("--report-only", action="store_true", help="summarise the stored results, run nothing")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    from slip_env.model.participants import get_participant

    try:
        names = [get_participant(p).name for p in args.participants]
    except ValueError as e:
        ap.exit(2, f"bench_tuners.py: error: {e}\n")
    if any(s < 0 for s in args.seeds) or (args.timesteps is not None and args.timesteps < 1):
        ap.exit(2, "bench_tuners.py: error: seeds must be >= 0 and --timesteps >= 1\n")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results: dict[tuple[str, int], dict] = {}
    for p in names:
        for seed in args.seeds:
            path = out / f"{p}_seed{seed}.json"
            if path.is_file():
                results[(p, seed)] = json.loads(path.read_text())
                continue
            if args.report_only:
                continue
            t0 = time.perf_counter()
            rec = run_pair(p, seed, out, args.timesteps, args.cmaes_evals, not args.no_progress)
            rec["pair_wall_s"] = round(time.perf_counter() - t0, 1)
            write_json_atomic(path, rec)
            results[(p, seed)] = rec
            print(f"{p} seed {seed}: " + ", ".join(
                f"{m} {rec[m]['stride_error_mm']:+.2f} mm {rec[m]['cadence_error_hz']:+.4f}/s "
                f"{'met' if rec[m]['meets_target'] else 'MISSED'}" for m in METHODS)
                + f" ({rec['pair_wall_s']:.0f} s)", flush=True)
    if not results:
        print("no results yet")
        return 0
    grids = {}
    for p in sorted({k[0] for k in results}):
        gpath = out / f"grid_{p}.json"
        g = json.loads(gpath.read_text()) if gpath.is_file() else None
        if g is None or not g.get("exact"):
            if args.report_only and g is None:
                continue
            g2 = grid_cost(p, args.grid_dir, args.sample)
            if g is None or g2["exact"]:
                g = g2
                write_json_atomic(gpath, g)
        grids[p] = g
    summary = summarize(results, grids)
    print_report(summary)
    if args.json:
        write_json_atomic(Path(args.json), {"summary": summary, "results": {f"{k[0]}_seed{k[1]}": v
                                                                              for k, v in results.items()}})
    return 0


if __name__ == "__main__":
    sys.exit(main())
