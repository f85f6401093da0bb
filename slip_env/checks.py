"""Argument checks shared by every layer: a bad value raises ``ValueError`` with one line that
names the parameter and its allowed range, before any work is done.

Only generic checks live here (numbers in a range, integers, choices, flags); the domain's own
ranges stay with the records they belong to (``model.participants.RANGES``, ``ModelOptions``).
"""

from __future__ import annotations

import math
import numbers
import re
from typing import Any, Sequence


def one_line(msg: object, max_chars: int | None = None) -> str:
    """``msg`` as a single line (whitespace runs collapsed), cut to ``max_chars`` when given: how
    an error's text goes into a one-line message."""
    text = " ".join(str(msg).split())
    return text if max_chars is None else text[:max_chars]


SHOWN_MAX_CHARS = 120
"""Longest value an error message quotes (longer ones are cut, with "...")."""


def shown(value: Any) -> str:
    """``repr(value)`` for an error message: on one line (an array's repr spans several) and at
    most :data:`SHOWN_MAX_CHARS` characters."""
    r = repr(value)
    if "\n" in r:
        r = " ".join(r.split())
    return r if len(r) <= SHOWN_MAX_CHARS else r[: SHOWN_MAX_CHARS - 3] + "..."


def range_text(lo: float, hi: float, lo_inc: bool = True, hi_inc: bool = True) -> str:
    """``[lo, hi]``, ``(lo, hi]``, ... as printed in error messages."""
    return f"{'[' if lo_inc else '('}{lo:g}, {hi:g}{']' if hi_inc else ')'}"


def is_numpy_bool(value: Any) -> bool:
    """True for numpy's bool scalar (``np.bool_``; its type is named ``bool`` in numpy 2)."""
    t = type(value)
    return t.__module__ == "numpy" and t.__name__ in ("bool_", "bool")


def is_number(value: Any) -> bool:
    """True for a real number (Python's or numpy's, a 0-d numeric array too), never a bool, a string
    or bytes: values from files and command lines are not coerced from text ("1.5" is an error)."""
    if isinstance(value, bool) or is_numpy_bool(value):
        return False
    if isinstance(value, numbers.Real):
        return True
    dtype = getattr(value, "dtype", None)
    return dtype is not None and getattr(value, "shape", None) == () and dtype.kind in "iuf"


def check_range(name: str, value: Any, lo: float, hi: float, lo_inc: bool = True, hi_inc: bool = True) -> float:
    """``float(value)``, or ValueError naming ``name`` and the allowed range unless it is finite and
    in the range. Booleans are not numbers here (a TOML ``true`` is an error, not 1.0)."""
    if not is_number(value):
        raise ValueError(f"{name} must be a number in {range_text(lo, hi, lo_inc, hi_inc)}, got {shown(value)}")
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{name} must be a number in {range_text(lo, hi, lo_inc, hi_inc)}, "
                         f"got {shown(value)}") from None
    ok = math.isfinite(v) and (v >= lo if lo_inc else v > lo) and (v <= hi if hi_inc else v < hi)
    if not ok:
        raise ValueError(f"{name} must be finite and in {range_text(lo, hi, lo_inc, hi_inc)}, got {shown(value)}")
    return v


def check_range_text(name: str, value: Any, lo: float, hi: float, lo_inc: bool = True, hi_inc: bool = True) -> float:
    """:func:`check_range` of a command-line value: text is parsed as a number here (and only
    here, where text is what a flag holds), numbers pass as they are."""
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            raise ValueError(f"{name} must be a number in {range_text(lo, hi, lo_inc, hi_inc)}, "
                             f"got {shown(value)}") from None
    return check_range(name, value, lo, hi, lo_inc, hi_inc)


def check_int(name: str, value: Any, lo: int, hi: int | None = None) -> int:
    """``int(value)`` for an integer (numpy's too; not a bool) in [lo, hi] (hi = None: no upper bound)."""
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        v = int(value)
        if v >= lo and (hi is None or v <= hi):
            return v
    raise ValueError(f"{name} must be {int_bound(lo, hi)}, got {shown(value)}")


def int_bound(lo: int, hi: int | None = None) -> str:
    """``an integer in [lo, hi]`` (hi = None: ``an integer >= lo``), as :func:`check_int` says it."""
    return f"an integer >= {lo}" if hi is None else f"an integer in [{lo}, {hi}]"


def check_choice(name: str, value: Any, allowed: Sequence[str]) -> str:
    """``value`` if it is one of ``allowed``, else ValueError listing them."""
    if value not in allowed:
        raise ValueError(f"{name} must be one of {', '.join(allowed)}; got {shown(value)}")
    return value


def check_bool(name: str, value: Any) -> bool:
    """``value`` if it is True or False (numpy's bool too), else ValueError."""
    if isinstance(value, bool) or is_numpy_bool(value):
        return bool(value)
    raise ValueError(f"{name} must be True or False, got {shown(value)}")


NAME_RULE = "1 to 64 characters from letters, digits and _-.+, not starting with '.'"
"""What a name that becomes a file or directory name may be (:func:`check_name`)."""

_NAME_RE = re.compile(r"[A-Za-z0-9_+-][A-Za-z0-9_.+-]{0,63}")


def check_name(name: str, value: Any) -> str:
    """``value`` if it is a safe name (:data:`NAME_RULE`: ASCII letters, digits, ``_-.+``, not
    starting with ``.``, at most 64 characters), else ValueError naming ``name`` and the rule. Such
    a name is one path component: never absolute, never ``..``, no separator, never hidden."""
    if isinstance(value, str) and _NAME_RE.fullmatch(value):
        return value
    raise ValueError(f"{name} must be {NAME_RULE}; got {shown(value)}")
