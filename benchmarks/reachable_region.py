"""Does the fourth tactic extend the reachable (stride, amplitude) region?
(docs/MODEL.md, "The fourth tactic").

    python -m benchmarks.reachable_region [--runs 10000] [--plots DIR] [--json FILE] [--seed 0]

For each of P1-P4 and each model (the paper's three tactics; four tactics with T_p on the landing
angle, the rest length or the push angle, K_p_base at ``options.K_P_BASE``), ``--runs`` strategies
are drawn uniformly from the paper's box (weights in [0, 2], E_ref in [E_min, E_min + 300 J],
section 3.2.3) and simulated for 60 s from Table 2's initial apex. A run is *reachable* if it does
not fall, runs at the reference speed (|speed - v_ref| <= 0.002 m/s, the grid's speed objective)
and is steady over the last 20 s (stride SD <= 2 mm, amplitude SD <= 1 mm): one rule for every
model. The region is the set of their (stride, amplitude) points.

Printed per runner and model: the reachable runs, the convex hull's extent, whether the experimental
point (Table 5) lies inside the hull and its distance to the hull's boundary in mm (negative:
inside), the closest reachable run in units of the target's tolerances (2 mm each): <= 1 means a
run within the targets exists, and the smallest amplitude error among the reachable runs within 2 mm
of the experimental stride. With ``--plots``, one figure per runner: the regions, the experimental
point and its +-2 mm box.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from slip_env.files import atomic_write
from slip_env.measure import CADENCE_TOL_HZ, STRIDE_TOL_M


MODELS = ("off", "landing_angle", "rest_length", "push_angle")
STEADY_STRIDE_SD_M = 0.002
STEADY_AMPLITUDE_SD_M = 0.001
TOL_MM = 1e3 * STRIDE_TOL_M
"""Half-width of the target box (mm), in stride and in amplitude: the 2 mm tolerance of both
(``slip_env.measure.STRIDE_TOL_M``, ``AMPLITUDE_TOL_M``)."""


def reachable(batch: dict[str, np.ndarray], v_ref_mps: float) -> np.ndarray:
    """The reachability rule of the module docstring, per row of a simulate_batch result."""
    from slip_env.measure import speed_ok

    return ((batch["status"] == 0) & (batch["n_window"] >= 2) & speed_ok(batch["speed_mps"], v_ref_mps)
            & (batch["stride_sd_m"] <= STEADY_STRIDE_SD_M) & (batch["amplitude_sd_m"] <= STEADY_AMPLITUDE_SD_M))


def hull_distance_mm(points_mm: np.ndarray, target_mm: np.ndarray) -> tuple[bool, float]:
    """(inside, signed distance to the convex hull's boundary in mm; negative inside)."""
    from scipy.spatial import ConvexHull, QhullError

    if len(points_mm) < 3:
        d = float(np.min(np.hypot(*(points_mm - target_mm).T))) if len(points_mm) else float("inf")
        return False, d
    try:
        hull = ConvexHull(points_mm)
    except QhullError:
        return False, float(np.min(np.hypot(*(points_mm - target_mm).T)))
    eq = hull.equations  # a x + b y + c <= 0 inside, (a, b) unit normals
    signed = eq[:, :2] @ target_mm + eq[:, 2]
    inside = bool(np.all(signed <= 0.0))
    if inside:
        return True, float(signed.max())
    best = np.inf  # outside: distance to the nearest edge segment
    v = points_mm[hull.vertices]
    for a, b in zip(v, np.roll(v, -1, axis=0)):
        ab = b - a
        t = np.clip(np.dot(target_mm - a, ab) / max(np.dot(ab, ab), 1e-300), 0.0, 1.0)
        best = min(best, float(np.hypot(*(a + t * ab - target_mm))))
    return False, best


def region(name: str, model: str, n_runs: int, seed: int, threads: int | None) -> dict[str, Any]:
    from slip_env import simulate_batch
    from slip_env.model.options import ModelOptions
    from slip_env.model.participants import get_participant
    from slip_env.strategy import E_REF_SPAN_J

    p = get_participant(name)
    t = p.targets()
    o = ModelOptions(potential_tactic=model)
    rng = np.random.default_rng([seed, MODELS.index(model), int(name[1:]) if name[1:].isdigit() else 0])
    w = rng.uniform(0.0, 2.0, (n_runs, o.n_tactics))
    e = p.e_min_j + rng.uniform(0.0, E_REF_SPAN_J, n_runs)
    b = simulate_batch(p, w, e, options=o, threads=threads)
    ok = reachable(b, p.v_ref_mps)
    pts = np.column_stack([b["stride_m"][ok] * 1e3, b["amplitude_m"][ok] * 1e3])
    target = np.array([t.stride_m * 1e3, t.amplitude_mm])
    inside, dist = hull_distance_mm(pts, target)
    closest = float(np.min(np.hypot(*((pts - target) / TOL_MM).T))) if len(pts) else float("inf")
    cad_ok = np.abs(b["cadence_hz"][ok] - t.cadence_hz) <= CADENCE_TOL_HZ
    within = np.abs(pts - target) <= TOL_MM
    at_stride = np.abs(pts[:, 0] - target[0]) <= TOL_MM
    best_amp = float(np.min(np.abs(pts[at_stride, 1] - target[1]))) if at_stride.any() else None
    return dict(participant=name, model=model, runs=n_runs, reachable=int(ok.sum()),
                stride_range_mm=[float(pts[:, 0].min()), float(pts[:, 0].max())] if len(pts) else None,
                amplitude_range_mm=[float(pts[:, 1].min()), float(pts[:, 1].max())] if len(pts) else None,
                inside_hull=inside, hull_distance_mm=dist, closest_in_tolerances=closest,
                runs_meeting_all_three=int((within.all(axis=1) & cad_ok).sum()), best_amplitude_error_at_stride_mm=best_amp,
                points_mm=pts.tolist())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--participants", default="P1,P2,P3,P4")
    ap.add_argument("--runs", type=int, default=10000, help="strategies per runner and model [10000]")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--plots", help="directory for reachable_<P>.png")
    ap.add_argument("--json", help="write the regions (points included) as JSON")
    a = ap.parse_args(argv)
    if a.runs < 1:
        ap.error("--runs must be >= 1")
    from slip_env.model.participants import get_participant

    results = []
    print(f"{'runner':6} {'model':14} {'reachable':>9} {'stride range mm':>17} {'amp range mm':>13} {'inside':>6} "
          f"{'to hull mm':>10} {'closest/tol':>11} {'meet all 3':>10} {'|amp err| at stride':>19}")
    for name in a.participants.split(","):
        for model in MODELS:
            r = region(name, model, a.runs, a.seed, a.threads)
            results.append(r)
            sr = "-" if r["stride_range_mm"] is None else "{:.0f}..{:.0f}".format(*r["stride_range_mm"])
            ar = "-" if r["amplitude_range_mm"] is None else "{:.1f}..{:.1f}".format(*r["amplitude_range_mm"])
            label = "3 tactics" if model == "off" else model
            print(f"{name:6} {label:14} {r['reachable']:9d} {sr:>17} {ar:>13} {str(r['inside_hull']):>6} "
                  f"{r['hull_distance_mm']:+10.2f} {r['closest_in_tolerances']:11.2f} {r['runs_meeting_all_three']:10d} "
                  f"{'-' if r['best_amplitude_error_at_stride_mm'] is None else format(r['best_amplitude_error_at_stride_mm'], '.2f'):>19}",
                  flush=True)
    if a.plots:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        out = Path(a.plots)
        out.mkdir(parents=True, exist_ok=True)
        colours = {"off": "0.6", "landing_angle": "tab:blue", "rest_length": "tab:green", "push_angle": "tab:orange"}
        for name in a.participants.split(","):
            t = get_participant(name).targets()
            x, y = t.stride_m * 1e3, t.amplitude_mm
            fig, axes = plt.subplots(1, 2, figsize=(11, 4.5))
            for ax, zoom in zip(axes, (False, True)):
                for r in (r for r in results if r["participant"] == name):
                    pts = np.asarray(r["points_mm"]).reshape(-1, 2)
                    label = ("three tactics" if r["model"] == "off"
                             else f"four, T_p on the {r['model'].replace('_', ' ')}")
                    ax.scatter(pts[:, 0], pts[:, 1], s=6, alpha=0.5, color=colours[r["model"]],
                               label=f"{label} ({len(pts)} runs)")
                ax.add_patch(plt.Rectangle((x - TOL_MM, y - TOL_MM), 2 * TOL_MM, 2 * TOL_MM, fill=False, color="red"))
                ax.plot([x], [y], "r*", ms=9, label="experiment (Table 5), +-2 mm box")
                ax.set_xlabel("steady stride (mm)")
                ax.set_ylabel("steady amplitude (mm)")
                if zoom:
                    ax.set_xlim(x - 80, x + 80)
                    ax.set_ylim(y - 25, y + 25)
                    ax.set_title("near the experiment")
                else:
                    ax.set_title(f"{name}: reachable (stride, amplitude), {a.runs} strategies per model")
                    ax.legend(fontsize=7)
            fig.tight_layout()
            fig.savefig(out / f"reachable_{name}.png", dpi=100)
            plt.close(fig)
    if a.json:
        atomic_write(a.json, json.dumps(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
