"""The PPO hyperparameter file, ``ppo.yml`` (RL Zoo's format), shipped with the package.

:data:`PPO_YAML` is its path inside the installed package. :mod:`agents.hyperparams.zoo` exposes it
to RL Zoo's own training script as a module, so that it is found without a path into a clone::

    python -m rl_zoo3.train --algo ppo --env SlipRun-v1 --gym-packages slip_env \\
        --conf-file agents.hyperparams.zoo --env-kwargs participant:"'P3'" --num-threads 1
"""

from pathlib import Path

PPO_YAML = Path(__file__).resolve().with_name("ppo.yml")
"""The hyperparameter file (RL Zoo format): one entry per env id."""
