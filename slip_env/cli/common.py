"""What every command line of SlipRun shares: the parser, the one error path, the model-option
flags, participant and weight arguments, and output files.

Error path: bad input is reported as one line on stderr, ``<label>error: <message>``, with exit
status 2, before any work is done. :class:`Parser` turns argparse's own errors into
:class:`CLIError`; :func:`fail` prints the line and exits; :func:`run` is the guard around a
command (``ValueError`` and unreadable files become :func:`fail`). Entry points that return an
exit status (``python -m slip_env``) catch the ``SystemExit``.
"""

from __future__ import annotations

import argparse
import contextlib
import contextvars
import dataclasses
import os
import re
import sys
from pathlib import Path
from typing import Any, Callable, NoReturn, Sequence

from ..checks import one_line
from ..files import atomic_write, name_too_long, writable_error
from ..files import json_text as _json_text
from ..model import options as _options_mod
from ..model.options import DEFAULT_OPTIONS, ModelOptions
from ..checks import check_range_text
from ..model.participants import (APEX_FIELDS, WEIGHT_LABELS, Participant, apex_error, check_weights, get_participant,
                                  is_participant_path, parse_set, resolve_field)

EXIT_USAGE = 2


class CLIError(ValueError):
    """A usage error: reported as one line on stderr, exit status 2."""


NEGATIVE_VALUE = re.compile(r"^-\.?\d")
"""An argument that starts like a negative number (``-0.1,1,1``, ``-5``, ``-.5``) is a value, not an
option (argparse's own rule accepts only plain numbers such as ``-5``; no flag of SlipRun starts
with a digit)."""


_PROG_ALIAS: contextvars.ContextVar[tuple[str, str] | None] = contextvars.ContextVar("sliprun_prog_alias",
                                                                                      default=None)


@contextlib.contextmanager
def prog_alias(old: str, new: str):
    """Within the block, parsers and error lines whose program name starts with ``old`` (for
    example ``python -m agents.tune``) say ``new`` instead (``sliprun tune``): one command run
    through the ``sliprun`` console script reports itself as the user typed it."""
    token = _PROG_ALIAS.set((old, new))
    try:
        yield
    finally:
        _PROG_ALIAS.reset(token)


def as_typed(name: str) -> str:
    """``name`` (a program name or an error label) under the current :func:`prog_alias`."""
    alias = _PROG_ALIAS.get()
    if alias is not None and name.startswith(alias[0]):
        return alias[1] + name[len(alias[0]):]
    return name


class Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors raise :class:`CLIError` (one line) instead of printing usage,
    that takes values starting like a negative number (:data:`NEGATIVE_VALUE`) as values, and that
    accepts only whole flag names (``allow_abbrev=False``: ``--weight`` is not ``--weights``)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("allow_abbrev", False)
        if kwargs.get("prog") is not None:
            kwargs["prog"] = as_typed(kwargs["prog"])
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_VALUE

    def error(self, message: str) -> NoReturn:
        raise CLIError(message)


ERROR_MAX_CHARS = 2000
"""Longest error line a command prints: a message that quotes a huge input (a 2 MB cell of a
trial file, a 100,000-character name) is cut there, with "..."."""


def fail(label: str, message: object) -> NoReturn:
    """Print ``<label>error: <message>`` as one line (at most :data:`ERROR_MAX_CHARS` characters of
    message) on stderr and exit with status 2."""
    text = one_line(message)
    if len(text) > ERROR_MAX_CHARS:
        text = text[: ERROR_MAX_CHARS - 3] + "..."
    print(f"{as_typed(label)}error: {text}", file=sys.stderr)
    raise SystemExit(EXIT_USAGE)


def run(label: str, command: Callable[[], int]) -> int:
    """Run ``command``; bad input (``CLIError``, ``ValueError``) or an unreadable file becomes
    :func:`fail` with ``label``."""
    try:
        status = command()
        sys.stdout.flush()  # (a closed pipe shows here, not at exit)
        return status
    except BrokenPipeError:
        stop_on_closed_pipe()
    except ValueError as e:  # CLIError, range errors, IdentificationError, ...
        fail(label, e)
    except OSError as e:  # e.g. --participant naming a directory or an unreadable file
        name = f" {e.filename!r}" if getattr(e, "filename", None) else ""
        fail(label, f"cannot read{name}: {e.strerror or e}")


EXIT_CLOSED_PIPE = 128 + 13
"""Exit status when the reader of stdout has gone (``... | head``): 128 + SIGPIPE, as a Unix tool
killed by the signal reports it; nothing is printed."""


def stop_on_closed_pipe() -> NoReturn:
    """The reader of stdout went away: stop quietly (:data:`EXIT_CLOSED_PIPE`). Stdout is pointed
    at the null device so that the interpreter's final flush does not complain."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # (stdout replaced by an object without a file descriptor)
        pass
    raise SystemExit(EXIT_CLOSED_PIPE)


def exit_status(command: Callable[[], int]) -> int:
    """``command()``'s exit status, also when it exits (``SystemExit``: --help, a usage error)."""
    try:
        return int(command() or 0)
    except SystemExit as e:
        return e.code if isinstance(e.code, int) else (0 if e.code is None else EXIT_USAGE)


# --------------------------------------------------------------------------- model options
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
    """One flag per :class:`ModelOptions` field (dest ``opt_<field>``; default: unchanged). The
    values are handed to ``ModelOptions`` as given, so that its checks name the field and range."""
    g = ap.add_argument_group("model options (docs/MODEL.md, 'Open choices'; default in brackets)")
    for f in dataclasses.fields(ModelOptions):
        flags = [option_flag(f.name)]
        full = "--" + f.name.replace("_", "-")
        if full not in flags:
            flags.append(full)
        default = getattr(DEFAULT_OPTIONS, f.name)
        choices = option_choices(f.name) if isinstance(default, str) else None
        what = f"one of {', '.join(choices)}" if choices else ("text" if isinstance(default, str) else "number")
        if isinstance(default, tuple):
            what, default = "comma-separated names of registered tactics", "none"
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
        elif isinstance(default, tuple):
            names = [x.strip() for x in str(raw).split(",")]
            if not all(names):  # ('' or ',' is not "none": the flag was given)
                raise ValueError(f"{option_flag(f.name)} must be comma-separated names of registered tactics, "
                                 f"got {raw!r}")
            kw[f.name] = tuple(names)
        else:
            try:
                kw[f.name] = float(raw) if default is None else type(default)(raw)
            except ValueError:
                kw[f.name] = raw  # ModelOptions' validation names the field and its allowed range
    opts = DEFAULT_OPTIONS.replace(**kw)
    for name, value in kw.items():  # a field without validation must not keep a string
        want = getattr(DEFAULT_OPTIONS, name)
        if type(getattr(opts, name)) is not (float if want is None else type(want)):
            raise ValueError(f"{option_flag(name)} must be a number, got {value!r}")
    return opts


def changed_options(opts: ModelOptions) -> dict[str, Any]:
    """The options that differ from the defaults."""
    return {f.name: getattr(opts, f.name) for f in dataclasses.fields(ModelOptions)
            if getattr(opts, f.name) != getattr(DEFAULT_OPTIONS, f.name)}


def check_given(flag: str, value: str | None, what: str) -> str | None:
    """``value``, unless it is empty (or blank): ValueError ``<flag> '': give <what>``. An empty
    value is the flag given with nothing in it, never the flag left out; None (left out) passes.
    (An empty output path is :func:`check_output`'s, an empty input file's
    :func:`slip_env.files.check_input_file`'s.)"""
    if value is not None and not value.strip():
        raise ValueError(f"{flag} {value!r} is empty: give {what}")
    return value


# --------------------------------------------------------------------------- participant, weights
def parse_weights(text: str, labels: Sequence[str] = WEIGHT_LABELS[:3]) -> tuple[float, ...]:
    """``"0.6,1.2,0.6"`` -> (w_k, w_theta, w_f), each in [0, 2]; ``labels``: the run's weights
    (``ModelOptions.weight_labels``: with w_p for ``--potential-tactic``)."""
    labels = tuple(labels)
    parts = [s.strip() for s in str(text).split(",")]
    if len(parts) != len(labels) or not all(parts):
        count = {3: "three", 4: "four"}.get(len(labels), str(len(labels)))
        raise ValueError(f"--weights must be {count} comma-separated numbers {','.join(labels)} in [0, 2]"
                         + (" with --potential-tactic" if "w_p" in labels else "") + f", got {text!r}"
                         + (" (w_p needs --potential-tactic)" if len(labels) == 3 and len(parts) == 4 else ""))
    return check_weights([check_range_text(f"weights.{labels[i]}", x, 0.0, 2.0) for i, x in enumerate(parts)],
                         "weights", labels=labels)


def resolve_participant(name: str, sets: Sequence[str] | None = None) -> Participant:
    """``--participant`` (P1-P4 or a .toml path) with ``--set name=value`` overrides applied, as a
    command takes it: a runner a run can start from. ValueError naming ``--set`` (when it set the
    apex, the leg length or the landing angle) or the ``--participant`` file, and the parameter,
    if the apex is not above the touchdown height (:func:`~slip_env.model.participants.apex_error`)."""
    overrides = parse_set(list(sets or []))
    p = get_participant(name, **overrides)
    low = apex_error(p.y0_m, p.l0_m, p.theta0_deg)
    if low is not None:
        apex_sets = [item for item in sets or [] if resolve_field(item.partition("=")[0].strip()) in APEX_FIELDS]
        where = (f"--set {', '.join(apex_sets)}" if apex_sets else
                 f"--participant {name!r}" if is_participant_path(name) else f"--participant {p.name}")
        raise ValueError(f"{where}: {low}")
    return p


# --------------------------------------------------------------------------- outputs
def check_output(label: str, path: str | Path | None) -> Path | None:
    """``path`` if a file can be written there (its directory exists and accepts a new file,
    :func:`slip_env.files.writable_error`, and it is not a directory), else ValueError naming
    ``label`` and the path; None passes. Called before any work, so that a bad output path fails at
    once."""
    if path is None:
        return None
    if not str(path):
        raise ValueError(f"cannot write {label} '': give a file name")
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    reason = writable_error(p)  # first: a name too long for the file system fails every other check too
    if reason is None and p.is_dir():
        reason = "it is a directory"
    if reason is None and not parent.is_dir():
        reason = f"directory {str(parent)!r} does not exist"
    if reason is not None:
        raise ValueError(f"cannot write {label} {str(p)!r}: {reason}")
    return p


def check_participant_output(label: str, path: str | Path | None) -> Path | None:
    """:func:`check_output` of an output that is a participant TOML: its name must end in
    ``.toml`` (what ``--participant`` reads as a file), else ValueError naming ``label``."""
    if path is not None and Path(path).suffix != ".toml":
        raise ValueError(f"{label} must be a .toml path, got {str(path)!r}")
    return check_output(label, path)


def check_output_dir(label: str, path: str | Path | None) -> Path | None:
    """``path`` if it is an output directory that exists or can be created (it is not a file, and
    it or its nearest existing ancestor accepts new files), else ValueError naming ``label``; None
    passes. Called before any work; the directory itself is created only when written to."""
    if path is None:
        return None
    if not str(path):
        raise ValueError(f"cannot write {label} '': give a directory name")
    p = Path(path)
    reason = name_too_long(p)  # (before anything looks at the path: that fails with "File name too long")
    if reason is not None:
        raise ValueError(f"cannot write {label} {str(p)!r}: {reason.replace('file name', 'directory name')}")
    if p.exists() and not p.is_dir():
        raise ValueError(f"cannot write {label} {str(p)!r}: it is a file, not a directory")
    reason = writable_error(p / "probe")
    if reason is not None:
        raise ValueError(f"cannot write {label} {str(p)!r}: {reason}")
    return p


def json_text(data: Any) -> str:
    """``data`` as the commands' JSON (indented; valid JSON: NaN/inf are written as null,
    :func:`slip_env.files.json_text`)."""
    return _json_text(data, indent=2)


def write_json(path: str | Path, data: Any) -> None:
    """Write :func:`json_text` of ``data`` atomically."""
    atomic_write(path, json_text(data))
