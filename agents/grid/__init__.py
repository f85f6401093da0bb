"""The paper's exhaustive grid search over tactic weights and reference energy (section 3.2.3).

Kitagawa et al. (Appl. Sci. 2025, 15(6), 3221), section 3.2.3: with the base gains of Table 3,
each weight w_k, w_theta, w_f is varied over 0.0..2.0 in steps of 0.1 and E_ref from E_min
(Table 3) to E_min + 300 J in steps of 1 J: 21 x 21 x 21 x 301 = 2,787,621 runs of 60 s. Each
run's steady state (stride, cadence) is compared with the experiment (Table 5) and the best
match is kept (the paper's Table 4).

Usage::

    python -m agents.grid --participant P3                      # full paper grid, all cores
    python -m agents.grid --participant P3 --w-step 0.5 --e-step 10 --workers 2
    python -m agents.grid --participant P3 --backend ray --address <head-ip>:6379

Python API (used by the comparison in ``train.py``)::

    from agents.grid import GridSpec, run_grid, load_grid, best_match
    spec = GridSpec.build("P1", w_step=0.5)    # or the participant and the same settings directly
    res = run_grid(spec, "grid_out")           # resumes if interrupted; GridRun: summary computed shard by shard
    best = res.summary.best                    # BestMatch: weights, e_ref_j, stride_m, errors, ...
    df = load_grid("grid_out", spec, columns=["stride_m", "cadence_hz"], sample=100_000)  # column-selective, sampled
    best_match(df_of_all_runs, "P1")           # the whole-DataFrame criterion (what the streamed summary equals)

Modules: :mod:`.spec` (axes, settings, signature), :mod:`.run` (shards on local workers or
Ray), :mod:`.stored` (a grid's store, loading), :mod:`.select` (best match, Table 4, summary),
:mod:`.cli` (the command line). The crash-safe Parquet store and the run-and-resume loop are
:mod:`slip_env.sweep`'s.

Storage (see docs/GRID.md): ``<out>/<participant>/<signature>/shard-NNNNNN.parquet``, one table
per shard of ``shard_runs`` consecutive runs, plus ``manifest.json`` (all arguments and each
shard's SHA-256), ``log.jsonl`` (which session computed which shard) and ``complete.json``. The
participant's name is a safe path component (:func:`slip_env.checks.check_name`), so nothing is
written outside ``<out>``. The signature is a hash of everything that changes a result
(participant parameters, axes, duration, model options, shard size, package version), so
different settings never mix. Shards are written atomically together with their checksum
(:mod:`slip_env.sweep.store`), so an interrupted run (Ctrl-C, SIGTERM, ``kill -9``) restarted with
the same arguments loses and recomputes nothing, and a shard damaged or altered later is
reported and recomputed instead of trusted.

Runs are flattened in C order over (w_k, w_theta, w_f, e_ref_j): run index
``r = ((i_k * n_w + i_theta) * n_w + i_f) * n_e + i_e``.

Execution: by default (``backend="local"``) every shard runs in the driver's process over numba's
threads, the next shard computed while the one before is stored; ``backend="processes"`` uses
spawned worker processes, and ``backend="ray"`` runs the same shard function as Ray tasks (Ray is
imported only then). Either way the driver alone writes shards, so workers need no shared disk.
"""

from slip_env.measure import SPEED_TOL_MPS

from .run import BACKENDS, GridRun, ShardTask, check_backend, default_workers, run_grid, run_shard
from .select import (REDUCER_COLUMNS, reducer_columns, BestMatch, GridReducer, GridSummary, MatchTarget, Table4Comparison, best_match,
                     match_target, nearest_table4, speed_objective, status_counts, summarize_grid, summarize_stored,
                     within_target)
from .spec import (CODE_FILES, DEFAULT_E_SPAN_J, DEFAULT_E_STEP_J, DEFAULT_SHARD_RUNS, DEFAULT_W_STEP, GRID_COLUMNS,
                   WEIGHT_COLUMNS, WEIGHT_COLUMNS_P, GridSpec, as_spec, code_fingerprint, combos, grid_axes,
                   grid_columns, weight_columns)
from slip_env.sweep.store import ShardStore, ShardWarning, StoreLockedError
from .stored import find_complete_grids, grid_dir, grid_store, load_grid, read_complete, stored_wall_s

__all__ = ["SPEED_TOL_MPS", "main", "BACKENDS", "GridRun", "ShardTask", "check_backend", "default_workers", "run_grid", "run_shard", "BestMatch",
           "GridSummary", "GridReducer", "REDUCER_COLUMNS", "reducer_columns", "summarize_stored", "WEIGHT_COLUMNS", "WEIGHT_COLUMNS_P",
           "grid_columns", "weight_columns", "MatchTarget", "Table4Comparison", "best_match", "match_target", "nearest_table4",
           "speed_objective", "status_counts", "summarize_grid", "within_target", "CODE_FILES", "DEFAULT_E_SPAN_J",
           "DEFAULT_E_STEP_J", "DEFAULT_SHARD_RUNS", "DEFAULT_W_STEP", "GRID_COLUMNS", "GridSpec", "as_spec",
           "code_fingerprint", "combos", "grid_axes", "ShardStore", "ShardWarning", "StoreLockedError", "find_complete_grids",
           "grid_dir", "grid_store", "load_grid", "read_complete", "stored_wall_s"]


def main(argv=None) -> int:
    """``python -m agents.grid`` (:func:`agents.grid.cli.main`); the command line is imported only
    when called, so that importing the grid's library imports no command-line code."""
    from .cli import main as cli_main

    return cli_main(argv)
