"""Registers ``SlipRun-v0`` and ``SlipRun-v1`` with Gymnasium (called when :mod:`slip_env` is imported).

Gymnasium 1.x has no plugin entry points, so registration happens on import; the id with a
module prefix, ``gymnasium.make("slip_env:SlipRun-v0")``, imports :mod:`slip_env` first and so
works without a prior import, also in fresh worker processes (SubprocVecEnv, Ray).
"""

from __future__ import annotations

import gymnasium

from .v0 import V0
from .v1 import V1
from .versions import VERSIONS

ENV_ID = V0.env_id
ENV_ID_V1 = V1.env_id

ENTRY_POINTS = {v.env_id: v.entry_points for v in VERSIONS.values()}
"""Each id's (entry point, vector entry point) (:data:`slip_env.env.versions.VERSIONS`); v0's are
kept as they were first registered."""


def step_bound(duration_s: float) -> int:
    """The most env steps a run of ``duration_s`` can take: the kernel's
    :func:`~slip_env.model.kernel.max_run_steps` and the step that ends the run as ``step_limit``."""
    from ..model.kernel import max_run_steps

    return int(max_run_steps(float(duration_s))) + 1


MAX_EPISODE_STEPS = 43_217
"""The spec's ``max_episode_steps``: :func:`step_bound` of the longest run the envs allow
(``duration_s`` = 3600 s; 12 steps/s at most, 16 steps of allowance and the ending step; tests
check it). Episodes end by simulated time (``duration_s``) first, so Gymnasium's time limit bounds
them without ever cutting one short (a 60 s run takes about 165 steps and at most 737)."""


def register_envs() -> None:
    """Register ``SlipRun-v0`` and ``SlipRun-v1`` (single env and ``vector_entry_point``); safe to
    call repeatedly: an id that is already registered is left alone (no "Overriding environment"
    warning)."""
    for env_id, (entry, vector_entry) in ENTRY_POINTS.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id, entry_point=entry, vector_entry_point=vector_entry, nondeterministic=False,
            max_episode_steps=MAX_EPISODE_STEPS,  # (episodes end by simulated time; this bounds their steps)
        )
