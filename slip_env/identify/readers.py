"""Readers of the files labs record: forces (GRF and COP) and markers, each into one internal type.

The internal type is :class:`TimeSeries` (after Kinetics Toolkit's ``TimeSeries``: a time vector
and named data channels, each with a unit). Every reader returns one, in SI units and in the
project's axes (x forward along the belt, y up, z to the side, right-handed):

* a **forces** series has the channels ``force`` (N, shape (n, 3), the ground reaction force on
  the runner) and ``cop`` (m, (n, 3), the centre of pressure), and optionally ``cog`` (m, (n, 3))
  when the file carries centre-of-gravity columns;
* a **markers** series has one channel per marker (m, (n, 3)); NaN where a marker was not seen.

Formats (:func:`read_forces`, :func:`read_markers` pick the reader from the file name and header):

=====================  ======================================================================
file                   reader
=====================  ======================================================================
Fukuchi et al. 2017    ``*forces.txt`` (header ``Time Fx Fy Fz COPx COPy COPz Ty``, tab-separated,
                       ``Time`` = frame number at 300 Hz, forces in N, COP in mm, y up) and
                       ``*markers.txt`` / ``*static.txt`` (``Time`` in s, then ``NAMEX NAMEY NAMEZ``
                       in mm), recognised from their headers (:data:`FUKUCHI_FORCE_COLUMNS`).
delimited text         any delimiter (tab, comma, semicolon or spaces) with a column map
                       (:func:`parse_column_map`): ``time=Time:frame@1000,grf_x=Fx:N,grf_y=Fz:N,
                       cop_x=CoPx:mm``; markers as ``NAMEX NAMEY NAMEZ`` (or ``NAME_X``, ``NAME.X``,
                       ``NAME:X``) after a time column, map ``time=Time:s,unit=mm``.
OpenSim ``.mot``       GRF "storage" file: header up to ``endheader``, columns ``*_vx *_vy *_vz``
                       (N) and ``*_px *_py *_pz`` (m); several plates are summed, the COP
                       weighted by vertical force. OpenSim's axes: y up.
OpenSim ``.trc``       marker file: ``Units`` (mm or m) and ``DataRate`` from its header.
C3D ``.c3d``           through ``ezc3d`` (optional extra ``sliprun[c3d]``;
                       :mod:`slip_env.identify.readers_c3d`): POINT markers with
                       ``POINT:UNITS``; forces from the FORCE_PLATFORM parameters (ezc3d's
                       platform extraction, summed over plates). C3D labs often have z up: give
                       ``axes="+y,+z"`` (forward, up).
=====================  ======================================================================

``axes`` (forward, up) names the file's forward and up axes, e.g. ``"+x,+y"`` (the default: the
Fukuchi data, OpenSim) or ``"-y,+z"``; the lateral axis makes the frame right-handed.

Every file is bounded (:data:`MAX_INPUT_BYTES`, :data:`MAX_DURATION_S`) and checked before use;
errors are :class:`~slip_env.identify.config.IdentificationError` with one line naming the file,
the column and the unit.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from .config import IdentificationError

DEFAULT_AXES = "+x,+y"
"""The files' forward and up axes unless given: Fukuchi et al. 2017's and OpenSim's (x forward, y up)."""

MAX_INPUT_BYTES = 256 * 1024 * 1024
"""Largest input file read (bytes): 256 MiB, 70x a 30 s Fukuchi marker file (3.4 MB)."""
MAX_DURATION_S = 3600.0
"""Longest recording read (s)."""
MAX_RATE_HZ = 100_000.0
"""Highest sampling rate accepted (Hz)."""
MAX_FORCE_N = 1e5
"""Largest ground reaction force component accepted (N): ~100 body weights."""
MAX_COP_M = 100.0
"""Largest centre-of-pressure coordinate accepted (m): a laboratory is smaller; a COP in mm read
as m (a Fukuchi COP of 200-800 mm) lands beyond it."""

FUKUCHI_FORCE_COLUMNS = ("Time", "Fx", "Fy", "Fz", "COPx", "COPy", "COPz", "Ty")
"""Header of a Fukuchi et al. 2017 forces file (PeerJ 5:e3298; README of the data set)."""
FUKUCHI_FORCE_RATE_HZ = 300.0
"""Force sampling rate of the Fukuchi et al. 2017 treadmill (the article: 300 Hz); ``Time`` is the
frame number, t = (Time - 1) / 300 s."""

LENGTH_UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}
FORCE_UNITS = {"N": 1.0, "kN": 1e3}
TIME_UNITS = {"s": 1.0, "ms": 1e-3}

CLOCK_JITTER = 0.1
"""Allowed deviation of a sample time from the regular clock, as a fraction of the interval: a
file printing time to 1 ms at 150 Hz (the Fukuchi marker files) is off by up to 7.5 %."""


@dataclass(frozen=True)
class TimeSeries:
    """A recording: ``time`` (s, uniform, from the file's regular clock), named ``data`` channels
    (arrays with ``time.size`` rows) and their ``units``; ``source`` names the file."""

    time: np.ndarray
    data: dict[str, np.ndarray]
    units: dict[str, str]
    source: str
    rate_hz: float
    meta: dict[str, str] = field(default_factory=dict)

    @property
    def n(self) -> int:
        return int(self.time.size)

    @property
    def duration_s(self) -> float:
        return float(self.time[-1] - self.time[0]) if self.n else 0.0


# --------------------------------------------------------------------------- helpers
def check_file(path: str | Path, label: str) -> Path:
    """The path, if it is a readable file within :data:`MAX_INPUT_BYTES`."""
    from ..files import check_input_file

    try:  # (the words of every input file: a FIFO or a directory is not a regular file, '' an empty name)
        size = check_input_file(path, label, MAX_INPUT_BYTES)
    except ValueError as e:
        raise IdentificationError(str(e)) from None
    p = Path(path)
    if size == 0:
        raise IdentificationError(f"{label}: file {str(p)!r} is empty")
    return p


def _first_lines(p: Path, label: str, n: int = 60) -> list[str]:
    lines = []
    try:
        with open(p, "r", encoding="utf-8", errors="replace", newline="") as fh:
            for _ in range(n):
                line = fh.readline(1 << 20)
                if not line:
                    break
                lines.append(line.rstrip("\r\n"))
    except OSError as e:
        raise IdentificationError(f"{label}: cannot read {str(p)!r}: {e.strerror or e}") from None
    if lines and lines[0].startswith("\ufeff"):  # a UTF-8 byte-order mark, as spreadsheets save CSV
        lines[0] = lines[0][1:]
    return lines


def _delimiter(header: str) -> str:
    for d in ("\t", ",", ";"):
        if d in header:
            return d
    return r"\s+"


def _split(header: str, sep: str) -> list[str]:
    """The header's column names, without the double quotes a spreadsheet may put around each; empty
    names after the last one (a separator at the line's end, as a spreadsheet may save it) are no
    columns."""
    cells = [c.strip() for c in (re.split(sep, header.strip()) if sep == r"\s+" else header.split(sep))]
    cells = [c[1:-1].strip() if len(c) >= 2 and c[0] == c[-1] == '"' else c for c in cells]
    while len(cells) > 1 and cells[-1] == "":
        cells.pop()
    return cells


EMPTY_CELLS = ("", "nan", "NaN", "NA")
"""Cells read as a missing value (NaN: a marker not seen). Fukuchi 2017's markers files write ``NaN``;
the fast path of :func:`_read_numeric` takes them too, so such a file is parsed once, not twice."""


def _read_numeric(p: Path, label: str, skiprows: int, sep: str, names: Sequence[str]) -> np.ndarray:
    """The numeric table after ``skiprows`` lines, as float64 (n, len(names)); a cell that is not a
    number is an error naming its row and column (an empty cell is NaN: a marker not seen)."""
    import pandas as pd

    from ..files import check_lines, read_input_file

    try:  # a row with more fields than the header: pandas would drop the values beyond it
        check_lines(read_input_file(p, label, MAX_INPUT_BYTES), label, p, len(names),
                    sep=None if sep == r"\s+" else sep.encode(), skip_lines=skiprows,
                    why=f"the table has {len(names)} columns; a value beyond them would be dropped")
    except ValueError as e:
        raise IdentificationError(str(e)) from None
    engine = "c" if sep != r"\s+" else "python"
    try:  # fast path: every cell a number or one of EMPTY_CELLS (the slow path's empties, unstripped)
        fast = pd.read_csv(p, sep=sep, skiprows=skiprows, header=None, names=list(names), engine=engine,
                           dtype=np.float64, skip_blank_lines=True, index_col=False, na_values=list(EMPTY_CELLS),
                           keep_default_na=False)
        v = fast.to_numpy(dtype=np.float64)
        if len(fast) >= 3 and not np.any(np.isinf(v)):
            return v
    except (ValueError, TypeError):
        pass  # a cell is not a number: the slow path names it
    except Exception as e:
        raise IdentificationError(f"{label}: cannot read {str(p)!r}: {str(e).splitlines()[0]}") from None
    try:
        df = pd.read_csv(p, sep=sep, skiprows=skiprows, header=None, names=list(names), engine=engine,
                         dtype=str, keep_default_na=False, skip_blank_lines=True, index_col=False)
    except Exception as e:  # pandas raises several kinds
        raise IdentificationError(f"{label}: cannot read {str(p)!r}: {str(e).splitlines()[0]}") from None
    if len(df) < 3:
        raise IdentificationError(f"{label}: {str(p)!r} has {len(df)} data row(s); need a few seconds")
    out = np.empty((len(df), len(names)))
    for j, c in enumerate(names):
        s = df[c].astype(str).str.strip()
        empty = s.isin(EMPTY_CELLS)
        v = pd.to_numeric(s.where(~empty, "nan"), errors="coerce").to_numpy(dtype=np.float64)
        bad = np.flatnonzero(np.isnan(v) & ~empty.to_numpy())
        if bad.size:
            raise IdentificationError(f"{label}: {str(p)!r} column {c!r} row {skiprows + bad[0] + 1}: "
                                      f"{df[c].iloc[bad[0]]!r} is not a number")
        if np.any(np.isinf(v)):
            i = int(np.flatnonzero(np.isinf(v))[0])
            raise IdentificationError(f"{label}: {str(p)!r} column {c!r} row {skiprows + i + 1} is infinite")
        out[:, j] = v
    return out


def regular_clock(t: np.ndarray, label: str, column: str, jitter: float = CLOCK_JITTER) -> tuple[np.ndarray, float]:
    """The regular clock ``t0 + i / rate`` of sample times ``t`` (s) and its rate (Hz): the times
    must be finite, increasing and within ``jitter`` of an interval of that clock."""
    n = t.size
    if not np.all(np.isfinite(t)):
        i = int(np.flatnonzero(~np.isfinite(t))[0])
        raise IdentificationError(f"{label}: time column {column!r} is empty or not finite at data row {i + 1}")
    span = float(t[-1] - t[0])
    if not span > 0:
        raise IdentificationError(f"{label}: time column {column!r} does not increase ({t[0]:g} to {t[-1]:g} s)")
    if span > MAX_DURATION_S:
        raise IdentificationError(f"{label}: recording lasts {span:.0f} s; at most {MAX_DURATION_S:g} s is read "
                                  f"(is {column!r} in the unit given?)")
    i = np.arange(n)
    slope, t0 = np.polyfit(i, t, 1)  # least squares: rounded times (1 ms at 150 Hz) average out
    rate = 1.0 / slope
    if rate > MAX_RATE_HZ:
        raise IdentificationError(f"{label}: sampling rate {rate:.4g} Hz from {column!r} is above "
                                  f"{MAX_RATE_HZ:g} Hz (is {column!r} in the unit given?)")
    clock = t0 + i / rate
    dev = np.abs(t - clock) * rate
    if dev.max() > jitter:
        i = int(np.argmax(dev))
        raise IdentificationError(f"{label}: time column {column!r} is not uniformly sampled: row {i + 1} is "
                                  f"{t[i]:.6g} s, the regular clock at {rate:.6g} Hz says {clock[i]:.6g} s "
                                  f"(allowed +-{100 * jitter:g} % of an interval)")
    return clock, rate


def parse_axes(axes: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit vectors (in the file's frame) of the project's x (forward), y (up) and z (lateral)
    from ``"+x,+y"``-style text (forward, up)."""
    m = re.fullmatch(r"\s*([+-])([xyzXYZ])\s*,\s*([+-])([xyzXYZ])\s*", axes or "")
    if not m or m.group(2).lower() == m.group(4).lower():
        raise IdentificationError(f"--axes must be 'FORWARD,UP': two different axes, each with its sign (+x, -x, +y, "
                                  f"-y, +z or -z), e.g. '+x,+y' or '-y,+z'; got {axes!r}")
    def unit(sign: str, ax: str) -> np.ndarray:
        e = np.zeros(3)
        e["xyz".index(ax.lower())] = -1.0 if sign == "-" else 1.0
        return e
    ex, ey = unit(m.group(1), m.group(2)), unit(m.group(3), m.group(4))
    return ex, ey, np.cross(ex, ey)


def to_project_axes(v: np.ndarray, axes: str) -> np.ndarray:
    """(n, 3) vectors in the file's frame -> the project's axes (x forward, y up, z lateral)."""
    ex, ey, ez = parse_axes(axes)
    return np.stack([v @ ex, v @ ey, v @ ez], axis=1)


# --------------------------------------------------------------------------- column maps
COLUMN_MAP_KEYS = {"time": "time", "grf_x": "force", "grf_y": "force", "grf_z": "force", "cop_x": "length",
                   "cop_y": "length", "cop_z": "length", "cog_x": "length", "cog_y": "length", "cog_z": "length"}
"""Channels of a forces column map and the kind of unit each takes."""


def parse_column_map(spec: str, label: str, markers: bool = False) -> dict[str, tuple[str, str]]:
    """``"time=Time:frame@300,grf_x=Fx:N,grf_y=Fy:N,cop_x=COPx:mm"`` -> {channel: (column, unit)}.

    Forces maps need ``time``, ``grf_x``, ``grf_y`` and ``cop_x`` (``grf_z``, ``cop_y``, ``cop_z``,
    ``cog_x``, ``cog_y``, ``cog_z`` optional); marker maps ``time`` and ``unit`` (mm, cm or m: the
    marker coordinates), e.g. ``"time=Time:s,unit=mm"``. Time units: ``s``, ``ms`` or
    ``frame@RATE`` (frame numbers at RATE Hz); lengths ``m``, ``cm``, ``mm``; forces ``N``, ``kN``.
    The axes named here are the file's (see ``axes``)."""
    out: dict[str, tuple[str, str]] = {}
    for item in filter(None, (s.strip() for s in (spec or "").split(","))):
        key, eq, rest = item.partition("=")
        key = key.strip()
        if not eq:
            raise IdentificationError(f"{label}: column map item {item!r} is not CHANNEL=COLUMN:UNIT")
        if key in out:  # (a second mapping would silently replace the first)
            raise IdentificationError(f"{label}: the column map gives {key!r} twice; give each channel once")
        if markers:
            if key == "unit":
                if rest.strip() not in LENGTH_UNITS:
                    raise IdentificationError(f"{label}: marker unit must be one of {', '.join(LENGTH_UNITS)}; "
                                              f"got {rest.strip()!r}")
                out["unit"] = ("", rest.strip())
                continue
            if key != "time":
                raise IdentificationError(f"{label}: a marker column map takes time=COLUMN:UNIT and unit=mm|cm|m; "
                                          f"got {key!r}")
        elif key not in COLUMN_MAP_KEYS:
            raise IdentificationError(f"{label}: unknown channel {key!r} in the column map; one of "
                                      f"{', '.join(COLUMN_MAP_KEYS)}")
        col, colon, unit = rest.rpartition(":")
        if not colon or not col.strip():
            raise IdentificationError(f"{label}: column map item {item!r} needs a unit: {key}=COLUMN:UNIT")
        unit = unit.strip()
        kind = "time" if key == "time" else COLUMN_MAP_KEYS[key]
        allowed = {"time": list(TIME_UNITS) + ["frame@RATE"], "force": list(FORCE_UNITS),
                   "length": list(LENGTH_UNITS)}[kind]
        ok = (unit in TIME_UNITS or re.fullmatch(r"frame@[0-9.]+", unit)) if kind == "time" else unit in allowed
        if not ok:
            raise IdentificationError(f"{label}: unit {unit!r} of {key} is not one of {', '.join(allowed)}")
        out[key] = (col.strip(), unit)
    need = ("time", "unit") if markers else ("time", "grf_x", "grf_y", "cop_x")
    missing = [k for k in need if k not in out]
    if missing:
        raise IdentificationError(f"{label}: column map lacks {', '.join(missing)} (got {spec!r})")
    return out


def _time_seconds(v: np.ndarray, unit: str, label: str, column: str) -> tuple[np.ndarray, float | None]:
    """Seconds from a time column; frame numbers at RATE Hz give (frame - first frame) / RATE."""
    if unit.startswith("frame@"):
        try:
            rate = float(unit.split("@", 1)[1])
        except ValueError:
            rate = math.nan
        if not (math.isfinite(rate) and 0 < rate <= MAX_RATE_HZ):
            raise IdentificationError(f"{label}: frame rate in {unit!r} must be in (0, {MAX_RATE_HZ:g}] Hz")
        if not np.all(np.isfinite(v)):
            raise IdentificationError(f"{label}: frame column {column!r} has empty cells")
        if np.any(np.abs(v - np.round(v)) > 1e-6) or np.any(np.diff(v) != 1):
            i = int(np.flatnonzero((np.abs(np.diff(v) - 1) > 1e-9))[0]) + 1 if np.any(np.diff(v) != 1) else 0
            raise IdentificationError(f"{label}: frame column {column!r} must count 1 by 1 (row {i + 1}: {v[i]:g})")
        return (v - v[0]) / rate, rate
    return v * TIME_UNITS[unit], None


def _forces_series(path: Path, label: str, t: np.ndarray, force: np.ndarray, cop: np.ndarray, axes: str,
                   time_col: str, meta: dict[str, str], cog: np.ndarray | None = None,
                   rate: float | None = None) -> TimeSeries:
    clock, r = regular_clock(t, label, time_col)
    if rate is not None:  # frame numbers: the clock is exact
        clock, r = t[0] + np.arange(t.size) / rate, rate
    for name, v, lim, unit in (("force", force, MAX_FORCE_N, "N"), ("cop", cop, MAX_COP_M, "m")):
        bad = np.flatnonzero(~np.all(np.isfinite(v), axis=1))
        if bad.size:
            raise IdentificationError(f"{label}: {str(path)!r} {name} is empty or not finite at data row {bad[0] + 1}")
        big = np.flatnonzero(np.any(np.abs(v) > lim, axis=1))
        if big.size:
            raise IdentificationError(f"{label}: {str(path)!r} {name} {np.abs(v[big[0]]).max():.6g} {unit} at data row "
                                      f"{big[0] + 1} is beyond {lim:g} {unit} (check the unit in the column map)")
    data = {"force": to_project_axes(force, axes), "cop": to_project_axes(cop, axes)}
    units = {"force": "N", "cop": "m"}
    if cog is not None:
        data["cog"] = to_project_axes(cog, axes)
        units["cog"] = "m"
    return TimeSeries(time=clock, data=data, units=units, source=str(path), rate_hz=r, meta=meta)


# --------------------------------------------------------------------------- forces
def read_delimited_forces(path: str | Path, column_map: str | dict, axes: str = DEFAULT_AXES,
                          label: str = "--grf") -> TimeSeries:
    """Forces from delimited text with a column map (:func:`parse_column_map`)."""
    p = check_file(path, label)
    cmap = parse_column_map(column_map, label) if isinstance(column_map, str) else column_map
    lines = _first_lines(p, label, 1)
    if not lines:
        raise IdentificationError(f"{label}: {str(p)!r} has no header row")
    sep = _delimiter(lines[0])
    header = _split(lines[0], sep)
    missing = [c for c, _ in cmap.values() if c and c not in header]
    if missing:
        raise IdentificationError(f"{label}: {str(p)!r} has no column {missing[0]!r} (header: "
                                  f"{', '.join(header[:12])}{', ...' if len(header) > 12 else ''})")
    dupl = sorted({c for c in header if header.count(c) > 1})
    if dupl:
        raise IdentificationError(f"{label}: {str(p)!r} has column {dupl[0]!r} more than once")
    table = _read_numeric(p, label, 1, sep, header)
    col = {c: table[:, j] for j, c in enumerate(header)}

    def chan(key: str, default: float = 0.0) -> np.ndarray:
        if key not in cmap:
            return np.full(table.shape[0], default)
        c, unit = cmap[key]
        scale = FORCE_UNITS[unit] if key.startswith("grf") else LENGTH_UNITS[unit]
        return col[c] * scale

    tcol, tunit = cmap["time"]
    t, rate = _time_seconds(col[tcol], tunit, label, tcol)
    # the map names the file's axes x, y, z; a channel not given is 0
    force = np.stack([chan("grf_x"), chan("grf_y"), chan("grf_z")], axis=1)
    cop = np.stack([chan("cop_x"), chan("cop_y"), chan("cop_z")], axis=1)
    cog = None
    if "cog_x" in cmap or "cog_y" in cmap:
        cog = np.stack([chan("cog_x", math.nan), chan("cog_y", math.nan), chan("cog_z")], axis=1)
    units = ", ".join(f"{k}={c}:{u}" for k, (c, u) in cmap.items())
    return _forces_series(p, label, t, force, cop, axes, tcol, {"layout": "delimited", "column_map": units}, cog, rate)


def is_fukuchi_forces(header: Sequence[str]) -> bool:
    return tuple(header) == FUKUCHI_FORCE_COLUMNS


def read_fukuchi_forces(path: str | Path, label: str = "--grf") -> TimeSeries:
    """A Fukuchi et al. 2017 forces file (layout in the module docstring; y up, x forward)."""
    cmap = {"time": ("Time", f"frame@{FUKUCHI_FORCE_RATE_HZ:g}"), "grf_x": ("Fx", "N"), "grf_y": ("Fy", "N"),
            "grf_z": ("Fz", "N"), "cop_x": ("COPx", "mm"), "cop_y": ("COPy", "mm"), "cop_z": ("COPz", "mm")}
    ts = read_delimited_forces(path, cmap, DEFAULT_AXES, label)
    return TimeSeries(ts.time, ts.data, ts.units, ts.source, ts.rate_hz,
                      {"layout": "Fukuchi et al. 2017 forces (frame numbers at 300 Hz, N, COP in mm)"})


def _mot_header(p: Path, label: str) -> tuple[int, list[str]]:
    lines = _first_lines(p, label, 200)
    for i, line in enumerate(lines):
        if line.strip().lower() == "endheader":
            if i + 1 >= len(lines):
                break
            return i + 2, _split(lines[i + 1], _delimiter(lines[i + 1]))
    raise IdentificationError(f"{label}: {str(p)!r} is not an OpenSim .mot file (no 'endheader' line "
                              "in its first 200 lines)")


def read_mot(path: str | Path, axes: str = DEFAULT_AXES, label: str = "--grf") -> TimeSeries:
    """An OpenSim ``.mot`` GRF file: every plate ``P_vx P_vy P_vz`` (N) and ``P_px P_py P_pz`` (m) is
    summed; the COP of the sum is weighted by the vertical (``axes`` up) force of each plate."""
    p = check_file(path, label)
    skip, header = _mot_header(p, label)
    if "time" not in header:
        raise IdentificationError(f"{label}: {str(p)!r} has no 'time' column after 'endheader'")
    prefixes = sorted({c[:-3] for c in header if c.endswith("_vx")} & {c[:-3] for c in header if c.endswith("_px")})
    need = [f"{q}_{s}" for q in prefixes for s in ("vx", "vy", "vz", "px", "py", "pz")]
    missing = [c for c in need if c not in header]
    if not prefixes or missing:
        raise IdentificationError(f"{label}: {str(p)!r} has no complete force plate (columns *_vx *_vy *_vz "
                                  f"*_px *_py *_pz){': missing ' + missing[0] if missing else ''}")
    table = _read_numeric(p, label, skip, r"\s+", header)
    col = {c: table[:, j] for j, c in enumerate(header)}
    _, ey, _ = parse_axes(axes)
    force = np.zeros((table.shape[0], 3))
    moment = np.zeros((table.shape[0], 3))
    w = np.zeros(table.shape[0])
    for q in prefixes:
        f = np.stack([col[f"{q}_v{a}"] for a in "xyz"], axis=1)
        c = np.stack([col[f"{q}_p{a}"] for a in "xyz"], axis=1)
        fv = np.clip(f @ ey, 0.0, None)
        force += f
        moment += c * fv[:, None]
        w += fv
    cop = np.where(w[:, None] > 0, moment / np.where(w > 0, w, 1.0)[:, None], 0.0)
    return _forces_series(p, label, col["time"], force, cop, axes, "time",
                          {"layout": f"OpenSim .mot ({len(prefixes)} plate(s): {', '.join(prefixes)})"})


def read_forces(path: str | Path, column_map: str | None = None, axes: str = DEFAULT_AXES,
                label: str = "--grf") -> TimeSeries:
    """Forces from any supported file (module docstring): by suffix (``.mot``, ``.c3d``), else by
    header (Fukuchi 2017), else through ``column_map``."""
    p = check_file(path, label)
    suffix = p.suffix.lower()
    by_suffix = {".mot": read_mot, ".c3d": _c3d("read_c3d_forces")}
    if suffix in by_suffix:
        return by_suffix[suffix](p, axes, label)
    if column_map:
        return read_delimited_forces(p, column_map, axes, label)
    lines = _first_lines(p, label, 1)
    header = _split(lines[0], _delimiter(lines[0])) if lines else []
    if is_fukuchi_forces(header):
        return read_fukuchi_forces(p, label)
    raise IdentificationError(f"{label}: {str(p)!r}: layout not recognised (header {', '.join(header[:8])}); "
                              "give a column map (--grf-map 'time=COL:s,grf_x=COL:N,grf_y=COL:N,cop_x=COL:mm')")


# --------------------------------------------------------------------------- markers
_TRIPLET = re.compile(r"^(.*?)[_.:]?([XYZxyz])$")


def _marker_triplets(header: Sequence[str], label: str, p: Path, skip: int = 1) -> list[tuple[str, list[int]]]:
    """Markers from column names ``NAMEX NAMEY NAMEZ`` (or with ``_ . :`` before the axis)."""
    out = []
    j = skip
    while j + 2 < len(header) + 0:
        names = [_TRIPLET.match(header[j + i]) for i in range(3)]
        if all(names) and len({m.group(1) for m in names}) == 1 and \
                [m.group(2).upper() for m in names] == ["X", "Y", "Z"]:
            out.append((names[0].group(1), [j, j + 1, j + 2]))
            j += 3
        else:
            raise IdentificationError(f"{label}: {str(p)!r} column {header[j]!r} (column {j + 1}) does not start a "
                                      "marker triplet NAMEX NAMEY NAMEZ")
    if j != len(header):
        raise IdentificationError(f"{label}: {str(p)!r} has {len(header) - j} column(s) after the last marker "
                                  "triplet")
    if not out:
        raise IdentificationError(f"{label}: {str(p)!r} has no marker columns (NAMEX NAMEY NAMEZ)")
    return out


def _markers_series(p: Path, label: str, t: np.ndarray, names: list[str], xyz: list[np.ndarray], scale: float,
                    axes: str, time_col: str, meta: dict[str, str], rate: float | None = None) -> TimeSeries:
    clock, r = regular_clock(t, label, time_col)
    if rate is not None:
        clock, r = t[0] + np.arange(t.size) / rate, rate
    data, units = {}, {}
    for name, v in zip(names, xyz):
        v = to_project_axes(v * scale, axes)
        big = np.flatnonzero(np.nan_to_num(np.abs(v)).max(axis=1) > 1e3)
        if big.size:
            raise IdentificationError(f"{label}: {str(p)!r} marker {name!r} is {np.nanmax(np.abs(v[big[0]])):.6g} m "
                                      f"from the origin at data row {big[0] + 1} (check the unit)")
        data[name] = v
        units[name] = "m"
    return TimeSeries(time=clock, data=data, units=units, source=str(p), rate_hz=r, meta=meta)


def read_marker_table(path: str | Path, column_map: str | dict | None = None, axes: str = DEFAULT_AXES,
                      label: str = "--markers") -> TimeSeries:
    """Markers from delimited text: a time column, then ``NAMEX NAMEY NAMEZ`` triplets. Without a
    column map the header must be the Fukuchi 2017 layout (``Time`` in s, mm)."""
    p = check_file(path, label)
    lines = _first_lines(p, label, 1)
    if not lines:
        raise IdentificationError(f"{label}: {str(p)!r} has no header row")
    sep = _delimiter(lines[0])
    header = _split(lines[0], sep)
    if column_map:
        cmap = parse_column_map(column_map, label, markers=True) if isinstance(column_map, str) else column_map
        tcol, tunit = cmap["time"]
        unit = cmap["unit"][1]
        layout = f"delimited markers (time={tcol}:{tunit}, {unit})"
    elif header and header[0] == "Time":
        tcol, tunit, unit = "Time", "s", "mm"
        layout = "Fukuchi et al. 2017 markers (Time in s, mm)"
    else:
        raise IdentificationError(f"{label}: {str(p)!r}: layout not recognised (first column {header[:1]}); "
                                  "give a column map (--markers-map 'time=COL:s,unit=mm')")
    if tcol not in header:
        raise IdentificationError(f"{label}: {str(p)!r} has no time column {tcol!r}")
    rest = [c for c in header if c != tcol]
    triplets = _marker_triplets(rest, label, p, skip=0)
    table = _read_numeric(p, label, 1, sep, header)
    col = {c: table[:, j] for j, c in enumerate(header)}
    t, rate = _time_seconds(col[tcol], tunit, label, tcol)
    names = [n for n, _ in triplets]
    xyz = [np.stack([col[rest[i]] for i in idx], axis=1) for _, idx in triplets]
    return _markers_series(p, label, t, names, xyz, LENGTH_UNITS[unit], axes, tcol, {"layout": layout}, rate)


def read_trc(path: str | Path, axes: str = DEFAULT_AXES, label: str = "--markers") -> TimeSeries:
    """An OpenSim ``.trc`` marker file (``DataRate`` and ``Units`` from its header; OpenSim: y up)."""
    p = check_file(path, label)
    lines = _first_lines(p, label, 6)
    if len(lines) < 6 or not lines[0].startswith("PathFileType"):
        raise IdentificationError(f"{label}: {str(p)!r} is not a .trc file (first line must start with PathFileType)")
    keys, vals = lines[1].split("\t"), lines[2].split("\t")
    info = {k.strip(): v.strip() for k, v in zip(keys, vals)}
    unit = info.get("Units", "")
    if unit not in LENGTH_UNITS:
        raise IdentificationError(f"{label}: {str(p)!r} Units {unit!r} is not one of {', '.join(LENGTH_UNITS)}")
    names_row = lines[3].split("\t")
    if len(names_row) < 3 or names_row[0].strip() != "Frame#" or names_row[1].strip().lower() != "time":
        raise IdentificationError(f"{label}: {str(p)!r} row 4 must start with Frame#, Time")
    names = [n.strip() for n in names_row[2:] if n.strip()]
    ncol = 2 + 3 * len(names)
    table = _read_numeric(p, label, 5, "\t", [f"c{j}" for j in range(ncol)])
    xyz = [table[:, 2 + 3 * i:5 + 3 * i] for i in range(len(names))]
    try:
        rate = float(info.get("DataRate", "nan"))
    except ValueError:
        rate = math.nan
    if not (math.isfinite(rate) and 0 < rate <= MAX_RATE_HZ):
        raise IdentificationError(f"{label}: {str(p)!r} DataRate {info.get('DataRate')!r} must be in (0, "
                                  f"{MAX_RATE_HZ:g}] Hz")
    ts = _markers_series(p, label, table[:, 1], names, xyz, LENGTH_UNITS[unit], axes, "Time",
                         {"layout": f"OpenSim .trc ({unit}, {rate:g} Hz)"})
    if abs(ts.rate_hz / rate - 1) > 0.01:
        raise IdentificationError(f"{label}: {str(p)!r} Time column runs at {ts.rate_hz:.6g} Hz, DataRate says {rate:g}")
    return ts


def read_markers(path: str | Path, column_map: str | None = None, axes: str = DEFAULT_AXES,
                 label: str = "--markers") -> TimeSeries:
    """Markers from any supported file (module docstring)."""
    p = check_file(path, label)
    suffix = p.suffix.lower()
    if suffix in (".trc", ".c3d"):
        return (read_trc if suffix == ".trc" else _c3d("read_c3d_markers"))(p, axes, label)
    return read_marker_table(p, column_map, axes, label)


def _c3d(name: str) -> Callable[[Path, str, str], TimeSeries]:
    """A reader of :mod:`slip_env.identify.readers_c3d`, imported when a C3D file is read."""
    def read(p: Path, axes: str, label: str) -> TimeSeries:
        from . import readers_c3d

        return getattr(readers_c3d, name)(p, axes, label)

    return read
