"""``python -m agents.grid``: run (or resume) a grid, print and store its summary.

Errors are one line ``python -m agents.grid: error: ...``, exit status 2, before any work
(unwritable ``--out`` or ``--json`` included). A shard found damaged, altered or missing is
reported as one line ``python -m agents.grid: warning: ...`` and recomputed.
"""

from __future__ import annotations

import contextlib
import sys
import time
import warnings
from dataclasses import dataclass
from typing import Any, Iterator, Sequence

from slip_env.checks import check_range
from slip_env.files import check_outputs
from slip_env.cli.args import add_flags, from_flags, participant_setting, setting
from slip_env.cli.common import (Parser, add_option_flags, check_output, check_output_dir, one_line, options_from_args,
                                 resolve_participant, run)
from slip_env.files import atomic_write_json
from slip_env.measure import SPEED_TOL_MPS
from slip_env.model.participants import is_participant_path
from slip_env.simulate import DEFAULT_DURATION_S

from .run import BACKENDS, ClusterLostError, check_backend, run_grid
from .select import GridSummary
from .spec import DEFAULT_E_SPAN_J, DEFAULT_E_STEP_J, DEFAULT_SHARD_RUNS, DEFAULT_W_STEP, GridSpec
from slip_env.sweep.store import ShardWarning, StoreLockedError
from .stored import grid_store

PROG = "python -m agents.grid"


@dataclass(frozen=True)
class GridArgs:
    """The command's settings (one flag each; the model options get their own generated flags).
    The grid's own settings are checked by :meth:`GridSpec.build`, the execution's by
    :func:`agents.grid.run.check_backend`."""

    participant: str = participant_setting()
    w_step: float = setting(DEFAULT_W_STEP, "weight step, (0, 2]")
    e_step: float = setting(DEFAULT_E_STEP_J, "E_ref step in J, > 0")
    e_span: float = setting(DEFAULT_E_SPAN_J, "E_ref span above E_min in J, >= 0")
    duration: float = setting(DEFAULT_DURATION_S, "seconds per run, (0, 3600]")
    workers: int | None = setting(None, "parallel workers, from 1 to this machine's cores (on a Ray cluster: >= 1) "
                                        "(none: the cores; with Ray: the cluster's CPUs)")
    backend: str = setting("local", "where the shards run", choices=BACKENDS)
    address: str | None = setting(None, "Ray cluster address (--backend ray; none: a private local Ray)")
    out: str = setting("grid_out", "output root")
    shard_runs: int = setting(DEFAULT_SHARD_RUNS, "runs per shard")
    speed_tol: float = setting(SPEED_TOL_MPS, "speed objective in m/s")
    progress: bool = setting(True, "progress bar", negate="--no-progress")
    json: str | None = setting(None, "also write the summary (counts, best match) to this JSON file")
    match: str = setting("stride,cadence", "what the best match matches: stride,cadence (the paper's criterion) or "
                                           "stride,cadence,amplitude", choices=("stride,cadence", "stride,cadence,amplitude"))


def build_parser() -> Parser:
    ap = Parser(prog=PROG, description="The paper's exhaustive grid search over tactic weights and reference energy "
                                       "(section 3.2.3).")
    add_flags(ap, GridArgs)
    add_option_flags(ap)
    return ap


def print_summary(s: GridSummary, wall_s: float, root: object) -> None:
    print(f"grid {s.participant}: {s.n_runs:,} runs, {s.total_steps:,} simulated steps, "
          f"wall {wall_s:.1f} s, stored in {root}")
    print("status: " + ", ".join(f"{k} {v:,}" for k, v in s.status_counts.items()))
    b = s.best
    if b is None:
        print(f"best match: none ({s.best_error})")
        return
    print(f"best match (run {b.run}): w = ({', '.join(f'{w:g}' for w in b.weights)}), "
          f"E_ref = {b.e_ref_j:g} J -> stride {b.stride_m:.4f} m, cadence {b.cadence_hz:.4f} steps/s, "
          f"speed {b.speed_mps:.4f} m/s, amplitude {b.amplitude_mm:.1f} mm, settling {b.settling_time_s:.1f} s")
    print(f"vs experiment (Table 5): stride error {b.stride_error_m * 1e3:+.2f} mm, cadence error "
          f"{b.cadence_error_hz:+.4f} steps/s, amplitude error {b.amplitude_error_mm:+.1f} mm "
          f"({b.n_speed_ok:,} of {b.n_ok:,} ok runs are settled with |speed - v_ref| <= {b.speed_tol_mps:g} m/s)")
    assert s.table4 is not None
    o, n = s.table4.own, s.table4.nearest
    if o is not None:
        print(f"vs its Table 4 row w = {o.table4_weights}, E_ref = {o.table4_e_ref_j:g} J: weight diff "
              f"{tuple(o.weight_diff)}, E_ref diff {o.e_above_min_diff_j:+g} J; nearest Table 4 row by weights: "
              f"{n.participant} w = {n.table4_weights} (max weight diff {n.max_weight_diff:g}, "
              f"E_ref - E_min diff {n.e_above_min_diff_j:+g} J)")
    print(f"runs within the target (|stride err| <= 2 mm, |cadence err| <= 0.01 steps/s, speed objective): "
          f"{s.n_within_target:,}" + (f"; their ranges: {s.within_target_ranges}" if s.n_within_target else ""))
    if s.table4_run is not None:
        r = s.table4_run
        print(f"this participant's Table 4 setting in the grid: {r['status']}, stride {r['stride_m']:.4f} m, "
              f"cadence {r['cadence_hz']:.4f} steps/s, speed {r['speed_mps']:.4f} m/s")


@contextlib.contextmanager
def _store_reports_one_line() -> Iterator[None]:
    """Show the store's reports (:class:`slip_env.sweep.store.ShardWarning`) as one line each,
    ``python -m agents.grid: warning: ...``; other warnings as usual."""
    with warnings.catch_warnings():
        default = warnings.showwarning

        def show(message: Any, category: type, filename: str, lineno: int, file: Any = None, line: Any = None) -> None:
            if issubclass(category, ShardWarning):
                print(f"{PROG}: warning: {one_line(message)}", file=sys.stderr)
            else:
                default(message, category, filename, lineno, file, line)

        warnings.showwarning = show
        warnings.simplefilter("always", ShardWarning)
        yield


def run_command(argv: Sequence[str] | None) -> int:
    ns = build_parser().parse_args(argv)
    args = from_flags(GridArgs, ns)
    participant = resolve_participant(args.participant)  # a runner whose run can start (apex above touchdown)
    spec = GridSpec.build(participant, w_step=args.w_step, e_step=args.e_step, e_span=args.e_span,
                          duration_s=args.duration, options=options_from_args(ns), shard_runs=args.shard_runs)
    check_backend(args.backend, args.workers, args.address, name="--workers")  # (bounded by this machine)
    check_range("speed_tol", args.speed_tol, 0.0, 10.0, True, True)
    check_output("--json", args.json)
    check_output_dir("--out", args.out)
    root = spec.root(args.out)
    check_output_dir("--out", root)
    check_outputs([("--json", args.json)], owned_dirs=[("the grid store", root)],
                  inputs=[("--participant", args.participant if is_participant_path(args.participant) else None)])
    t0 = time.perf_counter()
    try:
        with _store_reports_one_line():
            result = run_grid(spec, args.out, workers=args.workers, backend=args.backend, address=args.address,
                              progress=args.progress, speed_tol_mps=args.speed_tol, match=args.match)
    except KeyboardInterrupt:
        n = len(grid_store(spec, args.out).finished(verify=False))
        print(f"interrupted: {n} of {spec.n_shards} shards are stored in {root}; run the same command to resume",
              file=sys.stderr)
        return 130
    except (StoreLockedError, ClusterLostError) as e:
        n = len(grid_store(spec, args.out).finished(verify=False))
        extra = "" if isinstance(e, StoreLockedError) else (f"; {n} of {spec.n_shards} shards are stored in {root}; "
                                                            "run the same command to resume")
        print(f"{PROG}: error: {one_line(e)}{extra}", file=sys.stderr)
        return 1
    wall = time.perf_counter() - t0
    s = result.summary  # computed shard by shard (the rows were never all in memory)
    print_summary(s, wall, root)
    if args.json:
        atomic_write_json(args.json, {**s.as_dict(), "wall_s": wall, "path": str(root)}, default=str)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; bad arguments exit with status 2 and one line (``SystemExit``)."""
    return run(f"{PROG}: ", lambda: run_command(argv))


if __name__ == "__main__":
    sys.exit(main())
