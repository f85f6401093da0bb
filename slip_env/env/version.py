"""What an env version is: one :class:`EnvVersion` object, chosen when an env is made.

A version brings its settings and reward dataclasses (their fields are its keyword arguments),
the length of its observation, the compiled step's reward rule (:data:`REWARD_PENALTIES` or
:data:`REWARD_CLOSENESS`) and its action rule (:attr:`EnvVersion.rule`: the E_ref
range of the energy action, the default E_ref, the control filter and increment, the amplitude
target). Each version lives in a module of its own (:mod:`.v0`, :mod:`.v1`);
:data:`slip_env.env.versions.VERSIONS` lists them, and nothing else branches on a version's
number: the compiled step (:mod:`.step`) reads the reward rule from the runner's constants row
(``C_REWARD``) and the observation's length from its observation array.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Callable, Mapping

from ..model.participants import Participant


REWARD_PENALTIES = 0
"""SlipRun-v0's reward: minus the weighted soft-clipped squared errors; a fall costs the worst
tracking penalty for every step left plus the fall penalty."""
REWARD_CLOSENESS = 1
"""SlipRun-v1's reward: the weighted mean of closeness terms, in (0, 1]; a fall ends the episode
with reward 0."""


@dataclass(frozen=True)
class ActionRule:
    """A runner's action under its version: the energy action's E_ref range
    (``e_ref_low_j`` .. ``e_ref_low_j + e_ref_span_j``), the E_ref used where the settings give
    none, the controls' first-order lag (1: none), the action increment (0: absolute actions) and
    the amplitude target (m; NaN when neither the fourth tactic nor the amplitude reward is on)."""

    e_ref_low_j: float
    e_ref_span_j: float
    default_e_ref_j: float
    control_filter: float
    action_increment: float
    target_amplitude_m: float


@dataclass(frozen=True)
class EnvVersion:
    """One env version, ``SlipRun-v<number>``: what its module (:mod:`.v0`, :mod:`.v1`) declares."""

    number: int
    env_id: str
    settings: type
    """Its settings dataclass (fields: keyword arguments besides the participant, the reward,
    ``init_noise`` and ``render_mode``)."""
    reward: type
    """Its reward dataclass (fields: the reward's keyword arguments)."""
    entry_points: tuple[str, str]
    """Gymnasium's (entry point, vector entry point) of its id."""
    obs_dims: tuple[int, int]
    """Entries of an observation: without, and with, the amplitude's entries (the fourth tactic or
    the amplitude reward on)."""
    reward_rule: int
    """The compiled step's reward: :data:`REWARD_PENALTIES` or :data:`REWARD_CLOSENESS`."""
    rule: Callable[[Participant, Any, Any, float], ActionRule] = dataclasses.field(repr=False)
    """``rule(p, settings, reward, stride_m)``: the checked :class:`ActionRule` of participant ``p``
    at the target stride ``stride_m`` (ValueError naming the parameter and its range)."""

    def obs_dim(self, amplitude: bool = False) -> int:
        """Entries of an observation (``amplitude``: the amplitude's entries are on)."""
        return self.obs_dims[1 if amplitude else 0]

    def kwargs(self) -> tuple[str, ...]:
        """Its keyword arguments (besides participant, init_noise, render_mode): the settings'
        fields, then the reward's."""
        return (tuple(f.name for f in dataclasses.fields(self.settings))
                + tuple(f.name for f in dataclasses.fields(self.reward)))

    def split_kwargs(self, kwargs: Mapping[str, Any]) -> tuple[Any, Any]:
        """``(settings, reward)`` of an env's keyword arguments; an unknown name is a ValueError
        listing the allowed ones. Both dataclasses check their values on construction."""
        allowed = self.kwargs()
        unknown = sorted(set(kwargs) - set(allowed))
        if unknown:
            raise ValueError(f"unknown {self.env_id} argument(s) {unknown}; allowed: participant, init_noise, "
                             f"render_mode, {', '.join(allowed)}")
        reward = self.reward(**{k: v for k, v in kwargs.items() if k in self.reward.__dataclass_fields__})
        settings = self.settings(**{k: v for k, v in kwargs.items() if k in self.settings.__dataclass_fields__})
        return settings, reward
