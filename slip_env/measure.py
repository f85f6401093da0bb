"""How a run is measured: the steady-state window, amplitude, the accuracy target, the speed
objective and the match error. Each rule is defined here once; everything that measures (the
metrics, the evaluator, the tuners, identification, the comparison) calls it.

The compiled kernel keeps its own twin of the window and amplitude rules
(:func:`slip_env.model.kernel.summarize`, ``post_stance``), because compiled code cannot call
these; the tests hold the two equal.

Steady-state window (docs/MODEL.md, "Metrics")
    The last ``window_s`` seconds of a run (``ModelOptions.window_s``, default 20 s): the complete
    steps ``i >= 1`` (the first step has no previous touchdown, hence no stride) whose apex time is
    at least ``t_end - window_s``, ``t_end`` being the apex time of the last complete step
    (:func:`window_mask`). A learner that must decide while the run is still going cannot know
    ``t_end``; its causal version is ``apex time >= duration_s - window_s`` (:func:`in_online_window`),
    which differs from the offline window by at most the last step.

Accuracy target
    ``|stride error| <= 2 mm`` and ``|cadence error| <= 0.01 steps/s`` against the experimental
    means of Table 5 (the paper's own accuracy, Table 5: up to 4 mm and 0.01 steps/s).

Time to target (an online tuner's speed)
    The apex time of the first step from which on every step's stride is within the stride
    tolerance (2 mm) of the target until the end of the run (:func:`time_to_target`); None if
    the last step's is not. Per-step strides, not window means: the time after which a runner
    is, step by step, running the target stride.

Speed objective (the grid's best match, section 3.2.3)
    ``|speed - v_ref| <= 0.002 m/s`` over the window, on top of no fall and ``settled``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .model.layout import RECORD
from .model.options import AMPLITUDES

STRIDE_TOL_M = 0.002
"""Stride tolerance of the accuracy target (2 mm; the paper reached up to 4 mm, Table 5)."""

CADENCE_TOL_HZ = 0.01
"""Cadence tolerance of the accuracy target (0.01 steps/s, the paper's accuracy, Table 5)."""

AMPLITUDE_TOL_M = 0.002
"""Amplitude tolerance of the accuracy target when the amplitude is matched too
(``--match stride,cadence,amplitude``): 2 mm (docs/MODEL.md, "The fourth tactic")."""

MATCH_QUANTITIES = ("stride", "cadence", "amplitude")
"""What a tuner can be asked to match (``train.py --match``); the default is stride and cadence,
the paper's Table 5 criterion."""

DEFAULT_MATCH = ("stride", "cadence")


def check_match(match: Any) -> tuple[str, ...]:
    """Validate a ``--match`` value (a comma-separated string or a sequence): stride and cadence
    always, amplitude optionally."""
    items = tuple(x.strip() for x in (match.split(",") if isinstance(match, str) else match))
    if not items or any(x not in MATCH_QUANTITIES for x in items) or len(set(items)) != len(items) \
            or not {"stride", "cadence"} <= set(items):
        raise ValueError(f"match must be stride,cadence or stride,cadence,amplitude; got {match!r}")
    return tuple(q for q in MATCH_QUANTITIES if q in items)


SPEED_TOL_MPS = 0.002
"""Speed objective: ``|speed_mps - v_ref| <= 0.002 m/s`` (0.09 % of the 2.22 m/s treadmill speed,
section 4.1), with ``speed_mps`` the mean over the window. The speed tactic integrates the speed
error (k += K_k e_v, Eq. 5), so a converged run holds v_ref to ~1e-4 m/s; a run several mm/s off
is still drifting (docs/GRID.md shows what a 0.01 m/s tolerance admits)."""


# --------------------------------------------------------------------------- window
def window_mask(apex_time_s: np.ndarray, window_s: float) -> np.ndarray:
    """Boolean mask over a run's complete steps (apex times in step order): the steps of the
    steady-state window (``i >= 1`` and apex time >= t_end - ``window_s``)."""
    t = np.asarray(apex_time_s, dtype=np.float64)
    mask = np.zeros(t.shape[0], dtype=bool)
    if t.shape[0] == 0:
        return mask
    mask[1:] = t[1:] >= t[-1] - window_s
    return mask


def online_window_start_s(duration_s: float, window_s: float) -> float:
    """Start of the causal steady window (see the module docstring): ``duration_s - window_s``."""
    return float(duration_s) - float(window_s)


def in_online_window(apex_time_s: Any, duration_s: float, window_s: float) -> Any:
    """True where a step's apex time lies in the causal steady window (module docstring)."""
    return np.asarray(apex_time_s) >= online_window_start_s(duration_s, window_s)


def mean_sd(x: np.ndarray) -> tuple[float, float]:
    """Mean and SD (ddof 1; 0 for a single sample) of a window's samples; NaN for none."""
    x = np.asarray(x, dtype=np.float64)
    n = x.shape[0]
    if n == 0:
        return math.nan, math.nan
    m = float(x.mean())
    return m, float(np.sqrt(((x - m) ** 2).sum() / max(n - 1, 1)))


# --------------------------------------------------------------------------- amplitude
def amplitude_m(top_m: Any, min_m: Any, apex_m: Any, touchdown_m: Any, definition: str) -> Any:
    """Per-step COG amplitude (m) under a definition of ``ModelOptions.amplitude``:

    * ``half_peak_to_peak``: (top - lowest) / 2, top = the higher of the step's two apexes;
    * ``peak_to_peak``: top - lowest (section 4.2 read literally);
    * ``apex_above_touchdown``: the apex after the stance above its touchdown height.
    """
    if definition == "half_peak_to_peak":
        return 0.5 * (np.asarray(top_m) - np.asarray(min_m))
    if definition == "peak_to_peak":
        return np.asarray(top_m) - np.asarray(min_m)
    if definition == "apex_above_touchdown":
        return np.asarray(apex_m) - np.asarray(touchdown_m)
    raise ValueError(f"amplitude must be one of {', '.join(AMPLITUDES)}; got {definition!r}")


def record_amplitude_m(records: np.ndarray, definition: str) -> np.ndarray:
    """:func:`amplitude_m` of every step of kernel records (layout ``R_*``)."""
    c = RECORD.columns(np.asarray(records))
    top = np.maximum(c["start_apex_height_m"], c["apex_height_m"])
    return amplitude_m(top, c["min_height_m"], c["apex_height_m"], c["touchdown_height_m"], definition)


# --------------------------------------------------------------------------- target
def meets_target(stride_error_m: float, cadence_error_hz: float, stride_tol_m: float = STRIDE_TOL_M,
                 cadence_tol_hz: float = CADENCE_TOL_HZ, amplitude_error_m: float | None = None,
                 amplitude_tol_m: float = AMPLITUDE_TOL_M) -> bool:
    """The accuracy target: |stride error| <= 2 mm and |cadence error| <= 0.01 steps/s, and
    |amplitude error| <= 2 mm when ``amplitude_error_m`` is given (the amplitude is matched)."""
    ok = abs(stride_error_m) <= stride_tol_m and abs(cadence_error_hz) <= cadence_tol_hz
    if amplitude_error_m is not None:
        ok = ok and abs(amplitude_error_m) <= amplitude_tol_m
    return bool(ok)


def within_tolerance(stride_error_m: Any, cadence_error_hz: Any, stride_tol_m: float = STRIDE_TOL_M,
                     cadence_tol_hz: float = CADENCE_TOL_HZ) -> np.ndarray:
    """:func:`meets_target` elementwise (arrays of errors)."""
    return (np.abs(np.asarray(stride_error_m)) <= stride_tol_m) & (np.abs(np.asarray(cadence_error_hz)) <= cadence_tol_hz)


def time_to_target(apex_time_s: Any, stride_m: Any, target_stride_m: float,
                   stride_tol_m: float = STRIDE_TOL_M) -> tuple[float, int] | None:
    """``(t, steps)``: the time to target of a run (module docstring) and the number of steps
    simulated up to and including that step, or None if the last step is off target. Arguments
    are the run's complete steps in order (apex times in s, strides in m); the first step, which
    has no stride, never counts as on target."""
    t = np.asarray(apex_time_s, dtype=np.float64)
    ok = np.abs(np.asarray(stride_m, dtype=np.float64) - target_stride_m) <= stride_tol_m
    if ok.shape[0] > 0:
        ok[0] = False
    if ok.shape[0] == 0 or not ok[-1]:
        return None
    off = np.flatnonzero(~ok)
    first = int(off[-1]) + 1  # (ok[0] is False, so there is an off-target step)
    return float(t[first]), first + 1


def speed_ok(speed_mps: Any, v_ref_mps: float, speed_tol_mps: float = SPEED_TOL_MPS) -> Any:
    """The speed objective's speed condition, ``|speed - v_ref| <= speed_tol_mps`` (elementwise)."""
    return np.abs(np.asarray(speed_mps) - v_ref_mps) <= speed_tol_mps


def speed_objective_met(ok: Any, settled: Any, speed_mps: Any, v_ref_mps: float,
                        speed_tol_mps: float = SPEED_TOL_MPS) -> Any:
    """The speed objective (elementwise): the run did not fall (``ok``), reached a steady state
    (``settled``) and holds v_ref (:func:`speed_ok`). The grid's best match, CMA-ES, the base-gains
    search and the population's draws all select runs by it."""
    return np.logical_and(np.logical_and(ok, settled), speed_ok(speed_mps, v_ref_mps, speed_tol_mps))


def match_error(stride_m: Any, cadence_hz: Any, stride_target_m: float, cadence_target_hz: float,
                amplitude_m: Any = None, amplitude_target_m: float | None = None) -> Any:
    """Combined stride/cadence error of the grid's best match (dimensionless):
    ``sqrt(((stride - stride*) / stride*)^2 + ((cadence - cadence*) / cadence*)^2)``. Relative
    errors make the two terms commensurable without a tuning constant. With ``amplitude_m`` and
    ``amplitude_target_m`` (the amplitude matched too) the relative amplitude error is a third
    term of the root-sum-square."""
    err = np.hypot((np.asarray(stride_m) - stride_target_m) / stride_target_m,
                   (np.asarray(cadence_hz) - cadence_target_hz) / cadence_target_hz)
    if amplitude_m is not None:
        err = np.hypot(err, (np.asarray(amplitude_m) - amplitude_target_m) / amplitude_target_m)
    return err


__all__ = ["STRIDE_TOL_M", "CADENCE_TOL_HZ", "AMPLITUDE_TOL_M", "MATCH_QUANTITIES", "DEFAULT_MATCH", "check_match", "SPEED_TOL_MPS", "window_mask", "online_window_start_s",
           "in_online_window", "time_to_target", "mean_sd", "amplitude_m", "record_amplitude_m", "meets_target", "within_tolerance",
           "speed_ok", "match_error"]
