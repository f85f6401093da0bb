"""The env's settings: the reward specs and env settings of each version (their fields are the
envs' keyword arguments, checked on construction) and :class:`RunnerConfig`, one runner's resolved
settings (participant, targets, E_ref range, action layout) with the constants row the compiled step
reads (:meth:`RunnerConfig.cfg`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from .. import strategy
from ..checks import check_bool, check_choice, check_range, shown
from ..measure import AMPLITUDE_TOL_M
from ..model.options import DEFAULT_OPTIONS, ModelOptions
from ..model.participants import G_MPS2, Participant, get_participant
from ..simulate import DEFAULT_DURATION_S, E_REF_RANGE, check_duration, make_params
from ..strategy import E_REF_SPAN_J
from .indices import (C_TSTRIDE, C_TCAD, C_VREF, C_SSTRIDE, C_SCAD, C_SSPEED, C_WSTRIDE, C_WCAD, C_WSPEED, C_CLIP,
                      C_FALL, C_KKB, C_KTHB, C_KFB, C_ELOW, C_ESPAN, C_EREF, C_EACT, C_EPISODE, C_K0, C_MG,
                      C_VERSION, C_FILTER, C_INCR, C_NT, C_KPB, C_TAMP, C_SAMP, C_WAMP, NC)
from .schema import DECISIONS, POPULATION, action_dim_for, obs_dim_for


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
    scale_amplitude_m: float = AMPLITUDE_TOL_M
    """Amplitude error scale (m): the 2 mm tolerance of the amplitude target
    (:data:`slip_env.measure.AMPLITUDE_TOL_M`)."""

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
    population: str = "paper"
    """Which population ``participant="population"`` draws from (:data:`slip_env.population.POPULATIONS`,
    or ``"mixed"``: each runner from either, :data:`slip_env.population.MIXED_ADULT_SHARE`); only
    with that participant."""
    normalize_obs: bool = False
    """Express the observation's entries that carry a runner's scale in the runner's own units
    (:data:`OBS_NORMALIZED`); off leaves the observation as it was."""


OBS_NORMALIZED = {0: "stride_m / target stride", 1: "cadence_hz / target cadence", 2: "speed_mps / v_ref",
                  6: "(E - E_ref) / (m g L0)", 10: "apex height / L0", 11: "apex vx / v_ref"}
"""SlipRun-v1's observation entries that ``normalize_obs=True`` rescales (index: what it then is),
so that one policy sees runners of every speed and size alike. The errors (entries 3-5, 18) are
already in the target's tolerance units, k, theta and f_in relative or dimensionless, the controls
in action units."""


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
        pop = getattr(settings, "population", "paper")
        if version == 1:
            from ..population import POPULATIONS

            check_choice("population", pop, POPULATIONS + ("mixed",))
            check_bool("normalize_obs", settings.normalize_obs)  # type: ignore[attr-defined]
            if pop != "paper" and not (isinstance(participant, str) and participant == POPULATION):
                raise ValueError(f"population={pop!r} is used only with participant='population'")
        if isinstance(participant, str) and participant == POPULATION:
            for name in ("target_stride_m", "target_cadence_hz", "e_ref_j"):
                if getattr(settings, name) is not None:
                    raise ValueError(f"{name} must be None with participant='population' (each drawn runner "
                                     f"has its own target and E*), got {shown(getattr(settings, name))}")
            from ..population import draw_runner

            first = draw_runner("train", 0, "paper" if pop == "mixed" else pop).participant
            cfg = cls.build(first, dataclasses.replace(settings, population="paper") if pop != "paper" else settings,
                            reward, version)
            return dataclasses.replace(cfg, population=True, settings=settings)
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
            duration_s=check_duration(st.duration_s),
            options=st.options, reward=reward, settings=st, version=version, e_ref_low_j=low, e_ref_span_j=span,
            control_filter=lag, action_increment=incr, target_amplitude_m=amp,
        )

    def draw(self, rng: np.random.Generator) -> "RunnerConfig":
        """A population config's next runner: training runner ``rng.integers(TRAIN_SIZE)`` of
        :func:`slip_env.population.draw_runner` with this config's settings (still a population
        config)."""
        from ..population import ADULT_TRAIN_BANK, MIXED_ADULT_SHARE, TRAIN_SIZE, draw_runner

        pop = getattr(self.settings, "population", "paper")
        if pop == "mixed":  # (the paper branch below keeps a "paper" env's draws as they were)
            pop = "adult" if rng.random() < MIXED_ADULT_SHARE else "paper"
        if pop == "paper" and self.settings.population == "paper":  # type: ignore[attr-defined]
            runner = draw_runner("train", int(rng.integers(TRAIN_SIZE))).participant
            return dataclasses.replace(RunnerConfig.build(runner, self.settings, self.reward, self.version),
                                       population=True)
        if pop == "paper":
            runner = draw_runner("train", int(rng.integers(TRAIN_SIZE))).participant
        else:
            runner = draw_runner("train", int(rng.integers(ADULT_TRAIN_BANK)), pop).participant
        cfg = RunnerConfig.build(runner, dataclasses.replace(self.settings, population="paper"), self.reward,
                                 self.version)
        return dataclasses.replace(cfg, population=True, settings=self.settings)

    def obs_scale(self) -> np.ndarray | None:
        """Per observation entry, the factor ``normalize_obs`` multiplies it by (:data:`OBS_NORMALIZED`);
        None when it is off."""
        if not getattr(self.settings, "normalize_obs", False):
            return None
        from .schema import ENERGY_OBS_SCALE_J

        p = self.participant
        f = np.ones(self.obs_dim)
        f[0] = 1.0 / self.target_stride_m
        f[1] = 1.0 / self.target_cadence_hz
        f[2] = f[11] = 1.0 / p.v_ref_mps
        f[6] = ENERGY_OBS_SCALE_J / (p.mass_kg * G_MPS2 * p.l0_m)
        f[10] = 1.0 / p.l0_m
        return f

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
