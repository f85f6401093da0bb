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


def format_reproduce_table(runs: dict[str, dict[str, Any]]) -> str:
    """Table 5, ours (base gains and Table 4 weights) beside the paper's simulation and the experiment."""
    head = (f"{'P':3s}{'metric':19s}{'base':>10s}{'table4':>10s}{'paper sim':>11s}{'table4/sim':>11s}"
            f"{'experiment':>12s}   {'table4 - exp, 95 % Welch CI':32s}{'paper CI':s}")
    lines = [head, "-" * len(head)]
    for name, pair in runs.items():
        p = pair["table4"].participant
        b, t = pair["base"].summary, pair["table4"].summary
        bv, tv = b.as_dict(), t.as_dict()  # None where a steady window holds no step
        comp = table5_comparison(pair["table4"]) if t.n_window >= 2 else None
        for i, (attr, _sd, label, gs, spec) in enumerate(SUMMARY_ROWS):
            ps = getattr(p.paper_sim, gs) if gs else None
            ex = getattr(p.experiment, gs) if gs else (p.v_ref_mps if attr == "speed_mps" else None)
            rel = f"{100 * (tv[attr] / ps - 1):+.2f} %" if ps and tv[attr] is not None else ""
            ci = paper_ci = ""
            if comp is not None and gs in comp.index:
                r = comp.loc[gs]
                ci = f"{r['diff']:+.3g} [{r['ci_lo']:+.3g}, {r['ci_hi']:+.3g}]"
                paper_ci = f"[{r['paper_ci_lo']:+.3g}, {r['paper_ci_hi']:+.3g}]"
            lines.append(f"{name if i == 0 else '':3s}{label:19s}{fmt(spec, bv[attr]):>10s}"
                         f"{fmt(spec, tv[attr]):>10s}{fmt(spec, ps):>11s}{rel:>11s}{fmt(spec, ex):>12s}"
                         f"   {ci:32s}{paper_ci}")
        lines.append(f"{'':3s}{'status':19s}{b.status:>10s}{t.status:>10s}")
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
