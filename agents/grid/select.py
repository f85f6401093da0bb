"""Choosing from a grid: the best match to the experiment (the paper's Table 4 choice, section
3.2.3), the comparison with Table 4, and the grid's summary. The criterion's rules (speed
objective, match error, accuracy target) are :mod:`slip_env.measure`'s."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
import pandas as pd

from slip_env.checks import check_range
from slip_env.measure import (CADENCE_TOL_HZ, DEFAULT_MATCH, SPEED_TOL_MPS, STRIDE_TOL_M,
                              check_match, match_error, speed_objective_met, within_tolerance)
from slip_env.model.options import STATUS_NAMES
from slip_env.model.participants import PARTICIPANTS, V_REF_MPS, GaitStats, Participant, get_participant
from slip_env.records import Record
from slip_env.strategy import Strategy

from .spec import WEIGHT_COLUMNS, WEIGHT_COLUMNS_P

RANGE_COLUMNS = (*WEIGHT_COLUMNS, "e_ref_j")
"""The columns whose ranges over the runs within the target a summary gives (and ``w_p`` in a
four-tactic grid: :func:`range_columns`)."""


def weight_columns_of(table: Any) -> tuple[str, ...]:
    """The weight columns a grid table (DataFrame, row or pyarrow Table) has: w_k, w_theta, w_f,
    and w_p if it is a four-tactic grid's."""
    names = table.index if isinstance(table, pd.Series) else getattr(table, "column_names", None)
    names = list(table.columns) if names is None else list(names)
    return WEIGHT_COLUMNS_P if "w_p" in names else WEIGHT_COLUMNS


def range_columns(table: Any) -> tuple[str, ...]:
    return (*weight_columns_of(table), "e_ref_j")


def _match_errors(cand: pd.DataFrame, tgt: "MatchTarget", match: tuple[str, ...]) -> np.ndarray:
    """:func:`slip_env.measure.match_error` of the rows: stride and cadence, and the amplitude when
    ``match`` has it."""
    if "amplitude" in match:
        if tgt.amplitude_mm is None:
            raise ValueError("match has amplitude, but the target has no amplitude")
        return match_error(cand["stride_m"].to_numpy(), cand["cadence_hz"].to_numpy(), tgt.stride_m, tgt.cadence_hz,
                           cand["amplitude_mm"].to_numpy() * 1e-3, tgt.amplitude_mm * 1e-3)
    return match_error(cand["stride_m"].to_numpy(), cand["cadence_hz"].to_numpy(), tgt.stride_m, tgt.cadence_hz)


@dataclass(frozen=True)
class MatchTarget(Record):
    """What a grid is matched to: the experimental means (Table 5) and the reference speed."""

    stride_m: float
    cadence_hz: float
    v_ref_mps: float
    amplitude_mm: float | None


@dataclass(frozen=True)
class BestMatch(Record):
    """The best run of a grid (errors = simulation - experiment) and the counts behind it."""

    run: int
    weights: tuple[float, ...]
    e_ref_j: float
    status: str
    stride_m: float
    cadence_hz: float
    speed_mps: float
    amplitude_mm: float
    settling_time_s: float
    settled: bool
    stride_error_m: float
    cadence_error_hz: float
    amplitude_error_mm: float | None
    match_error: float
    n_runs: int
    n_ok: int
    n_speed_ok: int
    speed_tol_mps: float
    require_settled: bool
    target: MatchTarget

    _derived = WEIGHT_COLUMNS

    @property
    def w_k(self) -> float:
        return self.weights[0]

    @property
    def w_theta(self) -> float:
        return self.weights[1]

    @property
    def w_f(self) -> float:
        return self.weights[2]

    @property
    def strategy(self) -> Strategy:
        """The best run's constant strategy (weights and E_ref)."""
        return Strategy(self.weights, self.e_ref_j)


@dataclass(frozen=True)
class Table4Row(Record):
    """One participant's Table 4 row beside a result (E_ref as the energy above its own E_min)."""

    participant: str
    table4_weights: tuple[float, float, float]
    table4_e_ref_j: float
    table4_e_above_min_j: float
    weight_diff: list[float]
    max_weight_diff: float
    e_above_min_diff_j: float


@dataclass(frozen=True)
class Table4Comparison(Record):
    """A result beside the paper's Table 4: its own participant's row and the nearest row."""

    e_above_min_j: float
    own: Table4Row | None
    nearest: Table4Row
    all: list[Table4Row]


@dataclass(frozen=True)
class GridSummary(Record):
    """Counts per status, total simulated steps, best match and its comparison with Table 4."""

    participant: str
    n_runs: int
    status_counts: dict[str, int]
    total_steps: int
    best: BestMatch | None
    best_error: str | None = None
    table4: Table4Comparison | None = None
    n_within_target: int | None = None
    within_target_ranges: dict[str, list[float]] | None = None
    table4_run: dict[str, Any] | None = None

    _omit_none = ("best_error", "table4", "n_within_target", "within_target_ranges", "table4_run")


def status_counts(df: pd.DataFrame) -> dict[str, int]:
    """Runs per status (every name of ``STATUS_NAMES``, zeros included)."""
    counts = df["status"].astype(str).value_counts()
    return {name: int(counts.get(name, 0)) for name in STATUS_NAMES}


def match_target(t: Any) -> MatchTarget:
    """The target of a participant (its Table 5 experiment), a GaitStats or a mapping with
    ``stride_m``, ``cadence_hz`` (and optionally ``v_ref_mps``, ``amplitude_mm``); a
    :class:`MatchTarget` is returned as it is."""
    if isinstance(t, MatchTarget):
        return t
    if isinstance(t, (str, Participant)):
        return participant_target(get_participant(t))
    if isinstance(t, GaitStats):
        return MatchTarget(t.stride_m, t.cadence_hz, V_REF_MPS, t.amplitude_mm)
    if isinstance(t, Mapping):
        try:
            return MatchTarget(float(t["stride_m"]), float(t["cadence_hz"]), float(t.get("v_ref_mps", V_REF_MPS)),
                               None if t.get("amplitude_mm") is None else float(t["amplitude_mm"]))
        except KeyError as e:
            raise ValueError(f"targets need stride_m and cadence_hz (and optionally v_ref_mps); missing {e}") from None
    raise ValueError(f"targets must be a participant, GaitStats or mapping, got {type(t).__name__}")


def participant_target(p: Participant) -> MatchTarget:
    """The target of a resolved participant: its Table 5 experiment at its ``v_ref_mps``."""
    g = p.targets()
    return MatchTarget(g.stride_m, g.cadence_hz, p.v_ref_mps, g.amplitude_mm)


def speed_objective(df: pd.DataFrame, v_ref_mps: float, speed_tol_mps: float = SPEED_TOL_MPS,
                    require_settled: bool = True) -> np.ndarray:
    """Mask of the runs that meet the speed objective: ``status == "ok"`` (no fall), ``settled``
    (unless ``require_settled=False``) and ``|speed_mps - v_ref| <= speed_tol_mps``."""
    tol = check_range("speed_tol_mps", speed_tol_mps, 0.0, 10.0, True, True)
    settled = df["settled"].to_numpy(dtype=bool) if require_settled else True
    return speed_objective_met((df["status"].astype(str) == "ok").to_numpy(), settled, df["speed_mps"].to_numpy(),
                               v_ref_mps, tol)


def best_match(df: pd.DataFrame, participant_or_targets: Any, speed_tol_mps: float = SPEED_TOL_MPS,
               require_settled: bool = True, match: Any = DEFAULT_MATCH) -> BestMatch:
    """The grid's best match to the experiment (the paper's Table 4 choice, section 3.2.3).

    Criterion (docs/GRID.md):

    1. speed objective met (:func:`speed_objective`): ``status == "ok"`` (no fall in 60 s),
       ``settled`` (steady state reached within the run, ``slip_env.model.kernel.summarize``) and
       ``|speed_mps - v_ref| <= speed_tol_mps`` (default 0.002 m/s; mean over the last 20 s);
    2. among those, the smallest :func:`slip_env.measure.match_error`, i.e. the root of the summed
       squared *relative* errors of stride and cadence against the experimental means (Table 5),
       and of the amplitude when ``match`` has it (``train.py --match stride,cadence,amplitude``);
       ties go to the lowest run index.

    Raises ``ValueError`` if no run meets the speed objective.
    """
    return _best_match(df, match_target(participant_or_targets), speed_tol_mps, require_settled, match)


def _best_match(df: pd.DataFrame, tgt: MatchTarget, speed_tol_mps: float, require_settled: bool,
                match: Any) -> BestMatch:
    """:func:`best_match` against a resolved target."""
    tol = check_range("speed_tol_mps", speed_tol_mps, 0.0, 10.0, True, True)
    ok = (df["status"].astype(str) == "ok").to_numpy()
    feasible = speed_objective(df, tgt.v_ref_mps, tol, require_settled)
    if not feasible.any():
        raise ValueError(_no_feasible_message(tgt, tol, require_settled, len(df), int(ok.sum())))
    cand = df[feasible]
    err = _match_errors(cand, tgt, check_match(match))
    order = np.lexsort((cand["run"].to_numpy() if "run" in cand else np.arange(len(cand)), err))
    row = cand.iloc[order[0]]
    run = int(row["run"]) if "run" in row else int(cand.index[order[0]])
    return _best_record(row, run, float(err[order[0]]), tgt, tol, require_settled, int(len(df)), int(ok.sum()),
                        int(feasible.sum()))


def _no_feasible_message(tgt: MatchTarget, tol: float, require_settled: bool, n_runs: int, n_ok: int) -> str:
    return (f"no run meets the speed objective (status ok{', settled' if require_settled else ''} and "
            f"|speed - {tgt.v_ref_mps}| <= {tol} m/s) among {n_runs} runs ({n_ok} ok)")


def _best_record(row: pd.Series, run: int, err: float, tgt: MatchTarget, tol: float, require_settled: bool,
                 n_runs: int, n_ok: int, n_speed_ok: int) -> BestMatch:
    """The :class:`BestMatch` of the chosen ``row`` (a grid row) and the counts behind it."""
    return BestMatch(
        run=run, weights=tuple(float(row[c]) for c in weight_columns_of(row)), e_ref_j=float(row["e_ref_j"]),
        status=str(row["status"]), stride_m=float(row["stride_m"]), cadence_hz=float(row["cadence_hz"]),
        speed_mps=float(row["speed_mps"]), amplitude_mm=float(row["amplitude_mm"]),
        settling_time_s=float(row["settling_time_s"]), settled=bool(row["settled"]),
        stride_error_m=float(row["stride_m"]) - tgt.stride_m, cadence_error_hz=float(row["cadence_hz"]) - tgt.cadence_hz,
        amplitude_error_mm=None if tgt.amplitude_mm is None else float(row["amplitude_mm"]) - tgt.amplitude_mm,
        match_error=err, n_runs=n_runs, n_ok=n_ok, n_speed_ok=n_speed_ok,
        speed_tol_mps=tol, require_settled=bool(require_settled), target=tgt,
    )


def nearest_table4(best: Mapping[str, Any], participant: str | Participant) -> Table4Comparison:
    """How a result (``weights``, ``e_ref_j``) compares with the paper's Table 4 rows.

    E_ref is compared as the energy above each runner's own E_min (Table 3), since E_min
    differs by up to 240 J between participants. ``own``: the difference to the participant's
    own Table 4 row; ``nearest``: the row (of any participant) with the smallest max-norm weight
    difference, then the smallest |E_ref - E_min| difference.
    """
    return _nearest_table4(best, get_participant(participant))


def _nearest_table4(best: Mapping[str, Any], p: Participant) -> Table4Comparison:
    """:func:`nearest_table4` of a resolved participant."""
    above = float(best["e_ref_j"]) - p.e_min_j
    rows = []
    for name, q in PARTICIPANTS.items():
        dw = np.subtract(best["weights"][:3], q.table4_weights)  # (a four-tactic grid's w_p has no Table 4 value)
        rows.append(Table4Row(participant=name, table4_weights=q.table4_weights, table4_e_ref_j=q.table4_e_ref_j,
                              table4_e_above_min_j=q.table4_e_ref_j - q.e_min_j,
                              weight_diff=[round(float(x), 6) for x in dw],
                              max_weight_diff=round(float(np.abs(dw).max()), 6),
                              e_above_min_diff_j=round(above - (q.table4_e_ref_j - q.e_min_j), 6)))
    own = next((r for r in rows if r.participant == p.name), None)
    rows.sort(key=lambda r: (r.max_weight_diff, abs(r.e_above_min_diff_j)))
    return Table4Comparison(e_above_min_j=above, own=own, nearest=rows[0], all=rows)


def within_target(df: pd.DataFrame, participant_or_targets: Any, stride_tol_m: float = STRIDE_TOL_M,
                  cadence_tol_hz: float = CADENCE_TOL_HZ, speed_tol_mps: float = SPEED_TOL_MPS) -> np.ndarray:
    """Mask of the runs that meet the speed objective and the accuracy target
    (|stride error| <= 2 mm and |cadence error| <= 0.01 steps/s by default)."""
    return _within_target(df, match_target(participant_or_targets), stride_tol_m, cadence_tol_hz, speed_tol_mps)


def _within_target(df: pd.DataFrame, tgt: MatchTarget, stride_tol_m: float = STRIDE_TOL_M,
                   cadence_tol_hz: float = CADENCE_TOL_HZ, speed_tol_mps: float = SPEED_TOL_MPS) -> np.ndarray:
    """:func:`within_target` against a resolved target."""
    feasible = speed_objective(df, tgt.v_ref_mps, speed_tol_mps)
    return feasible & within_tolerance(df["stride_m"].to_numpy() - tgt.stride_m,
                                       df["cadence_hz"].to_numpy() - tgt.cadence_hz, stride_tol_m, cadence_tol_hz)


def summarize_grid(df: pd.DataFrame, participant: str | Participant,
                   speed_tol_mps: float = SPEED_TOL_MPS) -> GridSummary:
    """Counts per status, total simulated steps, best match and nearest Table 4 row."""
    p = get_participant(participant)
    base = {"participant": p.name, "n_runs": int(len(df)), "status_counts": status_counts(df),
            "total_steps": int(df["n_steps"].sum())}
    try:
        tgt = participant_target(p)  # (a participant without experimental targets: no best match)
        best = _best_match(df, tgt, speed_tol_mps, True, DEFAULT_MATCH)
    except ValueError as e:
        return GridSummary(**base, best=None, best_error=str(e))
    hit = _within_target(df, tgt, speed_tol_mps=speed_tol_mps)
    ranges = None
    if hit.any():
        sub = df[hit]
        ranges = {c: [float(sub[c].min()), float(sub[c].max())] for c in range_columns(df)}
    t4 = df[_table4_mask(df, p)]
    t4_run = None
    if len(t4):
        t4_run = _table4_run(t4.iloc[0])
    return GridSummary(**base, best=best, table4=_nearest_table4(best, p), n_within_target=int(hit.sum()),
                       within_target_ranges=ranges, table4_run=t4_run)


def _table4_mask(df: pd.DataFrame, p: Participant) -> np.ndarray:
    """The runs at the participant's own Table 4 setting (weights and E_ref); in a four-tactic grid
    with w_p = 0 (K_p = 0: T_p does nothing, the three tactics' run)."""
    m = np.isclose(df["e_ref_j"], p.table4_e_ref_j)
    for c, w in zip(WEIGHT_COLUMNS, p.table4_weights, strict=True):
        m &= np.isclose(df[c], w)
    if "w_p" in df:
        m &= df["w_p"].to_numpy() == 0.0
    return np.asarray(m)


def _table4_run(r: pd.Series) -> dict[str, Any]:
    return {k: (str(r[k]) if k == "status" else float(r[k]))
            for k in ("status", "stride_m", "cadence_hz", "speed_mps", "amplitude_mm")}


# --------------------------------------------------------------------------- incremental
def reducer_columns(weights: tuple[str, ...] = WEIGHT_COLUMNS) -> tuple[str, ...]:
    """The columns :class:`GridReducer` reads from a grid with these weight columns."""
    return ("run", *weights, "e_ref_j", "status", "stride_m", "cadence_hz", "speed_mps", "amplitude_mm",
            "settling_time_s", "settled", "n_steps")


REDUCER_COLUMNS = reducer_columns(WEIGHT_COLUMNS)
"""The columns :class:`GridReducer` reads (the SDs are not needed) of a three-tactic grid."""


class GridReducer:
    """The grid's summary computed shard by shard: :meth:`update` with each shard's rows (any
    order, each shard once), then :meth:`summary` / :meth:`best`. Memory: one shard plus a few
    scalars and one row, whatever the grid's size.

    The result is identical to the whole-DataFrame functions on the concatenated rows:
    ``summary()`` == :func:`summarize_grid` ``(df, participant, speed_tol_mps)`` (with
    ``targets=None`` and ``require_settled=True``), ``best()`` == :func:`best_match` ``(df, targets
    or participant, speed_tol_mps, require_settled)`` (same row, same tie-break: the smallest
    match error, then the lowest run index; a NaN error ranks last, as in ``np.lexsort``), and
    ``status_counts`` == :func:`status_counts` ``(df)``. Each shard's masks and errors are
    computed by the same functions on its rows, so every value is bit for bit the same.

    It takes the participant resolved (a :class:`Participant`, as a :class:`GridSpec` holds it):
    the entry points (:func:`agents.grid.run_grid`, :func:`summarize_stored`) resolve it once.
    """

    def __init__(self, participant: Participant, speed_tol_mps: float = SPEED_TOL_MPS,
                 require_settled: bool = True, targets: Any = None, match: Any = DEFAULT_MATCH):
        if not isinstance(participant, Participant):
            raise ValueError(f"GridReducer takes a resolved participant (slip_env.get_participant(name) or a "
                             f"GridSpec's participant), got {type(participant).__name__}")
        self.participant = participant
        self.match = check_match(match)
        self.target = participant_target(participant) if targets is None else match_target(targets)
        self.speed_tol_mps = check_range("speed_tol_mps", speed_tol_mps, 0.0, 10.0, True, True)
        self.require_settled = bool(require_settled)
        self.n_runs = 0
        self.status_counts = {name: 0 for name in STATUS_NAMES}
        self.total_steps = 0
        self.n_ok = 0
        self.n_speed_ok = 0
        self.n_within_target = 0
        self._ranges: dict[str, list[float]] = {}
        self._best: tuple[tuple[bool, float, int], pd.Series, float] | None = None
        self._t4: tuple[int, dict[str, Any]] | None = None

    def update(self, rows: pd.DataFrame | Any) -> "GridReducer":
        """Add one shard's rows (a DataFrame or a pyarrow Table with :data:`REDUCER_COLUMNS`)."""
        df = rows if isinstance(rows, pd.DataFrame) else rows.to_pandas()
        tgt, tol = self.target, self.speed_tol_mps
        self.n_runs += len(df)
        for name, n in status_counts(df).items():
            self.status_counts[name] += n
        self.total_steps += int(df["n_steps"].sum())
        self.n_ok += int((df["status"].astype(str) == "ok").to_numpy().sum())
        feasible = speed_objective(df, tgt.v_ref_mps, tol, self.require_settled)
        self.n_speed_ok += int(feasible.sum())
        if feasible.any():
            cand = df[feasible]
            err = _match_errors(cand, tgt, self.match)
            k = int(np.lexsort((cand["run"].to_numpy(), err))[0])
            e = float(err[k])
            key = (bool(np.isnan(e)), 0.0 if np.isnan(e) else e, int(cand["run"].iloc[k]))
            if self._best is None or key < self._best[0]:
                self._best = (key, cand.iloc[k].copy(), e)
        hit = _within_target(df, tgt, speed_tol_mps=tol)
        if hit.any():
            self.n_within_target += int(hit.sum())
            sub = df[hit]
            for c in range_columns(df):
                lo, hi = float(sub[c].min()), float(sub[c].max())
                old = self._ranges.get(c)
                self._ranges[c] = [lo, hi] if old is None else [float(np.fmin(old[0], lo)), float(np.fmax(old[1], hi))]
        t4 = df[_table4_mask(df, self.participant)]
        if len(t4):
            run = int(t4["run"].iloc[0])
            if self._t4 is None or run < self._t4[0]:
                self._t4 = (run, _table4_run(t4.iloc[0]))
        return self

    def best(self) -> BestMatch:
        """The best match so far (:func:`best_match`); ValueError if no run meets the speed objective."""
        if self._best is None:
            raise ValueError(_no_feasible_message(self.target, self.speed_tol_mps, self.require_settled,
                                                  self.n_runs, self.n_ok))
        (_, _, run), row, err = self._best
        return _best_record(row, run, err, self.target, self.speed_tol_mps, self.require_settled, self.n_runs,
                            self.n_ok, self.n_speed_ok)

    def summary(self) -> GridSummary:
        """The grid's summary so far (:func:`summarize_grid`)."""
        p = self.participant
        base = {"participant": p.name, "n_runs": self.n_runs, "status_counts": dict(self.status_counts),
                "total_steps": self.total_steps}
        try:
            best = self.best()
        except ValueError as e:
            return GridSummary(**base, best=None, best_error=str(e))
        ranges = {c: list(v) for c, v in self._ranges.items()} if self.n_within_target else None
        return GridSummary(**base, best=best, table4=_nearest_table4(best, p), n_within_target=self.n_within_target,
                           within_target_ranges=ranges, table4_run=None if self._t4 is None else dict(self._t4[1]))


def summarize_stored(out_dir: Any, spec_or_participant: Any, *spec_args: Any, speed_tol_mps: float = SPEED_TOL_MPS,
                     require_settled: bool = True, targets: Any = None, match: Any = DEFAULT_MATCH,
                     **spec_kwargs: Any) -> GridReducer | None:
    """The :class:`GridReducer` of a stored grid, read shard by shard (only
    :data:`REDUCER_COLUMNS`), or None unless every shard is finished (checksums verified, as
    :func:`agents.grid.load_grid`). ``.summary()`` and ``.best()`` then give what
    :func:`summarize_grid` and :func:`best_match` give on the whole grid."""
    from .spec import as_spec
    from .stored import grid_store

    spec = as_spec(spec_or_participant, *spec_args, **spec_kwargs)
    red = GridReducer(spec.participant, speed_tol_mps, require_settled, targets, match)
    store = grid_store(spec, out_dir)
    if not store.manifest_path.exists() or len(store.finished()) != spec.n_shards:
        return None
    for _, table in store.iter_tables(columns=reducer_columns(spec.weight_columns)):
        red.update(table)
    return red
