"""Synthetic treadmill trials made by the simulator, for testing :mod:`slip_env.identify`.

A trial is one simulated run (reference integrator, :func:`slip_env.trajectory.sample_trajectory`)
sampled at ``rate_hz`` after a warm-up (the tactics need 15-30 s to settle from Table 2's apex),
converted to the treadmill frame, optionally with noise, and written as CSV with the columns of
:data:`CSV_COLUMNS` (one row per sample):

=========  ====  ==========================================================================
column     unit  meaning
=========  ====  ==========================================================================
time_s     s     sample time, 0 at the first sample, uniform (1 / rate_hz)
grf_x_n    N     ground reaction force on the runner, horizontal (+ = forward), 0 in flight
grf_y_n    N     ground reaction force, vertical (+ = up), 0 in flight
cop_x_m    m     centre of pressure along the belt (treadmill frame); in flight the last
                 contact point, carried backwards with the belt
cog_x_m    m     centre of gravity along the belt (treadmill frame)
cog_y_m    m     centre of gravity height above the belt surface
=========  ====  ==========================================================================

**Frame.** The simulator runs over ground (foot fixed during stance, the runner advances at about
v_ref). A treadmill trial is recorded in the laboratory frame, where the belt surface moves
backwards at the belt speed v_b and the runner stays in place on average. The trial is written in
that frame: ``x_lab = x_ground - v_b t - x0`` (x0 = the COG's ground x at the first sample), so
the COP moves backwards at v_b during every stance and the COG oscillates about a slowly drifting
mean (drift = (mean running speed - v_b) t, a few cm per minute). Forces and heights are the same
in both frames. ``v_b`` defaults to the participant's v_ref (2.22 m/s, section 4.1).
:mod:`slip_env.identify` assumes this frame and the same belt speed (its ``--belt-speed``,
default ``--v-ref``); a trial recorded over ground is read with belt speed 0.

**Noise** ``(force_frac, position_m)``: independent Gaussian noise, SD ``force_frac`` x the trial's
peak resultant GRF on grf_x_n and grf_y_n (in flight too), and SD ``position_m`` on cop_x_m,
cog_x_m and cog_y_m. :data:`NOISY` = (0.01, 0.001) is the identification benchmark's "1 % on forces, 1 mm on
positions". The same seed gives the same trial.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..checks import check_range
from ..files import atomic_write
from ..model.layout import RECORD
from ..model.options import DEFAULT_OPTIONS, ModelOptions
from ..model.participants import Participant, get_participant
from ..simulate import DURATION_RANGE, check_duration
from ..trajectory import sample_trajectory
from .trial import REQUIRED_COLUMNS

CSV_COLUMNS = REQUIRED_COLUMNS
"""Columns of a treadmill trial CSV, in this order."""

NOISE_FREE = (0.0, 0.0)
NOISY = (0.01, 0.001)
"""The noisy trial of the identification benchmark: force SD 1 % of the peak resultant GRF, position SD 1 mm."""

WARMUP_S = 40.0
"""Default simulated time discarded before the trial (s): P1-P4 settle within 14.7-27.4 s
(``Summary.settling_time_s`` of their Table 4 runs)."""


def _window_stats(run, t0: float, t1: float, amplitude_mode: str) -> dict[str, Any]:
    """The simulator's own step statistics restricted to what a trial over [t0, t1] shows.

    A step is *complete* if its whole stance and a sample of flight on each side lie in the trial;
    stride and cadence use consecutive complete steps, amplitude the complete steps whose
    neighbours are complete too (so both apexes are in the trial) -- the same rules as
    :mod:`slip_env.identify`.
    """
    rec = RECORD.columns(run.records[: run.n_complete])
    td = rec["touchdown_time_s"]
    lo = rec["liftoff_time_s"]
    comp = (td > t0) & (lo < t1)
    idx = np.flatnonzero(comp)
    pairs = idx[1:][np.diff(idx) == 1]
    amp_i = np.array([i for i in idx if i - 1 in set(idx) and i + 1 in set(idx)], dtype=int)
    th = rec["theta_rad"][idx]
    foot = rec["touchdown_x_m"][idx] + run.participant.l0_m * np.sin(th)

    def ms(v: np.ndarray) -> tuple[float, float]:
        return (float(v.mean()), float(v.std(ddof=1))) if v.size > 1 else (math.nan, math.nan)

    stride, stride_sd = ms(rec["stride_m"][pairs])
    foot_stride, foot_stride_sd = ms(np.diff(foot)[np.diff(idx) == 1])
    cad, cad_sd = ms(1.0 / rec["period_s"][pairs])
    amp, amp_sd = ms(rec["amplitude_m"][amp_i])
    k_mean, k_sd = ms(rec["k_n_per_m"][idx])
    f_mean, f_sd = ms(rec["f_in_n"][idx])
    th_mean, th_sd = ms(np.degrees(th))
    # apex state of the flights between complete steps (start apex of step i = apex of step i-1)
    ap = idx[:-1][np.diff(idx) == 1]
    return {
        "n_steps": int(idx.size),
        "k_n_per_m": k_mean, "k_sd_n_per_m": k_sd,
        "f_in_n": f_mean, "f_in_sd_n": f_sd,
        "theta_deg": th_mean, "theta_sd_deg": th_sd,
        "stride_m": stride, "stride_sd_m": stride_sd,
        "foot_stride_m": foot_stride, "foot_stride_sd_m": foot_stride_sd,
        "cadence_hz": cad, "cadence_sd_hz": cad_sd,
        "amplitude_mm": amp * 1e3, "amplitude_sd_mm": amp_sd * 1e3,
        "apex_height_m": float(rec["apex_height_m"][ap].mean()) if ap.size else math.nan,
        "apex_speed_mps": float(rec["apex_speed_mps"][ap].mean()) if ap.size else math.nan,
        "energy_j": float(rec["energy_j"][ap].mean()) if ap.size else math.nan,
        "speed_mps": float(rec["speed_mps"][pairs].mean()) if pairs.size else math.nan,
        "amplitude_mode": amplitude_mode,
    }


def synthetic_trial(participant: str | Participant = "P1", *, duration_s: float = 120.0, rate_hz: float = 1000.0,
                    noise: Sequence[float] = NOISE_FREE, seed: int = 0, warmup_s: float = WARMUP_S,
                    belt_speed_mps: float | None = None, weights: Sequence[float] | None = None,
                    e_ref_j: float | None = None, options: ModelOptions = DEFAULT_OPTIONS,
                    **overrides: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Make a synthetic treadmill trial in memory.

    Args:
        participant, weights, e_ref_j, options, **overrides: the run, as :func:`slip_env.simulate`
            (Table 4 weights and E_ref by default).
        duration_s: length of the trial (s), (0, 3600]; ``warmup_s`` (s, [0, 3600]) is simulated
            before it and discarded.
        rate_hz: sampling rate (Hz), [1, 1e5].
        noise: ``(force_frac, position_m)`` (see module docstring), each >= 0.
        seed: seed of the noise generator.
        belt_speed_mps: belt speed v_b (m/s) of the treadmill frame, [0, 15]; ``None`` = v_ref.

    Returns:
        (columns, truth): ``columns`` maps each name of :data:`CSV_COLUMNS` to a float64 array;
        ``truth`` holds the known parameters (``mass_kg``, ``k_n_per_m`` = mean k of the trial's
        steps -- the speed tactic moves k away from Table 1 --, ``c_ns_per_m``, ``l0_m``, ``f_in_n``,
        ``theta_deg``), the simulator's statistics over the trial's steps (:func:`_window_stats`),
        the run's own ``summary`` (last ``window_s`` of the run, as a dict), ``belt_speed_mps``,
        ``noise``, ``seed`` and ``participant``.
    """
    dur = check_duration(duration_s)
    warm = check_range("warmup_s", warmup_s, *DURATION_RANGE, True, True)
    if len(noise) != 2:
        raise ValueError(f"noise must be (force_frac, position_m), got {noise!r}")
    f_noise = check_range("noise[0] (force fraction)", noise[0], 0.0, 1.0)
    p_noise = check_range("noise[1] (position SD, m)", noise[1], 0.0, 1.0)
    p = get_participant(participant, **overrides)
    v_b = p.v_ref_mps if belt_speed_mps is None else check_range("belt_speed_mps", belt_speed_mps, 0.0, 15.0)
    traj = sample_trajectory(p, weights, e_ref_j, duration_s=warm + dur, options=options, rate_hz=rate_hz)
    run = traj["run"]
    if run.status != "ok":
        raise ValueError(f"the simulated run of {p.name} failed ({run.status}); no trial written")
    cols, t_range = treadmill_frame(traj, warm, dur, v_b)
    add_noise(cols, f_noise, p_noise, seed)
    truth = {
        "participant": p.name,
        "mass_kg": p.mass_kg,
        "c_ns_per_m": p.c_ns_per_m,
        "l0_m": p.l0_m,
        "table1_k_n_per_m": p.k_n_per_m,
        "belt_speed_mps": v_b,
        "v_ref_mps": p.v_ref_mps,
        "noise": (f_noise, p_noise),
        "seed": int(seed),
        "rate_hz": float(rate_hz),
        "duration_s": dur,
        "warmup_s": warm,
        "summary": run.summary.as_dict(),
    }
    truth.update(_window_stats(run, *t_range, options.amplitude))
    return cols, truth


def treadmill_frame(traj: dict[str, Any], warm_s: float, duration_s: float, belt_speed_mps: float
                    ) -> tuple[dict[str, np.ndarray], tuple[float, float]]:
    """The samples of ``traj`` (:func:`slip_env.trajectory.sample_trajectory`) in
    [warm_s, warm_s + duration_s], moved into the treadmill frame (module docstring), as the CSV's
    columns; also the (first, last) sample time of the trial in the run's time."""
    t = traj["time_s"]
    i0 = int(np.searchsorted(t, warm_s - 1e-9))
    i1 = int(np.searchsorted(t, warm_s + duration_s + 1e-9))
    sl = slice(i0, i1)
    ts = t[sl]
    t0 = float(ts[0])
    x0 = float(traj["cog_x_m"][i0])
    shift = x0 + belt_speed_mps * (ts - t0)
    cols = {
        "time_s": ts - t0,
        "grf_x_n": traj["grf_x_n"][sl].copy(),
        "grf_y_n": traj["grf_y_n"][sl].copy(),
        "cop_x_m": traj["cop_x_m"][sl] - shift,
        "cog_x_m": traj["cog_x_m"][sl] - shift,
        "cog_y_m": traj["cog_y_m"][sl].copy(),
    }
    return cols, (t0, float(ts[-1]))


def add_noise(cols: dict[str, np.ndarray], force_frac: float, position_m: float, seed: int) -> None:
    """Independent Gaussian noise (module docstring, "Noise") added to the columns in place."""
    rng = np.random.default_rng(seed)
    n = cols["time_s"].size
    if force_frac > 0.0:
        peak = float(np.hypot(cols["grf_x_n"], cols["grf_y_n"]).max())
        for name in ("grf_x_n", "grf_y_n"):
            cols[name] = cols[name] + rng.normal(0.0, force_frac * peak, n)
    if position_m > 0.0:
        for name in ("cop_x_m", "cog_x_m", "cog_y_m"):
            cols[name] = cols[name] + rng.normal(0.0, position_m, n)


def write_trial_csv(cols: dict[str, np.ndarray], path: str | Path) -> None:
    """Write trial columns (:data:`CSV_COLUMNS`) as CSV with a header row; atomic (temp + rename)."""
    path = Path(path)
    data = np.column_stack([cols[name] for name in CSV_COLUMNS])
    atomic_write(path, lambda tmp: np.savetxt(tmp, data, delimiter=",", header=",".join(CSV_COLUMNS), comments="",
                                              fmt="%.10g"))


def write_synthetic_trial(participant: str | Participant, path: str | Path, *, duration_s: float = 120.0,
                          rate_hz: float = 1000.0, noise: Sequence[float] = NOISE_FREE, seed: int = 0,
                          **kwargs: Any) -> dict[str, Any]:
    """Write a synthetic treadmill trial CSV (see the module docstring for the format and frame).

    Takes the arguments of :func:`synthetic_trial` and returns its ``truth`` dict.
    """
    cols, truth = synthetic_trial(participant, duration_s=duration_s, rate_hz=rate_hz, noise=noise, seed=seed, **kwargs)
    write_trial_csv(cols, path)
    return truth


__all__ = ["CSV_COLUMNS", "NOISE_FREE", "NOISY", "WARMUP_S", "synthetic_trial", "write_synthetic_trial",
           "write_trial_csv"]
