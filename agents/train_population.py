"""Train the generalist (the logic of ``python train.py --population``).

    python train.py --population                       # defaults: 3M steps, ~15 minutes on 2 cores
    python train.py --population --seed 1 --timesteps 1000000
    python train.py --population --population-name adult   # the adult population (docs/MODEL.md)
    python train.py --population --population-name adult --distill-rounds 2   # the shipped adult one
    python train.py --population --resume logs/ppo/SlipRun-v1-population_1

One PPO policy (Stable-Baselines3), trained from scratch, step mode, on ``SlipRun-v1`` with
``participant="population"`` (a new training runner of :mod:`slip_env.population` at every reset,
one per sub-env, ``init_noise=1``); hyperparameters: the ``SlipRun-v1-population`` entry of
``agents/hyperparams/ppo.yml``, overridden with ``--hyperparams key:value``. Its best model is
kept by the validation set (:data:`agents.generalist.VALIDATION`, training-split runners). Every
setting is a field of :class:`Args` (the command line, its defaults and the logged config).
Everything lands in ``<log-folder>/ppo/SlipRun-v1-population_<n>/`` (RL Zoo's layout):

    config.json        resolved settings (arguments, hyperparameters, the command)
    generalist/        the PPO phase (progress.json, checkpoint/, model.zip, best_*, evaluations.*)
    policy/            the exported best policy: policy.npz, policy.json (agents.generalist.export_policy;
                       what ``python -m agents.tune --policy <run>/policy`` reads); with
                       ``--distill-rounds N``, policy/distilled/round_1..N/ (agents.distill)

``--resume DIR`` continues an interrupted run with DIR's settings and gives what the uninterrupted
run gives (the checkpoints of :mod:`agents.ppo`). The shipped policy (``agents/models/generalist``)
is ``policy/`` of ``python train.py --population`` with the defaults (its policy.json says so).
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

from slip_env.cli.args import add_flags, check_settings, flag_of, from_flags, setting
from slip_env.cli.common import Parser, check_output_dir, run
from slip_env.files import atomic_write_json

RUN_PREFIX = "SlipRun-v1-population"
"""Run directories are ``<log-folder>/ppo/SlipRun-v1-population_<n>``."""
LABEL = "train.py --population: "


@dataclass
class Args:
    """The generalist's settings: the command line (one flag each), its defaults, the logged config."""

    seed: int = setting(0, "seed of PPO and its envs", low=0)
    population_name: str = setting("paper", "which runner population to train on: paper (P1-P4 scaled, 2.22 m/s; "
                                            "the shipped policy's) or adult (adult runners over 2-5 m/s, "
                                            "docs/MODEL.md) or mixed (each runner from either)",
                                   choices=("paper", "adult", "mixed"))
    timesteps: int | None = setting(None, "PPO budget in simulated running steps, evaluations included (none: "
                                          "the entry's n_timesteps, 3,000,000)", low=1)
    eval_freq: int = setting(100_000, "validation (and checkpoint) every this many simulated steps; 0 = only at "
                                      "the end", low=0)
    log_folder: str = setting("logs", "runs go to <log-folder>/ppo/SlipRun-v1-population_<n>/")
    resume: str | None = setting(None, "continue the run in this directory with its saved settings", metavar="PATH")
    progress: bool = setting(True, "progress bar", negate="--no-progress")
    hyperparam_overrides: tuple[str, ...] = setting((), "override hyperparameters of the SlipRun-v1-population "
                                                        "entry: key:value ...", flag="--hyperparams", nargs="+",
                                                    metavar="KEY:VALUE")
    distill_rounds: int = setting(0, "after PPO, rounds of rollout distillation of the exported policy into "
                                     "policy/distilled/round_<r>/ (agents.distill; the adult generalist's 2); 0 = none",
                                  low=0, high=8)
    hyperparams: dict[str, Any] = setting(default_factory=dict, cli=False, help="resolved hyperparameters")

    def __post_init__(self) -> None:
        check_settings(self, label=flag_of)


def resolve_hyperparams(args: Args) -> dict[str, Any]:
    from .generalist import generalist_hyperparams
    from .ppo.hyperparams import apply_overrides, check_hyperparams, parse_overrides

    hp = {"population": generalist_hyperparams(population=args.population_name)}
    hp = apply_overrides(hp, parse_overrides(list(args.hyperparam_overrides), ("population",)))
    check_hyperparams(hp)
    from .ppo.hyperparams import parse_mapping

    act = parse_mapping(hp["population"].get("policy_kwargs"), "policy_kwargs").get("activation_fn")
    if act is not None and getattr(act, "__name__", None) != "Tanh":
        raise ValueError(f"--hyperparams policy_kwargs.activation_fn: the exported generalist runs its actor "
                         f"with tanh (nn.Tanh, SB3's default); got {act!r}")
    return hp["population"]


def _default(f: Any) -> Any:
    import dataclasses

    if f.default is not dataclasses.MISSING:
        return f.default
    return f.default_factory() if f.default_factory is not dataclasses.MISSING else None


def parse_args(argv: Sequence[str] | None) -> Args:
    ap = Parser(prog="train.py --population", description=__doc__.split("\n\n")[0] if __doc__ else None)
    add_flags(ap, Args)
    ns = ap.parse_args(argv)
    if ns.resume is not None:
        import dataclasses

        from slip_env.files import SMALL_INPUT_MAX_BYTES, read_input_json

        given = [f for f in dataclasses.fields(Args) if f.name not in ("resume", "progress")
                 and f.metadata.get("cli", True) and hasattr(ns, f.name) and getattr(ns, f.name) != _default(f)]
        if given:
            raise ValueError(f"{flag_of(given[0])} cannot be given with --resume: a resumed run keeps the settings "
                             "of its config.json")
        cfg = Path(ns.resume) / "config.json"
        doc = read_input_json(cfg, "--resume", SMALL_INPUT_MAX_BYTES)
        saved = doc.get("args") if isinstance(doc, dict) else None
        if not isinstance(saved, dict):
            raise ValueError(f"--resume: {str(cfg)!r} has no 'args' object: not a train.py --population config")
        names = {f.name for f in dataclasses.fields(Args)}
        unknown = [k for k in saved if k not in names]
        if unknown:
            raise ValueError(f"--resume: {str(cfg)!r} has unknown setting(s) args.{', args.'.join(map(str, unknown))}")
        try:
            args = Args(**{k: (tuple(v) if k == "hyperparam_overrides" and isinstance(v, list) else v)
                           for k, v in saved.items()})
        except (ValueError, TypeError) as e:
            raise ValueError(f"--resume: {str(cfg)!r}: {e}") from None
        args.resume, args.progress = ns.resume, ns.progress
        if args.hyperparams != resolve_hyperparams(args):
            raise ValueError(f"--resume: {str(cfg)!r} holds other hyperparameters than its overrides give")
        return args
    args = from_flags(Args, ns)
    args.hyperparams = resolve_hyperparams(args)
    check_output_dir("--log-folder", args.log_folder)
    check_output_dir("--log-folder", Path(args.log_folder) / "ppo")
    return args


def new_run_dir(log_folder: str, population_name: str = "paper") -> Path:
    """``<log_folder>/ppo/SlipRun-v1-population_<n>`` (``SlipRun-v1-adult_<n>`` for the adult
    population) with the next free n (RL Zoo's rule)."""
    from .generalist import ENTRIES
    from .train import next_run_dir

    return next_run_dir(log_folder, RUN_PREFIX if population_name == "paper" else ENTRIES[population_name])


def config_of(args: Args) -> dict[str, Any]:
    """The logged settings; ``population_name`` only when it is not the default (so that a run on
    the paper's population logs what it always did)."""
    from dataclasses import asdict

    d = asdict(args)
    if d.get("population_name") == "paper":
        del d["population_name"]
    if not d.get("distill_rounds"):
        del d["distill_rounds"]  # (a run without distillation logs what it always did)
    return d


def command_line(args: Args) -> str:
    """The command that makes this run (what policy.json records)."""
    parts = ["python", "train.py", "--population", "--seed", str(args.seed)]
    if args.population_name != "paper":
        parts += ["--population-name", args.population_name]
    if args.timesteps is not None:
        parts += ["--timesteps", str(args.timesteps)]
    if args.eval_freq != 100_000:
        parts += ["--eval-freq", str(args.eval_freq)]
    if args.hyperparam_overrides:
        parts += ["--hyperparams", *args.hyperparam_overrides]
    if args.distill_rounds:
        parts += ["--distill-rounds", str(args.distill_rounds)]
    return " ".join(parts)


def main(argv: Sequence[str] | None = None) -> int:
    from dataclasses import asdict

    args = run(LABEL, lambda: parse_args(argv))  # type: ignore[arg-type,return-value]
    return run(LABEL, lambda: _run(args))


def _run(args: Args) -> int:
    from dataclasses import asdict

    if args.resume is not None:
        run_dir = Path(args.resume)
    else:
        run_dir = new_run_dir(args.log_folder, args.population_name)
        atomic_write_json(run_dir / "config.json", {"args": config_of(args), "command": command_line(args)})
    print(f"run directory: {run_dir}", flush=True)
    from .generalist import VALIDATION, export_policy, train_generalist

    t0 = time.perf_counter()
    res = train_generalist(run_dir, seed=args.seed, timesteps=args.timesteps, eval_freq=args.eval_freq,
                           hp=args.hyperparams, progress=args.progress)
    record = {"command": command_line(args), "config": config_of(args), "env_id": "SlipRun-v1",
              "env_kwargs": dict(args.hyperparams.get("env_kwargs") or {}),
              "validation": res.final, "training_steps": res.training_steps, "strides_simulated": res.strides_simulated,
              "wall_s": res.wall_s}
    export_policy(run_dir / "generalist", run_dir / "policy", record)
    f = res.final
    t = "-" if f.get("time_median_s") is None else f"{f['time_median_s']:.1f} s"
    print(f"validation ({f['met']} of {VALIDATION['n']} runners met "
          f"the target, {f['falls']} fell, median time to target {t}) at {f['env_steps']:,} steps; "
          f"{res.strides_simulated:,} strides simulated in {time.perf_counter() - t0:.0f} s", flush=True)
    if args.distill_rounds:
        from .distill import distill

        t1 = time.perf_counter()
        distill(run_dir / "policy", rounds=args.distill_rounds, seed=args.seed)
        print(f"distilled {args.distill_rounds} round(s) in {time.perf_counter() - t1:.0f} s; "
              f"{time.perf_counter() - t0:.0f} s in all", flush=True)
    print(f"policy: {run_dir / 'policy'} (python -m agents.tune --participant P3 --policy {run_dir / 'policy'})")
    return 0


def entry(argv: Sequence[str]) -> int:
    try:
        return main(argv)
    except KeyboardInterrupt:
        print("interrupted: PPO checkpoints are kept; continue with train.py --population --resume <run directory>",
              file=sys.stderr)
        return 130
