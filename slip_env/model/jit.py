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

The first run after an install (or after an edit) compiles the simulator: about 30 s for one run
(``kernel.run_until``) and about 70 s for a batch (``kernel.run_batch``), measured on 2 cores;
:class:`CompileNotice` says so in one line on stderr (:data:`COMPILING_MESSAGE`), once per process,
just before the first call of an entry point (``run_until`` for one run, ``run_batch`` for a batch,
``step_batch`` for the envs) whose machine code the cache does not hold for this machine. Importing
the simulator says nothing, so a command that refuses its input prints its one error line alone. Where the package directory is not writable, numba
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


COMPILING_MESSAGE = "compiling the simulator once, about 30 s, a batch about 70 s (numba caches it for later runs)"
"""What :class:`CompileNotice` prints."""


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


class CompileNotice:
    """:data:`COMPILING_MESSAGE` on stderr, at most once per process: :meth:`before` the first call
    of an entry point that numba will compile (no machine code in this process, none cached for
    this machine, or a cache found ``stale`` on import). An entry point already checked costs one
    set lookup."""

    def __init__(self, stale: bool = False):
        self.stale = stale
        self.said = False
        self.enabled = True
        """False: never print (the test suite's processes, whose output must not depend on what the
        numba cache holds)."""
        self._checked: set[int] = set()

    def before(self, dispatcher: Any) -> bool:
        """Say it now if calling ``dispatcher`` (a ``@njit(cache=True)`` function) will compile
        it; returns whether it printed."""
        if self.said or not self.enabled or id(dispatcher) in self._checked:
            return False
        self._checked.add(id(dispatcher))
        if dispatcher.signatures and not self.stale:  # compiled or loaded in this process already
            return False
        if not self.stale and has_cached_code(dispatcher):
            return False
        print(COMPILING_MESSAGE, file=sys.stderr, flush=True)
        self.said = True
        return True
