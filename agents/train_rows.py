"""The rows of train.py's comparison: one function per method (the paper's strategies, the grid,
CMA-ES, the online tuner, PPO), each taking the :class:`Study` every row shares and returning its
row (:mod:`agents.compare`). :mod:`agents.train` runs them in order and caches each finished row in
the run directory."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

from slip_env.files import atomic_write_json
from slip_env.measure import check_match
from slip_env.model.options import ModelOptions
from slip_env.model.participants import GaitStats, Participant

if TYPE_CHECKING:
    from .train import Args


# --------------------------------------------------------------------------- stored rows
def _json_load(path: Path, label: str) -> dict[str, Any]:
    """A JSON object read from ``path``; ValueError naming ``label`` and the file otherwise."""
    from slip_env.files import SMALL_INPUT_MAX_BYTES, read_input_json

    try:
        data = read_input_json(path, "file", SMALL_INPUT_MAX_BYTES)
    except ValueError as e:
        detail = str(e).removeprefix(f"file {str(path)!r} ").removeprefix(": ")
        raise ValueError(f"{label}: cannot read {str(path)!r} as JSON: {detail}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{label}: {str(path)!r} must hold a JSON object, got {type(data).__name__}")
    return data


def read_row(path: Path, method: str) -> dict[str, Any]:
    """A stored comparison row (``rows/<method>.json``): a JSON object of ``method`` with every key
    of :data:`agents.compare.ROW_FIELDS`; ValueError naming the file otherwise (delete it to have
    the row computed again)."""
    from agents.compare import ROW_FIELDS

    row = _json_load(path, "--resume")
    missing = [k for k in ROW_FIELDS if k not in row]
    if row.get("method") != method or missing:
        what = f"is the row of {row.get('method')!r}" if row.get("method") != method else f"lacks {', '.join(missing)}"
        raise ValueError(f"--resume: {str(path)!r} is not a {method!r} row ({what}); delete it to compute the row again")
    return row


def cached_row(run_dir: Path, method: str, compute: Callable[[], Mapping[str, Any]]) -> dict[str, Any]:
    """The row stored in ``run_dir/rows/<method>.json``, else ``compute()`` and store it."""
    path = run_dir / "rows" / f"{method}.json"
    if path.is_file():
        return read_row(path, method)
    row = dict(compute())
    path.parent.mkdir(exist_ok=True)
    atomic_write_json(path, row, indent=1)
    return row



# --------------------------------------------------------------------------- the rows
@dataclass(frozen=True)
class Study:
    """What every row of one comparison shares: the runner, its target and the settings."""

    participant: Participant
    target: GaitStats
    args: Args
    run_dir: Path

    @property
    def match(self) -> tuple[str, ...]:
        return check_match(self.args.match)

    @property
    def options(self) -> ModelOptions:
        """The model of the tuned rows: the paper's, or with the fourth tactic (``--potential-tactic``)."""
        return ModelOptions(potential_tactic=self.args.potential_tactic)


def constant_row(study: Study, method: str, weights: Sequence[float], e_ref_j: float, note: str) -> Mapping[str, Any]:
    """A row for a constant strategy of the paper (no tuning cost)."""
    from agents import compare
    from slip_env.simulate import simulate

    t0 = time.perf_counter()
    s = simulate(study.participant, weights=weights, e_ref_j=e_ref_j).summary
    return compare.row_from_summary(method, weights=weights, e_ref_j=e_ref_j, summary=s, target=study.target,
                                    strides_simulated=0, wall_s=time.perf_counter() - t0, note=note, match=study.match)


def paper_table4_note(p: Participant) -> str:
    """The ``paper_table4`` row's note: where its weights and E_ref come from."""
    from slip_env.model.participants import is_paper_participant

    if is_paper_participant(p):
        return "Table 4 weights and E_ref (found by the paper's full grid; cost not counted here)"
    return f"{p.name}'s table4_weights and table4_e_ref_j (from its participant file, not the paper's grid)"


def paper_rows(study: Study) -> list[dict[str, Any]]:
    """``base`` (weights 1, Table 4 E_ref) and ``paper_table4`` (Table 4)."""
    p = study.participant
    return [
        cached_row(study.run_dir, "base", lambda: constant_row(
            study, "base", (1.0, 1.0, 1.0), p.table4_e_ref_j, "weights 1 (Table 3 base gains), Table 4 E_ref")),
        cached_row(study.run_dir, "paper_table4", lambda: constant_row(
            study, "paper_table4", p.table4_weights, p.table4_e_ref_j, paper_table4_note(p))),
    ]


def grid_row(study: Study) -> Mapping[str, Any]:
    """The grid search's best: the stored full paper grid, else a coarse grid run here."""
    from agents import compare, grid
    from slip_env.simulate import simulate

    args, p = study.args, study.participant
    t0 = time.perf_counter()
    o = study.options
    full = grid.GridSpec.build(p, options=o)
    stored = grid.summarize_stored(args.grid_dir, full, match=study.match)  # shard by shard: never the whole grid
    if stored is not None:
        kind, root, s = "full", full.root(args.grid_dir), stored.summary()
        wall = grid.stored_wall_s(root)
        note = f"full paper grid ({s.n_runs:,} runs) loaded from {root}; wall_s = its stored compute time"
    else:
        coarse = grid.GridSpec.build(p, w_step=args.coarse_w_step, e_step=args.coarse_e_step, options=o)
        kind, root = "coarse", coarse.root(args.grid_dir)
        print(f"no finished full grid for {p.name} in {args.grid_dir}: running a coarse grid "
              f"(w step {args.coarse_w_step:g}, E_ref step {args.coarse_e_step:g} J)", flush=True)
        s = grid.run_grid(coarse, args.grid_dir, workers=args.grid_workers, progress=args.progress,
                          match=study.match).summary
        wall = time.perf_counter() - t0
        note = (f"coarse grid (w step {args.coarse_w_step:g}, E_ref step {args.coarse_e_step:g} J, "
                f"{s.n_runs:,} runs) run here, stored in {root}")
    if s.best is None:
        hint = ("" if kind == "full" else f"; start a new run with a finer grid (--coarse-w-step below "
                f"{args.coarse_w_step:g} or --coarse-e-step below {args.coarse_e_step:g})")
        raise ValueError(f"the {kind} grid in {root}: {s.best_error}{hint}")
    best = s.best
    run = simulate(p, best.strategy, options=o).summary
    if o.potential_tactic != "off":
        note += f"; four tactics (T_p on the {o.potential_tactic.replace('_', ' ')}: a w_p axis)"
    return compare.row_from_summary("grid", weights=best.weights, e_ref_j=best.e_ref_j, summary=run,
                                    target=study.target, strides_simulated=s.total_steps, wall_s=wall,
                                    note=note, grid_kind=kind, grid_path=str(root), match=study.match)


CMAES_TABLE4_SIGMA0 = 0.1
"""CMA-ES's step size from ``--cmaes-start table4`` (action units): on the identified real runner 8
(pelvis COG, docs/MODEL.md "Real runners") 0.1 meets the target, 0.05 and 0.3 do not."""


def cmaes_row(study: Study) -> Mapping[str, Any]:
    """CMA-ES over the constant weights and E_ref (``cmaes.json`` holds its whole result)."""
    from agents import compare
    import numpy as np

    from agents.cmaes import CMAESConfig, run_cmaes
    from slip_env.simulate import simulate
    from slip_env.strategy import strategy_to_action

    p, o = study.participant, study.options
    start = "weights 1, E_min + 150 J (sigma0 0.3"
    cfg = CMAESConfig(seed=study.args.seed, max_evals=study.args.cmaes_evals)
    if study.args.cmaes_start == "table4":
        a = [float(np.clip(v, -1.0, 1.0)) for v in strategy_to_action(p.table4_weights, p.table4_e_ref_j, p.e_min_j)]
        x0 = a[:3] + [0.0] * (o.n_tactics - 3) + a[3:]  # w_p = 1 with the fourth tactic
        cfg = dataclasses.replace(cfg, x0=tuple(x0), sigma0=CMAES_TABLE4_SIGMA0)
        start = f"Table 4's weights and E_ref {p.table4_e_ref_j:.2f} J (sigma0 {CMAES_TABLE4_SIGMA0:g}"
    r = run_cmaes(p, cfg, options=o, match=study.match)
    s = simulate(p, r.strategy, options=o).summary
    atomic_write_json(study.run_dir / "cmaes.json", r.as_dict(), indent=1)
    four = f"; four tactics (T_p on the {o.potential_tactic.replace('_', ' ')})" if o.potential_tactic != "off" else ""
    return compare.row_from_summary(
        "cmaes", weights=r.weights, e_ref_j=r.e_ref_j, summary=s, target=study.target,
        strides_simulated=r.strides_simulated, wall_s=r.wall_s,
        note=f"cma {r.evals} runs of 60 s from {start}, stop: {r.stop_reason}){four}",
        strides_to_target=r.strides_to_target, match=study.match)


def curve_row(study: Study, method: str, f: Mapping[str, Any], *, strides_simulated: int, wall_s: float,
              note: str, strides_to_target: int | None) -> Mapping[str, Any]:
    """A row from an evaluation run (:meth:`agents.evaluate.Evaluation.curve_row`): the steady
    window's strategy (means and ranges) and gait."""
    from agents import compare

    return compare.make_row(
        method, weights=f["weights"], e_ref_j=f["e_ref_j"], stride_m=f["stride_m"], cadence_hz=f["cadence_hz"],
        speed_mps=f["speed_mps"], amplitude_mm=f["amplitude_mm"], target=study.target,
        strides_simulated=strides_simulated, wall_s=wall_s, status=f["status"], note=note,
        weights_range=f["weights_range"], e_ref_range_j=f["e_ref_range_j"], strides_to_target=strides_to_target,
        v_ref_mps=study.participant.v_ref_mps, match=study.match)


def online_row(study: Study) -> Mapping[str, Any]:
    """The online integral tuner (:class:`agents.baseline.IntegralTuner`, its documented gain and
    start) in one deterministic SlipRun-v0 run; its cost is the steps of that run."""
    from agents.baseline import IntegralTuner
    from agents.evaluate import evaluate_policy

    t0 = time.perf_counter()
    tuner = IntegralTuner(study.participant)
    f = evaluate_policy(tuner, participant=study.participant).curve_row()
    reached = ("per-step stride never stays within 2 mm" if f["time_to_target_s"] is None
               else f"per-step stride within 2 mm from {f['time_to_target_s']:.1f} s (step {f['steps_to_target']}) on")
    note = (f"online integral tuner: weights 1, E_ref <- E_ref - {tuner.gain_j_per_m:g} J/m x stride error per step "
            f"from E_min + {tuner.start_offset_j:g} J, one 60 s run; {reached}; weights, E_ref = steady-window means")
    if study.options.potential_tactic != "off":
        note += "; three tactics (it tunes E_ref alone on SlipRun-v0)"
    return curve_row(study, "online", f, strides_simulated=int(f["steps"]), wall_s=time.perf_counter() - t0,
                     note=note, strides_to_target=f["steps_to_target"])


def step_env_extra(args: Args) -> dict[str, Any] | None:
    """ppo_step's further SlipRun-v1 arguments: the fourth tactic's options and, with the amplitude
    matched, its reward term (``w_amplitude`` 1, as the other terms); None for the defaults."""
    extra: dict[str, Any] = {}
    if args.potential_tactic != "off":
        extra["options"] = ModelOptions(potential_tactic=args.potential_tactic)
    if "amplitude" in check_match(args.match):
        extra["w_amplitude"] = 1.0
    return extra or None


def ppo_rows(study: Study) -> list[dict[str, Any]]:
    """The PPO rows (:func:`agents.ppo.train_ppo`): the best evaluation of each phase."""
    from agents.ppo import train_ppo

    args = study.args
    ppo = train_ppo(study.participant, study.run_dir, seed=args.seed, timesteps=args.timesteps,
                    decision=args.decision, eval_freq=args.eval_freq, device=args.device,
                    tensorboard=args.tensorboard, progress=args.progress, hyperparams=args.hyperparams,
                    step_env_extra=step_env_extra(args))
    rows = []
    for method, rec in ppo.items():
        f = rec.final
        picked = (f"best of {len(rec.curve)} evaluations (at {f['cost_steps']:,} steps); cost = "
                  f"{rec.training_steps:,} training + {rec.evaluation_steps:,} evaluation steps")
        if method == "ppo_episode":
            note = f"PPO on SlipRun-v0, decision=episode as a one-step bandit; weights, E_ref = the held action; {picked}"
            if study.options.potential_tactic != "off" or "amplitude" in study.match:
                note += "; three tactics, stride and cadence (SlipRun-v0's model and reward)"
        else:
            note = f"PPO from scratch on SlipRun-v1, decision=step; weights, E_ref = steady-window means; {picked}"
            extra = step_env_extra(study.args)
            if extra:
                note += "; " + ", ".join(f"{k}={v.potential_tactic if k == 'options' else v}" for k, v in extra.items())
        rows.append(cached_row(study.run_dir, method, lambda: curve_row(
            study, method, f, strides_simulated=rec.strides_simulated, wall_s=rec.wall_s, note=note,
            strides_to_target=rec.strides_to_target)))
    return rows


