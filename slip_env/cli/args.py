"""Settings as dataclass fields, command-line flags generated from them.

A settings dataclass declares each setting once: its default, its help text and its allowed range
sit in the field (:func:`setting`). :func:`add_flags` makes one flag per field, :func:`from_flags`
builds the dataclass from the parsed flags, and :func:`check_settings` validates every field
against its range, naming the field (or, for a command's own settings, its flag)::

    @dataclass
    class Args:
        seed: int = setting(0, "seed of everything random", low=0)
        decision: str = setting("both", "PPO rows to train", choices=("both", "step", "episode"))

    ap = Parser(prog="train.py"); add_flags(ap, Args)
    args = from_flags(Args, ap.parse_args(argv))      # Args.__post_init__ calls check_settings
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import numbers
from dataclasses import MISSING, Field
from typing import Any, Callable, Sequence, TypeVar

from ..checks import check_choice, check_int, check_range, int_bound, range_text, shown

T = TypeVar("T")


def setting(default: Any = MISSING, help: str = "", *, flag: str | None = None, low: float | None = None,
            high: float | None = None, low_inclusive: bool = True, high_inclusive: bool = True,
            choices: Sequence[str] | None = None, metavar: str | None = None, negate: str | None = None,
            cli: bool = True, nargs: int | str | None = None, default_factory: Callable[[], Any] | None = None) -> Any:
    """A dataclass field that is also a command-line flag.

    Args:
        default: the default (or ``default_factory``); ``None`` allowed for "not given".
        help: the flag's help text (the default is appended).
        flag: the flag (default ``--<name-with-dashes>``).
        low, high, low_inclusive, high_inclusive: the allowed range of a number.
        choices: the allowed values of a string.
        metavar: argparse's metavar.
        negate: for a boolean defaulting to True, the flag that turns it off (``--no-progress``).
        cli: False for a field that is not a flag (resolved values, say).
        nargs: argparse's nargs for a tuple-valued setting.
    """
    meta = {"help": help, "flag": flag, "low": low, "high": high, "low_inclusive": low_inclusive,
            "high_inclusive": high_inclusive, "choices": tuple(choices) if choices else None, "metavar": metavar,
            "negate": negate, "cli": cli, "nargs": nargs}
    if default_factory is not None:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def flag_of(f: Field) -> str:
    """The flag of a field: its ``flag`` metadata or ``--<name-with-dashes>``."""
    return f.metadata.get("flag") or "--" + f.name.replace("_", "-")


def _cli_fields(cls: type) -> list[Field]:
    return [f for f in dataclasses.fields(cls) if f.metadata.get("cli", True) and "help" in f.metadata]


def _default(f: Field) -> Any:
    if f.default is not MISSING:
        return f.default
    if f.default_factory is not MISSING:  # type: ignore[misc]
        return f.default_factory()  # type: ignore[misc]
    return None


def _kind(f: Field, default: Any) -> type | None:
    """int, float, bool or str (from the annotation, else the default's type); None: unknown."""
    ann = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
    first = ann.split("|")[0].strip()
    if first.startswith("tuple[") or first.startswith("list["):  # a tuple setting: its elements' type
        first = first.split("[", 1)[1].split(",")[0].rstrip("]").strip()
    for name, typ in (("bool", bool), ("int", int), ("float", float), ("str", str)):
        if first == name:
            return typ
    return type(default) if isinstance(default, (bool, int, float, str)) else None


def add_flags(parser: argparse.ArgumentParser | Any, cls: type, *, dest_prefix: str = "",
              flag: Callable[[Field], Sequence[str]] | None = None) -> None:
    """One flag per CLI field of ``cls`` (dest ``<dest_prefix><name>``; its default: the field's).

    Numbers and strings are handed over as typed (a malformed number is an argparse error naming
    the flag); ``bool`` fields become ``--flag`` (default False) or their ``negate`` flag (default
    True). ``flag`` overrides the flag names (several names allowed).
    """
    for f in _cli_fields(cls):
        meta = f.metadata
        default = _default(f)
        names = list(flag(f)) if flag else [flag_of(f)]
        kind = _kind(f, default)
        shown = "none" if default is None else default
        help_text = f"{meta['help']} [{shown}]" if meta["help"] else f"[{shown}]"
        kw: dict[str, Any] = {"dest": dest_prefix + f.name, "help": help_text}
        if kind is bool:
            if meta.get("negate"):  # the flag turns off what is on by default
                kw["help"] = f"no {meta['help']} (on by default)" if meta["help"] else "(on by default)"
                parser.add_argument(meta["negate"], action="store_false", **kw)
            else:
                parser.add_argument(*names, action="store_true", **kw)
            parser.set_defaults(**{dest_prefix + f.name: default})
            continue
        if f.default is MISSING and f.default_factory is MISSING:  # type: ignore[misc]
            kw["required"] = True
            kw["help"] = meta["help"]
        else:
            kw["default"] = default
        if meta.get("metavar"):
            kw["metavar"] = meta["metavar"]
        if meta.get("nargs") is not None:
            kw["nargs"] = meta["nargs"]
        if meta.get("choices"):
            kw["choices"] = meta["choices"]
        if kind in (int, float):
            kw["type"] = _number_type(kind, meta)
        parser.add_argument(*names, **kw)


def _number_type(kind: type, meta: Any) -> Callable[[str], Any]:
    """``kind`` (int or float) as an argparse type whose error for text that is not such a number
    names the field's allowed range, as :func:`check_settings` does for a number outside it."""
    lo, hi = meta.get("low"), meta.get("high")

    def convert(text: str) -> Any:
        try:
            return kind(text)
        except ValueError:
            pass
        if lo is None and hi is None:  # (a range checked elsewhere, or none)
            bound = "an integer" if kind is int else "a number"
        elif kind is int:
            bound = int_bound(int(lo) if lo is not None else -(2**63), None if hi is None else int(hi))
        else:
            bound = "a number in " + range_text(-math.inf if lo is None else lo, math.inf if hi is None else hi,
                                                meta["low_inclusive"], meta["high_inclusive"])
        raise argparse.ArgumentTypeError(f"must be {bound}, got {shown(text)}")

    convert.__name__ = kind.__name__  # (argparse names the type in its own messages)
    return convert


def from_flags(cls: type[T], ns: argparse.Namespace, *, dest_prefix: str = "", **extra: Any) -> T:
    """Build ``cls`` from parsed flags (plus ``extra`` field values)."""
    values = {f.name: getattr(ns, dest_prefix + f.name) for f in _cli_fields(cls) if hasattr(ns, dest_prefix + f.name)}
    values.update(extra)
    for f in dataclasses.fields(cls):
        if f.metadata.get("nargs") is not None and isinstance(values.get(f.name), list):
            values[f.name] = tuple(values[f.name])
    return cls(**values)


_KIND_TEXT = {bool: "true or false", float: "a number", str: "text"}


def _check_kind(name: str, value: Any, kind: type | None, many: bool) -> None:
    """ValueError unless ``value`` has the field's type (a tuple of them when ``many``); integers
    are left to :func:`check_int`, which names their range."""
    if many and not isinstance(value, tuple):
        raise ValueError(f"{name} must be a list, got {value!r}")
    for x in value if many else (value,):
        ok = {bool: isinstance(x, bool), float: isinstance(x, numbers.Real) and not isinstance(x, bool),
              str: isinstance(x, str)}.get(kind, True)  # type: ignore[arg-type]
        if not ok:
            raise ValueError(f"{name} must be {_KIND_TEXT[kind]}, got {x!r}")  # type: ignore[index]


def check_settings(obj: Any, *, label: Callable[[Field], str] | None = None) -> None:
    """Validate every field of a settings dataclass against its metadata (type, range, integer,
    choices); ValueError names the field (``label`` picks the name: e.g. :func:`flag_of`).
    ``None`` passes (the "not given" default). The type check matters for settings that were not
    parsed from flags (a resumed run's saved config)."""
    for f in dataclasses.fields(obj):
        meta = f.metadata
        v = getattr(obj, f.name)
        if v is None or "help" not in meta:
            continue
        name = label(f) if label else f.name
        _check_kind(name, v, _kind(f, _default(f)), meta.get("nargs") is not None)
        if meta.get("choices"):
            check_choice(name, v, meta["choices"])
        lo, hi = meta.get("low"), meta.get("high")
        if lo is None and hi is None:
            continue
        values = v if isinstance(v, tuple) else (v,)
        for x in values:
            if _kind(f, _default(f)) is int and not isinstance(v, tuple):
                x = check_int(name, x, int(lo) if lo is not None else -(2**63), None if hi is None else int(hi))
            else:
                check_range(name, x, -math.inf if lo is None else lo, math.inf if hi is None else hi,
                            meta["low_inclusive"], meta["high_inclusive"])


PARTICIPANT_HELP = "P1..P4 or a participant .toml file"
"""What ``--participant`` takes, in every command's help."""


def participant_setting(default: Any = MISSING, extra: str = "") -> Any:
    """The ``--participant`` setting of a command (:data:`PARTICIPANT_HELP`, then ``extra``)."""
    return setting(default, PARTICIPANT_HELP + extra)


def settings_dict(obj: Any) -> dict[str, Any]:
    """A settings dataclass as a JSON-ready dict (nested dataclasses as dicts)."""
    return dataclasses.asdict(obj)
