"""Stages 6-8 of the pipeline: the mass, the touchdown geometry, the flights (apex state and
energy) and the gait targets, with the simulator's definitions (package docstring, steps 6-8)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..measure import amplitude_m, mean_sd
from ..model.participants import G_MPS2, GaitStats
from .config import IdentificationError, IdentifyConfig
from .stances import Signals, Stance, edge_trim_samples


@dataclass(frozen=True)
class Flight:
    """The flight between two consecutive complete stances: apex time and height, horizontal
    speed, and the flight energy 1/2 m vx^2 + m g y at the apex."""

    t_ap_s: float
    y_ap_m: float
    vx_mps: float
    energy_j: float


@dataclass(frozen=True)
class Gait:
    """The trial's targets (Table 5's quantities; amplitude in mm) and its mean speed over the belt."""

    experiment: GaitStats
    speed_mps: float


def peak(t: np.ndarray, y: np.ndarray, i: int) -> tuple[float, float]:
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


def estimate_mass(sig: Signals, complete: list[tuple[int, int]], mass_kg: float | None) -> tuple[float, str]:
    """Step 6: ``mass_kg`` if given, else the mean filtered vertical GRF over whole cycles (first to
    last complete touchdown) / g. Returns (mass, how it was found)."""
    if mass_kg is not None:
        return float(mass_kg), "--mass"
    i_first, i_last = complete[0][0], complete[-1][0]
    m = float(sig.fy[i_first:i_last].mean() / G_MPS2)
    if not (math.isfinite(m) and m > 0):
        raise IdentificationError(f"mass from the mean vertical GRF is {m:.6g} kg (must be > 0); give --mass")
    return m, f"mean vertical GRF over {len(complete) - 1} whole cycles / g (g = {G_MPS2} m/s^2)"


def touchdown_geometry(sig: Signals, stances: list[Stance], l0_m: float, config: IdentifyConfig) -> None:
    """Step 7 (landing angle): each stance's theta at touchdown (the leg angle where l falls to
    the fitted L0, else at the 50 N crossing), touchdown height and lowest COG height."""
    t, gx, gy = sig.t, sig.gx, sig.gy
    for s in stances:
        i_c = int(np.flatnonzero(s.contact)[0])
        if config.contact_rule == "leg_length" and 0 < i_c and s.l[i_c - 1] > l0_m >= s.l[i_c]:
            w = (s.l[i_c - 1] - l0_m) / (s.l[i_c - 1] - s.l[i_c])
            g0 = s.e0 + i_c - 1
            x_td = gx[g0] + w * (gx[g0 + 1] - gx[g0])
            y_td = gy[g0] + w * (gy[g0 + 1] - gy[g0])
        else:
            x_td = float(np.interp(s.t_td, t, gx))
            y_td = float(np.interp(s.t_td, t, gy))
        s.theta_deg = math.degrees(math.atan2(s.foot_m - x_td, y_td))
        s.y_td_m = float(y_td)
        i_min = s.a + int(np.argmin(gy[s.a:s.b]))
        s.y_min_m = peak(t, gy, i_min)[1]


def impulse_speeds(sig: Signals, i_ap: list[int], mass_kg: float) -> list[float]:
    """The centre of mass's horizontal speed in each flight (``config.apex_speed = "impulse"``), from
    the horizontal GRF. In flight the centre of mass moves at a constant horizontal speed v; over the
    cycle from one apex (sample ``i_ap[j]``) to the next its speed is v_j + I(t), I(t) the integral of
    F_x / m from the first apex (trapezoid rule), and its mean speed over the cycle is taken as the
    COG's there, (x(end) - x(start)) / T. So v_j = (x(end) - x(start)) / T - mean(I) and the next
    flight's v_(j+1) = v_j + I(end). A flight between two cycles gets the mean of its two values."""
    t, fx, gx = sig.t, sig.fx, sig.gx
    if len(i_ap) < 2:
        raise IdentificationError(f"the impulse apex speed needs at least 2 flights, got {len(i_ap)}")
    est: list[list[float]] = [[] for _ in i_ap]
    for j, (i0, i1) in enumerate(zip(i_ap[:-1], i_ap[1:])):
        tt, a = t[i0:i1 + 1], fx[i0:i1 + 1] / mass_kg
        dt = np.diff(tt)
        dv = np.concatenate(([0.0], np.cumsum(0.5 * (a[1:] + a[:-1]) * dt)))
        T = float(tt[-1] - tt[0])
        mean_dv = float(np.sum(0.5 * (dv[1:] + dv[:-1]) * dt)) / T
        v0 = float(gx[i1] - gx[i0]) / T - mean_dv
        est[j].append(v0)
        est[j + 1].append(v0 + float(dv[-1]))
    return [float(np.mean(e)) for e in est]


def flights_between(sig: Signals, stances: list[Stance], mass_kg: float, config: IdentifyConfig) -> list[Flight]:
    """Step 7 (apex state): the apex and horizontal speed of each flight between consecutive
    complete stances (speed per ``config.apex_speed``: ``cog`` = a line fitted to x over the
    flight's middle; ``impulse`` = :func:`impulse_speeds`)."""
    t, gx, gy = sig.t, sig.gx, sig.gy
    n_trim = edge_trim_samples(sig, config)
    m = mass_kg
    apexes, speeds, i_aps = [], [], []
    for s0, s1 in zip(stances[:-1], stances[1:]):
        a, b = s0.b, s1.a
        if b - a < 3:
            raise IdentificationError(f"flight at t = {t[a]:.3f} s has {b - a} sample(s); stance detection failed")
        i_ap = a + int(np.argmax(gy[a:b]))
        apexes.append(peak(t, gy, i_ap))
        i_aps.append(i_ap)
        lo, hi = a + min(n_trim, (b - a) // 4), b - min(n_trim, (b - a) // 4)
        speeds.append(float(np.polyfit(t[lo:hi] - t[lo], gx[lo:hi], 1)[0]) if hi - lo >= 2
                      else float(np.gradient(gx, sig.dt)[i_ap]))
    if config.apex_speed == "impulse":
        speeds = impulse_speeds(sig, i_aps, m)
    return [Flight(t_ap_s=t_ap, y_ap_m=y_ap, vx_mps=vx, energy_j=0.5 * m * vx * vx + m * G_MPS2 * y_ap)
            for (t_ap, y_ap), vx in zip(apexes, speeds)]


def gait_targets(stances: list[Stance], flights: list[Flight], belt_speed_mps: float,
                 config: IdentifyConfig) -> Gait:
    """Step 8: stride = distance between consecutive landing points (belt frame), cadence = 1 /
    time between consecutive touchdowns, amplitude per ``config.amplitude`` (the steps whose two
    apexes are both in the trial); mean and SD (ddof 1)."""
    strides = [s1.foot_m - s0.foot_m for s0, s1 in zip(stances[:-1], stances[1:])]
    periods = [s1.t_td - s0.t_td for s0, s1 in zip(stances[:-1], stances[1:])]
    amps = [float(amplitude_m(max(flights[j - 1].y_ap_m, flights[j].y_ap_m), stances[j].y_min_m, flights[j].y_ap_m,
                              stances[j].y_td_m, config.amplitude)) for j in range(1, len(stances) - 1)]
    if len(amps) < 2:
        raise IdentificationError(f"only {len(stances)} complete steps; need at least 4 for the amplitude")
    stride, stride_sd = mean_sd(strides)
    cad, cad_sd = mean_sd([1.0 / p for p in periods])
    amp, amp_sd = mean_sd(amps)
    if not (stride > 0):
        raise IdentificationError(f"mean stride {stride:.4g} m is not positive; check the belt speed "
                                  f"({belt_speed_mps:g} m/s) and the x direction")
    experiment = GaitStats(stride_m=stride, stride_sd_m=stride_sd, cadence_hz=cad, cadence_sd_hz=cad_sd,
                           amplitude_mm=amp * 1e3, amplitude_sd_mm=amp_sd * 1e3)
    speed = float((stances[-1].foot_m - stances[0].foot_m) / (stances[-1].t_td - stances[0].t_td))
    return Gait(experiment=experiment, speed_mps=speed)
