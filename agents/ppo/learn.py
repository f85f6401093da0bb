"""Training PPO (Stable-Baselines3) on SlipRun: the envs, the model, one resumable phase
(:func:`run_phase`) and the two phases of train.py's comparison (:func:`train_ppo`)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from slip_env.env import SlipRunEnv
from slip_env.model.participants import Participant, get_participant
from slip_env.records import Record

from ..evaluate import evaluate_policy
from .bandit import EpisodeBandit
from .hyperparams import HYPERPARAMS, PHASE_ENVS, initial_rate, normalize_arguments, ppo_arguments
from .monitor import LRSchedule, TrainingMonitor, first_met, load_progress, save_checkpoint, save_model

DECISIONS = ("step", "episode")


# --------------------------------------------------------------------------- environments and model
def env_kwargs_for(participant: str | Participant, decision: str, extra: Mapping[str, Any] | None = None,
                   hp: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """SlipRunEnv keyword arguments of a phase: the participant, the phase entry's ``env_kwargs``
    (``hp``, default :data:`HYPERPARAMS` of ``decision``; they set the decision), then ``extra``."""
    entry = HYPERPARAMS[decision] if hp is None else hp
    kw = {"participant": participant, **dict(entry.get("env_kwargs") or {}), **dict(extra or {})}
    kw.setdefault("decision", decision)
    return kw


def make_train_env(participant: str | Participant, decision: str, n_envs: int, seed: int,
                   hp: Mapping[str, Any], *, env_extra: Mapping[str, Any] | None = None) -> Any:
    """The training VecEnv wrapped in ``VecNormalize``.

    ``decision="episode"``: ``n_envs`` :class:`EpisodeBandit` envs over SlipRun-v0 in a
    ``DummyVecEnv``; ``decision="step"``: SlipRun-v1 batched in :class:`agents.vec_env.SlipRunSB3VecEnv`
    (one compiled call per step for all envs). Env i is seeded with ``seed + i``."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    kw = env_kwargs_for(participant, decision, env_extra, hp)
    if decision == "episode":
        tr = hp.get("bandit_reward", "mean")
        venv: Any = DummyVecEnv([lambda: EpisodeBandit(SlipRunEnv(**kw), transform=tr) for _ in range(n_envs)])
    elif decision == "step":
        from ..vec_env import SlipRunSB3VecEnv

        venv = SlipRunSB3VecEnv(num_envs=n_envs, env_id=PHASE_ENVS["step"], **kw)
    else:
        raise ValueError(f"decision must be 'step' or 'episode', got {decision!r}")
    venv.seed(seed)
    gamma = hp["gamma"] if hp["gamma"] > 0 else 0.99
    return VecNormalize(venv, gamma=gamma, **normalize_arguments(hp))


def new_model(venv: Any, hp: Mapping[str, Any], seed: int, device: str = "cpu",
              tensorboard_log: str | None = None) -> Any:
    """A fresh SB3 ``PPO(policy, venv)`` with the hyperparameters ``hp`` (an RL Zoo entry)."""
    from stable_baselines3 import PPO

    return PPO(hp.get("policy", "MlpPolicy"), venv, seed=seed, device=device, verbose=0,
               tensorboard_log=tensorboard_log, **ppo_arguments(hp))


class NormalizedPolicy:
    """SB3-style ``predict`` that applies saved ``VecNormalize`` observation statistics first."""

    def __init__(self, model: Any, vecnorm: Any | None):
        self.model = model
        self.vecnorm = vecnorm

    def predict(self, obs: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        o = np.asarray(obs, dtype=np.float32)
        if self.vecnorm is not None and self.vecnorm.norm_obs:
            o = self.vecnorm.normalize_obs(o)
        return self.model.predict(o, state=state, episode_start=episode_start, deterministic=deterministic)


def evaluate_phase(policy: Any, participant: str | Participant, decision: str,
                   env_extra: Mapping[str, Any] | None = None, hp: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """One deterministic episode of the phase's env (:func:`agents.evaluate.evaluate_policy`) as an
    evaluation-curve row (:meth:`agents.evaluate.Evaluation.curve_row`)."""
    return evaluate_policy(policy, env_id=PHASE_ENVS[decision],
                           **env_kwargs_for(participant, decision, env_extra, hp)).curve_row()


# --------------------------------------------------------------------------- one phase
@dataclass(frozen=True)
class Phase:
    """One PPO phase: what it trains, where it lives and its budget (``budget_steps``: simulated
    steps, its evaluation runs included; the learning rate decays over it)."""

    name: str
    participant: Participant
    decision: str
    out_dir: Path
    seed: int
    hp: Mapping[str, Any]
    budget_steps: int
    eval_freq: int
    device: str = "cpu"
    tensorboard_log: str | None = None
    progress: bool = True


@dataclass(frozen=True)
class PhaseResult(Record):
    """A trained phase: the best evaluation (``final``, the one reported), the last one, the
    evaluation curve, the cost (training + evaluation steps), the first cost that met the target
    and the wall time."""

    final: dict[str, Any]
    last: dict[str, Any]
    curve: list[dict[str, Any]]
    strides_simulated: int
    training_steps: int
    evaluation_steps: int
    strides_to_target: int | None
    wall_s: float
    dir: str


def run_phase(phase: Phase) -> PhaseResult:
    """Train (or resume) one phase in ``phase.out_dir`` up to its budget."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    hp, out_dir = phase.hp, phase.out_dir
    venv = make_train_env(phase.participant, phase.decision, hp["n_envs"], phase.seed, hp)
    prog = load_progress(out_dir)
    if prog is not None and (out_dir / "model.zip").is_file():
        venv = VecNormalize.load(str(out_dir / "vecnormalize.pkl"), venv.venv)
        venv.training = True
        model = PPO.load(str(out_dir / "model.zip"), env=venv, device=phase.device,
                         tensorboard_log=phase.tensorboard_log)
        curve = json.loads((out_dir / "evaluations.json").read_text())
        steps, wall_before, done = int(prog["env_steps"]), float(prog["wall_s"]), bool(prog.get("done"))
    else:
        model = new_model(venv, hp, phase.seed, phase.device, phase.tensorboard_log)
        curve, steps, wall_before, done = [], 0, 0.0, False

    def evaluate() -> dict[str, Any]:
        return evaluate_phase(NormalizedPolicy(model, venv), phase.participant, phase.decision, hp=hp)

    state = {"phase": phase.name, "decision": phase.decision, "seed": phase.seed, "done": False}
    schedule = LRSchedule(lr0=initial_rate(hp["learning_rate"]), from_steps=0, to_steps=int(phase.budget_steps),
                          power=float(hp.get("lr_power", 1.0)), final_fraction=float(hp.get("lr_final_fraction", 0.0)))
    mon = TrainingMonitor(evaluate=evaluate, schedule=schedule, stop_at=int(phase.budget_steps),
                          eval_freq=phase.eval_freq, start_steps=steps, progress=phase.progress,
                          desc=f"{phase.name} {phase.participant.name}", curve=curve, wall_before=wall_before)
    mon.checkpoint = lambda: save_checkpoint(out_dir, model, venv, mon, state)
    out_dir.mkdir(parents=True, exist_ok=True)
    mon.save_best = lambda: save_model(out_dir, model, venv, prefix="best_")
    if not done:
        if not mon.must_stop():
            model.learn(total_timesteps=10**12, callback=mon.callback(), reset_num_timesteps=False,
                        tb_log_name=phase.name)
        mon.record_eval()  # (skipped if this point is already evaluated)
        state["done"] = True
        save_checkpoint(out_dir, model, venv, mon, state)
    venv.close()
    assert mon.best is not None
    return PhaseResult(final=mon.best, last=mon.curve[-1], curve=mon.curve, strides_simulated=int(mon.cost()),
                       training_steps=int(mon.steps_done), evaluation_steps=int(mon.eval_steps),
                       strides_to_target=first_met(mon.curve), wall_s=round(mon.wall_s(), 3), dir=str(out_dir))


# --------------------------------------------------------------------------- train.py's two phases
def budget_steps(hp: Mapping[str, Any], timesteps: int | None) -> int:
    """A phase's budget: ``timesteps`` if given, else its entry's ``n_timesteps`` (RL Zoo's key)."""
    if timesteps is not None:
        return int(timesteps)
    if "n_timesteps" not in hp:
        raise ValueError("the hyperparameters need n_timesteps when no timesteps budget is given")
    return int(float(hp["n_timesteps"]))


def train_ppo(participant: str | Participant, run_dir: str | Path, *, seed: int = 0, timesteps: int | None = None,
              decision: str = "both", eval_freq: int = 25_000, device: str = "cpu", tensorboard: bool = False,
              progress: bool = True, hyperparams: Mapping[str, Mapping[str, Any]] | None = None,
              torch_threads: int | None = 1) -> dict[str, PhaseResult]:
    """Train the PPO rows of the comparison; returns ``{"ppo_episode": ..., "ppo_step": ...}``
    (``decision`` = ``both``, ``episode`` or ``step``: which rows). Each row trains from scratch,
    for at most ``timesteps`` simulated steps (default: its entry's ``n_timesteps``), its
    evaluation runs included, in ``run_dir/<row>/``, and resumes from its last checkpoint if one
    is there:

    * ``ppo_step``: PPO on SlipRun-v1, ``decision="step"`` (the ``SlipRun-v1`` hyperparameters);
    * ``ppo_episode``: SlipRun-v0's ``decision="episode"`` as the one-step bandit it is
      (:class:`agents.ppo.bandit.EpisodeBandit`; the ``SlipRun-v0-episode`` hyperparameters).

    ``hyperparams``: ``{"episode": entry, "step": entry}`` (default: :data:`HYPERPARAMS`).
    ``torch_threads`` (default 1): PyTorch intra-op threads. With the default (all cores) the
    64x64 MLP's updates ran 12x slower on the shared 2-core machine (thread contention).
    """
    if decision not in ("both", "step", "episode"):
        raise ValueError(f"decision must be one of both, step, episode; got {decision!r}")
    if torch_threads is not None:
        import torch

        torch.set_num_threads(int(torch_threads))
    p = get_participant(participant)
    run_dir = Path(run_dir)
    hps = HYPERPARAMS if hyperparams is None else hyperparams
    common = {"participant": p, "seed": seed, "eval_freq": eval_freq, "device": device, "progress": progress,
              "tensorboard_log": str(run_dir / "tensorboard") if tensorboard else None}
    out: dict[str, PhaseResult] = {}
    for row, phase in (("ppo_episode", "episode"), ("ppo_step", "step")):
        if decision in ("both", phase):
            budget = budget_steps(hps[phase], timesteps)
            out[row] = run_phase(Phase(name=row, decision=phase, out_dir=run_dir / row, hp=hps[phase],
                                       budget_steps=budget, **common))
    return out
