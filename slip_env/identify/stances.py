"""Stages 1-4 of the pipeline: filter the trial, find the stances, the leg of each stance and
where the foot is in contact in the model (package docstring, steps 1-5)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .config import IdentificationError, IdentifyConfig

CONTACT_SEARCH_S = 0.05
"""Contact in the model may start or end this long (s) outside the 50 N stance (plus the edge trim)."""


@dataclass(frozen=True)
class Signals:
    """The filtered trial in the belt frame (SI units), sampled at ``rate_hz``."""

    rate_hz: float
    t: np.ndarray
    fx: np.ndarray
    fy: np.ndarray
    gx: np.ndarray
    gy: np.ndarray
    vgx: np.ndarray
    vgy: np.ndarray
    cop_b: np.ndarray
    f_res: np.ndarray
    f_res_raw: np.ndarray

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def n(self) -> int:
        return int(self.t.size)


@dataclass
class Stance:
    """One complete stance: sample indices, the foot, the leg and, once set, contact and targets.

    ``a:b`` is the 50 N stance, ``lo:hi`` the part ``edge_trim_s`` inside it (COP trusted),
    ``e0:e1`` the extended window the leg arrays (``l``, ``ld``, ``ux``, ``uy``, ``contact``,
    ``push``) cover; ``i_min`` (index into them) is the deepest leg compression.
    """

    a: int
    b: int
    lo: int
    hi: int
    e0: int
    e1: int
    foot_m: float
    l: np.ndarray
    ld: np.ndarray
    ux: np.ndarray
    uy: np.ndarray
    i_min: int
    t_td: float
    t_lo: float
    contact: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool), repr=False)
    push: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool), repr=False)
    theta_deg: float = math.nan
    y_td_m: float = math.nan
    y_min_m: float = math.nan


def lowpass(x: np.ndarray, rate_hz: float, config: IdentifyConfig) -> np.ndarray:
    """Zero-lag Butterworth low-pass (order ``config.filter_order`` applied forwards and backwards)."""
    from scipy.signal import butter, sosfiltfilt

    sos = butter(config.filter_order, config.cutoff_hz, btype="low", fs=rate_hz, output="sos")
    padlen = min(3 * (2 * len(sos) + 1), x.size - 1)
    return sosfiltfilt(sos, x, padlen=padlen)


def filter_trial(data: dict[str, np.ndarray], rate_hz: float, belt_speed_mps: float,
                 config: IdentifyConfig) -> Signals:
    """Step 1 and 3: low-pass the forces and the COG, move x into the belt frame (x + v_b t)."""
    t = np.asarray(data["time_s"], dtype=np.float64)
    dt = 1.0 / rate_hz
    fx = lowpass(np.asarray(data["grf_x_n"], float), rate_hz, config)
    fy = lowpass(np.asarray(data["grf_y_n"], float), rate_hz, config)
    gx = lowpass(np.asarray(data["cog_x_m"], float) + belt_speed_mps * (t - t[0]), rate_hz, config)  # belt frame
    gy = lowpass(np.asarray(data["cog_y_m"], float), rate_hz, config)
    return Signals(rate_hz=rate_hz, t=t, fx=fx, fy=fy, gx=gx, gy=gy, vgx=np.gradient(gx, dt), vgy=np.gradient(gy, dt),
                   cop_b=np.asarray(data["cop_x_m"], float) + belt_speed_mps * (t - t[0]), f_res=np.hypot(fx, fy),
                   f_res_raw=np.hypot(data["grf_x_n"], data["grf_y_n"]))


def segments(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) index pairs of the runs of True in mask."""
    d = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def crossing(t: np.ndarray, f: np.ndarray, i: int, thr: float) -> float:
    """Time where f crosses thr between samples i-1 and i (linear interpolation)."""
    if i <= 0:
        return float(t[0])
    f0, f1 = f[i - 1], f[i]
    if f1 == f0:
        return float(t[i])
    return float(t[i - 1] + (thr - f0) / (f1 - f0) * (t[i] - t[i - 1]))


def find_stances(sig: Signals, config: IdentifyConfig) -> list[tuple[int, int]]:
    """Step 2: the complete stances (filtered resultant GRF >= the threshold, starting and ending
    inside the record, longer than ``min_stance_s``) as [start, end) sample pairs."""
    thr = config.stance_threshold_n
    segs = [(a, b) for a, b in segments(sig.f_res >= thr) if (b - a) * sig.dt >= config.min_stance_s]
    if not segs:
        raise IdentificationError(f"no stance found: the filtered resultant GRF never stays >= {thr:g} N "
                                  f"for {config.min_stance_s * 1e3:g} ms")
    complete = [(a, b) for a, b in segs if a > 0 and b < sig.n]
    if len(complete) < config.min_steps:
        raise IdentificationError(f"only {len(complete)} complete step(s) found (stance = filtered GRF >= {thr:g} N); "
                                  f"need at least {config.min_steps}")
    return complete


def check_running_direction(sig: Signals, complete: list[tuple[int, int]]) -> None:
    """Step 2 (check): the runner runs towards +x. Running, the horizontal GRF brakes in the first
    half of a stance and propels in the second (foot ahead of the COG, then behind it), whatever
    the frame or the belt speed; a trial whose x axis runs backwards shows the reverse. Raises
    :class:`IdentificationError` if most stances show it (such a trial would otherwise be fitted
    in a frame where the foot slides: a wrong k and c with a good-looking R^2)."""
    reversed_ = 0
    for a, b in complete:
        mid = (a + b) // 2
        reversed_ += bool(sig.fx[a:mid].sum() > 0.0 > sig.fx[mid:b].sum())
    if 2 * reversed_ > len(complete):
        raise IdentificationError(
            f"the trial runs towards -x: in {reversed_} of {len(complete)} stances the horizontal GRF propels "
            "first and brakes last (towards +x it brakes first); x must point in the running direction: negate "
            "grf_x_n, cop_x_m and cog_x_m")


def edge_trim_samples(sig: Signals, config: IdentifyConfig) -> int:
    return int(round(config.edge_trim_s * sig.rate_hz))


def leg_stances(sig: Signals, complete: list[tuple[int, int]], config: IdentifyConfig) -> list[Stance]:
    """Steps 3-4: per stance the foot (the COP filtered inside the stance, held towards its edges)
    and the leg: l = |COG - COP|, l', the unit vector u."""
    dt = sig.dt
    n_trim = edge_trim_samples(sig, config)
    n_ext = n_trim + int(round(CONTACT_SEARCH_S * sig.rate_hz))
    stances = []
    for j, (a, b) in enumerate(complete):
        lo, hi = a + n_trim, b - n_trim
        if hi - lo < 8:
            raise IdentificationError(f"stance {j + 1} lasts {(b - a) * dt * 1e3:.0f} ms, too short for the "
                                      f"{config.edge_trim_s * 1e3:g} ms edge trim")
        cop = lowpass(sig.cop_b[lo:hi], sig.rate_hz, config)  # the COP is only trusted inside the stance
        e0, e1 = max(a - n_ext, 0), min(b + n_ext, sig.n)
        foot = np.concatenate((np.full(lo - e0, cop[0]), cop, np.full(e1 - hi, cop[-1])))
        rx = sig.gx[e0:e1] - foot
        ry = sig.gy[e0:e1]
        ll = np.hypot(rx, ry)
        ld = (rx * (sig.vgx[e0:e1] - np.gradient(foot, dt)) + ry * sig.vgy[e0:e1]) / ll
        thr = config.stance_threshold_n
        stances.append(Stance(a=a, b=b, lo=lo, hi=hi, e0=e0, e1=e1, foot_m=float(np.median(cop)), l=ll, ld=ld,
                              ux=rx / ll, uy=ry / ll, i_min=lo - e0 + int(np.argmin(ll[lo - e0:hi - e0])),
                              t_td=crossing(sig.t, sig.f_res, a, thr), t_lo=crossing(sig.t, -sig.f_res, b, -thr)))
    return stances


def set_contact(stances: list[Stance], l0_m: float | None, t: np.ndarray) -> None:
    """Each stance's contact mask (leg length <= L0 around its deepest point, or the 50 N stance
    when ``l0_m`` is None) and push-off mask (from maximum compression on)."""
    for j, s in enumerate(stances):
        m_c = np.zeros(s.l.size, dtype=bool)
        if l0_m is None:
            m_c[s.a - s.e0:s.b - s.e0] = True
        else:
            im = s.i_min
            if not s.l[im] <= l0_m:
                raise IdentificationError(f"contact detection failed: the leg (COG to COP) never shortens below "
                                          f"the fitted L0 = {l0_m:.4g} m in stance {j + 1} (t = {t[s.a]:.3f} s)")
            above = np.flatnonzero(s.l > l0_m)
            i0 = int(above[above < im].max()) + 1 if np.any(above < im) else 0
            i1 = int(above[above > im].min()) if np.any(above > im) else s.l.size
            m_c[i0:i1] = True
        idx = np.flatnonzero(m_c)
        rising = idx[(idx >= s.i_min - 2) & (s.ld[idx] >= 0.0)]
        i_mc = int(rising[0]) if rising.size else int(idx[-1]) + 1
        s.contact = m_c
        s.push = m_c & (np.arange(m_c.size) >= i_mc)


def contact_key(stances: list[Stance]) -> int:
    """A hash of all contact masks (to detect that the contact iteration repeats itself)."""
    return hash(np.concatenate([s.contact for s in stances]).tobytes())
