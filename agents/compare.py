"""The learned-vs-grid-searched comparison: rows, JSON (with a schema check), table and figure.

One *row* per tuning method, all measured the same way (the steady-state window of a 60 s run,
the last ``ModelOptions.window_s`` = 20 s) and compared with the experimental means of Table 5
(``Participant.targets()``):

=====================  =====================================================================
field                  meaning (units)
=====================  =====================================================================
method                 one of :data:`METHODS`
weights                (w_k, w_theta, w_f); for PPO rows the mean over the steady window
weights_range          [[min, max] x 3] over the steady window (PPO rows; constant rows: min = max)
e_ref_j                E_ref (J); for PPO rows the mean over the steady window
e_ref_range_j          [min, max] of E_ref over the steady window
stride_m, cadence_hz   steady-window means (m, steps/s)
speed_mps              steady-window mean speed (m/s)
amplitude_mm           steady-window mean COG amplitude (mm; ``ModelOptions.amplitude``)
*_error_*              simulated - experimental mean (m, steps/s, mm)
meets_target           |stride error| <= 2 mm and |cadence error| <= 0.01 steps/s (slip_env.measure's accuracy target)
speed_ok               |speed - v_ref| <= 0.002 m/s (the grid's speed objective, agents.grid)
status                 the evaluation run's status (``ok`` or the fall reason)
strides_simulated      tuning cost: running steps simulated to find the strategy (0 = none)
strides_to_target      cost when the target was first met (``None`` = not met / not tracked)
wall_s                 wall-clock time of the tuning (s)
note                   where the row comes from (e.g. "full grid" or "coarse grid")
=====================  =====================================================================

The JSON document (:func:`comparison_document`) holds ``participant``, ``target`` (the experimental
means and SDs of Table 5, the tolerances, and the paper's own errors of Table 5 (sim - exp)),
``rows`` and free-form ``meta``; :func:`validate_comparison` checks it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from slip_env.files import atomic_write, atomic_write_json
from slip_env.model.participants import V_REF_MPS, GaitStats, Participant
from slip_env.records import Record

from slip_env.measure import (AMPLITUDE_TOL_M, CADENCE_TOL_HZ, DEFAULT_MATCH, SPEED_TOL_MPS, STRIDE_TOL_M, meets_target,
                             speed_ok)

METHODS = ("base", "paper_table4", "grid", "cmaes", "online", "ppo_step", "ppo_episode")
"""Row names, in table order."""

ROW_FIELDS: dict[str, type | tuple[type, ...]] = {
    "method": str, "weights": list, "weights_range": list, "e_ref_j": float, "e_ref_range_j": list,
    "stride_m": float, "cadence_hz": float, "speed_mps": float, "amplitude_mm": float,
    "stride_error_m": float, "cadence_error_hz": float, "amplitude_error_mm": float,
    "meets_target": bool, "speed_ok": bool, "status": str, "strides_simulated": int, "strides_to_target": (int, type(None)),
    "wall_s": float, "note": str,
}
"""Every row's keys and JSON types (floats may be ``NaN`` only where a run fell: then ``None``)."""

TARGET_FIELDS = ("stride_m", "stride_sd_m", "cadence_hz", "cadence_sd_hz", "amplitude_mm", "amplitude_sd_mm",
                 "stride_tol_m", "cadence_tol_hz", "speed_tol_mps", "v_ref_mps", "source", "paper_stride_error_m", "paper_cadence_error_hz",
                 "paper_amplitude_error_mm")

SCHEMA_VERSION = 1


# --------------------------------------------------------------------------- rows
def target_dict(p: Participant, target: GaitStats | None = None, match: Sequence[str] = DEFAULT_MATCH) -> dict[str, Any]:
    """The comparison's target: experimental means and SDs (Table 5), the tolerances of the accuracy target's
    target and the paper's own simulation error (Table 5, sim - exp) for reference. When the
    amplitude is matched too (``match``), also ``match`` and ``amplitude_tol_m``."""
    t = p.targets() if target is None else target
    sim = p.paper_sim
    extra = {"match": list(match), "amplitude_tol_m": AMPLITUDE_TOL_M} if "amplitude" in match else {}
    return {**extra,
        **t.as_dict(),
        "stride_tol_m": STRIDE_TOL_M, "cadence_tol_hz": CADENCE_TOL_HZ, "speed_tol_mps": SPEED_TOL_MPS,
        "v_ref_mps": p.v_ref_mps, "source": targets_source(p) if target is None else "user target",
        "paper_stride_error_m": None if sim is None else round(sim.stride_m - t.stride_m, 6),
        "paper_cadence_error_hz": None if sim is None else round(sim.cadence_hz - t.cadence_hz, 6),
        "paper_amplitude_error_mm": None if sim is None else round(sim.amplitude_mm - t.amplitude_mm, 6),
    }


def targets_source(p: Participant) -> str:
    """Where a runner's targets come from: Table 5's experiment for the paper's P1-P4, else the
    ``[experiment]`` table of its participant file."""
    from slip_env.model.participants import is_paper_participant

    return "Table 5 (Exp), mean and SD" if is_paper_participant(p) else f"{p.name}'s [experiment] table, mean and SD"


def _f(x: Any) -> float | None:
    """A row's number: None (JSON null) for a value that is not a finite number."""
    x = _nan(x)
    return x if math.isfinite(x) else None


def _nan(x: Any) -> float:
    """``float(x)``; None is NaN (a non-finite number read back from JSON, where it is null:
    :func:`slip_env.files.finite_json`)."""
    return math.nan if x is None else float(x)


@dataclass(frozen=True)
class ComparisonRow(Record):
    """One row of the comparison (:data:`ROW_FIELDS`; the grid row also names its grid)."""

    method: str
    weights: list[float]
    weights_range: list[list[float]]
    e_ref_j: float
    e_ref_range_j: list[float]
    stride_m: float | None
    cadence_hz: float | None
    speed_mps: float | None
    amplitude_mm: float | None
    stride_error_m: float | None
    cadence_error_hz: float | None
    amplitude_error_mm: float | None
    meets_target: bool
    speed_ok: bool
    status: str
    strides_simulated: int
    strides_to_target: int | None
    wall_s: float
    note: str
    grid_kind: str | None = None
    grid_path: str | None = None

    _omit_none = ("grid_kind", "grid_path")


def make_row(method: str, *, weights: Sequence[float], e_ref_j: float, stride_m: float, cadence_hz: float,
             speed_mps: float, amplitude_mm: float, target: GaitStats, strides_simulated: int, wall_s: float,
             status: str = "ok", note: str = "", weights_range: Sequence[Sequence[float]] | None = None,
             e_ref_range_j: Sequence[float] | None = None, strides_to_target: int | None = None,
             v_ref_mps: float = V_REF_MPS, grid_kind: str | None = None, grid_path: str | None = None,
             match: Sequence[str] = DEFAULT_MATCH) -> ComparisonRow:
    """One comparison row; the errors, ``meets_target`` (with the amplitude when ``match`` has
    it) and ``speed_ok`` are computed here."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}; got {method!r}")
    w = [float(v) for v in weights]
    es = _nan(stride_m) - target.stride_m
    ec = _nan(cadence_hz) - target.cadence_hz
    ea = _nan(amplitude_mm) - target.amplitude_mm
    ok = status == "ok" and math.isfinite(es) and math.isfinite(ec)
    return ComparisonRow(
        method=method, weights=w,
        weights_range=[[float(a), float(b)] for a, b in weights_range] if weights_range is not None
        else [[v, v] for v in w],
        e_ref_j=float(e_ref_j),
        e_ref_range_j=[float(v) for v in e_ref_range_j] if e_ref_range_j is not None
        else [float(e_ref_j), float(e_ref_j)],
        stride_m=_f(stride_m), cadence_hz=_f(cadence_hz), speed_mps=_f(speed_mps), amplitude_mm=_f(amplitude_mm),
        stride_error_m=_f(es), cadence_error_hz=_f(ec), amplitude_error_mm=_f(ea),
        meets_target=bool(ok and meets_target(es, ec, amplitude_error_m=ea * 1e-3 if "amplitude" in match else None)),
        speed_ok=bool(ok and math.isfinite(_nan(speed_mps)) and speed_ok(_nan(speed_mps), v_ref_mps)),
        status=str(status), strides_simulated=int(strides_simulated),
        strides_to_target=None if strides_to_target is None else int(strides_to_target),
        wall_s=float(wall_s), note=str(note), grid_kind=grid_kind, grid_path=grid_path,
    )


def row_from_summary(method: str, *, weights: Sequence[float], e_ref_j: float, summary: Any, target: GaitStats,
                     strides_simulated: int, wall_s: float, note: str = "", strides_to_target: int | None = None,
                     v_ref_mps: float = V_REF_MPS, **extra: Any) -> ComparisonRow:
    """A row for a constant strategy from a :class:`slip_env.simulate.Summary` of its 60 s run."""
    return make_row(method, weights=weights, e_ref_j=e_ref_j, stride_m=summary.stride_m, cadence_hz=summary.cadence_hz,
                    speed_mps=summary.speed_mps, amplitude_mm=summary.amplitude_mm, target=target,
                    strides_simulated=strides_simulated, wall_s=wall_s, status=summary.status, note=note,
                    strides_to_target=strides_to_target, v_ref_mps=v_ref_mps, **extra)


def comparison_document(p: Participant, rows: Iterable[Mapping[str, Any]], target: GaitStats | None = None,
                        meta: Mapping[str, Any] | None = None, match: Sequence[str] = DEFAULT_MATCH) -> dict[str, Any]:
    """The JSON document of a comparison (rows sorted into :data:`METHODS` order)."""
    order = {m: i for i, m in enumerate(METHODS)}
    rows = sorted((dict(r) for r in rows), key=lambda r: order.get(r["method"], len(order)))
    return {"schema_version": SCHEMA_VERSION, "participant": p.name, "target": target_dict(p, target, match),
            "rows": rows, "meta": dict(meta or {})}


# --------------------------------------------------------------------------- schema
def validate_comparison(doc: Mapping[str, Any], methods: Sequence[str] = METHODS) -> None:
    """Raise ``ValueError`` naming the first problem unless ``doc`` is a valid comparison document
    holding exactly one row for each of ``methods``."""
    if not isinstance(doc, Mapping):
        raise ValueError("comparison must be a JSON object")
    for key in ("schema_version", "participant", "target", "rows"):
        if key not in doc:
            raise ValueError(f"comparison lacks {key!r}")
    if doc["schema_version"] != SCHEMA_VERSION:
        raise ValueError(f"schema_version must be {SCHEMA_VERSION}, got {doc['schema_version']!r}")
    if not isinstance(doc["participant"], str) or not doc["participant"]:
        raise ValueError("participant must be a non-empty string")
    tgt = doc["target"]
    for key in TARGET_FIELDS:
        if key not in tgt:
            raise ValueError(f"target lacks {key!r}")
    for key in ("stride_m", "cadence_hz", "amplitude_mm"):
        if not isinstance(tgt[key], (int, float)) or not math.isfinite(tgt[key]):
            raise ValueError(f"target.{key} must be a finite number")
    rows = doc["rows"]
    if not isinstance(rows, list):
        raise ValueError("rows must be a list")
    seen = [r.get("method") for r in rows if isinstance(r, Mapping)]
    if sorted(seen) != sorted(methods) or len(seen) != len(rows):
        raise ValueError(f"rows must be exactly one per method {list(methods)}; got {seen}")
    for r in rows:
        m = r["method"]
        for key, typ in ROW_FIELDS.items():
            if key not in r:
                raise ValueError(f"row {m!r} lacks {key!r}")
            v = r[key]
            fell = r.get("status") != "ok"
            if typ is float:
                if v is None and fell:
                    continue
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise ValueError(f"row {m!r}: {key} must be a finite number, got {v!r}")
            elif typ is int:
                if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                    raise ValueError(f"row {m!r}: {key} must be an integer >= 0, got {v!r}")
            elif not isinstance(v, typ):  # type: ignore[arg-type]
                raise ValueError(f"row {m!r}: {key} has type {type(v).__name__}")
        if len(r["weights"]) not in (3, 4) or not all(0.0 <= float(w) <= 2.0 for w in r["weights"]):
            raise ValueError(f"row {m!r}: weights must be 3 (4 with the fourth tactic) numbers in [0, 2], "
                             f"got {r['weights']!r}")
        if len(r["weights_range"]) != len(r["weights"]) or any(len(x) != 2 or x[0] > x[1] for x in r["weights_range"]):
            raise ValueError(f"row {m!r}: weights_range must be one [min, max] pair per weight")
        if r["status"] == "ok":
            for key, tkey in (("stride_error_m", "stride_m"), ("cadence_error_hz", "cadence_hz"),
                              ("amplitude_error_mm", "amplitude_mm")):
                if abs(r[key] - (r[tkey] - tgt[tkey])) > 1e-9 * max(1.0, abs(r[tkey])):
                    raise ValueError(f"row {m!r}: {key} is not {tkey} - target.{tkey}")
            amp = "amplitude" in tgt.get("match", DEFAULT_MATCH)
            want = meets_target(r["stride_error_m"], r["cadence_error_hz"], tgt["stride_tol_m"], tgt["cadence_tol_hz"],
                                r["amplitude_error_mm"] * 1e-3 if amp else None, tgt.get("amplitude_tol_m", 0.0))
            if r["meets_target"] != want:
                raise ValueError(f"row {m!r}: meets_target disagrees with the errors")
        elif r["meets_target"]:
            raise ValueError(f"row {m!r}: a run that fell cannot meet the target")


def write_json(doc: Mapping[str, Any], path: str | Path) -> Path:
    """Validate and write atomically (temporary file, then rename)."""
    validate_comparison(doc, [r["method"] for r in doc["rows"]])
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write_json(path, doc)


# --------------------------------------------------------------------------- table
def _num(v: Any, scale: float = 1.0, fmt: str = "{:.4f}") -> str:
    return "-" if v is None else fmt.format(v * scale)


def format_table(doc: Mapping[str, Any]) -> str:
    """The comparison as a fixed-width text table (errors in mm and steps/s)."""
    t = doc["target"]
    head = (f"{'method':<12} {'w_k':>5} {'w_th':>5} {'w_f':>5} {'E_ref J':>8} {'stride m':>8} {'cad /s':>7} "
            f"{'speed':>6} {'amp mm':>6} {'d_str mm':>8} {'d_cad /s':>8} {'d_amp mm':>8} {'target':>6} "
            f"{'strides':>11} {'wall s':>7}  note")
    lines = [f"participant {doc['participant']}: target stride {t['stride_m']:.4g} m, cadence {t['cadence_hz']:.4g} "
             f"steps/s, amplitude {t['amplitude_mm']:.4g} mm ({t['source']}); tolerance {t['stride_tol_m'] * 1e3:g} mm and "
             f"{t['cadence_tol_hz']:g} steps/s"
             + (f" and {t['amplitude_tol_m'] * 1e3:g} mm of amplitude (--match {','.join(t['match'])})"
                if "amplitude_tol_m" in t else ""), head, "-" * len(head)]
    for r in doc["rows"]:
        w = r["weights"]
        if len(w) == 4:  # the fourth tactic's w_p goes into the note (the columns stay the paper's)
            r = {**r, "note": f"w_p {w[3]:.2f}; {r['note']}"}
        lines.append(
            f"{r['method']:<12} {w[0]:>5.2f} {w[1]:>5.2f} {w[2]:>5.2f} {r['e_ref_j']:>8.2f} "
            f"{_num(r['stride_m']):>8} {_num(r['cadence_hz'], fmt='{:.3f}'):>7} {_num(r['speed_mps'], fmt='{:.3f}'):>6} "
            f"{_num(r['amplitude_mm'], fmt='{:.1f}'):>6} {_num(r['stride_error_m'], 1e3, '{:+.2f}'):>8} "
            f"{_num(r['cadence_error_hz'], fmt='{:+.4f}'):>8} {_num(r['amplitude_error_mm'], fmt='{:+.1f}'):>8} "
            f"{'yes' if r['meets_target'] else 'no':>6} {r['strides_simulated']:>11,d} {r['wall_s']:>7.1f}  "
            f"{r['note']}{'' if r['status'] == 'ok' else ' [' + r['status'] + ']'}")
    if t.get("paper_amplitude_error_mm") is not None:
        lines.append(f"paper (Table 5, sim - exp): stride {t['paper_stride_error_m'] * 1e3:+.1f} mm, cadence "
                     f"{t['paper_cadence_error_hz']:+.2f} steps/s, amplitude {t['paper_amplitude_error_mm']:+.1f} mm "
                     "(P1-P4: +8.7 to +18.4 mm)")
    return "\n".join(lines)


# --------------------------------------------------------------------------- figure
MARKERS = {"base": ("o", "tab:gray"), "paper_table4": ("s", "tab:blue"), "grid": ("D", "tab:green"),
           "cmaes": ("^", "tab:orange"), "online": ("v", "tab:red"), "ppo_step": ("*", "tab:purple"), "ppo_episode": ("P", "tab:brown")}


def _grid_sample(stride: np.ndarray, cadence: np.ndarray, e_ref: np.ndarray, max_points: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """The grid runs to draw: finite and positive, at most ``max_points`` (a fixed-seed sample);
    returns (stride, cadence, E_ref, number of drawable runs)."""
    s, c, e = (np.asarray(x, float) for x in (stride, cadence, e_ref))
    idx = np.flatnonzero(np.isfinite(s) & np.isfinite(c) & (s > 0) & (c > 0))
    n_all = len(idx)
    if n_all > max_points:
        idx = np.sort(np.random.default_rng(0).choice(idx, max_points, replace=False))
    return s[idx], c[idx], e[idx], n_all


def _views(doc: Mapping[str, Any], grid: tuple[np.ndarray, np.ndarray] | None) -> list[tuple[float, ...]]:
    """(x0, x1, y0, y1) of the two panels: the whole grid (or the rows) and the zoom on the experiment."""
    t = doc["target"]
    if grid is not None and len(grid[0]):
        s_lo, s_hi = np.percentile(grid[0], [0.5, 99.5])
        c_lo, c_hi = np.percentile(grid[1], [0.5, 99.5])
    else:
        pts = [(r["stride_m"], r["cadence_hz"]) for r in doc["rows"] if r["stride_m"] is not None and r["cadence_hz"]]
        s_lo = min([p[0] for p in pts] + [t["stride_m"]]) * 0.95
        s_hi = max([p[0] for p in pts] + [t["stride_m"]]) * 1.05
        c_lo = min([p[1] for p in pts] + [t["cadence_hz"]]) * 0.95
        c_hi = max([p[1] for p in pts] + [t["cadence_hz"]]) * 1.05
    zs = max(1.25 * t["stride_sd_m"], 0.008)
    zc = max(1.25 * t["cadence_sd_hz"], 0.03)
    return [(min(s_lo, t["stride_m"] - zs), max(s_hi, t["stride_m"] + zs), min(c_lo, t["cadence_hz"] - zc),
             max(c_hi, t["cadence_hz"] + zc)),
            (t["stride_m"] - zs, t["stride_m"] + zs, t["cadence_hz"] - zc, t["cadence_hz"] + zc)]


def _inside(view: tuple[float, ...], x: float, y: float) -> bool:
    x0, x1, y0, y1 = view
    return x0 <= x <= x1 and y0 <= y <= y1


def _draw_panel(ax: Any, doc: Mapping[str, Any], view: tuple[float, ...], v_ref_mps: float) -> list[str]:
    """The curve cadence = v_ref / stride, the experiment (mean +- SD) and each row's result that
    lies inside ``view`` (the rows outside it are returned, not drawn, so the legend lists only what
    the panel shows). Markers shrink in drawing order, so a later one on top of an earlier one
    leaves that one's rim visible. Returns the methods outside the view."""
    t = doc["target"]
    x0, x1, y0, y1 = view
    xs = np.linspace(x0, x1, 200)
    ax.plot(xs, v_ref_mps / xs, "k-", lw=1, label=f"cadence = {v_ref_mps:g} / stride")
    ax.errorbar([t["stride_m"]], [t["cadence_hz"]], xerr=[t["stride_sd_m"]], yerr=[t["cadence_sd_hz"]],
                fmt="none", ecolor="red", elinewidth=1.5, capsize=0, zorder=5, label="experiment (mean ± SD)")
    rows = [r for r in doc["rows"] if r["stride_m"] is not None and r["cadence_hz"] is not None]
    outside = [r["method"] for r in rows if not _inside(view, r["stride_m"], r["cadence_hz"])]
    shown = [r for r in rows if r["method"] not in outside]
    for i, r in enumerate(shown):
        mk, col = MARKERS.get(r["method"], ("x", "k"))
        size = 6.0 + 2.0 * (len(shown) - 1 - i)
        ax.plot(r["stride_m"], r["cadence_hz"], mk, color=col, ms=size, mec="k", mew=0.6, zorder=6 + i,
                label=r["method"])
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_xlabel("stride (m)")
    ax.set_ylabel("cadence (steps/s)")
    if outside:
        ax.text(0.01, 0.01, "outside this view: " + ", ".join(outside), transform=ax.transAxes, fontsize=7,
                va="bottom", ha="left")
    return outside


def figure_comparison(doc: Mapping[str, Any], *, grid_stride_m: np.ndarray | None = None,
                      grid_cadence_hz: np.ndarray | None = None, grid_e_ref_j: np.ndarray | None = None,
                      v_ref_mps: float = V_REF_MPS, max_points: int = 200_000, grid_label: str = "grid runs",
                      grid_n_runs: int | None = None) -> Any:
    """Fig. 4-style figure: stride vs cadence of the grid's runs coloured by E_ref, the curve
    cadence = v_ref / stride, the experiment as a red cross (mean +- SD, Table 5) and each
    method's result. Left: the whole grid; right: zoom on the experiment with the target box
    (+-2 mm, +-0.01 steps/s). At most ``max_points`` grid runs are drawn (a fixed-seed sample).
    ``grid_n_runs``: the number of runs the given ones were sampled from (for the label; default:
    as many as given)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    t = doc["target"]
    fig = Figure(figsize=(12, 5.2), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2)
    grid, sc = None, None
    if grid_stride_m is not None and len(grid_stride_m) > 0:
        gs, gc, ge, n_all = _grid_sample(grid_stride_m, grid_cadence_hz, grid_e_ref_j, max_points)
        grid = (gs, gc)
        for ax in axes:
            sc = ax.scatter(gs, gc, c=ge, s=2, cmap="viridis", alpha=0.5, linewidths=0, rasterized=True)
        n_all = max(n_all, grid_n_runs or 0)
        if len(gs) < n_all:
            grid_label = f"{grid_label} ({len(gs):,} of {n_all:,} drawn)"
    for ax, view in zip(axes, _views(doc, grid)):
        _draw_panel(ax, doc, view, v_ref_mps)
    tol_s, tol_c = t["stride_tol_m"], t["cadence_tol_hz"]
    axes[1].add_patch(Rectangle((t["stride_m"] - tol_s, t["cadence_hz"] - tol_c), 2 * tol_s, 2 * tol_c, fill=False,
                                ec="red", ls="--", lw=1, label="target (±2 mm, ±0.01 /s)"))
    axes[0].set_title(f"{doc['participant']}: {grid_label if grid is not None else 'no grid runs'}")
    axes[1].set_title("zoom on the experiment")
    if sc is not None:
        fig.colorbar(sc, ax=list(axes), label="E_ref (J)", shrink=0.9)
    axes[1].legend(fontsize=7, loc="upper right")
    return fig


def plot_comparison(doc: Mapping[str, Any], path: str | Path, grid_stride_m: np.ndarray | None = None,
                    grid_cadence_hz: np.ndarray | None = None, grid_e_ref_j: np.ndarray | None = None,
                    **kwargs: Any) -> Path:
    """Write :func:`figure_comparison` (the grid's runs, then its keyword arguments) as a PNG, atomically."""
    fig = figure_comparison(doc, grid_stride_m=grid_stride_m, grid_cadence_hz=grid_cadence_hz,
                            grid_e_ref_j=grid_e_ref_j, **kwargs)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110))
