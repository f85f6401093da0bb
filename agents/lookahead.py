"""Look-ahead filters for a policy's run: each step is checked, or chosen, by simulating ahead.

Two filters, both with the policy in the loop of their look-ahead (:data:`LOOKAHEAD_MODES`):

- :class:`LookaheadFilter`, ``safety``: before each step the filter copies the env's state
  (:meth:`SlipRunVectorEnv.get_state`) and simulates the next ``strides`` strides: the step's
  action, then the policy's own actions. Where that look-ahead falls (a termination other than the
  time limit), it tries fallback first actions, each followed by the policy, in a fixed order: the
  81 actions with every entry in {-1, 0, +1}, smallest first (all zeros first: with
  ``action_increment`` that holds the controls in effect; at the episode's first step it is the
  neutral strategy, weights 1 at E*). The first fallback whose look-ahead does not fall replaces
  the policy's action for that step; if none, the policy's action stands. Then the env's state is
  restored and the chosen action is run.
- :class:`RolloutFilter`, ``rollout`` (``python -m agents.tune``'s default): the policy's action and
  nudged ones are each looked ahead on a copy of the run's rows
  (:meth:`SlipRunVectorEnv.copy_rows`), and the step runs the one whose look-ahead stays nearest
  the target stride and cadence; the safety filter's fallbacks serve where every candidate falls.
  This is a rollout algorithm in the sense of Bertsekas (one step of policy improvement by
  simulation, with the policy as the base). With ``bases`` (the policy's distilled rounds,
  :func:`agents.distill.rollout_bases`), each base proposes its own action and nudges, looked ahead
  with that base in the loop: a rollout with several base policies.

Every look-ahead stride is a simulated stride: :attr:`LookaheadFilter.strides_simulated` counts
them per row, so that the cost of a filtered run is its own strides plus these.

The filters need a policy without recurrent state (the generalist, a trained SB3 model): the
look-ahead calls ``predict`` on observations of the copy, which would advance a recurrent state.

Measured on 200 held-out adult runners and 200 of the paper's population at init_noise 1, with
``strides=16`` (docs/TUNING.md, "The look-ahead"): with the safety filter the falls on the starts
some constant strategy runs went from 10 and 6 to 0 and 0, at about 2,300-2,400 simulated strides
per runner against about 140 without it; the rollout filter's figures are in that section.
"""

from __future__ import annotations

import functools
import itertools
from typing import Any

import numpy as np

from slip_env.checks import check_int
from slip_env.env.indices import I_CAD, I_STATUS, I_STRIDE, I_TERM, I_TRUNC
from slip_env.measure import CADENCE_TOL_HZ, STRIDE_TOL_M

LOOKAHEAD_STRIDES = 16
"""Default look-ahead of ``python -m agents.tune`` (strides): with 8, none of the held-out adult and
paper runners fell from a start some constant strategy runs, but one real runner (Fukuchi et al.
2017, runner 8, grf COG) still fell; with 16 none of them did (docs/TUNING.md, "The look-ahead",
"The safety filter"). The rollout filter keeps 16: 12 strides met as many held-out adult runners at
a longer median time to target, 24 let one fall (same section, "Settings tried")."""

MAX_LOOKAHEAD_STRIDES = 100
"""Largest look-ahead accepted (strides)."""

ROLLOUT_DELTAS = (0.25,)
"""Default nudges of :class:`RolloutFilter` (action units; with ``action_increment`` 0.1 a nudge
of 0.25 moves a weight by 0.025 more or less than the policy's step). Of 0.125, 0.25, 0.5, 0.75 and
0.25 with 1.0, measured on held-out adult runners, 0.25 met as many as any, at a median time to target
within 1 s of the fastest (docs/TUNING.md, "The look-ahead", "Settings tried")."""


@functools.lru_cache(maxsize=None)
def _fallbacks(act_dim: int) -> np.ndarray:
    grid = sorted(itertools.product((-1.0, 0.0, 1.0), repeat=act_dim), key=lambda g: (sum(x * x for x in g), g))
    out = np.array(grid, dtype=np.float32)
    out.setflags(write=False)
    return out


def fallback_actions(act_dim: int) -> np.ndarray:
    """The fallback first actions, in the order they are tried: every action with entries in
    {-1, 0, +1}, by squared size, then lexicographically (all zeros first); read-only."""
    return _fallbacks(act_dim)


class LookaheadFilter:
    """The filter of one run over a vector env's rows (see the module docstring).

    Args:
        model: the policy, SB3's ``predict`` signature, without recurrent state.
        strides: how many strides each look-ahead simulates (1..100).
        deterministic: passed to ``predict`` in the look-ahead.
    """

    def __init__(self, model: Any, strides: int = LOOKAHEAD_STRIDES, deterministic: bool = True):
        self.model = model
        self.strides = check_int("lookahead strides", strides, 1, MAX_LOOKAHEAD_STRIDES)
        self.deterministic = deterministic
        self.strides_simulated: np.ndarray | None = None
        """Per row, the strides the look-ahead simulated (None before the first step)."""
        self.replaced: np.ndarray | None = None
        """Per row, how many steps ran a fallback action instead of the policy's."""

    def _policy(self, obs: np.ndarray) -> np.ndarray:
        actions, state = self.model.predict(obs, deterministic=self.deterministic)
        if state is not None:
            raise ValueError("the look-ahead filter needs a policy without recurrent state")
        return np.asarray(actions)

    def _falls(self, venv: Any, saved: Any, first: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """Whether each of ``rows`` falls within :attr:`strides` strides from the saved state, with
        ``first`` as its next action and the policy after it (the state is left changed)."""
        venv.set_state(saved, "look-ahead")
        fell = np.zeros(len(rows), dtype=bool)
        ended = np.zeros(len(rows), dtype=bool)
        actions = first
        for h in range(self.strides):
            self.strides_simulated[rows[~ended]] += 1
            obs, info, _, _ = venv.step_arrays(actions)
            term, trunc = info[:, I_TERM] == 1.0, info[:, I_TRUNC] == 1.0
            fell |= term[rows] & ~ended & (info[rows, I_STATUS] != 0.0)
            ended |= term[rows] | trunc[rows]
            if ended.all() or h == self.strides - 1:
                break
            actions = self._policy(obs)
        return fell

    def __call__(self, venv: Any, obs: np.ndarray, actions: np.ndarray, done: np.ndarray) -> np.ndarray:
        """The actions to run this step: ``actions`` (the policy's for ``obs``), with a fallback
        where the policy's look-ahead falls; rows in ``done`` are left as they are."""
        n = len(done)
        if self.strides_simulated is None:
            self.strides_simulated = np.zeros(n, dtype=np.int64)
            self.replaced = np.zeros(n, dtype=np.int64)
        actions = np.array(actions)  # (a copy, in the policy's own dtype)
        live = np.flatnonzero(~done)
        saved = venv.get_state()
        actions = self._fallback(venv, saved, actions, live[self._falls(venv, saved, actions, live)])
        venv.set_state(saved, "look-ahead")
        return actions

    def _fallback(self, venv: Any, saved: Any, actions: np.ndarray, bad: np.ndarray) -> np.ndarray:
        """``actions`` with the first fallback whose look-ahead does not fall in each row of ``bad``
        (rows whose step would fall; the policy's action stands where every fallback falls)."""
        for alt in fallback_actions(actions.shape[1]):
            if len(bad) == 0:
                break
            trial = actions.copy()
            trial[bad] = alt
            fell = self._falls(venv, saved, trial, bad)
            good = bad[~fell]
            actions[good] = alt
            self.replaced[good] += 1
            bad = bad[fell]
        return actions


def rollout_candidates(actions: np.ndarray, deltas: tuple[float, ...]) -> np.ndarray:
    """The first actions a :class:`RolloutFilter` compares, (K, N, d): the policy's ``actions``
    (N, d) first, then for each step size in ``deltas`` and each entry i, the actions with entry i
    raised and then lowered by it, clipped to [-1, 1]; K = 1 + 2 d len(deltas)."""
    cands = [actions]
    for step in deltas:
        for i in range(actions.shape[1]):
            for sign in (1.0, -1.0):
                a = actions.copy()
                a[:, i] = np.clip(a[:, i] + sign * step, -1.0, 1.0)
                cands.append(a)
    return np.stack(cands)


def _stack(bases: tuple[Any, ...]) -> Any:
    """The bases as one :class:`agents.generalist.StackedPolicies` where they are exported
    generalists of one shape (their look-ahead actions in one pass), else None."""
    from .generalist import GeneralistPolicy, StackedPolicies

    if len(bases) < 2 or not all(type(b) is GeneralistPolicy for b in bases):
        return None
    try:
        return StackedPolicies(bases)
    except ValueError:
        return None


class RolloutFilter(LookaheadFilter):
    """Rollout improvement of the policy, with the safety filter behind it.

    Before each step, :func:`rollout_candidates` (the policy's action and 2 d len(``deltas``)
    nudged ones) are each simulated ``strides`` strides ahead, the policy in the loop after the
    first action, on a copy of the run (:meth:`SlipRunVectorEnv.copy_rows`). Each look-ahead costs
    the sum over its strides of ``|stride - stride*| / 2 mm + |cadence - cadence*| / 0.01 steps/s``
    (the accuracy target's tolerances, :mod:`slip_env.measure`), infinity if it falls. The step
    runs the cheapest candidate, the policy's own on a tie. Where every candidate falls, the
    safety filter's fallbacks are tried (:class:`LookaheadFilter`).

    The policy is the base of the rollout, so the chosen first action, followed by the policy,
    does at least as well over the look-ahead as the policy's own (the model is deterministic).

    With ``bases`` (more policies, e.g. :func:`agents.distill.rollout_bases`), each base b proposes
    its own action for the step, and its candidates are that action and its nudges, each looked
    ahead with b in the loop: a rollout with several base policies (Bertsekas, "Rollout,
    Policy Iteration, and Distributed Reinforcement Learning", 2020, section 2.4.1). The policy's
    own candidates come first, so ties go to them; the chosen first action does at least as well
    over the look-ahead as each base alone.

    Args:
        model, strides, deterministic: as :class:`LookaheadFilter`.
        deltas: the nudges' sizes, in action units (each in (0, 2]).
        bases: more base policies (SB3's ``predict``, without recurrent state); () for the policy alone.
        base_deltas: the nudges of the other bases' actions (None: ``deltas``; (): their own action
            alone, which met fewer held-out adult runners, docs/TUNING.md "Distilled bases").
    """

    def __init__(self, model: Any, strides: int = LOOKAHEAD_STRIDES, deterministic: bool = True,
                 deltas: tuple[float, ...] = ROLLOUT_DELTAS, bases: tuple[Any, ...] = (),
                 base_deltas: tuple[float, ...] | None = None):
        super().__init__(model, strides, deterministic)

        def nudges(x: Any, empty: bool) -> tuple[float, ...]:
            ok = isinstance(x, tuple) and (empty or x) and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and 0.0 < v <= 2.0 for v in x)
            if not ok:
                raise ValueError(f"rollout deltas must be {'zero' if empty else 'one'} or more numbers in (0, 2], "
                                 f"got {x!r}")
            return tuple(float(v) for v in x)

        self.deltas = nudges(tuple(deltas) if isinstance(deltas, list) else deltas, False)  # (a list as a tuple)
        self.bases = (model, *bases)
        """The base policies, the policy first."""
        self.base_deltas = self.deltas if base_deltas is None else nudges(base_deltas, True)
        """The nudges of the other bases' actions (() for their own action alone)."""
        self._base_of: np.ndarray | None = None
        self._stacked: Any = None
        self._copy: Any = None
        self._copy_rows: np.ndarray | None = None
        self._targets: tuple[np.ndarray, np.ndarray] | None = None

    @staticmethod
    def _stride_cost(info: np.ndarray, stride_m: np.ndarray, cadence_hz: np.ndarray) -> np.ndarray:
        """One look-ahead stride's cost per row: its stride and cadence errors in tolerances."""
        return (np.abs(info[:, I_STRIDE] - stride_m) / STRIDE_TOL_M
                + np.abs(info[:, I_CAD] - cadence_hz) / CADENCE_TOL_HZ)

    def _costs(self, venv: Any, cands: np.ndarray, live: np.ndarray) -> np.ndarray:
        """Each candidate's look-ahead cost for every row, (K, N) (infinity where it falls; 0 for
        rows not in ``live``)."""
        k, n, d = cands.shape
        copy = self._copy
        copy.load_rows(venv, self._copy_rows)
        stride_m, cadence_hz = self._targets
        live_mask = np.zeros(n, dtype=bool)
        live_mask[live] = True
        ended = ~np.tile(live_mask, k)
        fell = np.zeros(k * n, dtype=bool)
        cost = np.zeros(k * n)
        actions = cands.reshape(k * n, d)
        for h in range(self.strides):
            self.strides_simulated += (~ended).reshape(k, n).sum(axis=0)
            obs, info, _, _ = copy.step_arrays(actions)
            term, trunc = info[:, I_TERM] == 1.0, info[:, I_TRUNC] == 1.0
            fell |= term & ~ended & (info[:, I_STATUS] != 0.0)
            err = self._stride_cost(info, stride_m, cadence_hz)
            cost += np.where(ended | ~np.isfinite(err), 0.0, err)
            ended |= term | trunc
            if ended.all() or h == self.strides - 1:
                break
            actions = self._base_actions(obs)
        cost[fell] = np.inf
        return cost.reshape(k, n)

    def _base_actions(self, obs: np.ndarray) -> np.ndarray:
        """The look-ahead's next actions: each copy row's own base policy on its observation."""
        if len(self.bases) == 1:
            return self._policy(obs)
        if self._stacked is not None:
            return self._stacked.actions(obs)
        out: np.ndarray | None = None
        for b, base in enumerate(self.bases):
            rows = self._base_of == b
            acts, state = base.predict(obs[rows], deterministic=self.deterministic)
            if state is not None:
                raise ValueError("the look-ahead filter needs base policies without recurrent state")
            acts = np.asarray(acts)
            if out is None:
                out = np.empty((len(obs), acts.shape[1]), dtype=acts.dtype)
            out[rows] = acts
        return out

    def __call__(self, venv: Any, obs: np.ndarray, actions: np.ndarray, done: np.ndarray) -> np.ndarray:
        n = len(done)
        if self.strides_simulated is None:
            self.strides_simulated = np.zeros(n, dtype=np.int64)
            self.replaced = np.zeros(n, dtype=np.int64)
            d = np.asarray(actions).shape[1]
            per_base = [1 + 2 * d * len(self.deltas)] + [1 + 2 * d * len(self.base_deltas)] * (len(self.bases) - 1)
            cands_k = sum(per_base)
            self._copy_rows = np.tile(np.arange(n), cands_k)  # (copy row j is row j % n)
            self._copy = venv.copy_rows(self._copy_rows)
            self._base_of = np.repeat(np.arange(len(self.bases)), np.array(per_base) * n)
            self._stacked = _stack(self.bases) if len(set(per_base)) == 1 and self.deterministic else None
            configs = venv.configs
            self._targets = (np.tile([c.target_stride_m for c in configs], cands_k),
                             np.tile([c.target_cadence_hz for c in configs], cands_k))
        actions = np.array(actions)  # (a copy, in the policy's own dtype)
        live = np.flatnonzero(~done)
        cands = rollout_candidates(actions, self.deltas)
        if len(self.bases) > 1:
            own = [np.asarray(b.predict(obs, deterministic=self.deterministic)[0], dtype=actions.dtype)
                   for b in self.bases[1:]]
            cands = np.concatenate([cands, *(rollout_candidates(a, self.base_deltas) for a in own)])
        costs = self._costs(venv, cands, live)
        best = np.argmin(costs, axis=0)  # (the first of equal costs: the policy's on a tie)
        rows = live[best[live] != 0]
        actions[rows] = cands[best[rows], rows]
        self.replaced[rows] += 1
        falls = live[~np.isfinite(costs[:, live].min(axis=0))]  # every candidate falls
        if len(falls):
            saved = venv.get_state()
            actions = self._fallback(venv, saved, actions, falls)
            venv.set_state(saved, "look-ahead")
        return actions


LOOKAHEAD_MODES = ("rollout", "safety")
"""The look-ahead filters by name: :class:`RolloutFilter`, :class:`LookaheadFilter`."""


def make_filter(model: Any, mode: str, strides: int, bases: tuple[Any, ...] = ()) -> LookaheadFilter | None:
    """The look-ahead filter ``mode`` (:data:`LOOKAHEAD_MODES`) of ``strides`` strides on ``model``
    (the rollout with the more base policies ``bases``); None for 0 strides (no filter)."""
    if mode not in LOOKAHEAD_MODES:
        raise ValueError(f"look-ahead must be one of {', '.join(LOOKAHEAD_MODES)}; got {mode!r}")
    if strides == 0:
        return None
    if mode == "rollout":
        return RolloutFilter(model, strides, bases=tuple(bases))
    if bases:
        raise ValueError("more rollout bases need the rollout look-ahead")
    return LookaheadFilter(model, strides)


__all__ = ["LOOKAHEAD_MODES", "LOOKAHEAD_STRIDES", "MAX_LOOKAHEAD_STRIDES", "ROLLOUT_DELTAS", "LookaheadFilter",
           "RolloutFilter", "fallback_actions", "make_filter", "rollout_candidates"]
