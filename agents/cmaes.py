"""CMA-ES over constant tactic weights and E_ref: what a practitioner would use instead of a grid.

The search space is the environment's action box, so every tuner in this project parameterises
a strategy the same way (:mod:`slip_env.strategy`, with E_ref from E_min, Table 3, to
E_min + 300 J, section 3.2.3).

Each generation is simulated in one :func:`slip_env.simulate.simulate_batch` call (60 s runs from the
initial apex of Table 2, parallel over numba threads), so the optimiser only sees the simulator's
public API. It minimises the grid search's own criterion (:func:`agents.grid.best_match`), so the
two answer the same question:

* a run that meets the speed objective (no fall, settled, :func:`slip_env.measure.speed_ok` over
  the last 20 s) scores ``match_error^2``, the squared root-sum of the relative stride and cadence
  errors against the experimental means of Table 5 (:func:`slip_env.measure.match_error`; always
  < 10 in practice);
* a run that runs 60 s but misses the speed objective scores ``10 + |speed - v_ref| / 0.002 m/s
  (capped at 50) + 1 if not settled``;
* a fall scores ``100 + 100 x (fraction of the 60 s not run)``,

so every feasible run ranks above every infeasible one, and infeasible ones still rank by how
close they came (CMA-ES only uses the ranking). Success is the accuracy target of
:func:`slip_env.measure.meets_target`.

Cost is counted in simulated running steps (``strides_simulated``), the unit every tuner is
compared in (one environment step = one running step).

Usage::

    from agents.cmaes import CMAESConfig, run_cmaes
    result = run_cmaes("P3", CMAESConfig(seed=1))
    result.weights, result.e_ref_j, result.strides_simulated
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from slip_env.model.options import DEFAULT_OPTIONS, ModelOptions
from slip_env.checks import check_range
from slip_env.model.participants import GaitStats, Participant, get_participant
from slip_env.measure import DEFAULT_MATCH, SPEED_TOL_MPS, check_match, match_error, meets_target, speed_objective_met
from slip_env.simulate import DEFAULT_DURATION_S, check_duration, simulate_batch
from slip_env.strategy import Strategy, actions_to_strategies

FEASIBLE_BELOW = 10.0
"""Scores below this meet the speed objective (see module docstring)."""

DEFAULT_POPSIZE = 8
"""cma's default population, 4 + floor(3 ln n), for the n = 4 or 5 coordinates searched here."""


# --------------------------------------------------------------------------- loss
def errors(stride_m: Any, cadence_hz: Any, target: GaitStats) -> tuple[np.ndarray, np.ndarray]:
    """Signed errors (simulated - experimental mean) of stride (m) and cadence (steps/s)."""
    return np.asarray(stride_m) - target.stride_m, np.asarray(cadence_hz) - target.cadence_hz


def batch_loss(batch: dict[str, np.ndarray], p: Participant, target: GaitStats, duration_s: float,
               speed_tol_mps: float = SPEED_TOL_MPS, match: tuple[str, ...] = DEFAULT_MATCH) -> np.ndarray:
    """Score (see module docstring; lower is better) of every row of a :func:`simulate_batch` result.
    With ``"amplitude"`` in ``match``, the match error has the relative amplitude error as a third
    term (:func:`slip_env.measure.match_error`)."""
    amp = (batch["amplitude_m"], target.amplitude_mm * 1e-3) if "amplitude" in match else (None, None)
    err = np.nan_to_num(match_error(batch["stride_m"], batch["cadence_hz"], target.stride_m, target.cadence_hz, *amp),
                        nan=9.0, posinf=9.0)
    ok = batch["status"] == 0
    settled = batch["settled"] == 1.0
    dv = np.abs(np.nan_to_num(batch["speed_mps"], nan=1e3) - p.v_ref_mps)
    feasible = speed_objective_met(ok, settled, np.nan_to_num(batch["speed_mps"], nan=1e3), p.v_ref_mps,
                                   speed_tol_mps) & (batch["n_window"] > 0)
    slow = 10.0 + np.minimum(dv / speed_tol_mps, 50.0) + (~settled) + np.minimum(err, 9.0) ** 2 * 1e-3
    fell = 100.0 + 100.0 * (1.0 - np.clip(batch["t_end_s"] / duration_s, 0.0, 1.0))
    return np.where(feasible, np.minimum(err, 9.0) ** 2, np.where(ok, slow, fell))


# --------------------------------------------------------------------------- config / result
@dataclass(frozen=True)
class CMAESConfig:
    """Settings of one CMA-ES tuning run.

    Attributes:
        seed: seed of CMA-ES's sampler (int >= 0); same seed, same result.
        sigma0: initial step size in action units (the box is [-1, 1]; (0, 2]).
        x0: initial mean in action units (4 entries in [-1, 1]; 5 with the fourth tactic, w_p
            last); ``None`` = weights 1 and E_ref in the middle of the range (E_min + 150 J): no
            knowledge of the paper's Table 4.
        popsize: candidates per generation (>= 2); ``None`` = cma's default 4 + 3 ln 4 = 8.
        max_evals: budget of 60 s runs (>= popsize, 8 by default): at most this many are run, in
            whole generations (1,200 with popsize 8 is 150 generations; 12 is one).
        stop_at_target: stop at the first generation whose best run meets the accuracy target.
        duration_s: length of each simulated run (s), (0, 3600].
        speed_tol_mps: the speed objective (m/s), default the grid's 0.002.
        threads: numba threads for the batch (``None`` = all).
    """

    seed: int = 0
    sigma0: float = 0.3
    x0: tuple[float, ...] | None = None
    popsize: int | None = None
    max_evals: int = 1200
    stop_at_target: bool = False
    duration_s: float = DEFAULT_DURATION_S
    speed_tol_mps: float = SPEED_TOL_MPS
    threads: int | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.seed, (int, np.integer)) or isinstance(self.seed, bool) or self.seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {self.seed!r}")
        check_range("sigma0", self.sigma0, 0.0, 2.0, False, True)
        if self.x0 is not None:
            if len(self.x0) not in (4, 5):
                raise ValueError(f"x0 must have 4 entries (action units; 5 with the fourth tactic), got {len(self.x0)}")
            for i, v in enumerate(self.x0):
                check_range(f"x0[{i}]", v, -1.0, 1.0)
        if self.popsize is not None and (int(self.popsize) != self.popsize or self.popsize < 2):
            raise ValueError(f"popsize must be an integer >= 2, got {self.popsize!r}")
        if int(self.max_evals) != self.max_evals or self.max_evals < (self.popsize or DEFAULT_POPSIZE):
            raise ValueError(f"max_evals must be an integer >= popsize ({self.popsize or DEFAULT_POPSIZE}), "
                             f"got {self.max_evals!r}")
        check_duration(self.duration_s)
        check_range("speed_tol_mps", self.speed_tol_mps, 0.0, 10.0, False, True)


@dataclass
class CMAESResult:
    """Best strategy found and what it cost.

    ``history`` has one entry per generation: evaluations and simulated steps so far, the best
    loss so far and whether the best-so-far meets the target. ``evals_to_target`` and
    ``strides_to_target`` are the cost at the first generation whose best met the target
    (``None`` if never)."""

    participant: str
    weights: tuple[float, ...]
    e_ref_j: float
    loss: float
    stride_m: float
    cadence_hz: float
    speed_mps: float
    amplitude_mm: float
    stride_error_m: float
    cadence_error_hz: float
    amplitude_error_mm: float
    status: str
    evals: int
    strides_simulated: int
    evals_to_target: int | None
    strides_to_target: int | None
    wall_s: float
    stop_reason: str
    history: list[dict[str, Any]] = field(default_factory=list)
    config: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    @property
    def strategy(self) -> Strategy:
        """The best run's constant strategy (weights and E_ref)."""
        return Strategy(self.weights, self.e_ref_j)


# --------------------------------------------------------------------------- the run
def run_cmaes(participant: str | Participant, config: CMAESConfig = CMAESConfig(),
              options: ModelOptions = DEFAULT_OPTIONS, target: GaitStats | None = None,
              match: Any = DEFAULT_MATCH) -> CMAESResult:
    """Minimise the loss of the module docstring with CMA-ES (the ``cma`` package) over
    constant (w_k, w_theta, w_f, E_ref), and w_p with ``options.potential_tactic`` on; returns
    the best run seen (not the final mean). ``match`` (:func:`slip_env.measure.check_match`):
    also the amplitude, in the loss and in the target."""
    import cma

    match = check_match(match)
    nt = options.n_tactics
    p = get_participant(participant)
    tgt = p.targets() if target is None else target
    if config.x0 is not None and len(config.x0) != nt + 1:
        raise ValueError(f"x0 must have {nt + 1} entries with {nt} tactics, got {len(config.x0)}")
    x0 = [0.0] * (nt + 1) if config.x0 is None else [float(v) for v in config.x0]
    amp_target_m = tgt.amplitude_mm * 1e-3
    opts: dict[str, Any] = {
        "bounds": [-1.0, 1.0], "seed": int(config.seed) + 1,  # cma treats seed 0 as "use the clock"
        "verbose": -9, "verb_log": 0, "verb_disp": 0, "maxfevals": int(config.max_evals),
        "tolfun": 1e-10, "tolx": 1e-7,
    }
    if config.popsize is not None:
        opts["popsize"] = int(config.popsize)
    es = cma.CMAEvolutionStrategy(x0, config.sigma0, opts)

    t0 = time.perf_counter()
    best: dict[str, Any] | None = None
    evals = 0
    steps = 0
    history: list[dict[str, Any]] = []
    evals_to_target: int | None = None
    strides_to_target: int | None = None
    stop_reason = ""
    while True:
        stop = es.stop()
        if stop:
            stop_reason = ",".join(sorted(stop))
            break
        if evals + es.popsize > config.max_evals:  # cma's own maxfevals allows one generation more
            stop_reason = "maxfevals"
            break
        xs = es.ask()
        z = np.asarray(xs)
        weights, e_ref = actions_to_strategies(z, p.e_min_j, n_weights=nt)
        batch = simulate_batch(p, weights, e_ref, duration_s=config.duration_s, options=options, threads=config.threads,
                               amplitude_ref_m=amp_target_m if options.potential_tactic != "off" else None)
        loss = batch_loss(batch, p, tgt, config.duration_s, config.speed_tol_mps, match)
        es.tell(xs, loss.tolist())
        evals += len(xs)
        steps += int(batch["n_steps"].sum())
        i = int(np.argmin(loss))
        if best is None or loss[i] < best["loss"]:
            best = {"loss": float(loss[i]), "weights": weights[i].copy(), "e_ref_j": float(e_ref[i]),
                    **{k: float(batch[k][i]) for k in ("stride_m", "cadence_hz", "speed_mps", "amplitude_m")},
                    "status": str(batch["status_name"][i]), "ok": bool(loss[i] < FEASIBLE_BELOW)}
        es_best, ec_best = errors(best["stride_m"], best["cadence_hz"], tgt)
        ea_best = best["amplitude_m"] - amp_target_m if "amplitude" in match else None
        met = best["ok"] and meets_target(float(es_best), float(ec_best), amplitude_error_m=ea_best)
        if met and evals_to_target is None:
            evals_to_target, strides_to_target = evals, steps
        history.append({"generation": len(history) + 1, "evals": evals, "strides_simulated": steps,
                        "best_loss": best["loss"], "met": met})
        if met and config.stop_at_target:
            stop_reason = "target"
            break
    assert best is not None
    es_m, ec_m = errors(best["stride_m"], best["cadence_hz"], tgt)
    amp_mm = best["amplitude_m"] * 1e3
    return CMAESResult(
        participant=p.name, weights=tuple(float(round(w, 6)) for w in best["weights"]),  # type: ignore[arg-type]
        e_ref_j=best["e_ref_j"], loss=best["loss"], stride_m=best["stride_m"], cadence_hz=best["cadence_hz"],
        speed_mps=best["speed_mps"], amplitude_mm=amp_mm, stride_error_m=float(es_m),
        cadence_error_hz=float(ec_m), amplitude_error_mm=amp_mm - tgt.amplitude_mm, status=best["status"],
        evals=evals, strides_simulated=steps, evals_to_target=evals_to_target,
        strides_to_target=strides_to_target, wall_s=time.perf_counter() - t0, stop_reason=stop_reason,
        history=history, config=asdict(config),
    )

