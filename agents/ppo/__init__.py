"""PPO (Stable-Baselines3) on SlipRun-v0: hyperparameters, environments, training and evaluation.

Used by ``train.py`` (the script users run) and ``benchmarks/bench_tuners.py``. One purpose per
module: :mod:`.hyperparams` (``agents/hyperparams/ppo.yml`` in RL Zoo's format, the one place for
PPO's settings, and its ``key:value`` overrides), :mod:`.bandit` (``decision="episode"`` as the
contextual bandit it is; the steady-window reward), :mod:`.monitor` (budget in simulated steps,
learning-rate decay, evaluation curve, checkpoints, progress bar) and :mod:`.learn` (the envs, the
model, one resumable phase, and :func:`train_ppo`: the two phases train.py runs).

What it takes to reach millimetre accuracy:

* **SlipRun-v1** (``ppo_step``): PPO with standard settings learns it from scratch; the env is
  built for it (rewards in (0, 1], no fall penalty, the energy action centred on a physical
  estimate, controls that follow the action with a lag; docs/TUNING.md, "SlipRun-v1"). Its
  hyperparameters differ from SB3's defaults only where the measurements asked for it: a smaller
  initial exploration noise, shorter rollouts, a linearly decayed learning rate.
* **decision="episode" is a contextual bandit** (``ppo_episode``, on SlipRun-v0): the first action
  is the whole strategy and every later step only reports its consequences.
  :class:`EpisodeBandit` makes that decision one SB3 step, rewarded with ``-log`` of the env's mean
  per-step penalty over the steady window, with ``term_clip = 1e6`` so that the penalty keeps
  its slope across the action box; the learning rate decays linearly to 0 in simulated steps
  (Adam moves the parameters by ~lr per step whatever the gradient, so a constant rate leaves the
  held strategy drifting by joules of E_ref).
* Observations are normalised with ``VecNormalize`` (running mean/variance, saved next to the
  model as ``vecnormalize.pkl`` and, without pickle, ``vecnormalize.npz``) where the
  hyperparameters say so.

:mod:`.checkpoint`: a phase checkpoints at the first rollout boundary after each evaluation and a
resumed phase gives exactly what the uninterrupted one gives; a resume reads no pickle (SB3's
``model.zip`` and ``vecnormalize.pkl`` are written for users, not read back).
"""

from .bandit import EpisodeBandit
from .hyperparams import HYPERPARAMS, PHASE_ENVS, YAML_PATH, apply_overrides, load_hyperparams, parse_overrides
from .checkpoint import load_vecnormalize
from .learn import (NormalizedPolicy, Phase, PhaseResult, check_resume, env_kwargs_for, evaluate_phase, load_policy,
                    make_train_env, new_model, ppo_phases, run_phase, train_ppo)
from .monitor import LRSchedule, TrainingMonitor

__all__ = ["EpisodeBandit", "HYPERPARAMS", "PHASE_ENVS", "YAML_PATH", "apply_overrides", "load_hyperparams",
           "parse_overrides", "load_vecnormalize", "NormalizedPolicy", "Phase", "PhaseResult", "check_resume",
           "env_kwargs_for", "evaluate_phase", "load_policy", "make_train_env", "new_model", "ppo_phases", "run_phase",
           "train_ppo", "LRSchedule", "TrainingMonitor"]
