"""PPO (Stable-Baselines3) on SlipRun-v0: hyperparameters, environments, training and evaluation.

Used by ``train.py`` (the script users run) and ``benchmarks/bench_tuners.py``. One purpose per
piece: :data:`HYPERPARAMS` (the one documented place for PPO's settings), :class:`EpisodeBandit`
(``decision="episode"`` as the contextual bandit it is), :func:`make_train_env`, :func:`new_model`,
:class:`TrainingMonitor` (budget in simulated steps, learning-rate decay, evaluation curve,
checkpoints, progress bar), :func:`evaluate_phase` (the deterministic evaluation over the steady
window) and :func:`train_ppo` (the two phases train.py runs, resumable).

What it takes to reach millimetre accuracy (measured while building this; docs/TUNING.md has
the numbers):

* **The reward must keep its slope far from the target.** The env's default soft clip
  (``term_clip = 100``) flattens every stride error above ~10 cm, and the neutral first action
  (weights 1, E_ref = E_min + 150 J) runs ~0.5 m too long: PPO then sees almost no slope and
  does not move. ``term_clip = 1e6`` (:data:`ENV_KWARGS`) keeps each term quadratic over the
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

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path
from typing import Any, Callable

import gymnasium as gym
import numpy as np

from slip_env.env import SlipRunEnv

from .evaluate import evaluate_policy
from slip_env.model.options import STATUS_NAMES
from slip_env.model.participants import GaitStats, Participant, get_participant

from slip_env.measure import meets_target
from slip_env.strategy import strategy_to_action

ENV_KWARGS: dict[str, Any] = {"term_clip": 1e6}
"""SlipRunEnv arguments for training and evaluation (everything else is the env's default).
``term_clip = 1e6``: quadratic reward terms over the whole action box (see module docstring)."""

HYPERPARAMS: dict[str, dict[str, Any]] = {
    # decision="episode" as a one-step bandit (EpisodeBandit): 8 envs x 8 pulls = 64 strategies
    # (~10 000 simulated steps) per update, 30 epochs over them in minibatches of 32; gamma = 0
    # (each pull is its own episode); lr 3e-3 decayed linearly to 0 over the budget; initial
    # std exp(-0.5) = 0.61 (the first batches span most of the action box); reward -log(penalty).
    "episode": {"n_envs": 8, "n_steps": 8, "batch_size": 32, "n_epochs": 30, "learning_rate": 3e-3,
                "lr_final_fraction": 0.0, "lr_power": 1.0, "gamma": 0.0, "gae_lambda": 1.0, "clip_range": 0.2,
                "ent_coef": 0.0, "vf_coef": 0.5, "max_grad_norm": 0.5, "log_std_init": -0.5,
                "net_arch": [64, 64], "norm_obs": False, "norm_reward": True, "bandit_reward": "log"},
    # decision="step", warm-started from the bandit's strategy: 8 envs x 256 steps = 2048 steps
    # per update, 10 epochs, minibatches of 512; gamma 0.95 (a ~20-step horizon, several settling
    # times of the tactics' loops); std exp(-4.5) = 0.011 (1.7 J of E_ref per step); reward only
    # in the steady window; lr 1e-4 decayed as (1 - progress)^2 to 0.
    "step": {"n_envs": 8, "n_steps": 256, "batch_size": 512, "n_epochs": 10, "learning_rate": 1e-4,
             "lr_final_fraction": 0.0, "lr_power": 2.0, "gamma": 0.95, "gae_lambda": 0.95, "clip_range": 0.2,
             "ent_coef": 0.0, "vf_coef": 0.5, "max_grad_norm": 0.5, "log_std_init": -4.5, "net_arch": [64, 64],
             "norm_obs": True, "norm_reward": True, "steady_window_reward": True},
}
"""PPO hyperparameters per decision mode: the one place they are set (train.py copies them into
its resolved config, so a run's config.json says exactly what it used). Keys other than the SB3
``PPO`` arguments: ``n_envs``; ``lr_power`` and ``lr_final_fraction`` (learning rate
``lr (1 - progress)^lr_power``, floored at ``lr_final_fraction lr``, progress = simulated steps of
the phase / its budget); ``log_std_init`` and ``net_arch`` (policy_kwargs); ``norm_obs`` /
``norm_reward`` (VecNormalize); ``bandit_reward`` (``"mean"`` or ``"log"``, :class:`EpisodeBandit`);
``steady_window_reward`` (:class:`SteadyWindowReward`)."""

PPO_ARGS = ("n_steps", "batch_size", "n_epochs", "gamma", "gae_lambda", "clip_range", "ent_coef", "vf_coef",
            "max_grad_norm")


# --------------------------------------------------------------------------- the bandit
class EpisodeBandit(gym.Wrapper):
    """``decision="episode"`` as a one-step (contextual) bandit.

    ``step(a)`` runs the wrapped ``SlipRunEnv(decision="episode")`` to its end with ``a`` (the env
    holds the first action anyway) and returns one transition, ``terminated=True``, with reward

        R = (sum of env rewards of the steps in the steady window + the env's fall reward) / n_nom

    where the steady window is the steps whose apex time is >= duration_s - window_s (20 s) and
    n_nom = window_s x target cadence is its nominal length: R is the env's mean per-step reward
    in the window of a full run, and a fall (whose env reward charges every remaining step at the
    worst term) is always worse than finishing. ``info`` has the last step's env info plus
    ``env_steps`` (running steps simulated by this pull: the cost) and ``fell``. The observation
    is the env's reset observation (the context; constant without ``init_noise``).
    """

    def __init__(self, env: gym.Env, window_s: float | None = None, transform: str = "mean"):
        super().__init__(env)
        if transform not in ("mean", "log"):
            raise ValueError(f"transform must be 'mean' or 'log', got {transform!r}")
        self.transform = transform
        base: SlipRunEnv = env.unwrapped  # type: ignore[assignment]
        if base.config.decision != "episode":
            raise ValueError("EpisodeBandit needs SlipRunEnv(decision='episode')")
        self.window_s = base.config.options.window_s if window_s is None else float(window_s)
        self._obs0: np.ndarray | None = None

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._obs0 = obs
        return obs, info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        base: SlipRunEnv = self.env.unwrapped  # type: ignore[assignment]
        t_from = base.config.duration_s - self.window_s
        n_nom = max(self.window_s * base.config.target_cadence_hz, 1.0)
        total = 0.0
        n = 0
        while True:
            obs, r, term, trunc, info = self.env.step(action)
            n += 1
            if term:
                total += r
                break
            if info["apex_time_s"] >= t_from and info["cadence_hz"] > 0.0:
                total += r
            if trunc:
                break
        info = dict(info)
        info["env_steps"] = n
        info["fell"] = bool(term)
        assert self._obs0 is not None
        reward = total / n_nom
        if self.transform == "log":  # -log of the mean per-step penalty (>= 0), floored at 1e-3
            reward = -math.log(max(-reward, 0.0) + 1e-3)
        return self._obs0, reward, True, False, info


class SteadyWindowReward:
    """SB3 ``VecEnvWrapper`` factory: keep the env's reward only for steps in the steady window
    (apex time >= duration_s - window_s) and for falls; 0 before the window. Aligns what the
    per-step policy is trained on with what the comparison measures (the window's means)."""

    @staticmethod
    def wrap(venv: Any, duration_s: float, window_s: float) -> Any:
        from stable_baselines3.common.vec_env import VecEnvWrapper

        t_from = float(duration_s) - float(window_s)

        class _SteadyWindowReward(VecEnvWrapper):
            def reset(self) -> Any:
                return self.venv.reset()

            def step_wait(self) -> Any:
                obs, rew, dones, infos = self.venv.step_wait()
                rew = rew.copy()
                for i, info in enumerate(infos):
                    if "fall_reason" not in info and info.get("apex_time_s", 0.0) < t_from:
                        rew[i] = 0.0
                return obs, rew, dones, infos

        return _SteadyWindowReward(venv)


# --------------------------------------------------------------------------- environments
def env_kwargs_for(participant: str | Participant, decision: str, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """SlipRunEnv keyword arguments: participant, decision, :data:`ENV_KWARGS`, then ``extra``."""
    return {"participant": participant, "decision": decision, **ENV_KWARGS, **(extra or {})}


def make_train_env(participant: str | Participant, decision: str, n_envs: int, seed: int,
                   hp: dict[str, Any], env_extra: dict[str, Any] | None = None) -> Any:
    """The training VecEnv wrapped in ``VecNormalize``.

    ``decision="episode"``: ``n_envs`` :class:`EpisodeBandit` envs in a ``DummyVecEnv``;
    ``decision="step"``: the batched :class:`agents.vec_env.SlipRunSB3VecEnv` (one compiled call
    per step for all envs). Env i is seeded with ``seed + i``."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    kw = env_kwargs_for(participant, decision, env_extra)
    if decision == "episode":
        tr = hp.get("bandit_reward", "mean")
        venv: Any = DummyVecEnv([lambda: EpisodeBandit(SlipRunEnv(**kw), transform=tr) for _ in range(n_envs)])
    elif decision == "step":
        from .vec_env import SlipRunSB3VecEnv

        venv = SlipRunSB3VecEnv(num_envs=n_envs, **kw)
        if hp.get("steady_window_reward", False):
            cfg = venv.get_attr("config")[0]
            venv = SteadyWindowReward.wrap(venv, cfg.duration_s, cfg.options.window_s)
    else:
        raise ValueError(f"decision must be 'step' or 'episode', got {decision!r}")
    venv.seed(seed)
    gamma = hp["gamma"] if hp["gamma"] > 0 else 0.99
    return VecNormalize(venv, norm_obs=hp["norm_obs"], norm_reward=hp["norm_reward"], gamma=gamma)


def new_model(venv: Any, hp: dict[str, Any], seed: int, device: str = "cpu", tensorboard_log: str | None = None) -> Any:
    """A fresh SB3 ``PPO("MlpPolicy", venv)`` with the hyperparameters ``hp``."""
    from stable_baselines3 import PPO

    return PPO("MlpPolicy", venv, learning_rate=hp["learning_rate"], seed=seed, device=device, verbose=0,
               tensorboard_log=tensorboard_log,
               policy_kwargs={"log_std_init": hp["log_std_init"], "net_arch": list(hp["net_arch"])},
               **{k: hp[k] for k in PPO_ARGS})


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


# --------------------------------------------------------------------------- evaluation
def evaluate_phase(policy: Any, participant: str | Participant, decision: str,
                   env_extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """One deterministic episode of the phase's env (:func:`agents.evaluate.evaluate_policy`) as an
    evaluation-curve row (:meth:`agents.evaluate.Evaluation.curve_row`)."""
    return evaluate_policy(policy, **env_kwargs_for(participant, decision, env_extra)).curve_row()


# --------------------------------------------------------------------------- training
class TrainingMonitor:
    """Bookkeeping of one training phase, used through :meth:`callback` (an SB3 callback).

    Counts simulated running steps: training steps (``info["env_steps"]`` of a bandit pull, else 1
    per env step) in ``steps_done`` (absolute: a warm start or resume starts above 0) and the
    deterministic evaluation runs in ``eval_steps``; their sum is the phase's cost (:meth:`cost`).
    Evaluates every ``eval_freq`` steps of cost (``curve``: one dict per evaluation with
    ``env_steps``, ``eval_steps``, ``cost_steps``, ``wall_s`` and :func:`evaluate_phase`'s result),
    keeps the best evaluation (``best``, by ``window_reward``; ``save_best()`` is called on each new
    best), calls ``checkpoint()`` after each evaluation and shows a tqdm progress bar. Stops SB3's
    ``learn`` before the cost could pass ``stop_at``: when cost + the largest vec-step seen + the
    longest evaluation seen would exceed it, so the phase, its final evaluation included, stays
    within budget. The learning rate is ``lr0 (1 - progress)^lr_power`` (floored at
    ``lr0 lr_final_fraction``) with progress = (cost - lr_from) / (lr_to - lr_from).
    """

    def __init__(self, evaluate: Callable[[], dict[str, Any]], lr0: float, lr_final_fraction: float,
                 lr_from: int, lr_to: int, stop_at: int, eval_freq: int, start_steps: int = 0,
                 checkpoint: Callable[[], None] | None = None, progress: bool = True, desc: str = "ppo",
                 curve: list[dict[str, Any]] | None = None, wall_before: float = 0.0, lr_power: float = 1.0):
        self.evaluate = evaluate
        self.lr_power = float(lr_power)
        self.lr0, self.lr_final_fraction = float(lr0), float(lr_final_fraction)
        self.lr_from, self.lr_to = int(lr_from), int(lr_to)
        self.stop_at = int(stop_at)
        self.eval_freq = int(eval_freq)
        self.steps_done = int(start_steps)
        self.checkpoint = checkpoint
        self.progress = progress
        self.desc = desc
        self.curve = curve if curve is not None else []
        self.wall_before = float(wall_before)
        self.t0 = time.perf_counter()
        self.eval_steps = int(self.curve[-1]["eval_steps"]) if self.curve else 0
        self.max_vec_steps = 0
        self.eval_reserve = max([int(r["steps"]) for r in self.curve], default=200)
        self.save_best: Callable[[], None] | None = None
        self.best = max(self.curve, key=lambda r: r["window_reward"]) if self.curve else None
        self._next_eval = self._after(self.cost())

    def _after(self, steps: int) -> int | None:
        return (steps // self.eval_freq + 1) * self.eval_freq if self.eval_freq > 0 else None

    def lr_now(self) -> float:
        frac = min(max((self.cost() - self.lr_from) / max(self.lr_to - self.lr_from, 1), 0.0), 1.0)
        return self.lr0 * max((1.0 - frac) ** self.lr_power, self.lr_final_fraction)

    def wall_s(self) -> float:
        return self.wall_before + time.perf_counter() - self.t0

    def must_stop(self) -> bool:
        """Would one more vec-step and a final evaluation take the cost past ``stop_at``?"""
        return self.cost() + self.max_vec_steps + self.eval_reserve > self.stop_at

    def cost(self) -> int:
        """Simulated steps so far: training plus the evaluation runs (they select the best model)."""
        return self.steps_done + self.eval_steps

    def record_eval(self) -> dict[str, Any]:
        """Evaluate; keep the model if it scores best so far (``window_reward``); checkpoint."""
        if self.curve and self.curve[-1]["env_steps"] == self.steps_done:
            return self.curve[-1]  # already evaluated at this point
        res = self.evaluate()
        self.eval_steps += int(res["steps"])
        self.eval_reserve = max(self.eval_reserve, int(res["steps"]))
        row = {"env_steps": self.steps_done, "eval_steps": self.eval_steps, "cost_steps": self.cost(),
               "wall_s": round(self.wall_s(), 3), **res}
        self.curve.append(row)
        if self.best is None or row["window_reward"] > self.best["window_reward"]:
            self.best = row
            if self.save_best is not None:
                self.save_best()
        if self.checkpoint is not None:
            self.checkpoint()
        return row

    def callback(self) -> Any:
        from stable_baselines3.common.callbacks import BaseCallback
        from stable_baselines3.common.utils import ConstantSchedule, FloatSchedule

        mon = self

        class _Monitor(BaseCallback):
            bar: Any = None

            def _set_lr(self) -> None:
                self.model.lr_schedule = FloatSchedule(ConstantSchedule(mon.lr_now()))

            def _on_training_start(self) -> None:
                if mon.progress:
                    from tqdm import tqdm

                    self.bar = tqdm(total=mon.stop_at, initial=min(mon.cost(), mon.stop_at), unit="step",
                                    unit_scale=True, desc=mon.desc, dynamic_ncols=True, mininterval=0.5)
                self._set_lr()

            def _on_step(self) -> bool:
                n = sum(int(info.get("env_steps", 1)) for info in self.locals["infos"])
                mon.steps_done += n
                mon.max_vec_steps = max(mon.max_vec_steps, n)
                if mon._next_eval is not None and mon.cost() >= mon._next_eval and not mon.must_stop():
                    row = mon.record_eval()
                    mon._next_eval = mon._after(mon.cost())
                    if self.bar is not None and row["status"] == "ok":
                        self.bar.set_postfix_str(f"stride {row['stride_error_m'] * 1e3:+.2f} mm, "
                                                 f"cadence {row['cadence_error_hz']:+.4f}/s", refresh=False)
                if self.bar is not None:
                    self.bar.update(max(0, min(mon.cost(), mon.stop_at) - self.bar.n))
                return not mon.must_stop()

            def _on_rollout_end(self) -> None:
                self._set_lr()

            def _on_training_end(self) -> None:
                if self.bar is not None:
                    self.bar.close()

        return _Monitor()


def write_json_atomic(path: Path, obj: Any) -> None:
    """Write JSON to a temporary name, then rename (a reader never sees half a file)."""
    tmp = path.with_name(f".tmp-{path.name}.{os.getpid()}")
    tmp.write_text(json.dumps(obj, indent=1) + "\n")
    os.replace(tmp, path)


CURVE_COLUMNS = ("env_steps", "wall_s", "status", "stride_m", "cadence_hz", "speed_mps", "amplitude_mm",
                 "stride_error_m", "cadence_error_hz", "amplitude_error_mm", "meets_target", "return", "e_ref_j")


def write_curve(out_dir: Path, curve: list[dict[str, Any]]) -> None:
    """The evaluation curve as ``evaluations.json`` (every field) and ``evaluations.csv``."""
    write_json_atomic(out_dir / "evaluations.json", curve)
    lines = [",".join(CURVE_COLUMNS + ("w_k", "w_theta", "w_f"))]
    for row in curve:
        vals = [row.get(c) for c in CURVE_COLUMNS] + list(row.get("weights", [None] * 3))
        lines.append(",".join("" if v is None else (f"{v:.9g}" if isinstance(v, float) else str(v)) for v in vals))
    tmp = out_dir / f".tmp-evaluations.csv.{os.getpid()}"
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, out_dir / "evaluations.csv")


def save_checkpoint(out_dir: Path, model: Any, venv: Any, mon: TrainingMonitor, extra: dict[str, Any]) -> None:
    """``model.zip``, ``vecnormalize.pkl``, the curve, then ``progress.json`` (last: it is what a
    resume trusts, and it is written only after the files it describes)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    model.save(str(out_dir / ".tmp-model"))
    os.replace(out_dir / ".tmp-model.zip", out_dir / "model.zip")
    venv.save(str(out_dir / ".tmp-vecnormalize.pkl"))
    os.replace(out_dir / ".tmp-vecnormalize.pkl", out_dir / "vecnormalize.pkl")
    write_curve(out_dir, mon.curve)
    write_json_atomic(out_dir / "progress.json",
                      {**extra, "env_steps": mon.steps_done, "wall_s": round(mon.wall_s(), 3)})


def first_met(curve: list[dict[str, Any]]) -> int | None:
    """Cost (training + evaluation steps) at the first evaluation that met the target (``None``
    if none did)."""
    for row in curve:
        if row.get("meets_target"):
            return int(row["cost_steps"])
    return None


def load_progress(out_dir: Path) -> dict[str, Any] | None:
    path = out_dir / "progress.json"
    return json.loads(path.read_text()) if path.is_file() else None


def _phase(name: str, participant: Participant, decision: str, out_dir: Path, seed: int, hp: dict[str, Any],
           start_steps: int, stop_points: list[int], lr_span: tuple[int, int], eval_freq: int, device: str,
           tensorboard_log: str | None, progress: bool, init_action: np.ndarray | None,
           on_stop: Callable[[int, Any, Any], None] | None = None) -> dict[str, Any]:
    """Train (or resume) one phase in ``out_dir`` up to each of ``stop_points`` in turn; returns
    the phase's record (final evaluation, curve, cost, wall time)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    venv = make_train_env(participant, decision, hp["n_envs"], seed, hp)
    prog = load_progress(out_dir)
    if prog is not None and (out_dir / "model.zip").is_file():
        venv = VecNormalize.load(str(out_dir / "vecnormalize.pkl"), venv.venv)
        venv.training = True
        model = PPO.load(str(out_dir / "model.zip"), env=venv, device=device, tensorboard_log=tensorboard_log)
        curve = json.loads((out_dir / "evaluations.json").read_text())
        steps, wall_before, done = int(prog["env_steps"]), float(prog["wall_s"]), bool(prog.get("done"))
    else:
        model = new_model(venv, hp, seed, device, tensorboard_log)
        if init_action is not None:
            warm_start_constant(model, init_action)
        curve, steps, wall_before, done = [], int(start_steps), 0.0, False

    def evaluate() -> dict[str, Any]:
        return evaluate_phase(NormalizedPolicy(model, venv), participant, decision)

    state = {"phase": name, "decision": decision, "seed": seed, "start_steps": int(start_steps), "done": False}
    mon = TrainingMonitor(evaluate, hp["learning_rate"], hp["lr_final_fraction"], lr_span[0], lr_span[1],
                          stop_points[-1], eval_freq, steps, None, progress, f"{name} {participant.name}", curve,
                          wall_before, hp.get("lr_power", 1.0))
    mon.checkpoint = lambda: save_checkpoint(out_dir, model, venv, mon, state)

    def save_best() -> None:
        model.save(str(out_dir / ".tmp-best_model"))
        os.replace(out_dir / ".tmp-best_model.zip", out_dir / "best_model.zip")
        venv.save(str(out_dir / ".tmp-best_vecnormalize.pkl"))
        os.replace(out_dir / ".tmp-best_vecnormalize.pkl", out_dir / "best_vecnormalize.pkl")

    out_dir.mkdir(parents=True, exist_ok=True)
    mon.save_best = save_best
    if not done:
        for stop in stop_points:
            mon.stop_at = stop
            if not mon.must_stop():
                model.learn(total_timesteps=10**12, callback=mon.callback(), reset_num_timesteps=False,
                            tb_log_name=name)
            mon.record_eval()  # (skipped if this point is already evaluated)
            if on_stop is not None:
                on_stop(stop, model, mon)
        state["done"] = True
        save_checkpoint(out_dir, model, venv, mon, state)
    venv.close()
    assert mon.best is not None
    return {"final": mon.best, "last": mon.curve[-1], "curve": mon.curve, "strides_simulated": int(mon.cost()),
            "training_steps": int(mon.steps_done), "evaluation_steps": int(mon.eval_steps),
            "strides_to_target": first_met(mon.curve), "wall_s": round(mon.wall_s(), 3),
            "start_steps": int(start_steps), "dir": str(out_dir)}


def train_ppo(participant: str | Participant, run_dir: str | Path, seed: int = 0, timesteps: int = 500_000,
              step_fraction: float = 0.2, decision: str = "both", eval_freq: int = 25_000, device: str = "cpu",
              tensorboard: bool = False, progress: bool = True,
              hyperparams: dict[str, dict[str, Any]] | None = None, torch_threads: int | None = 1
              ) -> dict[str, dict[str, Any]]:
    """Train the PPO rows of the comparison; returns ``{"ppo_episode": record, "ppo_step": record}``
    (only the trained ones). Each phase lives in ``run_dir/<row>/`` and resumes from its last
    checkpoint if one is there.

    * ``decision="both"`` (default): the episode policy (bandit) trains until its cost reaches
      ``timesteps`` simulated steps; at ``(1 - step_fraction) timesteps`` its best constant
      strategy so far is copied, and the step policy starts from it (:func:`warm_start_constant`)
      and trains for the rest. Each row costs at most ``timesteps`` steps, its evaluation runs
      included (the step row's count includes the episode phase up to the copy).
    * ``decision="episode"``: the bandit alone; ``decision="step"``: the step policy alone, from
      the neutral constant action (weights 1, E_ref = E_min + 150 J), for ``timesteps`` steps.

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
    out: dict[str, dict[str, Any]] = {}
    T = int(timesteps)
    warm_steps = int(round(T * (1.0 - step_fraction))) if decision == "both" else 0
    snapshot_path = run_dir / "ppo_episode" / "snapshot.json"

    def snapshot(stop: int, model: Any, mon: TrainingMonitor) -> None:
        # the best constant strategy evaluated so far (its held action) seeds the step policy
        if stop == warm_steps and not snapshot_path.is_file():
            assert mon.best is not None
            act = strategy_to_action(mon.best["weights"], mon.best["e_ref_j"], p.e_min_j)
            write_json_atomic(snapshot_path, {"env_steps": mon.cost(), "wall_s": round(mon.wall_s(), 3),
                                              "action": np.clip(act, -1.0, 1.0).tolist(), "evaluation": mon.best})

    if decision in ("both", "episode"):
        stops = [warm_steps, T] if decision == "both" else [T]
        out["ppo_episode"] = _phase("ppo_episode", p, "episode", run_dir / "ppo_episode", seed, hps["episode"], 0,
                                    stops, (0, T), eval_freq, device, tb, progress, None, snapshot)
    if decision in ("both", "step"):
        if decision == "both":
            snap = json.loads(snapshot_path.read_text())
            init, start = np.asarray(snap["action"]), int(snap["env_steps"])
            out["ppo_episode"]["snapshot"] = snap
        else:
            init, start = np.zeros(4), 0
        rec = _phase("ppo_step", p, "step", run_dir / "ppo_step", seed, hps["step"], start, [T], (start, T),
                     eval_freq, device, tb, progress, init)
        rec["warm_start"] = None
        if decision == "both":  # the step row's cost includes the episode phase up to the copy
            rec["warm_start"] = {"from": "ppo_episode", "env_steps": start, "wall_s": float(snap["wall_s"]),
                                 "action": [float(x) for x in init]}
            rec["wall_s"] = round(rec["wall_s"] + float(snap["wall_s"]), 3)
        out["ppo_step"] = rec
    return out
