"""``python -m slip_env calibrate``: the calibration study behind the option defaults
(:mod:`slip_env.analysis.calibrate`; docs/MODEL.md, "Calibration table")."""

from __future__ import annotations

import argparse
from dataclasses import asdict
from typing import Sequence

from ..analysis.calibrate import format_best, format_effects, format_table, run_study, weight_effects
from ..files import atomic_write_json
from ..model.options import ModelOptions
from ..simulate import DEFAULT_DURATION_S, check_duration
from .common import Parser, check_output, exit_status, run

HELP = "calibration study of the open choices"
DESCRIPTION = "Calibration study for the modelling choices the paper leaves open."


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--duration", default=f"{DEFAULT_DURATION_S:g}",
                    help=f"simulated seconds per run, (0, 3600] [{DEFAULT_DURATION_S:g}]")
    ap.add_argument("--json", help="write all rows as JSON to this file")


def run_calibrate(args: argparse.Namespace) -> int:
    duration = check_duration(args.duration, text=True)
    check_output("--json", args.json)
    rows = run_study(duration)
    print(format_table(rows))
    print()
    best = rows[0]
    print("best:", {k: best[k] for k in ("theta_sign", "speed_measure", "ev_init", "takeoff", "angle_units")})
    print(format_best(best))
    print()
    print("Point 3 (one weight varied, others 1, Table 4 E_ref), default options:")
    effects = weight_effects(ModelOptions(), duration_s=duration)
    print(format_effects(effects))
    if args.json:
        atomic_write_json(args.json, {"rows": rows, "weight_effects": effects, "default": asdict(ModelOptions())},
                          indent=1, default=float)
    return 0


def cli_calibrate(argv: Sequence[str] | None = None) -> int:
    """``python -m slip_env calibrate ...`` (arguments after the word ``calibrate``)."""
    import sys

    argv = list(sys.argv[1:] if argv is None else argv)
    ap = Parser(prog="python -m slip_env calibrate", description=DESCRIPTION)
    add_arguments(ap)
    return exit_status(lambda: run("python -m slip_env calibrate: ", lambda: run_calibrate(ap.parse_args(argv))))


if __name__ == "__main__":
    raise SystemExit(cli_calibrate())
