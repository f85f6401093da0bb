"""Identify a runner's SLIP parameters from a treadmill trial (issue 5; paper section 4.1, Eq. 11).

Input: a CSV with one row per sample, uniformly sampled at >= 200 Hz, columns (extra ones ignored)
``time_s, grf_x_n, grf_y_n, cop_x_m, cog_x_m, cog_y_m`` (s, N, N, m, m, m): the ground reaction
force on the runner (x forward, y up), the centre of pressure along the belt and the centre of
gravity, in the treadmill (laboratory) frame, y = 0 on the belt (:mod:`slip_env.synthetic`
documents the frame and writes such trials from the simulator).

Pipeline (:func:`identify`):

1. 4th-order zero-lag Butterworth low-pass at 20 Hz (``scipy.signal.butter`` + ``sosfiltfilt``) of
   the forces and the COG (section 4.1, ref. [27]).
2. Stance where the filtered resultant GRF >= 50 N (section 4.1). A *complete step* is a stance
   that starts and ends inside the record; fewer than 10 is an error.
3. Belt frame: ``x_belt = x + v_b t`` (v_b = belt speed, default v_ref), where the foot is still
   during stance, as in the simulator. The COP is only trusted inside the stance (it is undefined
   in flight, and the 50 N stance of the filtered force starts a few ms before the real contact):
   it is filtered per stance over the samples ``edge_trim_s`` = 30 ms inside the 50 N crossings and
   held constant from there to the stance edges.
4. Leg: ``l(t) = |COG - COP|``, ``u = (COG - COP) / l``, ``l' = u . (COG' - COP')``, leg force
   ``f_grf = GRF . u`` (the GRF along the leg).
5. Eq. 11 by linear least squares over all stances: ``f_grf = k L0 - k l - c l' + f_push P(t)``,
   linear in (k L0, k, c, f_push); P(t) = 1 from maximum compression (l' = 0) to take-off.

   *Push-off term*: Eq. 4's f_push. The simulator's runners push with f_in = 180-585 N in steady
   state; without the term (``push_term=False``, Eq. 11 as printed) the fit of a synthetic trial
   gives c < 0 (P1: -0.98 N s/m), i.e. it cannot represent the runner.

   *Filter-matched model* (``filter_model=True``): the measured force is low-passed, so the model
   force is too. The raw model force is ``S(t) [k (L0 - l) - c l' + f_push P(t)] u`` with S the
   contact indicator; the force jumps at touchdown (to -c l'), at maximum compression (by f_push)
   and at take-off (to 0), and the 20 Hz filter smears each jump over about +-25 ms. Each regressor
   (``S u``, ``-S l u``, ``-S l' u``, ``S P u``) goes through the same zero-lag filter and is projected
   on u, so filtered data are compared with the filtered model; the fit stays linear. Contact S is
   where l <= the fitted L0 (``contact_rule="leg_length"``: the SLIP's own touchdown and take-off
   condition), iterated from the 50 N stance until the contact samples repeat. Measured on the
   noise-free synthetic trials (``benchmarks/bench_identify.py``): Eq. 11 with the raw model on the
   filtered force (``filter_model=False``, samples 30 ms away from the stance edges) misses c by
   -42 to -53 % and k by -0.8 to -4.1 %; contact = the 50 N stance misses c by -1.2 to -4.8 %; the
   default stays within 0.61 % (the rest is the 20 Hz filtering of the COG, whose acceleration
   jumps at the same instants: with the raw COG the error is below 0.07 %).
6. Mass: ``--mass`` or the mean filtered vertical GRF over whole cycles (first to last complete
   touchdown) / g.
7. Initial apex state: theta0 from touchdown geometry (the leg angle where l falls to the fitted
   L0, else at the 50 N crossing), vx0 and y0 the mean apex speed and height of the flights.
8. Targets, with the simulator's definitions (``slip_env.model.kernel.post_stance``): stride = distance
   between consecutive landing points (belt frame), cadence = 1 / time between consecutive
   touchdowns, amplitude per ``ModelOptions.amplitude`` (default half the highest-minus-lowest COG
   height of the step); mean and SD (ddof 1).
9. Goodness of fit: R^2 of Eq. 11 and the residual RMS (N).

Output: a participant TOML (:func:`slip_env.model.participants.save_participant`) with the identified
parameters, base gains of the paper's participant nearest in mass (Table 3, named in
``base_gains_source``), ``table4_weights = (1, 1, 1)``, ``table4_e_ref_j`` = the measured mean flight
energy (so the energy tactic holds the measured energy), ``f_in0_n`` = the identified f_push and
``[experiment]`` = the measured targets.
"""

from __future__ import annotations

import argparse
import dataclasses
import difflib
import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .model.options import AMPLITUDES, DEFAULT_OPTIONS
from .checks import check_range
from .model.participants import G_MPS2, PARTICIPANTS, V_REF_MPS, GaitStats, Participant, save_participant

REQUIRED_COLUMNS = ("time_s", "grf_x_n", "grf_y_n", "cop_x_m", "cog_x_m", "cog_y_m")
"""CSV columns the pipeline needs (others are ignored)."""

MIN_RATE_HZ = 200.0
"""Lowest accepted sampling rate (Hz; issue 5: motion capture at 200 Hz, section 4.1)."""


CONTACT_RULES = ("leg_length", "threshold")
"""Contact (foot on the belt) in the model force: where l <= the fitted L0 (iterated), or the 50 N stance."""


class IdentificationError(ValueError):
    """Bad input or a failed identification; the message is one line naming the problem."""


@dataclass(frozen=True)
class IdentifyConfig:
    """Settings of the identification pipeline.

    Attributes:
        cutoff_hz: low-pass cutoff (Hz), section 4.1: 20.
        filter_order: Butterworth order (section 4.1: 4; zero-lag = applied forwards and backwards).
        stance_threshold_n: stance where the filtered resultant GRF >= this (N), section 4.1: 50.
        min_steps: fewer complete steps is an error (issue 5: 10).
        edge_trim_s: the COP is trusted from this long (s) after the 50 N touchdown crossing to this
            long before the take-off crossing; also the regression window of ``filter_model=False``.
        push_term: fit Eq. 4's push-off force f_push along with Eq. 11 (see the module docstring).
        filter_model: filter the model's regressors like the data (see the module docstring).
        contact_rule: contact in the model force, one of :data:`CONTACT_RULES`.
        min_stance_s: shorter supra-threshold segments are ignored as spikes (s).
        time_jitter: allowed relative deviation of a sample interval from the median interval.
        amplitude: amplitude definition, one of ``options.AMPLITUDES`` (the simulator's default).
    """

    cutoff_hz: float = 20.0
    filter_order: int = 4
    stance_threshold_n: float = 50.0
    min_steps: int = 10
    edge_trim_s: float = 0.03
    push_term: bool = True
    filter_model: bool = True
    contact_rule: str = "leg_length"
    min_stance_s: float = 0.08
    time_jitter: float = 0.01
    amplitude: str = DEFAULT_OPTIONS.amplitude

    def __post_init__(self) -> None:
        check_range("cutoff_hz", self.cutoff_hz, 0.0, 1e4, False, True)
        check_range("filter_order", self.filter_order, 1, 12)
        check_range("stance_threshold_n", self.stance_threshold_n, 0.0, 1e5, False, True)
        check_range("min_steps", self.min_steps, 2, 1e6)
        check_range("edge_trim_s", self.edge_trim_s, 0.0, 1.0)
        check_range("min_stance_s", self.min_stance_s, 0.0, 10.0)
        check_range("time_jitter", self.time_jitter, 0.0, 0.5)
        if self.contact_rule not in CONTACT_RULES:
            raise ValueError(f"contact_rule must be one of {', '.join(CONTACT_RULES)}; got {self.contact_rule!r}")
        if self.amplitude not in AMPLITUDES:
            raise ValueError(f"amplitude must be one of {', '.join(AMPLITUDES)}; got {self.amplitude!r}")


DEFAULT_CONFIG = IdentifyConfig()


@dataclass
class Identification:
    """Result of :func:`identify` (SI units; amplitude in mm as in Table 5)."""

    mass_kg: float
    mass_source: str
    k_n_per_m: float
    c_ns_per_m: float
    l0_m: float
    f_push_n: float
    theta0_deg: float
    vx0_mps: float
    y0_m: float
    flight_energy_j: float
    experiment: GaitStats
    n_steps: int
    r2: float
    rms_n: float
    rate_hz: float
    belt_speed_mps: float
    v_ref_mps: float
    config: IdentifyConfig
    speed_mps: float
    n_regression_samples: int
    diagnostics: dict[str, Any] = field(default_factory=dict, repr=False)

    def summary_dict(self) -> dict[str, Any]:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "diagnostics"}
        d["experiment"] = self.experiment.as_dict()
        d["config"] = dataclasses.asdict(self.config)
        return d


# --------------------------------------------------------------------------- input
def read_trial(path: str | Path) -> dict[str, np.ndarray]:
    """Read a trial CSV into float64 arrays keyed by :data:`REQUIRED_COLUMNS` (validated by
    :func:`validate_trial`). Raises :class:`IdentificationError`."""
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise IdentificationError(f"--csv: file {str(path)!r} does not exist")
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
    dt = np.diff(np.asarray(data["time_s"], dtype=np.float64))
    if np.any(dt <= 0.0):
        i = int(np.flatnonzero(dt <= 0.0)[0])
        raise IdentificationError(f"time_s is not strictly increasing (data row {i + 2}: "
                                  f"{data['time_s'][i + 1]!r} after {data['time_s'][i]!r})")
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


# --------------------------------------------------------------------------- helpers
def lowpass(x: np.ndarray, rate_hz: float, config: IdentifyConfig = DEFAULT_CONFIG) -> np.ndarray:
    """Zero-lag Butterworth low-pass (order ``config.filter_order`` applied forwards and backwards)."""
    from scipy.signal import butter, sosfiltfilt

    sos = butter(config.filter_order, config.cutoff_hz, btype="low", fs=rate_hz, output="sos")
    padlen = min(3 * (2 * len(sos) + 1), x.size - 1)
    return sosfiltfilt(sos, x, padlen=padlen)


def _segments(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) index pairs of the runs of True in mask."""
    d = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def _crossing(t: np.ndarray, f: np.ndarray, i: int, thr: float) -> float:
    """Time where f crosses thr between samples i-1 and i (linear interpolation)."""
    if i <= 0:
        return float(t[0])
    f0, f1 = f[i - 1], f[i]
    if f1 == f0:
        return float(t[i])
    return float(t[i - 1] + (thr - f0) / (f1 - f0) * (t[i] - t[i - 1]))


def _peak(t: np.ndarray, y: np.ndarray, i: int) -> tuple[float, float]:
    """(time, value) of the extremum at sample i refined by a parabola through i-1, i, i+1."""
    if i <= 0 or i >= y.size - 1:
        return float(t[i]), float(y[i])
    a, b, c = y[i - 1], y[i], y[i + 1]
    den = a - 2 * b + c
    if den == 0.0:
        return float(t[i]), float(b)
    s = 0.5 * (a - c) / den
    s = max(-1.0, min(1.0, s))
    return float(t[i] + s * (t[i + 1] - t[i])), float(b - 0.25 * (a - c) * s)


def _mean_sd(v: Sequence[float]) -> tuple[float, float]:
    a = np.asarray(v, dtype=float)
    if a.size < 2:
        return (float(a.mean()) if a.size else math.nan), math.nan
    return float(a.mean()), float(a.std(ddof=1))


def check_physical(k_n_per_m: float, c_ns_per_m: float, l0_m: float) -> None:
    """Raise :class:`IdentificationError` unless k > 0, c >= 0 and L0 > 0 (all finite)."""
    for label, v, ok, rule in (("k", k_n_per_m, k_n_per_m > 0, "> 0 N/m"), ("L0", l0_m, l0_m > 0, "> 0 m"),
                               ("c", c_ns_per_m, c_ns_per_m >= 0, ">= 0 N s/m")):
        if not (math.isfinite(v) and ok):
            raise IdentificationError(f"non-physical fit: {label} = {v:.6g} (must be {rule}); "
                                      "is this running data in the documented frame?")


def nearest_participant(mass_kg: float) -> Participant:
    """The paper's participant (P1-P4) nearest in mass (Table 1)."""
    return min(PARTICIPANTS.values(), key=lambda p: (abs(p.mass_kg - mass_kg), p.name))


# --------------------------------------------------------------------------- pipeline
def identify(data: dict[str, np.ndarray], mass_kg: float | None = None, v_ref_mps: float = V_REF_MPS,
             belt_speed_mps: float | None = None, config: IdentifyConfig = DEFAULT_CONFIG) -> Identification:
    """Run the pipeline of the module docstring on a trial (arrays keyed by :data:`REQUIRED_COLUMNS`).

    Args:
        mass_kg: runner mass (kg), (0, 500]; ``None`` = mean vertical GRF over whole cycles / g.
        v_ref_mps: reference speed written to the participant (m/s), (0, 15]; section 4.1: 2.22.
        belt_speed_mps: treadmill belt speed (m/s), [0, 15]; ``None`` = ``v_ref_mps``; 0 for a trial
            recorded over ground.

    Raises :class:`IdentificationError` (a ``ValueError``) with a one-line message.
    """
    v_ref = check_range("v_ref_mps", v_ref_mps, 0.0, 15.0, False, True)
    v_b = v_ref if belt_speed_mps is None else check_range("belt_speed_mps", belt_speed_mps, 0.0, 15.0)
    if mass_kg is not None:
        check_range("mass_kg", mass_kg, 0.0, 500.0, False, True)
    rate = validate_trial(data, config)
    dt = 1.0 / rate
    t = np.asarray(data["time_s"], dtype=np.float64)
    fx = lowpass(np.asarray(data["grf_x_n"], float), rate, config)
    fy = lowpass(np.asarray(data["grf_y_n"], float), rate, config)
    gx = lowpass(np.asarray(data["cog_x_m"], float) + v_b * (t - t[0]), rate, config)  # belt frame
    gy = lowpass(np.asarray(data["cog_y_m"], float), rate, config)
    vgx = np.gradient(gx, dt)
    vgy = np.gradient(gy, dt)
    cop_b = np.asarray(data["cop_x_m"], float) + v_b * (t - t[0])
    fres = np.hypot(fx, fy)
    thr = config.stance_threshold_n

    segs = [(a, b) for a, b in _segments(fres >= thr) if (b - a) * dt >= config.min_stance_s]
    if not segs:
        raise IdentificationError(f"no stance found: the filtered resultant GRF never stays >= {thr:g} N "
                                  f"for {config.min_stance_s * 1e3:g} ms")
    complete = [(a, b) for a, b in segs if a > 0 and b < t.size]
    if len(complete) < config.min_steps:
        raise IdentificationError(f"only {len(complete)} complete step(s) found (stance = filtered GRF >= {thr:g} N); "
                                  f"need at least {config.min_steps}")
    n_trim = int(round(config.edge_trim_s * rate))

    # ------------------------------------------------------------ per stance: foot, leg geometry
    steps = []
    n = t.size
    n_ext = n_trim + int(round(0.05 * rate))  # contact may start/end this far outside the 50 N stance
    for j, (a, b) in enumerate(complete):
        lo, hi = a + n_trim, b - n_trim
        if hi - lo < 8:
            raise IdentificationError(f"stance {j + 1} lasts {(b - a) * dt * 1e3:.0f} ms, too short for the "
                                      f"{config.edge_trim_s * 1e3:g} ms edge trim")
        cop = lowpass(cop_b[lo:hi], rate, config)  # the COP is only trusted inside the stance
        e0, e1 = max(a - n_ext, 0), min(b + n_ext, n)
        foot = np.concatenate((np.full(lo - e0, cop[0]), cop, np.full(e1 - hi, cop[-1])))
        rx = gx[e0:e1] - foot
        ry = gy[e0:e1]
        ll = np.hypot(rx, ry)
        ld = (rx * (vgx[e0:e1] - np.gradient(foot, dt)) + ry * vgy[e0:e1]) / ll
        steps.append({"a": a, "b": b, "lo": lo, "hi": hi, "e0": e0, "e1": e1, "foot_m": float(np.median(cop)),
                      "l": ll, "ld": ld, "ux": rx / ll, "uy": ry / ll,
                      "i_min": lo - e0 + int(np.argmin(ll[lo - e0:hi - e0])),
                      "t_td": _crossing(t, fres, a, thr), "t_lo": _crossing(t, -fres, b, -thr)})

    def contact(l0_now: float | None) -> None:
        """Set each stance's contact mask (leg length <= L0 around its deepest point, or the 50 N
        stance when l0_now is None) and push-off mask (from maximum compression on)."""
        for j, s in enumerate(steps):
            m_c = np.zeros(s["l"].size, dtype=bool)
            if l0_now is None:
                m_c[s["a"] - s["e0"]:s["b"] - s["e0"]] = True
            else:
                im = s["i_min"]
                if not s["l"][im] <= l0_now:
                    raise IdentificationError(f"contact detection failed: the leg (COG to COP) never shortens below "
                                              f"the fitted L0 = {l0_now:.4g} m in stance {j + 1} (t = {t[s['a']]:.3f} s)")
                above = np.flatnonzero(s["l"] > l0_now)
                i0 = int(above[above < im].max()) + 1 if np.any(above < im) else 0
                i1 = int(above[above > im].min()) if np.any(above > im) else s["l"].size
                m_c[i0:i1] = True
            idx = np.flatnonzero(m_c)
            rising = idx[(idx >= s["i_min"] - 2) & (s["ld"][idx] >= 0.0)]
            i_mc = int(rising[0]) if rising.size else int(idx[-1]) + 1
            s["contact"] = m_c
            s["push"] = m_c & (np.arange(m_c.size) >= i_mc)

    def fit() -> dict[str, Any]:
        """Least squares of Eq. 11 (+ push term) over all stances; returns coefficients and residuals."""
        n_reg = 4 if config.push_term else 3
        if config.filter_model:
            # the same zero-lag filter applied to the model force's regressors (as vectors along u)
            phis = np.zeros((n_reg, 2, n))
            for s in steps:
                sl = slice(s["e0"], s["e1"])
                cm = s["contact"].astype(float)
                base = [cm, -cm * s["l"], -cm * s["ld"]] + ([s["push"].astype(float)] if config.push_term else [])
                for i, r in enumerate(base):
                    phis[i, 0, sl] += r * s["ux"]
                    phis[i, 1, sl] += r * s["uy"]
            phis = lowpass(phis.reshape(-1, n), rate, config).reshape(n_reg, 2, n)
        cols, f_rows, seg, l_rows, ld_rows = [], [], [], [], []
        for j, s in enumerate(steps):
            if config.filter_model:
                sl = slice(s["a"], s["b"])
                loc = slice(s["a"] - s["e0"], s["b"] - s["e0"])
                ux, uy = s["ux"][loc], s["uy"][loc]
                cols.append(np.stack([phis[i, 0, sl] * ux + phis[i, 1, sl] * uy for i in range(n_reg)], axis=1))
            else:
                sl = slice(s["lo"], s["hi"])
                loc = slice(s["lo"] - s["e0"], s["hi"] - s["e0"])
                ux, uy = s["ux"][loc], s["uy"][loc]
                base = [np.ones(sl.stop - sl.start), -s["l"][loc], -s["ld"][loc]]
                if config.push_term:
                    base.append(s["push"][loc].astype(float))
                cols.append(np.stack(base, axis=1))
            f_rows.append(fx[sl] * ux + fy[sl] * uy)
            seg.append(np.full(sl.stop - sl.start, j))
            l_rows.append(s["l"][loc])
            ld_rows.append(s["ld"][loc])
        A = np.concatenate(cols)
        f = np.concatenate(f_rows)
        coef, *_ = np.linalg.lstsq(A, f, rcond=None)
        return {"coef": coef, "f": f, "fit": A @ coef, "seg": np.concatenate(seg), "l": np.concatenate(l_rows),
                "ld": np.concatenate(ld_rows)}

    contact(None)
    res = fit()
    n_iter = 0
    seen = {hash(np.concatenate([s["contact"] for s in steps]).tobytes())}
    if config.contact_rule == "leg_length":
        for n_iter in range(1, 31):
            k_now = float(res["coef"][1])
            l0_now = float(res["coef"][0]) / k_now if k_now > 0 else math.nan
            if not (math.isfinite(l0_now) and l0_now > 0):
                break  # non-physical: reported below
            contact(l0_now)
            key = hash(np.concatenate([s["contact"] for s in steps]).tobytes())
            if key in seen:  # the contact masks repeat (converged, or toggling one boundary sample)
                break
            seen.add(key)
            res = fit()
    coef = res["coef"]
    f_leg, fit_f = res["f"], res["fit"]
    resid = f_leg - fit_f
    ss_tot = float(np.sum((f_leg - f_leg.mean()) ** 2))
    r2 = 1.0 - float(np.sum(resid**2)) / ss_tot if ss_tot > 0 else math.nan
    rms = float(np.sqrt(np.mean(resid**2)))
    k = float(coef[1])
    c = float(coef[2])
    l0 = float(coef[0] / k) if k != 0 else math.nan
    f_push = float(coef[3]) if config.push_term else 0.0
    check_physical(k, c, l0)

    # ------------------------------------------------------------ mass over whole cycles
    i_first, i_last = complete[0][0], complete[-1][0]
    if mass_kg is None:
        m = float(fy[i_first:i_last].mean() / G_MPS2)
        mass_source = (f"mean vertical GRF over {len(complete) - 1} whole cycles / g "
                       f"(g = {G_MPS2} m/s^2)")
        if not (math.isfinite(m) and m > 0):
            raise IdentificationError(f"mass from the mean vertical GRF is {m:.6g} kg (must be > 0); give --mass")
    else:
        m = float(mass_kg)
        mass_source = "--mass"

    # ------------------------------------------------------------ touchdown geometry, flights, targets
    for s in steps:
        # touchdown geometry: the first contact sample, refined to where l crosses L0
        a, b = s["a"], s["b"]
        i_c = int(np.flatnonzero(s["contact"])[0])
        if config.contact_rule == "leg_length" and 0 < i_c and s["l"][i_c - 1] > l0 >= s["l"][i_c]:
            w = (s["l"][i_c - 1] - l0) / (s["l"][i_c - 1] - s["l"][i_c])
            g0 = s["e0"] + i_c - 1
            x_td = gx[g0] + w * (gx[g0 + 1] - gx[g0])
            y_td = gy[g0] + w * (gy[g0 + 1] - gy[g0])
        else:
            x_td = float(np.interp(s["t_td"], t, gx))
            y_td = float(np.interp(s["t_td"], t, gy))
        s["theta_deg"] = math.degrees(math.atan2(s["foot_m"] - x_td, y_td))
        s["y_td_m"] = float(y_td)
        i_min = a + int(np.argmin(gy[a:b]))
        s["y_min_m"] = _peak(t, gy, i_min)[1]
    flights = []  # between consecutive complete stances
    for s0, s1 in zip(steps[:-1], steps[1:]):
        a, b = s0["b"], s1["a"]
        if b - a < 3:
            raise IdentificationError(f"flight at t = {t[a]:.3f} s has {b - a} sample(s); stance detection failed")
        i_ap = a + int(np.argmax(gy[a:b]))
        t_ap, y_ap = _peak(t, gy, i_ap)
        lo, hi = a + min(n_trim, (b - a) // 4), b - min(n_trim, (b - a) // 4)
        vx = float(np.polyfit(t[lo:hi] - t[lo], gx[lo:hi], 1)[0]) if hi - lo >= 2 else float(np.gradient(gx, dt)[i_ap])
        flights.append({"t_ap": t_ap, "y_ap": y_ap, "vx": vx, "energy": 0.5 * m * vx * vx + m * G_MPS2 * y_ap})
    strides = [s1["foot_m"] - s0["foot_m"] for s0, s1 in zip(steps[:-1], steps[1:])]
    periods = [s1["t_td"] - s0["t_td"] for s0, s1 in zip(steps[:-1], steps[1:])]
    amps = []
    for j in range(1, len(steps) - 1):
        top = max(flights[j - 1]["y_ap"], flights[j]["y_ap"])
        if config.amplitude == "half_peak_to_peak":
            amps.append(0.5 * (top - steps[j]["y_min_m"]))
        elif config.amplitude == "peak_to_peak":
            amps.append(top - steps[j]["y_min_m"])
        else:  # apex_above_touchdown: the apex after stance j above its touchdown height
            amps.append(flights[j]["y_ap"] - steps[j]["y_td_m"])
    if len(amps) < 2:
        raise IdentificationError(f"only {len(steps)} complete steps; need at least 4 for the amplitude")
    stride, stride_sd = _mean_sd(strides)
    cad, cad_sd = _mean_sd([1.0 / p for p in periods])
    amp, amp_sd = _mean_sd(amps)
    if not (stride > 0):
        raise IdentificationError(f"mean stride {stride:.4g} m is not positive; check the belt speed "
                                  f"({v_b:g} m/s) and the x direction")
    experiment = GaitStats(stride_m=stride, stride_sd_m=stride_sd, cadence_hz=cad, cadence_sd_hz=cad_sd,
                           amplitude_mm=amp * 1e3, amplitude_sd_mm=amp_sd * 1e3)
    speed = float((steps[-1]["foot_m"] - steps[0]["foot_m"]) / (steps[-1]["t_td"] - steps[0]["t_td"]))
    diag = {
        "t": t, "f_res_n": fres, "f_res_raw_n": np.hypot(data["grf_x_n"], data["grf_y_n"]), "grf_y_n": fy, "segments": complete, "steps": steps, "flights": flights,
        "f_leg_n": f_leg, "f_fit_n": fit_f, "seg_index": res["seg"], "l_m": res["l"], "l_dot_mps": res["ld"],
        "contact_iterations": n_iter,
        "theta_sd_deg": _mean_sd([s["theta_deg"] for s in steps])[1],
    }
    return Identification(
        mass_kg=m, mass_source=mass_source, k_n_per_m=k, c_ns_per_m=c, l0_m=l0, f_push_n=f_push,
        theta0_deg=float(np.mean([s["theta_deg"] for s in steps])),
        vx0_mps=float(np.mean([f["vx"] for f in flights])), y0_m=float(np.mean([f["y_ap"] for f in flights])),
        flight_energy_j=float(np.mean([f["energy"] for f in flights])), experiment=experiment,
        n_steps=len(steps), r2=r2, rms_n=rms, rate_hz=rate, belt_speed_mps=v_b, v_ref_mps=v_ref, config=config,
        speed_mps=speed, n_regression_samples=int(f_leg.size), diagnostics=diag,
    )


# --------------------------------------------------------------------------- output
def to_participant(ident: Identification, name: str = "runner", height_m: float | None = None) -> Participant:
    """The identified runner as a :class:`Participant` (see the module docstring for each field).

    ``height_m`` (not measurable from the trial and unused by the simulator) defaults to the
    nearest participant's. Raises :class:`IdentificationError` if a value is out of range or the
    apex is below the touchdown height (the leg could not be placed).
    """
    near = nearest_participant(ident.mass_kg)
    theta = math.radians(ident.theta0_deg)
    y_td = ident.l0_m * math.cos(theta)
    if not ident.y0_m > y_td:
        raise IdentificationError(f"apex height y0 = {ident.y0_m:.4g} m is not above the touchdown height "
                                  f"L0 cos(theta0) = {y_td:.4g} m: the model could not place its leg")
    e_min = ident.mass_kg * G_MPS2 * y_td + 0.5 * ident.mass_kg * ident.v_ref_mps**2  # section 3.2.3
    try:
        return Participant(
            name=name, height_m=near.height_m if height_m is None else float(height_m),
            mass_kg=ident.mass_kg, k_n_per_m=ident.k_n_per_m, c_ns_per_m=ident.c_ns_per_m, l0_m=ident.l0_m,
            theta0_deg=ident.theta0_deg, vx0_mps=ident.vx0_mps, y0_m=ident.y0_m,
            k_k_base=near.k_k_base, k_theta_base=near.k_theta_base, k_f_base=near.k_f_base, e_min_j=e_min,
            table4_weights=(1.0, 1.0, 1.0), table4_e_ref_j=ident.flight_energy_j, paper_sim=None,
            experiment=ident.experiment, v_ref_mps=ident.v_ref_mps, f_in0_n=ident.f_push_n,
            base_gains_source=(f"Table 3, {near.name} (nearest in mass: {near.mass_kg:g} kg vs "
                               f"{ident.mass_kg:.1f} kg identified)"),
        )
    except ValueError as e:
        raise IdentificationError(f"identified value out of range: {e}") from None


def toml_comment(ident: Identification, csv: str = "") -> str:
    """Header comment of the participant TOML: provenance, goodness of fit, assumptions."""
    c = ident.config
    e = ident.experiment
    return "\n".join([
        "SLIP runner identified by `python -m slip_env identify` (slip_env.identify; paper section 4.1, Eq. 11)",
        f"source: {csv or '(in memory)'}, {ident.rate_hz:.6g} Hz, {ident.n_steps} complete steps",
        f"filter: {c.filter_order}th-order zero-lag Butterworth low-pass at {c.cutoff_hz:g} Hz; "
        f"stance: filtered resultant GRF >= {c.stance_threshold_n:g} N",
        f"fit (Eq. 11{' + push-off term' if c.push_term else ''}, "
        f"{'filter-matched model' if c.filter_model else 'unfiltered model'}, contact: {c.contact_rule}, "
        f"{ident.n_regression_samples} samples): R^2 = {ident.r2:.6f}, residual RMS = {ident.rms_n:.3f} N",
        f"k = {ident.k_n_per_m:.6g} N/m, c = {ident.c_ns_per_m:.6g} N s/m, L0 = {ident.l0_m:.6g} m, "
        f"f_push = {ident.f_push_n:.6g} N (-> f_in0_n)",
        f"mass: {ident.mass_source}",
        f"frame: treadmill, belt speed {ident.belt_speed_mps:g} m/s (x_belt = x + v_b t); "
        f"mean speed over the belt {ident.speed_mps:.4f} m/s",
        f"targets: stride {e.stride_m:.4f} m (SD {e.stride_sd_m:.3g}), cadence {e.cadence_hz:.4f} steps/s "
        f"(SD {e.cadence_sd_hz:.3g}), amplitude ({c.amplitude}) {e.amplitude_mm:.2f} mm (SD {e.amplitude_sd_mm:.3g})",
        "table4_e_ref_j = the measured mean flight energy 1/2 m vx^2 + m g y at the apex; "
        "table4_weights = (1, 1, 1); e_min_j = m g L0 cos(theta0) + m v_ref^2 / 2",
        "height_m: not measured (unused by the simulator)",
    ])


def plot_identification(ident: Identification, path: str | Path, n_stances: int = 3) -> None:
    """PNG of the stance detection (raw and filtered resultant GRF, threshold, detected stance and
    model contact) and of the measured vs fitted leg force over ``n_stances`` stances."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = ident.diagnostics
    t = d["t"]
    steps = d["steps"][1:1 + n_stances]
    i0 = max(steps[0]["a"] - int(0.15 * ident.rate_hz), 0)
    i1 = min(steps[-1]["b"] + int(0.15 * ident.rate_hz), t.size)
    fig, (ax0, ax1) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    ax0.plot(t[i0:i1], d["f_res_raw_n"][i0:i1], color="0.6", lw=0.8, label="raw resultant GRF")
    ax0.plot(t[i0:i1], d["f_res_n"][i0:i1], color="k", lw=1, label="filtered resultant GRF")
    ax0.axhline(ident.config.stance_threshold_n, color="r", ls="--", lw=0.8,
                label=f"{ident.config.stance_threshold_n:g} N threshold")
    for j, s in enumerate(steps):
        ax0.axvspan(t[s["a"]], t[s["b"] - 1], color="tab:blue", alpha=0.15, label="stance (>= threshold)" if j == 0 else None)
        cm = np.flatnonzero(s["contact"]) + s["e0"]
        ax0.axvspan(t[cm[0]], t[cm[-1]], ymax=0.08, color="tab:orange", alpha=0.8,
                    label="contact in the model (l <= L0)" if j == 0 else None)
    ax0.set_ylim(-0.05 * d["f_res_n"][i0:i1].max(), 1.35 * d["f_res_n"][i0:i1].max())
    ax0.set_ylabel("GRF (N)")
    ax0.legend(loc="upper center", fontsize=7, ncol=3)
    ax0.set_title("stance detection")
    seg = d["seg_index"]
    tt = np.concatenate([t[s["a"]:s["b"]] if ident.config.filter_model else t[s["lo"]:s["hi"]] for s in d["steps"]])
    first = True
    for j in range(1, 1 + n_stances):
        m = seg == j
        ax1.plot(tt[m], d["f_leg_n"][m], color="k", lw=1, label="measured f_grf (GRF along the leg)" if first else None)
        ax1.plot(tt[m], d["f_fit_n"][m], color="tab:red", ls="--", lw=1, label=("fitted: Eq. 11" + (" + push" if ident.config.push_term else "")
                        + (", filter-matched" if ident.config.filter_model else "")) if first else None)
        first = False
    ax1.set_xlabel("time (s)")
    ax1.set_ylabel("leg force (N)")
    ax1.set_title(f"k = {ident.k_n_per_m:.0f} N/m, c = {ident.c_ns_per_m:.1f} N s/m, L0 = {ident.l0_m:.4f} m, "
                  f"f_push = {ident.f_push_n:.0f} N; R^2 = {ident.r2:.5f}, RMS = {ident.rms_n:.2f} N", fontsize=9)
    ax1.set_ylim(top=1.25 * d["f_leg_n"].max())
    ax1.legend(loc="upper center", fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# --------------------------------------------------------------------------- CLI
class _ArgError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line instead of usage + error
        raise _ArgError(message)


def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="python -m slip_env identify",
                 description="Identify SLIP parameters (k, c, L0, mass, initial apex state) and gait targets from a "
                             "treadmill trial CSV (columns " + ", ".join(REQUIRED_COLUMNS) + ") and write a "
                             "participant TOML.")
    ap.add_argument("--csv", required=True, help="trial CSV, uniformly sampled at >= 200 Hz")
    ap.add_argument("--mass", type=float, default=None, metavar="KG",
                    help="runner mass (kg); default: mean vertical GRF over whole cycles / g")
    ap.add_argument("--v-ref", type=float, default=V_REF_MPS, metavar="MPS",
                    help=f"reference speed of the speed tactic (m/s, default {V_REF_MPS}, section 4.1)")
    ap.add_argument("--belt-speed", type=float, default=None, metavar="MPS",
                    help="treadmill belt speed (m/s); default: --v-ref; 0 for a trial recorded over ground")
    ap.add_argument("--out", required=True, metavar="FILE.toml", help="participant TOML to write")
    ap.add_argument("--name", default=None, help="participant name (default: the --out file's stem)")
    ap.add_argument("--height", type=float, default=None, metavar="M",
                    help="body height (m), stored only (default: the nearest participant's)")
    ap.add_argument("--plot", default=None, metavar="FILE.png",
                    help="plot measured vs fitted leg force and the stance detection")
    return ap


def _atomic_write(path: Path, writer) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        writer(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def cli_identify(argv: Sequence[str] | None = None) -> int:
    """``python -m slip_env identify ...`` (arguments after the word ``identify``). Returns the exit
    code: 0 on success, 2 with a one-line error on stderr for bad input (nothing written)."""
    try:
        args = build_parser().parse_args(list(sys.argv[1:] if argv is None else argv))
    except _ArgError as e:
        print(f"identify: error: {e}", file=sys.stderr)
        return 2
    except SystemExit as e:  # --help
        return int(e.code or 0)
    try:
        out = Path(args.out)
        if out.suffix != ".toml":
            raise IdentificationError(f"--out must be a .toml path, got {args.out!r}")
        for label, p in (("--out", out), ("--plot", Path(args.plot) if args.plot else None)):
            if p is not None and not p.parent.resolve().is_dir():
                raise IdentificationError(f"{label}: directory {str(p.parent)!r} does not exist")
        if args.height is not None:
            check_range("--height", args.height, 0.0, 3.0, False, True)
        if args.mass is not None:
            check_range("--mass", args.mass, 0.0, 500.0, False, True)
        check_range("--v-ref", args.v_ref, 0.0, 15.0, False, True)
        if args.belt_speed is not None:
            check_range("--belt-speed", args.belt_speed, 0.0, 15.0)
        data = read_trial(args.csv)
        ident = identify(data, mass_kg=args.mass, v_ref_mps=args.v_ref, belt_speed_mps=args.belt_speed)
        p = to_participant(ident, name=args.name or out.stem, height_m=args.height)
    except ValueError as e:  # IdentificationError and range errors
        print(f"identify: error: {str(e).splitlines()[0]}", file=sys.stderr)
        return 2
    plot_tmp = None
    try:
        if args.plot:
            plot_path = Path(args.plot)
            plot_tmp = plot_path.with_name(f".{plot_path.stem}.{os.getpid()}.tmp{plot_path.suffix or '.png'}")
            plot_identification(ident, plot_tmp)
        _atomic_write(out, lambda tmp: save_participant(p, tmp, toml_comment(ident, str(args.csv))))
        if plot_tmp is not None:
            os.replace(plot_tmp, args.plot)
            plot_tmp = None
    finally:
        if plot_tmp is not None and plot_tmp.exists():
            plot_tmp.unlink()
    e = ident.experiment
    print(f"identified {p.name} from {args.csv}: {ident.n_steps} complete steps at {ident.rate_hz:.6g} Hz")
    print(f"  m = {ident.mass_kg:.4g} kg ({ident.mass_source})")
    print(f"  k = {ident.k_n_per_m:.6g} N/m, c = {ident.c_ns_per_m:.6g} N s/m, L0 = {ident.l0_m:.6g} m, "
          f"f_push = {ident.f_push_n:.5g} N; R^2 = {ident.r2:.6f}, RMS = {ident.rms_n:.3f} N")
    print(f"  apex: theta0 = {ident.theta0_deg:.4f} deg, vx0 = {ident.vx0_mps:.4f} m/s, y0 = {ident.y0_m:.4f} m; "
          f"E_ref = {ident.flight_energy_j:.2f} J")
    print(f"  targets: stride {e.stride_m:.4f} m (SD {e.stride_sd_m:.3g}), cadence {e.cadence_hz:.4f} steps/s "
          f"(SD {e.cadence_sd_hz:.3g}), amplitude {e.amplitude_mm:.2f} mm (SD {e.amplitude_sd_mm:.3g})")
    print(f"  base gains: {p.base_gains_source}")
    try:
        from .simulate import simulate

        run = simulate(p, duration_s=60.0)
        s = run.summary
        print(f"  check: simulate({out.name}, 60 s): {s.status}, stride {s.stride_m:.4f} m, cadence "
              f"{s.cadence_hz:.4f} steps/s, speed {s.speed_mps:.4f} m/s")
    except Exception as ex:  # informative only; the identification itself succeeded
        print(f"  check: simulate({out.name}) raised {type(ex).__name__}: {ex}")
    print(f"wrote {out}" + (f" and {args.plot}" if args.plot else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(cli_identify())
