"""The centre of gravity when the file has none, and the trial the pipeline reads (one clock).

:func:`assemble_trial` turns a forces :class:`~.readers.TimeSeries` (and a markers one) into the
pipeline's columns (``trial.REQUIRED_COLUMNS``, SI, on the forces clock): the markers are
gap-filled (:func:`fill_gaps`), resampled onto the force samples by a cubic spline (forces at
300 Hz, markers at 150 Hz in the Fukuchi data) and the trial is cut to the time both cover.

COG methods (:data:`COG_METHODS`, ``--cog``):

* ``pelvis`` (default): the centroid of the pelvis markers, by default the two anterior and the
  two posterior superior iliac spines (``R.ASIS L.ASIS R.PSIS L.PSIS``; Plug-in Gait's ``RASI
  LASI RPSI LPSI`` are found too). The pelvis centroid is the usual proxy of the body's centre of
  mass in running when the marker set is the lower body only (it moves with the trunk; its
  vertical excursion is close to the centre of mass's: see docs, "Real runners", for the measured
  difference from the force-platform method on the shared trials).
* ``grf``: the force-platform method. a = GRF / m - g, integrated twice per cycle (mid-flight to
  mid-flight). Running on a treadmill is periodic, so per cycle the mean acceleration is removed
  (the velocity returns to its start) and the mean velocity and mean position are set to those of
  the pelvis centroid over the same cycle (the markers anchor the height and the fore-aft
  position, which integration cannot know). Mass: ``mass_kg`` or the mean vertical GRF over whole
  cycles / g.
* ``columns``: the COG columns of the forces file (``cog_x``, ``cog_y`` of the column map, or
  the project's CSV).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..model.participants import G_MPS2
from .config import IdentificationError
from .readers import TimeSeries

COG_METHODS = ("pelvis", "grf", "columns")
"""Centre-of-gravity methods, the default first."""

PELVIS_MARKERS = ("R.ASIS", "L.ASIS", "R.PSIS", "L.PSIS")
"""Default pelvis markers (the Fukuchi et al. 2017 names)."""
PELVIS_ALIASES = {"R.ASIS": ("RASI", "RASIS", "R_ASIS"), "L.ASIS": ("LASI", "LASIS", "L_ASIS"),
                  "R.PSIS": ("RPSI", "RPSIS", "R_PSIS"), "L.PSIS": ("LPSI", "LPSIS", "L_PSIS")}
"""Other spellings of the default pelvis markers (Plug-in Gait, OpenSim's gait models); any
spelling of a group finds the file's spelling."""
_ALIAS_GROUPS = tuple((k, *v) for k, v in PELVIS_ALIASES.items())

MAX_GAP_S = 0.1
"""Longest marker gap filled (s) by a cubic spline through the seen samples (a common default of
motion-capture software; 15 samples at 150 Hz) once the rigid-body fill (:func:`rigid_fill`) has
done what it can. Longer gaps in a marker the COG needs are errors."""

GRF_STANCE_N = 50.0
"""Stance threshold (N) used to cut the ``grf`` method's cycles (section 4.1's threshold)."""


@dataclass(frozen=True)
class CogInfo:
    """How the COG was found and what it looks like: mean height (m), mean peak-to-peak height
    per cycle (m), the markers used, gaps filled, and the mass used by ``grf``."""

    method: str
    markers: tuple[str, ...]
    height_m: float
    excursion_m: float
    gaps_filled: int
    mass_kg: float | None
    note: str


def _norm(name: str) -> str:
    return re.sub(r"[^a-z0-9]", "", name.lower())


def find_markers(markers: TimeSeries, wanted: Sequence[str], label: str = "--markers") -> list[str]:
    """The file's names of ``wanted`` markers (exact, then ignoring case and separators, then the
    aliases of :data:`PELVIS_ALIASES`)."""
    have = {_norm(n): n for n in markers.data}
    out = []
    for w in wanted:
        group = next((g for g in _ALIAS_GROUPS if _norm(w) in {_norm(a) for a in g}), ())
        cands = (w, *group)
        hit = next((have[_norm(c)] for c in cands if _norm(c) in have), None)
        if hit is None:
            raise IdentificationError(f"{label}: {markers.source!r} has no marker {w!r} (needed for the COG; "
                                      f"markers: {', '.join(list(markers.data)[:10])}, ...)")
        out.append(hit)
    return out


def fill_gaps(v: np.ndarray, t: np.ndarray, max_gap_s: float, label: str, source: str, name: str) -> tuple[np.ndarray, int]:
    """Fill NaN gaps of one marker (n, 3) up to ``max_gap_s`` by a cubic spline through the seen
    samples; returns (filled, number of gaps). Longer gaps, or gaps at the ends, are errors."""
    from scipy.interpolate import CubicSpline

    seen = np.all(np.isfinite(v), axis=1)
    if seen.all():
        return v, 0
    d = np.diff(np.concatenate(([0], (~seen).astype(np.int8), [0])))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    dt = t[1] - t[0]
    for a, b in zip(starts, ends):
        if a == 0 or b == seen.size:
            where = "start" if a == 0 else "end"
            raise IdentificationError(f"{label}: {source!r} marker {name!r} is missing at the {where} of the recording "
                                      f"(t = {t[a]:.3f}-{t[b - 1]:.3f} s); trim the recording")
        if (b - a + 1) * dt > max_gap_s + 1e-12:
            raise IdentificationError(f"{label}: {source!r} marker {name!r} is missing for {(b - a) * dt * 1e3:.0f} ms at "
                                      f"t = {t[a]:.3f} s; at most {max_gap_s * 1e3:g} ms is filled")
    out = v.copy()
    spline = CubicSpline(t[seen], v[seen], axis=0)
    out[~seen] = spline(t[~seen])
    return out, int(starts.size)


def rigid_fill(data: dict[str, np.ndarray], names: Sequence[str]) -> tuple[dict[str, np.ndarray], int]:
    """Fill a missing pelvis marker from the others (the pelvis is taken as rigid, as in the rigid-
    body fill of motion-capture software): where one marker is missing and the others are seen,
    the rigid motion (Kabsch, least squares) taking the others from a sample where all are seen
    to this sample carries the missing marker along, from the last such sample before and the
    first after, blended linearly in time (skin motion drifts within a gap), or from the one side
    there is. Returns (filled copies, samples filled)."""
    arr = np.stack([data[n] for n in names], axis=1)  # (n, k, 3)
    seen = np.all(np.isfinite(arr), axis=2)
    full = np.flatnonzero(seen.all(axis=1))
    out = arr.copy()
    n_filled = 0
    if full.size == 0 or len(names) < 4:
        return {n: out[:, j] for j, n in enumerate(names)}, 0
    todo = np.flatnonzero((seen.sum(axis=1) == len(names) - 1))

    def carry(j: int, i: int, miss: int, oth: list[int]) -> np.ndarray:
        P, Q = arr[j, oth], arr[i, oth]
        pc, qc = P.mean(axis=0), Q.mean(axis=0)
        U, _, Vt = np.linalg.svd((P - pc).T @ (Q - qc))
        dd = np.sign(np.linalg.det(Vt.T @ U.T))
        R = Vt.T @ np.diag([1.0, 1.0, dd]) @ U.T
        return R @ (arr[j, miss] - pc) + qc

    for i in todo:
        pos = int(np.searchsorted(full, i))
        before = int(full[pos - 1]) if pos > 0 else None
        after = int(full[pos]) if pos < full.size else None
        miss = int(np.flatnonzero(~seen[i])[0])
        oth = [k for k in range(len(names)) if k != miss]
        if before is not None and after is not None:  # both sides: blend linearly in time
            w = (i - before) / (after - before)
            out[i, miss] = (1 - w) * carry(before, i, miss, oth) + w * carry(after, i, miss, oth)
        else:
            out[i, miss] = carry(before if after is None else after, i, miss, oth)
        n_filled += 1
    return {n: out[:, j] for j, n in enumerate(names)}, n_filled


def _per_cycle_cuts(fy: np.ndarray, thr: float) -> np.ndarray:
    """Mid-flight sample indices between consecutive stances (vertical GRF >= thr)."""
    st = fy >= thr
    d = np.diff(np.concatenate(([0], st.astype(np.int8), [0])))
    on, off = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    cuts = [(off[i] + on[i + 1]) // 2 for i in range(len(on) - 1) if on[i + 1] > off[i]]
    return np.asarray(cuts, dtype=int)


def _integrate(a: np.ndarray, dt: float) -> np.ndarray:
    """Cumulative trapezoid integral starting at 0."""
    out = np.zeros_like(a)
    out[1:] = np.cumsum(0.5 * (a[1:] + a[:-1])) * dt
    return out


def cog_from_grf(force: np.ndarray, dt: float, mass_kg: float, anchor: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The ``grf`` method (module docstring) for x and y: returns (cog (n, 2) with NaN outside the
    first to last cycle cut, cut indices)."""
    n = force.shape[0]
    cuts = _per_cycle_cuts(force[:, 1], GRF_STANCE_N)
    if cuts.size < 3:
        raise IdentificationError(f"the grf COG method found {max(cuts.size - 1, 0)} whole cycle(s) "
                                  f"(vertical GRF >= {GRF_STANCE_N:g} N); need at least 2")
    acc = force[:, :2] / mass_kg - np.array([0.0, G_MPS2])
    cog = np.full((n, 2), np.nan)
    for i0, i1 in zip(cuts[:-1], cuts[1:]):
        sl = slice(i0, i1 + 1)
        a = acc[sl] - acc[sl].mean(axis=0)  # periodic velocity
        v = np.stack([_integrate(a[:, j], dt) for j in range(2)], axis=1)
        T = (i1 - i0) * dt
        v_anchor = (anchor[i1] - anchor[i0]) / T
        v = v - v.mean(axis=0) + v_anchor
        x = np.stack([_integrate(v[:, j], dt) for j in range(2)], axis=1)
        x = x - x.mean(axis=0) + anchor[sl].mean(axis=0)
        cog[i0:i1] = x[:-1]
    return cog, cuts


def resample(src: TimeSeries, t: np.ndarray, channels: Sequence[str]) -> dict[str, np.ndarray]:
    """Channels of ``src`` on the times ``t`` (inside ``src``'s span) by a cubic spline."""
    from scipy.interpolate import CubicSpline

    return {c: CubicSpline(src.time, src.data[c], axis=0)(t) for c in channels}


def assemble_trial(forces: TimeSeries, markers: TimeSeries | None, cog: str = "pelvis",
                   pelvis_markers: Sequence[str] = PELVIS_MARKERS, mass_kg: float | None = None,
                   max_gap_s: float = MAX_GAP_S) -> tuple[dict[str, np.ndarray], CogInfo]:
    """The pipeline's columns (``trial.REQUIRED_COLUMNS``) on the forces clock, and how the COG
    was found (module docstring). Raises :class:`IdentificationError`."""
    if cog not in COG_METHODS:
        raise IdentificationError(f"--cog must be one of {', '.join(COG_METHODS)}; got {cog!r}")
    t = forces.time
    force, cop = forces.data["force"], forces.data["cop"]
    keep = np.ones(t.size, dtype=bool)
    used: tuple[str, ...] = ()
    gaps = 0
    note = ""
    pelvis = None
    if cog in ("pelvis", "grf"):
        if markers is None:
            raise IdentificationError(f"--cog {cog} needs --markers (the pelvis markers anchor the COG)")
        used = tuple(find_markers(markers, pelvis_markers))
        rigid, n_rigid = rigid_fill(markers.data, used)
        filled = {}
        for name in used:
            filled[name], g = fill_gaps(rigid[name], markers.time, max_gap_s, "--markers", markers.source, name)
            gaps += g
        if n_rigid:
            note = f"{n_rigid} marker sample(s) filled as a rigid pelvis; "
        lo, hi = markers.time[0], markers.time[-1]
        keep = (t >= lo - 1e-9) & (t <= hi + 1e-9)
        if keep.sum() < 3:
            raise IdentificationError(f"--markers {markers.source!r} ({lo:.3f}-{hi:.3f} s) and --grf {forces.source!r} "
                                      f"({t[0]:.3f}-{t[-1]:.3f} s) do not overlap in time")
        mk = TimeSeries(markers.time, filled, {n: "m" for n in used}, markers.source, markers.rate_hz)
        tk = np.clip(t[keep], lo, hi)
        res = resample(mk, tk, used)
        pelvis = np.mean([res[n] for n in used], axis=0)
    if cog == "pelvis":
        xy = pelvis[:, :2]
        m_used = None
    elif cog == "grf":
        if mass_kg is None:
            cuts = _per_cycle_cuts(force[keep, 1], GRF_STANCE_N)
            if cuts.size < 3:
                raise IdentificationError("the grf COG method found fewer than 2 whole cycles")
            m_used = float(force[keep, 1][cuts[0]:cuts[-1]].mean() / G_MPS2)
            note += "mass = mean vertical GRF over whole cycles / g"
        else:
            m_used = float(mass_kg)
            note += "mass = --mass"
        xy, cuts = cog_from_grf(force[keep], 1.0 / forces.rate_hz, m_used, pelvis[:, :2])
        inside = np.zeros(xy.shape[0], dtype=bool)
        inside[cuts[0]:cuts[-1]] = True
        idx = np.flatnonzero(keep)
        keep = np.zeros_like(keep)
        keep[idx[inside]] = True
        xy = xy[inside]
    else:
        if "cog" not in forces.data:
            raise IdentificationError(f"--cog columns: {forces.source!r} has no COG columns (cog_x, cog_y in the "
                                      "column map)")
        xy = forces.data["cog"][:, :2]
        m_used = None
    cols = {"time_s": t[keep] - t[keep][0], "grf_x_n": force[keep, 0], "grf_y_n": force[keep, 1],
            "cop_x_m": cop[keep, 0], "cog_x_m": xy[:, 0], "cog_y_m": xy[:, 1]}
    bad = np.flatnonzero(~np.isfinite(cols["cog_y_m"]))
    if bad.size:
        raise IdentificationError(f"COG ({cog}) is not finite at t = {cols['time_s'][bad[0]]:.3f} s")
    cuts = _per_cycle_cuts(cols["grf_y_n"], GRF_STANCE_N)
    exc = [np.ptp(cols["cog_y_m"][a:b]) for a, b in zip(cuts[:-1], cuts[1:])] if cuts.size > 1 else [math.nan]
    info = CogInfo(method=cog, markers=used, height_m=float(np.mean(cols["cog_y_m"])),
                   excursion_m=float(np.mean(exc)), gaps_filled=gaps, mass_kg=m_used, note=note)
    return cols, info
