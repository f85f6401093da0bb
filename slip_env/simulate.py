"""Public simulation API: one run (fast or reference integrator) and batches of runs.

Tuners (grid search, CMA-ES) and the environment use only this module and
:mod:`slip_env.model.kernel`'s array layouts; nothing here knows about Gymnasium.

Example::

    from slip_env import simulate, get_participant
    run = simulate("P1", weights=(0.6, 1.2, 0.6), e_ref_j=936)
    run.summary.stride_m, run.summary.cadence_hz
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar, Iterable, Sequence

import numpy as np

from .model import kernel as K
from .model.layout import RECORD, SUMMARY
from .model.options import DEFAULT_OPTIONS, POTENTIAL_TACTICS, STANCE_SCHEMES, STATUS_NAMES, ModelOptions
from .checks import check_range, check_range_text
from .strategy import Strategy
from .model.participants import G_MPS2, Participant, check_weights, get_participant

INTEGRATORS = ("fast", "reference")
E_REF_RANGE = (0.0, 1e5)
"""Allowed E_ref (J): (0, 100000]."""
DURATION_RANGE = (0.0, 3600.0)
"""Allowed simulated duration (s): (0, 3600]."""


def max_threads() -> int:
    """Most numba threads a batch runs on: ``numba.config.NUMBA_NUM_THREADS`` (this machine's cores,
    unless the environment variable sets it). A batch asked for more runs on this many."""
    import numba

    return int(numba.config.NUMBA_NUM_THREADS)


def check_threads(name: str, value: Any) -> int:
    """``value`` as a thread count in [1, :func:`max_threads`], else ValueError naming ``name`` and
    the range: what a command checks before any work, instead of running on fewer threads than
    it was given."""
    from .checks import check_int

    try:
        return check_int(name, value, 1, max_threads())
    except ValueError as e:
        raise ValueError(f"{e} (the numba threads of this machine; the NUMBA_NUM_THREADS environment variable "
                         "sets them)") from None


def check_duration(value: Any, name: str = "duration_s", *, text: bool = False) -> float:
    """A simulated duration (s) checked against :data:`DURATION_RANGE` ((0, 3600]): the rule every
    entry point applies (ValueError naming ``name`` and the range). ``text``: a command-line value,
    whose text is parsed as a number here (:func:`slip_env.checks.check_range_text`)."""
    if text:
        return check_range_text(name, value, *DURATION_RANGE, False, True)
    return check_range(name, value, *DURATION_RANGE, False, True)

AMPLITUDE_REF_RANGE = (0.0, 1.0)
"""Allowed amplitude reference of the fourth tactic (m): (0, 1]."""
DEFAULT_DURATION_S = 60.0
"""Length of a run (s): the paper's 60 s runs (section 3.2.3)."""
RUN_CHUNK_S = 60.0
"""Simulated time :func:`simulate` advances per compiled call (s): between calls Python sees
Ctrl-C, and a chunk's work is bounded (docs/MODEL.md, "Falls and failures"). Runs of up to 60 s
are one call; the result does not depend on the chunking."""
STOP_POLL_S = 0.05
"""How often :func:`simulate_batch` wakes up to let Python see Ctrl-C while the batch runs (s)."""


# --------------------------------------------------------------------------- arrays
def amplitude_ref(p: Participant, amplitude_ref_m: float | None = None) -> float:
    """The fourth tactic's amplitude reference A_ref (m): ``amplitude_ref_m``, or the participant's
    experimental amplitude (Table 5, or its TOML's [experiment])."""
    if amplitude_ref_m is not None:
        return check_range("amplitude_ref_m", amplitude_ref_m, *AMPLITUDE_REF_RANGE, False, True)
    if p.experiment is None:
        raise ValueError(f"amplitude_ref_m is needed for participant {p.name!r}: it has no experimental amplitude "
                         "([experiment] in its TOML)")
    return p.experiment.amplitude_mm * 1e-3


def make_params(p: Participant, weights: Sequence[float] = (1.0, 1.0, 1.0), e_ref_j: float | None = None,
                options: ModelOptions = DEFAULT_OPTIONS, duration_s: float = DEFAULT_DURATION_S,
                amplitude_ref_m: float | None = None) -> np.ndarray:
    """Kernel parameter vector (layout ``kernel.P_*``) for one run; validates its inputs.

    ``e_ref_j=None`` takes the participant's Table 4 E_ref. With ``options.potential_tactic`` on,
    ``weights`` has four entries (w_p last) and ``amplitude_ref_m`` (None: the participant's
    experimental amplitude) is T_p's reference.
    """
    w = check_weights(weights, labels=options.weight_labels)
    e_ref = p.table4_e_ref_j if e_ref_j is None else check_range("e_ref_j", e_ref_j, *E_REF_RANGE, False, True)
    dur = check_duration(duration_s)
    _, speed, evinit, takeoff, amp, _ = options.codes
    par = np.zeros(K.NP)
    par[K.P_M] = p.mass_kg
    par[K.P_C] = p.c_ns_per_m
    par[K.P_L0] = p.l0_m
    par[K.P_G] = G_MPS2
    par[K.P_VREF] = p.v_ref_mps
    par[K.P_EREF] = e_ref
    par[K.P_FLOOR] = options.floor_frac * p.l0_m
    par[K.P_MAXST] = options.max_stance_s
    par[K.P_DT] = options.dt_s
    par[K.P_SPEED] = speed
    par[K.P_EVINIT] = evinit
    par[K.P_TAKEOFF] = takeoff
    par[K.P_AMP] = amp
    par[K.P_DUR] = dur
    par[K.P_WINDOW] = options.window_s
    par[K.P_SETTLE] = options.settle_tol
    if options.potential_tactic != "off":
        par[K.P_PMODE] = POTENTIAL_TACTICS.index(options.potential_tactic)
        par[K.P_AREF] = amplitude_ref(p, amplitude_ref_m)
    par[K.P_SCHEME] = STANCE_SCHEMES.index(options.stance_scheme)
    set_tactics(par, p, w, options)
    return par


def make_state(p: Participant, par: np.ndarray) -> np.ndarray:
    """Kernel state vector (layout ``kernel.S_*``) at the initial apex of Table 2."""
    state = np.zeros(K.NS)
    K.init_state(par, p.k_n_per_m, p.theta0_rad, p.f_in0_n, 0.0, p.y0_m, p.vx0_mps, state)
    return state


def set_tactics(par: np.ndarray, p: Participant, weights: Sequence[float], options: ModelOptions) -> None:
    """Write the run's tactic table into a parameter vector: one row per tactic of ``options``
    (:meth:`~slip_env.model.tactics.Tactic.kernel_row`, K_j = w_j K_j_base, Eq. 8-10), in the
    weights' order (weights not validated)."""
    tactics = options.tactics
    par[K.P_NTAC] = len(tactics)
    for j, (tactic, w) in enumerate(zip(tactics, weights, strict=True)):
        row = K.P_TACTICS + j * K.NTC
        par[row: row + K.NTC] = tactic.kernel_row(p, options, w)


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class Summary:
    """Steady-state summary of one run (window: the last ``window_s`` seconds).

    The :data:`WINDOW_FIELDS` are statistics of the steady window's steps. A run with no step in
    its window (``n_window == 0``: a fall in the first steps, or a run shorter than one step) has
    none: the compiled kernel leaves them at 0.0 in the attributes, and :meth:`as_dict` (the JSON
    of ``simulate --json``, ``reproduce --json``) gives ``None`` (``null``) for them.
    """

    status: str
    stride_m: float
    stride_sd_m: float
    cadence_hz: float
    cadence_sd_hz: float
    speed_mps: float
    speed_sd_mps: float
    amplitude_mm: float
    amplitude_sd_mm: float
    settling_time_s: float
    settled: bool
    n_steps: int
    n_window: int
    t_end_s: float
    energy_mean_j: float
    k_end_n_per_m: float
    theta_end_deg: float
    f_in_end_n: float

    @classmethod
    def from_array(cls, u: np.ndarray) -> "Summary":
        return cls(
            status=STATUS_NAMES[int(u[K.U_STATUS])],
            stride_m=float(u[K.U_STRIDE]), stride_sd_m=float(u[K.U_STRIDE_SD]),
            cadence_hz=float(u[K.U_CAD]), cadence_sd_hz=float(u[K.U_CAD_SD]),
            speed_mps=float(u[K.U_SPEED]), speed_sd_mps=float(u[K.U_SPEED_SD]),
            amplitude_mm=float(u[K.U_AMP]) * 1e3, amplitude_sd_mm=float(u[K.U_AMP_SD]) * 1e3,
            settling_time_s=float(u[K.U_SETTLE]), settled=bool(u[K.U_SETTLED]),
            n_steps=int(u[K.U_NSTEPS]), n_window=int(u[K.U_NWIN]), t_end_s=float(u[K.U_T_END]),
            energy_mean_j=float(u[K.U_E_MEAN]), k_end_n_per_m=float(u[K.U_K_END]),
            theta_end_deg=math.degrees(float(u[K.U_TH_END])), f_in_end_n=float(u[K.U_F_END]),
        )

    WINDOW_FIELDS: ClassVar[tuple[str, ...]] = (
        "stride_m", "stride_sd_m", "cadence_hz", "cadence_sd_hz", "speed_mps", "speed_sd_mps", "amplitude_mm",
        "amplitude_sd_mm", "settling_time_s", "energy_mean_j")
    """The statistics of the steady window's steps (undefined when ``n_window == 0``)."""

    def as_dict(self) -> dict[str, Any]:
        """Every field; the :data:`WINDOW_FIELDS` are None when the window holds no step."""
        d = asdict(self)
        if self.n_window == 0:
            d.update(dict.fromkeys(self.WINDOW_FIELDS))
        return d


STRIDE_JSON_FIELDS = {name: RECORD.index(name) for name in (
    "touchdown_time_s", "touchdown_x_m", "liftoff_time_s", "apex_time_s", "apex_height_m", "apex_speed_mps",
    "min_height_m", "speed_mps", "energy_j", "k_n_per_m", "f_in_n", "stride_m", "period_s", "amplitude_m")}
"""The record entries of a step in the JSON of ``simulate --json`` (with ``theta_deg`` added)."""


@dataclass
class RunResult:
    """One simulated run: per-step records (array of shape (n_steps, kernel.NR)) and summary.

    For a run that failed, the last record is the failing step's partial record (entries the
    step never reached are 0, never NaN); :attr:`n_complete` counts the complete steps.
    """

    participant: Participant
    weights: tuple[float, ...]
    e_ref_j: float
    duration_s: float
    options: ModelOptions
    integrator: str
    records: np.ndarray
    summary: Summary
    wall_s: float = 0.0
    params: np.ndarray = field(default_factory=lambda: np.zeros(K.NP), repr=False)

    @property
    def status(self) -> str:
        return self.summary.status

    @property
    def strategy(self) -> Strategy:
        """The run's constant strategy (weights and E_ref)."""
        return Strategy(self.weights, self.e_ref_j)

    @property
    def n_complete(self) -> int:
        """Number of complete steps (a failing last step is excluded)."""
        return len(self.records) if self.status == "ok" else max(len(self.records) - 1, 0)

    def column(self, name: str) -> np.ndarray:
        """A record column by field name (``layout.RECORD``), complete steps only."""
        return self.records[: self.n_complete, RECORD.index(name)]

    def strides(self) -> list[dict[str, float]]:
        out = []
        for r in self.records[: self.n_complete]:
            d = {key: float(r[idx]) for key, idx in STRIDE_JSON_FIELDS.items()}
            d["theta_deg"] = math.degrees(float(r[K.R_TH]))
            out.append(d)
        return out

    def to_json_dict(self) -> dict[str, Any]:
        return {
            "participant": self.participant.name,
            "weights": list(self.weights),
            "e_ref_j": self.e_ref_j,
            "duration_s": self.duration_s,
            "integrator": self.integrator,
            "options": self.options.as_dict(),
            "status": self.status,
            "strides": self.strides(),
            "summary": self.summary.as_dict(),
            "wall_s": self.wall_s,
        }


# --------------------------------------------------------------------------- runs
def simulate(participant: str | Participant = "P1", weights: Sequence[float] | Strategy | None = None,
             e_ref_j: float | None = None, *, duration_s: float = DEFAULT_DURATION_S, options: ModelOptions = DEFAULT_OPTIONS,
             integrator: str = "fast", amplitude_ref_m: float | None = None, **overrides: Any) -> RunResult:
    """Simulate one run from the participant's initial apex (Table 2).

    Args:
        participant: ``"P1"``..``"P4"``, a TOML path or a :class:`Participant`.
        weights: (w_k, w_theta, w_f) in [0, 2]; ``None`` = the Table 4 weights. With
            ``options.potential_tactic`` on, (w_k, w_theta, w_f, w_p); ``None`` = Table 4's and w_p 1
            (the weights of any further tactic: 1). Or a :class:`~slip_env.strategy.Strategy`, which
            carries E_ref too (then ``e_ref_j`` is not given).
        e_ref_j: reference energy (J); ``None`` = Table 4's E_ref.
        duration_s: simulated time (s), (0, 3600].
        options: open modelling choices (:class:`ModelOptions`).
        integrator: ``"fast"`` (compiled kernel) or ``"reference"`` (scipy solve_ivp).
        amplitude_ref_m: the fourth tactic's amplitude reference (m); None = the participant's
            experimental amplitude. Only with the tactic on.
        **overrides: participant parameters (``m``, ``k``, ``c``, ``L0``, ...).
    """
    if isinstance(weights, Strategy):
        if e_ref_j is not None:
            raise ValueError("e_ref_j is given twice: by the Strategy and by e_ref_j")
        weights, e_ref_j = weights.weights, weights.e_ref_j
    p = get_participant(participant, **overrides)
    nt = options.n_tactics
    if amplitude_ref_m is not None and options.potential_tactic == "off":
        raise ValueError("amplitude_ref_m is given only with the potential_tactic option on")
    if weights is None:
        w = p.table4_weights + (1.0,) * (nt - 3)
    else:
        w = check_weights(weights, labels=options.weight_labels)
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator must be one of {', '.join(INTEGRATORS)}; got {integrator!r}")
    par = make_params(p, w, e_ref_j, options, duration_s, amplitude_ref_m)  # (checks the duration and E_ref)
    K.COMPILE_NOTICE.before(K.run_until if integrator == "fast" else K.summarize)  # (a cold cache: one line)
    state = make_state(p, par)
    recs = np.zeros((K.max_steps_for(duration_s), K.NR))
    t0 = time.perf_counter()
    if integrator == "fast":
        status, n = _run_chunked(par, state, recs)
    else:
        from .model.reference import run_one_reference

        status, n = run_one_reference(par, state, recs, options.rtol)
    wall = time.perf_counter() - t0
    if status != K.ST_OK and n > 0:
        # the failing step's record is partial (documented): never expose a non-finite entry
        last = recs[n - 1]
        last[~np.isfinite(last)] = 0.0
    u = np.zeros(K.NU)
    K.summarize(recs, n, status, par, state, u)
    return RunResult(p, tuple(w), float(par[K.P_EREF]), float(duration_s), options, integrator,
                     recs[:n].copy(), Summary.from_array(u), wall, par)


_NEVER_STOP = np.zeros(1, dtype=np.uint8)

def _run_chunked(par: np.ndarray, state: np.ndarray, recs: np.ndarray) -> tuple[int, int]:
    """``kernel.run_one`` in calls of RUN_CHUNK_S simulated seconds each (same result)."""
    n = 0
    t_stop = RUN_CHUNK_S
    while True:
        status, n = K.run_until(par, state, recs, n, t_stop, _NEVER_STOP)
        if status != K.ST_OK or n >= recs.shape[0] or state[K.S_T] >= par[K.P_DUR]:
            return status, n
        t_stop += RUN_CHUNK_S


class BatchStopped(Exception):
    """A batch stopped by its ``stop`` event (:func:`simulate_batch`)."""


def _run_batch_interruptibly(params: np.ndarray, states: np.ndarray, max_steps: int, summaries: np.ndarray,
                             recs: np.ndarray, store: bool, threads: int | None,
                             stop_event: threading.Event | None = None) -> np.ndarray:
    """``kernel.run_batch`` on a helper thread (it releases the GIL) while this thread waits, so
    that Ctrl-C (KeyboardInterrupt, or any exception raised here) stops the batch within one
    running step: the kernel sees ``stop`` set, returns, and the exception goes on. Rows not
    summarized keep their preset status -1."""
    import numba

    stop = np.zeros(1, dtype=np.uint8)
    result: dict[str, Any] = {}
    # numba's thread count is a per-thread setting: the caller's (or ``threads``), set where the kernel runs
    n_threads = numba.get_num_threads() if threads is None else max(1, min(int(threads), max_threads()))

    def work() -> None:
        try:
            numba.set_num_threads(n_threads)
            result["nsteps"] = K.run_batch(params, states, max_steps, summaries, recs, store, stop)
        except BaseException as e:  # re-raised in the calling thread
            result["error"] = e

    worker = threading.Thread(target=work, name="slip-batch", daemon=True)
    worker.start()
    try:
        while worker.is_alive():
            worker.join(STOP_POLL_S)
            if stop_event is not None and stop_event.is_set():
                raise BatchStopped("the batch was stopped")
    except BaseException:
        stop[0] = 1
        worker.join()
        raise
    if "error" in result:
        raise result["error"]
    return result["nsteps"]


def simulate_batch(participants: Participant | str | Sequence[Participant | str], weights: np.ndarray,
                   e_ref_j: np.ndarray, *, duration_s: float = DEFAULT_DURATION_S, options: ModelOptions = DEFAULT_OPTIONS,
                   threads: int | None = None, records: bool = False,
                   amplitude_ref_m: float | None = None, stop: threading.Event | None = None) -> dict[str, np.ndarray]:
    """Run a batch of (participant, weights, E_ref) combinations in one compiled call.

    Args:
        participants: one participant for all rows, or one per row.
        weights: (N, 3) array of (w_k, w_theta, w_f) in [0, 2]; (N, 4) with w_p when
            ``options.potential_tactic`` is on.
        e_ref_j: (N,) reference energies (J).
        threads: numba threads to use (default: all).
        records: also return per-step records ``"records"`` (N, max_steps, NR) and ``"n_steps"``.
        amplitude_ref_m: the fourth tactic's amplitude reference for every row (m); None = each
            participant's experimental amplitude. Only with the tactic on.
        stop: an event another thread may set to stop the batch within one running step, as
            Ctrl-C does (:class:`BatchStopped`, nothing returned); for a batch run on a thread
            of its own, which Ctrl-C does not reach.

    Returns a dict of (N,) arrays keyed by ``kernel.SUMMARY_FIELDS`` (SI units; amplitude in m)
    plus ``"status_name"``. Every row is what :func:`simulate` gives for it. Ctrl-C stops the
    batch within one running step (KeyboardInterrupt, nothing returned); a row the kernel did not
    finish (it cannot raise for validated inputs, but an exception inside a numba thread is lost,
    numba issue #2811) raises RuntimeError instead of coming back as an "ok" row.
    """
    nt = options.n_tactics
    labels = ", ".join(options.weight_labels)
    if amplitude_ref_m is not None and options.potential_tactic == "off":
        raise ValueError("amplitude_ref_m is given only with the potential_tactic option on")
    raw = np.asarray(weights)
    if raw.dtype.kind not in "iuf":  # strings, bools, objects: not coerced to numbers
        raise ValueError(f"weights must be an (N, {nt}) array of numbers ({labels}); "
                         f"got dtype {raw.dtype}")
    w = np.ascontiguousarray(raw, dtype=np.float64)
    if w.ndim != 2 or w.shape[1] != nt:  # a flat (N * nt,) array is refused, never reshaped into rows
        raise ValueError(f"weights must be an (N, {nt}) array ({labels}); got shape "
                             f"{tuple(np.shape(weights))}")
    if np.asarray(e_ref_j).dtype.kind not in "iuf":
        raise ValueError(f"e_ref_j must be numbers (J); got dtype {np.asarray(e_ref_j).dtype}")
    e = np.ascontiguousarray(e_ref_j, dtype=np.float64).reshape(-1)
    n = w.shape[0]
    if e.shape[0] != n:
        raise ValueError(f"e_ref_j has {e.shape[0]} entries but weights has {n} rows")
    bad_w = ~(np.isfinite(w) & (w >= 0.0) & (w <= 2.0)).all(axis=1)
    if bad_w.any():
        i = int(np.flatnonzero(bad_w)[0])
        raise ValueError(f"weights must be finite and in [0, 2]; row {i} is {w[i].tolist()}")
    bad_e = ~(np.isfinite(e) & (e > E_REF_RANGE[0]) & (e <= E_REF_RANGE[1]))
    if bad_e.any():
        i = int(np.flatnonzero(bad_e)[0])
        raise ValueError(f"e_ref_j must be finite and in ({E_REF_RANGE[0]:g}, {E_REF_RANGE[1]:g}] J; row {i} is {e[i]!r}")
    if isinstance(participants, (str, Participant)):
        plist = [get_participant(participants)] * n
    else:
        plist = [get_participant(q) for q in participants]
        if len(plist) != n:
            raise ValueError(f"{len(plist)} participants for {n} rows")
    params, states, bases = _batch_rows(plist, nt, options, duration_s, amplitude_ref_m)
    params[:, K.P_TACTICS + K.TC_GAIN: K.P_TACTICS + nt * K.NTC: K.NTC] = w * bases  # K_j = w_j K_j_base (Tactic.kernel_row)
    params[:, K.P_EREF] = e
    K.COMPILE_NOTICE.before(K.run_batch)  # (a cold cache: one line, once the arguments are checked)
    max_steps = K.max_steps_for(duration_s)
    summaries = np.zeros((n, K.NU))
    summaries[:, K.U_STATUS] = -1.0  # written by the kernel when a row's run is complete
    recs = np.zeros((n, max_steps, K.NR)) if records else np.zeros((1, 1, K.NR))
    nsteps = _run_batch_interruptibly(params, states, max_steps, summaries, recs, records, threads, stop)
    unfinished = np.flatnonzero(summaries[:, K.U_STATUS] < 0.0)
    if unfinished.size:
        raise RuntimeError(f"simulate_batch: the kernel did not finish {unfinished.size} of {n} rows "
                           f"(first: row {int(unfinished[0])}); no result is returned")
    out = {name: summaries[:, i].copy() for i, name in enumerate(SUMMARY.fields)}
    out["status_name"] = _status_names(out["status"])
    if records:
        out["records"] = recs
        out["n_steps"] = nsteps
    return out


def _batch_rows(plist: list[Participant], nt: int, options: ModelOptions, duration_s: float,
                amplitude_ref_m: float | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(params, states, base gains) of :func:`simulate_batch`'s rows before their weights and E_ref:
    each participant's rows made once, then copied to its rows by one indexing (the same arrays as
    copying them row by row; simulate_batch's Python part for 4,096 rows of one participant took
    4.1 ms instead of 6.4 ms, medians of 20)."""
    if not plist:
        return np.empty((0, K.NP)), np.empty((0, K.NS)), np.empty((0, nt))
    if all(p is plist[0] for p in plist):
        rows = np.zeros(len(plist), dtype=np.intp)
        made = [_participant_rows(plist[0], nt, options, duration_s, amplitude_ref_m)]
    else:
        first: dict[int, int] = {}
        made = []
        rows = np.empty(len(plist), dtype=np.intp)
        for i, p in enumerate(plist):
            j = first.get(id(p))
            if j is None:
                j = first[id(p)] = len(made)
                made.append(_participant_rows(p, nt, options, duration_s, amplitude_ref_m))
            rows[i] = j
    params = np.stack([m[0] for m in made])[rows]
    states = np.stack([m[1] for m in made])[rows]
    bases = np.array([m[2] for m in made], dtype=np.float64).reshape(len(made), nt)[rows]
    return params, states, bases


def _participant_rows(p: Participant, nt: int, options: ModelOptions, duration_s: float,
                      amplitude_ref_m: float | None) -> tuple[np.ndarray, np.ndarray, list[float]]:
    par = make_params(p, (1.0,) * nt, p.table4_e_ref_j, options, duration_s, amplitude_ref_m)
    return par, make_state(p, par), [t.base_gain(p, options) for t in options.tactics]


def _status_names(status: np.ndarray) -> np.ndarray:
    """The names of a batch's status codes, as ``np.array([STATUS_NAMES[int(s)] for s in status])``
    gives them (its string width is the longest name present)."""
    if status.size == 0:
        return np.array([STATUS_NAMES[int(s)] for s in status])
    codes = status.astype(np.intp)
    width = max(len(STATUS_NAMES[c]) for c in np.unique(codes))
    return np.asarray(STATUS_NAMES)[codes].astype(f"<U{width}")


def summaries_to_records(batch: dict[str, np.ndarray]) -> Iterable[Summary]:
    """Turn a :func:`simulate_batch` result into :class:`Summary` objects."""
    arr = np.stack([batch[name] for name in SUMMARY.fields], axis=1)
    for row in arr:
        yield Summary.from_array(row)
