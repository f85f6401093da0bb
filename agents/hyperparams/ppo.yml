# PPO hyperparameters of SlipRun, in RL Zoo's format: one entry per env id, the keys of
# Stable-Baselines3's PPO plus RL Zoo's n_envs, n_timesteps, policy, policy_kwargs (a dict(...)
# string), normalize and env_kwargs. Override any of them from the command line with
# `python train.py --hyperparams key:value ...`; a run copies the values it used into its
# config.json.
#
# train.py trains two PPO rows:
#   SlipRun-v1          the ppo_step row: decision="step", from scratch
#   SlipRun-v0-episode  the ppo_episode row: SlipRun-v0's decision="episode" as a one-step bandit
# Keys that are train.py's own, not RL Zoo's (agents/ppo/hyperparams.py documents them):
#   lr_power, lr_final_fraction  learning rate lr (1 - progress)^lr_power, floored at
#                                lr_final_fraction lr, progress in simulated steps of the phase
#   bandit_reward                "mean" or "log" (agents.ppo.bandit.EpisodeBandit)
# Why these values: docs/TUNING.md and agents/ppo/__init__.py. Write floats with a dot (1.0e-4):
# YAML 1.1 reads 1e-4 as text.

SlipRun-v1:
  # PPO from scratch on SlipRun-v1, decision="step" (train.py's ppo_step row, and
  # `python -m rl_zoo3.train --algo ppo --env SlipRun-v1 --gym-packages slip_env --conf-file
  # agents/hyperparams/ppo.yml`). Standard settings; what differs from SB3's defaults: a smaller
  # initial exploration noise (std exp(-1) = 0.37: the tactics integrate per-step noise), shorter
  # rollouts for more updates, a linearly decayed learning rate (millimetres need a quiet end).
  n_envs: 8
  n_timesteps: !!float 1e6
  policy: MlpPolicy
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  learning_rate: lin_3e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(log_std_init=-1.0, net_arch=[64, 64])"
  normalize: "{'norm_obs': True, 'norm_reward': False}"

SlipRun-v0-episode:
  # decision="episode" as a one-step bandit (EpisodeBandit): 8 envs x 8 pulls = 64 strategies
  # (~10,000 simulated steps) per update, 30 epochs over them in minibatches of 32; gamma = 0
  # (each pull is its own episode); lr 3e-3 decayed linearly to 0 over the budget; initial std
  # exp(-0.5) = 0.61 (the first batches span most of the action box); reward -log(penalty).
  n_envs: 8
  n_timesteps: !!float 5e5
  policy: MlpPolicy
  n_steps: 8
  batch_size: 32
  n_epochs: 30
  learning_rate: 3.0e-3
  gamma: 0.0
  gae_lambda: 1.0
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(log_std_init=-0.5, net_arch=[64, 64])"
  normalize: "{'norm_obs': False, 'norm_reward': True}"
  env_kwargs:
    decision: episode
    term_clip: 1000000.0
  lr_power: 1.0
  lr_final_fraction: 0.0
  bandit_reward: log

SlipRun-v1-population:
  # The generalist (python train.py --population; agents/generalist.py): PPO from scratch on
  # SlipRun-v1 with a new training runner of slip_env.population at every reset (one per sub-env)
  # and init_noise 1. SlipRun-v1's settings with more envs (16, for runner diversity in every
  # rollout) and a larger budget: one policy for every runner. The first action of an episode
  # sets the starting strategy; each later one is the step's change of the controls
  # (action_increment 0.1: weights by up to 0.1, E_ref by up to 4 J per step), an integrator in
  # the env, so that the policy only has to map errors to corrections. 0.1 was chosen among 0.025,
  # 0.05 and 0.1 on the validation score (docs/TUNING.md, "The generalist": with the absolute
  # action, 5 of 32 validation runners met the target at best in 772k steps).
  n_envs: 16
  n_timesteps: !!float 3e6
  policy: MlpPolicy
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  learning_rate: lin_3e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(log_std_init=-1.0, net_arch=[64, 64])"
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  env_kwargs:
    participant: population
    init_noise: 1.0
    action_increment: 0.1

SlipRun-v1-adult:
  # The generalist of the adult population (python train.py --population --population-name adult):
  # SlipRun-v1-population's settings, on adult runners over 2-5 m/s (slip_env.population,
  # population="adult"; docs/MODEL.md, "The adult population"), with the observation's entries
  # that carry a runner's scale in the runner's own units (normalize_obs), so that one policy
  # serves every speed and size.
  n_envs: 16
  n_timesteps: !!float 3e6
  policy: MlpPolicy
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  learning_rate: lin_3e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(log_std_init=-1.0, net_arch=[64, 64])"
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  env_kwargs:
    participant: population
    population: adult
    normalize_obs: true
    init_noise: 1.0
    action_increment: 0.1

SlipRun-v1-mixed:
  # One generalist for both populations (python train.py --population --population-name mixed):
  # SlipRun-v1-adult's settings, each new runner drawn from the adult bank or from the paper's
  # population with equal probability (slip_env.population.MIXED_ADULT_SHARE).
  n_envs: 16
  n_timesteps: !!float 3e6
  policy: MlpPolicy
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  learning_rate: lin_3e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(log_std_init=-1.0, net_arch=[64, 64])"
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  env_kwargs:
    participant: population
    population: mixed
    normalize_obs: true
    init_noise: 1.0
    action_increment: 0.1
