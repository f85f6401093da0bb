"""Numba's on-disk cache, and its one blind spot.

``@njit(cache=True)`` stores each function's machine code beside its source and reuses it while
that source file is unchanged. Globals the code reads (the layout constants of
:mod:`slip_env.model.layout`) and compiled functions it calls from other modules
(:func:`slip_env.strategy.controls_from_action`) are frozen into that machine code, but an edit to
*their* files does not invalidate it. Each compiled module therefore ends with::

    DEPENDENCY_STAMP = source_stamp(layout, strategy)   # the files its machine code depends on

    @njit(cache=True)
    def dependency_stamp():
        return DEPENDENCY_STAMP

    refresh_stale_cache(dependency_stamp, globals(), DEPENDENCY_STAMP)

so that a cache compiled against other versions of those files is recompiled on import.
"""

from __future__ import annotations

import zlib
from pathlib import Path
from types import ModuleType
from typing import Any, Mapping


def source_stamp(*modules: ModuleType) -> int:
    """A 31-bit fingerprint (CRC-32) of the modules' source files."""
    crc = 0
    for mod in modules:
        crc = zlib.crc32(Path(mod.__file__).read_bytes(), crc)
    return crc & 0x7FFFFFFF


def refresh_stale_cache(baked_stamp: Any, namespace: Mapping[str, Any], live_stamp: int) -> bool:
    """Recompile the cached numba functions defined in a module (``namespace`` = its ``globals()``)
    if ``baked_stamp()``, the stamp frozen into its cache, differs from ``live_stamp``. Returns True
    if the cache was stale (and has been flushed)."""
    if baked_stamp() == live_stamp:
        return False
    from numba.core.registry import CPUDispatcher

    module = namespace.get("__name__")
    for obj in list(namespace.values()):
        if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == module:
            obj.recompile()  # flushes the function's on-disk cache, recompiles loaded signatures
    return True
