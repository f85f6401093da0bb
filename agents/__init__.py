"""Policies, tuners and their evaluation for SlipRun, built on :mod:`slip_env`'s public API.

Light on import: the names below load their module (and Stable-Baselines3 / torch where they
need it) on first use.

* ``TacticsPolicy`` (:mod:`agents.baseline`): the paper's tactics with fixed weights as a policy.
* ``evaluate_policy``, ``Evaluation`` (:mod:`agents.evaluate`): one evaluation for every policy.
* ``SlipRunSB3VecEnv`` (:mod:`agents.vec_env`): Stable-Baselines3 VecEnv over the batched env.

The tuners: :mod:`agents.grid` (the paper's grid search), :mod:`agents.base_gains`,
:mod:`agents.cmaes`, :mod:`agents.ppo`; :mod:`agents.compare` (the comparison) and
:mod:`agents.train` (``python train.py``).
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "TacticsPolicy": "agents.baseline",
    "evaluate_policy": "agents.evaluate",
    "Evaluation": "agents.evaluate",
    "SlipRunSB3VecEnv": "agents.vec_env",
}

__all__ = list(_LAZY)


def __getattr__(name: str) -> Any:
    if name == "__version__":  # (the package's one version: slip_env's)
        from slip_env import __version__

        return __version__
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'agents' has no attribute {name!r}")
