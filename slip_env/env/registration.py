"""Registers ``SlipRun-v0`` with Gymnasium (called when :mod:`slip_env` is imported).

Gymnasium 1.x has no plugin entry points, so registration happens on import; the id with a
module prefix, ``gymnasium.make("slip_env:SlipRun-v0")``, imports :mod:`slip_env` first and so
works without a prior import, also in fresh worker processes (SubprocVecEnv, Ray).
"""

from __future__ import annotations

import gymnasium

ENV_ID = "SlipRun-v0"


def register_envs() -> None:
    """Register ``SlipRun-v0`` (single env and ``vector_entry_point``); safe to call repeatedly:
    an id that is already registered is left alone (no "Overriding environment" warning)."""
    if ENV_ID in gymnasium.registry:
        return
    gymnasium.register(
        id=ENV_ID,
        entry_point="slip_env.env:SlipRunEnv",
        vector_entry_point="slip_env.vector_env:SlipRunVectorEnv",
        nondeterministic=False,
        # no max_episode_steps: episodes are truncated by simulated time (duration_s), not steps
    )
