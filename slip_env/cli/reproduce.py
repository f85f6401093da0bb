"""``python -m slip_env reproduce``: Table 5 for P1-P4 under base gains (weights 1, Table 4 E_ref)
and Table 4's weights, beside the paper's simulation and the experiment; Fig. 3a/3b."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..analysis.metrics import experimental_n
from ..analysis.reproduce import (FOUR_TACTICS_DEFAULT, format_reproduce_table, read_strategies,
                                  reproduce_four_tactic_runs, reproduce_json, reproduce_runs)
from ..files import check_outputs
from ..simulate import DEFAULT_DURATION_S, INTEGRATORS, check_duration
from ..files import write_together
from .common import (add_option_flags, changed_options, check_given, check_output, check_output_dir, json_text,
                     options_from_args)

HELP = "Table 5 and Fig. 3a/3b for P1-P4"
DESCRIPTION = ("Table 5 for P1-P4 under base gains (weights 1, Table 4 E_ref) and Table 4 weights, beside the "
               "paper's simulation and the experiment.")


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--json", help="write {participant: {base, table4, paper_sim, experiment, ...}} as JSON")
    ap.add_argument("--plots", help="directory for fig3a_<P>.png (base gains, first 20 s) and fig3b_<P>.png")
    ap.add_argument("--duration", default=f"{DEFAULT_DURATION_S:g}",
                    help=f"simulated time in s, (0, 3600] [{DEFAULT_DURATION_S:g}]")
    ap.add_argument("--integrator", default="fast", choices=INTEGRATORS, help="[fast]")
    ap.add_argument("--tactics", default="3", choices=("3", "4"),
                    help="3: the paper's runs; 4: with the fourth (potential-energy) tactic, --potential-tactic "
                         f"[{FOUR_TACTICS_DEFAULT}], Table 4 weights, w_p 1, E_ref tuned onto each experimental stride [3]")
    ap.add_argument("--strategies", metavar="FILE",
                    help="with --tactics 4: run these tuned strategies (JSON rows with participant, model, weights, "
                         "e_ref_j, as benchmarks/bench_fourth_tactic.py --json writes) instead of tuning E_ref alone")
    add_option_flags(ap)


def run(args: argparse.Namespace) -> int:
    duration = check_duration(args.duration, text=True)
    check_given("--strategies", args.strategies, "a JSON file of tuned strategies, or leave --strategies out")
    if args.tactics == "4" and getattr(args, "opt_potential_tactic", None) is None:
        args.opt_potential_tactic = FOUR_TACTICS_DEFAULT
    opts = options_from_args(args)
    check_output("--json", args.json)
    check_output_dir("--plots", args.plots)  # created only when the plots are written
    check_outputs([("--json", args.json)], inputs=[("--strategies", args.strategies)], owned_dirs=[("--plots", args.plots)])
    four = args.tactics == "4"
    if args.strategies is not None and not four:
        raise ValueError("--strategies is used only with --tactics 4")
    strategies = read_strategies(args.strategies, opts.potential_tactic) if args.strategies is not None else None
    if four:
        runs = reproduce_four_tactic_runs(duration, opts, args.integrator, strategies)
        opts = next(iter(runs.values()))["table4"].options
    else:
        runs = reproduce_runs(duration, opts, args.integrator)
    print(f"Table 5 reproduction: {duration:g} s runs, {args.integrator} integrator, options "
          f"{changed_options(opts) or 'default'}; steady window = last {opts.window_s:g} s")
    if four:
        if strategies is not None:
            print(f"four tactics: the strategies of {args.strategies} ("
                  + ", ".join(f"{n}: weights {pair['table4'].weights}, E_ref {pair['table4'].e_ref_j:.2f} J"
                              for n, pair in runs.items()) + ")")
        else:
            print("four tactics: Table 4 weights, w_p = 1, E_ref tuned onto each experimental stride ("
                  + ", ".join(f"{n}: {pair['table4'].e_ref_j:.3f} J" + ("" if pair["tuned"] else " (no bracket: Table 4's)")
                              for n, pair in runs.items()) + ")")
    print(format_reproduce_table(runs, ("3 tactics", "4 tactics") if four else ("base", "table4")))
    print("Welch CI: simulation steps of the steady window vs Table 5's experimental mean/SD with assumed n_exp = "
          "2 min x cadence (" + ", ".join(f"{n}: {experimental_n(pair['table4'].participant)}"
                                          for n, pair in runs.items()) + ")")
    outputs: list = []
    if args.json:
        outputs.append((args.json, json_text(reproduce_json(runs))))
    if args.plots:
        from ..analysis.plots import PLOT_DPI, figure3

        for name, pair in runs.items():
            figs = (
                (("fig3a", pair["base"], {"t_max_s": 20.0, "title": f"Fig. 3a ({name}): base gains, first 20 s"}),
                 ("fig3b", pair["table4"], {"title": f"Fig. 3b ({name}): Table 4 weights {pair['table4'].weights}"}))
                if not four else
                (("fig3_4tactics", pair["table4"], {"title": f"Fig. 3 ({name}), four tactics ({opts.potential_tactic}): "
                                                             f"weights {pair['table4'].weights}, "
                                                             f"E_ref {pair['table4'].e_ref_j:.2f} J"}),))
            for fig_name, result, kw in figs:
                fig = figure3(result, **kw)
                outputs.append((Path(args.plots) / f"{fig_name}_{name}.png",
                                lambda tmp, fig=fig: fig.savefig(tmp, dpi=PLOT_DPI)))
    write_together(outputs, make_parents=True)  # all or nothing, the plot directory included
    return 0
