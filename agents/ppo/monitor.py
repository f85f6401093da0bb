"""Bookkeeping of a PPO phase: its cost in simulated steps and budget, the learning-rate
schedule, the evaluation curve, the best model, when to checkpoint (an SB3 callback). The
checkpoint files themselves are :mod:`agents.ppo.checkpoint`'s."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from slip_env.files import write_together


@dataclass(frozen=True)
class LRSchedule:
    """The learning rate of a phase, in simulated steps: ``lr0 (1 - progress)^power``, floored at
    ``lr0 final_fraction``, with progress = (cost - from_steps) / (to_steps - from_steps) in [0, 1]."""

    lr0: float
    from_steps: int
    to_steps: int
    power: float = 1.0
    final_fraction: float = 0.0

    def rate(self, cost: int) -> float:
        frac = min(max((cost - self.from_steps) / max(self.to_steps - self.from_steps, 1), 0.0), 1.0)
        return self.lr0 * max((1.0 - frac) ** self.power, self.final_fraction)


class TrainingMonitor:
    """Bookkeeping of one training phase, used through :meth:`callback` (an SB3 callback).

    Counts simulated running steps: training steps (``info["env_steps"]`` of a bandit pull, else 1
    per env step) in ``steps_done`` (absolute: a warm start or resume starts above 0) and the
    deterministic evaluation runs in ``eval_steps``; their sum is the phase's cost (:meth:`cost`).
    Evaluates every ``eval_freq`` steps of cost (``curve``: one dict per evaluation with
    ``env_steps``, ``eval_steps``, ``cost_steps``, ``wall_s`` and :func:`evaluate_phase`'s result),
    keeps the best evaluation (``best``, by ``window_reward``; ``save_best()`` is called on each new
    best), calls ``checkpoint()`` at the first rollout boundary after each evaluation (before the
    next rollout starts: there SB3's whole state can be saved and resumed exactly; evaluations stay
    where the cost says, inside a rollout) and shows a tqdm progress bar. :meth:`state` and
    :meth:`restore` save and restore all of it (a resumed phase continues exactly). Stops SB3's
    ``learn`` before the cost could pass ``stop_at``: when cost + the largest vec-step seen + the
    longest evaluation seen would exceed it, so the phase, its final evaluation included, stays
    within budget. The learning rate follows ``schedule`` (:class:`LRSchedule`) in the phase's cost.
    """

    def __init__(self, *, evaluate: Callable[[], dict[str, Any]], schedule: LRSchedule, stop_at: int,
                 eval_freq: int, start_steps: int = 0, checkpoint: Callable[[], None] | None = None,
                 progress: bool = True, desc: str = "ppo", curve: list[dict[str, Any]] | None = None,
                 wall_before: float = 0.0):
        self.evaluate = evaluate
        self.schedule = schedule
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
        self.checkpoint_due = False

    # ------------------------------------------------------------------ state
    def state(self) -> dict[str, Any]:
        """Everything that decides what the phase does next, JSON-ready: the counters, the
        largest vec-step and evaluation seen, the next evaluation point, the wall time so far,
        the curve and the index of the best row in it."""
        best = next((i for i, r in enumerate(self.curve) if r is self.best), None)
        return {"steps_done": self.steps_done, "eval_steps": self.eval_steps, "max_vec_steps": self.max_vec_steps,
                "eval_reserve": self.eval_reserve, "next_eval": self._next_eval, "wall_s": round(self.wall_s(), 3),
                "curve": self.curve, "best_index": best}

    def restore(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`state`'s output (the wall clock goes on from its ``wall_s``)."""
        self.curve = list(state["curve"])
        self.steps_done, self.eval_steps = int(state["steps_done"]), int(state["eval_steps"])
        self.max_vec_steps, self.eval_reserve = int(state["max_vec_steps"]), int(state["eval_reserve"])
        self._next_eval = None if state["next_eval"] is None else int(state["next_eval"])
        best = state["best_index"]
        self.best = None if best is None else self.curve[int(best)]
        self.wall_before, self.t0 = float(state["wall_s"]), time.perf_counter()
        self.checkpoint_due = False

    @staticmethod
    def legacy_state(curve: list[dict[str, Any]], steps_done: int, wall_s: float) -> dict[str, Any]:
        """:meth:`state` of a finished phase known only by its curve (older checkpoints)."""
        best = max(range(len(curve)), key=lambda i: curve[i]["window_reward"]) if curve else None
        return {"steps_done": steps_done, "eval_steps": int(curve[-1]["eval_steps"]) if curve else 0,
                "max_vec_steps": 0, "eval_reserve": max([int(r["steps"]) for r in curve], default=200),
                "next_eval": None, "wall_s": wall_s, "curve": curve, "best_index": best}

    def _after(self, steps: int) -> int | None:
        return (steps // self.eval_freq + 1) * self.eval_freq if self.eval_freq > 0 else None

    def lr_now(self) -> float:
        return self.schedule.rate(self.cost())

    def wall_s(self) -> float:
        return self.wall_before + time.perf_counter() - self.t0

    def must_stop(self) -> bool:
        """Would one more vec-step and a final evaluation take the cost past ``stop_at``?"""
        return self.cost() + self.max_vec_steps + self.eval_reserve > self.stop_at

    def cost(self) -> int:
        """Simulated steps so far: training plus the evaluation runs (they select the best model)."""
        return self.steps_done + self.eval_steps

    def record_eval(self) -> dict[str, Any]:
        """Evaluate; keep the model if it scores best so far (``window_reward``); a checkpoint is
        then due (:meth:`checkpoint_if_due`)."""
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
        self.checkpoint_due = True
        return row

    def checkpoint_if_due(self) -> None:
        """``checkpoint()`` if an evaluation happened since the last one (called at rollout
        boundaries)."""
        if self.checkpoint_due and self.checkpoint is not None:
            self.checkpoint()
        self.checkpoint_due = False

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
                        self.bar.set_postfix_str(progress_text(row), refresh=False)
                if self.bar is not None:
                    self.bar.update(max(0, min(mon.cost(), mon.stop_at) - self.bar.n))
                return not mon.must_stop()

            def _on_rollout_start(self) -> None:
                mon.checkpoint_if_due()

            def _on_rollout_end(self) -> None:
                self._set_lr()

            def _on_training_end(self) -> None:
                if self.bar is not None:
                    self.bar.close()

        return _Monitor()


def progress_text(row: dict[str, Any]) -> str:
    """The progress bar's summary of an evaluation row: a single runner's stride and cadence
    errors, or a validation set's met share and median |stride error| (the generalist's rows,
    :func:`agents.generalist.validation_row`, carry no cadence error)."""
    if "success_rate" in row:
        return (f"met {row['success_rate']:.0%}, falls {row['falls']}, "
                f"median |stride error| {row['stride_error_m'] * 1e3:.2f} mm")
    return f"stride {row['stride_error_m'] * 1e3:+.2f} mm, cadence {row['cadence_error_hz']:+.4f}/s"


CURVE_COLUMNS = ("env_steps", "wall_s", "status", "stride_m", "cadence_hz", "speed_mps", "amplitude_mm",
                 "stride_error_m", "cadence_error_hz", "amplitude_error_mm", "meets_target", "return", "e_ref_j")


def curve_files(out_dir: Path, curve: list[dict[str, Any]]) -> list[tuple[Path, str]]:
    """The evaluation curve as ``evaluations.json`` (every field) and ``evaluations.csv``, as
    :func:`slip_env.files.write_together` items."""
    lines = [",".join(CURVE_COLUMNS + ("w_k", "w_theta", "w_f"))]
    for row in curve:
        vals = [row.get(c) for c in CURVE_COLUMNS] + list(row.get("weights", [None] * 3))
        lines.append(",".join("" if v is None else (f"{v:.9g}" if isinstance(v, float) else str(v)) for v in vals))
    return [(out_dir / "evaluations.json", json.dumps(curve, indent=1) + "\n"),
            (out_dir / "evaluations.csv", "\n".join(lines) + "\n")]


def write_curve(out_dir: Path, curve: list[dict[str, Any]]) -> None:
    """Write :func:`curve_files` (together)."""
    write_together(curve_files(out_dir, curve))


def first_met(curve: list[dict[str, Any]]) -> int | None:
    """Cost (training + evaluation steps) at the first evaluation that met the target (``None``
    if none did)."""
    for row in curve:
        if row.get("meets_target"):
            return int(row["cost_steps"])
    return None
