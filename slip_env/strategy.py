"""A strategy and its action: the map between an action in [-1, 1]^4 and the motion-tactics
controls (w_k, w_theta, w_f, E_ref), defined once for the environment, the tuners and the
baseline policy; and the physical estimate of the E_ref a runner needs (:func:`feasible_energy_j`).

::

    w_j   = 1 + a_j                              j = k, theta, f;   [-1, 1] -> [0, 2]
    E_ref = e_low + e_span (1 + a_3) / 2         [-1, 1] -> [e_low, e_low + e_span] J

SlipRun-v0 (and the grid and CMA-ES) use ``e_low = E_min`` (the participant's Table 3 value) and
``e_span = 300 J``: the paper's sweep of E_ref from E_min to E_min + 300 J (section 3.2.3); [0, 2]
is the paper's weight range (section 3.2.3). SlipRun-v1 centres the range on
:func:`feasible_energy_j` (``e_low = E* - h``, ``e_span = 2 h``), so that the neutral action
already runs near the target. Finite entries outside [-1, 1] are clipped. Without
an energy component (``energy_action=False``) E_ref is a fixed value.

:func:`controls_from_action` is compiled (numba) so that the environment's compiled step calls
it; :func:`actions_to_strategies` applies the same function to a batch from Python.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from numba import njit

from .model.participants import G_MPS2, Participant
from .model.tactics import MAX_TACTICS

@dataclass(frozen=True)
class Strategy:
    """A constant strategy: one weight per tactic (in ``ModelOptions.weight_labels``' order) and
    the reference energy E_ref (J). What a tuner finds and :func:`slip_env.simulate.simulate` runs
    (``simulate(p, strategy)``); ``.strategy`` of a run, a grid's best match and a CMA-ES result."""

    weights: tuple[float, ...]
    e_ref_j: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "weights", tuple(float(w) for w in self.weights))
        object.__setattr__(self, "e_ref_j", float(self.e_ref_j))

    def as_dict(self, labels: Sequence[str]) -> dict[str, float]:
        """``{label: weight, ..., "e_ref_j": E_ref}`` with the run's weight labels."""
        if len(labels) != len(self.weights):
            raise ValueError(f"{len(self.weights)} weights but {len(labels)} labels ({', '.join(labels)})")
        return {**dict(zip(labels, self.weights)), "e_ref_j": self.e_ref_j}


E_REF_SPAN_J = 300.0
"""E_ref range covered by the action above its low end: the paper sweeps E_ref from E_min to
E_min + 300 J in 1 J steps (section 3.2.3)."""


@njit(cache=True)
def clip_action(a):
    """An action entry clipped into [-1, 1] (finite entries outside are clipped)."""
    return min(max(a, -1.0), 1.0)


@njit(cache=True)
def weight_from_action(a):
    """The weight an action entry maps to: ``w = 1 + a``, a clipped ([-1, 1] -> [0, 2])."""
    return 1.0 + clip_action(a)


@njit(cache=True)
def action_from_weight(w):
    """The inverse of :func:`weight_from_action`: ``a = w - 1``."""
    return w - 1.0


@njit(cache=True)
def energy_from_action(a, e_low_j, e_span_j):
    """The E_ref (J) an action entry maps to: ``e_low + e_span (1 + a) / 2``, a clipped."""
    return e_low_j + 0.5 * e_span_j * weight_from_action(a)


@njit(cache=True)
def action_from_energy(e_ref_j, e_low_j, e_span_j):
    """The inverse of :func:`energy_from_action`: ``a = (E_ref - e_low) / (e_span / 2) - 1``."""
    return (e_ref_j - e_low_j) / (0.5 * e_span_j) - 1.0


@njit(cache=True)
def controls_from_action(act, e_low_j, e_span_j, e_ref_fixed_j, energy_action, ctl):
    """Map one action (float64, >= 3 entries; >= 4 with ``energy_action``) to
    ``ctl = (w_k, w_theta, w_f, E_ref)`` (module docstring); each entry is clipped to [-1, 1]."""
    for j in range(3):
        ctl[j] = weight_from_action(act[j])
    if energy_action:
        ctl[3] = energy_from_action(act[3], e_low_j, e_span_j)
    else:
        ctl[3] = e_ref_fixed_j


@njit(cache=True)
def _controls_batch(acts, e_low_j, e_span_j, out):
    """:func:`controls_from_action` of each row of ``acts`` (N, 4 or 5) into ``out`` (N, 4 or 5):
    a fifth entry is the fourth tactic's weight (:func:`weight_from_action`)."""
    for i in range(acts.shape[0]):
        controls_from_action(acts[i], e_low_j, e_span_j, 0.0, True, out[i])
        for j in range(4, acts.shape[1]):
            out[i, j] = weight_from_action(acts[i, j])


def actions_to_strategies(actions: Any, e_low_j: float, e_span_j: float = E_REF_SPAN_J,
                          n_weights: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Actions (N, 4) -> (weights (N, 3) in [0, 2], E_ref (N,) in J), by :func:`controls_from_action`.

    With ``n_weights`` > 3 (the fourth tactic on, or further tactics: ``options.n_tactics``) the
    actions are (N, n_weights + 1): (w_k, w_theta, w_f, E_ref, w_p, ...), the further tactics'
    weights appended last (w = 1 + a, clipped like the others), so that the first four entries
    mean what they always meant."""
    if not isinstance(n_weights, int) or not 3 <= n_weights <= MAX_TACTICS:
        raise ValueError(f"n_weights must be an integer in [3, {MAX_TACTICS}], got {n_weights!r}")
    z = np.ascontiguousarray(actions, dtype=np.float64).reshape(-1, n_weights + 1)
    out = np.empty((z.shape[0], n_weights + 1))
    _controls_batch(z, float(e_low_j), float(e_span_j), out)
    weights = np.column_stack([out[:, :3], out[:, 4:]]) if n_weights > 3 else out[:, :3].copy()
    return weights, out[:, 3].copy()


def strategy_to_action(weights: Sequence[float], e_ref_j: float | None, e_low_j: float,
                       e_span_j: float = E_REF_SPAN_J) -> np.ndarray:
    """The action (float64) that maps to ``weights`` and ``e_ref_j``: (w - 1, (E_ref - e_low) /
    (e_span / 2) - 1); 3 entries when ``e_ref_j`` is None (no energy component). Exact for weights
    in [0.5, 2]; within a rounding error elsewhere."""
    a = [action_from_weight(float(w)) for w in weights]
    if len(a) != 3:
        raise ValueError(f"weights must have 3 entries (w_k, w_theta, w_f), got {len(a)}")
    if e_ref_j is not None:
        a.append(action_from_energy(float(e_ref_j), float(e_low_j), float(e_span_j)))
    return np.array(a, dtype=np.float64)


def steady_theta_rad(p: Participant, w_theta: float = 1.0) -> float:
    """The steady landing angle with constant weights: Eq. 6 telescopes to theta0 + w_theta
    K_theta_base (v_ref - vx0) once the speed tactic holds v_ref (docs/MODEL.md, "Point 3"; the
    defaults ``theta_sign="reversed"`` and ``ev_init="initial"``)."""
    return p.theta0_rad + w_theta * p.k_theta_base * (p.v_ref_mps - p.vx0_mps)


def feasible_energy_j(p: Participant, stride_m: float, w_theta: float = 1.0) -> float:
    """E*: the flight energy at which the runner runs with stride ``stride_m`` at v_ref, from the
    model's geometry alone (nothing fitted to P1-P4).

    In steady state the energy tactic holds E = E_ref (Eq. 7 integrates E_ref - E), and a step
    lasts stride / v_ref (speed = stride x cadence). The stance covers about the leg's sweep,
    2 L0 sin(theta) at about v_ref, with theta the steady landing angle (:func:`steady_theta_rad`);
    the rest of the step is flight, symmetric about the apex, t_f = stride / v_ref - 2 L0
    sin(theta) / v_ref. The apex is then g t_f^2 / 8 above the touchdown height L0 cos(theta),
    and E* = m v_ref^2 / 2 + m g (L0 cos(theta) + g t_f^2 / 8): E_min of section 3.2.3 at the
    steady angle plus the flight's height. For P1-P4 at their Table 5 strides E* is 929.6,
    919.3, 802.4 and 708.5 J: 4.4, 4.5, 3.3 and 3.0 J below the E_ref that meets their targets
    with weights 1 (933.9, 923.8, 805.7, 711.4 J), where they run 31, 28, 23 and 20 mm short
    (docs/MODEL.md, "SlipRun-v1's energy estimate").
    """
    theta = steady_theta_rad(p, w_theta)
    v = p.v_ref_mps
    t_flight = max(stride_m / v - 2.0 * p.l0_m * math.sin(theta) / v, 0.0)
    return 0.5 * p.mass_kg * v**2 + p.mass_kg * G_MPS2 * (p.l0_m * math.cos(theta) + G_MPS2 * t_flight**2 / 8.0)


__all__ = ["Strategy", "E_REF_SPAN_J", "clip_action", "weight_from_action", "action_from_weight", "energy_from_action",
           "action_from_energy", "controls_from_action", "actions_to_strategies", "strategy_to_action", "steady_theta_rad",
           "feasible_energy_j"]
