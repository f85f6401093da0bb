"""The Gymnasium layer: ``SlipRun-v0`` as a single env (:mod:`.sliprun`) and as a native vector env
(:mod:`.vector`), both over the compiled batch step of :mod:`.core`; the picture (:mod:`.render`)
and the registration (:mod:`.registration`). It knows the model and nothing of any learner.

``slip_env.env:SlipRunEnv`` is the id's registered entry point (kept as it was for v0).
"""

from .core import (INFO_KEYS, OBS_FIELDS, OBS_NAMES, EnvSettings, RewardSpec, RunnerBatch, RunnerConfig,
                   action_space_for, observation_space)
from .sliprun import SlipRunEnv
from .vector import SlipRunVectorEnv

__all__ = ["SlipRunEnv", "SlipRunVectorEnv", "RewardSpec", "EnvSettings", "RunnerConfig", "RunnerBatch", "INFO_KEYS",
           "OBS_FIELDS", "OBS_NAMES", "action_space_for", "observation_space"]
