"""``python -m slip_env identify``: a runner's SLIP parameters and gait targets from a treadmill
trial (:mod:`slip_env.identify`), written as a participant TOML.

Input: the project's CSV (``--csv``), or a lab's forces file and markers file (``--grf FORCES
--markers MARKERS --belt-speed V``; formats in :mod:`slip_env.identify.readers`, the centre of
gravity by ``--cog`` as in :mod:`slip_env.identify.cog`).

Errors (bad input, a failed identification) are one line ``identify: error: ...`` on stderr,
exit status 2, and nothing is written.
"""

from __future__ import annotations

import argparse
from dataclasses import MISSING, dataclass
from pathlib import Path
from typing import Sequence

from ..checks import NAME_RULE, check_name
from ..files import check_outputs, write_together
from ..identify import REQUIRED_COLUMNS, IdentificationError, identify, read_trial, to_participant, toml_comment
from ..identify.pipeline import auto_reason
from ..identify.cog import COG_METHODS, PELVIS_MARKERS
from ..identify.readers import DEFAULT_AXES
from ..identify.config import APEX_SPEEDS, FIT_METHODS, fit_config
from ..identify.simfit import MAX_EVALS_DEFAULT, MAX_EVALS_RANGE, REFINE_METHODS
from ..model.participants import V_REF_MPS, save_participant
from .args import add_flags, check_settings, flag_of, from_flags, setting
from .common import Parser, check_given, check_output, check_participant_output, exit_status, run

LABEL = "python -m slip_env identify: "
"""Prefix of this command's error line (``identify: error: ...``)."""
HELP = "identify participant parameters from a treadmill trial"
DESCRIPTION = ("Identify SLIP parameters (k, c, L0, mass, initial apex state) and gait targets from a treadmill trial "
               "CSV (columns " + ", ".join(REQUIRED_COLUMNS) + ") and write a participant TOML.")


@dataclass(frozen=True)
class IdentifyArgs:
    """The command's settings (one flag each)."""

    out: str = setting(MISSING, "participant TOML to write", metavar="FILE.toml")
    csv: str | None = setting(None, "trial CSV (columns " + ", ".join(REQUIRED_COLUMNS) + "), uniformly sampled at "
                                     ">= 200 Hz; or give --grf and --markers")
    grf: str | None = setting(None, "forces file (GRF and COP): Fukuchi 2017 *forces.txt (recognised from its header), "
                                    "OpenSim .mot, C3D (needs ezc3d), or delimited text with --grf-map",
                              metavar="FORCES")
    markers: str | None = setting(None, "markers file: Fukuchi 2017 *markers.txt, OpenSim .trc, C3D, or delimited "
                                        "text with --markers-map", metavar="MARKERS")
    grf_map: str | None = setting(None, "column map of a delimited forces file, e.g. "
                                        "'time=Time:frame@300,grf_x=Fx:N,grf_y=Fy:N,cop_x=COPx:mm' (time: s, ms or "
                                        "frame@RATE; lengths m, cm, mm; forces N, kN; optional cog_x, cog_y)",
                                  metavar="MAP")
    markers_map: str | None = setting(None, "column map of a delimited markers file: 'time=COLUMN:s,unit=mm' "
                                            "(markers as NAMEX NAMEY NAMEZ)", metavar="MAP")
    axes: str | None = setting(None, f"the --grf files' forward and up axes, e.g. '+y,+z' for a z-up lab (none: "
                                     f"{DEFAULT_AXES}, Fukuchi 2017's and OpenSim's)", metavar="FWD,UP")
    cog: str | None = setting(None, "centre of gravity of a --grf trial: pelvis = centroid of --pelvis-markers; grf = "
                                    "the GRF integrated twice, drift removed per stride, anchored by the pelvis "
                                    f"markers; columns = the file's COG columns (none: {COG_METHODS[0]})",
                              choices=COG_METHODS)
    pelvis_markers: str | None = setting(None, "the pelvis markers of --cog pelvis/grf, comma-separated (none: "
                                               f"{','.join(PELVIS_MARKERS)})", metavar="NAMES")
    fit: str = setting("bounded", "leg-force fit: bounded = least squares with k, c, k L0 >= 0 (active bounds are "
                                  "reported); lstsq = unconstrained, a non-physical fit is refused; eq11 = the "
                                  "literal Eq. 11 (no push term, unfiltered model, 50 N contact)",
                       choices=tuple(FIT_METHODS))
    apex_speed: str = setting("auto", "horizontal speed at the apex (vx0, and the flight energy E_ref): cog = a line "
                                      "fitted to the COG's x over each flight's middle; impulse = the centre of "
                                      "mass's flight speed from the horizontal GRF (constant in flight, changed by "
                                      "the impulse in stance, its mean over an apex-to-apex cycle the COG's); auto = "
                                      "cog, unless its apex speed is below the COG's mean speed (no centre of mass "
                                      "does that), then impulse",
                              choices=APEX_SPEEDS)
    refine: str = setting("none", "refine the fit by simulation: none = the --fit result as it is; simulate = "
                                  "from it, k, c, L0, f_push and theta0 whose simulated step (apex to apex, "
                                  "tactics off, from the measured apex) reproduces the measured stride, cadence, "
                                  "amplitude, speed and stance GRF curve (bounded least squares; "
                                  "slip_env.identify.simfit)",
                          choices=REFINE_METHODS)
    refine_evals: int | None = setting(None, f"simulations the refinement may run, finite differences included "
                                             f"(none: {MAX_EVALS_DEFAULT}); only with --refine simulate",
                                       low=MAX_EVALS_RANGE[0], high=MAX_EVALS_RANGE[1], metavar="N")
    bootstrap: int = setting(200, "bootstrap resamplings over stances for the 95 %% intervals (0: none)", low=0,
                             high=100_000, metavar="N")
    mass: float | None = setting(None, "runner mass (kg); none: mean vertical GRF over whole cycles / g",
                                 low=0.0, high=500.0, low_inclusive=False, metavar="KG")
    v_ref: float | None = setting(None, "reference speed of the speed tactic (m/s); none: --belt-speed when given "
                                        "and > 0, else 2.22 (section 4.1)", low=0.0, high=15.0, low_inclusive=False,
                                  metavar="MPS")
    belt_speed: float | None = setting(None, "treadmill belt speed (m/s), needed with --grf; none: --v-ref; 0 for a "
                                             "trial recorded over ground", low=0.0, high=15.0, metavar="MPS")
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
    check_given("--name", args.name, "a name (" + NAME_RULE + "), or leave --name out for the --out file's stem")
    check_given("--grf-map", args.grf_map, "a column map such as 'time=Time:frame@300,grf_x=Fx:N,grf_y=Fy:N,cop_x=COPx:mm'")
    check_given("--markers-map", args.markers_map, "a column map such as 'time=Time:s,unit=mm'")
    out = Path(args.out)
    check_participant_output("--out", args.out)
    check_output("--plot", args.plot)  # ('' is refused, not taken as no plot)
    for label, p in (("--out", out), ("--plot", Path(args.plot) if args.plot else None)):
        check_output(label, p)  # (first: a name too long for the file system fails every other look at it)
        if p is not None and not p.parent.resolve().is_dir():
            raise IdentificationError(f"{label}: directory {str(p.parent)!r} does not exist")
    check_outputs([("--out", out), ("--plot", args.plot or None)],
                  inputs=[("--csv", args.csv), ("--grf", args.grf), ("--markers", args.markers)])
    if args.plot:
        from ..analysis.plots import plot_format

        plot_fmt = plot_format("--plot", args.plot)
    name = check_name("--name" if args.name is not None else "--name (default: the --out file's stem)",
                      args.name if args.name is not None else out.stem)
    if args.refine_evals is not None and args.refine != "simulate":
        raise IdentificationError("--refine-evals goes with --refine simulate")
    data, source, cog_info, cut = read_input(args)
    v_ref = args.v_ref if args.v_ref is not None else (args.belt_speed if args.belt_speed else V_REF_MPS)
    config = fit_config(args.fit, bootstrap=args.bootstrap, apex_speed=args.apex_speed)
    try:
        ident = identify(data, mass_kg=args.mass, v_ref_mps=v_ref, belt_speed_mps=args.belt_speed, config=config)
    except IdentificationError as e:
        raise IdentificationError(f"{e}{cut}") from None
    refined, fitted = None, ident  # (the figure shows the least-squares fit's diagnostics)
    if args.refine == "simulate":
        from ..identify.simfit import apply, refine_by_simulation

        refined = refine_by_simulation(ident, to_participant(ident, name=name, height_m=args.height),
                                       args.refine_evals or MAX_EVALS_DEFAULT)
        ident = apply(ident, refined)
    p = to_participant(ident, name=name, height_m=args.height)
    comment = toml_comment(ident, source) + ("\n" + cog_line(cog_info) if cog_info is not None else "")
    if refined is not None:
        comment += "\n" + "\n".join(refine_lines(refined))
    outputs: list = [(out, lambda tmp: save_participant(p, tmp, comment))]
    if args.plot:
        from ..identify.plot import figure_identification

        fig = figure_identification(fitted)
        outputs.append((args.plot, lambda tmp: fig.savefig(tmp, dpi=110, format=plot_fmt)))
    write_together(outputs)
    _report(ident, p, args, out, source, cog_info, refined)
    return 0


def refine_lines(refined) -> list[str]:
    """The refinement's lines (report and TOML header)."""
    return refined.lines() + ["  (R^2, RMS and the bootstrap intervals above are the least-squares fit's; k, c, L0, "
                              "f_push and theta0 are the refined ones)" if refined.accepted else
                              "  (every value above is the least-squares fit's)"]


def read_input(args: IdentifyArgs):
    """(trial columns, source text, COG info or None, what a failed identification adds: where the
    markers cut the trial short, else "") from --csv or --grf/--markers."""
    from ..identify.cog import assemble_trial
    from ..identify.readers import parse_axes, read_forces, read_markers

    if (args.csv is None) == (args.grf is None):
        raise IdentificationError("give either --csv TRIAL.csv or --grf FORCES (with --markers MARKERS)")
    if args.csv is not None:
        for flag in ("markers", "grf_map", "markers_map", "axes", "cog", "pelvis_markers"):
            if getattr(args, flag) is not None:  # (a trial CSV has its own axes and COG columns)
                raise IdentificationError(f"--{flag.replace('_', '-')} goes with --grf, not --csv")
        return read_trial(args.csv), str(args.csv), None, ""
    if args.belt_speed is None:
        raise IdentificationError("--grf needs --belt-speed (the treadmill belt speed, m/s; 0 over ground)")
    axes = DEFAULT_AXES if args.axes is None else args.axes
    cog = COG_METHODS[0] if args.cog is None else args.cog
    pelvis_markers = ",".join(PELVIS_MARKERS) if args.pelvis_markers is None else args.pelvis_markers
    names = [n.strip() for n in pelvis_markers.split(",") if n.strip()]
    if not 1 <= len(names) <= 16:
        raise IdentificationError(f"--pelvis-markers must name 1-16 markers, got {pelvis_markers!r}")
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise IdentificationError(f"--pelvis-markers names {twice[0]!r} more than once; name each marker once")
    parse_axes(axes)  # (before the files are read)
    forces = read_forces(args.grf, args.grf_map, axes)
    markers = read_markers(args.markers, args.markers_map, axes) if args.markers is not None else None
    data, info = assemble_trial(forces, markers, cog, names, args.mass)
    source = f"{args.grf} ({forces.meta.get('layout', '')})"
    cut = ""
    if markers is not None:
        source += f" + {args.markers} ({markers.meta.get('layout', '')}, {markers.rate_hz:.6g} Hz on the forces clock)"
        both_s = float(min(markers.time[-1], forces.time[-1]) - max(markers.time[0], forces.time[0]))
        if both_s < forces.duration_s - 1.5 / forces.rate_hz:  # (the trial is what both files cover)
            cut = (f" (the trial is the {max(both_s, 0.0):.3f} s that --markers {str(args.markers)!r} covers "
                   f"({markers.n} rows) of the {forces.duration_s:.3f} s of --grf)")
    return data, source, info, cut


def cog_line(info) -> str:
    """The TOML header line on the COG method."""
    return (f"COG: {info.method}" + (f" of {', '.join(info.markers)}" if info.method == "pelvis" else "")
            + (f" (anchored by {', '.join(info.markers)}; {info.mass_kg:.4g} kg)" if info.method == "grf" else "")
            + f"; mean height {info.height_m:.4f} m, peak-to-peak per cycle {info.excursion_m * 1e3:.1f} mm"
            + (f"; {info.note.rstrip('; ')}" if info.note else ""))


def _report(ident, p, args: IdentifyArgs, out: Path, source: str, cog_info, refined=None) -> None:
    from ..identify.pipeline import fit_diagnostics_lines

    e = ident.experiment
    print(f"identified {p.name} from {source}: {ident.n_steps} complete steps at {ident.rate_hz:.6g} Hz")
    if cog_info is not None:
        print(f"  {cog_line(cog_info)}")
    print(f"  m = {ident.mass_kg:.4g} kg ({ident.mass_source})")
    print(f"  k = {ident.k_n_per_m:.6g} N/m, c = {ident.c_ns_per_m:.6g} N s/m, L0 = {ident.l0_m:.6g} m, "
          f"f_push = {ident.f_push_n:.5g} N; R^2 = {ident.r2:.6f}, RMS = {ident.rms_n:.3f} N")
    for line in fit_diagnostics_lines(ident)[:2]:
        print(f"  {line}")
    for line in refine_lines(refined) if refined is not None else ():
        print(f"  {line}")
    print(f"  apex: theta0 = {ident.theta0_deg:.4f} deg, vx0 = {ident.vx0_mps:.4f} m/s, y0 = {ident.y0_m:.4f} m; "
          f"E_ref = {ident.flight_energy_j:.2f} J"
          + ("" if ident.apex_speed == "cog" else f" (apex speed: {ident.apex_speed}{auto_reason(ident)})"))
    if ident.apex_speed == "cog" and ident.cog_apex_below_mean_speed:
        print(f"  note: the COG's apex speed {ident.vx0_mps:.4f} m/s is below its mean speed {ident.speed_mps:.4f} m/s, "
              "which a centre of mass is not (stance brakes, then propels): this COG is not the centre of mass in "
              "flight; --apex-speed impulse takes the apex speed from the horizontal force")
    print(f"  targets: stride {e.stride_m:.4f} m (SD {e.stride_sd_m:.3g}), cadence {e.cadence_hz:.4f} steps/s "
          f"(SD {e.cadence_sd_hz:.3g}), amplitude {e.amplitude_mm:.2f} mm (SD {e.amplitude_sd_mm:.3g})")
    print(f"  base gains: {p.base_gains_source}")
    try:
        from ..simulate import simulate

        s = simulate(p).summary
        print(f"  check: simulate({out.name}, 60 s): {s.status}, stride {s.stride_m:.4f} m, cadence "
              f"{s.cadence_hz:.4f} steps/s, speed {s.speed_mps:.4f} m/s")
        if s.status != "ok" or not s.settled:
            print(f"  the base gains ({p.base_gains_source}) do not hold this runner at {p.v_ref_mps:g} m/s; search "
                  f"gains at its speed: python -m agents.base_gains --participant {out} --out "
                  f"{out.with_name(out.stem + '_gains.toml')}")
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
