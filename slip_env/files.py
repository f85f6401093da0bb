"""Output files: one atomic write with one durability guarantee, used for every file SlipRun writes.

:func:`atomic_write` writes to a hidden temporary name in the target's directory, flushes and
``fsync``-s it, renames it onto the target with :func:`os.replace` (atomic on POSIX) and ``fsync``-s
the directory. A reader (or a resumed run) therefore sees either the old file or the whole new
one, never a part, even after ``kill -9`` or a power cut; a writer that fails or is interrupted
leaves no temporary file behind (a killed one may: :func:`is_temp` names them, and the stores that
resume remove them on start).

:func:`write_together` writes all of a command's outputs as one (none of them is left behind when
one fails); :func:`writable_error` is the check a command runs on each output path before any
work. Neither replaces a device, a pipe, a socket or a symbolic link at the path
(:func:`replace_error`). JSON (:func:`json_text`, :func:`atomic_write_json`) is always valid JSON: a
non-finite number (NaN, +-inf), which JSON cannot express, is written as ``null``.
"""

from __future__ import annotations

import errno
import json
import math
import os
import stat
from pathlib import Path
from typing import Any, Callable, Sequence

TMP_PREFIX = ".tmp-"
"""File names starting with this are temporary files of an unfinished write: never read."""


NAME_MAX_BYTES = 255
"""Longest file name (bytes) of the usual file systems (ext4, xfs, btrfs, APFS, NTFS)."""


def temp_path(path: str | Path) -> Path:
    """The temporary name :func:`atomic_write` uses for ``path`` (same directory, same suffix, so
    writers that pick the format from the suffix, such as matplotlib and SB3, keep working). The
    stem is shortened when needed, so that a target whose name is valid has a valid temporary name."""
    path = Path(path)
    head, tail = f"{TMP_PREFIX}", f".{os.getpid()}{path.suffix}"
    room = NAME_MAX_BYTES - len((head + tail).encode())
    stem = path.stem.encode()[:max(room, 1)].decode(errors="ignore")
    return path.with_name(f"{head}{stem}{tail}")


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


def _remove(path: Path) -> None:
    """Delete a temporary file if it is there; never raises (cleanup must not hide the real error)."""
    try:
        os.unlink(path)
    except OSError:
        pass


def _make_parents(paths: list[Path]) -> list[Path]:
    """Create the missing parent directories of ``paths``; the ones created, deepest first."""
    made: list[Path] = []
    for path in paths:
        missing = [d for d in [path.parent, *path.parent.parents] if not d.exists()]
        for d in reversed(missing):
            d.mkdir()
            made.insert(0, d)
    return made


def write_together(files: list[tuple[str | Path, Content]], *, make_parents: bool = False) -> list[Path]:
    """Write several files as one: every file goes to its temporary name first, and only when all
    are written are they renamed onto their targets. A failed write leaves none of them behind
    (no partial output of a command), and with ``make_parents`` (create missing directories) none of
    the directories it created; ValueError names the file that could not be written (never the
    temporary name)."""
    done: list[tuple[Path, Path]] = []
    made: list[Path] = []
    path = Path(".")
    ok = False
    for target, _ in files:  # before anything is written
        reason = replace_error(target)
        if reason is not None:
            raise ValueError(f"cannot write {str(target)!r}: {reason}")
    try:
        if make_parents:
            for target, _ in files:
                path = Path(target)
                made += _make_parents([path])
        for target, data in files:
            path = Path(target)
            done.append((temp_path(path), path))
            _write_temp(path, data)
        for tmp, path in done:
            os.replace(tmp, path)
        for parent in {p.parent for _, p in done}:
            fsync_dir(parent)
        ok = True
    except OSError as e:
        raise ValueError(f"cannot write {str(path)!r}: {e.strerror or e}") from None
    finally:
        for tmp, _ in done:
            _remove(tmp)
        if not ok:
            for d in made:  # deepest first; only the empty ones this call made
                try:
                    d.rmdir()
                except OSError:
                    pass
    return [p for _, p in done]


def replace_error(path: str | Path) -> str | None:
    """Why a written file must not take the place of what is at ``path`` (None: nothing is there,
    or a regular file or a directory). A write renames its temporary file onto the path, which
    would replace a symbolic link (``/dev/stdout``) instead of writing where it leads, or a device,
    a pipe or a socket (``/dev/null``: root may rename onto ``/dev``)."""
    path = Path(path)
    try:
        mode = os.lstat(path).st_mode
    except OSError:
        return None  # nothing there (or nothing that can be looked at: the write itself will say)
    if stat.S_ISLNK(mode):
        return "it is a symbolic link, which a written file would replace (give the path it leads to)"
    if stat.S_ISREG(mode) or stat.S_ISDIR(mode):
        return None
    return "it is not a regular file (a device, a pipe or a socket), which a written file would replace"


def name_too_long(path: str | Path) -> str | None:
    """Why the file system would refuse ``path`` for its length (None: it would not): its file
    name, or the name of a directory on the way, is longer than :data:`NAME_MAX_BYTES`. Checked
    first: every other look at such a path fails with "File name too long"."""
    path = Path(path)
    if len(path.name.encode()) > NAME_MAX_BYTES:
        return f"the file name is longer than {NAME_MAX_BYTES} bytes"
    if any(len(part.encode()) > NAME_MAX_BYTES for part in path.parent.parts):
        return f"a directory name in it is longer than {NAME_MAX_BYTES} bytes"
    return None


def writable_error(path: str | Path) -> str | None:
    """Why a file could not be written at ``path`` (None: it can). Checks what a write would meet:
    the name's length, what is at the path (:func:`replace_error`), the directory (``path.parent``,
    or its nearest existing ancestor if it is to be created) and, by creating and removing a
    temporary file there, that it accepts a new file (``os.access`` is not enough: root passes it
    on /proc or a read-only mount)."""
    path = Path(path)
    reason = name_too_long(path)
    if reason is not None:
        return reason
    reason = replace_error(path)
    if reason is not None:
        return reason
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        return f"{str(parent)!r} is not a directory"
    probe = temp_path(parent / f"probe-{path.name}")
    try:
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
    except OSError as e:
        return f"directory {str(parent)!r} does not accept new files ({e.strerror or e})"
    _remove(probe)
    return None


def finite_json(obj: Any, default: Callable[[Any], Any] | None = None) -> Any:
    """``obj`` with every non-finite float (NaN, +-inf) replaced by None (JSON ``null``), through
    dicts, lists and tuples; objects JSON does not know go through ``default`` first (as
    ``json.dumps`` would), when given. Everything else is returned unchanged."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite_json(v, default) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite_json(v, default) for v in obj]
    if obj is None or isinstance(obj, (str, int)) or default is None:
        return obj
    return finite_json(default(obj), default)


def json_text(obj: Any, *, indent: int | None = 2, sort_keys: bool = False,
              default: Callable[[Any], Any] | None = None) -> str:
    """``obj`` as JSON text plus a final newline: valid JSON always (non-finite numbers are written
    as ``null``, :func:`finite_json`)."""
    return json.dumps(finite_json(obj, default), indent=indent, sort_keys=sort_keys, allow_nan=False,
                      default=default) + "\n"


def atomic_write_json(path: str | Path, obj: Any, *, indent: int | None = 2, sort_keys: bool = False,
                      default: Callable[[Any], Any] | None = None) -> Path:
    """:func:`atomic_write` of :func:`json_text` (valid JSON: NaN and +-inf are written as ``null``)."""
    return atomic_write(path, json_text(obj, indent=indent, sort_keys=sort_keys, default=default))


# --------------------------------------------------------------------------- input files
INPUT_MAX_BYTES = 100 * 1024 * 1024
"""Largest input file any command reads (100 MB); each kind of file has its own smaller cap."""

SMALL_INPUT_MAX_BYTES = 1024 * 1024
"""Cap of a small settings file (participant TOML, config.json, policy.json, --strategies): 1 MB."""


def _cap_text(max_bytes: int) -> str:
    return f"{max_bytes / 2**20:g} MB" if max_bytes >= 2**20 else f"{max_bytes} bytes"


def _not_a_file(mode: int) -> str | None:
    """What is wrong with an input of this ``st_mode`` (None: a regular file)."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "is a directory, not a file"
    return "is not a regular file (a device, FIFO or socket)"


def check_input_file(path: str | Path, label: str, max_bytes: int = INPUT_MAX_BYTES) -> int:
    """The size (bytes) of the input file ``path``, checked without opening it; ValueError (one
    line naming ``label`` and the path) if the name is empty, or it does not exist, is reached
    through a symlink loop, is not a regular file (a directory, a device such as /dev/zero, a FIFO
    or a socket) or is larger than ``max_bytes``. What :func:`read_input_file` checks first, for
    readers that open the file themselves."""
    p = str(path)
    where = f"{label} {p!r}"
    if not p:
        raise ValueError(f"{label} '': the file name is empty; give a file")
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise ValueError(f"{where} does not exist") from None
    except OSError as e:
        if e.errno == errno.ELOOP:
            raise ValueError(f"{where}: too many levels of symbolic links (a symlink loop)") from None
        raise ValueError(f"{where} cannot be read: {e.strerror or e}") from None
    problem = _not_a_file(st.st_mode)
    if problem:
        raise ValueError(f"{where} {problem}")
    if st.st_size > max_bytes:
        raise ValueError(f"{where} is {st.st_size} bytes, more than the {_cap_text(max_bytes)} allowed")
    return st.st_size


def read_input_file(path: str | Path, label: str, max_bytes: int = INPUT_MAX_BYTES) -> bytes:
    """The bytes of the input file ``path``; ValueError (one line naming ``label`` and the path)
    unless it is a regular file (not a directory, a device such as /dev/zero, a FIFO or a socket)
    of at most ``max_bytes``, reached without a symlink loop.

    It never blocks and never reads more than ``max_bytes + 1`` bytes: the type and size are checked
    with ``stat`` before opening, the file is opened with ``O_NONBLOCK`` (a FIFO swapped in between
    does not hang) and checked again on the open descriptor."""
    p = str(path)
    where = f"{label} {p!r}"
    cap = _cap_text(max_bytes)
    check_input_file(path, label, max_bytes)
    try:
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as e:
        raise ValueError(f"{where} cannot be read: {e.strerror or e}") from None
    try:
        problem = _not_a_file(os.fstat(fd).st_mode)
        if problem:
            raise ValueError(f"{where} {problem}")
        chunks, n = [], 0
        while n <= max_bytes:
            chunk = os.read(fd, min(1 << 20, max_bytes + 1 - n))
            if not chunk:
                break
            chunks.append(chunk)
            n += len(chunk)
    except OSError as e:
        raise ValueError(f"{where} cannot be read: {e.strerror or e}") from None
    finally:
        os.close(fd)
    if n > max_bytes:
        raise ValueError(f"{where} is more than the {cap} allowed")
    return b"".join(chunks)


def read_input_text(path: str | Path, label: str, max_bytes: int = INPUT_MAX_BYTES) -> str:
    """:func:`read_input_file` decoded as UTF-8 (ValueError naming the file if it is not)."""
    data = read_input_file(path, label, max_bytes)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ValueError(f"{label} {str(path)!r} is not UTF-8 text (byte {e.start})") from None


def read_input_json(path: str | Path, label: str, max_bytes: int = SMALL_INPUT_MAX_BYTES) -> Any:
    """:func:`read_input_text` parsed as strict JSON (no NaN / Infinity literals, no duplicate
    keys); ValueError naming the file."""
    text = read_input_text(path, label, max_bytes)

    def pairs(items: list[tuple[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in items:
            if k in out:
                raise ValueError(f"duplicate key {k!r}")
            out[k] = v
        return out

    def constant(name: str) -> Any:
        raise ValueError(f"{name} is not a JSON number")

    try:
        return json.loads(text, object_pairs_hook=pairs, parse_constant=constant)
    except RecursionError:
        raise ValueError(f"{label} {str(path)!r} is nested too deeply") from None
    except ValueError as e:
        raise ValueError(f"{label} {str(path)!r} is not valid JSON: {e}") from None


# --------------------------------------------------------------------------- outputs against each other
def _same(a: Path, b: Path) -> bool:
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
        return a.resolve() == b.resolve()
    except (OSError, RuntimeError):
        return False


def _inside(path: Path, d: Path) -> bool:
    try:
        return path.resolve().is_relative_to(d.resolve())
    except (OSError, RuntimeError):
        return False


def output_conflict(outputs: Sequence[tuple[str, str | Path | None]],
                    inputs: Sequence[tuple[str, str | Path | None]] = (),
                    owned_dirs: Sequence[tuple[str, str | Path | None]] = ()) -> str | None:
    """Why a command's outputs clash (one phrase naming both), or None: two outputs that are the same
    file (``--json x --csv x``), an output that is one of the inputs, or an output inside a
    directory the command keeps for itself (a grid store, a run directory). ``None`` entries (an
    output not asked for) are skipped. Checked before any work, so that no output overwrites
    another, an input or a store's own file."""
    outs = [(label, Path(p)) for label, p in outputs if p is not None]
    for i, (la, a) in enumerate(outs):
        for lb, b in outs[:i]:
            if _same(a, b):
                return f"{la} and {lb} are the same file ({str(a)!r}): give each output its own path"
        for lb, b in ((lb, Path(b)) for lb, b in inputs if b is not None):
            if _same(a, b):
                return f"{la} {str(a)!r} is the input {lb}: it would be overwritten"
        for lb, d in ((lb, Path(d)) for lb, d in owned_dirs if d is not None):
            if _inside(a, d):
                return f"{la} {str(a)!r} is inside {lb} {str(d)!r}, which the command keeps for its own files"
    return None


def check_outputs(outputs: Sequence[tuple[str, str | Path | None]],
                  inputs: Sequence[tuple[str, str | Path | None]] = (),
                  owned_dirs: Sequence[tuple[str, str | Path | None]] = ()) -> None:
    """ValueError with :func:`output_conflict`'s phrase, if there is one."""
    problem = output_conflict(outputs, inputs, owned_dirs)
    if problem is not None:
        raise ValueError(problem)


# --------------------------------------------------------------------------- text tables
CSV_MAX_BYTES = 100 * 1024 * 1024
"""Largest CSV read (100 MB: a 1 kHz trial of 10 columns for hours)."""

CSV_MAX_LINE_BYTES = 64 * 1024
"""Longest CSV line (64 kB): a row of a trial is well under 1 kB; a longer one is not such a table."""

CSV_MAX_FIELDS = 1000
"""Most fields of a CSV line."""


def check_csv_input(path: str | Path, label: str, max_bytes: int = CSV_MAX_BYTES,
                    max_line_bytes: int = CSV_MAX_LINE_BYTES, max_fields: int = CSV_MAX_FIELDS,
                    unique_header: bool = True) -> bytes:
    """The bytes of a CSV input (:func:`read_input_file`), after checking every line's length and
    field count (a 6 MB line of 3 M fields is refused at once, before a parser spends minutes on
    it) and, with ``unique_header``, that no column name of the first line is given twice (a parser
    would silently use one of them); ValueError naming the file, the line and the limit."""
    data = read_input_file(path, label, max_bytes)
    if b"\r" in data and b"\n" not in data:
        raise ValueError(f"{label} {str(path)!r}: its lines end in CR alone (classic Mac OS line ends), which a CSV "
                         "reader does not take; save it with LF or CR LF line ends")
    if unique_header:
        head = data.split(b"\n", 1)[0][:max_line_bytes + 1].decode("utf-8", errors="replace")
        names = [c.strip().strip('"').strip() for c in head.split(",")]
        dup = sorted({c for c in names if c and names.count(c) > 1})
        if dup:
            raise ValueError(f"{label} {str(path)!r}: column(s) {', '.join(map(repr, dup))} appear more than once "
                             "in the header")
    check_lines(data, label, path, max_fields, max_line_bytes=max_line_bytes)
    return data


def check_lines(data: bytes, label: str, path: str | Path, max_fields: int, *, sep: bytes | None = b",",
                max_line_bytes: int | None = None, skip_lines: int = 0, why: str = "") -> None:
    """The per-line limits of a text table: ValueError naming the file and the first line (from 1)
    longer than ``max_line_bytes`` (None: no limit) or with more than ``max_fields`` fields
    separated by ``sep`` (None: runs of whitespace), the first ``skip_lines`` lines not counted.
    With ``why`` (what the limit is, e.g. the header's column count) the message gives the line's
    field count and ``why``, and empty fields at a line's end are not counted (a trailing
    separator drops no value). Lines end at LF, or at CR in a file without LF."""
    start, n = 0, 1
    size = len(data)
    nl = b"\n" if b"\n" in data else b"\r"
    while start < size:
        end = data.find(nl, start)
        end = size if end < 0 else end
        if n > skip_lines:
            if max_line_bytes is not None and end - start > max_line_bytes:
                raise ValueError(f"{label} {str(path)!r}: line {n} is {end - start} bytes, more than the "
                                 f"{max_line_bytes} allowed")
            if not why:
                count = data.count(sep, start, end) + 1 if sep is not None else len(data[start:end].split())
            else:
                line = data[start:end].rstrip(b" \t\r" + (sep or b""))
                count = line.count(sep) + 1 if sep is not None else len(line.split())
            if count > max_fields:
                raise ValueError(f"{label} {str(path)!r}: line {n} has more than {max_fields} fields"
                                 + (f" ({count}: {why})" if why else ""))
        start, n = end + 1, n + 1
