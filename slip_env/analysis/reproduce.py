"""Table 5 and Fig. 3 of the paper for P1-P4: the eight runs (base gains and Table 4 weights),
ours beside the paper's simulation and the experiment, with Welch confidence intervals."""

from __future__ import annotations

from typing import Any

from ..model.options import DEFAULT_OPTIONS, ModelOptions
from ..model.participants import PARTICIPANTS
from ..simulate import DEFAULT_DURATION_S, simulate
from .metrics import table5_comparison

SUMMARY_ROWS = (  # (Summary attribute, its SD attribute, label, GaitStats attribute or None, format)
    ("stride_m", "stride_sd_m", "stride (m)", "stride_m", "{:.4f}"),
    ("cadence_hz", "cadence_sd_hz", "cadence (steps/s)", "cadence_hz", "{:.4f}"),
    ("speed_mps", "speed_sd_mps", "speed (m/s)", None, "{:.4f}"),
    ("amplitude_mm", "amplitude_sd_mm", "amplitude (mm)", "amplitude_mm", "{:.2f}"),
    ("settling_time_s", None, "settling time (s)", None, "{:.2f}"),
)

"""The summary rows printed by ``simulate`` and ``reproduce``."""


def fmt(spec: str, v: float | None) -> str:
    """``spec.format(v)``, or ``-`` for None."""
    return "-" if v is None else spec.format(v)


def reproduce_runs(duration_s: float = DEFAULT_DURATION_S, options: ModelOptions = DEFAULT_OPTIONS,
                   integrator: str = "fast") -> dict[str, dict[str, Any]]:
    """The eight runs of ``reproduce``: {participant: {"base": RunResult, "table4": RunResult}}."""
    out: dict[str, dict[str, Any]] = {}
    for name, p in PARTICIPANTS.items():
        out[name] = {
            "base": simulate(p, weights=(1.0, 1.0, 1.0), e_ref_j=p.table4_e_ref_j, duration_s=duration_s,
                             options=options, integrator=integrator),
            "table4": simulate(p, duration_s=duration_s, options=options, integrator=integrator),
        }
    return out


def e_ref_for_stride(p: Any, weights: tuple, options: ModelOptions, stride_m: float, centre_j: float,
                     duration_s: float = DEFAULT_DURATION_S, half_width_j: float = 60.0, step_j: float = 2.0,
                     tol_j: float = 1e-4, integrator: str = "fast") -> tuple[float, Any] | None:
    """The simplest tuner of E_ref alone: walk out from ``centre_j`` in ``step_j`` steps until two
    runs that last ``duration_s`` bracket ``stride_m`` (the steady stride grows with E_ref), then
    bisect to ``tol_j``. Returns (E_ref, RunResult), or None if no bracket of ok runs lies within
    ``centre_j +- half_width_j``."""

    def run(e: float) -> Any:
        return simulate(p, weights, e, options=options, duration_s=duration_s, integrator=integrator)

    r0 = run(centre_j)
    if r0.status != "ok":
        return None
    direction = 1.0 if r0.summary.stride_m < stride_m else -1.0
    e_prev, r_prev = centre_j, r0
    e = centre_j
    while abs(e - centre_j) < half_width_j:
        e = e_prev + direction * step_j
        r = run(e)
        if r.status != "ok":
            return None
        if (r.summary.stride_m - stride_m) * direction >= 0.0:
            (lo, r_lo), (hi, r_hi) = sorted(((e_prev, r_prev), (e, r)), key=lambda x: x[0])
            best = r_lo
            while hi - lo > tol_j:
                mid = 0.5 * (lo + hi)
                rm = run(mid)
                if rm.status != "ok":
                    return None
                if rm.summary.stride_m < stride_m:
                    lo, best = mid, rm
                else:
                    hi, best = mid, rm
            return float(best.e_ref_j), best
        e_prev, r_prev = e, r
    return None


FOUR_TACTICS_DEFAULT = "landing_angle"
"""The fourth tactic's actuator ``reproduce --tactics 4`` uses unless ``--potential-tactic`` names
one (docs/MODEL.md, "The fourth tactic": the only one whose static offset reaches the experimental
amplitude at the experimental stride with a physical offset)."""


def read_strategies(path: str, potential_tactic: str) -> dict[str, tuple[tuple[float, ...], float]]:
    """Tuned four-tactic strategies of P1-P4 from a JSON list of rows with ``participant``,
    ``model`` (the actuator), ``weights`` (4) and ``e_ref_j`` (``benchmarks/bench_fourth_tactic.py
    --json``): ``{participant: (weights, e_ref_j)}`` of the rows of ``potential_tactic``.
    ValueError naming the file and the problem."""
    from ..checks import check_range, is_number, shown
    from ..files import SMALL_INPUT_MAX_BYTES, read_input_json

    rows = read_input_json(path, "--strategies", SMALL_INPUT_MAX_BYTES)
    shape = "a JSON list of rows (objects) with participant, model, weights, e_ref_j"
    if not isinstance(rows, list):
        raise ValueError(f"--strategies {path}: must be {shape}, got a JSON {type(rows).__name__}")
    out: dict[str, tuple[tuple[float, ...], float]] = {}
    for i, r in enumerate(rows):
        if not isinstance(r, dict):
            raise ValueError(f"--strategies {path}: row {i} must be an object ({shape}), got {shown(r)}")
        if r.get("model") != potential_tactic:
            continue
        missing = [k for k in ("participant", "weights", "e_ref_j") if k not in r]
        if missing:
            raise ValueError(f"--strategies {path}: row {i} lacks {', '.join(missing)}")
        name, w, e = r["participant"], r["weights"], r["e_ref_j"]
        if not isinstance(name, str):
            raise ValueError(f"--strategies {path}: row {i}: participant must be a name (P1-P4), got {shown(name)}")
        if not isinstance(w, list) or not all(is_number(x) for x in w):
            raise ValueError(f"--strategies {path}: row {i}: weights must be a list of numbers in [0, 2], got {shown(w)}")
        if name in out:
            raise ValueError(f"--strategies {path}: row {i}: a second {potential_tactic} row for {name}")
        try:
            out[name] = (tuple(check_range(f"weights[{j}]", x, 0.0, 2.0) for j, x in enumerate(w)),
                         check_range("e_ref_j", e, 0.0, 1e5, False, True))
        except ValueError as err:
            raise ValueError(f"--strategies {path}: row {i}: {err}") from None
    missing = [n for n in PARTICIPANTS if n not in out]
    if missing:
        raise ValueError(f"--strategies {path}: no {potential_tactic} row for {', '.join(missing)}")
    bad = [n for n in PARTICIPANTS if len(out[n][0]) != 4]
    if bad:
        raise ValueError(f"--strategies {path}: the {potential_tactic} rows of {', '.join(bad)} need 4 weights")
    return out


def reproduce_four_tactic_runs(duration_s: float = DEFAULT_DURATION_S, options: ModelOptions = DEFAULT_OPTIONS,
                               integrator: str = "fast",
                               strategies: dict[str, tuple[tuple[float, ...], float]] | None = None
                               ) -> dict[str, dict[str, Any]]:
    """``reproduce --tactics 4``: {participant: {"base": the three-tactic Table 4 run, "table4": the
    four-tactic run}}, the latter with Table 4's weights, w_p = 1 and E_ref tuned onto the
    experimental stride by :func:`e_ref_for_stride` (fast integrator; the found strategy is then
    run with ``integrator``). A runner whose tuning finds no bracket gets its four-tactic run at
    Table 4's E_ref (its status shows whether it lasted). ``strategies`` (:func:`read_strategies`):
    run these tuned strategies instead."""
    if options.potential_tactic == "off":
        options = options.replace(potential_tactic=FOUR_TACTICS_DEFAULT)
    out: dict[str, dict[str, Any]] = {}
    for name, p in PARTICIPANTS.items():
        if strategies is not None:
            w, e = strategies[name]
            found: Any = (e, None)
        else:
            w = p.table4_weights + (1.0,)
            found = e_ref_for_stride(p, w, options, p.targets().stride_m, p.table4_e_ref_j, duration_s)
            e = p.table4_e_ref_j if found is None else found[0]
        out[name] = {
            "base": simulate(p, duration_s=duration_s, options=options.replace(potential_tactic="off", k_p_base=None),
                             integrator=integrator),
            "table4": simulate(p, w, e, duration_s=duration_s, options=options, integrator=integrator),
            "tuned": found is not None,
        }
    return out


FELL_MARK = "*"
"""Marks the values of a run that did not last (status other than ``ok``) in Table 5's text."""


def _cell(text: str, width: int) -> str:
    """``text`` right-aligned in ``width``, or after one space if it is wider (never glued)."""
    return f"{text:>{width}s}" if len(text) < width else " " + text


def format_reproduce_table(runs: dict[str, dict[str, Any]], labels: tuple[str, str] = ("base", "table4")) -> str:
    """Table 5, ours (base gains and Table 4 weights; with ``--tactics 4``: three and four tactics)
    beside the paper's simulation and the experiment. The values of a run that fell (status other
    than ``ok``) carry :data:`FELL_MARK` and get no comparison: they are the steps before the fall,
    not a steady gait; a footnote says so."""
    a, b = labels
    wa, wb, wrel = max(10, len(a) + 1), max(10, len(b) + 1), max(11, len(b + "/sim") + 1)
    head = (f"{'P':3s}{'metric':19s}{a:>{wa}s}{b:>{wb}s}{'paper sim':>11s}{b + '/sim':>{wrel}s}"
            f"{'experiment':>12s}   {b + ' - exp, 95 % Welch CI':32s}{'paper CI':s}")
    lines = [head, "-" * len(head)]
    any_fell = False
    for name, pair in runs.items():
        p = pair["table4"].participant
        b, t = pair["base"].summary, pair["table4"].summary
        bv, tv = b.as_dict(), t.as_dict()  # None where a steady window holds no step
        b_fell, t_fell = b.status != "ok", t.status != "ok"
        any_fell |= b_fell or t_fell
        comp = table5_comparison(pair["table4"]) if t.n_window >= 2 and not t_fell else None
        for i, (attr, _sd, label, gs, spec) in enumerate(SUMMARY_ROWS):
            ps = getattr(p.paper_sim, gs) if gs else None
            ex = getattr(p.experiment, gs) if gs else (p.v_ref_mps if attr == "speed_mps" else None)
            rel = f"{100 * (tv[attr] / ps - 1):+.2f} %" if ps and tv[attr] is not None and not t_fell else ""
            ci = paper_ci = ""
            if comp is not None and gs in comp.index:
                r = comp.loc[gs]
                ci = f"{r['diff']:+.3g} [{r['ci_lo']:+.3g}, {r['ci_hi']:+.3g}]"
                paper_ci = f"[{r['paper_ci_lo']:+.3g}, {r['paper_ci_hi']:+.3g}]"
            bs = fmt(spec, bv[attr]) + (FELL_MARK if b_fell and bv[attr] is not None else "")
            ts = fmt(spec, tv[attr]) + (FELL_MARK if t_fell and tv[attr] is not None else "")
            lines.append(f"{name if i == 0 else '':3s}{label:19s}{bs:>{wa}s}"
                         f"{ts:>{wb}s}{fmt(spec, ps):>11s}{rel:>{wrel}s}{fmt(spec, ex):>12s}"
                         f"   {ci:32s}{paper_ci}")
        lines.append(f"{'':3s}{'status':19s}{_cell(b.status, wa)}{_cell(t.status, wb)}")
    if any_fell:
        lines.append(f"{FELL_MARK} the run fell (its status): the values are those of its steps before the fall, "
                     "not a steady gait, and are not compared")
    return "\n".join(lines)


def reproduce_json(runs: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """``{participant: {"base": summary, "table4": summary, "paper_sim": ..., "experiment": ...,
    "table5_comparison": [...]}}``."""
    out: dict[str, Any] = {}
    for name, pair in runs.items():
        p = pair["table4"].participant
        entry: dict[str, Any] = {
            "base": pair["base"].summary.as_dict(),
            "table4": pair["table4"].summary.as_dict(),
            "paper_sim": p.paper_sim.as_dict() if p.paper_sim else None,
            "experiment": p.experiment.as_dict() if p.experiment else None,
        }
        if pair["table4"].summary.n_window >= 2:
            entry["table5_comparison"] = table5_comparison(pair["table4"]).reset_index().to_dict(orient="records")
        out[name] = entry
    return out
