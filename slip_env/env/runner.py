"""One runner's resolved settings (:class:`RunnerConfig`: participant, targets, E_ref range, action
layout, under its env version's rule) with the constants row the compiled step reads
(:meth:`RunnerConfig.cfg`)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..checks import check_bool, check_choice, check_range, shown
from ..model.options import ModelOptions
from ..model.participants import G_MPS2, Participant, get_participant
from ..simulate import E_REF_RANGE, check_duration, make_params
from ..strategy import E_REF_SPAN_J
from .indices import (C_TSTRIDE, C_TCAD, C_VREF, C_SSTRIDE, C_SCAD, C_SSPEED, C_WSTRIDE, C_WCAD, C_WSPEED, C_CLIP,
                      C_FALL, C_ELOW, C_ESPAN, C_EREF, C_EACT, C_EPISODE, C_K0, C_MG,
                      C_REWARD, C_FILTER, C_INCR, C_NT, C_PT, C_KB, C_TAMP, C_SAMP, C_WAMP, NC)
from .schema import DECISIONS, POPULATION, action_dim_for
from .settings import EnvSettings
from .v0 import RewardSpec
from .versions import env_version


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

        The action's E_ref range, the default E_ref, the controls' lag and increment and the
        amplitude target are the version's rule (:attr:`slip_env.env.version.EnvVersion.rule`):
        v0, E_min (Table 3) .. E_min + 300 J (section 3.2.3); v1, E* +- ``e_ref_half_span_j``,
        E* = :func:`slip_env.strategy.feasible_energy_j` at the target stride (also v1's default
        ``e_ref_j``).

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
        rule = env_version(version).rule(p, st, reward, stride)
        e_ref = rule.default_e_ref_j if st.e_ref_j is None else st.e_ref_j
        return cls(
            participant=p, target_stride_m=stride,
            target_cadence_hz=check_range("target_cadence_hz", cadence, 0.0, 20.0, False, True),
            e_ref_j=check_range("e_ref_j", e_ref, *E_REF_RANGE, False, True),
            energy_action=bool(st.energy_action), decision=st.decision,
            duration_s=check_duration(st.duration_s),
            options=st.options, reward=reward, settings=st, version=version, e_ref_low_j=rule.e_ref_low_j,
            e_ref_span_j=rule.e_ref_span_j, control_filter=rule.control_filter,
            action_increment=rule.action_increment, target_amplitude_m=rule.target_amplitude_m,
        )

    def draw(self, rng: np.random.Generator) -> "RunnerConfig":
        """A population config's next runner: training runner ``rng.integers(TRAIN_SIZE)`` of
        :func:`slip_env.population.draw_runner` with this config's settings (still a population
        config)."""
        from ..population import ADULT_TRAIN_BANK, MIXED_ADULT_SHARE, TRAIN_SIZE, draw_runner

        pop = getattr(self.settings, "population", "paper")
        if pop == "mixed":  # (the paper branch below keeps a "paper" env's draws as they were)
            pop = "adult" if rng.random() < MIXED_ADULT_SHARE else "paper"
        if pop == "paper" and getattr(self.settings, "population", "paper") == "paper":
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
        """Per observation entry, the factor ``normalize_obs`` multiplies it by
        (:data:`slip_env.env.v1.OBS_NORMALIZED`); None when it is off."""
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
        o = self.options
        return make_params(self.participant, (1.0,) * o.n_tactics, self.e_ref_j, o, self.duration_s,
                           self.target_amplitude_m if o.potential_tactic != "off" else None)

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
        c[C_ELOW] = self.e_ref_low_j  # the action's E_ref range (see build)
        c[C_ESPAN] = self.e_ref_span_j
        c[C_EREF] = self.e_ref_j
        c[C_EACT] = 1.0 if self.energy_action else 0.0
        c[C_EPISODE] = 1.0 if self.decision == "episode" else 0.0
        c[C_K0] = p.k_n_per_m
        c[C_MG] = p.mass_kg * G_MPS2
        c[C_REWARD] = float(env_version(self.version).reward_rule)
        c[C_FILTER] = self.control_filter
        c[C_INCR] = self.action_increment
        c[C_NT] = float(self.options.n_tactics)
        c[C_PT] = 1.0 if self.options.potential_tactic != "off" else 0.0
        for j, tactic in enumerate(self.options.tactics):
            c[C_KB + j] = tactic.base_gain(p, self.options)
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
    def action_dim(self) -> int:
        return action_dim_for(self.energy_action, self.options.n_tactics)

    @property
    def obs_dim(self) -> int:
        return env_version(self.version).obs_dim(self.amplitude_on)
