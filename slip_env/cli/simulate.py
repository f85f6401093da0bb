"""``python -m slip_env simulate``: one run; a summary, and optionally JSON, per-step CSV and
Fig. 3's four panels."""

from __future__ import annotations

import argparse
from typing import Any

from ..analysis.reproduce import SUMMARY_ROWS, fmt
from ..checks import check_range_text
from ..files import check_outputs
from ..model.participants import is_participant_path
from ..analysis.plots import PLOT_DPI
from ..files import write_together
from ..simulate import DEFAULT_DURATION_S, E_REF_RANGE, INTEGRATORS, check_duration, simulate
from .args import PARTICIPANT_HELP
from .common import (add_option_flags, changed_options, check_output, json_text, options_from_args, parse_weights,
                     resolve_participant)

HELP = "one run: summary, JSON, per-step CSV, Fig. 3 plot"
DESCRIPTION = "Simulate one run from the participant's initial apex (Table 2)."


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--participant", default="P1", help=f"{PARTICIPANT_HELP} [P1]")
    ap.add_argument("--weights", help="w_k,w_theta,w_f in [0, 2] [the participant's Table 4 weights]")
    ap.add_argument("--e-ref", dest="e_ref", help="reference energy E_ref in J, (0, 100000] [Table 4 E_ref]")
    ap.add_argument("--duration", default=f"{DEFAULT_DURATION_S:g}",
                    help=f"simulated time in s, (0, 3600] [{DEFAULT_DURATION_S:g}]")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="NAME=VALUE",
                    help="override a participant parameter (m, k, c, L0, theta0, vx0, y0, K_k, K_theta, K_f, "
                         "v_ref, ...); repeatable")
    ap.add_argument("--integrator", default="fast", choices=INTEGRATORS, help="[fast]")
    ap.add_argument("--json", help="write status, per-step records and summary as JSON")
    ap.add_argument("--csv", help="write the per-step records as CSV")
    ap.add_argument("--plot", help="write Fig. 3's four panels as PNG")
    add_option_flags(ap)


def run(args: argparse.Namespace) -> int:
    from ..analysis.metrics import table5_comparison

    p = resolve_participant(args.participant, args.sets)
    opts = options_from_args(args)
    weights = parse_weights(args.weights, opts.weight_labels) if args.weights is not None else None
    e_ref = check_range_text("e_ref_j", args.e_ref, *E_REF_RANGE, False, True) if args.e_ref is not None else None
    duration = check_duration(args.duration, text=True)
    for label in ("json", "csv", "plot"):
        check_output(f"--{label}", getattr(args, label))
    check_outputs([(f"--{label}", getattr(args, label)) for label in ("json", "csv", "plot")],
                  inputs=[("--participant", args.participant if is_participant_path(args.participant) else None)])
    if args.plot:
        from ..analysis.plots import plot_format

        plot_fmt = plot_format("--plot", args.plot)
    result = simulate(p, weights=weights, e_ref_j=e_ref, duration_s=duration, options=opts, integrator=args.integrator)
    s = result.summary
    comparison = table5_comparison(result) if p.experiment is not None and s.n_window >= 2 else None
    print_summary(result, comparison, opts.window_s, duration)
    outputs: list = []
    if args.json:
        data: dict[str, Any] = result.to_json_dict()
        if comparison is not None:
            data["table5_comparison"] = comparison.reset_index().to_dict(orient="records")
        outputs.append((args.json, json_text(data)))
    if args.csv:
        from ..analysis.metrics import steps_frame

        outputs.append((args.csv, steps_frame(result).to_csv(index=False)))
    if args.plot:
        from ..analysis.plots import figure3

        fig = figure3(result)
        outputs.append((args.plot, lambda tmp: fig.savefig(tmp, dpi=PLOT_DPI, format=plot_fmt)))
    write_together(outputs)
    return 0


def print_summary(result: Any, comparison: Any, window_s: float, duration: float) -> None:
    """The run's summary beside the paper's simulation and the experiment (Table 5)."""
    p, s = result.participant, result.summary
    values = s.as_dict()  # None where the steady window holds no step
    # a run ends at its first apex at or after the duration: one shorter than the first step ran that whole step
    ran = (f" (shorter than one step: ran to the step's apex, t = {s.t_end_s:.2f} s)"
           if s.n_steps == 1 and s.t_end_s > duration else "")
    print(f"{p.name}: weights {tuple(result.weights)}, E_ref {result.e_ref_j:g} J, {duration:g} s{ran}, "
          f"{result.integrator} integrator, options {changed_options(result.options) or 'default'}")
    print(f"status {s.status}: {s.n_steps} steps to t = {s.t_end_s:.2f} s, steady window {s.n_window} steps "
          f"(last {window_s:g} s), {'settled' if s.settled else 'NOT settled'}, wall {result.wall_s:.4f} s")
    print(f"{'':20s}{'ours':>10s}{'sd':>10s}{'paper sim':>11s}{'experiment':>12s}")
    for attr, sd_attr, label, gs, spec in SUMMARY_ROWS:
        sd = values[sd_attr] if sd_attr else None
        ps = getattr(p.paper_sim, gs) if (gs and p.paper_sim is not None) else None
        ex = getattr(p.experiment, gs) if (gs and p.experiment is not None) else None
        if attr == "speed_mps":
            ex = p.v_ref_mps  # the treadmill speed
        print(f"{label:20s}{fmt(spec, values[attr]):>10s}{fmt('{:.3g}', sd):>10s}{fmt(spec, ps):>11s}"
              f"{fmt(spec, ex):>12s}")
    if comparison is not None:
        n_exp = int(comparison["exp_n"].iloc[0])
        parts = [f"{m} {r['diff']:+.3g} [{r['ci_lo']:+.3g}, {r['ci_hi']:+.3g}]" for m, r in comparison.iterrows()]
        print(f"ours - experiment, 95 % Welch CI (n_exp = {n_exp}): " + "; ".join(parts))
