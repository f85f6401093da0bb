"""The env's schema: the observation (its entries and bounds), the info row, the per-runner
constants the compiled step reads (layouts ``OBS`` (``O_*``), ``INFO`` (``I_*``) and ``CFG``
(``C_*``), declared once like the kernel's in :mod:`slip_env.model.layout`; their index constants
are the generated module :mod:`slip_env.env.indices`), the action space and the decoding of an
info row (:func:`step_info`). Each version's observation length and space: :mod:`.versions`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from numba import njit

from ..model.layout import Layout, constants_source
from ..model.options import STATUS_NAMES
from ..model.tactics import MAX_TACTICS
from .indices import (I_REWARD, I_STATUS, I_TERM, I_TRUNC, I_STRIDE)

DECISIONS = ("step", "episode")
"""``decision``: a new action every step, or the first action held for the whole episode."""

# --------------------------------------------------------------------------- observation
OBS_SPEC: tuple[tuple[str, str, float, float, str], ...] = (
    # (key, name, low, high, description); float32, finite bounds, values clipped into them
    ("STRIDE", "stride_m", 0.0, 5.0, "last step's stride: touchdown to touchdown distance (m); 0 before the 2nd step"),
    ("CAD", "cadence_hz", 0.0, 20.0,
     "last step's cadence 1/(touchdown to touchdown time) (steps/s); 0 before the 2nd step"),
    ("SPEED", "speed_mps", 0.0, 20.0, "last step's mean speed v_ave (ModelOptions.speed_measure) (m/s); 0 at reset"),
    ("ESTRIDE", "stride_error", -20.0, 20.0, "(stride - target_stride_m) / scale_stride_m; 0 without a stride"),
    ("ECAD", "cadence_error", -20.0, 20.0, "(cadence - target_cadence_hz) / scale_cadence_hz; 0 without a stride"),
    ("ESPEED", "speed_error", -20.0, 20.0, "(v_ave - v_ref) / scale_speed_mps; 0 at reset"),
    ("EENERGY", "energy_error", -20.0, 20.0, "(E - E_ref) / 100 J: last flight's energy minus the E_ref in force"),
    ("K", "k_rel", 0.0, 10.0, "leg stiffness k / participant's k (Table 1)"),
    ("TH", "theta_rad", -1.5, 1.5, "landing angle theta for the next step (rad)"),
    ("F", "f_in_rel", -10.0, 10.0, "push-off force f_in / (m g)"),
    ("Y", "apex_height_m", 0.0, 10.0, "COG height at the current apex (m)"),
    ("VX", "apex_vx_mps", -20.0, 20.0, "horizontal COG speed at the current apex (m/s)"),
    ("EPREV", "speed_error_prev", -20.0, 20.0,
     "the controller's stored previous speed error -e_v(i-1) / scale_speed_mps"),
    ("TIME", "time_frac", 0.0, 1.0, "elapsed simulated time / duration_s"),
)
OBS_SPEC_V1 = OBS_SPEC + (
    # SlipRun-v1 adds the controls in effect and a coarse stride error (what a closed-loop tuner needs)
    ("WK", "w_k_in_effect", -1.0, 1.0, "w_k - 1 of the step just run (its action entry)"),
    ("WTH", "w_theta_in_effect", -1.0, 1.0, "w_theta - 1 of the step just run"),
    ("WF", "w_f_in_effect", -1.0, 1.0, "w_f - 1 of the step just run"),
    ("EACT", "e_ref_in_effect", -1.0, 1.0, "(E_ref - E*) / half span: the energy action of the step just run"),
    ("ESTRIDE_M", "stride_error_coarse", -10.0, 10.0, "(stride - target_stride_m) / 0.1 m; 0 without a stride"),
)
OBS_SPEC_P = (
    # SlipRun-v1 with the fourth tactic (options.potential_tactic on) adds what T_p sees and does
    ("EAMP", "amplitude_error", -20.0, 20.0, "(amplitude - target_amplitude_m) / scale_amplitude_m; 0 at reset"),
    ("PCTL", "p_control", -1.5, 1.5, "T_p's control p for the next step (rad, or m for the rest length)"),
    ("WP", "w_p_in_effect", -1.0, 1.0, "w_p - 1 of the step just run"),
)
OBS = Layout("O", ((k, n) for k, n, *_ in OBS_SPEC_V1 + OBS_SPEC_P))
"""Observation layout; SlipRun-v0's observation is its first ``NO`` entries (:data:`OBS_SPEC`),
SlipRun-v1's its first ``NO_V1`` (:data:`OBS_SPEC_V1`), and v1's with the fourth tactic all ``NO_P``."""
OBS_FIELDS = tuple((n, lo, hi, d) for _, n, lo, hi, d in OBS_SPEC)
"""(name, low, high, description) of each SlipRun-v0 observation entry."""
OBS_NAMES = tuple(f[0] for f in OBS_FIELDS)
OBS_NAMES_V1 = OBS.fields[: len(OBS_SPEC_V1)]
OBS_NAMES_P = OBS.fields
OBS_LOW64 = np.array([f[2] for f in OBS_SPEC_V1 + OBS_SPEC_P], dtype=np.float64)
OBS_HIGH64 = np.array([f[3] for f in OBS_SPEC_V1 + OBS_SPEC_P], dtype=np.float64)
OBS_LOW = OBS_LOW64[: len(OBS_SPEC)].astype(np.float32)
OBS_HIGH = OBS_HIGH64[: len(OBS_SPEC)].astype(np.float32)
ENERGY_OBS_SCALE_J = 100.0
"""Scale of the ``energy_error`` observation (J)."""
STRIDE_OBS_COARSE_M = 0.1
"""Scale of SlipRun-v1's ``stride_error_coarse`` observation (m): +-1 m before it is clipped."""

# --------------------------------------------------------------------------- info
INFO = Layout("I", (
    ("REWARD", "reward"), ("STATUS", "status"), ("TERM", "terminated"), ("TRUNC", "truncated"),
    ("STRIDE", "stride_m"), ("CAD", "cadence_hz"), ("SPEED", "speed_mps"), ("AMP", "amplitude_m"),
    ("ENERGY", "energy_j"), ("APEX_Y", "apex_height_m"), ("APEX_T", "apex_time_s"), ("K", "k_n_per_m"),
    ("TH", "theta_rad"), ("F", "f_in_n"), ("WK", "w_k"), ("WTH", "w_theta"), ("WF", "w_f"), ("EREF", "e_ref_j"),
    ("RSTRIDE", "reward_stride"), ("RCAD", "reward_cadence"), ("RSPEED", "reward_speed"), ("RFALL", "reward_fall"),
    # the fourth tactic's entries (in info only with options.potential_tactic on)
    ("WP", "w_p"), ("PCTL", "p_control"), ("RAMP", "reward_amplitude"),
))
"""One step of one runner: reward, status (index into ``STATUS_NAMES``), terminated, truncated,
then the per-step ``info`` entries (:data:`INFO_KEYS`, and :data:`INFO_KEYS_P` with the fourth
tactic)."""
INFO_KEYS_P = INFO.fields[4:]
"""Per-step ``info`` entries with the fourth tactic on: :data:`INFO_KEYS` and ``w_p``,
``p_control``, ``reward_amplitude``."""
INFO_KEYS = INFO_KEYS_P[:-3]
"""Per-step ``info`` entries (floats), in addition to ``status`` (int, index into
``options.STATUS_NAMES``) and, on a fall only, ``fall_reason`` (its name)."""

# --------------------------------------------------------------------------- per-runner constants
CFG = Layout("C", (
    ("TSTRIDE", "target_stride_m"), ("TCAD", "target_cadence_hz"), ("VREF", "v_ref_mps"),
    ("SSTRIDE", "scale_stride_m"), ("SCAD", "scale_cadence_hz"), ("SSPEED", "scale_speed_mps"),
    ("WSTRIDE", "w_stride"), ("WCAD", "w_cadence"), ("WSPEED", "w_speed"), ("CLIP", "term_clip"),
    ("FALL", "fall_penalty"),
    ("ELOW", "e_ref_low_j"), ("ESPAN", "e_ref_span_j"), ("EREF", "e_ref_j"), ("EACT", "energy_action"),
    ("EPISODE", "episode_decision"), ("K0", "k0_n_per_m"), ("MG", "weight_n"), ("REWARD", "reward_rule"),
    ("FILTER", "control_filter"), ("INCR", "action_increment"),
    # the tactics: their number, whether the fourth (potential) one is on, and each one's K_base
    # (slip_env.model.tactics; signed as the kernel's row takes it)
    ("NT", "n_tactics"), ("PT", "potential_tactic_on"),
    *(("KB" if j == 0 else f"KB{j}", f"tactic{j}_base_gain") for j in range(MAX_TACTICS)),
    # the amplitude (0 when neither the fourth tactic nor the amplitude reward is on)
    ("TAMP", "target_amplitude_m"), ("SAMP", "scale_amplitude_m"), ("WAMP", "w_amplitude"),
))
"""Constants of one runner read by the compiled step (:meth:`RunnerConfig.cfg` fills them)."""

CONSTANTS: dict[str, int] = {**OBS.constants(), **INFO.constants(), **CFG.constants(), "NO": len(OBS_SPEC),
                             "NO_V1": len(OBS_SPEC_V1), "NO_P": OBS.size, "NI": INFO.size, "NC": CFG.size}
"""Every index constant of these layouts (``O_*``, ``I_*``, ``C_*``) and the widths (``NO``: v0's
observation, ``NO_V1``: v1's, ``NO_P``: v1's with the amplitude entries, ``NI``: an info row,
``NC``: a config row): the names :mod:`slip_env.env.indices` defines (generated from this dict)."""
INDICES_COMMAND = "python -m slip_env.regenerate"
"""The command that regenerates :mod:`slip_env.env.indices`."""


def indices_source() -> str:
    """The text :mod:`slip_env.env.indices` must have."""
    return constants_source(CONSTANTS, "slip_env.env.schema", INDICES_COMMAND)


NCTL = MAX_TACTICS + 1
"""Controls per runner: (w_k, w_theta, w_f, E_ref, then the weights of the further tactics: w_p,
...); :func:`control_index` gives a tactic's entry."""


@njit(cache=True, inline="always")
def control_index(j: int) -> int:
    """The entry of tactic ``j``'s weight in a runner's controls (and, with the energy component,
    in its action): E_ref sits after the paper's three weights, the further tactics after it."""
    return j if j < 3 else j + 1
POPULATION = "population"
"""The ``participant`` value that draws a new runner of :mod:`slip_env.population`'s training split
at every reset (:meth:`RunnerConfig.draw`)."""


def action_dim_for(energy_action: bool, n_tactics: int = 3) -> int:
    """Entries of an action: the three weights, E_ref with ``energy_action``, then the further
    tactics' weights (w_p with the fourth tactic, ...)."""
    return (4 if energy_action else 3) + (n_tactics - 3)


def action_space_for(energy_action: bool, n_tactics: int = 3) -> spaces.Box:
    """``Box(-1, 1, (4,))``, or ``(3,)`` without the energy component; one more entry per further
    tactic (w_p, last, with the fourth tactic)."""
    n = action_dim_for(energy_action, n_tactics)
    return spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)


def step_info(row: np.ndarray, amplitude: bool = False) -> tuple[float, bool, bool, dict[str, Any]]:
    """(reward, terminated, truncated, info dict) of one info row (layout I_*): the info dict has
    :data:`INFO_KEYS` (:data:`INFO_KEYS_P` with ``amplitude``: the fourth tactic or the amplitude
    reward on), ``status`` and, on a fall, ``fall_reason``."""
    values = row.tolist()
    info: dict[str, Any] = dict(zip(INFO_KEYS_P if amplitude else INFO_KEYS, values[I_STRIDE:]))
    status = int(values[I_STATUS])
    info["status"] = status
    terminated = values[I_TERM] == 1.0
    if terminated:
        info["fall_reason"] = STATUS_NAMES[status]
    return values[I_REWARD], terminated, values[I_TRUNC] == 1.0, info
