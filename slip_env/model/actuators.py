"""What the tactics' actuators set for the next step, read from a runner's state: the landing
angle, the leg's rest length and the push-off's angle (with the fourth tactic's control p on the
one ``potential_tactic`` names). Shared by the step (``kernel``) and the summary (``summary``)."""

from __future__ import annotations

from numba import njit

from . import indices, layout
from .indices import P_L0, P_PMODE, S_P, S_TH
from .jit import refresh_stale_cache, source_stamp

PM_OFF, PM_LANDING_ANGLE, PM_REST_LENGTH, PM_PUSH_ANGLE = 0.0, 1.0, 2.0, 3.0
"""Codes of ``ModelOptions.potential_tactic`` (``par[P_PMODE]``): what T_p's control p offsets."""


@njit(cache=True, inline="always")
def landing_angle(state, par):
    """The landing angle of the next step (rad): theta, plus T_p's control p when T_p drives the
    landing angle."""
    if par[P_PMODE] == PM_LANDING_ANGLE:
        return state[S_TH] + state[S_P]
    return state[S_TH]


@njit(cache=True, inline="always")
def rest_length(state, par):
    """The leg's rest length for the next step (m): L0, plus T_p's control p when T_p drives the
    rest length."""
    if par[P_PMODE] == PM_REST_LENGTH:
        return par[P_L0] + state[S_P]
    return par[P_L0]


@njit(cache=True, inline="always")
def push_angle(state, par):
    """The push-off's forward angle from the leg's axis for the next step (rad): T_p's control p
    when T_p drives the push-off's direction, else 0 (the paper's push along the leg)."""
    if par[P_PMODE] == PM_PUSH_ANGLE:
        return state[S_P]
    return 0.0



# --------------------------------------------------------------------------- cache guard
DEPENDENCY_STAMP = source_stamp(layout, indices)
"""Fingerprint of the sources this module's machine code depends on (:mod:`slip_env.model.jit`)."""


@njit(cache=True)
def dependency_stamp():
    return DEPENDENCY_STAMP


refresh_stale_cache(dependency_stamp, globals(), DEPENDENCY_STAMP)
