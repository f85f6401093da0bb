"""Checkpoint helpers around the envs' public state (``get_state()``/``set_state(state, source)``
of :class:`slip_env.env.SlipRunEnv` and :class:`slip_env.env.SlipRunVectorEnv`, whose format is
:mod:`slip_env.env.state`'s): the learner's own generators and arrays go in the same
``(meta, arrays)`` form, their names prefixed by what they belong to."""

from __future__ import annotations

from typing import Mapping

import numpy as np

from slip_env.env.state import BIT_GENERATORS, State, check_arrays, generator_from_state, generator_state


def prefixed(prefix: str, arrays: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``arrays`` with every name prefixed (``"env.0." + name``)."""
    return {prefix + k: v for k, v in arrays.items()}


def unprefixed(prefix: str, arrays: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The arrays whose name starts with ``prefix``, without it."""
    return {k[len(prefix):]: v for k, v in arrays.items() if k.startswith(prefix)}


__all__ = ["BIT_GENERATORS", "State", "check_arrays", "generator_from_state", "generator_state", "prefixed",
           "unprefixed"]
