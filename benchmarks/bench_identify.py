"""Identification benchmark: recover SLIP parameters and gait targets from synthetic
treadmill trials made by the simulator.

Run ``python -m benchmarks.bench_identify [--json FILE] [--duration S] [--seeds N]``.

For each of P1-P4 (Table 4 weights and E_ref, default options): simulate ``warmup_s`` + ``duration_s``
with the reference integrator, write the last ``duration_s`` at 1 kHz in the treadmill frame
(:mod:`slip_env.identify.synthetic`), once noise-free and ``seeds`` times with noise (force SD 1 %
of the peak resultant GRF, position SD 1 mm), and identify it (:func:`slip_env.identify.identify`,
default pipeline). Truth: c and L0 of Table 1; k = the mean k of the trial's steps (the speed tactic
moves k away from Table 1's value: by -3.7, -9.4, -12.8, -3.9 % for P1-P4); mass; f_in. Targets: the simulator's own
stride, cadence and amplitude over the trial's steps, and its run summary (last 20 s).

Targets: k, c, L0 within 1 % noise-free and 3 % noisy; stride and amplitude within 1 mm,
cadence within 0.01 steps/s.

Second table ("what the 20 Hz filter does"): the noise-free trials identified with variants of
the pipeline: ``literal`` = Eq. 11 on the filtered force with an unfiltered model (samples
``edge_trim_s`` away from touchdown/take-off, push term kept), ``no push`` = the default without the
push-off term, ``threshold`` = filter-matched model with contact = the 50 N stance.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import asdict, dataclass

from slip_env.identify import IdentificationError, IdentifyConfig, identify
from slip_env.identify.synthetic import NOISE_FREE, NOISY, WARMUP_S, synthetic_trial


@dataclass(frozen=True)
class Settings:
    participants: tuple[str, ...] = ("P1", "P2", "P3", "P4")
    duration_s: float = 120.0
    """trial length (s): 2 min"""
    warmup_s: float = WARMUP_S
    """simulated and discarded before the trial (s)"""
    rate_hz: float = 1000.0
    seeds: int = 3
    """noisy trials per participant (seeds 0..seeds-1)"""
    variants: bool = True
    """also run the pipeline variants on the noise-free trials"""


TOL_PARAM = {"noise-free": 0.01, "noisy": 0.03}
TOL_STRIDE_M = 1e-3
TOL_CAD_HZ = 0.01
TOL_AMP_MM = 1.0

VARIANTS = {
    "default": IdentifyConfig(),
    "literal": IdentifyConfig(filter_model=False),
    "no push": IdentifyConfig(push_term=False),
    "threshold": IdentifyConfig(contact_rule="threshold"),
}


def evaluate(cols, truth, config: IdentifyConfig) -> dict:
    t0 = time.perf_counter()
    try:
        r = identify(cols, config=config)
    except IdentificationError as e:
        return {"error": str(e)}
    wall = time.perf_counter() - t0
    e = r.experiment
    s = truth["summary"]
    return {
        "k_err": r.k_n_per_m / truth["k_n_per_m"] - 1.0,
        "c_err": r.c_ns_per_m / truth["c_ns_per_m"] - 1.0,
        "l0_err": r.l0_m / truth["l0_m"] - 1.0,
        "m_err": r.mass_kg / truth["mass_kg"] - 1.0,
        "f_push_err": r.f_push_n / truth["f_in_n"] - 1.0,
        "theta_err_deg": r.theta0_deg - truth["theta_deg"],
        "stride_err_m": e.stride_m - truth["stride_m"],
        "cadence_err_hz": e.cadence_hz - truth["cadence_hz"],
        "amplitude_err_mm": e.amplitude_mm - truth["amplitude_mm"],
        "stride_err_vs_summary_m": e.stride_m - s["stride_m"],
        "cadence_err_vs_summary_hz": e.cadence_hz - s["cadence_hz"],
        "amplitude_err_vs_summary_mm": e.amplitude_mm - s["amplitude_mm"],
        "r2": r.r2,
        "rms_n": r.rms_n,
        "n_steps": r.n_steps,
        "n_steps_truth": truth["n_steps"],
        "identified": {"k_n_per_m": r.k_n_per_m, "c_ns_per_m": r.c_ns_per_m, "l0_m": r.l0_m, "mass_kg": r.mass_kg,
                       "f_push_n": r.f_push_n, "theta0_deg": r.theta0_deg, "vx0_mps": r.vx0_mps, "y0_m": r.y0_m,
                       "e_ref_j": r.flight_energy_j, "experiment": e.as_dict()},
        "wall_s": wall,
    }


def passes(row: dict, kind: str) -> bool:
    if "error" in row:
        return False
    tol = TOL_PARAM[kind]
    return (max(abs(row["k_err"]), abs(row["c_err"]), abs(row["l0_err"])) <= tol
            and max(abs(row["stride_err_m"]), abs(row["stride_err_vs_summary_m"])) <= TOL_STRIDE_M
            and max(abs(row["cadence_err_hz"]), abs(row["cadence_err_vs_summary_hz"])) <= TOL_CAD_HZ
            and max(abs(row["amplitude_err_mm"]), abs(row["amplitude_err_vs_summary_mm"])) <= TOL_AMP_MM)


def pct(x: float) -> str:
    return f"{100 * x:+.3f}%"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", default=None, help="write all numbers to this JSON file")
    ap.add_argument("--duration", type=float, default=Settings.duration_s, help="trial length (s)")
    ap.add_argument("--seeds", type=int, default=Settings.seeds, help="noisy trials per participant")
    ap.add_argument("--participants", nargs="+", default=list(Settings.participants))
    ap.add_argument("--no-variants", action="store_true", help="skip the pipeline-variant table")
    args = ap.parse_args(argv)
    st = Settings(participants=tuple(args.participants), duration_s=args.duration, seeds=args.seeds,
                  variants=not args.no_variants)
    load0 = os.getloadavg()
    rows = []
    variant_rows = []
    hdr = (f"{'P':3} {'trial':11} {'k err':>9} {'c err':>9} {'L0 err':>9} {'m err':>9} {'f_push':>9} "
           f"{'stride mm':>10} {'cad 1/s':>9} {'amp mm':>8} {'|vs summary: str mm':>20} {'cad':>8} {'amp':>7} "
           f"{'R^2':>9} {'RMS N':>6} {'steps':>5} {'pass':>4}")
    print(f"Identification of synthetic trials: {st.duration_s:g} s at {st.rate_hz:g} Hz after {st.warmup_s:g} s "
          f"warm-up; noisy = force SD 1 % of peak GRF, position SD 1 mm")
    print(hdr)
    for name in st.participants:
        trials = [("noise-free", NOISE_FREE, 0)] + [("noisy", NOISY, seed) for seed in range(st.seeds)]
        for kind, noise, seed in trials:
            t0 = time.perf_counter()
            cols, truth = synthetic_trial(name, duration_s=st.duration_s, rate_hz=st.rate_hz, noise=noise, seed=seed,
                                          warmup_s=st.warmup_s)
            t_gen = time.perf_counter() - t0
            row = evaluate(cols, truth, VARIANTS["default"])
            row.update(participant=name, kind=kind, seed=seed, generate_s=t_gen,
                       truth={k: v for k, v in truth.items() if k != "summary"}, summary=truth["summary"])
            row["pass"] = passes(row, kind)
            rows.append(row)
            label = kind if kind == "noise-free" else f"noisy s{seed}"
            if "error" in row:
                print(f"{name:3} {label:11} ERROR {row['error']}")
            else:
                print(f"{name:3} {label:11} {pct(row['k_err']):>9} {pct(row['c_err']):>9} {pct(row['l0_err']):>9} "
                      f"{pct(row['m_err']):>9} {pct(row['f_push_err']):>9} {1e3 * row['stride_err_m']:>+10.4f} "
                      f"{row['cadence_err_hz']:>+9.5f} {row['amplitude_err_mm']:>+8.4f} "
                      f"{1e3 * row['stride_err_vs_summary_m']:>+20.4f} {row['cadence_err_vs_summary_hz']:>+8.5f} "
                      f"{row['amplitude_err_vs_summary_mm']:>+7.4f} {row['r2']:>9.6f} {row['rms_n']:>6.2f} "
                      f"{row['n_steps']:>5} {'yes' if row['pass'] else 'NO':>4}", flush=True)
            if st.variants and kind == "noise-free":
                for vname, cfg in VARIANTS.items():
                    if vname == "default":
                        v = {k: row[k] for k in ("k_err", "c_err", "l0_err", "r2", "rms_n")}
                    else:
                        v = evaluate(cols, truth, cfg)
                    v.update(participant=name, variant=vname)
                    variant_rows.append(v)
    worst = {}
    for kind in ("noise-free", "noisy"):
        sel = [r for r in rows if r["kind"] == kind and "error" not in r]
        if sel:
            worst[kind] = {key: max(abs(r[key]) for r in sel) for key in
                           ("k_err", "c_err", "l0_err", "stride_err_m", "cadence_err_hz", "amplitude_err_mm",
                            "stride_err_vs_summary_m", "cadence_err_vs_summary_hz", "amplitude_err_vs_summary_mm")}
            w = worst[kind]
            print(f"worst {kind}: k {100 * w['k_err']:.3f} %, c {100 * w['c_err']:.3f} %, L0 {100 * w['l0_err']:.3f} % "
                  f"(target {100 * TOL_PARAM[kind]:g} %); stride {1e3 * max(w['stride_err_m'], w['stride_err_vs_summary_m']):.4f} mm, "
                  f"cadence {max(w['cadence_err_hz'], w['cadence_err_vs_summary_hz']):.5f} steps/s, amplitude "
                  f"{max(w['amplitude_err_mm'], w['amplitude_err_vs_summary_mm']):.4f} mm (targets 1 mm, 0.01, 1 mm)")
    all_pass = all(r["pass"] for r in rows)
    print(f"all targets met: {'yes' if all_pass else 'NO'} ({sum(r['pass'] for r in rows)}/{len(rows)} trials)")
    if variant_rows:
        print("\nWhat the 20 Hz filter does (noise-free trials; parameter errors by pipeline variant):")
        print(f"{'P':3} {'variant':10} {'k err':>9} {'c err':>9} {'L0 err':>9} {'R^2':>9} {'RMS N':>7}")
        for v in variant_rows:
            if "error" in v:
                print(f"{v['participant']:3} {v['variant']:10} ERROR {v['error']}")
            else:
                print(f"{v['participant']:3} {v['variant']:10} {pct(v['k_err']):>9} {pct(v['c_err']):>9} "
                      f"{pct(v['l0_err']):>9} {v['r2']:>9.6f} {v['rms_n']:>7.2f}")
    load1 = os.getloadavg()
    print(f"\nload average before/after: {load0[0]:.2f} / {load1[0]:.2f}")
    if args.json:
        out = {"settings": asdict(st), "targets": {"param_rel": TOL_PARAM, "stride_m": TOL_STRIDE_M,
                                                    "cadence_hz": TOL_CAD_HZ, "amplitude_mm": TOL_AMP_MM},
               "rows": rows, "worst": worst, "all_pass": all_pass, "variants": variant_rows,
               "loadavg": [load0, load1], "python": sys.version}
        from slip_env.files import atomic_write_json

        atomic_write_json(args.json, out, indent=1, default=str)  # valid JSON: NaN/inf as null
        print(f"wrote {args.json}")
    return 0 if all_pass else 1


if __name__ == "__main__":
    raise SystemExit(main())
