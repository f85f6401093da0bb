"""Tune a SlipRun runner with PPO and compare it with the paper's grid search and with CMA-ES
(the logic of ``python train.py``).

    python train.py --participant P3                   # defaults: ~5 minutes on 2 cores
    python train.py --participant P1 --seed 2 --json p1.json
    python train.py --participant P3 --hyperparams step.n_epochs:5 episode.learning_rate:1e-3
    python train.py --resume logs/ppo/SlipRun-v1_P3_1  # continue an interrupted run
    python train.py --population                       # the generalist (agents/train_population.py)

Kitagawa et al. (Appl. Sci. 2025, 15(6), 3221) tune the motion-tactics weights of each runner by
an exhaustive grid (section 3.2.3) and name automatic tuning as future work. This script trains
PPO (Stable-Baselines3) from scratch on ``SlipRun-v1`` to do that tuning and ends with one
comparison table (printed, ``comparison.json``, ``comparison.png``) of seven rows against the
experimental means of Table 5, each with its cost in simulated running steps: ``base`` (weights 1,
Table 4 E_ref), ``paper_table4`` (Table 4), ``grid`` (the full paper grid's best if one is stored
in ``--grid-dir``, else a coarse grid run here), ``cmaes`` (CMA-ES over the constant strategy),
``online`` (the online integral tuner on E_ref, :class:`agents.baseline.IntegralTuner`: one run),
``ppo_step`` (PPO, one decision per running step, on SlipRun-v1) and ``ppo_episode`` (PPO on
SlipRun-v0's ``decision="episode"`` as a one-step bandit).

Readable top to bottom (CleanRL style): every setting is a field of :class:`Args`, which is the
command line (one flag per field, generated), its defaults and the logged config; PPO's
hyperparameters are ``agents/hyperparams/ppo.yml`` (RL Zoo's format), overridden with
``--hyperparams [phase.]key:value`` and copied into the run's ``config.json``. Everything lands in
``<log-folder>/ppo/SlipRun-v1_<participant>_<n>/`` (RL Zoo's layout, n = 1, 2, ...):

    config.json                     resolved settings (arguments, hyperparameters)
    ppo_episode/, ppo_step/         progress.json and checkpoint/ (the checkpoint: JSON, NPZ and
                                    tensors, no pickle), model.zip, vecnormalize.pkl/.npz, best_*
                                    (the reported model), evaluations.csv/.json (the curve)
    rows/<method>.json              each finished comparison row (a resumed run skips them)
    comparison.json, comparison.txt, comparison.png

Every phase checkpoints as it goes: ``--resume DIR`` continues where it stopped, with the settings
saved in DIR/config.json, recomputes nothing that finished and gives what the uninterrupted run
gives, bit for bit. It reads no pickle (:mod:`agents.ppo.checkpoint`); SB3's ``model.zip`` and
``*.pkl`` files are pickles: load them only from your own runs (docs/TUNING.md, trust boundary).
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

from agents.grid.spec import DEFAULT_E_SPAN_J, DEFAULT_E_STEP_J, DEFAULT_W_STEP, W_MAX
from slip_env.cli.args import add_flags, check_settings, flag_of, from_flags, participant_setting, setting
from slip_env.cli.common import Parser, check_output, check_output_dir, resolve_participant, run
from slip_env.files import atomic_write, atomic_write_json, check_outputs
from slip_env.model.options import POTENTIAL_TACTICS, ModelOptions
from slip_env.model.participants import Participant, get_participant, is_participant_path

from .train_rows import (CMAES_TABLE4_SIGMA0, Study, _json_load, cached_row, cmaes_row,  # noqa: F401 (re-exported)
                         grid_row, online_row, paper_rows, paper_table4_note, ppo_rows, read_row, step_env_extra)

MATCH_CHOICES = ("stride,cadence", "stride,cadence,amplitude")
"""``--match``: Table 5's stride and cadence, or the amplitude too (docs/MODEL.md, "The fourth tactic")."""

ENV_ID = "SlipRun-v1"
"""The env of the main PPO row (``ppo_step``); run directories are named after it."""
LABEL = "train.py: "
"""Prefix of the error line (``train.py: error: ...``)."""


@dataclass
class Args:
    """All settings of a run: the command line (one flag each), its defaults, and the logged config."""

    participant: str = participant_setting("P3")
    timesteps: int | None = setting(None, "PPO budget per PPO row in simulated running steps (= env steps), "
                                             "evaluations included (none: each row's n_timesteps in the "
                                             "hyperparameters: 1,000,000 for SlipRun-v1, 500,000 for the bandit)",
                                    low=1)
    seed: int = setting(0, "seed of PPO, its envs and CMA-ES", low=0)
    n_envs: int | None = setting(None, "parallel envs of each PPO phase (none: the hyperparameters' n_envs)",
                                 low=1, high=1024)
    decision: str = setting("both", "PPO rows to train, each from scratch: both, step (ppo_step, SlipRun-v1) or "
                                    "episode (ppo_episode, SlipRun-v0's bandit)", choices=("both", "step", "episode"))
    eval_freq: int = setting(25_000, "deterministic evaluation (and checkpoint) every this many simulated steps; "
                                     "0 = only at the end", low=0)
    log_folder: str = setting("logs", "runs go to <log-folder>/ppo/SlipRun-v1_<P>_<n>/")
    tensorboard: bool = setting(False, "also log to <run>/tensorboard (needs the tensorboard package)")
    resume: str | None = setting(None, "continue the run in this directory with its saved settings", metavar="PATH")
    device: str = setting("cpu", "PyTorch device")
    json: str | None = setting(None, "also write the comparison JSON here", metavar="FILE")
    grid_dir: str = setting("grid_out", "agents.grid's store; a finished full grid of the participant there is used")
    coarse_w_step: float = setting(0.5, f"weight step of the coarse grid run when no full grid is stored, "
                                        f"[{DEFAULT_W_STEP:g}, {W_MAX:g}] (no finer than the paper's grid)",
                                   low=DEFAULT_W_STEP, high=W_MAX)
    coarse_e_step: float = setting(1.0, f"E_ref step (J) of that coarse grid, [{DEFAULT_E_STEP_J:g}, "
                                        f"{DEFAULT_E_SPAN_J:g}] (the paper's step to its whole E_ref span)",
                                   low=DEFAULT_E_STEP_J, high=DEFAULT_E_SPAN_J)
    grid_workers: int | None = setting(None, "workers (numba threads) of the coarse grid (none: all cores)", low=1)
    cmaes_evals: int = setting(1200, "CMA-ES budget in 60 s runs (at least one generation, 8)", low=8)
    cmaes_start: str = setting("middle", "CMA-ES start: middle (weights 1, E_min + 150 J, sigma0 0.3: no knowledge of "
                                         "the runner's strategy) or table4 (the participant's Table 4 weights and "
                                         "E_ref, sigma0 0.1: for an identified runner, weights 1 and the measured "
                                         "flight energy)", choices=("middle", "table4"))
    match: str = setting("stride,cadence", "what the rows match and the target checks: stride,cadence (Table 5's "
                                           "criterion) or stride,cadence,amplitude (the amplitude too, within 2 mm)",
                         choices=MATCH_CHOICES)
    potential_tactic: str = setting("off", "the fourth tactic (docs/MODEL.md, 'The fourth tactic'): off, or the "
                                           "actuator of T_p; CMA-ES, the coarse grid and ppo_step then tune w_p too",
                                    choices=POTENTIAL_TACTICS)
    progress: bool = setting(True, "progress bars", negate="--no-progress")
    hyperparam_overrides: tuple[str, ...] = setting((), "override PPO hyperparameters: [episode.|step.]key:value ...",
                                                    flag="--hyperparams", nargs="+", metavar="KEY:VALUE")
    hyperparams: dict[str, dict[str, Any]] = setting(default_factory=dict, cli=False,
                                                     help="resolved PPO hyperparameters (agents/hyperparams/ppo.yml "
                                                          "with the overrides)")

    def __post_init__(self) -> None:
        check_settings(self, label=flag_of)


def parse_args(argv: Sequence[str] | None = None) -> Args:
    """Command line -> validated :class:`Args` (a bad value exits 2 with one line, before any work)."""
    return run(LABEL, lambda: _parse(argv))  # type: ignore[return-value]


def _parse(argv: Sequence[str] | None) -> Args:
    ap = Parser(prog="train.py", description=__doc__.split("\n\n")[0] if __doc__ else None)
    add_flags(ap, Args)
    ap.add_argument("--population", action="store_true",
                    help="train the generalist on the runner population instead (train.py --population --help)")
    ns = ap.parse_args(argv)
    if ns.resume is not None:
        given = [f for f in dataclasses.fields(Args) if f.name not in COMMAND_LINE_ONLY and f.metadata.get("cli", True)
                 and hasattr(ns, f.name) and getattr(ns, f.name) != _field_default(f)]
        if given:
            raise ValueError(f"{flag_of(given[0])} cannot be given with --resume: a resumed run keeps the settings "
                             f"of its config.json (only {', '.join('--' + n for n in COMMAND_LINE_ONLY)} are taken "
                             "from the command line)")
        args = resumed_args(ns.resume, json=ns.json, progress=ns.progress)
    else:
        args = from_flags(Args, ns)
        args.hyperparams = resolve_hyperparams(args)
    validate(args)
    if args.resume is not None:
        check_ppo_checkpoints(args)
    return args


def _field_default(f: dataclasses.Field) -> Any:  # type: ignore[type-arg]
    if f.default is not dataclasses.MISSING:
        return f.default
    return f.default_factory() if f.default_factory is not dataclasses.MISSING else None  # type: ignore[misc]


def resolve_hyperparams(args: Args) -> dict[str, dict[str, Any]]:
    """The yaml's phases with ``--n-envs`` and ``--hyperparams`` applied."""
    from agents.ppo.hyperparams import HYPERPARAMS, apply_overrides, check_hyperparams, parse_overrides

    overrides = parse_overrides(args.hyperparam_overrides, list(HYPERPARAMS))
    if args.n_envs is not None:
        for kv in overrides.values():
            kv.setdefault("n_envs", args.n_envs)
    hps = apply_overrides(HYPERPARAMS, overrides)
    check_hyperparams(hps)
    return hps


COMMAND_LINE_ONLY = ("resume", "json", "progress")
"""Settings a resumed run takes from its command line; every other one comes from config.json."""


ADDED_SETTINGS = {"cmaes_start": "middle"}
"""Settings added after runs were saved without them, with the value every such run had (the only
behaviour before the setting existed), so that those runs still resume."""


def resumed_args(run_dir: str, json: str | None, progress: bool) -> Args:
    """The saved settings of a run directory (its config.json), to continue it. Every setting but
    :data:`COMMAND_LINE_ONLY` must be saved there, with its type and range, and the finished rows
    must be readable (:func:`read_row`): else ValueError naming the file and the first bad entry,
    before any work (a resumed run must compute what the uninterrupted one would have)."""
    cfg = Path(run_dir) / "config.json"
    if not os.path.lexists(cfg):
        raise ValueError(f"--resume: {run_dir!r} is not a run directory (no config.json)")
    saved = _json_load(cfg, "--resume").get("args")
    if not isinstance(saved, dict):
        raise ValueError(f"--resume: {str(cfg)!r} has no 'args' object: not a train.py config")
    names = [f.name for f in dataclasses.fields(Args) if f.name not in COMMAND_LINE_ONLY]
    saved = {**ADDED_SETTINGS, **saved}
    missing = [n for n in names if n not in saved]
    if missing:
        raise ValueError(f"--resume: {str(cfg)!r} lacks args.{', args.'.join(missing)}")
    unknown = [k for k in saved if k not in names and k not in COMMAND_LINE_ONLY]
    if unknown:
        raise ValueError(f"--resume: {str(cfg)!r} has unknown setting(s) args.{', args.'.join(map(str, unknown))}")
    rows_dir = Path(run_dir) / "rows"
    if os.path.lexists(rows_dir) and not rows_dir.is_dir():
        raise ValueError(f"--resume: {str(rows_dir)!r} is not a directory (it holds the finished rows)")
    values = {n: saved[n] for n in names}
    if isinstance(values["hyperparam_overrides"], list):
        values["hyperparam_overrides"] = tuple(values["hyperparam_overrides"])
    try:
        args = Args(**values)
        check_saved_hyperparams(args.hyperparams)
    except ValueError as e:
        raise ValueError(f"--resume: {str(cfg)!r}: {e}") from None
    args.resume, args.json, args.progress = run_dir, json, progress
    from agents.compare import METHODS

    for method in METHODS:  # a finished row is reused as it is: it must be one
        path = Path(run_dir) / "rows" / f"{method}.json"
        if path.is_file():
            read_row(path, method)
    return args


def check_saved_hyperparams(hps: Any) -> None:
    """A resumed run's hyperparameters: every phase of the yaml with every one of its keys, and
    each value valid (:func:`agents.ppo.hyperparams.check_hyperparams`); ValueError names the first
    missing or bad one."""
    from agents.ppo.hyperparams import HYPERPARAMS, check_hyperparams

    if not isinstance(hps, dict):
        raise ValueError(f"args.hyperparams must be an object of phases, got {hps!r}")
    for phase, keys in HYPERPARAMS.items():
        if not isinstance(hps.get(phase), dict):
            raise ValueError(f"args.hyperparams lacks the phase {phase!r}")
        missing = [k for k in keys if k not in hps[phase]]
        if missing:
            raise ValueError(f"args.hyperparams.{phase} lacks {', '.join(missing)}")
    check_hyperparams(hps)


def check_ppo_checkpoints(args: Args) -> None:
    """``--resume``: every PPO checkpoint of the run is whole, reads back without pickle and fits
    its phase (:func:`agents.ppo.check_resume`); ValueError naming the damaged file, before any work."""
    from agents.ppo import check_resume

    assert args.resume is not None
    check_resume(args.participant, args.resume, seed=args.seed, timesteps=args.timesteps, decision=args.decision,
                 eval_freq=args.eval_freq, device=args.device, tensorboard=args.tensorboard, progress=args.progress,
                 hyperparams=args.hyperparams, step_env_extra=step_env_extra(args))


def validate(args: Args) -> None:
    """The checks beyond the fields' ranges: the participant and its targets, the device,
    tensorboard and the output paths (ValueError naming the first bad setting, before any work)."""
    try:
        get_participant(args.participant).targets()
    except ValueError as e:
        raise ValueError(f"--participant: {e}") from None
    resolve_participant(args.participant)  # a runner whose run can start (its apex above the touchdown height)
    from .ppo.learn import check_device

    check_device("--device", args.device)
    from .grid import check_backend

    check_backend("local", args.grid_workers, None, name="--grid-workers")  # (the coarse grid's numba threads)
    if args.tensorboard:
        try:
            import tensorboard  # noqa: F401
        except ImportError:
            raise ValueError("--tensorboard needs the tensorboard package (pip install tensorboard)") from None
    check_output("--json", args.json)
    check_output_dir("--grid-dir", args.grid_dir)
    from agents.grid.spec import participant_dir

    check_output_dir("--grid-dir", participant_dir(args.grid_dir, get_participant(args.participant)))
    if args.resume is None:
        check_output_dir("--log-folder", args.log_folder)
        check_output_dir("--log-folder", Path(args.log_folder) / "ppo")
    else:
        check_output_dir("--resume", args.resume)
    pfile = args.participant if is_participant_path(args.participant) else None
    check_outputs([("--json", args.json)], inputs=[("--participant", pfile)],
                  owned_dirs=[("the --resume run directory", args.resume), ("--grid-dir", args.grid_dir),
                              ("the runs directory", Path(args.log_folder) / "ppo" if args.resume is None else None)])


def new_run_dir(log_folder: str, participant: str) -> Path:
    """``<log_folder>/ppo/SlipRun-v1_<participant>_<n>`` with the next free n (RL Zoo's rule)."""
    return next_run_dir(log_folder, f"{ENV_ID}_{participant}")


def next_run_dir(log_folder: str, prefix: str) -> Path:
    """``<log_folder>/ppo/<prefix>_<n>``, created, with the next free n = 1, 2, ... (RL Zoo's rule)."""
    base = Path(log_folder) / "ppo"
    base.mkdir(parents=True, exist_ok=True)
    n = 1
    while True:
        d = base / f"{prefix}_{n}"
        try:
            d.mkdir()
            return d
        except FileExistsError:
            n += 1


GRID_PLOT_POINTS = 200_000
"""Grid runs drawn in the comparison figure (a fixed-seed sample of the runs that did not fall)."""


def grid_runs_for_plot(rows: list[dict[str, Any]]) -> tuple[tuple[Any, Any, Any], str, int]:
    """A sample of the grid row's runs that did not fall (stride, cadence, E_ref; at most
    :data:`GRID_PLOT_POINTS`, seed 0), read back from its store shard by shard, three columns
    only; plus the figure's label and the number of such runs in the whole grid."""
    from agents import grid

    g = next(r for r in rows if r["method"] == "grid")
    df = grid.read_complete(g["grid_path"], columns=["stride_m", "cadence_hz", "e_ref_j"], statuses=["ok"],
                            sample=GRID_PLOT_POINTS, seed=0)
    return ((df["stride_m"].to_numpy(), df["cadence_hz"].to_numpy(), df["e_ref_j"].to_numpy()),
            f"{g['grid_kind']} grid: runs that did not fall", int(df.attrs["rows_matched"]))


# --------------------------------------------------------------------------- the run
def start_run(args: Args, participant: Participant) -> Path:
    """The run directory: the one resumed, or a new one with the resolved config.json."""
    if args.resume:
        return Path(args.resume)
    pname = participant.name if participant.name.isidentifier() else Path(args.participant).stem
    run_dir = new_run_dir(args.log_folder, pname)
    config = {"env_id": ENV_ID, "args": dataclasses.asdict(args), "participant": participant.to_toml_dict(),
              "target": participant.targets().as_dict(), "command": sys.argv,
              "started": time.strftime("%Y-%m-%dT%H:%M:%S")}
    atomic_write_json(run_dir / "config.json", config, default=str)
    return run_dir


def write_comparison(study: Study, rows: list[dict[str, Any]], t_start: float) -> None:
    """comparison.json (and --json), comparison.txt and comparison.png; print the table."""
    from agents import compare

    args, run_dir, p = study.args, study.run_dir, study.participant
    meta = {"env_id": ENV_ID, "run_dir": str(run_dir), "seed": args.seed, "timesteps": args.timesteps,
            "decision": args.decision, "methods": [r["method"] for r in rows],
            "wall_s_total": round(time.perf_counter() - t_start, 2),
            "ppo_cost": "strides_simulated of a PPO row = its training steps + its deterministic evaluation "
                        "runs (they pick the reported model: the best by the env's steady-window reward)"}
    doc = compare.comparison_document(p, rows, meta=meta, match=study.match)
    compare.write_json(doc, run_dir / "comparison.json")
    if args.json:
        compare.write_json(doc, args.json)
    table = compare.format_table(doc)
    atomic_write(run_dir / "comparison.txt", table + "\n")
    (stride, cadence, e_ref), label, n_ok = grid_runs_for_plot(rows)
    compare.plot_comparison(doc, run_dir / "comparison.png", grid_stride_m=stride, grid_cadence_hz=cadence,
                            grid_e_ref_j=e_ref, v_ref_mps=p.v_ref_mps, grid_label=label, grid_n_runs=n_ok)
    print(table)
    print(f"wrote {run_dir / 'comparison.json'}, {run_dir / 'comparison.png'}"
          + (f" and {args.json}" if args.json else "") + f" in {time.perf_counter() - t_start:.1f} s")


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--population" in argv:  # the generalist: agents/train_population.py
        from .train_population import entry as population_entry

        return population_entry([a for a in argv if a != "--population"])
    args = parse_args(argv)
    participant = get_participant(args.participant)
    return run(LABEL, lambda: _run(args, participant))


def _run(args: Args, participant: Participant) -> int:
    """The run after its checks; a failure is one line (:func:`slip_env.cli.common.run`): a fresh run
    that fails before its first costly row (the grid's) leaves no run directory behind, a later
    failure keeps it and says how to continue."""
    from slip_env.sweep.store import StoreLockedError

    check_grid_lock(args, participant)
    fresh = args.resume is None
    run_dir = start_run(args, participant)
    print(f"run directory: {run_dir}", flush=True)
    t_start = time.perf_counter()
    study = Study(participant=participant, target=participant.targets(), args=args, run_dir=run_dir)
    try:
        rows = paper_rows(study)
        rows.append(cached_row(run_dir, "grid", lambda: grid_row(study)))
    except (ValueError, StoreLockedError, OSError) as e:
        if fresh:
            shutil.rmtree(run_dir, ignore_errors=True)
        raise ValueError(f"{e}" + ("" if fresh else f" (run directory {run_dir})")) from None
    try:
        rows.append(cached_row(run_dir, "cmaes", lambda: cmaes_row(study)))
        rows.append(cached_row(run_dir, "online", lambda: online_row(study)))
        rows += ppo_rows(study)
        write_comparison(study, rows, t_start)
    except (ValueError, OSError) as e:
        msg = f"{e.strerror or e}" if isinstance(e, OSError) else str(e)
        raise ValueError(f"{msg}; finished rows and PPO checkpoints are kept: fix the cause and continue with "
                         f"--resume {run_dir}") from None
    return 0


def check_grid_lock(args: Args, participant: Participant) -> None:
    """ValueError, before any work, if another process is writing the coarse grid this run would
    run (two runs sharing ``--grid-dir``): the grid CLI's one-line refusal, and no run directory."""
    from agents import grid
    from slip_env.sweep.store import lock_holder

    if args.resume is not None and (Path(args.resume) / "rows" / "grid.json").is_file():
        return
    o = ModelOptions(potential_tactic=args.potential_tactic)
    coarse = grid.GridSpec.build(participant, w_step=args.coarse_w_step, e_step=args.coarse_e_step, options=o)
    for spec in (coarse, grid.GridSpec.build(participant, options=o)):
        holder = lock_holder(spec.root(args.grid_dir))
        if holder is not None:
            raise ValueError(f"--grid-dir: {spec.root(args.grid_dir)} is being written by another process "
                             f"(pid {holder}); wait for it or give another --grid-dir")


INTERRUPTED = "interrupted: finished rows and PPO checkpoints are kept; continue with --resume <run directory>"
"""The line printed on Ctrl-C."""


def entry() -> None:
    """``python train.py``: :func:`main`, with Ctrl-C reported in one line (exit status 130)."""
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        print(INTERRUPTED, file=sys.stderr)
        sys.exit(130)


if __name__ == "__main__":  # python -m agents.train (as python train.py)
    entry()
