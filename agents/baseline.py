"""The paper's analytic motion tactics as a policy: one constant (weights, E_ref) action.

Kitagawa et al. (Appl. Sci. 2025, 15(6), 3221) run the three tactics with fixed weights
w = (w_k, w_theta, w_f) and a fixed reference energy E_ref for the whole run. In SlipRun-v0
that is a constant action; :class:`TacticsPolicy` produces it with Stable-Baselines3's
``predict`` signature, so one evaluation function (:func:`agents.evaluate.evaluate_policy`)
runs it and a trained SB3 model alike.

Example::

    from agents.baseline import TacticsPolicy
    pi = TacticsPolicy.table4("P3")                  # Table 4 weights and E_ref
    actions, _ = pi.predict(obs, deterministic=True)
"""

from __future__ import annotations

from typing import Any

import numpy as np

from slip_env.strategy import E_REF_SPAN_J, strategy_to_action
from slip_env.checks import check_range
from slip_env.model.participants import Participant, check_weights, get_participant


class TacticsPolicy:
    """Constant action mapping to tactic weights ``weights`` and reference energy ``e_ref_j``.

    Args:
        weights: (w_k, w_theta, w_f), each in [0, 2] (section 3.2.3).
        e_ref_j: E_ref (J) in [E_min, E_min + 300] of the participant (Table 3; the action's
            range); ``None`` = the participant's Table 4 E_ref. Must be ``None`` when
            ``energy_action=False`` (the env's own ``e_ref_j`` is then used).
        participant: whose E_min defines the action map (name, TOML path or Participant).
        energy_action: whether the env's action has the E_ref component (4 entries) or not (3).

    The action is :func:`slip_env.strategy.strategy_to_action` of (weights, E_ref) with E_ref's range
    starting at E_min (Table 3), the inverse of the env's map; the env recovers the weights and
    E_ref to within a rounding error (exactly for weights in [0.5, 2]).
    """

    def __init__(self, weights: Any = (1.0, 1.0, 1.0), e_ref_j: float | None = None,
                 participant: str | Participant = "P1", energy_action: bool = True):
        p = get_participant(participant)
        self.participant = p
        self.weights = check_weights(weights)
        if energy_action:
            e = p.table4_e_ref_j if e_ref_j is None else e_ref_j
            self.e_ref_j: float | None = check_range("e_ref_j", e, p.e_min_j, p.e_min_j + E_REF_SPAN_J)
        elif e_ref_j is not None:
            raise ValueError("e_ref_j must be None when energy_action=False (set e_ref_j on the env instead)")
        else:
            self.e_ref_j = None
        self.action = strategy_to_action(self.weights, self.e_ref_j, p.e_min_j)

    @classmethod
    def table4(cls, participant: str | Participant, **kw: Any) -> "TacticsPolicy":
        """The participant's Table 4 weights and E_ref."""
        p = get_participant(participant)
        return cls(p.table4_weights, kw.pop("e_ref_j", None), p, **kw)

    @classmethod
    def base_gains(cls, participant: str | Participant, **kw: Any) -> "TacticsPolicy":
        """Base gains (all weights 1, i.e. K_j = K_j_base of Table 3) with Table 4's E_ref."""
        p = get_participant(participant)
        return cls((1.0, 1.0, 1.0), kw.pop("e_ref_j", None), p, **kw)

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        """SB3-style: the constant action for one observation (shape (obs_dim,)) or a batch
        (shape (n, obs_dim)) -> (actions of shape (act_dim,) or (n, act_dim), None)."""
        obs = np.asarray(observation)
        if obs.ndim <= 1:
            return self.action.copy(), None
        return np.tile(self.action, (obs.shape[0], 1)), None

    def __repr__(self) -> str:
        return f"TacticsPolicy(weights={self.weights}, e_ref_j={self.e_ref_j}, participant={self.participant.name})"
