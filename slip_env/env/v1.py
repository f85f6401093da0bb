"""``SlipRun-v1``, what standard RL needs: its reward (:class:`RewardSpecV1`: the weighted mean of
closeness terms in (0, 1], no penalties, the amplitude's term optional), its settings
(:class:`EnvSettingsV1`: v0's plus the energy action's half span, the controls' lag and increment,
the amplitude target), its 19 observation entries (22 with the amplitude's) and its action rule
(E_ref around the feasible energy E* at the target stride)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .. import strategy
from ..checks import check_range
from ..measure import AMPLITUDE_TOL_M
from ..model.participants import Participant
from .indices import NO_P, NO_V1
from .settings import EnvSettings, RewardTerms
from .version import REWARD_CLOSENESS, ActionRule, EnvVersion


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


def action_rule(p: Participant, settings: EnvSettingsV1, reward: Any, stride_m: float) -> ActionRule:
    """E_ref = E* +- ``e_ref_half_span_j``, E* = :func:`slip_env.strategy.feasible_energy_j` at the
    target stride (also the default E_ref); the settings' lag and increment; the amplitude target
    (the participant's experimental amplitude unless given) when the fourth tactic or the amplitude
    reward is on."""
    st = settings
    amp = math.nan
    if st.options.potential_tactic != "off" or reward.w_amplitude > 0.0:
        given = st.target_amplitude_m
        if given is None and p.experiment is None:
            raise ValueError(f"target_amplitude_m is needed for participant {p.name!r}: it has no experimental "
                             "amplitude ([experiment] in its TOML)")
        amp = p.experiment.amplitude_mm * 1e-3 if given is None else check_range("target_amplitude_m", given,
                                                                                 0.0, 1.0, False, True)
    elif st.target_amplitude_m is not None:
        raise ValueError("target_amplitude_m is used only with the fourth tactic (options.potential_tactic) or "
                         "w_amplitude > 0")
    half = check_range("e_ref_half_span_j", st.e_ref_half_span_j, 0.0, 1e4, False, True)
    lag = check_range("control_filter", st.control_filter, 0.0, 1.0, False, True)
    incr = 0.0 if st.action_increment is None else check_range("action_increment", st.action_increment,
                                                               0.0, 1.0, False, True)
    centre = strategy.feasible_energy_j(p, stride_m)
    return ActionRule(centre - half, 2.0 * half, centre, lag, incr, amp)


V1 = EnvVersion(1, "SlipRun-v1", EnvSettingsV1, RewardSpecV1,
                ("slip_env.env:SlipRunV1Env", "slip_env.env:SlipRunV1VectorEnv"), (NO_V1, NO_P), REWARD_CLOSENESS,
                action_rule)
"""SlipRun-v1 (:class:`~slip_env.env.sliprun.SlipRunV1Env`)."""
