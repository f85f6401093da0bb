"""Command line of SlipRun: ``python -m slip_env <command> ...`` (also ``sliprun <command>``).

Commands:

* ``simulate``  one run; prints a short summary, optionally writes JSON, per-step CSV and
  Fig. 3's four panels.
* ``reproduce`` Table 5 for P1-P4 under base gains (weights 1, Table 4 E_ref) and under
  Table 4's weights, ours beside the paper's simulation and the experiment; Fig. 3a/3b.
* ``identify``  parameter identification (:mod:`slip_env.identify`).
* ``calibrate`` the calibration study of the open modelling choices (:mod:`slip_env.calibrate`).

Every :class:`~slip_env.model.options.ModelOptions` field has a flag, generated from the dataclass
(``--theta-sign``, ``--speed-measure``, ``--ev-init``, ``--takeoff``, ``--amplitude``,
``--angle-units``, ``--floor-frac``, ``--max-stance``, ``--dt``, ``--rtol``, ``--window``,
``--settle-tol``; a trailing ``_s`` unit is dropped from the flag, the full name, e.g.
``--dt-s``, is accepted too).

Errors (bad input, unknown participant, malformed ``--set``, unwritable file) are one line on
stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path
from typing import Any, NoReturn, Sequence

from .model import options as _options_mod
from .model.options import DEFAULT_OPTIONS, ModelOptions
from .checks import check_range
from .model.participants import PARTICIPANTS, Participant, check_weights, get_participant, parse_set

EXIT_USAGE = 2
SUMMARY_ROWS = (  # (Summary attribute, its SD attribute, label, GaitStats attribute or None, format)
    ("stride_m", "stride_sd_m", "stride (m)", "stride_m", "{:.4f}"),
    ("cadence_hz", "cadence_sd_hz", "cadence (steps/s)", "cadence_hz", "{:.4f}"),
    ("speed_mps", "speed_sd_mps", "speed (m/s)", None, "{:.4f}"),
    ("amplitude_mm", "amplitude_sd_mm", "amplitude (mm)", "amplitude_mm", "{:.2f}"),
    ("settling_time_s", None, "settling time (s)", None, "{:.2f}"),
)


class CLIError(Exception):
    """A usage error: reported as one line on stderr, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors raise :class:`CLIError` (one line) instead of printing usage."""

    def error(self, message: str) -> NoReturn:
        raise CLIError(f"{self.prog}: {message}")


# --------------------------------------------------------------------------- option flags
def option_flag(field_name: str) -> str:
    """CLI flag of a ModelOptions field: ``dt_s`` -> ``--dt``, ``theta_sign`` -> ``--theta-sign``."""
    base = field_name[:-2] if field_name.endswith("_s") else field_name
    return "--" + base.replace("_", "-")


def option_choices(field_name: str) -> tuple[str, ...] | None:
    """Allowed values of a string option, from the tuple ``options.<NAME>S`` (or ``<NAME>``)."""
    for attr in (field_name.upper() + "S", field_name.upper()):
        v = getattr(_options_mod, attr, None)
        if isinstance(v, tuple) and all(isinstance(x, str) for x in v):
            return v
    return None


def add_option_flags(ap: argparse.ArgumentParser) -> None:
    """One flag per :class:`ModelOptions` field (dest ``opt_<field>``); default: unchanged."""
    g = ap.add_argument_group("model options (docs/MODEL.md, 'Open choices'; default in brackets)")
    for f in dataclasses.fields(ModelOptions):
        flags = [option_flag(f.name)]
        full = "--" + f.name.replace("_", "-")
        if full not in flags:
            flags.append(full)
        default = getattr(DEFAULT_OPTIONS, f.name)
        choices = option_choices(f.name) if isinstance(default, str) else None
        what = f"one of {', '.join(choices)}" if choices else ("text" if isinstance(default, str) else "number")
        g.add_argument(*flags, dest=f"opt_{f.name}", default=None, metavar=f.name.upper(),
                       help=f"{f.name}: {what} [{default}]")


def options_from_args(args: argparse.Namespace) -> ModelOptions:
    """Build ModelOptions from the generated flags (ValueError names the option and its range)."""
    kw: dict[str, Any] = {}
    for f in dataclasses.fields(ModelOptions):
        raw = getattr(args, f"opt_{f.name}", None)
        if raw is None:
            continue
        default = getattr(DEFAULT_OPTIONS, f.name)
        if isinstance(default, str):
            kw[f.name] = raw
        else:
            try:
                kw[f.name] = type(default)(raw)
            except ValueError:
                kw[f.name] = raw  # ModelOptions' validation names the field and its allowed range
    opts = DEFAULT_OPTIONS.replace(**kw)
    for name, value in kw.items():  # a field without validation must not keep a string
        if type(getattr(opts, name)) is not type(getattr(DEFAULT_OPTIONS, name)):
            raise ValueError(f"{option_flag(name)} must be a number, got {value!r}")
    return opts


def _changed_options(opts: ModelOptions) -> dict[str, Any]:
    return {f.name: getattr(opts, f.name) for f in dataclasses.fields(ModelOptions)
            if getattr(opts, f.name) != getattr(DEFAULT_OPTIONS, f.name)}


# --------------------------------------------------------------------------- parsing helpers
def parse_weights(text: str) -> tuple[float, float, float]:
    """``"0.6,1.2,0.6"`` -> (w_k, w_theta, w_f), each in [0, 2]."""
    parts = [s.strip() for s in str(text).split(",")]
    if len(parts) != 3 or not all(parts):
        raise ValueError(f"--weights must be three comma-separated numbers w_k,w_theta,w_f in [0, 2], got {text!r}")
    return check_weights(parts, "weights")


def resolve_participant(name: str, sets: Sequence[str] | None) -> Participant:
    """``--participant`` (P1-P4 or a .toml path) with ``--set name=value`` overrides applied."""
    return get_participant(name, **parse_set(list(sets or [])))


def _write_json(path: str, data: Any) -> None:
    text = json.dumps(data, indent=2, allow_nan=False)
    _write_text(path, text + "\n")


def _write_text(path: str, text: str) -> None:
    try:
        Path(path).write_text(text)
    except OSError as e:
        raise ValueError(f"cannot write {path!r}: {e.strerror or e}") from None


def _fmt(fmt: str, v: float | None) -> str:
    return "-" if v is None else fmt.format(v)


# --------------------------------------------------------------------------- simulate
def _simulate_parser(sub: Any) -> None:
    ap = sub.add_parser("simulate", help="one run: summary, JSON, per-step CSV, Fig. 3 plot",
                        description="Simulate one run from the participant's initial apex (Table 2).")
    ap.add_argument("--participant", default="P1", help="P1-P4 or a participant .toml file [P1]")
    ap.add_argument("--weights", help="w_k,w_theta,w_f in [0, 2] [the participant's Table 4 weights]")
    ap.add_argument("--e-ref", dest="e_ref", help="reference energy E_ref in J, (0, 100000] [Table 4 E_ref]")
    ap.add_argument("--duration", default="60", help="simulated time in s, (0, 3600] [60]")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="NAME=VALUE",
                    help="override a participant parameter (m, k, c, L0, theta0, vx0, y0, K_k, K_theta, K_f, "
                         "v_ref, ...); repeatable")
    ap.add_argument("--integrator", default="fast", choices=("fast", "reference"), help="[fast]")
    ap.add_argument("--json", help="write status, per-step records and summary as JSON")
    ap.add_argument("--csv", help="write the per-step records as CSV")
    ap.add_argument("--plot", help="write Fig. 3's four panels as PNG")
    add_option_flags(ap)


def cmd_simulate(args: argparse.Namespace) -> int:
    from .metrics import table5_comparison
    from .simulate import DURATION_RANGE, E_REF_RANGE, simulate

    p = resolve_participant(args.participant, args.sets)
    weights = parse_weights(args.weights) if args.weights is not None else None
    e_ref = check_range("e_ref_j", args.e_ref, *E_REF_RANGE, False, True) if args.e_ref is not None else None
    duration = check_range("duration_s", args.duration, *DURATION_RANGE, False, True)
    opts = options_from_args(args)
    run = simulate(p, weights=weights, e_ref_j=e_ref, duration_s=duration, options=opts, integrator=args.integrator)
    s = run.summary
    comparison = None
    if p.experiment is not None and s.n_window >= 2:
        comparison = table5_comparison(run)

    print(f"{p.name}: weights {tuple(run.weights)}, E_ref {run.e_ref_j:g} J, {duration:g} s, "
          f"{run.integrator} integrator, options {_changed_options(opts) or 'default'}")
    print(f"status {s.status}: {s.n_steps} steps to t = {s.t_end_s:.2f} s, steady window {s.n_window} steps "
          f"(last {opts.window_s:g} s), {'settled' if s.settled else 'NOT settled'}, wall {run.wall_s:.4f} s")
    print(f"{'':20s}{'ours':>10s}{'sd':>10s}{'paper sim':>11s}{'experiment':>12s}")
    for attr, sd_attr, label, gs, fmt in SUMMARY_ROWS:
        sd = getattr(s, sd_attr) if sd_attr else None
        ps = getattr(p.paper_sim, gs) if (gs and p.paper_sim is not None) else None
        ex = getattr(p.experiment, gs) if (gs and p.experiment is not None) else None
        if attr == "speed_mps":
            ex = p.v_ref_mps  # the treadmill speed
        print(f"{label:20s}{_fmt(fmt, getattr(s, attr)):>10s}{_fmt('{:.3g}', sd):>10s}{_fmt(fmt, ps):>11s}"
              f"{_fmt(fmt, ex):>12s}")
    if comparison is not None:
        n_exp = int(comparison["exp_n"].iloc[0])
        parts = [f"{m} {r['diff']:+.3g} [{r['ci_lo']:+.3g}, {r['ci_hi']:+.3g}]" for m, r in comparison.iterrows()]
        print(f"ours - experiment, 95 % Welch CI (n_exp = {n_exp}): " + "; ".join(parts))

    if args.json:
        data = run.to_json_dict()
        if comparison is not None:
            data["table5_comparison"] = comparison.reset_index().to_dict(orient="records")
        _write_json(args.json, data)
    if args.csv:
        from .metrics import steps_frame

        _write_text(args.csv, steps_frame(run).to_csv(index=False))
    if args.plot:
        from .plots import plot_run

        plot_run(run, args.plot)
    return 0


# --------------------------------------------------------------------------- reproduce
def _reproduce_parser(sub: Any) -> None:
    ap = sub.add_parser("reproduce", help="Table 5 and Fig. 3a/3b for P1-P4",
                        description="Table 5 for P1-P4 under base gains (weights 1, Table 4 E_ref) and "
                                    "Table 4 weights, beside the paper's simulation and the experiment.")
    ap.add_argument("--json", help="write {participant: {base, table4, paper_sim, experiment, ...}} as JSON")
    ap.add_argument("--plots", help="directory for fig3a_<P>.png (base gains, first 20 s) and fig3b_<P>.png")
    ap.add_argument("--duration", default="60", help="simulated time in s, (0, 3600] [60]")
    ap.add_argument("--integrator", default="fast", choices=("fast", "reference"), help="[fast]")
    add_option_flags(ap)


def reproduce_runs(duration_s: float = 60.0, options: ModelOptions = DEFAULT_OPTIONS,
                   integrator: str = "fast") -> dict[str, dict[str, Any]]:
    """The eight runs of ``reproduce``: {participant: {"base": RunResult, "table4": RunResult}}."""
    from .simulate import simulate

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
    from .metrics import table5_comparison

    head = (f"{'P':3s}{'metric':19s}{'base':>10s}{'table4':>10s}{'paper sim':>11s}{'table4/sim':>11s}"
            f"{'experiment':>12s}   {'table4 - exp, 95 % Welch CI':32s}{'paper CI':s}")
    lines = [head, "-" * len(head)]
    for name, pair in runs.items():
        p = pair["table4"].participant
        b, t = pair["base"].summary, pair["table4"].summary
        comp = table5_comparison(pair["table4"]) if t.n_window >= 2 else None
        for i, (attr, _sd, label, gs, fmt) in enumerate(SUMMARY_ROWS):
            ps = getattr(p.paper_sim, gs) if gs else None
            ex = getattr(p.experiment, gs) if gs else (p.v_ref_mps if attr == "speed_mps" else None)
            rel = f"{100 * (getattr(t, attr) / ps - 1):+.2f} %" if ps else ""
            ci = paper_ci = ""
            if comp is not None and gs in comp.index:
                r = comp.loc[gs]
                ci = f"{r['diff']:+.3g} [{r['ci_lo']:+.3g}, {r['ci_hi']:+.3g}]"
                paper_ci = f"[{r['paper_ci_lo']:+.3g}, {r['paper_ci_hi']:+.3g}]"
            lines.append(f"{name if i == 0 else '':3s}{label:19s}{_fmt(fmt, getattr(b, attr)):>10s}"
                         f"{_fmt(fmt, getattr(t, attr)):>10s}{_fmt(fmt, ps):>11s}{rel:>11s}{_fmt(fmt, ex):>12s}"
                         f"   {ci:32s}{paper_ci}")
        lines.append(f"{'':3s}{'status':19s}{b.status:>10s}{t.status:>10s}")
    return "\n".join(lines)


def reproduce_json(runs: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """``{participant: {"base": summary, "table4": summary, "paper_sim": ..., "experiment": ...,
    "table5_comparison": [...]}}``."""
    from .metrics import table5_comparison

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


def cmd_reproduce(args: argparse.Namespace) -> int:
    from .simulate import DURATION_RANGE

    duration = check_range("duration_s", args.duration, *DURATION_RANGE, False, True)
    opts = options_from_args(args)
    if args.plots:
        try:
            Path(args.plots).mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise ValueError(f"cannot create plot directory {args.plots!r}: {e.strerror or e}") from None
    runs = reproduce_runs(duration, opts, args.integrator)
    print(f"Table 5 reproduction: {duration:g} s runs, {args.integrator} integrator, options "
          f"{_changed_options(opts) or 'default'}; steady window = last {opts.window_s:g} s")
    print(format_reproduce_table(runs))
    from .metrics import experimental_n

    print("Welch CI: simulation steps of the steady window vs Table 5's experimental mean/SD with assumed n_exp = "
          "2 min x cadence (" + ", ".join(f"{n}: {experimental_n(pair['table4'].participant)}"
                                          for n, pair in runs.items()) + ")")
    if args.json:
        _write_json(args.json, reproduce_json(runs))
    if args.plots:
        from .plots import plot_run

        for name, pair in runs.items():
            plot_run(pair["base"], Path(args.plots) / f"fig3a_{name}.png", t_max_s=20.0,
                     title=f"Fig. 3a ({name}): base gains, first 20 s")
            plot_run(pair["table4"], Path(args.plots) / f"fig3b_{name}.png",
                     title=f"Fig. 3b ({name}): Table 4 weights {pair['table4'].weights}")
    return 0


# --------------------------------------------------------------------------- main
_DISPATCH = {"identify": ("identify", "cli_identify"), "calibrate": ("calibrate", "cli_calibrate")}


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="python -m slip_env",
                 description="SlipRun: the SLIP + motion-tactics running model of Kitagawa et al. "
                             "(Appl. Sci. 2025, 15(6), 3221).")
    sub = ap.add_subparsers(dest="command", metavar="{simulate,reproduce,identify,calibrate}")
    _simulate_parser(sub)
    _reproduce_parser(sub)
    sub.add_parser("identify", help="identify participant parameters (see 'identify --help')", add_help=False)
    sub.add_parser("calibrate", help="calibration study of the open choices (see 'calibrate --help')",
                   add_help=False)
    return ap


def _dispatch(command: str, rest: list[str]) -> int:
    module, func = _DISPATCH[command]
    import importlib

    try:
        mod = importlib.import_module(f".{module}", __package__)
    except ModuleNotFoundError as e:
        if e.name == f"{__package__}.{module}":
            raise ValueError(f"'{command}' is not available: module slip_env.{module} is missing") from None
        raise
    entry = getattr(mod, func, None)
    if entry is None:
        raise ValueError(f"'{command}' is not available: slip_env.{module} has no {func}()")
    return int(entry(rest) or 0)


def _one_line(msg: object) -> str:
    return " ".join(str(msg).split())


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (0 ok, 2 bad input)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        if argv and argv[0] in _DISPATCH:
            return _dispatch(argv[0], argv[1:])
        ap = build_parser()
        args = ap.parse_args(argv)
        if args.command is None:
            raise CLIError("a command is required: simulate, reproduce, identify or calibrate "
                           "(python -m slip_env --help)")
        if args.command == "simulate":
            return cmd_simulate(args)
        return cmd_reproduce(args)
    except SystemExit as e:  # --help, or a dispatched command's own argparse
        return e.code if isinstance(e.code, int) else (0 if e.code is None else EXIT_USAGE)
    except (CLIError, ValueError) as e:
        print(f"error: {_one_line(e)}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as e:  # e.g. --participant naming a directory or an unreadable file
        name = f" {e.filename!r}" if getattr(e, "filename", None) else ""
        print(f"error: cannot read{name}: {_one_line(e.strerror or e)}", file=sys.stderr)
        return EXIT_USAGE
