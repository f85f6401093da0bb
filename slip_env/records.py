"""Typed results that read like the JSON they are written as.

A result is a frozen dataclass (its fields are typed and documented) that is also a read-only
mapping of its JSON form: ``r.run`` and ``r["run"]`` are the same value, ``dict(r)`` and
``r.as_dict()`` are what ``--json`` writes. Derived values a result reports (errors, flags) are
properties listed in ``_derived`` and appear in the mapping too.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, ClassVar, Iterator


class Record(Mapping):
    """Mix-in for a frozen dataclass result (see the module docstring)."""

    _derived: ClassVar[tuple[str, ...]] = ()
    _omit_none: ClassVar[tuple[str, ...]] = ()

    def as_dict(self) -> dict[str, Any]:
        """The JSON form: every field (nested records as dicts), then the derived values; fields in
        ``_omit_none`` are left out while None."""
        d = {f.name: _plain(getattr(self, f.name)) for f in dataclasses.fields(self)  # type: ignore[arg-type]
             if not (f.name in self._omit_none and getattr(self, f.name) is None)}
        d.update({k: getattr(self, k) for k in self._derived})
        return d

    def __getitem__(self, key: str) -> Any:
        if key in self._derived:
            return getattr(self, key)
        if key in {f.name for f in dataclasses.fields(self)}:  # type: ignore[arg-type]
            if key in self._omit_none and getattr(self, key) is None:
                raise KeyError(key)
            return _plain(getattr(self, key))
        raise KeyError(key)

    def __iter__(self) -> Iterator[str]:
        return iter(self.as_dict())

    def __len__(self) -> int:
        return len(self.as_dict())


def _plain(v: Any) -> Any:
    if isinstance(v, Record):
        return v.as_dict()
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        return dataclasses.asdict(v)
    if isinstance(v, (list, tuple)) and any(isinstance(x, Record) for x in v):
        return type(v)(_plain(x) for x in v)
    return v
