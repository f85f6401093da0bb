"""Simulation-based refinement of an identified runner (``identify --refine simulate``).

The least-squares fit (:mod:`.fit`) chooses the leg parameters that best explain the measured leg
force sample by sample. This refinement starts there and chooses instead the parameters whose
*simulated* run reproduces the measured gait: stride, cadence, amplitude and the mean stance GRF
curve.

The simulated run: :func:`slip_env.trajectory.sample_trajectory` (the public simulator, reference
integrator, sampled densely) of one step, apex to apex, from the measured initial apex (y0, vx0)
with the tactics off (weights 0: k, theta and f_in as given). A periodic gait is one whose step
returns to its apex (the step's return map); for it the apex-to-apex distance and time are the
stride and the step period. A periodic gait of constant leg parameters at v_ref and the measured
flight energy is exactly the rest point of the paper's tactics (Eq. 5-7: no speed error, no energy
error, so no correction), so the refined parameters are the controller's steady state that
reproduces the measurement. One step, not several: the open-loop SLIP is unstable (on runner 8 a
degree of theta0 moves the third step's stride by 280 mm), so errors compounded over steps make
the cost too rugged to descend.

Free parameters (each within :func:`bounds_for`): k, c, L0, f_push (-> ``f_in0_n``) and the landing
angle theta0 (the touchdown geometry of a real foot, which rolls from heel to toe, is the least
certain input of the point-foot model). The mass, the initial apex and E_ref stay as measured.

Cost (``scipy.optimize.least_squares``, bounded, 'trf'): the sum of squares of residuals, each in
units of a tolerance and with weight 1 (:data:`WEIGHTS`; no target preferred):

* stride (apex-to-apex distance) and cadence (1 / apex-to-apex time), in the project's accuracy
  tolerances ``measure.STRIDE_TOL_M`` (2 mm) and ``measure.CADENCE_TOL_HZ`` (0.01 steps/s);
* amplitude (the step's, ``ModelOptions.amplitude``) in ``measure.AMPLITUDE_TOL_M`` (2 mm);
* speed (stride x cadence) against v_ref in ``measure.SPEED_TOL_MPS`` (0.002 m/s, the speed
  objective): with the apex return below, this makes the gait the tactics' rest point;
* apex return (periodicity): the next apex height against y0 in ``AMPLITUDE_TOL_M`` and its speed
  against vx0 in ``measure.SPEED_TOL_MPS``;
* the stance GRF curve: the vertical GRF at :data:`GRF_POINTS` times from the 50 N touchdown over
  the mean measured stance, simulated (sampled at the trial's rate and low-passed like the data,
  the filter-matched model of the package docstring) against
  the measured mean over all complete stances, in units of the least-squares fit's residual RMS
  (what the leg model achieves on the leg force sample by sample), divided by sqrt(GRF_POINTS)
  so that the curve counts as one target: a residual of 1 is an RMS difference equal to that RMS.

A simulated step that fails (no touchdown, a fall) gets :data:`FAIL_RESIDUAL` in every residual.
Bounded in time: at most ``max_evals`` simulations in all (finite-difference Jacobians included);
the best parameters seen are kept. The refined parameters are accepted only
if their cost is below the start's (else the least-squares fit is kept, and that is reported).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from ..checks import check_range
from ..measure import AMPLITUDE_TOL_M, CADENCE_TOL_HZ, SPEED_TOL_MPS, STRIDE_TOL_M
from ..model.participants import apex_error
from .config import IdentificationError

REFINE_METHODS = ("none", "simulate")
"""``identify --refine``: ``none`` (default: the least-squares fit as it is) or ``simulate``."""

SIM_DURATION_S = 1e-3
"""Duration asked of each simulation (s): a run ends at the first apex at or after it, so one step."""

GRF_POINTS = 40
"""Points of the stance GRF curve compared (over the mean measured 50 N stance)."""

MAX_EVALS_DEFAULT = 300
"""Default budget of simulations (``--refine-evals``). A simulation takes about 5-15 ms; on the real
runners the search stopped after 86-134 (0.5-1.7 s; docs/MODEL.md, "Real runners")."""

MAX_EVALS_RANGE = (10, 100_000)
"""Allowed ``--refine-evals``."""

DIFF_STEP = 1e-4
"""Finite-difference step of the Jacobian, relative to each normalised parameter's [0, 1] range:
large against the integrator's event-time noise (rtol 1e-10), small against the bounds."""

FAIL_RESIDUAL = 1e3
"""Every residual of a simulated run that falls (or stops early): far above any run that steps."""

WEIGHTS = {"stride": 1.0, "cadence": 1.0, "amplitude": 1.0, "speed": 1.0, "apex_height": 1.0, "apex_speed": 1.0,
           "grf": 1.0}
"""Weight of each target's residuals (all 1: each residual is already in units of a tolerance)."""

PARAMS = ("k_n_per_m", "c_ns_per_m", "l0_m", "f_push_n", "theta0_deg")
"""The refined parameters, in the order of :data:`BOUNDS`."""


def bounds_for(mass_kg: float) -> dict[str, tuple[float, float]]:
    """The box of each refined parameter (SI units, degrees), with its reason:

    * k 5-60 kN/m and L0 0.8-1.3 m: the physical ranges of a running leg the identification is
      held to on real runners (docs/MODEL.md, "Real runners");
    * c 0-500 N s/m: non-negative (physical); 500 is about four times the literal Eq. 11's c on
      the real trials (129 and 90 N s/m) and a quarter of critical damping at k = 15 kN/m, 70 kg;
    * f_push within one body weight either way (the paper's runners push 180-585 N; the
      least-squares fits of real runners give -44 to -182 N);
    * theta0 5-45 deg: a leg ahead of the vertical at touchdown, inside the participant range [0, 60).
    """
    w = mass_kg * 9.81
    return {"k_n_per_m": (5e3, 6e4), "c_ns_per_m": (0.0, 500.0), "l0_m": (0.8, 1.3),
            "f_push_n": (-w, w), "theta0_deg": (5.0, 45.0)}


def check_refine(method: str, max_evals: int) -> None:
    """One-line ValueError for a bad ``--refine`` / ``--refine-evals`` (before any work)."""
    if method not in REFINE_METHODS:
        raise IdentificationError(f"--refine must be one of {', '.join(REFINE_METHODS)}; got {method!r}")
    check_range("--refine-evals", max_evals, *MAX_EVALS_RANGE)
    if int(max_evals) != max_evals:
        raise IdentificationError(f"--refine-evals must be a whole number; got {max_evals!r}")


@dataclass(frozen=True)
class SimGait:
    """What one evaluation simulated (None entries: the run fell)."""

    status: str
    stride_m: float | None
    cadence_hz: float | None
    amplitude_mm: float | None
    grf_rms_n: float | None


@dataclass(frozen=True)
class SimFit:
    """Result of :func:`refine_by_simulation`."""

    start: dict[str, float]
    best: dict[str, float]
    start_cost: float
    best_cost: float
    start_gait: SimGait
    best_gait: SimGait
    accepted: bool
    n_evals: int
    wall_s: float
    stop: str
    active_bounds: tuple[str, ...]

    def lines(self) -> list[str]:
        """Text lines for the report and the TOML header."""
        def gait(g: SimGait) -> str:
            if g.stride_m is None:
                return g.status
            return (f"stride {g.stride_m:.4f} m, cadence {g.cadence_hz:.4f} steps/s, amplitude {g.amplitude_mm:.2f} "
                    f"mm, GRF curve RMS difference {g.grf_rms_n:.1f} N")
        b = self.best
        out = [f"refine simulate: {self.n_evals} simulations, {self.wall_s:.2f} s ({self.stop}); cost "
               f"{self.start_cost:.6g} -> {self.best_cost:.6g}"
               + ("" if self.accepted else " (not lower: the least-squares fit is kept)"),
               f"  least-squares start (one open-loop step): {gait(self.start_gait)}",
               f"  refined: k = {b['k_n_per_m']:.6g} N/m, c = {b['c_ns_per_m']:.6g} N s/m, L0 = {b['l0_m']:.6g} m, "
               f"f_push = {b['f_push_n']:.5g} N, theta0 = {b['theta0_deg']:.4f} deg; active bounds: "
               f"{', '.join(self.active_bounds) if self.active_bounds else 'none'}",
               f"  refined (one open-loop step): {gait(self.best_gait)}"]
        return out


def measured_grf_curve(ident, tau: np.ndarray) -> np.ndarray:
    """Mean filtered vertical GRF (N) at times ``tau`` (s) after each complete stance's 50 N touchdown."""
    d = ident.diagnostics
    if d is None:
        raise IdentificationError("--refine simulate needs the identification's diagnostics")
    sig = d.signals
    curves = [np.interp(s.t_td + tau, sig.t, sig.fy) for s in d.stances]
    return np.mean(curves, axis=0)


class SimulationBudgetSpent(Exception):
    pass


class RefineProblem:
    """The residual function of the refinement and its bookkeeping."""

    def __init__(self, ident, participant, max_evals: int):
        self.ident = ident
        self.p = participant
        self.max_evals = int(max_evals)
        self.n = 0
        e = ident.experiment
        self.target = (e.stride_m, e.cadence_hz, e.amplitude_mm * 1e-3)
        st = ident.diagnostics.stances
        self.t_stance = float(np.mean([s.t_lo - s.t_td for s in st]))
        self.tau = np.linspace(0.0, self.t_stance, GRF_POINTS)
        self.grf_meas = measured_grf_curve(ident, self.tau)
        self.grf_scale = float(ident.rms_n) if ident.rms_n > 0 else 1.0
        self.bounds = bounds_for(ident.mass_kg)
        self.lo = np.array([self.bounds[k][0] for k in PARAMS])
        self.hi = np.array([self.bounds[k][1] for k in PARAMS])
        self.best_x: np.ndarray | None = None
        self.best_cost = math.inf
        self.n_res = 6 + GRF_POINTS
        from scipy.signal import butter

        cfg = ident.config  # the data's filter (stances.lowpass), designed once
        self.sos = butter(cfg.filter_order, cfg.cutoff_hz, btype="low", fs=ident.rate_hz, output="sos")

    def to_q(self, x: np.ndarray) -> np.ndarray:
        return self.lo + np.clip(x, 0.0, 1.0) * (self.hi - self.lo)

    def to_x(self, q: np.ndarray) -> np.ndarray:
        return (np.asarray(q, dtype=float) - self.lo) / (self.hi - self.lo)

    def simulate(self, q: np.ndarray):
        """(residuals, SimGait) of the parameters q (order :data:`PARAMS`)."""
        from scipy.signal import sosfiltfilt

        from ..trajectory import sample_trajectory

        def lowpass(x):  # as stances.lowpass, with the filter designed once
            return sosfiltfilt(self.sos, x, padlen=min(3 * (2 * len(self.sos) + 1), x.size - 1))

        k, c, l0, f, th = (float(v) for v in q)
        fail = np.full(self.n_res, FAIL_RESIDUAL)
        try:
            p = self.p.replace(k_n_per_m=k, c_ns_per_m=c, l0_m=l0, f_in0_n=f, theta0_deg=th)
        except ValueError as ex:
            return fail, SimGait(f"invalid: {ex}", None, None, None, None)
        if apex_error(self.p.y0_m, l0, th) is not None:  # the leg cannot be placed
            return fail, SimGait("apex_below_touchdown", None, None, None, None)
        tr = sample_trajectory(p, weights=(0.0, 0.0, 0.0), duration_s=SIM_DURATION_S, rate_hz=self.ident.rate_hz)
        run = tr["run"]
        if run.status != "ok" or run.n_complete < 1:
            return fail, SimGait(run.status if run.status != "ok" else "no_step", None, None, None, None)
        t_ap = float(run.column("apex_time_s")[0])
        stride = float(run.column("apex_x_m")[0])  # from the start apex at x = 0, t = 0
        cad = 1.0 / t_ap
        amp = float(run.column("amplitude_m")[0])
        speed = stride * cad
        y_ap = float(run.column("apex_height_m")[0])
        vx_ap = float(run.column("apex_speed_mps")[0])
        cfg = self.ident.config
        t = tr["time_s"]
        fy = lowpass(tr["grf_y_n"])
        fres = np.hypot(lowpass(tr["grf_x_n"]), fy)
        on = fres >= cfg.stance_threshold_n
        starts = np.flatnonzero(on[1:] & ~on[:-1]) + 1
        curves = []
        for i in starts[:1]:
            t_td = t[i - 1] + (cfg.stance_threshold_n - fres[i - 1]) / (fres[i] - fres[i - 1]) * (t[i] - t[i - 1])
            curves.append(np.interp(t_td + self.tau, t, fy))
        if not curves:
            return fail, SimGait("no_stance", None, None, None, None)
        dg = np.mean(curves, axis=0) - self.grf_meas
        w = WEIGHTS
        r = np.concatenate([
            [w["stride"] * (stride - self.target[0]) / STRIDE_TOL_M,
             w["cadence"] * (cad - self.target[1]) / CADENCE_TOL_HZ,
             w["amplitude"] * (amp - self.target[2]) / AMPLITUDE_TOL_M,
             w["speed"] * (speed - self.p.v_ref_mps) / SPEED_TOL_MPS],
            [w["apex_height"] * (y_ap - self.p.y0_m) / AMPLITUDE_TOL_M,
             w["apex_speed"] * (vx_ap - self.p.vx0_mps) / SPEED_TOL_MPS],
            w["grf"] * dg / self.grf_scale / math.sqrt(GRF_POINTS),
        ])
        return r, SimGait("ok", stride, cad, amp * 1e3, float(np.sqrt(np.mean(dg * dg))))

    def fun(self, x: np.ndarray) -> np.ndarray:
        if self.n >= self.max_evals:
            raise SimulationBudgetSpent
        self.n += 1
        r, _ = self.simulate(self.to_q(x))
        cost = 0.5 * float(r @ r)
        if cost < self.best_cost:
            self.best_cost, self.best_x = cost, np.clip(np.array(x, dtype=float), 0.0, 1.0)
        return r


def refine_by_simulation(ident, participant, max_evals: int = MAX_EVALS_DEFAULT) -> SimFit:
    """Refine ``ident``'s leg (k, c, L0, f_push, theta0) by simulation (module docstring), from the
    participant ``participant`` it makes (:func:`.pipeline.to_participant`). Cost = 0.5 sum r^2,
    as ``scipy.optimize.least_squares`` reports it."""
    from scipy.optimize import least_squares

    check_refine("simulate", max_evals)
    t0 = time.perf_counter()
    prob = RefineProblem(ident, participant, max_evals)
    q0 = np.array([ident.k_n_per_m, ident.c_ns_per_m, ident.l0_m, ident.f_push_n, ident.theta0_deg])
    if np.any(q0 < prob.lo) or np.any(q0 > prob.hi):
        bad = [f"{k} = {v:.6g} outside [{prob.bounds[k][0]:.6g}, {prob.bounds[k][1]:.6g}]"
               for k, v in zip(PARAMS, q0) if not prob.bounds[k][0] <= v <= prob.bounds[k][1]]
        raise IdentificationError(f"--refine simulate: the least-squares start is outside the refinement's bounds: "
                                  f"{'; '.join(bad)}")
    x0 = prob.to_x(q0)
    r0, g0 = prob.simulate(q0)
    prob.n = 1
    c0 = 0.5 * float(r0 @ r0)
    prob.best_cost, prob.best_x = c0, x0.copy()
    stop = "converged"
    try:
        res = least_squares(prob.fun, x0, bounds=(0.0, 1.0), method="trf", diff_step=DIFF_STEP, x_scale=1.0,
                            max_nfev=max_evals)
        stop = {0: "evaluation budget", 1: "gtol", 2: "ftol", 3: "xtol", 4: "ftol and xtol"}.get(res.status, "stopped")
    except SimulationBudgetSpent:
        stop = "evaluation budget"
    qb = prob.to_q(prob.best_x)
    rb, gb = prob.simulate(qb)
    cb = 0.5 * float(rb @ rb)
    accepted = cb < c0
    tol = 1e-6
    active = tuple(k for k, x in zip(PARAMS, prob.best_x) if accepted and (x <= tol or x >= 1.0 - tol))
    return SimFit(start=dict(zip(PARAMS, map(float, q0))), best=dict(zip(PARAMS, map(float, qb))),
                  start_cost=c0, best_cost=cb if accepted else c0, start_gait=g0, best_gait=gb if accepted else g0,
                  accepted=accepted, n_evals=prob.n, wall_s=time.perf_counter() - t0, stop=stop, active_bounds=active)


def apply(ident, fit: SimFit):
    """``ident`` with the refined k, c, L0, f_push and theta0 (unchanged if the fit was not accepted)."""
    if not fit.accepted:
        return ident
    b = fit.best
    return dataclasses.replace(ident, k_n_per_m=b["k_n_per_m"], c_ns_per_m=b["c_ns_per_m"], l0_m=b["l0_m"],
                               f_push_n=b["f_push_n"], theta0_deg=b["theta0_deg"])
