"""Treadmill trials in: the CSV format, its checks, and the columns the pipeline needs.

One row per sample, uniformly sampled at >= 200 Hz, columns (extra ones ignored)
``time_s, grf_x_n, grf_y_n, cop_x_m, cog_x_m, cog_y_m`` (s, N, N, m, m, m): the ground reaction
force on the runner (x forward, y up), the centre of pressure along the belt and the centre of
gravity, in the treadmill (laboratory) frame, y = 0 on the belt (:mod:`slip_env.identify.synthetic`
documents the frame and writes such trials from the simulator).
"""

from __future__ import annotations

import difflib
from pathlib import Path

import numpy as np

from ..checks import range_text
from .config import DEFAULT_CONFIG, IdentificationError, IdentifyConfig

REQUIRED_COLUMNS = ("time_s", "grf_x_n", "grf_y_n", "cop_x_m", "cog_x_m", "cog_y_m")
"""CSV columns the pipeline needs (others are ignored)."""

MIN_RATE_HZ = 200.0
"""Lowest accepted sampling rate (Hz; the paper's motion capture ran at 200 Hz, section 4.1)."""

COLUMN_RANGES: dict[str, tuple[float, float, bool, str]] = {
    "time_s": (-1e6, 1e6, True, "s"),
    "grf_x_n": (-1e5, 1e5, True, "N"),
    "grf_y_n": (-1e5, 1e5, True, "N"),
    "cop_x_m": (-1e4, 1e4, True, "m"),
    "cog_x_m": (-1e4, 1e4, True, "m"),
    "cog_y_m": (0.0, 5.0, False, "m"),
}
"""Physically possible values of each column: (low, high, low inclusive, unit); high is inclusive.
Generous (a force of 100 kN, 10 km along the belt, a COG up to 5 m above it) but they catch a
wrong unit (positions in mm) and values whose products overflow (the fit would be noise)."""


def _check_quoted_rows(raw: bytes, path: str | Path) -> None:
    """:func:`slip_env.files.check_lines`' rule for a CSV with quoted cells: ValueError naming the
    first row with more fields than the header (empty fields at a row's end not counted), the
    fields counted by Python's CSV reader, so a comma inside quotes is no separator."""
    import csv
    import io

    rows = csv.reader(io.StringIO(raw.decode("utf-8", errors="replace"), newline=""))
    header = next(rows, [])
    n_header = len(header)
    for row in rows:
        while row and row[-1].strip() == "":
            row = row[:-1]
        if len(row) > n_header:
            raise ValueError(f"--csv {str(path)!r}: line {rows.line_num} has more than {n_header} fields ({len(row)}: "
                             f"the header names {n_header} columns; a row may not have more)")


def read_trial(path: str | Path) -> dict[str, np.ndarray]:
    """Read a trial CSV into float64 arrays keyed by :data:`REQUIRED_COLUMNS` (validated by
    :func:`validate_trial`). Raises :class:`IdentificationError`."""
    import pandas as pd

    from ..files import check_csv_input, check_lines

    try:
        raw = check_csv_input(path, "--csv")  # bounded: size, line length and field count, before pandas
        if b'"' in raw:  # quoted cells may hold commas: count the fields as a CSV reader does
            _check_quoted_rows(raw, path)
        else:
            n_header = raw.split(b"\n", 1)[0].count(b",") + 1  # a longer row would shift its values into an index
            check_lines(raw, "--csv", path, n_header, skip_lines=1,
                        why=f"the header names {n_header} columns; a row may not have more")
    except ValueError as e:
        raise IdentificationError(str(e)) from None
    path = Path(path)
    try:
        df = pd.read_csv(path)
    except Exception as e:  # pandas raises several kinds (EmptyDataError, ParserError, ...)
        raise IdentificationError(f"--csv: cannot read {str(path)!r} as CSV: {str(e).splitlines()[0]}") from None
    cols = [str(c).strip() for c in df.columns]
    df.columns = cols
    missing = [c for c in REQUIRED_COLUMNS if c not in cols]
    if missing:
        hints = []
        unused = [c for c in cols if c not in REQUIRED_COLUMNS]
        for m in missing:
            close = difflib.get_close_matches(m, unused, n=1, cutoff=0.6)
            hints.append(f"{m} (found {close[0]!r}?)" if close else m)
        raise IdentificationError(f"CSV is missing column(s) {', '.join(hints)}; need {', '.join(REQUIRED_COLUMNS)}")
    data = {}
    for c in REQUIRED_COLUMNS:
        v = pd.to_numeric(df[c], errors="coerce").to_numpy(dtype=np.float64)
        data[c] = v
    validate_trial(data)
    return data


def validate_trial(data: dict[str, np.ndarray], config: IdentifyConfig = DEFAULT_CONFIG) -> float:
    """Check columns, finiteness and uniform increasing time; return the sampling rate (Hz)."""
    for c in REQUIRED_COLUMNS:
        if c not in data:
            raise IdentificationError(f"trial is missing column {c}")
    n = len(data["time_s"])
    if n < 3:
        raise IdentificationError(f"trial has {n} samples; need a few seconds of running")
    for c in REQUIRED_COLUMNS:
        v = np.asarray(data[c], dtype=np.float64)
        if v.shape != (n,):
            raise IdentificationError(f"column {c} has {v.size} samples, time_s has {n}")
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise IdentificationError(f"column {c} has {bad.size} NaN/non-numeric/infinite sample(s), "
                                      f"first at data row {bad[0] + 1}")
        lo, hi, lo_inc, unit = COLUMN_RANGES[c]
        out = np.flatnonzero(~(((v >= lo) if lo_inc else (v > lo)) & (v <= hi)))
        if out.size:
            i = int(out[0])
            raise IdentificationError(f"column {c} must be in {range_text(lo, hi, lo_inc)} {unit}, got {v[i]:.6g} at "
                                      f"data row {i + 1} ({out.size} sample(s) outside; SI units: m, N, s)")
    dt = np.diff(np.asarray(data["time_s"], dtype=np.float64))
    if np.any(dt <= 0.0):
        i = int(np.flatnonzero(dt <= 0.0)[0])
        raise IdentificationError(f"time_s is not strictly increasing (data row {i + 2}: "
                                  f"{float(data['time_s'][i + 1])!r} after {float(data['time_s'][i])!r})")  # (plain numbers, not numpy's repr)
    med = float(np.median(dt))
    dev = np.abs(dt - med)
    if dev.max() > config.time_jitter * med:
        i = int(np.argmax(dev))
        raise IdentificationError(f"time_s is not uniformly sampled: interval {dt[i]:.6g} s at data row {i + 2} "
                                  f"vs median {med:.6g} s (allowed +-{100 * config.time_jitter:g} %)")
    rate = 1.0 / med
    if rate < MIN_RATE_HZ:
        raise IdentificationError(f"sampling rate {rate:.4g} Hz is below {MIN_RATE_HZ:g} Hz")
    if config.cutoff_hz >= 0.5 * rate:
        raise IdentificationError(f"cutoff {config.cutoff_hz:g} Hz must be below the Nyquist frequency {0.5 * rate:g} Hz")
    return rate
