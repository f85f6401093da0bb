"""``--conf-file agents.hyperparams.zoo`` for RL Zoo (``rl_zoo3.train``): RL Zoo imports a module
given by its dotted name and reads its ``hyperparams`` dict, here :data:`agents.hyperparams.PPO_YAML`
as read by YAML."""

import yaml

from . import PPO_YAML

hyperparams = yaml.safe_load(PPO_YAML.read_text(encoding="utf-8"))
"""env id -> RL Zoo hyperparameter entry (the contents of ``ppo.yml``)."""
