"""Training PPO (Stable-Baselines3) on SlipRun: the envs, the model, one resumable phase
(:func:`run_phase`) and the two phases of train.py's comparison (:func:`train_ppo`)."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from slip_env.env import SlipRunEnv
from slip_env.files import atomic_write_json
from slip_env.model.participants import Participant, get_participant
from slip_env.records import Record
from slip_env.strategy import strategy_to_action

from ..evaluate import evaluate_policy
from .bandit import EpisodeBandit, SteadyWindowReward
from .hyperparams import HYPERPARAMS, normalize_arguments, ppo_arguments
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

    ``decision="episode"``: ``n_envs`` :class:`EpisodeBandit` envs in a ``DummyVecEnv``;
    ``decision="step"``: the batched :class:`agents.vec_env.SlipRunSB3VecEnv` (one compiled call
    per step for all envs). Env i is seeded with ``seed + i``."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    kw = env_kwargs_for(participant, decision, env_extra, hp)
    if decision == "episode":
        tr = hp.get("bandit_reward", "mean")
        venv: Any = DummyVecEnv([lambda: EpisodeBandit(SlipRunEnv(**kw), transform=tr) for _ in range(n_envs)])
    elif decision == "step":
        from ..vec_env import SlipRunSB3VecEnv

        venv = SlipRunSB3VecEnv(num_envs=n_envs, **kw)
        if hp.get("steady_window_reward", False):
            cfg = venv.get_attr("config")[0]
            venv = SteadyWindowReward.wrap(venv, cfg.duration_s, cfg.options.window_s)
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


def warm_start_constant(model: Any, action: np.ndarray) -> None:
    """Make ``model``'s policy output the constant mean ``action`` (action-net weights 0, bias
    ``action``); its feature layers, value net and log-std keep their initialisation."""
    import torch as th

    with th.no_grad():
        model.policy.action_net.weight.zero_()
        model.policy.action_net.bias.copy_(th.as_tensor(np.asarray(action, dtype=np.float32)))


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
                   env_extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """One deterministic episode of the phase's env (:func:`agents.evaluate.evaluate_policy`) as an
    evaluation-curve row (:meth:`agents.evaluate.Evaluation.curve_row`)."""
    return evaluate_policy(policy, **env_kwargs_for(participant, decision, env_extra)).curve_row()


# --------------------------------------------------------------------------- one phase
@dataclass(frozen=True)
class Phase:
    """One PPO phase: what it trains, where it lives and when it stops.

    ``stop_points``: costs (simulated steps, evaluations included) at which training pauses for
    ``on_stop(stop, model, monitor)``; the last is the budget. ``lr_span``: the costs between which
    the learning rate decays. ``init_action``: warm start (:func:`warm_start_constant`), or None.
    """

    name: str
    participant: Participant
    decision: str
    out_dir: Path
    seed: int
    hp: Mapping[str, Any]
    stop_points: tuple[int, ...]
    lr_span: tuple[int, int]
    eval_freq: int
    start_steps: int = 0
    init_action: np.ndarray | None = None
    device: str = "cpu"
    tensorboard_log: str | None = None
    progress: bool = True


@dataclass(frozen=True)
class PhaseResult(Record):
    """A trained phase: the best evaluation (``final``, the one reported), the last one, the
    evaluation curve, the cost (training + evaluation steps), the first cost that met the target
    and the wall time. ``warm_start`` / ``snapshot`` link the two phases of train.py."""

    final: dict[str, Any]
    last: dict[str, Any]
    curve: list[dict[str, Any]]
    strides_simulated: int
    training_steps: int
    evaluation_steps: int
    strides_to_target: int | None
    wall_s: float
    start_steps: int
    dir: str
    warm_start: dict[str, Any] | None = None
    snapshot: dict[str, Any] | None = None

    _omit_none = ("snapshot",)


def run_phase(phase: Phase, on_stop: Callable[[int, Any, TrainingMonitor], None] | None = None) -> PhaseResult:
    """Train (or resume) one phase in ``phase.out_dir`` up to each of its stop points in turn."""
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
        if phase.init_action is not None:
            warm_start_constant(model, phase.init_action)
        curve, steps, wall_before, done = [], int(phase.start_steps), 0.0, False

    def evaluate() -> dict[str, Any]:
        return evaluate_phase(NormalizedPolicy(model, venv), phase.participant, phase.decision)

    state = {"phase": phase.name, "decision": phase.decision, "seed": phase.seed,
             "start_steps": int(phase.start_steps), "done": False}
    schedule = LRSchedule(lr0=float(hp["learning_rate"]), from_steps=int(phase.lr_span[0]), to_steps=int(phase.lr_span[1]),
                          power=float(hp.get("lr_power", 1.0)), final_fraction=float(hp.get("lr_final_fraction", 0.0)))
    mon = TrainingMonitor(evaluate=evaluate, schedule=schedule, stop_at=phase.stop_points[-1],
                          eval_freq=phase.eval_freq, start_steps=steps, progress=phase.progress,
                          desc=f"{phase.name} {phase.participant.name}", curve=curve, wall_before=wall_before)
    mon.checkpoint = lambda: save_checkpoint(out_dir, model, venv, mon, state)
    out_dir.mkdir(parents=True, exist_ok=True)
    mon.save_best = lambda: save_model(out_dir, model, venv, prefix="best_")
    if not done:
        for stop in phase.stop_points:
            mon.stop_at = stop
            if not mon.must_stop():
                model.learn(total_timesteps=10**12, callback=mon.callback(), reset_num_timesteps=False,
                            tb_log_name=phase.name)
            mon.record_eval()  # (skipped if this point is already evaluated)
            if on_stop is not None:
                on_stop(stop, model, mon)
        state["done"] = True
        save_checkpoint(out_dir, model, venv, mon, state)
    venv.close()
    assert mon.best is not None
    return PhaseResult(final=mon.best, last=mon.curve[-1], curve=mon.curve, strides_simulated=int(mon.cost()),
                       training_steps=int(mon.steps_done), evaluation_steps=int(mon.eval_steps),
                       strides_to_target=first_met(mon.curve), wall_s=round(mon.wall_s(), 3),
                       start_steps=int(phase.start_steps), dir=str(out_dir))


# --------------------------------------------------------------------------- train.py's two phases
def train_ppo(participant: str | Participant, run_dir: str | Path, *, seed: int = 0, timesteps: int = 500_000,
              step_fraction: float = 0.2, decision: str = "both", eval_freq: int = 25_000, device: str = "cpu",
              tensorboard: bool = False, progress: bool = True,
              hyperparams: Mapping[str, Mapping[str, Any]] | None = None, torch_threads: int | None = 1
              ) -> dict[str, PhaseResult]:
    """Train the PPO rows of the comparison; returns ``{"ppo_episode": ..., "ppo_step": ...}``
    (only the trained ones). Each phase lives in ``run_dir/<row>/`` and resumes from its last
    checkpoint if one is there.

    * ``decision="both"`` (default): the episode policy (bandit) trains until its cost reaches
      ``timesteps`` simulated steps; at ``(1 - step_fraction) timesteps`` its best constant
      strategy so far is copied, and the step policy starts from it (:func:`warm_start_constant`)
      and trains for the rest. Each row costs at most ``timesteps`` steps, its evaluation runs
      included (the step row's count includes the episode phase up to the copy).
    * ``decision="episode"``: the bandit alone; ``decision="step"``: the step policy alone, from
      the neutral constant action (weights 1, E_ref = E_min + 150 J), for ``timesteps`` steps.

    ``hyperparams``: ``{"episode": entry, "step": entry}`` (default: :data:`HYPERPARAMS`).
    ``torch_threads`` (default 1): PyTorch intra-op threads. With the default (all cores) the
    64x64 MLP's updates ran 12x slower on the shared 2-core machine (thread contention).
    """
    if torch_threads is not None:
        import torch

        torch.set_num_threads(int(torch_threads))
    p = get_participant(participant)
    run_dir = Path(run_dir)
    hps = HYPERPARAMS if hyperparams is None else hyperparams
    tb = str(run_dir / "tensorboard") if tensorboard else None
    out: dict[str, PhaseResult] = {}
    T = int(timesteps)
    warm_steps = int(round(T * (1.0 - step_fraction))) if decision == "both" else 0
    snapshot_path = run_dir / "ppo_episode" / "snapshot.json"

    def snapshot(stop: int, model: Any, mon: TrainingMonitor) -> None:
        # the best constant strategy evaluated so far (its held action) seeds the step policy
        if stop == warm_steps and not snapshot_path.is_file():
            assert mon.best is not None
            act = strategy_to_action(mon.best["weights"], mon.best["e_ref_j"], p.e_min_j)
            atomic_write_json(snapshot_path, {"env_steps": mon.cost(), "wall_s": round(mon.wall_s(), 3),
                                              "action": np.clip(act, -1.0, 1.0).tolist(), "evaluation": mon.best},
                              indent=1)

    common = {"participant": p, "seed": seed, "eval_freq": eval_freq, "device": device, "tensorboard_log": tb,
              "progress": progress}
    if decision in ("both", "episode"):
        stops = (warm_steps, T) if decision == "both" else (T,)
        out["ppo_episode"] = run_phase(Phase(name="ppo_episode", decision="episode", out_dir=run_dir / "ppo_episode",
                                             hp=hps["episode"], stop_points=stops, lr_span=(0, T), **common), snapshot)
    if decision in ("both", "step"):
        if decision == "both":
            snap = json.loads(snapshot_path.read_text())
            init, start = np.asarray(snap["action"]), int(snap["env_steps"])
            out["ppo_episode"] = dataclasses.replace(out["ppo_episode"], snapshot=snap)
        else:
            init, start = np.zeros(4), 0
        rec = run_phase(Phase(name="ppo_step", decision="step", out_dir=run_dir / "ppo_step", hp=hps["step"],
                              stop_points=(T,), lr_span=(start, T), start_steps=start, init_action=init, **common))
        if decision == "both":  # the step row's cost includes the episode phase up to the copy
            rec = dataclasses.replace(
                rec, warm_start={"from": "ppo_episode", "env_steps": start, "wall_s": float(snap["wall_s"]),
                                 "action": [float(x) for x in init]},
                wall_s=round(rec.wall_s + float(snap["wall_s"]), 3))
        out["ppo_step"] = rec
    return out
