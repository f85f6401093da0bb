"""Calibration study for the modelling choices the paper leaves open (``python -m slip_env calibrate``,
:mod:`slip_env.cli.calibrate`).

Every combination of the dynamics options (theta sign x speed measure x e_v(-1) x take-off
rule x angle units = 48) is run for P1-P4 with base gains (weights 1, Table 4 E_ref) and
with the Table 4 weights and E_ref, 60 s each, and scored against what the paper reports:

* stability: all eight runs last 60 s without falling (section 4.2, Table 5);
* Table 5: stride and cadence of the Table 4 runs vs the paper's simulated means (mean
  absolute relative error over P1-P4);
* Fig. 3a: settling time with base gains about 10 s (section 4.2: "stable running state after
  approximately 10 s");
* Fig. 4 spread: the weights must be able to move stride/cadence at a fixed E_ref (the stride
  range over a 3 x 3 x 3 grid of weights {0.5, 1, 1.5} at Table 4 E_ref, ok runs only).

The amplitude definition is a metric, not dynamics: for the chosen dynamics each definition
is scored against Table 5's simulated amplitude.

Score (lower is better; unstable combinations are ranked last):
``score = mean_rel_err(stride, cadence) + 0.01 * |median settle(base) - 10 s| / 10 s``.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from ..model.options import AMPLITUDES, ANGLE_UNITS, EV_INITS, SPEED_MEASURES, TAKEOFFS, THETA_SIGNS, ModelOptions
from ..measure import record_amplitude_m, window_mask
from ..model.participants import PARTICIPANTS, weight_labels
from ..simulate import DEFAULT_DURATION_S, simulate, simulate_batch

FIG3A_SETTLE_S = 10.0  # section 4.2 / Fig. 3a: steady state after about 10 s with base gains
SPREAD_WEIGHTS = (0.5, 1.0, 1.5)


def _window_mean(run, values: np.ndarray) -> float:
    t = run.column("apex_time_s")
    return float(values[: len(t)][window_mask(t, run.options.window_s)].mean())


def evaluate_options(opts: ModelOptions, duration_s: float = DEFAULT_DURATION_S, spread: bool = True) -> dict[str, Any]:
    """Run P1-P4 with base gains and Table 4 weights under ``opts``; return the scores."""
    row: dict[str, Any] = {k: getattr(opts, k) for k in ("theta_sign", "speed_measure", "ev_init", "takeoff",
                                                         "angle_units")}
    n_ok = 0
    errs: list[float] = []
    settles: list[float] = []
    per: dict[str, Any] = {}
    amp_err: dict[str, list[float]] = {a: [] for a in AMPLITUDES}
    for name, p in PARTICIPANTS.items():
        base = simulate(p, weights=(1.0, 1.0, 1.0), e_ref_j=p.table4_e_ref_j, duration_s=duration_s, options=opts)
        t4 = simulate(p, duration_s=duration_s, options=opts)
        n_ok += (base.status == "ok") + (t4.status == "ok")
        s = t4.summary
        entry = {"base_status": base.status, "base_settle_s": base.summary.settling_time_s,
                 "t4_status": t4.status, "stride_m": s.stride_m, "cadence_hz": s.cadence_hz,
                 "speed_mps": s.speed_mps}
        if t4.status == "ok":
            ps = p.paper_sim
            assert ps is not None
            errs += [abs(s.stride_m / ps.stride_m - 1), abs(s.cadence_hz / ps.cadence_hz - 1)]
            for a in AMPLITUDES:
                amp = _window_mean(t4, record_amplitude_m(t4.records, a)) * 1e3
                entry[f"amp_{a}_mm"] = amp
                amp_err[a].append(abs(amp / ps.amplitude_mm - 1))
        if base.status == "ok":
            settles.append(base.summary.settling_time_s)
        per[name] = entry
    row["stable_runs"] = n_ok
    row["stride_cadence_err"] = float(np.mean(errs)) if len(errs) == 8 else math.inf
    row["settle_base_median_s"] = float(np.median(settles)) if settles else math.inf
    row["amp_err"] = {a: (float(np.mean(v)) if len(v) == 4 else math.inf) for a, v in amp_err.items()}
    if spread and n_ok == 8:
        rngs = []
        for p in PARTICIPANTS.values():
            w = np.array(list(itertools.product(SPREAD_WEIGHTS, repeat=3)))
            out = simulate_batch(p, w, np.full(len(w), p.table4_e_ref_j), duration_s=duration_s, options=opts)
            ok = out["status_name"] == "ok"
            rngs.append(float(np.ptp(out["stride_m"][ok])) if ok.sum() > 1 else 0.0)
        row["spread_stride_mm"] = 1e3 * float(np.mean(rngs))
    else:
        row["spread_stride_mm"] = 0.0
    row["score"] = (row["stride_cadence_err"] + 0.01 * abs(row["settle_base_median_s"] - FIG3A_SETTLE_S)
                    / FIG3A_SETTLE_S) if n_ok == 8 else math.inf
    row["per_participant"] = per
    return row


def run_study(duration_s: float = DEFAULT_DURATION_S) -> list[dict[str, Any]]:
    rows = []
    for ts, sm, ev, to, au in itertools.product(THETA_SIGNS, SPEED_MEASURES, EV_INITS, TAKEOFFS, ANGLE_UNITS):
        opts = ModelOptions(theta_sign=ts, speed_measure=sm, ev_init=ev, takeoff=to, angle_units=au)
        rows.append(evaluate_options(opts, duration_s))
    rows.sort(key=lambda r: (-r["stable_runs"], r["score"]))
    return rows


def _fmt(x: float, spec: str) -> str:
    return format(x, spec) if math.isfinite(x) else "-"


def format_table(rows: list[dict[str, Any]]) -> str:
    head = ("| theta_sign | speed | e_v(-1) | take-off | units | stable /8 | stride+cadence err % | "
            "settle base s | spread mm | score |")
    lines = [head, "|" + "---|" * 10]
    for r in rows:
        lines.append(
            f"| {r['theta_sign']} | {r['speed_measure']} | {r['ev_init']} | {r['takeoff']} | {r['angle_units']} | "
            f"{r['stable_runs']} | {_fmt(100 * r['stride_cadence_err'], '.2f')} | "
            f"{_fmt(r['settle_base_median_s'], '.1f')} | {r['spread_stride_mm']:.1f} | {_fmt(r['score'], '.4f')} |")
    return "\n".join(lines)


def format_best(best: dict[str, Any]) -> str:
    lines = ["| P | stride m | paper | cadence /s | paper | speed m/s | " +
             " | ".join(f"amp {a} mm" for a in AMPLITUDES) + " | paper amp mm |",
             "|" + "---|" * (7 + len(AMPLITUDES))]
    for name, e in best["per_participant"].items():
        ps = PARTICIPANTS[name].paper_sim
        assert ps is not None
        amps = " | ".join(f"{e.get(f'amp_{a}_mm', float('nan')):.1f}" for a in AMPLITUDES)
        lines.append(f"| {name} | {e['stride_m']:.4f} | {ps.stride_m} | {e['cadence_hz']:.3f} | {ps.cadence_hz} | "
                     f"{e['speed_mps']:.4f} | {amps} | {ps.amplitude_mm} |")
    lines.append("")
    lines.append("amplitude mean relative error vs Table 5 (sim): " +
                 ", ".join(f"{a} {100 * v:.1f} %" for a, v in best["amp_err"].items()))
    return "\n".join(lines)


def weight_effects(opts: ModelOptions, values: tuple[float, ...] = (0.2, 1.0, 1.8),
                   duration_s: float = DEFAULT_DURATION_S) -> list[dict[str, Any]]:
    """MODEL-NOTES point 3: do constant weights move the steady state? For each participant at its
    Table 4 E_ref, vary one weight at a time (the others at 1) and record the steady stride/cadence
    and the final landing angle."""
    rows = []
    for name, p in PARTICIPANTS.items():
        for j, label in enumerate(weight_labels(3)):
            for v in values:
                w = [1.0, 1.0, 1.0]
                w[j] = v
                r = simulate(p, weights=w, e_ref_j=p.table4_e_ref_j, duration_s=duration_s, options=opts)
                s = r.summary
                rows.append({"participant": name, "weight": label, "value": v, "status": s.status,
                             "stride_m": s.stride_m, "cadence_hz": s.cadence_hz, "settled": s.settled,
                             "theta_end_deg": s.theta_end_deg,
                             "theta_pred_deg": math.degrees(p.theta0_rad + w[1] * p.k_theta_base
                                                            * (p.v_ref_mps - p.vx0_mps))})
    return rows


def format_effects(rows: list[dict[str, Any]]) -> str:
    lines = ["| P | varied | value | status | settled | stride m | cadence /s | theta end deg | "
             "theta0 + w_theta K_theta (v_ref - vx0) deg |", "|" + "---|" * 9]
    for r in rows:
        lines.append(f"| {r['participant']} | {r['weight']} | {r['value']} | {r['status']} | {r['settled']} | "
                     f"{r['stride_m']:.4f} | {r['cadence_hz']:.3f} | {r['theta_end_deg']:.3f} | "
                     f"{r['theta_pred_deg']:.3f} |")
    return "\n".join(lines)
