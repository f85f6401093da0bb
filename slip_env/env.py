"""``SlipRun-v0``: the SLIP + motion-tactics runner as a Gymnasium environment.

One environment step is one running step (apex to apex) of the fast compiled simulator
(:mod:`slip_env.model.kernel`). The policy chooses the tactic weights (and optionally E_ref), the
simulator runs the step, and the reward measures how far the step's stride, cadence and
speed are from the participant's targets. See :class:`SlipRunEnv` for the full contract.

The per-runner arithmetic (action map, gains, observation, reward) lives in small compiled
functions operating on batches of runners (:class:`RunnerBatch`); the single environment is a
batch of one, and :class:`slip_env.vector_env.SlipRunVectorEnv` is a batch of N, so both give
bit-identical results by construction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numba import njit

from .model import kernel as K
from .model.options import DEFAULT_OPTIONS, STATUS_NAMES, ModelOptions
from .checks import check_range
from .model.participants import G_MPS2, Participant, get_participant
from .simulate import DURATION_RANGE, E_REF_RANGE, make_params
from .strategy import E_REF_SPAN_J, controls_from_action

DECISIONS = ("step", "episode")

# --------------------------------------------------------------------------- observation
# (name, low, high, description); float32, finite bounds, values clipped into them.
OBS_FIELDS: tuple[tuple[str, float, float, str], ...] = (
    ("stride_m", 0.0, 5.0, "last step's stride: touchdown to touchdown distance (m); 0 before the 2nd step"),
    ("cadence_hz", 0.0, 20.0, "last step's cadence 1/(touchdown to touchdown time) (steps/s); 0 before the 2nd step"),
    ("speed_mps", 0.0, 20.0, "last step's mean speed v_ave (ModelOptions.speed_measure) (m/s); 0 at reset"),
    ("stride_error", -20.0, 20.0, "(stride - target_stride_m) / scale_stride_m; 0 without a stride"),
    ("cadence_error", -20.0, 20.0, "(cadence - target_cadence_hz) / scale_cadence_hz; 0 without a stride"),
    ("speed_error", -20.0, 20.0, "(v_ave - v_ref) / scale_speed_mps; 0 at reset"),
    ("energy_error", -20.0, 20.0, "(E - E_ref) / 100 J: last flight's energy minus the E_ref in force"),
    ("k_rel", 0.0, 10.0, "leg stiffness k / participant's k (Table 1)"),
    ("theta_rad", -1.5, 1.5, "landing angle theta for the next step (rad)"),
    ("f_in_rel", -10.0, 10.0, "push-off force f_in / (m g)"),
    ("apex_height_m", 0.0, 10.0, "COG height at the current apex (m)"),
    ("apex_vx_mps", -20.0, 20.0, "horizontal COG speed at the current apex (m/s)"),
    ("speed_error_prev", -20.0, 20.0, "the controller's stored previous speed error -e_v(i-1) / scale_speed_mps"),
    ("time_frac", 0.0, 1.0, "elapsed simulated time / duration_s"),
)
OBS_NAMES = tuple(f[0] for f in OBS_FIELDS)
OBS_LOW = np.array([f[1] for f in OBS_FIELDS], dtype=np.float32)
OBS_HIGH = np.array([f[2] for f in OBS_FIELDS], dtype=np.float32)
NO = len(OBS_FIELDS)
(O_STRIDE, O_CAD, O_SPEED, O_ESTRIDE, O_ECAD, O_ESPEED, O_EENERGY, O_K, O_TH, O_F, O_Y, O_VX, O_EPREV,
 O_TIME) = range(NO)
ENERGY_OBS_SCALE_J = 100.0

# --------------------------------------------------------------------------- info
INFO_KEYS = ("stride_m", "cadence_hz", "speed_mps", "amplitude_m", "energy_j", "apex_height_m", "apex_time_s",
             "k_n_per_m", "theta_rad", "f_in_n", "w_k", "w_theta", "w_f", "e_ref_j",
             "reward_stride", "reward_cadence", "reward_speed", "reward_fall")
"""Per-step ``info`` entries (floats), in addition to ``status`` (int, index into
``options.STATUS_NAMES``) and, on a fall only, ``fall_reason`` (its name)."""
I_REWARD, I_STATUS, I_TERM, I_TRUNC = range(4)
(I_STRIDE, I_CAD, I_SPEED, I_AMP, I_ENERGY, I_APEX_Y, I_APEX_T, I_K, I_TH, I_F, I_WK, I_WTH, I_WF, I_EREF,
 I_RSTRIDE, I_RCAD, I_RSPEED, I_RFALL) = range(4, 4 + len(INFO_KEYS))
NI = 4 + len(INFO_KEYS)

# --------------------------------------------------------------------------- per-runner config
(C_TSTRIDE, C_TCAD, C_VREF, C_SSTRIDE, C_SCAD, C_SSPEED, C_WSTRIDE, C_WCAD, C_WSPEED, C_CLIP, C_FALL, C_KKB,
 C_KTHB, C_KFB, C_EMIN, C_EREF, C_EACT, C_EPISODE, C_K0, C_MG) = range(20)
NC = 20

INIT_NOISE_HALF_WIDTHS = {"theta0_deg": 2.0, "vx0_mps": 0.1, "y0_m": 0.02}
"""Half-widths of the uniform initial-apex perturbation at ``init_noise = 1`` (scaled
linearly by ``init_noise`` in [0, 1]): theta0 +- 2 deg, vx0 +- 0.1 m/s, y0 +- 0.02 m."""


# --------------------------------------------------------------------------- compiled core
@njit(cache=True)
def _fit(x, lo, hi):
    """x clipped into [lo, hi]; NaN becomes 0 (then clipped)."""
    if x != x:
        x = 0.0
    return min(max(x, lo), hi)


@njit(cache=True)
def _pre_step(params, states, cfgs, acts, ctls, active):
    """For each active row: map the action (every step, or only at the first step of an episode
    when decision="episode") and write K_j = w_j K_j_base and E_ref into the row's parameters."""
    for i in range(params.shape[0]):
        if not active[i]:
            continue
        c = cfgs[i]
        u = ctls[i]
        if c[C_EPISODE] == 0.0 or states[i, K.S_N] == 0.0:
            controls_from_action(acts[i], c[C_EMIN], E_REF_SPAN_J, c[C_EREF], c[C_EACT] == 1.0, u)
        params[i, K.P_KK] = u[0] * c[C_KKB]  # same products as simulate.set_gains
        params[i, K.P_KTH] = u[1] * c[C_KTHB]
        params[i, K.P_KF] = u[2] * c[C_KFB]
        params[i, K.P_EREF] = u[3]


@njit(cache=True)
def _soft_sq(e, clip):
    """e^2 / (1 + e^2 / clip): ~e^2 for small e, increasing, always < clip (the term clip)."""
    e2 = e * e
    return e2 / (1.0 + e2 / clip)


@njit(cache=True)
def _observe(par, s, c, u, stride, cad, spd, es, ec, ev, o):
    """Fill the float32 observation row o (layout O_*) from the state and the step metrics."""
    if s[K.S_N] > 0.0:
        energy = s[K.S_EL]
    else:  # at the initial apex (vy = 0): its energy
        energy = 0.5 * par[K.P_M] * (s[K.S_VX] ** 2 + s[K.S_VY] ** 2) + par[K.P_M] * par[K.P_G] * s[K.S_Y]
    o[O_STRIDE] = _fit(stride, 0.0, 5.0)
    o[O_CAD] = _fit(cad, 0.0, 20.0)
    o[O_SPEED] = _fit(spd, 0.0, 20.0)
    o[O_ESTRIDE] = _fit(es, -20.0, 20.0)
    o[O_ECAD] = _fit(ec, -20.0, 20.0)
    o[O_ESPEED] = _fit(ev, -20.0, 20.0)
    o[O_EENERGY] = _fit((energy - u[3]) / ENERGY_OBS_SCALE_J, -20.0, 20.0)
    o[O_K] = _fit(s[K.S_K] / c[C_K0], 0.0, 10.0)
    o[O_TH] = _fit(s[K.S_TH], -1.5, 1.5)
    o[O_F] = _fit(s[K.S_F] / c[C_MG], -10.0, 10.0)
    o[O_Y] = _fit(s[K.S_Y], 0.0, 10.0)
    o[O_VX] = _fit(s[K.S_VX], -20.0, 20.0)
    o[O_EPREV] = _fit(-s[K.S_EVP] / c[C_SSPEED], -20.0, 20.0)
    o[O_TIME] = _fit(s[K.S_T] / par[K.P_DUR], 0.0, 1.0)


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
        stride = cad = spd = es = ec = ev = 0.0
        rs = rc = rv = rf = 0.0
        if ok:
            spd = r[K.R_SPEED]
            ev = (spd - c[C_VREF]) / c[C_SSPEED]
            if r[K.R_PERIOD] > 0.0:  # touchdown to touchdown: from the 2nd step on
                stride = r[K.R_STRIDE]
                cad = 1.0 / r[K.R_PERIOD]
                es = (stride - c[C_TSTRIDE]) / c[C_SSTRIDE]
                ec = (cad - c[C_TCAD]) / c[C_SCAD]
            rs = -c[C_WSTRIDE] * _soft_sq(es, c[C_CLIP])
            rc = -c[C_WCAD] * _soft_sq(ec, c[C_CLIP])
            rv = -c[C_WSPEED] * _soft_sq(ev, c[C_CLIP])
            f[I_AMP] = r[K.R_AMP]
            f[I_ENERGY] = r[K.R_E]
            f[I_APEX_Y] = r[K.R_APEX_Y]
            f[I_APEX_T] = r[K.R_APEX_T]
            f[I_TRUNC] = 1.0 if s[K.S_T] >= par[K.P_DUR] else 0.0
        else:  # a fall: the worst tracking penalty for every step left, plus fall_penalty
            n_left = max(par[K.P_DUR] - s[K.S_T], 0.0) * c[C_TCAD]
            rf = -(c[C_FALL] + c[C_CLIP] * (c[C_WSTRIDE] + c[C_WCAD] + c[C_WSPEED]) * n_left)
            f[I_TERM] = 1.0
        f[I_REWARD] = rs + rc + rv + rf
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
        _observe(par, s, c, u, stride, cad, spd, es, ec, ev, obs[i])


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
        _observe(params[i], states[i], cfgs[i], u, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, obs[i])


@njit(cache=True)
def _baked_layout():
    """The kernel layout constants as compiled into this module's cached functions."""
    return (K.NP, K.NS, K.NR, K.P_KK, K.P_KTH, K.P_KF, K.P_EREF, K.P_M, K.P_G, K.P_DUR, K.S_N, K.S_T, K.S_Y,
            K.S_VX, K.S_VY, K.S_K, K.S_TH, K.S_F, K.S_EVP, K.S_EL, K.R_SPEED, K.R_PERIOD, K.R_STRIDE,
            K.R_AMP, K.R_E, K.R_APEX_Y, K.R_APEX_T, K.R_K, K.R_TH, K.R_F, K.ST_OK)


_LIVE_LAYOUT = (K.NP, K.NS, K.NR, K.P_KK, K.P_KTH, K.P_KF, K.P_EREF, K.P_M, K.P_G, K.P_DUR, K.S_N, K.S_T, K.S_Y,
                K.S_VX, K.S_VY, K.S_K, K.S_TH, K.S_F, K.S_EVP, K.S_EL, K.R_SPEED, K.R_PERIOD, K.R_STRIDE,
                K.R_AMP, K.R_E, K.R_APEX_Y, K.R_APEX_T, K.R_K, K.R_TH, K.R_F, K.ST_OK)
_COMPILED = (_fit, _pre_step, _soft_sq, _observe, _post_step, _reset_obs)


def _check_compiled_layout() -> None:
    """Numba's cache does not notice changes in another file (kernel.py) and freezes globals:
    if the kernel's layout constants differ from those a cached copy was built with, drop the
    on-disk cache of this module's functions so that they are compiled afresh."""
    if tuple(_baked_layout()) == _LIVE_LAYOUT:
        return
    for fn in _COMPILED + (_baked_layout,):
        fn.recompile()  # flushes the function's on-disk cache index, recompiles loaded signatures


_check_compiled_layout()


# --------------------------------------------------------------------------- settings
@dataclass(frozen=True)
class RewardSpec:
    """Reward weights, error scales (units of the error) and clips; see :class:`SlipRunEnv`."""

    w_stride: float = 1.0
    w_cadence: float = 1.0
    w_speed: float = 1.0
    scale_stride_m: float = 0.005
    scale_cadence_hz: float = 0.02
    scale_speed_mps: float = 0.02
    term_clip: float = 100.0
    fall_penalty: float = 100.0

    def __post_init__(self) -> None:
        for name in ("w_stride", "w_cadence", "w_speed", "fall_penalty"):
            check_range(name, getattr(self, name), 0.0, 1e6, True, True)
        for name in ("scale_stride_m", "scale_cadence_hz", "scale_speed_mps"):
            check_range(name, getattr(self, name), 0.0, 100.0, False, True)
        check_range("term_clip", self.term_clip, 0.0, 1e6, False, True)


@dataclass(frozen=True)
class RunnerConfig:
    """What one runner of a batch needs: participant, targets and the action layout."""

    participant: Participant
    target_stride_m: float
    target_cadence_hz: float
    e_ref_j: float
    energy_action: bool
    decision: str
    duration_s: float
    options: ModelOptions
    reward: RewardSpec

    @classmethod
    def build(cls, participant: str | Participant = "P1", target_stride_m: float | None = None,
              target_cadence_hz: float | None = None, e_ref_j: float | None = None, energy_action: bool = True,
              decision: str = "step", duration_s: float = 60.0, options: ModelOptions = DEFAULT_OPTIONS,
              reward: RewardSpec | None = None) -> "RunnerConfig":
        """Validate the arguments (ValueError naming the parameter and its range) and fill defaults:
        targets = the participant's Table 5 experimental means, E_ref = its Table 4 E_ref."""
        p = get_participant(participant)
        if decision not in DECISIONS:
            raise ValueError(f"decision must be one of {', '.join(DECISIONS)}; got {decision!r}")
        if not isinstance(energy_action, (bool, np.bool_)):
            raise ValueError(f"energy_action must be True or False, got {energy_action!r}")
        if not isinstance(options, ModelOptions):
            raise ValueError(f"options must be a ModelOptions, got {type(options).__name__}")
        stride = p.targets().stride_m if target_stride_m is None else target_stride_m
        cadence = p.targets().cadence_hz if target_cadence_hz is None else target_cadence_hz
        e_ref = p.table4_e_ref_j if e_ref_j is None else e_ref_j
        return cls(
            participant=p,
            target_stride_m=check_range("target_stride_m", stride, 0.0, 5.0, False, True),
            target_cadence_hz=check_range("target_cadence_hz", cadence, 0.0, 20.0, False, True),
            e_ref_j=check_range("e_ref_j", e_ref, *E_REF_RANGE, False, True),
            energy_action=bool(energy_action), decision=decision,
            duration_s=check_range("duration_s", duration_s, *DURATION_RANGE, False, True),
            options=options, reward=RewardSpec() if reward is None else reward,
        )

    def replace_participant(self, participant: str | Participant, given: frozenset[str]) -> "RunnerConfig":
        """Same settings for another participant; the defaults (targets, E_ref) not in ``given``
        (names of explicitly given constructor arguments) follow the new participant."""
        return RunnerConfig.build(
            participant, self.target_stride_m if "target_stride_m" in given else None,
            self.target_cadence_hz if "target_cadence_hz" in given else None,
            self.e_ref_j if "e_ref_j" in given else None, self.energy_action, self.decision, self.duration_s,
            self.options, self.reward)

    def params(self) -> np.ndarray:
        """Kernel parameter row (gains and E_ref are overwritten by every step's action)."""
        return make_params(self.participant, (1.0, 1.0, 1.0), self.e_ref_j, self.options, self.duration_s)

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
        c[C_EMIN] = p.e_min_j
        c[C_EREF] = self.e_ref_j
        c[C_EACT] = 1.0 if self.energy_action else 0.0
        c[C_EPISODE] = 1.0 if self.decision == "episode" else 0.0
        c[C_K0] = p.k_n_per_m
        c[C_MG] = p.mass_kg * G_MPS2
        return c

    @property
    def action_dim(self) -> int:
        return 4 if self.energy_action else 3


def given_defaults(**values: Any) -> frozenset[str]:
    """Names of the optional (None = participant default) arguments that were given."""
    return frozenset(k for k, v in values.items() if v is not None)


def check_init_noise(value: Any) -> float:
    return check_range("init_noise", value, 0.0, 1.0, True, True)


def action_space_for(energy_action: bool) -> spaces.Box:
    n = 4 if energy_action else 3
    return spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)


def observation_space() -> spaces.Box:
    return spaces.Box(OBS_LOW.copy(), OBS_HIGH.copy(), dtype=np.float32)


# --------------------------------------------------------------------------- batch of runners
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
        self.ctls = np.zeros((n, 4))
        self.obs = np.zeros((n, NO), dtype=np.float32)
        self.acts = np.zeros((n, 4))
        for i, cfg in enumerate(self.configs):
            self.set_config(i, cfg)

    def set_config(self, i: int, cfg: RunnerConfig) -> None:
        self.configs[i] = cfg
        self.params[i] = cfg.params()
        self.cfgs[i] = cfg.cfg()

    def reset_rows(self, rows: np.ndarray, rngs: Sequence[np.random.Generator]) -> None:
        """Put ``rows`` at their initial apex (Table 2, perturbed by init_noise with the rows'
        generators ``rngs``, one per row in order) with nominal controls; fills their obs."""
        rows = np.asarray(rows, dtype=np.int64)
        hw = INIT_NOISE_HALF_WIDTHS
        for i, rng in zip(rows, rngs):
            p = self.configs[i].participant
            theta0, vx0, y0 = p.theta0_rad, p.vx0_mps, p.y0_m
            s = self.init_noise[i]
            if s > 0.0:
                u = rng.uniform(-1.0, 1.0, size=3)
                theta0 = theta0 + math.radians(hw["theta0_deg"]) * s * u[0]
                vx0 = vx0 + hw["vx0_mps"] * s * u[1]
                y0 = y0 + hw["y0_m"] * s * u[2]
            K.init_state(self.params[i], p.k_n_per_m, theta0, p.f_in0_n, 0.0, y0, vx0, self.states[i])
        self.records[rows] = 0.0
        _reset_obs(self.params, self.states, self.cfgs, self.ctls, rows, self.obs)

    def step(self, actions: np.ndarray, active: np.ndarray, info: np.ndarray) -> None:
        """Advance the active rows by one running step; ``actions`` (N, 3 or 4) float64 (finite),
        ``info`` (N, NI) output. Observations are left in ``self.obs``."""
        self.acts[:, : actions.shape[1]] = actions
        _pre_step(self.params, self.states, self.cfgs, self.acts, self.ctls, active)
        status = K.step_batch_serial(self.params, self.states, self.records, active)
        _post_step(self.params, self.states, self.records, self.cfgs, self.ctls, status, active, self.obs, info)


def check_actions(actions: Any, n: int, dim: int) -> np.ndarray:
    """Actions as a float64 (n, dim) array; ValueError on a wrong shape or a NaN/inf entry."""
    try:
        a = np.asarray(actions, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"action must be numbers of shape ({dim},), got {actions!r}") from None
    if a.size != n * dim:
        want = f"({dim},)" if n == 1 else f"({n}, {dim})"
        raise ValueError(f"action must have shape {want} (Box(-1, 1)), got shape {a.shape}")
    a = a.reshape(n, dim)
    if not np.isfinite(a).all():
        bad = np.argwhere(~np.isfinite(a))[0]
        raise ValueError(f"action must be finite (NaN/inf are rejected; finite values are clipped to "
                         f"[-1, 1]); got {a[tuple(bad)]} at index {tuple(int(x) for x in bad)}")
    return a


# --------------------------------------------------------------------------- the environment
class SlipRunEnv(gym.Env):
    r"""
    ## Description

    A planar spring-loaded inverted pendulum (SLIP) runner with the three "motion tactics" of
    Kitagawa, Tanaka, Murai and Kusaka, *Motion Tactics Model Combining Multiple Tactics to
    Represent Individual Differences in Human Running Motion*, Appl. Sci. 2025, 15(6), 3221
    (Eq. 4-10). After every step the tactics adapt the leg stiffness (speed tactic T_k), the
    landing angle (stability tactic T_theta) and the push-off force (energy tactic T_f) with
    gains K_j = w_j K_j_base (Table 3). The agent chooses the tactic weights w_j (and the
    reference energy E_ref) and is rewarded for running with the participant's stride and
    cadence (Table 5) at the treadmill speed v_ref = 2.22 m/s (section 4.1).

    **One environment step is one running step**, apex to apex, of the fast compiled simulator.
    Step with action a_t: map a_t to (w, E_ref); write K_j = w_j K_j_base and E_ref into the
    runner's kernel parameters; ``kernel.update_controls`` (the tactics, using the last step's
    measurements); ``kernel.simulate_step``. This is the sequence of ``kernel.run_one``, so a
    constant action reproduces ``simulate(participant, weights, e_ref_j)`` step for step (bit
    for bit, records equal).

    ## Action Space

    ``Box(-1, 1, (4,), float32)``, or ``(3,)`` with ``energy_action=False``. Affine map:

    | index | action | mapped to | range |
    |---|---|---|---|
    | 0 | a_0 | w_k = 1 + a_0 | [0, 2] |
    | 1 | a_1 | w_theta = 1 + a_1 | [0, 2] |
    | 2 | a_2 | w_f = 1 + a_2 | [0, 2] |
    | 3 | a_3 | E_ref = E_min + 150 (1 + a_3) J | [E_min, E_min + 300] J |

    E_min is the participant's Table 3 value; [0, 2] is the weight range and E_min..E_min + 300 J
    the E_ref sweep of section 3.2.3. Without the energy component E_ref is the constructor's
    ``e_ref_j`` (default: Table 4). Contract: finite out-of-range entries are clipped to [-1, 1];
    NaN or inf raise ``ValueError``; float64 actions are used at full precision.
    ``decision="step"`` applies every action; ``decision="episode"`` holds the first action
    of the episode for the whole run (later actions are checked but ignored), a constant
    strategy as in the paper's grid search.

    ## Observation Space

    ``Box(low, high, (14,), float32)`` with finite bounds; every entry is clipped into its
    bounds (NaN -> 0 first), so observations are always finite and inside the space.

    | index | name | low | high | meaning |
    |---|---|---|---|---|
    | 0 | stride_m | 0 | 5 | last step's stride, touchdown to touchdown (m) |
    | 1 | cadence_hz | 0 | 20 | 1 / touchdown-to-touchdown time (steps/s) |
    | 2 | speed_mps | 0 | 20 | last step's mean speed v_ave (m/s) |
    | 3 | stride_error | -20 | 20 | (stride - stride*) / scale_stride_m |
    | 4 | cadence_error | -20 | 20 | (cadence - cadence*) / scale_cadence_hz |
    | 5 | speed_error | -20 | 20 | (v_ave - v_ref) / scale_speed_mps |
    | 6 | energy_error | -20 | 20 | (E - E_ref) / 100 J (last flight's energy) |
    | 7 | k_rel | 0 | 10 | k / participant's k (Table 1) |
    | 8 | theta_rad | -1.5 | 1.5 | landing angle for the next step (rad) |
    | 9 | f_in_rel | -10 | 10 | push-off force f_in / (m g) |
    | 10 | apex_height_m | 0 | 10 | COG height at the current apex (m) |
    | 11 | apex_vx_mps | -20 | 20 | horizontal speed at the current apex (m/s) |
    | 12 | speed_error_prev | -20 | 20 | controller's stored -e_v(i-1) / scale_speed_mps |
    | 13 | time_frac | 0 | 1 | elapsed time / duration_s |

    Stride and cadence need two touchdowns: they and their errors are 0 on the first step and at
    reset; speed and its error are 0 at reset. At reset E is the initial apex energy and E_ref the
    nominal one (``e_ref_j``); afterwards E_ref is the one of the last action.

    ## Rewards

    With e_s = (stride - stride*) / s_stride, e_c = (cadence - cadence*) / s_cadence,
    e_v = (v_ave - v_ref) / s_speed and the soft clip q(e) = e^2 / (1 + e^2 / term_clip) (~e^2 for
    small e, increasing, always below ``term_clip``, so rewards are finite and bounded):

        r = -(w_stride q(e_s) + w_cadence q(e_c) + w_speed q(e_v))        (e_s = e_c = 0 on step 1)

    Defaults s_stride = 5 mm, s_cadence = 0.02 steps/s, s_speed = 0.02 m/s, term_clip = 100: a 2 mm
    stride error costs 0.16 and 1 mm 0.04 per step, while errors up to ~10 cm stay on the
    increasing part, so the reward discriminates at the millimetre level. A fall ends the episode
    with ``r = -(fall_penalty + term_clip (w_stride + w_cadence + w_speed) n_left)``, n_left =
    (duration_s - t) x cadence* the steps left, so falling is never cheaper than running on. The
    terms are in ``info`` (``reward_stride``, ``reward_cadence``, ``reward_speed``, ``reward_fall``).

    ## Starting State

    The participant's initial apex of Table 2 (theta0, vx0, y0; vy = 0), k of Table 1 and
    f_in = 0. With ``init_noise`` = s in [0, 1], theta0, vx0 and y0 are perturbed uniformly by
    +- 2 s deg, +- 0.1 s m/s and +- 0.02 s m, drawn from the env's seeded ``np_random``.

    ## Episode End

    * Termination: a fall, i.e. the kernel's status is not ``"ok"`` (apex below touchdown height,
      COG below ``floor_frac`` L0, running backwards, no take-off, non-finite state);
      ``info["fall_reason"]`` names it.
    * Truncation: the apex time reaches ``duration_s`` (60 s by default, the paper's run length).

    ``step`` after the episode ended (or before the first ``reset``) raises ``RuntimeError``.

    ## Arguments

    | argument | default | meaning |
    |---|---|---|
    | participant | "P1" | "P1".."P4", a TOML path or a ``Participant`` |
    | decision | "step" | "step" or "episode" (hold the first action) |
    | energy_action | True | 4th action component sets E_ref; else E_ref = e_ref_j |
    | e_ref_j | None | E_ref (J) without energy action; None = Table 4 |
    | duration_s | 60.0 | run length (s), (0, 3600] |
    | target_stride_m | None | stride target (m); None = Table 5 experimental mean |
    | target_cadence_hz | None | cadence target (steps/s); None = Table 5 experimental mean |
    | w_stride, w_cadence, w_speed | 1.0 | reward weights, >= 0 |
    | scale_stride_m | 0.005 | stride error scale (m) |
    | scale_cadence_hz | 0.02 | cadence error scale (steps/s) |
    | scale_speed_mps | 0.02 | speed error scale (m/s); speed target = participant's v_ref |
    | term_clip | 100.0 | bound of each reward term |
    | fall_penalty | 100.0 | extra penalty on a fall |
    | init_noise | 0.0 | initial-state perturbation scale in [0, 1] |
    | options | DEFAULT_OPTIONS | the simulator's open modelling choices (``ModelOptions``) |
    | render_mode | None | None or "rgb_array" |

    ``reset(seed=..., options={"participant": ..., "init_noise": ...})``: Gymnasium seeding; the
    options change the env's participant (targets and E_ref defaults follow it unless given to
    the constructor) and noise from this reset on, and persist across later resets.

    ``render_mode="rgb_array"`` returns a (400, 600, 3) uint8 picture: ground, the leg at the next
    landing angle, the mass and the COG trace of the last steps.

    ## Vectorized environment

    ``gymnasium.make_vec("SlipRun-v0", num_envs=N, vectorization_mode="vector_entry_point")``
    returns :class:`slip_env.vector_env.SlipRunVectorEnv`, which advances all N runners with one
    compiled kernel call per step and gives exactly what N of these envs give (seeds seed + i).
    For Stable-Baselines3 use ``agents.vec_env.SlipRunSB3VecEnv``.

    ## Version History

    * v0: initial version.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 3}

    def __init__(self, participant: str | Participant = "P1", decision: str = "step", energy_action: bool = True,
                 e_ref_j: float | None = None, duration_s: float = 60.0, target_stride_m: float | None = None,
                 target_cadence_hz: float | None = None, w_stride: float = 1.0, w_cadence: float = 1.0,
                 w_speed: float = 1.0, scale_stride_m: float = 0.005, scale_cadence_hz: float = 0.02,
                 scale_speed_mps: float = 0.02, term_clip: float = 100.0, fall_penalty: float = 100.0,
                 init_noise: float = 0.0, options: ModelOptions = DEFAULT_OPTIONS, render_mode: str | None = None):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        reward = RewardSpec(w_stride, w_cadence, w_speed, scale_stride_m, scale_cadence_hz, scale_speed_mps,
                            term_clip, fall_penalty)
        cfg = RunnerConfig.build(participant, target_stride_m, target_cadence_hz, e_ref_j, energy_action, decision,
                                 duration_s, options, reward)
        self._given = given_defaults(target_stride_m=target_stride_m, target_cadence_hz=target_cadence_hz,
                                     e_ref_j=e_ref_j)
        self.render_mode = render_mode
        self.action_space = action_space_for(cfg.energy_action)
        self.observation_space = observation_space()
        self._batch = RunnerBatch([cfg], [init_noise])
        self._active = np.ones(1, dtype=np.bool_)
        self._history: list[np.ndarray] = []
        self._needs_reset = True

    # ------------------------------------------------------------------ properties
    @property
    def config(self) -> RunnerConfig:
        """The runner's settings (participant, targets, E_ref, decision, duration, reward)."""
        return self._batch.configs[0]

    @property
    def participant(self) -> Participant:
        return self.config.participant

    @property
    def last_record(self) -> np.ndarray:
        """The last simulated step's record (layout ``kernel.R_*``), a copy."""
        return self._batch.records[0].copy()

    @property
    def kernel_state(self) -> np.ndarray:
        """The runner's kernel state (layout ``kernel.S_*``), a copy."""
        return self._batch.states[0].copy()

    def action_to_controls(self, action: Any) -> tuple[tuple[float, float, float], float]:
        """The (w_k, w_theta, w_f) and E_ref (J) an action maps to (clipped; NaN/inf rejected)."""
        a = np.zeros(4)
        a[: self.action_space.shape[0]] = check_actions(action, 1, self.action_space.shape[0])[0]
        ctl = np.zeros(4)
        c = self._batch.cfgs[0]
        controls_from_action(a, c[C_EMIN], E_REF_SPAN_J, c[C_EREF], c[C_EACT] == 1.0, ctl)
        return (float(ctl[0]), float(ctl[1]), float(ctl[2])), float(ctl[3])

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if options:
            self._apply_reset_options(options)
        self._batch.reset_rows(np.zeros(1, dtype=np.int64), [self.np_random])
        self._history = []
        self._needs_reset = False
        return self._batch.obs[0].copy(), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._needs_reset:
            raise RuntimeError("call reset() before step() (and after an episode ended)")
        acts = check_actions(action, 1, self.action_space.shape[0])
        info_row = np.empty((1, NI))
        self._batch.step(acts, self._active, info_row)
        reward, terminated, truncated, info = self._unpack(info_row[0])
        self._needs_reset = terminated or truncated
        if self.render_mode is not None:
            self._remember_step(terminated)
        return self._batch.obs[0].copy(), reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called with render_mode=None; pass render_mode='rgb_array'")
            return None
        from .render import render_runner

        return render_runner(self._history, self._batch.states[0], self._batch.params[0])

    # ------------------------------------------------------------------ helpers
    def _apply_reset_options(self, options: dict[str, Any]) -> None:
        unknown = set(options) - {"participant", "init_noise"}
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; allowed: participant, init_noise")
        if "participant" in options:
            cfg = self.config.replace_participant(options["participant"], self._given)
            self._batch.set_config(0, cfg)
        if "init_noise" in options:
            self._batch.init_noise[0] = check_init_noise(options["init_noise"])

    @staticmethod
    def _unpack(row: np.ndarray) -> tuple[float, bool, bool, dict[str, Any]]:
        """(reward, terminated, truncated, info) from an info row (layout I_*)."""
        values = row.tolist()
        info: dict[str, Any] = dict(zip(INFO_KEYS, values[I_STRIDE:]))
        status = int(values[I_STATUS])
        info["status"] = status
        terminated = values[I_TERM] == 1.0
        if terminated:
            info["fall_reason"] = STATUS_NAMES[status]
        return values[I_REWARD], terminated, values[I_TRUNC] == 1.0, info

    def _remember_step(self, failed: bool) -> None:
        if not failed:
            self._history.append(self._batch.records[0].copy())
            del self._history[:-8]
