"""What the single and the vector environment share: the settings, the layouts of the per-runner
arrays, the compiled step and :class:`RunnerBatch`.

The per-runner arithmetic (action map, gains, observation, reward) lives in small compiled
functions operating on batches of runners; :class:`~slip_env.env.sliprun.SlipRunEnv` is a batch
of one and :class:`~slip_env.env.vector.SlipRunVectorEnv` a batch of N, so both give bit-identical
results by construction. Nothing here knows about a learning algorithm.

Layouts (declared once, like the kernel's in :mod:`slip_env.model.layout`):

* ``OBS`` (``O_*``): the observation, with its bounds (:data:`OBS_SPEC`);
* ``INFO`` (``I_*``): one step's reward, status, episode flags and the per-step ``info`` entries;
* ``CFG`` (``C_*``): the per-runner constants the compiled step reads (targets, reward, gains).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
from gymnasium import spaces
from numba import njit

from .. import strategy
from ..checks import check_bool, check_choice, check_range, shown
from ..model import kernel as K
from ..model import layout
from ..model.jit import refresh_stale_cache, source_stamp
from ..model.layout import Layout
from ..model.options import DEFAULT_OPTIONS, STATUS_NAMES, ModelOptions
from ..model.participants import G_MPS2, INIT_NOISE_HALF_WIDTHS, Participant, get_participant
from ..simulate import DEFAULT_DURATION_S, DURATION_RANGE, E_REF_RANGE, make_params
from ..strategy import (E_REF_SPAN_J, action_from_energy, action_from_weight, clip_action, controls_from_action,
                        weight_from_action)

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
_OBS_LOW64 = np.array([f[2] for f in OBS_SPEC_V1 + OBS_SPEC_P], dtype=np.float64)
_OBS_HIGH64 = np.array([f[3] for f in OBS_SPEC_V1 + OBS_SPEC_P], dtype=np.float64)
OBS_LOW = _OBS_LOW64[: len(OBS_SPEC)].astype(np.float32)
OBS_HIGH = _OBS_HIGH64[: len(OBS_SPEC)].astype(np.float32)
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
    ("FALL", "fall_penalty"), ("KKB", "k_k_base"), ("KTHB", "k_theta_base"), ("KFB", "k_f_base"),
    ("ELOW", "e_ref_low_j"), ("ESPAN", "e_ref_span_j"), ("EREF", "e_ref_j"), ("EACT", "energy_action"),
    ("EPISODE", "episode_decision"), ("K0", "k0_n_per_m"), ("MG", "weight_n"), ("VERSION", "version"),
    ("FILTER", "control_filter"), ("INCR", "action_increment"),
    # the fourth tactic (0 when it is off)
    ("NT", "n_tactics"), ("KPB", "k_p_base"), ("TAMP", "target_amplitude_m"), ("SAMP", "scale_amplitude_m"),
    ("WAMP", "w_amplitude"),
))
"""Constants of one runner read by the compiled step (:meth:`RunnerConfig.cfg` fills them)."""

for _lay in (OBS, INFO, CFG):
    globals().update(_lay.constants())
NO, NO_V1, NO_P, NI, NC = len(OBS_SPEC), len(OBS_SPEC_V1), OBS.size, INFO.size, CFG.size
NCTL = 5
"""Controls per runner: (w_k, w_theta, w_f, E_ref, w_p); w_p only with the fourth tactic."""
VERSIONS = (0, 1)
"""The env versions (``SlipRun-v0``, ``SlipRun-v1``)."""

POPULATION = "population"
"""The ``participant`` value that draws a new runner of :mod:`slip_env.population`'s training split
at every reset (:meth:`RunnerConfig.draw`)."""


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
    o[j] = _fit(x, _OBS_LOW64[j], _OBS_HIGH64[j])


@njit(cache=True)
def _pre_step(params, states, cfgs, acts, ctls, goal, active):
    """For each active row: map the action to its controls (every step, or only at the first step
    of an episode when decision="episode"), let the controls in effect follow them (SlipRun-v1,
    decision="step": ``u += control_filter (goal - u)``, or with ``action_increment`` s > 0 the
    episode's first action at once and each later one as ``u += s a`` in action units, kept in the
    box; else at once) and write K_j = w_j K_j_base
    and E_ref into the row's parameters; with the fourth tactic (``C_NT`` 4) the action's last
    entry is w_p = 1 + a and K_p = w_p K_p_base (its control u[4] follows the same rule).
    ``goal`` (N, 5) is scratch space."""
    for i in range(params.shape[0]):
        if not active[i]:
            continue
        c = cfgs[i]
        u = ctls[i]
        four = c[C_NT] == 4.0
        jp = 4 if c[C_EACT] == 1.0 else 3  # the action's w_p entry
        if c[C_INCR] > 0.0 and c[C_EPISODE] == 0.0 and states[i, K.S_N] == 0.0:
            controls_from_action(acts[i], c[C_ELOW], c[C_ESPAN], c[C_EREF], c[C_EACT] == 1.0, u)  # first: set
            if four:
                u[4] = weight_from_action(acts[i, jp])
        elif c[C_INCR] > 0.0 and c[C_EPISODE] == 0.0:  # later: the action is the step's change
            for j in range(3):
                u[j] = min(max(u[j] + c[C_INCR] * clip_action(acts[i, j]), 0.0), 2.0)
            if c[C_EACT] == 1.0:
                step_j = c[C_INCR] * 0.5 * c[C_ESPAN] * clip_action(acts[i, 3])
                u[3] = min(max(u[3] + step_j, c[C_ELOW]), c[C_ELOW] + c[C_ESPAN])
            if four:
                u[4] = min(max(u[4] + c[C_INCR] * clip_action(acts[i, jp]), 0.0), 2.0)
        elif c[C_EPISODE] == 0.0 or states[i, K.S_N] == 0.0:
            if c[C_FILTER] == 1.0 or c[C_EPISODE] == 1.0:
                controls_from_action(acts[i], c[C_ELOW], c[C_ESPAN], c[C_EREF], c[C_EACT] == 1.0, u)
                if four:
                    u[4] = weight_from_action(acts[i, jp])
            else:
                g = goal[i]
                controls_from_action(acts[i], c[C_ELOW], c[C_ESPAN], c[C_EREF], c[C_EACT] == 1.0, g)
                for j in range(4):
                    u[j] += c[C_FILTER] * (g[j] - u[j])
                if four:
                    u[4] += c[C_FILTER] * (weight_from_action(acts[i, jp]) - u[4])
        params[i, K.P_KK] = u[0] * c[C_KKB]  # same products as simulate.set_gains
        params[i, K.P_KTH] = u[1] * c[C_KTHB]
        params[i, K.P_KF] = u[2] * c[C_KFB]
        params[i, K.P_EREF] = u[3]
        if four:
            params[i, K.P_KP] = u[4] * c[C_KPB]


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
        _put(o, O_WP, action_from_weight(u[4]))


@njit(cache=True)
def _post_step(params, states, recs, cfgs, ctls, status, active, obs, info):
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
            if c[C_VERSION] == 0.0:
                rs = -c[C_WSTRIDE] * _soft_sq(es, c[C_CLIP])
                rc = -c[C_WCAD] * _soft_sq(ec, c[C_CLIP])
                rv = -c[C_WSPEED] * _soft_sq(ev, c[C_CLIP])
            else:  # a weighted mean of closeness terms, in (0, 1]
                wsum = c[C_WSTRIDE] + c[C_WCAD] + c[C_WSPEED]
                if c[C_NT] == 4.0 or c[C_WAMP] > 0.0:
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
            if c[C_VERSION] == 0.0:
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
        if c[C_NT] == 4.0 or c[C_WAMP] > 0.0:
            f[I_WP] = u[4]
            f[I_PCTL] = s[K.S_P]
            f[I_RAMP] = ra
        _observe(par, s, c, u, stride, cad, spd, es, ec, ev, ea, obs[i])


@njit(cache=True)
def _reset_obs(params, states, cfgs, ctls, rows, obs):
    """Nominal controls (weights 1, the nominal E_ref) and the initial observation of ``rows``."""
    for k in range(rows.shape[0]):
        i = rows[k]
        u = ctls[i]
        u[0] = 1.0
        u[1] = 1.0
        u[2] = 1.0
        u[3] = cfgs[i, C_EREF]
        if cfgs[i, C_NT] == 4.0:
            u[4] = 1.0
        _observe(params[i], states[i], cfgs[i], u, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, obs[i])


# --------------------------------------------------------------------------- settings
@dataclass(frozen=True)
class RewardTerms:
    """The reward terms' weights and error scales (units of the error), shared by both versions'
    reward specs; checked on construction."""

    w_stride: float = 1.0
    w_cadence: float = 1.0
    w_speed: float = 1.0
    scale_stride_m: float = 0.005
    scale_cadence_hz: float = 0.02
    scale_speed_mps: float = 0.02

    def __post_init__(self) -> None:
        for name in ("w_stride", "w_cadence", "w_speed"):
            check_range(name, getattr(self, name), 0.0, 1e6, True, True)
        for name in ("scale_stride_m", "scale_cadence_hz", "scale_speed_mps"):
            check_range(name, getattr(self, name), 0.0, 100.0, False, True)


@dataclass(frozen=True)
class RewardSpec(RewardTerms):
    """Reward weights, error scales (units of the error) and clips; see :class:`SlipRunEnv`.
    These fields are the env's reward keyword arguments, and their defaults are the env's."""

    term_clip: float = 100.0
    fall_penalty: float = 100.0

    def __post_init__(self) -> None:
        super().__post_init__()
        check_range("fall_penalty", self.fall_penalty, 0.0, 1e6, True, True)
        check_range("term_clip", self.term_clip, 0.0, 1e6, False, True)


@dataclass(frozen=True)
class EnvSettings:
    """The env's keyword arguments other than the participant, the reward, ``init_noise`` and
    ``render_mode``, with their defaults (``None``: the participant's own value)."""

    decision: str = "step"
    energy_action: bool = True
    e_ref_j: float | None = None
    duration_s: float = DEFAULT_DURATION_S
    target_stride_m: float | None = None
    target_cadence_hz: float | None = None
    options: ModelOptions = DEFAULT_OPTIONS


@dataclass(frozen=True)
class RewardSpecV1(RewardTerms):
    """SlipRun-v1's reward: weights and error scales of its closeness terms (see
    :class:`~slip_env.env.sliprun.SlipRunV1Env`); the fields are its reward keyword arguments."""

    def __post_init__(self) -> None:
        super().__post_init__()
        check_range("w_amplitude", self.w_amplitude, 0.0, 1e6, True, True)
        check_range("scale_amplitude_m", self.scale_amplitude_m, 0.0, 100.0, False, True)
        if self.w_stride + self.w_cadence + self.w_speed <= 0.0:
            raise ValueError("w_stride + w_cadence + w_speed must be > 0 (the reward is their weighted mean)")

    w_amplitude: float = 0.0
    """Weight of the amplitude's closeness term (0: the amplitude is not rewarded, the reward is
    v1's as before; ``train.py --match stride,cadence,amplitude`` sets 1)."""
    scale_amplitude_m: float = 0.002
    """Amplitude error scale (m): the 2 mm tolerance of the amplitude target."""

    term_clip = math.inf  # (v0's clip and fall penalty: not used by v1, which has no penalties)
    fall_penalty = 0.0


E_REF_HALF_SPAN_J = 40.0
"""SlipRun-v1's energy action: E_ref = E* + 40 J a_3. At about 6 mm of stride per joule
(MODEL-NOTES point 4) +-40 J spans about +-0.24 m of stride around the estimate E*, whose error for
P1-P4 is 3.0-4.5 J (:func:`slip_env.strategy.feasible_energy_j`)."""


CONTROL_FILTER = 0.25
"""SlipRun-v1's controls follow the action with a first-order lag: each step closes this fraction of
the gap between the controls in effect and the action's (a time constant of about 4 steps, 1.5 s).
Per-step exploration noise then reaches the tactics averaged: with SB3's initial noise (std 1) and
no lag, 100 % of P1-P4's runs fall within 6-13 steps (docs/TUNING.md, "SlipRun-v1"). 1 = no lag."""


@dataclass(frozen=True)
class EnvSettingsV1(EnvSettings):
    """SlipRun-v1's keyword arguments besides the participant, the reward, ``init_noise`` and
    ``render_mode``: v0's, plus the half span of the energy action around E*."""

    e_ref_half_span_j: float = E_REF_HALF_SPAN_J
    control_filter: float = CONTROL_FILTER
    action_increment: float | None = None
    target_amplitude_m: float | None = None


SETTINGS = {0: (EnvSettings, RewardSpec), 1: (EnvSettingsV1, RewardSpecV1)}
"""Per version: its settings and reward dataclasses (their fields are its keyword arguments)."""


def env_kwargs(version: int = 0) -> tuple[str, ...]:
    """The keyword arguments of a version's envs (besides participant, init_noise, render_mode)."""
    settings_cls, reward_cls = SETTINGS[version]
    return tuple(f.name for f in dataclasses.fields(settings_cls)) + tuple(f.name for f in dataclasses.fields(reward_cls))


ENV_KWARGS = env_kwargs(0)
"""Keyword arguments shared by the single and the vector env of SlipRun-v0 (besides participant,
init_noise and render_mode): the fields of :class:`EnvSettings` and :class:`RewardSpec`."""


def settings_from_kwargs(kwargs: Mapping[str, Any], version: int = 0) -> tuple[EnvSettings, Any]:
    """Split an env's keyword arguments into its settings and reward dataclasses (:data:`SETTINGS`);
    an unknown name is a ValueError listing the allowed ones. Reward values are validated here."""
    settings_cls, reward_cls = SETTINGS[version]
    allowed = env_kwargs(version)
    unknown = sorted(set(kwargs) - set(allowed))
    if unknown:
        raise ValueError(f"unknown SlipRun-v{version} argument(s) {unknown}; allowed: participant, init_noise, "
                         f"render_mode, {', '.join(allowed)}")
    reward = reward_cls(**{k: v for k, v in kwargs.items() if k in reward_cls.__dataclass_fields__})
    settings = settings_cls(**{k: v for k, v in kwargs.items() if k in settings_cls.__dataclass_fields__})
    return settings, reward


@dataclass(frozen=True)
class RunnerConfig:
    """What one runner of a batch needs: participant, targets, E_ref and the action layout, all
    resolved (the participant's Table 5 targets and Table 4 E_ref where ``settings`` leaves None)."""

    participant: Participant
    target_stride_m: float
    target_cadence_hz: float
    e_ref_j: float
    energy_action: bool
    decision: str
    duration_s: float
    options: ModelOptions
    reward: Any
    settings: EnvSettings = dataclasses.field(repr=False, default=EnvSettings())
    version: int = 0
    e_ref_low_j: float = math.nan
    e_ref_span_j: float = E_REF_SPAN_J
    control_filter: float = 1.0
    action_increment: float = 0.0
    population: bool = False
    target_amplitude_m: float = math.nan
    """The amplitude target (m): the fourth tactic's reference and the amplitude reward's target
    (NaN when neither is on)."""

    @classmethod
    def build(cls, participant: str | Participant = "P1", settings: EnvSettings = EnvSettings(),
              reward: Any = RewardSpec(), version: int = 0) -> "RunnerConfig":
        """Validate (ValueError naming the parameter and its range) and fill the defaults.

        The action's E_ref range: v0, E_min (Table 3) .. E_min + 300 J (section 3.2.3); v1,
        E* +- ``e_ref_half_span_j``, E* = :func:`slip_env.strategy.feasible_energy_j` at the
        target stride (also v1's default ``e_ref_j``).

        ``participant="population"`` (:data:`POPULATION`): a config that draws its runner at every
        reset (:meth:`draw`); until the first reset it holds training runner 0. Each drawn runner
        has its own feasible target, so ``target_stride_m`` and ``target_cadence_hz`` must be None."""
        if isinstance(participant, str) and participant == POPULATION:
            for name in ("target_stride_m", "target_cadence_hz", "e_ref_j"):
                if getattr(settings, name) is not None:
                    raise ValueError(f"{name} must be None with participant='population' (each drawn runner "
                                     f"has its own target and E*), got {shown(getattr(settings, name))}")
            from ..population import draw_runner

            cfg = cls.build(draw_runner("train", 0).participant, settings, reward, version)
            return dataclasses.replace(cfg, population=True)
        p = get_participant(participant)
        st = settings
        check_choice("decision", st.decision, DECISIONS)
        check_bool("energy_action", st.energy_action)
        if not isinstance(st.options, ModelOptions):
            raise ValueError(f"options must be a ModelOptions, got {type(st.options).__name__}")
        stride = p.targets().stride_m if st.target_stride_m is None else st.target_stride_m
        cadence = p.targets().cadence_hz if st.target_cadence_hz is None else st.target_cadence_hz
        stride = check_range("target_stride_m", stride, 0.0, 5.0, False, True)
        amp = math.nan
        if version == 0 and st.options.n_tactics == 4:
            raise ValueError("options.potential_tactic (the fourth tactic) is a SlipRun-v1 option; SlipRun-v0 runs "
                             "the paper's three tactics")
        if version == 1 and (st.options.n_tactics == 4 or reward.w_amplitude > 0.0):
            given = st.target_amplitude_m  # type: ignore[attr-defined]
            if given is None and p.experiment is None:
                raise ValueError(f"target_amplitude_m is needed for participant {p.name!r}: it has no experimental "
                                 "amplitude ([experiment] in its TOML)")
            amp = p.experiment.amplitude_mm * 1e-3 if given is None else check_range("target_amplitude_m", given,
                                                                                     0.0, 1.0, False, True)
        elif version == 1 and st.target_amplitude_m is not None:  # type: ignore[attr-defined]
            raise ValueError("target_amplitude_m is used only with the fourth tactic (options.potential_tactic) or "
                             "w_amplitude > 0")
        if version == 1:
            half = check_range("e_ref_half_span_j", st.e_ref_half_span_j, 0.0, 1e4, False, True)  # type: ignore
            lag = check_range("control_filter", st.control_filter, 0.0, 1.0, False, True)  # type: ignore
            incr = st.action_increment  # type: ignore[attr-defined]
            incr = 0.0 if incr is None else check_range("action_increment", incr, 0.0, 1.0, False, True)
            centre = strategy.feasible_energy_j(p, stride)
            low, span, default_e_ref = centre - half, 2.0 * half, centre
        else:
            low, span, default_e_ref, lag, incr = p.e_min_j, E_REF_SPAN_J, p.table4_e_ref_j, 1.0, 0.0
        e_ref = default_e_ref if st.e_ref_j is None else st.e_ref_j
        return cls(
            participant=p, target_stride_m=stride,
            target_cadence_hz=check_range("target_cadence_hz", cadence, 0.0, 20.0, False, True),
            e_ref_j=check_range("e_ref_j", e_ref, *E_REF_RANGE, False, True),
            energy_action=bool(st.energy_action), decision=st.decision,
            duration_s=check_range("duration_s", st.duration_s, *DURATION_RANGE, False, True),
            options=st.options, reward=reward, settings=st, version=version, e_ref_low_j=low, e_ref_span_j=span,
            control_filter=lag, action_increment=incr, target_amplitude_m=amp,
        )

    def draw(self, rng: np.random.Generator) -> "RunnerConfig":
        """A population config's next runner: training runner ``rng.integers(TRAIN_SIZE)`` of
        :func:`slip_env.population.draw_runner` with this config's settings (still a population
        config)."""
        from ..population import TRAIN_SIZE, draw_runner

        runner = draw_runner("train", int(rng.integers(TRAIN_SIZE))).participant
        return dataclasses.replace(RunnerConfig.build(runner, self.settings, self.reward, self.version), population=True)

    def with_participant(self, participant: str | Participant) -> "RunnerConfig":
        """The same settings for another participant; the defaults the settings leave to the
        participant (targets, E_ref) follow the new one."""
        return RunnerConfig.build(participant, self.settings, self.reward, self.version)

    def params(self) -> np.ndarray:
        """Kernel parameter row (gains and E_ref are overwritten by every step's action)."""
        nt = self.options.n_tactics
        return make_params(self.participant, (1.0,) * nt, self.e_ref_j, self.options, self.duration_s,
                           self.target_amplitude_m if nt == 4 else None)

    def cfg(self) -> np.ndarray:
        """Config row (layout C_*) for the compiled functions."""
        p, rw = self.participant, self.reward
        c = np.zeros(NC)
        c[C_TSTRIDE] = self.target_stride_m
        c[C_TCAD] = self.target_cadence_hz
        c[C_VREF] = p.v_ref_mps
        c[C_SSTRIDE] = rw.scale_stride_m
        c[C_SCAD] = rw.scale_cadence_hz
        c[C_SSPEED] = rw.scale_speed_mps
        c[C_WSTRIDE] = rw.w_stride
        c[C_WCAD] = rw.w_cadence
        c[C_WSPEED] = rw.w_speed
        c[C_CLIP] = rw.term_clip
        c[C_FALL] = rw.fall_penalty
        c[C_KKB], c[C_KTHB], c[C_KFB] = p.k_k_base, p.k_theta_base, p.k_f_base
        c[C_ELOW] = self.e_ref_low_j  # the action's E_ref range (see build)
        c[C_ESPAN] = self.e_ref_span_j
        c[C_EREF] = self.e_ref_j
        c[C_EACT] = 1.0 if self.energy_action else 0.0
        c[C_EPISODE] = 1.0 if self.decision == "episode" else 0.0
        c[C_K0] = p.k_n_per_m
        c[C_MG] = p.mass_kg * G_MPS2
        c[C_VERSION] = float(self.version)
        c[C_FILTER] = self.control_filter
        c[C_INCR] = self.action_increment
        c[C_NT] = float(self.options.n_tactics)
        c[C_KPB] = self.options.k_p_base_value
        if self.amplitude_on:
            c[C_TAMP] = self.target_amplitude_m
            c[C_SAMP] = rw.scale_amplitude_m
            c[C_WAMP] = rw.w_amplitude
        return c

    @property
    def amplitude_on(self) -> bool:
        """The fourth tactic or the amplitude reward is on (SlipRun-v1): the amplitude's
        observation and info entries exist."""
        return not math.isnan(self.target_amplitude_m)

    @property
    def four_tactics(self) -> bool:
        return self.options.n_tactics == 4

    @property
    def action_dim(self) -> int:
        return action_dim_for(self.energy_action, self.four_tactics)

    @property
    def obs_dim(self) -> int:
        return obs_dim_for(self.version, self.amplitude_on)


def action_dim_for(energy_action: bool, four_tactics: bool = False) -> int:
    """Entries of an action: the three weights, E_ref with ``energy_action``, then w_p with the
    fourth tactic."""
    return (4 if energy_action else 3) + (1 if four_tactics else 0)


def obs_dim_for(version: int = 0, amplitude: bool = False) -> int:
    """Entries of an observation: ``NO`` (v0), ``NO_V1`` (v1), ``NO_P`` (v1 with the amplitude's
    entries)."""
    return NO if version == 0 else (NO_P if amplitude else NO_V1)


def check_init_noise(value: Any) -> float:
    return check_range("init_noise", value, 0.0, 1.0, True, True)


def check_render_mode(render_mode: Any, allowed: Sequence[str]) -> None:
    if render_mode is not None and render_mode not in allowed:
        raise ValueError(f"render_mode must be None or one of {', '.join(map(repr, allowed))}, "
                         f"got {shown(render_mode)}")


def action_space_for(energy_action: bool, four_tactics: bool = False) -> spaces.Box:
    """``Box(-1, 1, (4,))``, or ``(3,)`` without the energy component; one more entry (w_p, last)
    with the fourth tactic."""
    n = action_dim_for(energy_action, four_tactics)
    return spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)


def observation_space(version: int = 0, amplitude: bool = False) -> spaces.Box:
    """``Box(OBS_LOW, OBS_HIGH, (14,), float32)`` (v0), or v1's 19 entries (:data:`OBS_SPEC_V1`),
    22 with the fourth tactic or the amplitude reward (:data:`OBS_SPEC_P`)."""
    n = obs_dim_for(version, amplitude)
    return spaces.Box(_OBS_LOW64[:n].astype(np.float32), _OBS_HIGH64[:n].astype(np.float32), dtype=np.float32)


_F64 = np.dtype(np.float64)


def check_actions(actions: Any, shape: tuple[int, ...], name: str = "action") -> np.ndarray:
    """``actions`` as a float64 array of exactly ``shape``: ``(action_dim,)`` for a single env
    (Gymnasium's ``Box.contains`` semantics for the shape: lists and tuples are arrays), ``(num_envs,
    action_dim)`` for a vector env. A ValueError naming ``name``, the shape wanted and the one given,
    on any other shape (nothing is reshaped or broadcast), on a non-numeric dtype (strings, complex,
    objects) and on a NaN or inf entry. Finite values are returned as they are (the step clips them
    to [-1, 1]). Costs one shape comparison on a well-formed array."""
    if type(actions) is np.ndarray:
        a = actions
    else:
        try:
            a = np.asarray(actions)
        except (TypeError, ValueError):  # ragged nesting
            raise ValueError(f"{name} must be an array of numbers of shape {shape}, got {shown(actions)}") from None
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape} (the action space's Box(-1, 1, {shape})), "
                         f"got shape {a.shape}")
    if a.dtype is not _F64:
        if a.dtype.kind not in "biuf":
            raise ValueError(f"{name} must be numbers (bool, int or float) of shape {shape}, got dtype {a.dtype}")
        a = a.astype(_F64)
    if not np.isfinite(a).all():
        bad = np.argwhere(~np.isfinite(a))[0]
        raise ValueError(f"{name} must be finite (NaN/inf are rejected; finite values are clipped to "
                         f"[-1, 1]); got {a[tuple(bad)]} at index {tuple(int(x) for x in bad)}")
    return a


SEED_RULE = "None or an integer >= 0"
"""What a single env's ``reset(seed=...)`` accepts (Gymnasium's rule; numpy integers too)."""


def check_seed(seed: Any, name: str = "seed") -> int | None:
    """``seed`` as a Python int (or None); ValueError naming ``name`` and :data:`SEED_RULE` unless it
    is None or an integer >= 0 (numpy's too; not a bool)."""
    if seed is None:
        return None
    if isinstance(seed, numbers.Integral) and not isinstance(seed, bool) and seed >= 0:
        return int(seed)
    raise ValueError(f"{name} must be {SEED_RULE}, got {shown(seed)}")


def check_row_seeds(seed: Any, n: int) -> list[int | None]:
    """A vector env's ``reset(seed=...)`` as one seed per row, as Gymnasium's ``SyncVectorEnv`` reads
    it: None (every row keeps drawing from its generator, or gets a fresh one), an integer s >= 0
    (row i gets s + i) or a list, tuple or 1-D integer array of ``n`` entries, each None or an
    integer >= 0. Anything else is a ValueError naming ``seed`` and what is allowed."""
    rule = f"{SEED_RULE}, or a list of num_envs={n} entries each {SEED_RULE}"
    if seed is None:
        return [None] * n
    if isinstance(seed, numbers.Integral) and not isinstance(seed, bool):
        if seed >= 0:
            return [int(seed) + i for i in range(n)]
    elif isinstance(seed, (list, tuple)) or (isinstance(seed, np.ndarray) and seed.ndim == 1):
        if len(seed) != n:
            raise ValueError(f"seed must be {rule}; got {len(seed)} entries")
        out = []
        for i, s in enumerate(seed):
            try:
                out.append(check_seed(s))
            except ValueError:
                raise ValueError(f"seed must be {rule}; got seed[{i}] = {shown(s)}") from None
        return out
    raise ValueError(f"seed must be {rule}; got {shown(seed)}")


def check_reset_options(options: Any, allowed: Sequence[str]) -> dict[str, Any]:
    """``reset(options=...)`` as a new dict (None: empty); ValueError unless it is None or a dict
    whose keys are all in ``allowed`` (the message lists them)."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise ValueError(f"options must be None or a dict with keys among {', '.join(allowed)}; "
                         f"got {type(options).__name__}")
    unknown = sorted(map(str, set(options) - set(allowed)))
    if unknown:
        raise ValueError(f"unknown reset option(s) {unknown}; allowed: {', '.join(allowed)}")
    return dict(options)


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


# --------------------------------------------------------------------------- batch of runners
@dataclass(frozen=True)
class RowUpdate:
    """What a reset writes into some rows of a :class:`RunnerBatch` (:meth:`RunnerBatch.prepare`):
    their new configs with their parameter and config rows, and/or their new init_noise; None keeps
    the rows' own."""

    rows: np.ndarray
    configs: list[RunnerConfig] | None
    params: np.ndarray | None
    cfgs: np.ndarray | None
    init_noise: np.ndarray | None


def initial_apex(p: Participant, init_noise: float, rng: np.random.Generator) -> tuple[float, float, float]:
    """An episode's initial apex ``(theta0 (rad), vx0 (m/s), y0 (m))``: the participant's (Table 2),
    perturbed for ``init_noise`` > 0 by U(-1, 1) draws of ``rng`` (three, in that order) times
    ``init_noise`` times :data:`INIT_NOISE_HALF_WIDTHS`. With ``rng = numpy.random.default_rng(s)``
    it is the apex an env row seeded with ``s`` starts from (for a given, not drawn, runner)."""
    theta0, vx0, y0 = p.theta0_rad, p.vx0_mps, p.y0_m
    if init_noise > 0.0:
        hw = INIT_NOISE_HALF_WIDTHS
        u = rng.uniform(-1.0, 1.0, size=3)
        theta0 = theta0 + math.radians(hw["theta0_deg"]) * init_noise * u[0]
        vx0 = vx0 + hw["vx0_mps"] * init_noise * u[1]
        y0 = y0 + hw["y0_m"] * init_noise * u[2]
    return theta0, vx0, y0


class RunnerBatch:
    """N runners' kernel arrays and the compiled step shared by the single and vector envs.

    ``step(actions, active)`` runs: ``_pre_step`` (action -> gains, E_ref), one
    ``kernel.step_batch_serial`` call (update_controls then simulate_step for every active
    row, as ``kernel.run_one`` does), ``_post_step`` (reward, flags, info, observation).
    """

    def __init__(self, configs: Sequence[RunnerConfig], init_noise: Sequence[float]):
        n = len(configs)
        self.n = n
        self.configs = list(configs)
        self.init_noise = np.array([check_init_noise(x) for x in init_noise], dtype=np.float64)
        self.params = np.zeros((n, K.NP))
        self.states = np.zeros((n, K.NS))
        self.records = np.zeros((n, K.NR))
        self.cfgs = np.zeros((n, NC))
        self.ctls = np.zeros((n, NCTL))
        versions = {c.version for c in self.configs}
        if len(versions) != 1:
            raise ValueError(f"a batch runs one env version, got {sorted(versions)}")
        self.version = versions.pop()
        layouts = {(c.action_dim, c.obs_dim) for c in self.configs}
        if len(layouts) != 1:
            raise ValueError("a batch's runners share one action and observation layout (the same options and "
                             "amplitude settings)")
        self.action_dim, self.obs_dim = layouts.pop()
        self.amplitude = self.configs[0].amplitude_on
        self.obs = np.zeros((n, self.obs_dim), dtype=np.float32)
        self.acts = np.zeros((n, NCTL))
        self.goal = np.zeros((n, NCTL))
        for i, cfg in enumerate(self.configs):
            self.set_config(i, cfg)

    def set_config(self, i: int, cfg: RunnerConfig) -> None:
        if hasattr(self, "version") and cfg.version != self.version:
            raise ValueError(f"a batch runs one env version ({self.version}), got a v{cfg.version} runner")
        if hasattr(self, "obs_dim") and (cfg.action_dim, cfg.obs_dim) != (self.action_dim, self.obs_dim):
            raise ValueError("a batch's runners share one action and observation layout")
        self.configs[i] = cfg
        self.params[i] = cfg.params()
        self.cfgs[i] = cfg.cfg()

    def prepare(self, rows: np.ndarray, configs: Sequence[RunnerConfig] | None = None,
                init_noise: Sequence[float] | None = None) -> "RowUpdate":
        """New configs and/or init_noise for ``rows`` (one per row, in order; None keeps the rows'),
        checked (one env version, noise in [0, 1]) and turned into the rows' arrays. Changes
        nothing: :meth:`apply` writes it, and cannot fail, so a reset is all or nothing."""
        rows = np.asarray(rows, dtype=np.int64)
        params = cfgs = noise = None
        if configs is not None:
            configs = list(configs)
            for cfg in configs:
                if cfg.version != self.version:
                    raise ValueError(f"a batch runs one env version ({self.version}), got a v{cfg.version} runner")
                if (cfg.action_dim, cfg.obs_dim) != (self.action_dim, self.obs_dim):
                    raise ValueError("a batch's runners share one action and observation layout")
            params = np.array([c.params() for c in configs]).reshape(len(rows), K.NP)
            cfgs = np.array([c.cfg() for c in configs]).reshape(len(rows), NC)
        if init_noise is not None:
            noise = np.array([check_init_noise(x) for x in init_noise], dtype=np.float64).reshape(len(rows))
        return RowUpdate(rows, configs, params, cfgs, noise)

    def apply(self, update: "RowUpdate") -> None:
        """Write an update made by :meth:`prepare` into its rows."""
        rows = update.rows
        if update.configs is not None:
            for i, cfg in zip(rows, update.configs):
                self.configs[i] = cfg
            self.params[rows] = update.params
            self.cfgs[rows] = update.cfgs
        if update.init_noise is not None:
            self.init_noise[rows] = update.init_noise

    def reset_rows(self, rows: np.ndarray, rngs: Sequence[np.random.Generator]) -> None:
        """Put ``rows`` at their initial apex (Table 2, perturbed by init_noise with the rows'
        generators ``rngs``, one per row in order) with nominal controls; fills their obs. A
        population row (``participant="population"``) first draws its new runner from its generator."""
        rows = np.asarray(rows, dtype=np.int64)
        for i, rng in zip(rows, rngs):
            if self.configs[i].population:  # a new runner first, from the row's generator
                self.set_config(i, self.configs[i].draw(rng))
            p = self.configs[i].participant
            theta0, vx0, y0 = initial_apex(p, float(self.init_noise[i]), rng)
            K.init_state(self.params[i], p.k_n_per_m, theta0, p.f_in0_n, 0.0, y0, vx0, self.states[i])
        self.records[rows] = 0.0
        _reset_obs(self.params, self.states, self.cfgs, self.ctls, rows, self.obs)

    def step(self, actions: np.ndarray, active: np.ndarray, info: np.ndarray) -> None:
        """Advance the active rows by one running step; ``actions`` (N, 3 or 4) float64 (finite),
        ``info`` (N, NI) output. Observations are left in ``self.obs``."""
        self.acts[:, : actions.shape[1]] = actions
        _pre_step(self.params, self.states, self.cfgs, self.acts, self.ctls, self.goal, active)
        status = K.step_batch_serial(self.params, self.states, self.records, active)
        _post_step(self.params, self.states, self.records, self.cfgs, self.ctls, status, active, self.obs, info)

    def controls(self, actions: np.ndarray) -> np.ndarray:
        """(N, 4) array of the (w_k, w_theta, w_f, E_ref) each row's action (N, 3 or 4) maps to;
        (N, 5) with w_p last with the fourth tactic."""
        acts = np.zeros((self.n, NCTL))
        acts[:, : actions.shape[1]] = actions
        four = self.configs[0].four_tactics
        out = np.zeros((self.n, 5 if four else 4))
        for i in range(self.n):
            c = self.cfgs[i]
            controls_from_action(acts[i], c[C_ELOW], c[C_ESPAN], c[C_EREF], c[C_EACT] == 1.0, out[i])
            if four:
                out[i, 4] = weight_from_action(acts[i, actions.shape[1] - 1])
        return out


# --------------------------------------------------------------------------- cache guard
DEPENDENCY_STAMP = source_stamp(layout, strategy)
"""Fingerprint of the sources this module's machine code depends on (:mod:`slip_env.model.jit`)."""


@njit(cache=True)
def dependency_stamp():
    return DEPENDENCY_STAMP


refresh_stale_cache(dependency_stamp, globals(), DEPENDENCY_STAMP)
