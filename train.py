"""Tune a SlipRun runner with PPO and compare it with the paper's grid search and with CMA-ES.

    python train.py --participant P3                   # defaults: ~1-2 minutes on 2 cores
    python train.py --participant P1 --seed 2 --json p1.json
    python train.py --resume logs/ppo/SlipRun-v0_P3_1  # continue an interrupted run

Kitagawa et al. (Appl. Sci. 2025, 15(6), 3221) tune the motion-tactics weights of each runner by
an exhaustive grid (section 3.2.3) and name automatic tuning as future work. This script trains
PPO (Stable-Baselines3) on ``SlipRun-v0`` to do that tuning and ends with one comparison table
(printed, ``comparison.json``, ``comparison.png``) of six rows against the experimental means of
Table 5: ``base`` (weights 1, Table 4 E_ref), ``paper_table4`` (Table 4), ``grid`` (the full paper
grid's best if one is stored in ``--grid-dir``, else a coarse grid run here), ``cmaes`` (what a
practitioner would use instead), ``ppo_step`` and ``ppo_episode``.

Readable top to bottom (CleanRL style): every setting is a field of :class:`Args` (one per command
line option); PPO's hyperparameters are in one documented table, ``agents.ppo.HYPERPARAMS``, and
are copied into the run's ``config.json``. Everything lands in
``<log-folder>/ppo/SlipRun-v0_<participant>_<n>/`` (RL Zoo's layout, n = 1, 2, ...):

    config.json                     resolved settings (arguments, hyperparameters, env arguments)
    ppo_episode/, ppo_step/         model.zip, vecnormalize.pkl, evaluations.csv/.json (the
                                    evaluation curve), progress.json (checkpoint state)
    rows/<method>.json              each finished comparison row (a resumed run skips them)
    comparison.json, comparison.txt, comparison.png

Every phase checkpoints as it goes: ``--resume DIR`` continues where it stopped, with the settings
saved in DIR/config.json, and recomputes nothing that finished.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

ENV_ID = "SlipRun-v0"


@dataclass
class Args:
    """All settings of a run (command line option in brackets)."""

    participant: str = "P3"
    """runner: P1..P4 or a participant TOML file (--participant)"""
    timesteps: int = 500_000
    """PPO budget per PPO row in simulated running steps (= env steps), evaluations included (--timesteps)"""
    seed: int = 0
    """seed of PPO, its envs and CMA-ES (--seed)"""
    n_envs: int = 8
    """parallel envs of each PPO phase (--n-envs)"""
    decision: str = "both"
    """PPO rows to train: both (episode, then step warm-started from it), step or episode (--decision)"""
    step_fraction: float = 0.2
    """with --decision both: the share of --timesteps spent on the step phase (--step-fraction)"""
    eval_freq: int = 25_000
    """deterministic evaluation (and checkpoint) every this many simulated steps; 0 = only at the end"""
    log_folder: str = "logs"
    """root of the run directories (--log-folder)"""
    tensorboard: bool = False
    """also log to <run>/tensorboard (needs the tensorboard package) (--tensorboard)"""
    resume: str | None = None
    """continue the run in this directory (--resume)"""
    device: str = "cpu"
    """PyTorch device (--device)"""
    json: str | None = None
    """also write the comparison JSON here (--json)"""
    grid_dir: str = "grid_out"
    """where agents.grid stores grids; a finished full grid of the participant here is used (--grid-dir)"""
    coarse_w_step: float = 0.5
    """weight step of the coarse grid run when no full grid is stored (--coarse-w-step)"""
    coarse_e_step: float = 1.0
    """E_ref step (J) of that coarse grid (--coarse-e-step)"""
    grid_workers: int | None = None
    """worker processes of the coarse grid (default: all cores) (--grid-workers)"""
    cmaes_evals: int = 1200
    """CMA-ES budget in 60 s runs (--cmaes-evals)"""
    progress: bool = True
    """progress bars (--no-progress turns them off)"""
    hyperparams: dict[str, dict[str, Any]] = field(default_factory=dict)
    """resolved PPO hyperparameters (filled from agents.ppo.HYPERPARAMS)"""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """SlipRunEnv arguments used for PPO (filled from agents.ppo.ENV_KWARGS)"""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def parse_args(argv: Sequence[str] | None = None) -> Args:
    """Command line -> validated :class:`Args` (a bad value exits 2 with a one-line error)."""
    d = Args()
    ap = _Parser(prog="train.py", description=__doc__.split("\n\n")[0] if __doc__ else None,
                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--participant", default=d.participant, help="P1..P4 or a participant TOML file")
    ap.add_argument("--timesteps", type=int, default=d.timesteps,
                    help="budget of each PPO row in simulated running steps, evaluation runs included")
    ap.add_argument("--seed", type=int, default=d.seed, help="seed of PPO, its envs and CMA-ES")
    ap.add_argument("--n-envs", type=int, default=d.n_envs, help="parallel envs of each PPO phase")
    ap.add_argument("--decision", choices=("both", "step", "episode"), default=d.decision,
                    help="PPO rows: both (episode, then step warm-started from it), or one of them alone")
    ap.add_argument("--step-fraction", type=float, default=d.step_fraction,
                    help="with --decision both: share of --timesteps spent on the step phase")
    ap.add_argument("--eval-freq", type=int, default=d.eval_freq,
                    help="evaluate and checkpoint every this many simulated steps (0: only at the end)")
    ap.add_argument("--log-folder", default=d.log_folder, help="runs go to <log-folder>/ppo/SlipRun-v0_<P>_<n>/")
    ap.add_argument("--tensorboard", action="store_true", help="also log to <run>/tensorboard (needs tensorboard)")
    ap.add_argument("--resume", default=None, metavar="PATH",
                    help="continue the run in this directory with its saved settings")
    ap.add_argument("--device", default=d.device, help="PyTorch device")
    ap.add_argument("--json", default=None, metavar="FILE", help="also write the comparison JSON here")
    ap.add_argument("--grid-dir", default=d.grid_dir,
                    help="agents.grid's store; a finished full grid of the participant there is used")
    ap.add_argument("--coarse-w-step", type=float, default=d.coarse_w_step,
                    help="weight step of the coarse grid run when no full grid is stored")
    ap.add_argument("--coarse-e-step", type=float, default=d.coarse_e_step, help="its E_ref step (J)")
    ap.add_argument("--grid-workers", type=int, default=None, help="coarse grid workers (None: all cores)")
    ap.add_argument("--cmaes-evals", type=int, default=d.cmaes_evals, help="CMA-ES budget in 60 s runs")
    ap.add_argument("--no-progress", action="store_true", help="no progress bars")
    ns = ap.parse_args(argv)
    if ns.resume is not None:
        cfg = Path(ns.resume) / "config.json"
        if not cfg.is_file():
            ap.error(f"--resume: {ns.resume!r} is not a run directory (no config.json)")
        saved = json.loads(cfg.read_text())["args"]
        args = Args(**{k: v for k, v in saved.items() if k in {f.name for f in dataclasses.fields(Args)}})
        args.resume, args.json, args.progress = ns.resume, ns.json, not ns.no_progress
        return args
    args = Args(participant=ns.participant, timesteps=ns.timesteps, seed=ns.seed, n_envs=ns.n_envs,
                decision=ns.decision, step_fraction=ns.step_fraction, eval_freq=ns.eval_freq,
                log_folder=ns.log_folder, tensorboard=ns.tensorboard, device=ns.device, json=ns.json,
                grid_dir=ns.grid_dir, coarse_w_step=ns.coarse_w_step, coarse_e_step=ns.coarse_e_step,
                grid_workers=ns.grid_workers, cmaes_evals=ns.cmaes_evals, progress=not ns.no_progress)
    try:
        validate(args)
    except ValueError as e:
        ap.error(str(e))
    return args


def validate(args: Args) -> None:
    """ValueError naming the first bad setting and its allowed range."""
    from slip_env.model.participants import get_participant

    get_participant(args.participant)
    if args.timesteps < 1:
        raise ValueError(f"--timesteps must be >= 1, got {args.timesteps}")
    if args.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {args.seed}")
    if not 1 <= args.n_envs <= 1024:
        raise ValueError(f"--n-envs must be in [1, 1024], got {args.n_envs}")
    if not 0.0 < args.step_fraction < 1.0:
        raise ValueError(f"--step-fraction must be in (0, 1), got {args.step_fraction}")
    if args.eval_freq < 0:
        raise ValueError(f"--eval-freq must be >= 0 (0 = only at the end), got {args.eval_freq}")
    if not 0.0 < args.coarse_w_step <= 2.0:
        raise ValueError(f"--coarse-w-step must be in (0, 2], got {args.coarse_w_step}")
    if not args.coarse_e_step > 0.0:
        raise ValueError(f"--coarse-e-step must be > 0, got {args.coarse_e_step}")
    if args.grid_workers is not None and args.grid_workers < 1:
        raise ValueError(f"--grid-workers must be >= 1, got {args.grid_workers}")
    if args.cmaes_evals < 8:
        raise ValueError(f"--cmaes-evals must be >= 8 (one generation), got {args.cmaes_evals}")
    import torch

    try:
        torch.device(args.device)
    except (RuntimeError, ValueError):
        raise ValueError(f"--device must be a PyTorch device such as cpu or cuda, got {args.device!r}") from None
    if args.tensorboard:
        try:
            import tensorboard  # noqa: F401
        except ImportError:
            raise ValueError("--tensorboard needs the tensorboard package (pip install tensorboard)") from None


def new_run_dir(log_folder: str, participant: str) -> Path:
    """``<log_folder>/ppo/SlipRun-v0_<participant>_<n>`` with the next free n (RL Zoo's rule)."""
    base = Path(log_folder) / "ppo"
    base.mkdir(parents=True, exist_ok=True)
    n = 1
    while True:
        d = base / f"{ENV_ID}_{participant}_{n}"
        try:
            d.mkdir()
            return d
        except FileExistsError:
            n += 1


def cached_row(run_dir: Path, method: str, compute: Any) -> dict[str, Any]:
    """The row stored in ``run_dir/rows/<method>.json``, else ``compute()`` and store it."""
    from agents.ppo import write_json_atomic

    path = run_dir / "rows" / f"{method}.json"
    if path.is_file():
        return json.loads(path.read_text())
    row = compute()
    path.parent.mkdir(exist_ok=True)
    write_json_atomic(path, row)
    return row


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    from agents import compare
    from agents.ppo import ENV_KWARGS, HYPERPARAMS
    from slip_env.model.participants import get_participant
    from slip_env.simulate import simulate

    participant = get_participant(args.participant)
    target = participant.targets()
    pname = participant.name if participant.name.isidentifier() else Path(args.participant).stem

    # ---------------------------------------------------------------- run directory and config
    if args.resume:
        run_dir = Path(args.resume)
    else:
        args.hyperparams = copy.deepcopy(HYPERPARAMS)
        for hp in args.hyperparams.values():
            hp["n_envs"] = args.n_envs
        args.env_kwargs = dict(ENV_KWARGS)
        run_dir = new_run_dir(args.log_folder, pname)
        config = {"env_id": ENV_ID, "args": dataclasses.asdict(args), "participant": participant.to_toml_dict(),
                  "target": target.as_dict(), "command": sys.argv, "started": time.strftime("%Y-%m-%dT%H:%M:%S")}
        (run_dir / "config.json").write_text(json.dumps(config, indent=2, default=str) + "\n")
    print(f"run directory: {run_dir}", flush=True)
    t_start = time.perf_counter()

    # ---------------------------------------------------------------- 1. the paper's own settings
    def constant_row(method: str, weights: Any, e_ref_j: float, note: str) -> dict[str, Any]:
        t0 = time.perf_counter()
        s = simulate(participant, weights=weights, e_ref_j=e_ref_j).summary
        return compare.row_from_summary(method, weights, e_ref_j, s, target, 0, time.perf_counter() - t0, note)

    rows = [
        cached_row(run_dir, "base", lambda: constant_row(
            "base", (1.0, 1.0, 1.0), participant.table4_e_ref_j, "weights 1 (Table 3 base gains), Table 4 E_ref")),
        cached_row(run_dir, "paper_table4", lambda: constant_row(
            "paper_table4", participant.table4_weights, participant.table4_e_ref_j,
            "Table 4 weights and E_ref (found by the paper's full grid; cost not counted here)")),
    ]

    # ---------------------------------------------------------------- 2. the grid search
    grid_plot: dict[str, Any] = {}

    def grid_row() -> dict[str, Any]:
        from agents import grid

        t0 = time.perf_counter()
        df = grid.load_grid(args.grid_dir, participant)
        if df is not None:
            kind, root = "full", grid.grid_dir(args.grid_dir, participant)
            wall = stored_grid_wall_s(root)
            note = f"full paper grid ({len(df):,} runs) loaded from {root}; wall_s = its stored compute time"
        else:
            kind, root = "coarse", grid.grid_dir(args.grid_dir, participant, args.coarse_w_step, args.coarse_e_step)
            print(f"no finished full grid for {participant.name} in {args.grid_dir}: running a coarse grid "
                  f"(w step {args.coarse_w_step:g}, E_ref step {args.coarse_e_step:g} J)", flush=True)
            df = grid.run_grid(participant, args.grid_dir, args.coarse_w_step, args.coarse_e_step,
                               workers=args.grid_workers, progress=args.progress)
            wall = time.perf_counter() - t0
            note = (f"coarse grid (w step {args.coarse_w_step:g}, E_ref step {args.coarse_e_step:g} J, "
                    f"{len(df):,} runs) run here, stored in {root}")
        best = grid.best_match(df, participant)
        s = simulate(participant, weights=best["weights"], e_ref_j=best["e_ref_j"]).summary
        row = compare.row_from_summary("grid", best["weights"], best["e_ref_j"], s, target, int(df["n_steps"].sum()),
                                       wall, note)
        row["grid_kind"], row["grid_path"] = kind, str(root)
        ok = df["status"].astype(str) == "ok"
        grid_plot.update(stride=df["stride_m"].to_numpy()[ok], cadence=df["cadence_hz"].to_numpy()[ok],
                         e_ref=df["e_ref_j"].to_numpy()[ok], label=f"{kind} grid: runs that did not fall")
        return row

    rows.append(cached_row(run_dir, "grid", grid_row))

    # ---------------------------------------------------------------- 3. CMA-ES
    def cmaes_row() -> dict[str, Any]:
        from agents.cmaes import CMAESConfig, run_cmaes

        r = run_cmaes(participant, CMAESConfig(seed=args.seed, max_evals=args.cmaes_evals))
        s = simulate(participant, weights=r.weights, e_ref_j=r.e_ref_j).summary
        (run_dir / "cmaes.json").write_text(json.dumps(r.as_dict(), indent=1) + "\n")
        return compare.row_from_summary(
            "cmaes", r.weights, r.e_ref_j, s, target, r.strides_simulated, r.wall_s,
            f"cma {r.evals} runs of 60 s from weights 1, E_min + 150 J (sigma0 0.3, stop: {r.stop_reason})",
            strides_to_target=r.strides_to_target)

    rows.append(cached_row(run_dir, "cmaes", cmaes_row))

    # ---------------------------------------------------------------- 4. PPO
    from agents.ppo import train_ppo

    ppo = train_ppo(participant, run_dir, seed=args.seed, timesteps=args.timesteps, step_fraction=args.step_fraction,
                    decision=args.decision, eval_freq=args.eval_freq, device=args.device,
                    tensorboard=args.tensorboard, progress=args.progress, hyperparams=args.hyperparams)
    for method, rec in ppo.items():
        f = rec["final"]
        picked = (f"best of {len(rec['curve'])} evaluations (at {f['cost_steps']:,} steps); cost = "
                  f"{rec['training_steps']:,} training + {rec['evaluation_steps']:,} evaluation steps")
        if method == "ppo_episode":
            note = f"PPO, decision=episode as a one-step bandit; weights, E_ref = the held action; {picked}"
        elif rec.get("warm_start"):
            note = (f"PPO, decision=step, warm-started from ppo_episode's best strategy at "
                    f"{rec['warm_start']['env_steps']:,} steps (counted); weights = steady-window mean; {picked}")
        else:
            note = f"PPO, decision=step from the neutral action; weights = steady-window mean; {picked}"
        rows.append(cached_row(run_dir, method, lambda: compare.make_row(
            method, f["weights"], f["e_ref_j"], f["stride_m"], f["cadence_hz"], f["speed_mps"], f["amplitude_mm"],
            target, rec["strides_simulated"], rec["wall_s"], status=f["status"], note=note,
            weights_range=f["weights_range"], e_ref_range_j=f["e_ref_range_j"],
            strides_to_target=rec["strides_to_target"], v_ref_mps=participant.v_ref_mps)))

    # ---------------------------------------------------------------- 5. the comparison
    methods = [r["method"] for r in rows]
    meta = {"env_id": ENV_ID, "run_dir": str(run_dir), "seed": args.seed, "timesteps": args.timesteps,
            "decision": args.decision, "methods": methods, "wall_s_total": round(time.perf_counter() - t_start, 2),
            "ppo_cost": "strides_simulated of a PPO row = its training steps + its deterministic evaluation "
                        "runs (they pick the reported model: the best by the env's steady-window reward)"}
    doc = compare.comparison_document(participant, rows, meta=meta)
    compare.write_json(doc, run_dir / "comparison.json")
    if args.json:
        compare.write_json(doc, args.json)
    table = compare.format_table(doc)
    (run_dir / "comparison.txt").write_text(table + "\n")
    grid_arrays = (grid_plot.get("stride"), grid_plot.get("cadence"), grid_plot.get("e_ref"))
    if grid_arrays[0] is None:  # resumed after the grid row: reload its runs for the figure
        grid_arrays, grid_plot["label"] = reload_grid_runs(rows, participant)
    compare.plot_comparison(doc, run_dir / "comparison.png", *grid_arrays, v_ref_mps=participant.v_ref_mps,
                            grid_label=grid_plot.get("label", "grid runs"))
    print(table)
    print(f"wrote {run_dir / 'comparison.json'}, {run_dir / 'comparison.png'}"
          + (f" and {args.json}" if args.json else "") + f" in {time.perf_counter() - t_start:.1f} s")
    return 0


def stored_grid_wall_s(root: Path) -> float:
    """Compute time of a stored grid: the wall time of the session that computed all of it
    (complete.json), else the sum of its shards' wall times divided by the workers."""
    try:
        c = json.loads((root / "complete.json").read_text())
        last = c.get("last_session", {})
        if int(last.get("shards_computed", -1)) == int(c.get("n_shards", -2)):
            return float(last["wall_s"])
    except (OSError, ValueError, KeyError):
        pass
    total, workers = 0.0, 1
    try:
        for line in (root / "log.jsonl").read_text().splitlines():
            rec = json.loads(line)
            total += float(rec.get("wall_s", 0.0))
        workers = max(int(json.loads((root / "complete.json").read_text())["last_session"].get("workers", 1)), 1)
    except (OSError, ValueError, KeyError):
        pass
    return total / workers


def reload_grid_runs(rows: list[dict[str, Any]], participant: Any) -> tuple[tuple[Any, Any, Any], str]:
    import pandas as pd

    g = next(r for r in rows if r["method"] == "grid")
    files = sorted(Path(g["grid_path"]).glob("shard-*.parquet"))
    df = pd.concat([pd.read_parquet(f, columns=["status", "stride_m", "cadence_hz", "e_ref_j"]) for f in files])
    ok = df["status"].astype(str) == "ok"
    return ((df["stride_m"].to_numpy()[ok], df["cadence_hz"].to_numpy()[ok], df["e_ref_j"].to_numpy()[ok]),
            f"{g['grid_kind']} grid: runs that did not fall")


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        print("interrupted: finished rows and PPO checkpoints are kept; continue with --resume <run directory>",
              file=sys.stderr)
        sys.exit(130)
