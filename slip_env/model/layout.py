"""The layouts of the kernel's flat float64 arrays: one named tuple of columns each, and every
index constant generated from it (:mod:`slip_env.model.indices`, a checked-in generated module).

The compiled kernel works on flat arrays (one row per runner) so that a whole batch is one call.
Each array's columns are declared once here, as ``(KEY, field_name)`` pairs: ``KEY`` makes the
index constant ``<PREFIX>_<KEY>`` used inside compiled code (``P_M``, ``R_APEX_T``, ...; numba
reads them as compile-time constants), ``field_name`` (with its unit) is how code outside the
kernel names the column (``RECORD.index("apex_time_s")``, ``RECORD.columns(records)``).

==========  ==========  ==========================================================
layout      prefix      one row is
==========  ==========  ==========================================================
PARAMS      ``P_``      the parameters of one run (participant, tactics, options)
STATE       ``S_``      a runner at a flight apex, plus the tactics' memory
RECORD      ``R_``      the measurements of one running step
SUMMARY     ``U_``      the steady-state summary of one run
TOUCHDOWN   ``TD_``     the state at touchdown (flight -> stance)
TAKEOFF     ``TO_``     the stance's result at take-off (stance -> flight)
STATUS      ``ST_``     (codes, not columns) how a step or run ended
TACTIC_ROW  ``TC_``     (offsets in PARAMS) one tactic: signal, actuator, gain
==========  ==========  ==========================================================

Numba's on-disk cache freezes these constants into the compiled code of the modules that use
them; :mod:`slip_env.model.jit` recompiles a module whose cache was built with another layout.
"""

from __future__ import annotations

from typing import Iterable

import numpy as np

from .tactics import MAX_TACTICS


class Layout:
    """The named columns of one kind of flat array (see the module docstring).

    Attributes:
        prefix: prefix of the generated index constants.
        keys: the constants' suffixes, in column order.
        fields: the columns' names (with units), in column order.
        size: number of columns.
    """

    def __init__(self, prefix: str, entries: Iterable[tuple[str, str]]):
        entries = tuple(entries)
        self.prefix = prefix
        self.keys = tuple(k for k, _ in entries)
        self.fields = tuple(f for _, f in entries)
        self.size = len(entries)
        if len(set(self.keys)) != self.size or len(set(self.fields)) != self.size:
            raise ValueError(f"layout {prefix}: keys and field names must be unique")
        self._index = {f: i for i, f in enumerate(self.fields)}

    def index(self, field: str) -> int:
        """Column of ``field`` (KeyError naming the layout's fields if unknown)."""
        try:
            return self._index[field]
        except KeyError:
            raise KeyError(f"{field!r} is not a {self.prefix}_ column; columns: {', '.join(self.fields)}") from None

    def constants(self) -> dict[str, int]:
        """``{"<PREFIX>_<KEY>": column}`` for every column."""
        return {f"{self.prefix}_{k}": i for i, k in enumerate(self.keys)}

    def columns(self, array: np.ndarray) -> dict[str, np.ndarray]:
        """Every column of ``array`` (last axis) by field name, as views."""
        return {f: array[..., i] for i, f in enumerate(self.fields)}

    def as_dict(self, row: np.ndarray) -> dict[str, float]:
        """One row as ``{field: float}``."""
        return {f: float(v) for f, v in zip(self.fields, row.tolist())}

    def __repr__(self) -> str:
        return f"Layout({self.prefix!r}, {self.size} columns)"


TACTIC_ROW = Layout("TC", (
    ("SIG", "signal"), ("ACT", "actuator"), ("GAIN", "gain"), ("SCALE", "scale"), ("FROM", "first_update"),
))
"""One tactic's row in the parameters (:data:`slip_env.model.tactics.TACTIC_COLUMNS`): ``TC_*`` are
offsets from the row's start ``P_TACTICS + j * NTC``."""

PARAMS = Layout("P", (
    ("M", "mass_kg"), ("C", "c_ns_per_m"), ("L0", "l0_m"), ("G", "g_mps2"), ("VREF", "v_ref_mps"),
    ("EREF", "e_ref_j"), ("FLOOR", "floor_y_m"), ("MAXST", "max_stance_s"), ("DT", "dt_s"),
    # option codes (ModelOptions.codes) and run settings
    ("SPEED", "speed_measure"), ("EVINIT", "ev_init"), ("TAKEOFF", "takeoff"),
    ("AMP", "amplitude"), ("DUR", "duration_s"), ("WINDOW", "window_s"), ("SETTLE", "settle_tol"),
    # the potential-energy tactic's actuator and reference (docs/MODEL.md, "The fourth tactic"); 0 when it is off
    ("PMODE", "potential_tactic"), ("AREF", "amplitude_ref_m"),
    # the stance scheme (ModelOptions.stance_scheme)
    ("SCHEME", "stance_scheme"),
    # the tactics (slip_env.model.tactics): their number, then MAX_TACTICS rows of TACTIC_ROW
    ("NTAC", "n_tactics"),
    *((("TACTICS" if j == 0 and k == "SIG" else f"T{j}{k}"), f"tactic{j}_{f}")
      for j in range(MAX_TACTICS) for k, f in zip(TACTIC_ROW.keys, TACTIC_ROW.fields)),
))
"""Kernel parameters of one run (``simulate.make_params`` fills them)."""

STATE = Layout("S", (
    ("T", "time_s"), ("X", "x_m"), ("Y", "y_m"), ("VX", "vx_mps"), ("VY", "vy_mps"),
    ("K", "k_n_per_m"), ("TH", "theta_rad"), ("F", "f_in_n"),
    ("EVL", "speed_error_mps"), ("EVP", "speed_error_prev_mps"), ("EL", "energy_j"), ("N", "n_steps"),
    ("TDT", "touchdown_time_s"), ("TDX", "touchdown_x_m"), ("STATUS", "status"),
    # appended for the potential-energy tactic: its control (an offset of the actuated parameter)
    # and the last step's amplitude
    ("P", "p_control"), ("AL", "amplitude_last_m"),
))
"""A runner at its current apex: time, position, velocity, the controls for the next step
(k, theta, f_in), the tactics' memory (last and previous speed error e_v, last energy E), the
number of steps, the last touchdown and the status."""

RECORD = Layout("R", (
    ("TD_T", "touchdown_time_s"), ("TD_X", "touchdown_x_m"), ("LO_T", "liftoff_time_s"), ("APEX_T", "apex_time_s"),
    ("APEX_X", "apex_x_m"), ("APEX_Y", "apex_height_m"), ("APEX_VX", "apex_speed_mps"), ("MIN_Y", "min_height_m"),
    ("SPEED", "speed_mps"), ("E", "energy_j"), ("K", "k_n_per_m"), ("TH", "theta_rad"), ("F", "f_in_n"),
    ("STRIDE", "stride_m"), ("PERIOD", "period_s"), ("AMP", "amplitude_m"), ("TD_Y", "touchdown_height_m"),
    ("MC_T", "max_compression_time_s"), ("START_Y", "start_apex_height_m"),
))
"""One running step (apex to apex): events, measurements and the controls it ran with."""

SUMMARY = Layout("U", (
    ("STATUS", "status"), ("NSTEPS", "n_steps"), ("T_END", "t_end_s"), ("NWIN", "n_window"),
    ("STRIDE", "stride_m"), ("STRIDE_SD", "stride_sd_m"), ("CAD", "cadence_hz"), ("CAD_SD", "cadence_sd_hz"),
    ("SPEED", "speed_mps"), ("SPEED_SD", "speed_sd_mps"), ("AMP", "amplitude_m"), ("AMP_SD", "amplitude_sd_m"),
    ("SETTLE", "settling_time_s"), ("SETTLED", "settled"), ("K_END", "k_end_n_per_m"), ("TH_END", "theta_end_rad"),
    ("F_END", "f_in_end_n"), ("E_MEAN", "energy_mean_j"),
))
"""Steady-state summary of one run (``kernel.summarize``; window: ``ModelOptions.window_s``)."""

TOUCHDOWN = Layout("TD", (
    ("XREL", "x_rel_foot_m"), ("Y", "y_m"), ("VX", "vx_mps"), ("VY", "vy_mps"), ("FOOT", "foot_x_m"),
    ("T", "time_s"), ("X", "x_m"),
))
"""Touchdown: COG relative to the foot, velocity, the foot's x, time and COG x (``kernel.pre_stance``)."""

TAKEOFF = Layout("TO", (
    ("DUR", "stance_s"), ("X", "x_rel_foot_m"), ("Y", "y_m"), ("VX", "vx_mps"), ("VY", "vy_mps"),
    ("T_MC", "max_compression_s"), ("Y_MIN", "min_height_m"),
))
"""Result of a stance (``kernel.stance``): duration, take-off state relative to the foot, time of
maximum compression after touchdown and the lowest COG height."""

STATUS = Layout("ST", (
    ("OK", "ok"), ("APEX_LOW", "apex_below_touchdown"), ("FLOOR", "below_floor"), ("BACK", "backwards"),
    ("NOLIFT", "no_liftoff"), ("NONFINITE", "nonfinite"),
    # appended later (existing codes, stored grids and golden outputs keep their numbers)
    ("ZERO_TIME", "zero_time_step"), ("STEP_LIMIT", "step_limit"), ("TOO_STIFF", "too_stiff"),
))
"""Status codes of a step or run (index = code; docs/MODEL.md, "Falls and failures"). New codes
are only ever appended."""

LAYOUTS = (PARAMS, STATE, RECORD, SUMMARY, TOUCHDOWN, TAKEOFF, STATUS, TACTIC_ROW)

CONSTANTS: dict[str, int] = {}
for _layout in LAYOUTS:
    CONSTANTS.update(_layout.constants())
CONSTANTS.update(NTC=TACTIC_ROW.size, NP=PARAMS.size, NS=STATE.size, NR=RECORD.size, NU=SUMMARY.size, NTD=TOUCHDOWN.size,
                 NTO=TAKEOFF.size)
"""Every index constant of these layouts and each array's width (``NP``, ``NS``, ...): the names
:mod:`slip_env.model.indices` defines (generated from this dict by :func:`constants_source`)."""

STATUS_NAMES = STATUS.fields
RECORD_FIELDS = RECORD.fields
SUMMARY_FIELDS = SUMMARY.fields


# --------------------------------------------------------------------------- generated index modules
def constants_source(constants: dict[str, int], origin: str, command: str) -> str:
    """The text of a generated module defining ``constants`` as plain integers (one line each), so
    that linters, IDEs and readers see every index name; ``origin`` names the layouts' module and
    ``command`` the command that regenerates the file."""
    lines = [f'"""Index constants of the layouts in {origin}: one plain integer per column, so that',
             "linters and IDEs see every name (numba reads them as compile-time constants).", "",
             f"GENERATED by ``{command}``; do not edit by hand. tests/test_layouts.py checks that",
             'regenerating it changes nothing."""', ""]
    lines += [f"{name} = {value}" for name, value in constants.items()]
    return "\n".join(lines) + "\n"


INDICES_COMMAND = "python -m slip_env.regenerate"
"""The command that regenerates :mod:`slip_env.model.indices`."""


def indices_source() -> str:
    """The text :mod:`slip_env.model.indices` must have."""
    return constants_source(CONSTANTS, "slip_env.model.layout", INDICES_COMMAND)


__all__ = ["Layout", "TACTIC_ROW", "PARAMS", "STATE", "RECORD", "SUMMARY", "TOUCHDOWN", "TAKEOFF", "STATUS", "LAYOUTS",
           "CONSTANTS", "STATUS_NAMES", "RECORD_FIELDS", "SUMMARY_FIELDS", "constants_source", "indices_source"]

