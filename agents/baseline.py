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

    env_id = "SlipRun-v0"
    """The env it acts on (its action is a strategy; :func:`agents.evaluate.evaluate_policy` reads this)."""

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


class IntegralTuner:
    """The online integral tuner: weights held at ``weights``, E_ref corrected once per step from
    the last step's stride, ``E_ref <- E_ref - gain_j_per_m (stride - target stride)``.

    A closed-loop baseline for the tuners (the ``online`` row of train.py's comparison): one run of
    the env tunes the runner, so its cost is the steps it ran (about 160 in a 60 s run). A longer
    stride than the target means too much energy (the tactics' push-off tracks E_ref), so E_ref
    goes down by ``gain_j_per_m`` joules per metre of stride error.

    Args:
        participant: the runner (name, TOML path or Participant); its E_min and target stride.
        gain_j_per_m: g (J/m), > 0. Default 10: chosen on P1-P4 (docs/TUNING.md, "The online
            tuner": g = 5 was slower to settle, g = 20 overshot and fell on perturbed runners).
        start_offset_j: E_ref of the first step = E_min + this (J), in [0, 300]. Default 75.
        weights: the held tactic weights (each in [0, 2]); default 1, the base gains.
        target_stride_m: the stride to reach (m); default the runner's Table 5 mean.

    Works on SlipRun-v0 with ``decision="step"`` (the action is (weights, E_ref) with E_ref's range
    starting at E_min; :func:`slip_env.strategy.strategy_to_action`). E_ref stays inside that
    range, [E_min, E_min + 300 J] (the action box). ``predict`` follows SB3's signature with the
    per-row E_ref as the recurrent ``state``, reset where ``episode_start`` is true, so that
    :func:`agents.evaluate.evaluate_policy` runs it on any number of rows.
    """

    env_id = "SlipRun-v0"
    """The env it acts on (:func:`agents.evaluate.evaluate_policy` reads this)."""

    def __init__(self, participant: str | Participant = "P1", gain_j_per_m: float = 10.0,
                 start_offset_j: float = 75.0, weights: Any = (1.0, 1.0, 1.0),
                 target_stride_m: float | None = None):
        from slip_env.env.core import OBS

        p = get_participant(participant)
        self.participant = p
        self.gain_j_per_m = check_range("gain_j_per_m", gain_j_per_m, 0.0, 1e4, lo_inc=False)
        self.start_offset_j = check_range("start_offset_j", start_offset_j, 0.0, E_REF_SPAN_J)
        self.weights = check_weights(weights)
        t = p.targets().stride_m if target_stride_m is None else target_stride_m
        self.target_stride_m = check_range("target_stride_m", t, 0.0, 5.0, lo_inc=False)
        self._stride_index = OBS.index("stride_m")

    def start_e_ref_j(self) -> float:
        """E_ref of the first step (J)."""
        return self.participant.e_min_j + self.start_offset_j

    def update(self, e_ref_j: np.ndarray, stride_m: np.ndarray) -> np.ndarray:
        """One correction: the new E_ref (J) of each row, from its E_ref and last stride (m; 0 = no
        stride yet: no change), kept in [E_min, E_min + 300 J]."""
        e_min = self.participant.e_min_j
        new = e_ref_j - self.gain_j_per_m * (stride_m - self.target_stride_m)
        return np.where(stride_m > 0.0, np.clip(new, e_min, e_min + E_REF_SPAN_J), e_ref_j)

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """SB3-style: observations (obs_dim,) or (n, obs_dim) -> (actions, E_ref per row)."""
        obs = np.asarray(observation, dtype=np.float64)
        single = obs.ndim == 1
        obs = obs.reshape(1, -1) if single else obs
        n = obs.shape[0]
        start = np.full(n, self.start_e_ref_j())
        if state is None:
            e = start
        else:
            e = np.asarray(state, dtype=np.float64).reshape(n)
            if episode_start is not None:
                e = np.where(np.asarray(episode_start, dtype=bool).reshape(n), start, e)
            e = self.update(e, obs[:, self._stride_index])
        actions = np.stack([strategy_to_action(self.weights, float(x), self.participant.e_min_j) for x in e])
        return (actions[0], e) if single else (actions, e)

    def __repr__(self) -> str:
        return (f"IntegralTuner(participant={self.participant.name}, gain_j_per_m={self.gain_j_per_m:g}, "
                f"start_offset_j={self.start_offset_j:g}, weights={self.weights})")
