"""C3D readers through ezc3d (the optional extra ``sliprun[c3d]``): force platforms and POINT
markers, into the one :class:`~slip_env.identify.readers.TimeSeries` every reader feeds
(:mod:`slip_env.identify.readers` lists every format and its conventions)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .config import IdentificationError
from .readers import (DEFAULT_AXES, LENGTH_UNITS, TimeSeries, _forces_series, _markers_series, check_file,
                      parse_axes)


def read_c3d_forces(path: str | Path, axes: str = DEFAULT_AXES, label: str = "--grf") -> TimeSeries:
    """Forces of a C3D file's force platforms through ezc3d (optional extra ``sliprun[c3d]``),
    summed over plates, COP weighted by vertical force; ezc3d gives them in the file's point unit.

    Each plate's force is ezc3d's: its channels turned from the plate's frame (``CORNERS``) to the
    lab's, read as the ground reaction on the runner (as BTK and OpenSim read them too). The mean
    force of a trial is the runner's weight, upward: a mean force along another axis, or downward,
    is an error naming the axis (the file's up axis is not the one ``axes`` says)."""
    p = check_file(path, label)
    ez = _ezc3d(label)
    try:
        c = ez.c3d(str(p), extract_forceplat_data=True)
    except Exception as e:
        raise IdentificationError(f"{label}: cannot read {str(p)!r} as C3D: {str(e).splitlines()[0] if str(e) else e}") \
            from None
    plats = c["data"].get("platform", [])
    if not plats:
        raise IdentificationError(f"{label}: {str(p)!r} has no force platform (FORCE_PLATFORM parameters)")
    _, ey, _ = parse_axes(axes)
    force = moment = w = None
    for pl in plats:
        f = np.asarray(pl["force"], float).T
        unit = str(pl.get("unit_position", "mm")).strip() or "mm"
        if unit not in LENGTH_UNITS:
            raise IdentificationError(f"{label}: {str(p)!r} platform position unit {unit!r} is not one of "
                                      f"{', '.join(LENGTH_UNITS)}")
        cp = np.asarray(pl["center_of_pressure"], float).T * LENGTH_UNITS[unit]
        cp = np.nan_to_num(cp)
        fv = np.clip(f @ ey, 0.0, None)
        force = f if force is None else force + f
        moment = cp * fv[:, None] if moment is None else moment + cp * fv[:, None]
        w = fv if w is None else w + fv
    if force.shape[0] < 3:
        raise IdentificationError(f"{label}: {str(p)!r} has {force.shape[0]} analog sample(s) of its force platforms; "
                                  "need a few seconds")
    mean = force.mean(axis=0)  # not finite: _forces_series names the row
    j = int(np.argmax(np.abs(mean)))
    along = f"{'-' if mean[j] < 0 else '+'}{'xyz'[j]}"
    up = f"{'-' if ey.sum() < 0 else '+'}{'xyz'[int(np.argmax(np.abs(ey)))]}"
    if np.all(np.isfinite(mean)) and along != up:
        raise IdentificationError(f"{label}: {str(p)!r}: the platforms' mean force ({abs(mean[j]):.4g} N) points along "
                                  f"{along}, but axes {axes!r} put up along {up}: give the file's forward and up axes "
                                  "(--axes; C3D labs often have z up: '+x,+z')")
    cop = np.where(w[:, None] > 0, moment / np.where(w > 0, w, 1.0)[:, None], 0.0)
    rate = float(c["header"]["analogs"]["frame_rate"])
    t = np.arange(force.shape[0]) / rate
    return _forces_series(p, label, t, force, cop, axes, "analog frames",
                          {"layout": f"C3D ({len(plats)} force platform(s), ezc3d)"}, rate=rate)


def _ezc3d(label: str):
    try:
        import ezc3d
    except ImportError:
        raise IdentificationError(f"{label}: reading C3D needs ezc3d: pip install 'sliprun[c3d]' "
                                  "(or pip install ezc3d)") from None
    return ezc3d


def read_c3d_markers(path: str | Path, axes: str = DEFAULT_AXES, label: str = "--markers") -> TimeSeries:
    """C3D POINT data through ezc3d (``POINT:LABELS``, ``POINT:UNITS``, ``POINT:RATE``)."""
    p = check_file(path, label)
    ez = _ezc3d(label)
    try:
        c = ez.c3d(str(p))
    except Exception as e:
        raise IdentificationError(f"{label}: cannot read {str(p)!r} as C3D: {str(e).splitlines()[0] if str(e) else e}") \
            from None
    prm = c["parameters"]["POINT"]
    names = [str(s).strip() for s in prm["LABELS"]["value"]]
    unit = str(prm["UNITS"]["value"][0]).strip() if "UNITS" in prm else "mm"
    if unit not in LENGTH_UNITS:
        raise IdentificationError(f"{label}: {str(p)!r} POINT:UNITS {unit!r} is not one of {', '.join(LENGTH_UNITS)}")
    rate = float(c["header"]["points"]["frame_rate"])
    pts = np.asarray(c["data"]["points"], float)  # (4, n_markers, n_frames)
    if not names or pts.shape[2] < 3:
        raise IdentificationError(f"{label}: {str(p)!r} has no markers (POINT data)")
    xyz = [pts[:3, i, :].T for i in range(len(names))]
    t = np.arange(pts.shape[2]) / rate
    return _markers_series(p, label, t, names, xyz, LENGTH_UNITS[unit], axes, "point frames",
                           {"layout": f"C3D ({unit}, {rate:g} Hz, ezc3d)"}, rate=rate)
