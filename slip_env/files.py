"""Output files: one atomic write with one durability guarantee, used for every file SlipRun writes.

:func:`atomic_write` writes to a hidden temporary name in the target's directory, flushes and
``fsync``-s it, renames it onto the target with :func:`os.replace` (atomic on POSIX) and ``fsync``-s
the directory. A reader (or a resumed run) therefore sees either the old file or the whole new
one, never a part, even after ``kill -9`` or a power cut; a writer that fails or is interrupted
leaves no temporary file behind (a killed one may: :func:`is_temp` names them, and the stores that
resume remove them on start).
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any, Callable

TMP_PREFIX = ".tmp-"
"""File names starting with this are temporary files of an unfinished write: never read."""


def temp_path(path: str | Path) -> Path:
    """The temporary name :func:`atomic_write` uses for ``path`` (same directory, same suffix, so
    writers that pick the format from the suffix, such as matplotlib and SB3, keep working)."""
    path = Path(path)
    return path.with_name(f"{TMP_PREFIX}{path.stem}.{os.getpid()}{path.suffix}")


def is_temp(path: str | Path) -> bool:
    """True for a temporary file left by an unfinished :func:`atomic_write`."""
    return Path(path).name.startswith(TMP_PREFIX)


def fsync_dir(path: str | Path) -> None:
    """fsync a directory, so that a rename inside it survives a crash."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


Content = bytes | str | Callable[[Path], Any]
"""A file's bytes, its text (UTF-8), or a callable that writes the file at the path it is given
(``lambda tmp: fig.savefig(tmp)``)."""


def _write_temp(path: Path, data: Content) -> Path:
    tmp = temp_path(path)
    if callable(data):
        data(tmp)
    else:
        with open(tmp, "wb") as fh:
            fh.write(data.encode() if isinstance(data, str) else data)
    _fsync_file(tmp)
    return tmp


def atomic_write(path: str | Path, data: Content) -> Path:
    """Write ``data`` to ``path`` atomically and durably (see the module docstring). Raises
    ``ValueError("cannot write '<path>': <reason>")`` naming ``path`` (never the temporary name)."""
    return write_together([(path, data)])[0]


def write_together(files: list[tuple[str | Path, Content]]) -> list[Path]:
    """Write several files as one: every file goes to its temporary name first, and only when all
    are written are they renamed onto their targets. A failed write leaves none of them behind
    (no partial output of a command); ValueError names the file that could not be written."""
    done: list[tuple[Path, Path]] = []
    path = Path(".")
    try:
        for target, data in files:
            path = Path(target)
            done.append((_write_temp(path, data), path))
        for tmp, path in done:
            os.replace(tmp, path)
        for parent in {p.parent for _, p in done}:
            fsync_dir(parent)
    except OSError as e:
        raise ValueError(f"cannot write {str(path)!r}: {e.strerror or e}") from None
    finally:
        for tmp, _ in done:
            if tmp.exists():
                tmp.unlink()
        leftover = temp_path(path)
        if leftover.exists():
            leftover.unlink()
    return [p for _, p in done]


def cannot_create_in(directory: str | Path) -> str | None:
    """Why no file can be created in ``directory`` (an existing directory), or None if one can.

    Tries it: creates an empty file under a temporary name (:func:`is_temp`) and removes it again.
    Permission bits alone do not tell (root ignores them; read-only mounts and ``/proc`` refuse
    anyway), so this is what the commands check before any work."""
    try:
        fd, probe = tempfile.mkstemp(prefix=TMP_PREFIX + "probe.", dir=directory)
    except OSError as e:
        return e.strerror or str(e)
    os.close(fd)
    os.unlink(probe)
    return None


def atomic_write_json(path: str | Path, obj: Any, *, indent: int | None = 2, sort_keys: bool = False,
                      allow_nan: bool = True, default: Callable[[Any], Any] | None = None) -> Path:
    """:func:`atomic_write` of ``json.dumps(obj, ...)`` plus a final newline."""
    text = json.dumps(obj, indent=indent, sort_keys=sort_keys, allow_nan=allow_nan, default=default)
    return atomic_write(path, text + "\n")
