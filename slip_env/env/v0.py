"""``SlipRun-v0``, the environment as first published (kept unchanged, for reproducibility): its
reward (:class:`RewardSpec`: closeness terms, a clip and a fall penalty), its 14 observation
entries and its action rule (E_ref from E_min to E_min + 300 J, the controls as the action sets
them). Its settings are the shared :class:`~slip_env.env.settings.EnvSettings`."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..checks import check_range
from ..model.participants import Participant
from ..strategy import E_REF_SPAN_J
from .indices import NO
from .settings import EnvSettings, RewardTerms
from .version import REWARD_PENALTIES, ActionRule, EnvVersion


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


def action_rule(p: Participant, settings: EnvSettings, reward: Any, stride_m: float) -> ActionRule:
    """E_ref from E_min (Table 3) to E_min + 300 J (section 3.2.3), Table 4's E_ref by default, no
    lag and no increment; the paper's three tactics only."""
    if settings.options.potential_tactic != "off":
        raise ValueError("options.potential_tactic (the fourth tactic) is a SlipRun-v1 option; SlipRun-v0 runs "
                         "the paper's three tactics")
    if settings.options.extra_tactics:
        raise ValueError("options.extra_tactics is a SlipRun-v1 option; SlipRun-v0 runs the paper's three tactics")
    return ActionRule(p.e_min_j, E_REF_SPAN_J, p.table4_e_ref_j, 1.0, 0.0, math.nan)


V0 = EnvVersion(0, "SlipRun-v0", EnvSettings, RewardSpec,
                ("slip_env.env:SlipRunEnv", "slip_env.vector_env:SlipRunVectorEnv"), (NO, NO), REWARD_PENALTIES,
                action_rule)
"""SlipRun-v0 (:class:`~slip_env.env.sliprun.SlipRunEnv`)."""
