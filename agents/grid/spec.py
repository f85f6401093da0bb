"""What one grid is: its axes (section 3.2.3), its settings and the signature under which it is
stored (:class:`GridSpec`), and the order of its runs."""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import slip_env
from slip_env.checks import check_int, check_name, check_range
from slip_env.model.options import DEFAULT_OPTIONS, ModelOptions
from slip_env.model.participants import WEIGHT_RANGE, Participant, get_participant, weight_labels
from slip_env.simulate import DEFAULT_DURATION_S, check_duration
from slip_env.strategy import E_REF_SPAN_J

# Section 3.2.3 of the paper: weights 0.0 <= w <= 2.0 in steps of 0.1; E_ref every 1 J
# ("1 Nm") from E_min up to E_min + 300 J.
W_MAX = WEIGHT_RANGE[1]
DEFAULT_W_STEP = 0.1
DEFAULT_E_STEP_J = 1.0
DEFAULT_E_SPAN_J = E_REF_SPAN_J
DEFAULT_SHARD_RUNS = 4096
MAX_RUNS = 10**10
MAX_AXIS_VALUES = 10**6
"""Most values of one grid axis (E_ref: e_span / e_step + 1): its array is built in memory (8 MB)."""
MAX_SHARDS = 100_000
"""Most shards of one grid: the store's manifest lists every shard's checksum and is rewritten
with each shard, and the plan lists the shards still to do (checked before anything is built)."""
SCHEMA_VERSION = 1

WEIGHT_COLUMNS = weight_labels(3)
"""The tactic weights of the paper's grid, one grid axis each (all on the same ``w_values``), in run
order. Code that handles a grid's weights takes them from :func:`weight_columns` (or a spec's
``weight_columns``), not from a literal list of three."""

WEIGHT_COLUMNS_P = weight_labels(4)
"""The weights of a four-tactic grid (``options.potential_tactic`` on): the paper's three, then w_p."""


def weight_columns(options: ModelOptions = DEFAULT_OPTIONS) -> tuple[str, ...]:
    """The weight columns of a grid with these options: one per tactic (``options.weight_labels``:
    :data:`WEIGHT_COLUMNS`, or :data:`WEIGHT_COLUMNS_P` with the fourth tactic)."""
    return options.weight_labels


def grid_columns(weights: tuple[str, ...] = WEIGHT_COLUMNS) -> tuple[str, ...]:
    """The columns of a grid table whose weight columns are ``weights``."""
    return ("run", *weights, "e_ref_j", "status", "stride_m", "stride_sd_m", "cadence_hz", "cadence_sd_hz",
            "speed_mps", "speed_sd_mps", "amplitude_mm", "amplitude_sd_mm", "settling_time_s", "settled", "n_steps")


GRID_COLUMNS = grid_columns(WEIGHT_COLUMNS)
"""Columns of a (three-tactic) grid table; a four-tactic grid has ``w_p`` after ``w_f``. Units:
weights dimensionless, J, m, steps/s (``cadence_hz``), m/s, mm, s; ``status`` is one of
``slip_env.model.options.STATUS_NAMES``; ``n_steps`` counts the simulated steps of the run (its
cost). Means/SDs are over the last ``window_s`` (20 s) of the run."""


# --------------------------------------------------------------------------- axes
def _check_steps(w_step: float, e_step: float, e_span: float) -> tuple[float, float, float]:
    w_step = check_range("w_step", w_step, 0.0, W_MAX, False, True)
    e_step = check_range("e_step", e_step, 0.0, 1e5, False, True)
    e_span = check_range("e_span", e_span, 0.0, 1e5, True, True)
    return w_step, e_step, e_span


def _count(span: float, step: float) -> int:
    return int(math.floor(span / step + 1e-9)) + 1


def grid_axes(participant: str | Participant, w_step: float = DEFAULT_W_STEP, e_step: float = DEFAULT_E_STEP_J,
              e_span: float = DEFAULT_E_SPAN_J, n_weights: int = len(WEIGHT_COLUMNS)) -> tuple[np.ndarray, np.ndarray]:
    """The grid's axes: ``(w_values, e_values)``.

    ``w_values`` = 0, w_step, ... up to 2.0 (section 3.2.3; the same axis for w_k, w_theta and
    w_f); ``e_values`` (J) = E_min, E_min + e_step, ... up to E_min + e_span, with E_min the
    participant's ``e_min_j`` (Table 3). Defaults are the paper's: 21 weights and 301 energies.

    Args:
        w_step: weight step, (0, 2].
        e_step: energy step (J), > 0.
        e_span: energy span above E_min (J), >= 0.
    """
    return _axes(get_participant(participant).e_min_j, *_check_steps(w_step, e_step, e_span), n_weights)


def _axes(e_min_j: float, w_step: float, e_step: float, e_span: float, n_weights: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`grid_axes` of a participant whose E_min is ``e_min_j``, with checked steps."""
    n_w = _count(W_MAX, w_step)
    n_e = _count(e_span, e_step)
    k = n_weights
    if n_e > MAX_AXIS_VALUES:
        raise ValueError(f"e_span / e_step gives {n_e:,} E_ref values, more than {MAX_AXIS_VALUES:,}; "
                         "increase e_step or decrease e_span")
    if n_w**k * n_e > MAX_RUNS:
        raise ValueError(f"grid of {n_w}^{k} x {n_e} = {n_w**k * n_e:,} runs is too large (max {MAX_RUNS:,}); "
                         "increase w_step or e_step")
    w = np.round(np.arange(n_w) * w_step, 10)
    e = np.round(e_min_j + np.arange(n_e) * e_step, 9)
    return w, e


# --------------------------------------------------------------------------- spec
CODE_FILES = ("model/kernel.py", "model/step.py", "model/integrator.py", "model/integrator_dense.py",
              "model/dynamics.py", "model/dop853.py", "model/dop853_steps.py", "model/layout.py", "model/indices.py",
              "model/options.py", "model/tactics.py", "simulate.py")
"""Simulator sources whose bytes enter a grid's signature (:func:`code_fingerprint`)."""


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """SHA-256 (first 16 hex digits) of the simulator sources that determine a run's result
    (:data:`CODE_FILES` of ``slip_env``). Any edit there starts a new grid instead of mixing
    results of two simulator versions; the old grid stays on disk."""
    h = hashlib.sha256()
    base = Path(slip_env.__file__).parent
    for name in CODE_FILES:
        h.update(name.encode() + b"\0" + (base / name).read_bytes())
    return h.hexdigest()[:16]


@dataclass(frozen=True)
class GridSpec:
    """Everything that defines one grid (and so its storage signature)."""

    participant: Participant
    w_step: float
    e_step: float
    e_span: float
    duration_s: float
    options: ModelOptions
    shard_runs: int
    w_values: np.ndarray = dataclasses.field(repr=False, compare=False)
    e_values: np.ndarray = dataclasses.field(repr=False, compare=False)

    @classmethod
    def build(cls, participant: str | Participant, w_step: float = DEFAULT_W_STEP,
              e_step: float = DEFAULT_E_STEP_J, e_span: float = DEFAULT_E_SPAN_J,
              duration_s: float = DEFAULT_DURATION_S, *, options: ModelOptions = DEFAULT_OPTIONS,
              shard_runs: int = DEFAULT_SHARD_RUNS) -> "GridSpec":
        p = get_participant(participant)
        w_step, e_step, e_span = _check_steps(w_step, e_step, e_span)
        duration_s = check_duration(duration_s)
        if not isinstance(options, ModelOptions):
            raise ValueError(f"options must be a slip_env.model.options.ModelOptions, got {type(options).__name__}")
        shard_runs = check_int("shard_runs", shard_runs, 1, 10**7)
        n_runs = _count(W_MAX, w_step) ** len(weight_columns(options)) * _count(e_span, e_step)
        if n_runs <= MAX_RUNS and -(-n_runs // shard_runs) > MAX_SHARDS:
            raise ValueError(f"a grid of {n_runs:,} runs in shards of {shard_runs:,} runs is "
                             f"{-(-n_runs // shard_runs):,} shards, more than {MAX_SHARDS:,}; increase shard_runs "
                             f"(--shard-runs) to at least {-(-n_runs // MAX_SHARDS):,}")
        w, e = _axes(p.e_min_j, w_step, e_step, e_span, len(weight_columns(options)))
        return cls(p, w_step, e_step, e_span, duration_s, options, int(shard_runs), w, e)

    @property
    def weight_columns(self) -> tuple[str, ...]:
        """The grid's weight axes: w_k, w_theta, w_f (and w_p with the fourth tactic)."""
        return weight_columns(self.options)

    @property
    def columns(self) -> tuple[str, ...]:
        """The columns of the grid's tables (:func:`grid_columns`)."""
        return grid_columns(self.weight_columns)

    @property
    def shape(self) -> tuple[int, ...]:
        """``(n_w, ..., n_w, n_e)``: one axis per weight column, then E_ref."""
        return (len(self.w_values),) * len(self.weight_columns) + (len(self.e_values),)

    @property
    def n_runs(self) -> int:
        return int(np.prod(self.shape, dtype=np.int64))

    @property
    def n_shards(self) -> int:
        return -(-self.n_runs // self.shard_runs)

    def shard_range(self, i: int) -> tuple[int, int]:
        start = i * self.shard_runs
        return start, min(start + self.shard_runs, self.n_runs)

    def rows_of(self, i: int) -> int:
        a, b = self.shard_range(i)
        return b - a

    def signature(self) -> dict[str, Any]:
        return {
            "schema": SCHEMA_VERSION,
            "sliprun_version": slip_env.__version__,
            "code": code_fingerprint(),
            "participant": self.participant.to_toml_dict(),
            "w_step": self.w_step, "e_step_j": self.e_step, "e_span_j": self.e_span,
            "duration_s": self.duration_s,
            "options": dataclasses.asdict(self.options),
            "shard_runs": self.shard_runs,
        }

    def digest(self) -> str:
        text = json.dumps(self.signature(), sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    def dirname(self) -> str:
        return f"w{self.w_step:g}_e{self.e_step:g}_s{self.e_span:g}_d{self.duration_s:g}_{self.digest()}"

    def root(self, out_dir: str | Path) -> Path:
        """``<out_dir>/<participant name>/<dirname>``: always inside ``out_dir``
        (:func:`participant_dir`)."""
        return participant_dir(out_dir, self.participant) / self.dirname()

    def manifest(self) -> dict[str, Any]:
        return {
            **self.signature(),
            "participant_name": self.participant.name,
            "e_min_j": self.participant.e_min_j,
            "shape": dict(zip((*self.weight_columns, "e_ref_j"), self.shape)),
            "w_values": self.w_values.tolist(),
            "e_values_j": [float(self.e_values[0]), float(self.e_values[-1])],
            "n_runs": self.n_runs, "n_shards": self.n_shards,
            "order": _order_text(self.weight_columns),
            "columns": list(self.columns),
        }


def _order_text(weights: tuple[str, ...] = WEIGHT_COLUMNS) -> str:
    """The manifest's description of the run order (for the three weights: "C order over (w_k,
    w_theta, w_f, e_ref_j); run = ((i_k*n_w + i_theta)*n_w + i_f)*n_e + i_e")."""
    idx = [f"i_{c[2:]}" for c in weights]
    expr = idx[0]
    for i in idx[1:]:
        expr = f"({expr}*n_w + {i})"
    return f"C order over ({', '.join((*weights, 'e_ref_j'))}); run = {expr}*n_e + i_e"


def participant_dir(out_dir: str | Path, participant: Participant) -> Path:
    """``<out_dir>/<participant.name>``: where that participant's grids are stored. The name is
    checked again here (:func:`slip_env.checks.check_name`, as when the participant was made),
    so the directory is one component below ``out_dir``, never outside it."""
    return Path(out_dir) / check_name("participant name", participant.name)


def combos(w_values: np.ndarray, e_values: np.ndarray, start: int, stop: int,
           n_weights: int = len(WEIGHT_COLUMNS)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Runs ``start..stop-1`` of the grid: ``(run index, weights (n, n_weights), e_ref_j (n,))``."""
    n_w, n_e = len(w_values), len(e_values)
    run = np.arange(start, stop, dtype=np.int64)
    *i_w, i_e = np.unravel_index(run, (n_w,) * n_weights + (n_e,))
    weights = np.stack([w_values[i] for i in i_w], axis=1)
    return run, weights, e_values[i_e]


def as_spec(spec_or_participant: GridSpec | str | Participant, *args: Any, **kwargs: Any) -> GridSpec:
    """``spec_or_participant`` if it is a :class:`GridSpec` (then no further arguments), else
    ``GridSpec.build(spec_or_participant, *args, **kwargs)``: the functions that take a grid take
    either, so the spec's arguments are defined once, in :meth:`GridSpec.build`."""
    if isinstance(spec_or_participant, GridSpec):
        if args or kwargs:
            raise ValueError("pass either a GridSpec or the participant and grid settings, not both")
        return spec_or_participant
    return GridSpec.build(spec_or_participant, *args, **kwargs)
