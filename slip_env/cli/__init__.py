"""Command line of SlipRun: ``python -m slip_env <command> ...`` (also ``sliprun <command>``).

Commands (one module each):

* ``simulate``  (:mod:`.simulate`) one run; prints a short summary, optionally writes JSON,
  per-step CSV and Fig. 3's four panels.
* ``reproduce`` (:mod:`.reproduce`) Table 5 for P1-P4 under base gains (weights 1, Table 4 E_ref)
  and under Table 4's weights, ours beside the paper's simulation and the experiment; Fig. 3a/3b.
* ``identify``  (:mod:`.identify`) parameter identification (:mod:`slip_env.identify`).
* ``calibrate`` (:mod:`.calibrate`) the calibration study of the open modelling choices.

Every :class:`~slip_env.model.options.ModelOptions` field has a flag, generated from the dataclass
(``--theta-sign``, ``--speed-measure``, ``--ev-init``, ``--takeoff``, ``--amplitude``,
``--angle-units``, ``--floor-frac``, ``--max-stance``, ``--dt``, ``--rtol``, ``--window``,
``--settle-tol``; a trailing ``_s`` unit is dropped from the flag, the full name, e.g.
``--dt-s``, is accepted too).

Errors (bad input, unknown participant, malformed ``--set``, unwritable file) are one line on
stderr and exit status 2 (:mod:`.common`), before any work is done.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from types import ModuleType
from typing import Sequence

from .common import EXIT_USAGE, CLIError, Parser, add_option_flags, exit_status, option_flag, options_from_args, run

COMMANDS = {"simulate": "run", "reproduce": "run", "identify": "run_args", "calibrate": "run_calibrate"}
"""command -> the function of its module ``slip_env.cli.<command>`` that runs it on the parsed
arguments (its error line starts with the command, ``python -m slip_env <command>: error:``, or with
the module's ``LABEL``). The modules are imported when a command runs, not with this package, so
that ``python -m slip_env.cli.<command>`` runs its module once (no runpy warning on stderr)."""


def command_module(name: str) -> ModuleType:
    """The module of a command (``slip_env.cli.<name>``)."""
    return importlib.import_module(f"{__name__}.{name}")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser of every command, or of the command ``only`` alone (the others' modules are not
    imported: ``identify`` needs neither the plots of ``reproduce`` nor the calibration study)."""
    ap = Parser(prog="python -m slip_env",
                description="SlipRun: the SLIP + motion-tactics running model of Kitagawa et al. "
                            "(Appl. Sci. 2025, 15(6), 3221).")
    sub = ap.add_subparsers(dest="command", metavar="{" + ",".join(COMMANDS) + "}")
    for name in COMMANDS if only is None else (only,):
        module = command_module(name)
        module.add_arguments(sub.add_parser(name, help=module.HELP, description=module.DESCRIPTION))
    return ap


def _main(argv: list[str]) -> int:
    command = argv[0] if argv and argv[0] in COMMANDS else None
    label = getattr(command_module(command), "LABEL", f"python -m slip_env {command}: ") if command else \
        "python -m slip_env: "

    def go() -> int:
        args = build_parser(command).parse_args(argv)
        if args.command is None:
            raise CLIError("a command is required: " + ", ".join(COMMANDS) + " (python -m slip_env --help)")
        return getattr(command_module(args.command), COMMANDS[args.command])(args)

    return run(label, go)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (0 ok, 2 bad input)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    return exit_status(lambda: _main(argv))


__all__ = ["main", "build_parser", "COMMANDS", "option_flag", "options_from_args", "add_option_flags", "CLIError",
           "EXIT_USAGE"]
