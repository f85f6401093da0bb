"""The steady-state summary of a run (layout ``SUMMARY``, ``U_*``), from its records: the compiled
rule behind every run's summary (``kernel.summarize``)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import actuators, indices, layout
from .indices import (P_AREF, P_PMODE, P_SETTLE, P_VREF, P_WINDOW, R_AMP, R_APEX_T, R_E, R_PERIOD, R_SPEED, R_STRIDE, ST_OK, S_F, S_K, U_AMP, U_AMP_SD, U_CAD, U_CAD_SD, U_E_MEAN, U_F_END, U_K_END, U_NSTEPS, U_NWIN, U_SETTLE, U_SETTLED, U_SPEED, U_SPEED_SD, U_STATUS, U_STRIDE, U_STRIDE_SD, U_TH_END, U_T_END)
from .jit import refresh_stale_cache, source_stamp

from .actuators import PM_OFF, landing_angle


@njit(cache=True)
def summarize(recs, n, status, par, state, out):
    """Steady-state summary over the last ``window_s`` of the run (steps with a stride, i.e.
    from the second step on, whose apex time is >= t_end - window_s); settling time."""
    out[:] = 0.0
    out[U_STATUS] = status
    out[U_NSTEPS] = n
    n_ok = n if status == ST_OK else n - 1  # the failing step has no complete record
    t_end = recs[n_ok - 1, R_APEX_T] if n_ok > 0 else 0.0
    out[U_T_END] = t_end
    out[U_K_END] = state[S_K]
    out[U_TH_END] = landing_angle(state, par)
    out[U_F_END] = state[S_F]
    t_start = t_end - par[P_WINDOW]
    cnt = 0
    s_str = 0.0
    s_cad = 0.0
    s_spd = 0.0
    s_amp = 0.0
    s_e = 0.0
    for i in range(1, n_ok):
        if recs[i, R_APEX_T] >= t_start:
            cnt += 1
            s_str += recs[i, R_STRIDE]
            s_cad += 1.0 / recs[i, R_PERIOD]
            s_spd += recs[i, R_SPEED]
            s_amp += recs[i, R_AMP]
            s_e += recs[i, R_E]
    out[U_NWIN] = cnt
    if cnt == 0:
        return
    m_str = s_str / cnt
    m_cad = s_cad / cnt
    m_spd = s_spd / cnt
    m_amp = s_amp / cnt
    q_str = 0.0
    q_cad = 0.0
    q_spd = 0.0
    q_amp = 0.0
    for i in range(1, n_ok):
        if recs[i, R_APEX_T] >= t_start:
            q_str += (recs[i, R_STRIDE] - m_str) ** 2
            q_cad += (1.0 / recs[i, R_PERIOD] - m_cad) ** 2
            q_spd += (recs[i, R_SPEED] - m_spd) ** 2
            q_amp += (recs[i, R_AMP] - m_amp) ** 2
    dd = cnt - 1 if cnt > 1 else 1
    out[U_STRIDE] = m_str
    out[U_STRIDE_SD] = math.sqrt(q_str / dd)
    out[U_CAD] = m_cad
    out[U_CAD_SD] = math.sqrt(q_cad / dd)
    out[U_SPEED] = m_spd
    out[U_SPEED_SD] = math.sqrt(q_spd / dd)
    out[U_AMP] = m_amp
    out[U_AMP_SD] = math.sqrt(q_amp / dd)
    out[U_E_MEAN] = s_e / cnt
    # settling: the apex time of the last step outside the band (speed vs v_ref, stride vs mean)
    tol = par[P_SETTLE]
    vref = par[P_VREF]
    last_bad = -1
    amp_too = par[P_PMODE] != PM_OFF  # with T_p, the amplitude settles too (within tol of A_ref)
    aref = par[P_AREF]
    for i in range(1, n_ok):
        if abs(recs[i, R_SPEED] - vref) > tol * vref or abs(recs[i, R_STRIDE] - m_str) > tol * m_str:
            last_bad = i
        elif amp_too and abs(recs[i, R_AMP] - aref) > tol * aref:
            last_bad = i
    if status != ST_OK or last_bad == n_ok - 1:
        out[U_SETTLE] = t_end
        out[U_SETTLED] = 0.0
    else:
        out[U_SETTLE] = recs[last_bad, R_APEX_T] if last_bad >= 0 else 0.0
        out[U_SETTLED] = 1.0



# --------------------------------------------------------------------------- cache guard
DEPENDENCY_STAMP = source_stamp(layout, indices, actuators)
"""Fingerprint of the sources this module's machine code depends on (:mod:`slip_env.model.jit`)."""


@njit(cache=True)
def dependency_stamp():
    return DEPENDENCY_STAMP


refresh_stale_cache(dependency_stamp, globals(), DEPENDENCY_STAMP)
