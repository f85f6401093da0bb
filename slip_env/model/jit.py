"""Numba's on-disk cache, and its one blind spot.

``@njit(cache=True)`` stores each function's machine code beside its source and reuses it while
that source file is unchanged. Globals the code reads (the layout constants of
:mod:`slip_env.model.layout`) and compiled functions it calls from other modules
(:func:`slip_env.strategy.controls_from_action`) are frozen into that machine code, but an edit to
*their* files does not invalidate it. Each compiled module therefore ends with::

    DEPENDENCY_STAMP = source_stamp(layout, strategy)   # the files its machine code depends on

    @njit(cache=True)
    def _dependency_stamp():
        return DEPENDENCY_STAMP

    refresh_stale_cache(_dependency_stamp, globals(), DEPENDENCY_STAMP)

so that a cache compiled against other versions of those files is recompiled on import.

The first run after an install (or after an edit) compiles the simulator, which takes about 15 s;
:func:`announce_compilation` says so in one line on stderr (:data:`COMPILING_MESSAGE`) when the
cache holds no machine code for this machine. Where the package directory is not writable, numba
keeps the cache in the user's cache directory, or in ``NUMBA_CACHE_DIR`` if that is set.
"""

from __future__ import annotations

import sys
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


COMPILING_MESSAGE = "compiling the simulator once, about 15 s (numba caches it for later runs)"
"""What :func:`announce_compilation` prints."""


def has_cached_code(dispatcher: Any) -> bool:
    """Does numba's on-disk cache hold machine code of ``dispatcher`` (a ``@njit(cache=True)``
    function) for this machine's CPU? (Reads the cache's index; any surprise answers True, so that
    nothing is announced on a guess.)"""
    try:
        index = dispatcher._cache._cache_file._load_index()  # {} if missing or made for another source
        magic = dispatcher.targetctx.codegen().magic_tuple()
        return any(key[1] == magic for key in index)
    except Exception:  # (numba internals moved: say nothing rather than fail)
        return True


def announce_compilation(dispatchers: Any, stale: bool = False) -> bool:
    """Print :data:`COMPILING_MESSAGE` once on stderr if none of ``dispatchers`` (a module's
    entry points: one of them runs whatever the user runs) has cached machine code, or the cache
    was ``stale``; returns whether it printed."""
    if not stale and any(has_cached_code(d) for d in dispatchers):
        return False
    print(COMPILING_MESSAGE, file=sys.stderr, flush=True)
    return True
