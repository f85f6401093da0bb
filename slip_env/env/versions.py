"""The env versions (:data:`VERSIONS`), and what the envs ask of a version by its number: its
keyword arguments, its settings and reward from an env's keyword arguments, its observation's
length and space. A new version is a module like :mod:`.v1` and one entry here."""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np
from gymnasium import spaces

from .schema import OBS_HIGH64, OBS_LOW64
from .settings import EnvSettings
from .v0 import V0
from .v1 import V1
from .version import EnvVersion

VERSIONS: dict[int, EnvVersion] = {v.number: v for v in (V0, V1)}
"""The env versions by number (``SlipRun-v0``, ``SlipRun-v1``)."""

SETTINGS = {n: (v.settings, v.reward) for n, v in VERSIONS.items()}
"""Per version: its settings and reward dataclasses (their fields are its keyword arguments)."""


def env_version(version: int = 0) -> EnvVersion:
    """The :class:`EnvVersion` numbered ``version`` (ValueError naming the known ones)."""
    try:
        return VERSIONS[version]
    except (KeyError, TypeError):
        raise ValueError(f"version must be one of {', '.join(map(str, VERSIONS))}, got {version!r}") from None


def env_kwargs(version: int = 0) -> tuple[str, ...]:
    """The keyword arguments of a version's envs (besides participant, init_noise, render_mode)."""
    return env_version(version).kwargs()


ENV_KWARGS = env_kwargs(0)
"""Keyword arguments shared by the single and the vector env of SlipRun-v0 (besides participant,
init_noise and render_mode): the fields of :class:`EnvSettings` and :class:`RewardSpec`."""


def settings_from_kwargs(kwargs: Mapping[str, Any], version: int = 0) -> tuple[EnvSettings, Any]:
    """Split an env's keyword arguments into its settings and reward dataclasses (:data:`SETTINGS`);
    an unknown name is a ValueError listing the allowed ones. Reward values are validated here."""
    return env_version(version).split_kwargs(kwargs)


def obs_dim_for(version: int = 0, amplitude: bool = False) -> int:
    """Entries of an observation: ``NO`` (v0), ``NO_V1`` (v1), ``NO_P`` (v1 with the amplitude's
    entries)."""
    return env_version(version).obs_dim(amplitude)


def observation_space(version: int = 0, amplitude: bool = False) -> spaces.Box:
    """``Box(OBS_LOW, OBS_HIGH, (14,), float32)`` (v0), or v1's 19 entries (:data:`OBS_SPEC_V1`),
    22 with the fourth tactic or the amplitude reward (:data:`OBS_SPEC_P`)."""
    n = obs_dim_for(version, amplitude)
    return spaces.Box(OBS_LOW64[:n].astype(np.float32), OBS_HIGH64[:n].astype(np.float32), dtype=np.float32)
