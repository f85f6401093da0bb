"""``python -m slip_env identify``: a runner's SLIP parameters and gait targets from a treadmill
trial CSV (:mod:`slip_env.identify`), written as a participant TOML.

Errors (bad input, a failed identification) are one line ``identify: error: ...`` on stderr,
exit status 2, and nothing is written.
"""

from __future__ import annotations

import argparse
from dataclasses import MISSING, dataclass
from pathlib import Path
from typing import Sequence

from ..checks import check_name
from ..files import write_together
from ..identify import REQUIRED_COLUMNS, IdentificationError, identify, read_trial, to_participant, toml_comment
from ..model.participants import V_REF_MPS, save_participant
from .args import add_flags, check_settings, flag_of, from_flags, setting
from .common import Parser, check_output, exit_status, run

LABEL = "identify: "
"""Prefix of this command's error line (``identify: error: ...``)."""
HELP = "identify participant parameters from a treadmill trial"
DESCRIPTION = ("Identify SLIP parameters (k, c, L0, mass, initial apex state) and gait targets from a treadmill trial "
               "CSV (columns " + ", ".join(REQUIRED_COLUMNS) + ") and write a participant TOML.")


@dataclass(frozen=True)
class IdentifyArgs:
    """The command's settings (one flag each)."""

    csv: str = setting(MISSING, "trial CSV, uniformly sampled at >= 200 Hz")
    out: str = setting(MISSING, "participant TOML to write", metavar="FILE.toml")
    mass: float | None = setting(None, "runner mass (kg); none: mean vertical GRF over whole cycles / g",
                                 low=0.0, high=500.0, low_inclusive=False, metavar="KG")
    v_ref: float = setting(V_REF_MPS, "reference speed of the speed tactic (m/s, section 4.1)", low=0.0, high=15.0,
                           low_inclusive=False, metavar="MPS")
    belt_speed: float | None = setting(None, "treadmill belt speed (m/s); none: --v-ref; 0 for a trial recorded over "
                                             "ground", low=0.0, high=15.0, metavar="MPS")
    name: str | None = setting(None, "participant name: letters, digits, _-.+, not starting with '.', <= 64 "
                                     "characters (none: the --out file's stem)")
    height: float | None = setting(None, "body height (m), stored only (none: the nearest participant's)",
                                   low=0.0, high=3.0, low_inclusive=False, metavar="M")
    plot: str | None = setting(None, "plot measured vs fitted leg force and the stance detection",
                               metavar="FILE.png")

    def __post_init__(self) -> None:
        check_settings(self, label=flag_of)


def add_arguments(ap: argparse.ArgumentParser) -> None:
    add_flags(ap, IdentifyArgs)


def build_parser() -> argparse.ArgumentParser:
    ap = Parser(prog="python -m slip_env identify", description=DESCRIPTION)
    add_arguments(ap)
    return ap


def run_args(ns: argparse.Namespace) -> int:
    """Run the command on parsed flags (``python -m slip_env identify``)."""
    return run_identify(from_flags(IdentifyArgs, ns))


def run_identify(args: IdentifyArgs) -> int:
    """Identify and write; raises ValueError (IdentificationError) on bad input, before writing."""
    out = Path(args.out)
    if out.suffix != ".toml":
        raise IdentificationError(f"--out must be a .toml path, got {args.out!r}")
    for label, p in (("--out", out), ("--plot", Path(args.plot) if args.plot else None)):
        if p is not None and not p.parent.resolve().is_dir():
            raise IdentificationError(f"{label}: directory {str(p.parent)!r} does not exist")
        check_output(label, p)
    name = check_name("--name" if args.name else "--name (default: the --out file's stem)", args.name or out.stem)
    data = read_trial(args.csv)
    ident = identify(data, mass_kg=args.mass, v_ref_mps=args.v_ref, belt_speed_mps=args.belt_speed)
    p = to_participant(ident, name=name, height_m=args.height)
    outputs: list = [(out, lambda tmp: save_participant(p, tmp, toml_comment(ident, str(args.csv))))]
    if args.plot:
        from ..identify.plot import figure_identification

        fig = figure_identification(ident)
        outputs.append((args.plot, lambda tmp: fig.savefig(tmp, dpi=110)))
    write_together(outputs)
    _report(ident, p, args, out)
    return 0


def _report(ident, p, args: IdentifyArgs, out: Path) -> None:
    e = ident.experiment
    print(f"identified {p.name} from {args.csv}: {ident.n_steps} complete steps at {ident.rate_hz:.6g} Hz")
    print(f"  m = {ident.mass_kg:.4g} kg ({ident.mass_source})")
    print(f"  k = {ident.k_n_per_m:.6g} N/m, c = {ident.c_ns_per_m:.6g} N s/m, L0 = {ident.l0_m:.6g} m, "
          f"f_push = {ident.f_push_n:.5g} N; R^2 = {ident.r2:.6f}, RMS = {ident.rms_n:.3f} N")
    print(f"  apex: theta0 = {ident.theta0_deg:.4f} deg, vx0 = {ident.vx0_mps:.4f} m/s, y0 = {ident.y0_m:.4f} m; "
          f"E_ref = {ident.flight_energy_j:.2f} J")
    print(f"  targets: stride {e.stride_m:.4f} m (SD {e.stride_sd_m:.3g}), cadence {e.cadence_hz:.4f} steps/s "
          f"(SD {e.cadence_sd_hz:.3g}), amplitude {e.amplitude_mm:.2f} mm (SD {e.amplitude_sd_mm:.3g})")
    print(f"  base gains: {p.base_gains_source}")
    try:
        from ..simulate import simulate

        s = simulate(p).summary
        print(f"  check: simulate({out.name}, 60 s): {s.status}, stride {s.stride_m:.4f} m, cadence "
              f"{s.cadence_hz:.4f} steps/s, speed {s.speed_mps:.4f} m/s")
    except Exception as ex:  # informative only; the identification itself succeeded
        print(f"  check: simulate({out.name}) raised {type(ex).__name__}: {ex}")
    print(f"wrote {out}" + (f" and {args.plot}" if args.plot else ""))


def cli_identify(argv: Sequence[str] | None = None) -> int:
    """``python -m slip_env identify ...`` (arguments after the word ``identify``). Returns the exit
    code: 0 on success, 2 with a one-line error on stderr for bad input (nothing written)."""
    import sys

    argv = list(sys.argv[1:] if argv is None else argv)
    return exit_status(lambda: run(LABEL, lambda: run_identify(from_flags(IdentifyArgs, build_parser().parse_args(argv)))))


if __name__ == "__main__":
    raise SystemExit(cli_identify())
