"""The settings every env version shares: the reward terms (:class:`RewardTerms`, the base of each
version's reward) and the env settings (:class:`EnvSettings`, SlipRun-v0's and the base of later
versions'). Their fields are the envs' keyword arguments, checked on construction. Each version's
own settings and reward are in its module (:mod:`.v0`, :mod:`.v1`)."""

from __future__ import annotations

from dataclasses import dataclass

from ..checks import check_range
from ..model.options import DEFAULT_OPTIONS, ModelOptions
from ..simulate import DEFAULT_DURATION_S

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
