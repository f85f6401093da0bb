"""Fixtures shared by the test modules."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def repo() -> Path:
    """The repository's root (where ``train.py`` and ``agents/`` are)."""
    return REPO


@pytest.fixture(scope="session")
def table4_action() -> Callable[..., np.ndarray]:
    """``table4_action(p, energy_action=True)``: the env action (float64) that maps to participant
    p's Table 4 weights and E_ref, by the project's own map (:func:`slip_env.strategy.strategy_to_action`)."""
    from slip_env.strategy import strategy_to_action

    def action(p, energy_action: bool = True) -> np.ndarray:
        return strategy_to_action(p.table4_weights, p.table4_e_ref_j if energy_action else None, p.e_min_j)

    return action


@pytest.fixture(scope="session")
def trial_csv(tmp_path_factory) -> Callable[..., Path]:
    """``trial_csv(participant, **kw)``: a synthetic treadmill trial CSV
    (:func:`slip_env.identify.synthetic.write_synthetic_trial` with ``kw``), made once per session."""
    from slip_env.identify.synthetic import write_synthetic_trial

    made: dict[tuple, Path] = {}

    def make(participant: str, **kw) -> Path:
        key = (participant, tuple(sorted(kw.items())))
        if key not in made:
            path = tmp_path_factory.mktemp("trial") / f"{participant}.csv"
            write_synthetic_trial(participant, path, **kw)
            made[key] = path
        return made[key]

    return make
