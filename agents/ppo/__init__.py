"""PPO (Stable-Baselines3) on SlipRun-v0: hyperparameters, environments, training and evaluation.

Used by ``train.py`` (the script users run) and ``benchmarks/bench_tuners.py``. One purpose per
module: :mod:`.hyperparams` (``agents/hyperparams/ppo.yml`` in RL Zoo's format, the one place for
PPO's settings, and its ``key:value`` overrides), :mod:`.bandit` (``decision="episode"`` as the
contextual bandit it is; the steady-window reward), :mod:`.monitor` (budget in simulated steps,
learning-rate decay, evaluation curve, checkpoints, progress bar) and :mod:`.learn` (the envs, the
model, one resumable phase, and :func:`train_ppo`: the two phases train.py runs).

What it takes to reach millimetre accuracy (measured while building this; docs/TUNING.md has
the numbers):

* **The reward must keep its slope far from the target.** The env's default soft clip
  (``term_clip = 100``) flattens every stride error above ~10 cm, and the neutral first action
  (weights 1, E_ref = E_min + 150 J) runs ~0.5 m too long: PPO then sees almost no slope and
  does not move. ``term_clip = 1e6`` (the entries' ``env_kwargs``) keeps each term quadratic over the
  whole action box; the scales stay the env's (5 mm, 0.02 steps/s, 0.02 m/s).
* **decision="episode" is a contextual bandit**: the first action is the whole strategy and
  every later step only reports its consequences. :class:`EpisodeBandit` makes that decision one
  SB3 step, rewarded with the env's mean reward over the steady window (the last ``window_s`` =
  20 s, what the comparison measures): no discounting, no credit assignment over 160 ignored
  actions. The reward is then ``-log`` of the mean per-step penalty, which keeps the resolution
  near the optimum (millimetres) as large as far from it (a rank-like shaping, as CMA-ES uses).
* **Decay the learning rate linearly to 0** (in simulated steps). Adam moves the parameters by
  ~lr per gradient step whatever the gradient's size, so a constant or slowly decayed rate
  leaves the policy mean drifting by joules of E_ref (millimetres of stride) with the sampling
  noise of the last batches; a fast (power 3) decay freezes it before it has arrived.
* **decision="step" from scratch is slow**: an action held for one step has a transient effect
  only (the energy tactic integrates E_ref - E and returns to the same steady state), so the
  signal of a consistent shift is spread over 160 noisy per-step decisions; in our measurements it
  was still ~0.1 m off after 500 000 steps. ``train.py`` therefore fine-tunes the step policy
  from the bandit's constant strategy (:func:`warm_start_constant`) with a **small exploration
  noise** (std 0.011 = 1.7 J of E_ref: a per-step E_ref noise is integrated into the push-off
  force and shifts the noisy steady state, with std 0.05 the policy learned an E_ref 1-2 J too
  high) and **rewarded only in the steady window** (:class:`SteadyWindowReward`; with the whole
  episode's reward it traded steady-state accuracy for a shorter transient: +2 to +3 mm).
* Observations of the step policy are normalised with ``VecNormalize`` (running mean/variance,
  saved next to the model as ``vecnormalize.pkl``); they include the stride/cadence/speed errors.
"""

from .bandit import EpisodeBandit, SteadyWindowReward
from .hyperparams import HYPERPARAMS, YAML_PATH, apply_overrides, load_hyperparams, parse_overrides
from .learn import (NormalizedPolicy, Phase, PhaseResult, env_kwargs_for, evaluate_phase, make_train_env, new_model,
                    run_phase, train_ppo, warm_start_constant)
from .monitor import LRSchedule, TrainingMonitor

__all__ = ["EpisodeBandit", "SteadyWindowReward", "HYPERPARAMS", "YAML_PATH", "apply_overrides", "load_hyperparams",
           "parse_overrides", "NormalizedPolicy", "Phase", "PhaseResult", "env_kwargs_for", "evaluate_phase",
           "make_train_env", "new_model", "run_phase", "train_ppo", "warm_start_constant", "LRSchedule",
           "TrainingMonitor"]
