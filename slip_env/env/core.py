"""What the single and the vector environment share, re-exported from the modules that hold it:

* :mod:`.schema`: the observation, info and per-runner layouts (their index constants are the
  generated :mod:`.indices`), the action and observation spaces, :func:`step_info`;
* :mod:`.settings`: the settings every version shares; :mod:`.v0`, :mod:`.v1`: each version's own
  (:class:`~slip_env.env.version.EnvVersion`: settings, reward, observation length, action rule),
  listed in :mod:`.versions`; :mod:`.runner`: :class:`RunnerConfig`, one runner's resolved settings;
* :mod:`.validation`: the checks of actions, seeds and reset options;
* :mod:`.step`: the compiled per-batch step (action map, observation, reward);
* :mod:`.batch`: :class:`RunnerBatch`, N runners' arrays advanced by one compiled call per step.

:class:`~slip_env.env.sliprun.SlipRunEnv` is a batch of one and
:class:`~slip_env.env.vector.SlipRunVectorEnv` a batch of N, so both give bit-identical results by
construction. Nothing here knows about a learning algorithm.
"""

from __future__ import annotations

from .schema import (DECISIONS, OBS_SPEC, OBS_SPEC_V1, OBS_SPEC_P, OBS, OBS_FIELDS, OBS_NAMES, OBS_NAMES_V1,
                     OBS_NAMES_P, OBS_LOW64, OBS_HIGH64, OBS_LOW, OBS_HIGH, ENERGY_OBS_SCALE_J, STRIDE_OBS_COARSE_M,
                     INFO, INFO_KEYS_P, INFO_KEYS, CFG, indices_source, NCTL, POPULATION, action_dim_for,
                     action_space_for, step_info)
from .settings import RewardTerms, EnvSettings
from .v0 import RewardSpec
from .v1 import RewardSpecV1, E_REF_HALF_SPAN_J, CONTROL_FILTER, EnvSettingsV1
from .versions import VERSIONS, SETTINGS, env_kwargs, ENV_KWARGS, settings_from_kwargs, obs_dim_for, observation_space
from .runner import RunnerConfig
from .validation import (check_init_noise, check_render_mode, check_actions, SEED_RULE, check_seed, check_row_seeds,
                         check_reset_options)
from .batch import (RowUpdate, initial_apex, RunnerBatch)

__all__ = ["DECISIONS", "OBS_SPEC", "OBS_SPEC_V1", "OBS_SPEC_P", "OBS", "OBS_FIELDS", "OBS_NAMES", "OBS_NAMES_V1",
           "OBS_NAMES_P", "OBS_LOW64", "OBS_HIGH64", "OBS_LOW", "OBS_HIGH", "ENERGY_OBS_SCALE_J",
           "STRIDE_OBS_COARSE_M", "INFO", "INFO_KEYS_P", "INFO_KEYS", "CFG", "indices_source", "NCTL", "VERSIONS",
           "POPULATION", "action_dim_for", "obs_dim_for", "action_space_for", "observation_space", "step_info",
           "RewardTerms", "RewardSpec", "EnvSettings", "RewardSpecV1", "E_REF_HALF_SPAN_J", "CONTROL_FILTER",
           "EnvSettingsV1", "SETTINGS", "env_kwargs", "ENV_KWARGS", "settings_from_kwargs", "RunnerConfig",
           "check_init_noise", "check_render_mode", "check_actions", "SEED_RULE", "check_seed", "check_row_seeds",
           "check_reset_options", "RowUpdate", "initial_apex", "RunnerBatch"]
