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
from .checkpoint import (Checkpoint, check_user_files, damaged, load_vecnormalize, model_weights, preserved_rng,
                         read_checkpoint, remove_stale, restore, save_checkpoint, save_model)
from .hyperparams import HYPERPARAMS, PHASE_ENVS, initial_rate, normalize_arguments, ppo_arguments
from .monitor import LRSchedule, TrainingMonitor, first_met

DECISIONS = ("step", "episode")

LEARN_TIMESTEPS = 10**12
"""SB3's ``total_timesteps`` of a phase: never reached (the monitor stops training at the budget);
a resumed phase passes what is left of it, so that SB3's progress equals the uninterrupted run's."""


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


def check_device(flag: str, device: str) -> None:
    """ValueError (one line naming ``flag``) unless ``device`` is a PyTorch device that this
    PyTorch build can use: a CPU-only build has no ``cuda``, a build off macOS no ``mps``."""
    import torch

    try:
        kind = torch.device(device).type
    except (RuntimeError, ValueError):
        raise ValueError(f"{flag} must be a PyTorch device such as cpu or cuda, got {device!r}") from None
    usable = {"cpu": lambda: True, "cuda": torch.cuda.is_available,
              "mps": lambda: bool(getattr(torch.backends, "mps", None) and torch.backends.mps.is_available())}
    if kind not in usable:
        raise ValueError(f"{flag} must be cpu, cuda or mps, got {device!r}")
    if not usable[kind]():
        raise ValueError(f"{flag} {device}: this PyTorch ({torch.__version__}) has no usable {kind} device; "
                         "use --device cpu")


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


def load_policy(phase_dir: str | Path, participant: str | Participant, *, best: bool = True,
                device: str = "cpu", env_extra: Mapping[str, Any] | None = None) -> NormalizedPolicy:
    """A trained phase's policy with its observation statistics, read without pickle (so also for
    a run directory you did not make): the weights of ``best_model.zip`` (``best=False``:
    ``model.zip``) read as tensors from the archive, the statistics from ``best_vecnormalize.npz``
    (``vecnormalize.npz``), the network built from the hyperparameters the checkpoint records.
    ValueError naming a missing or damaged file. The global generators are left as they were."""
    phase_dir = Path(phase_dir)
    ckpt = read_checkpoint(phase_dir, tensors=False)
    if ckpt is None or "hyperparams" not in ckpt.meta:
        raise ValueError(f"{str(phase_dir)!r} has no checkpoint of this version (progress.json and checkpoint/)")
    hp, decision = ckpt.meta["hyperparams"], str(ckpt.progress["decision"])
    prefix = "best_" if best else ""
    with preserved_rng():  # (PPO() seeds them)
        venv = make_train_env(participant, decision, int(hp["n_envs"]), int(ckpt.progress["seed"]), hp,
                              env_extra=env_extra)  # (a fourth-tactic phase: the env arguments it trained with)
        model = new_model(venv, hp, int(ckpt.progress["seed"]), device)
    zpath = phase_dir / f"{prefix}model.zip"
    try:
        model.policy.load_state_dict(model_weights(zpath, device))
    except RuntimeError as e:
        raise damaged(zpath, f"the weights do not fit the recorded hyperparameters ({' '.join(str(e).split())[:200]})"
                      ) from None
    stats = load_vecnormalize(phase_dir / f"{prefix}vecnormalize.npz", venv.venv)
    stats.training = False
    return NormalizedPolicy(model, stats)


def evaluate_phase(policy: Any, participant: str | Participant, decision: str,
                   env_extra: Mapping[str, Any] | None = None, hp: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """One deterministic episode of the phase's env (:func:`agents.evaluate.evaluate_policy`) as an
    evaluation-curve row (:meth:`agents.evaluate.Evaluation.curve_row`); for
    ``participant="population"`` (the generalist), its validation set
    (:func:`agents.generalist.validation_row`)."""
    if isinstance(participant, str) and participant == "population":
        from ..generalist import validation_row

        return validation_row(policy, hp)
    return evaluate_policy(policy, env_id=PHASE_ENVS[decision],
                           **env_kwargs_for(participant, decision, env_extra, hp)).curve_row()


# --------------------------------------------------------------------------- one phase
@dataclass(frozen=True)
class Phase:
    """One PPO phase: what it trains, where it lives and its budget (``budget_steps``: simulated
    steps, its evaluation runs included; the learning rate decays over it). ``torch_threads``:
    PyTorch's intra-op threads while it trains (None: leave them as they are)."""

    name: str
    participant: Participant | str  # (a Participant, or "population": the generalist)
    decision: str
    out_dir: Path
    seed: int
    hp: Mapping[str, Any]
    budget_steps: int
    eval_freq: int
    device: str = "cpu"
    tensorboard_log: str | None = None
    progress: bool = True
    torch_threads: int | None = 1
    env_extra: Mapping[str, Any] | None = None
    """Further env keyword arguments of the phase (train.py's ``--potential-tactic`` and ``--match``:
    ``options`` and ``w_amplitude``), after the hyperparameters' ``env_kwargs``."""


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


def set_torch_threads(n: int | None) -> None:
    """``torch.set_num_threads(n)`` (None: unchanged). With all cores the 64x64 MLP's updates ran
    12x slower on the shared 2-core machine (thread contention)."""
    if n is not None:
        import torch

        torch.set_num_threads(int(n))


def phase_checkpoint(phase: Phase, *, tensors: bool = True) -> Checkpoint | None:
    """The phase's verified checkpoint (None: none yet); ValueError naming ``progress.json`` if
    it belongs to another phase, decision or seed, or the file that is damaged."""
    ckpt = read_checkpoint(phase.out_dir, tensors=tensors, device=phase.device)
    if ckpt is not None:
        saved = {k: ckpt.progress.get(k) for k in ("phase", "decision", "seed")}
        want = {"phase": phase.name, "decision": phase.decision, "seed": phase.seed}
        if saved != want:
            raise damaged(phase.out_dir / "progress.json", f"it is the checkpoint of {saved}, not of {want}")
        saved_hp = ckpt.meta.get("hyperparams")
        if saved_hp is not None and saved_hp != json.loads(json.dumps(phase.hp, default=str)):
            raise damaged(ckpt.paths[".json"], "it was made with other hyperparameters than the run's config.json")
    return ckpt


def build_phase(phase: Phase, ckpt: Checkpoint | None) -> tuple[Any, Any]:
    """``(model, venv)`` of a phase: fresh from its hyperparameters (:func:`make_train_env`,
    :func:`new_model`), then loaded from ``ckpt`` if given (:func:`agents.ppo.checkpoint.restore`:
    no pickle is read)."""
    hp = phase.hp
    venv = make_train_env(phase.participant, phase.decision, hp["n_envs"], phase.seed, hp, env_extra=phase.env_extra)
    model = new_model(venv, hp, phase.seed, phase.device, phase.tensorboard_log)
    if ckpt is not None:
        try:
            restore(ckpt, model, venv)
        except Exception:
            venv.close()
            raise
    return model, venv


def check_phase(phase: Phase) -> None:
    """What ``run_phase`` will read, checked before any work: the checkpoint (verified, parsed and
    loaded into a model built for the phase, the global generators left as they were) and the
    files users load. ValueError naming the first damaged file."""
    ckpt = phase_checkpoint(phase)
    if ckpt is None:
        return
    check_user_files(phase.out_dir, legacy="checkpoint" not in ckpt.progress)
    if not ckpt.done:
        with preserved_rng():
            set_torch_threads(phase.torch_threads)
            _, venv = build_phase(phase, ckpt)
            venv.close()


def run_phase(phase: Phase) -> PhaseResult:
    """Train (or resume) one phase in ``phase.out_dir`` up to its budget. A resumed phase gives
    what the uninterrupted one gives: the same curve, best row and weights (its checkpoints hold
    every random-number and env state; :mod:`agents.ppo.checkpoint`)."""
    hp, out_dir = phase.hp, phase.out_dir
    set_torch_threads(phase.torch_threads)
    out_dir.mkdir(parents=True, exist_ok=True)
    ckpt = phase_checkpoint(phase, tensors=True)
    remove_stale(out_dir, ckpt.progress if ckpt is not None else {})
    schedule = LRSchedule(lr0=initial_rate(hp["learning_rate"]), from_steps=0, to_steps=int(phase.budget_steps),
                          power=float(hp.get("lr_power", 1.0)), final_fraction=float(hp.get("lr_final_fraction", 0.0)))
    training = ckpt is None or not ckpt.done
    model, venv = build_phase(phase, ckpt) if training else (None, None)

    def evaluate() -> dict[str, Any]:
        return evaluate_phase(NormalizedPolicy(model, venv), phase.participant, phase.decision, phase.env_extra, hp=hp)

    mon = TrainingMonitor(evaluate=evaluate, schedule=schedule, stop_at=int(phase.budget_steps),
                          eval_freq=phase.eval_freq, progress=phase.progress,
                          desc=f"{phase.name} {getattr(phase.participant, 'name', phase.participant)}")  # (its wall clock starts here)
    if ckpt is not None:
        mon.restore(ckpt.monitor)
    if training:
        state = {"phase": phase.name, "decision": phase.decision, "seed": phase.seed, "done": False}
        mon.checkpoint = lambda: save_checkpoint(out_dir, model, venv, mon, state, hp)
        mon.save_best = lambda: save_model(out_dir, model, venv, prefix="best_")
        if not mon.must_stop():
            model.learn(total_timesteps=LEARN_TIMESTEPS - model.num_timesteps, callback=mon.callback(),
                        reset_num_timesteps=False, tb_log_name=phase.name)
        mon.record_eval()  # (skipped if this point is already evaluated)
        state["done"] = True
        save_checkpoint(out_dir, model, venv, mon, state, hp)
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


def ppo_phases(participant: str | Participant, run_dir: str | Path, *, seed: int = 0, timesteps: int | None = None,
               decision: str = "both", eval_freq: int = 25_000, device: str = "cpu", tensorboard: bool = False,
               progress: bool = True, hyperparams: Mapping[str, Mapping[str, Any]] | None = None,
               torch_threads: int | None = 1, step_env_extra: Mapping[str, Any] | None = None) -> dict[str, Phase]:
    """The phases :func:`train_ppo` runs (``{"ppo_episode": ..., "ppo_step": ...}``, those
    ``decision`` selects), with its arguments; ``step_env_extra``: further env arguments of the
    step phase (SlipRun-v1)."""
    if decision not in ("both", "step", "episode"):
        raise ValueError(f"decision must be one of both, step, episode; got {decision!r}")
    p = get_participant(participant)
    run_dir = Path(run_dir)
    hps = HYPERPARAMS if hyperparams is None else hyperparams
    common = {"participant": p, "seed": seed, "eval_freq": eval_freq, "device": device, "progress": progress,
              "tensorboard_log": str(run_dir / "tensorboard") if tensorboard else None, "torch_threads": torch_threads}
    out: dict[str, Phase] = {}
    for row, phase in (("ppo_episode", "episode"), ("ppo_step", "step")):
        if decision in ("both", phase):
            out[row] = Phase(name=row, decision=phase, out_dir=run_dir / row, hp=hps[phase],
                             budget_steps=budget_steps(hps[phase], timesteps),
                             env_extra=step_env_extra if phase == "step" else None, **common)
    return out


def check_resume(participant: str | Participant, run_dir: str | Path, **kwargs: Any) -> None:
    """Check every PPO checkpoint a resumed :func:`train_ppo` (same arguments) will read, before
    any work (:func:`check_phase`); ValueError naming the first damaged file."""
    for phase in ppo_phases(participant, run_dir, **kwargs).values():
        check_phase(phase)


def train_ppo(participant: str | Participant, run_dir: str | Path, *, seed: int = 0, timesteps: int | None = None,
              decision: str = "both", eval_freq: int = 25_000, device: str = "cpu", tensorboard: bool = False,
              progress: bool = True, hyperparams: Mapping[str, Mapping[str, Any]] | None = None,
              torch_threads: int | None = 1, step_env_extra: Mapping[str, Any] | None = None) -> dict[str, PhaseResult]:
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
    ``step_env_extra``: further SlipRun-v1 arguments of ``ppo_step`` (the fourth tactic's
    ``options``, the amplitude reward's ``w_amplitude``).
    """
    phases = ppo_phases(participant, run_dir, seed=seed, timesteps=timesteps, decision=decision, eval_freq=eval_freq,
                        device=device, tensorboard=tensorboard, progress=progress, hyperparams=hyperparams,
                        torch_threads=torch_threads, step_env_extra=step_env_extra)
    return {row: run_phase(phase) for row, phase in phases.items()}

