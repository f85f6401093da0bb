"""``sliprun``: one command line for everything SlipRun does.

    sliprun <command> [flags]        (sliprun <command> --help lists a command's flags)

Each command is the same program, with the same flags, as its ``python -m`` form, which keeps
working:

========== ================================== =========================================
command    the same as                        what it does
========== ================================== =========================================
simulate   ``python -m slip_env simulate``    one run: summary, JSON, per-step CSV, plot
reproduce  ``python -m slip_env reproduce``   Table 5 and Fig. 3a/3b for P1-P4
identify   ``python -m slip_env identify``    a runner's parameters from a treadmill trial
calibrate  ``python -m slip_env calibrate``   the calibration study of the open choices
grid       ``python -m agents.grid``          the paper's grid search over weights and E_ref
base-gains ``python -m agents.base_gains``    the paper's search for the base gains
train      ``python train.py``                PPO against grid search and CMA-ES
tune       ``python -m agents.tune``          tune one runner with the generalist, one run
========== ================================== =========================================

Usage errors are one line on stderr and exit status 2, as in each command.
"""

from __future__ import annotations

import importlib
import sys
from typing import Callable, Sequence

PROG = "sliprun"

COMMANDS: dict[str, tuple[str, str, str]] = {
    "simulate": ("slip_env.cli", "python -m slip_env", "one run: summary, JSON, per-step CSV, Fig. 3 plot"),
    "reproduce": ("slip_env.cli", "python -m slip_env", "Table 5 and Fig. 3a/3b for P1-P4"),
    "identify": ("slip_env.cli", "python -m slip_env", "a runner's SLIP parameters and targets from a treadmill trial"),
    "calibrate": ("slip_env.cli", "python -m slip_env", "calibration study of the modelling choices the paper leaves open"),
    "grid": ("agents.grid.cli", "python -m agents.grid", "the paper's grid search over tactic weights and E_ref"),
    "base-gains": ("agents.base_gains", "python -m agents.base_gains", "the paper's search for the base gains (Table 3)"),
    "train": ("agents.train", "train.py", "PPO on one runner, compared with grid search and CMA-ES"),
    "tune": ("agents.tune", "python -m agents.tune", "tune one runner with the generalist policy in one run"),
}
"""command -> (module whose ``main(argv)`` runs it, the program name it reports itself by, help)."""


def usage() -> str:
    """``sliprun --help``: every command with its one-line help."""
    width = max(map(len, COMMANDS))
    lines = [f"usage: {PROG} <command> [flags]   ({PROG} <command> --help: the command's flags)", "",
             "SlipRun: the SLIP + motion-tactics running model of Kitagawa et al. (Appl. Sci. 2025, 15(6), 3221),",
             "its Gymnasium envs and its tuners.", "", "commands:"]
    lines += [f"  {name:<{width}}  {help_}" for name, (_, _, help_) in COMMANDS.items()]
    lines += ["", "options:", "  -h, --help  show this help and exit", "  --version   print the version and exit"]
    return "\n".join(lines)


def command_main(name: str) -> Callable[[list[str]], int]:
    """The function that runs command ``name`` on its arguments, reporting itself as ``sliprun name``."""
    from slip_env.cli.common import prog_alias

    module_name, old_prog, _ = COMMANDS[name]
    module = importlib.import_module(module_name)

    def go(rest: list[str]) -> int:
        if module_name == "slip_env.cli":
            with prog_alias(old_prog, PROG):
                return module.main([name, *rest])
        with prog_alias(old_prog, f"{PROG} {name}"):
            return module.main(rest)

    return go


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``sliprun`` console script; returns the exit status."""
    from slip_env.cli.common import exit_status

    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv:
        print(f"{PROG}: error: a command is required (usage: {PROG} <command> [flags]; commands: "
              f"{', '.join(COMMANDS)}; {PROG} --help)", file=sys.stderr)
        return 2
    if argv[0] in ("-h", "--help"):
        print(usage())
        return 0
    if argv[0] == "--version":
        import slip_env

        if argv[1:]:
            print(f"{PROG}: error: --version takes no arguments, got {' '.join(argv[1:])!r}", file=sys.stderr)
            return 2

        print(f"{PROG} {slip_env.__version__}")
        return 0
    if argv[0] not in COMMANDS:
        print(f"{PROG}: error: unknown command {argv[0]!r}: choose from {', '.join(COMMANDS)} ({PROG} --help)",
              file=sys.stderr)
        return 2
    return exit_status(lambda: command_main(argv[0])(argv[1:]))


def entry() -> None:
    """The console script: :func:`main`, Ctrl-C reported in one line (exit status 130; ``train``
    says how to resume)."""
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        if sys.argv[1:2] == ["train"]:
            from .train import INTERRUPTED

            print(INTERRUPTED.replace("--resume", f"{PROG} train --resume"), file=sys.stderr)
        else:
            print(f"{PROG}: interrupted", file=sys.stderr)
        sys.exit(130)


if __name__ == "__main__":
    entry()
