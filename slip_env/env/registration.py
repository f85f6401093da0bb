"""Registers ``SlipRun-v0`` and ``SlipRun-v1`` with Gymnasium (called when :mod:`slip_env` is imported).

Gymnasium 1.x has no plugin entry points, so registration happens on import; the id with a
module prefix, ``gymnasium.make("slip_env:SlipRun-v0")``, imports :mod:`slip_env` first and so
works without a prior import, also in fresh worker processes (SubprocVecEnv, Ray).
"""

from __future__ import annotations

import gymnasium

ENV_ID = "SlipRun-v0"
ENV_ID_V1 = "SlipRun-v1"

ENTRY_POINTS = {
    ENV_ID: ("slip_env.env:SlipRunEnv", "slip_env.vector_env:SlipRunVectorEnv"),
    ENV_ID_V1: ("slip_env.env:SlipRunV1Env", "slip_env.env:SlipRunV1VectorEnv"),
}
"""Each id's (entry point, vector entry point); v0's are kept as they were first registered."""


def register_envs() -> None:
    """Register ``SlipRun-v0`` and ``SlipRun-v1`` (single env and ``vector_entry_point``); safe to
    call repeatedly: an id that is already registered is left alone (no "Overriding environment"
    warning)."""
    for env_id, (entry, vector_entry) in ENTRY_POINTS.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id, entry_point=entry, vector_entry_point=vector_entry, nondeterministic=False,
            # no max_episode_steps: episodes are truncated by simulated time (duration_s), not steps
        )
