"""A look-ahead safety filter: a step whose policy would fall within a few strides is replaced.

Before each step of a run, the filter copies the env's state (:meth:`SlipRunVectorEnv.get_state`)
and simulates the next ``strides`` strides with the policy in the loop: the step's action, then the
policy's own actions. Where that look-ahead falls (a termination other than the time limit), it
tries fallback first actions, each followed by the policy, in a fixed order: the 81 actions with
every entry in {-1, 0, +1}, smallest first (all zeros first: with ``action_increment`` that holds the
controls in effect; at the episode's first step it is the neutral strategy, weights 1 at E*). The
first fallback whose look-ahead does not fall replaces the policy's action for that step; if none,
the policy's action stands. Then the env's state is restored and the chosen action is run.

Every look-ahead stride is a simulated stride: :attr:`LookaheadFilter.strides_simulated` counts
them per row, so that the cost of a filtered run is its own strides plus these.

The filter needs a policy without recurrent state (the generalist, a trained SB3 model): the
look-ahead calls ``predict`` on observations of the copy, which would advance a recurrent state.

Measured on 200 held-out adult runners and 200 of the paper's population at init_noise 1, with
``strides=16`` (docs/TUNING.md, "The look-ahead safety filter"): the falls on the starts some
constant strategy runs went from 10 and 6 to 0 and 0, at about 2,300-2,400 simulated strides per
runner against about 140 without the filter.
"""

from __future__ import annotations

import functools
import itertools
from typing import Any

import numpy as np

from slip_env.checks import check_int
from slip_env.env.indices import I_STATUS, I_TERM, I_TRUNC

LOOKAHEAD_STRIDES = 16
"""Default look-ahead of ``python -m agents.tune`` (strides): with 8, none of the held-out adult and
paper runners fell from a start some constant strategy runs, but one real runner (Fukuchi et al.
2017, runner 8, grf COG) still fell; with 16 none of them did (docs/TUNING.md, "The look-ahead
safety filter")."""

MAX_LOOKAHEAD_STRIDES = 100
"""Largest look-ahead accepted (strides)."""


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
        bad = live[self._falls(venv, saved, actions, live)]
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
        venv.set_state(saved, "look-ahead")
        return actions


__all__ = ["LOOKAHEAD_STRIDES", "LookaheadFilter", "fallback_actions"]
