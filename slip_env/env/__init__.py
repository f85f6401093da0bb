"""The Gymnasium layer: ``SlipRun-v0`` and ``SlipRun-v1`` as single envs (:mod:`.sliprun`) and as
native vector envs (:mod:`.vector`), all over the compiled batch step of :mod:`.core`; the picture
(:mod:`.render`) and the registration (:mod:`.registration`). It knows the model and nothing of
any learner.

``slip_env.env:SlipRunEnv`` is v0's registered entry point (kept as it was).
"""

from .core import (INFO_KEYS, OBS_FIELDS, OBS_NAMES, OBS_NAMES_V1, EnvSettings, EnvSettingsV1, RewardSpec, RewardSpecV1,
                   RunnerBatch, RunnerConfig, action_space_for, observation_space)
from .sliprun import SlipRunEnv, SlipRunV1Env
from .vector import SlipRunV1VectorEnv, SlipRunVectorEnv

__all__ = ["SlipRunEnv", "SlipRunVectorEnv", "SlipRunV1Env", "SlipRunV1VectorEnv", "RewardSpec", "RewardSpecV1",
           "EnvSettings", "EnvSettingsV1", "RunnerConfig", "RunnerBatch", "INFO_KEYS", "OBS_FIELDS", "OBS_NAMES",
           "OBS_NAMES_V1", "action_space_for", "observation_space"]
