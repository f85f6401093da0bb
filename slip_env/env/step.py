"""The env's compiled step, per batch of runners: the action map into gains and E_ref
(:func:`pre_step`), the observation, the reward terms and the flags after the kernel's step
(:func:`post_step`) and the observation at a reset (:func:`reset_obs`). :class:`RunnerBatch`
(:mod:`slip_env.env.batch`) calls them; the layouts are :mod:`slip_env.env.schema`'s.
"""

from __future__ import annotations

from numba import njit

from .. import strategy
from ..model import indices as model_indices
from ..model import kernel as K
from ..model import layout
from ..model.jit import refresh_stale_cache, source_stamp
from ..strategy import action_from_energy, action_from_weight, clip_action, controls_from_action, weight_from_action
from . import indices, schema, version
from .indices import (O_STRIDE, O_CAD, O_SPEED, O_ESTRIDE, O_ECAD, O_ESPEED, O_EENERGY, O_K, O_TH, O_F, O_Y, O_VX,
                      O_EPREV, O_TIME, O_WK, O_WTH, O_WF, O_EACT, O_ESTRIDE_M, O_EAMP, O_PCTL, O_WP, I_REWARD,
                      I_STATUS, I_TERM, I_TRUNC, I_STRIDE, I_CAD, I_SPEED, I_AMP, I_ENERGY, I_APEX_Y, I_APEX_T, I_K,
                      I_TH, I_F, I_WK, I_WTH, I_WF, I_EREF, I_RSTRIDE, I_RCAD, I_RSPEED, I_RFALL, I_WP, I_PCTL,
                      I_RAMP, C_TSTRIDE, C_TCAD, C_VREF, C_SSTRIDE, C_SCAD, C_SSPEED, C_WSTRIDE, C_WCAD, C_WSPEED,
                      C_CLIP, C_FALL, C_ELOW, C_ESPAN, C_EREF, C_EACT, C_EPISODE, C_K0, C_MG,
                      C_REWARD, C_FILTER, C_INCR, C_NT, C_PT, C_KB, C_TAMP, C_SAMP, C_WAMP, NO, NO_V1)
from .schema import (OBS_LOW64, OBS_HIGH64, ENERGY_OBS_SCALE_J, STRIDE_OBS_COARSE_M, control_index)
from .version import REWARD_PENALTIES


# --------------------------------------------------------------------------- compiled core
@njit(cache=True)
def _fit(x, lo, hi):
    """x clipped into [lo, hi]; NaN becomes 0 (then clipped)."""
    if x != x:
        x = 0.0
    return min(max(x, lo), hi)


@njit(cache=True, inline="always")
def _put(o, j, x):
    """o[j] = x clipped into observation entry j's bounds (OBS_SPEC)."""
    o[j] = _fit(x, OBS_LOW64[j], OBS_HIGH64[j])


@njit(cache=True)
def pre_step(params, states, cfgs, acts, ctls, goal, active):
    """For each active row: map the action to its controls (every step, or only at the first step
    of an episode when decision="episode"), let the controls in effect follow them (SlipRun-v1,
    decision="step": ``u += control_filter (goal - u)``, or with ``action_increment`` s > 0 the
    episode's first action at once and each later one as ``u += s a`` in action units, kept in the
    box; else at once) and write each tactic's K_j = w_j K_j_base and E_ref into the row's
    parameters. The weights of the tactics after the paper's three (w_p with the fourth tactic)
    are the action's last entries, each ``w = 1 + a`` under the same rule
    (:func:`~slip_env.env.schema.control_index`: their controls follow E_ref). ``goal`` (N, NCTL)
    is scratch space."""
    for i in range(params.shape[0]):
        if not active[i]:
            continue
        c = cfgs[i]
        u = ctls[i]
        nt = int(c[C_NT])
        first = 4 if c[C_EACT] == 1.0 else 3  # the action's entry of the fourth tactic
        if c[C_INCR] > 0.0 and c[C_EPISODE] == 0.0 and states[i, K.S_N] == 0.0:
            controls_from_action(acts[i], c[C_ELOW], c[C_ESPAN], c[C_EREF], c[C_EACT] == 1.0, u)  # first: set
            for j in range(3, nt):
                u[j + 1] = weight_from_action(acts[i, first + j - 3])
        elif c[C_INCR] > 0.0 and c[C_EPISODE] == 0.0:  # later: the action is the step's change
            for j in range(3):
                u[j] = min(max(u[j] + c[C_INCR] * clip_action(acts[i, j]), 0.0), 2.0)
            if c[C_EACT] == 1.0:
                step_j = c[C_INCR] * 0.5 * c[C_ESPAN] * clip_action(acts[i, 3])
                u[3] = min(max(u[3] + step_j, c[C_ELOW]), c[C_ELOW] + c[C_ESPAN])
            for j in range(3, nt):
                u[j + 1] = min(max(u[j + 1] + c[C_INCR] * clip_action(acts[i, first + j - 3]), 0.0), 2.0)
        elif c[C_EPISODE] == 0.0 or states[i, K.S_N] == 0.0:
            if c[C_FILTER] == 1.0 or c[C_EPISODE] == 1.0:
                controls_from_action(acts[i], c[C_ELOW], c[C_ESPAN], c[C_EREF], c[C_EACT] == 1.0, u)
                for j in range(3, nt):
                    u[j + 1] = weight_from_action(acts[i, first + j - 3])
            else:
                g = goal[i]
                controls_from_action(acts[i], c[C_ELOW], c[C_ESPAN], c[C_EREF], c[C_EACT] == 1.0, g)
                for j in range(4):
                    u[j] += c[C_FILTER] * (g[j] - u[j])
                for j in range(3, nt):
                    u[j + 1] += c[C_FILTER] * (weight_from_action(acts[i, first + j - 3]) - u[j + 1])
        for j in range(nt):  # same products as Tactic.kernel_row
            params[i, K.P_TACTICS + j * K.NTC + K.TC_GAIN] = u[control_index(j)] * c[C_KB + j]
        params[i, K.P_EREF] = u[3]


@njit(cache=True)
def _soft_sq(e, clip):
    """e^2 / (1 + e^2 / clip): ~e^2 for small e, increasing, always < clip (the term clip)."""
    e2 = e * e
    return e2 / (1.0 + e2 / clip)


@njit(cache=True)
def _closeness(e):
    """SlipRun-v1's per-term reward 1 / (1 + |e|): 1 on target, decreasing, in (0, 1]."""
    return 1.0 / (1.0 + abs(e))


@njit(cache=True)
def _observe(par, s, c, u, stride, cad, spd, es, ec, ev, ea, o):
    """Fill the float32 observation row o (layout O_*) from the state and the step metrics,
    each entry clipped into its bounds (OBS_SPEC)."""
    if s[K.S_N] > 0.0:
        energy = s[K.S_EL]
    else:  # at the initial apex (vy = 0): its energy
        energy = 0.5 * par[K.P_M] * (s[K.S_VX] ** 2 + s[K.S_VY] ** 2) + par[K.P_M] * par[K.P_G] * s[K.S_Y]
    _put(o, O_STRIDE, stride)
    _put(o, O_CAD, cad)
    _put(o, O_SPEED, spd)
    _put(o, O_ESTRIDE, es)
    _put(o, O_ECAD, ec)
    _put(o, O_ESPEED, ev)
    _put(o, O_EENERGY, (energy - u[3]) / ENERGY_OBS_SCALE_J)
    _put(o, O_K, s[K.S_K] / c[C_K0])
    _put(o, O_TH, s[K.S_TH])
    _put(o, O_F, s[K.S_F] / c[C_MG])
    _put(o, O_Y, s[K.S_Y])
    _put(o, O_VX, s[K.S_VX])
    _put(o, O_EPREV, -s[K.S_EVP] / c[C_SSPEED])
    _put(o, O_TIME, s[K.S_T] / par[K.P_DUR])
    if o.shape[0] > NO:  # SlipRun-v1: the controls in effect and the coarse stride error
        _put(o, O_WK, action_from_weight(u[0]))
        _put(o, O_WTH, action_from_weight(u[1]))
        _put(o, O_WF, action_from_weight(u[2]))
        _put(o, O_EACT, action_from_energy(u[3], c[C_ELOW], c[C_ESPAN]))
        _put(o, O_ESTRIDE_M, es * c[C_SSTRIDE] / STRIDE_OBS_COARSE_M)
    if o.shape[0] > NO_V1:  # the fourth tactic: the amplitude error, its control and w_p
        _put(o, O_EAMP, ea)
        _put(o, O_PCTL, s[K.S_P])
        _put(o, O_WP, action_from_weight(u[4]) if c[C_PT] == 1.0 else -1.0)


@njit(cache=True)
def post_step(params, states, recs, cfgs, ctls, status, active, obs, info):
    """For each active row after the simulated step: reward terms, termination (fall),
    truncation (apex time >= duration), info row (layout I_*) and observation row."""
    for i in range(params.shape[0]):
        if not active[i]:
            continue
        par = params[i]
        s = states[i]
        r = recs[i]
        c = cfgs[i]
        u = ctls[i]
        f = info[i]
        f[:] = 0.0
        ok = status[i] == K.ST_OK
        stride = cad = spd = es = ec = ev = ea = 0.0
        rs = rc = rv = rf = ra = 0.0
        if ok:
            spd = r[K.R_SPEED]
            ev = (spd - c[C_VREF]) / c[C_SSPEED]
            if r[K.R_PERIOD] > 0.0:  # touchdown to touchdown: from the 2nd step on
                stride = r[K.R_STRIDE]
                cad = 1.0 / r[K.R_PERIOD]
                es = (stride - c[C_TSTRIDE]) / c[C_SSTRIDE]
                ec = (cad - c[C_TCAD]) / c[C_SCAD]
            if c[C_REWARD] == REWARD_PENALTIES:
                rs = -c[C_WSTRIDE] * _soft_sq(es, c[C_CLIP])
                rc = -c[C_WCAD] * _soft_sq(ec, c[C_CLIP])
                rv = -c[C_WSPEED] * _soft_sq(ev, c[C_CLIP])
            else:  # a weighted mean of closeness terms, in (0, 1]
                wsum = c[C_WSTRIDE] + c[C_WCAD] + c[C_WSPEED]
                if c[C_PT] == 1.0 or c[C_WAMP] > 0.0:
                    ea = (r[K.R_AMP] - c[C_TAMP]) / c[C_SAMP]
                    if c[C_WAMP] > 0.0:  # the amplitude matched too
                        wsum += c[C_WAMP]
                        ra = c[C_WAMP] * _closeness(ea) / wsum
                rs = c[C_WSTRIDE] * _closeness(es) / wsum
                rc = c[C_WCAD] * _closeness(ec) / wsum
                rv = c[C_WSPEED] * _closeness(ev) / wsum
            f[I_AMP] = r[K.R_AMP]
            f[I_ENERGY] = r[K.R_E]
            f[I_APEX_Y] = r[K.R_APEX_Y]
            f[I_APEX_T] = r[K.R_APEX_T]
            f[I_TRUNC] = 1.0 if s[K.S_T] >= par[K.P_DUR] else 0.0
        else:  # a fall: v0 charges the worst tracking penalty for every step left, plus fall_penalty;
            # v1 simply ends the episode (reward 0: the positive rewards of the steps left are lost)
            if c[C_REWARD] == REWARD_PENALTIES:
                n_left = max(par[K.P_DUR] - s[K.S_T], 0.0) * c[C_TCAD]
                rf = -(c[C_FALL] + c[C_CLIP] * (c[C_WSTRIDE] + c[C_WCAD] + c[C_WSPEED]) * n_left)
            f[I_TERM] = 1.0
        f[I_REWARD] = rs + rc + rv + rf if ra == 0.0 else rs + rc + rv + ra
        f[I_STATUS] = status[i]
        f[I_STRIDE] = stride
        f[I_CAD] = cad
        f[I_SPEED] = spd
        f[I_K] = r[K.R_K]
        f[I_TH] = r[K.R_TH]
        f[I_F] = r[K.R_F]
        f[I_WK] = u[0]
        f[I_WTH] = u[1]
        f[I_WF] = u[2]
        f[I_EREF] = u[3]
        f[I_RSTRIDE] = rs
        f[I_RCAD] = rc
        f[I_RSPEED] = rv
        f[I_RFALL] = rf
        if c[C_PT] == 1.0 or c[C_WAMP] > 0.0:
            f[I_WP] = u[4] if c[C_PT] == 1.0 else 0.0
            f[I_PCTL] = s[K.S_P]
            f[I_RAMP] = ra
        _observe(par, s, c, u, stride, cad, spd, es, ec, ev, ea, obs[i])


@njit(cache=True)
def reset_obs(params, states, cfgs, ctls, rows, obs):
    """Nominal controls (weights 1, the nominal E_ref) and the initial observation of ``rows``."""
    for k in range(rows.shape[0]):
        i = rows[k]
        u = ctls[i]
        u[0] = 1.0
        u[1] = 1.0
        u[2] = 1.0
        u[3] = cfgs[i, C_EREF]
        for j in range(3, int(cfgs[i, C_NT])):  # the further tactics' weights (control_index)
            u[j + 1] = 1.0
        _observe(params[i], states[i], cfgs[i], u, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, obs[i])


# --------------------------------------------------------------------------- cache guard
DEPENDENCY_STAMP = source_stamp(layout, model_indices, strategy, schema, indices, version)
"""Fingerprint of the sources this module's machine code depends on (:mod:`slip_env.model.jit`)."""


@njit(cache=True)
def dependency_stamp():
    return DEPENDENCY_STAMP


refresh_stale_cache(dependency_stamp, globals(), DEPENDENCY_STAMP)
