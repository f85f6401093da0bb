"""Stage 5 of the pipeline: Eq. 11 (plus the push-off term) by linear least squares over all
stances, optionally filter-matched, iterated with the contact rule (package docstring, step 5)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .config import IdentificationError, IdentifyConfig
from .stances import Signals, Stance, contact_key, lowpass, set_contact

MAX_CONTACT_ITERATIONS = 30
"""Contact/fit iterations of ``contact_rule="leg_length"`` before giving up on convergence."""


BOUND_NAMES = ("k L0", "k", "c", "f_push")
"""The fitted coefficients, in order (Eq. 11 written linear: f = k L0 - k l - c l' + f_push P)."""


@dataclass(frozen=True)
class LegFit:
    """Least-squares fit of the leg force: coefficients (k L0, k, c[, f_push]) and, over the
    regression samples in stance order, the measured force, the fitted force, the stance index
    of each sample, l, l', the stance phase (0 at the 50 N touchdown, 1 at take-off) and the
    regression matrix; ``active`` names the bounds the solution sits on (``bounded`` solver)."""

    coef: np.ndarray
    f_leg_n: np.ndarray
    f_fit_n: np.ndarray
    seg: np.ndarray
    l_m: np.ndarray
    l_dot_mps: np.ndarray
    phase: np.ndarray | None = None
    A: np.ndarray | None = None
    active: tuple[str, ...] = ()

    @property
    def k_n_per_m(self) -> float:
        return float(self.coef[1])

    @property
    def c_ns_per_m(self) -> float:
        return float(self.coef[2])

    @property
    def l0_m(self) -> float:
        k = self.k_n_per_m
        return float(self.coef[0] / k) if k != 0 else math.nan

    def f_push_n(self, config: IdentifyConfig) -> float:
        return float(self.coef[3]) if config.push_term else 0.0

    def r2_rms(self) -> tuple[float, float]:
        """R^2 of the fit and the residual RMS (N)."""
        resid = self.f_leg_n - self.f_fit_n
        ss_tot = float(np.sum((self.f_leg_n - self.f_leg_n.mean()) ** 2))
        r2 = 1.0 - float(np.sum(resid**2)) / ss_tot if ss_tot > 0 else math.nan
        return r2, float(np.sqrt(np.mean(resid**2)))


def _filtered_regressors(sig: Signals, stances: list[Stance], config: IdentifyConfig, n_reg: int) -> np.ndarray:
    """The model force's regressors (``S u``, ``-S l u``, ``-S l' u``[, ``S P u``]) as vectors
    over the whole trial, through the data's own zero-lag filter: shape (n_reg, 2, n)."""
    n = sig.n
    phis = np.zeros((n_reg, 2, n))
    for s in stances:
        sl = slice(s.e0, s.e1)
        cm = s.contact.astype(float)
        base = [cm, -cm * s.l, -cm * s.ld] + ([s.push.astype(float)] if config.push_term else [])
        for i, r in enumerate(base):
            phis[i, 0, sl] += r * s.ux
            phis[i, 1, sl] += r * s.uy
    return lowpass(phis.reshape(-1, n), sig.rate_hz, config).reshape(n_reg, 2, n)


def fit_leg_force(sig: Signals, stances: list[Stance], config: IdentifyConfig) -> LegFit:
    """Least squares of Eq. 11 (+ push term) over all stances with the current contact masks."""
    n_reg = 4 if config.push_term else 3
    phis = _filtered_regressors(sig, stances, config, n_reg) if config.filter_model else None
    cols, f_rows, seg, l_rows, ld_rows, ph_rows = [], [], [], [], [], []
    for j, s in enumerate(stances):
        if phis is not None:
            sl = slice(s.a, s.b)
            loc = slice(s.a - s.e0, s.b - s.e0)
            ux, uy = s.ux[loc], s.uy[loc]
            cols.append(np.stack([phis[i, 0, sl] * ux + phis[i, 1, sl] * uy for i in range(n_reg)], axis=1))
        else:
            sl = slice(s.lo, s.hi)
            loc = slice(s.lo - s.e0, s.hi - s.e0)
            ux, uy = s.ux[loc], s.uy[loc]
            base = [np.ones(sl.stop - sl.start), -s.l[loc], -s.ld[loc]]
            if config.push_term:
                base.append(s.push[loc].astype(float))
            cols.append(np.stack(base, axis=1))
        f_rows.append(sig.fx[sl] * ux + sig.fy[sl] * uy)
        seg.append(np.full(sl.stop - sl.start, j))
        ph_rows.append((np.arange(sl.start, sl.stop) - s.a) / max(s.b - 1 - s.a, 1))
        l_rows.append(s.l[loc])
        ld_rows.append(s.ld[loc])
    A = np.concatenate(cols)
    f = np.concatenate(f_rows)
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(f))):  # LAPACK would print noise and fail
        raise IdentificationError("the leg-force regression has non-finite values (leg length, speed or force); "
                                  "check the trial's units (m, N, s)")
    coef, active = solve(A, f, config)
    return LegFit(coef=coef, f_leg_n=f, f_fit_n=A @ coef, seg=np.concatenate(seg), l_m=np.concatenate(l_rows),
                  l_dot_mps=np.concatenate(ld_rows), phase=np.concatenate(ph_rows), A=A, active=active)


def solve(A: np.ndarray, f: np.ndarray, config: IdentifyConfig) -> tuple[np.ndarray, tuple[str, ...]]:
    """Least squares of A coef = f: unconstrained (``numpy.linalg.lstsq``); with the ``bounded``
    solver, if that breaks k L0 >= 0, k >= 0 or c >= 0, ``scipy.optimize.lsq_linear`` with those
    bounds (f_push free). A convex problem whose unconstrained minimum is feasible has it as its
    constrained minimum, so inside the bounds both solvers return the same bits. Returns
    (coef, names of the active bounds)."""
    coef, *_ = np.linalg.lstsq(A, f, rcond=None)
    if config.solver != "bounded" or (coef[0] >= 0 and coef[1] >= 0 and coef[2] >= 0):
        return coef, ()
    from scipy.optimize import lsq_linear

    lo = np.array([0.0, 0.0, 0.0, -np.inf][:A.shape[1]])
    hi = np.full(A.shape[1], np.inf)
    res = lsq_linear(A, f, bounds=(lo, hi), method="bvls", lsq_solver="exact")
    coef = res.x
    active = tuple(BOUND_NAMES[i] for i in range(3) if res.active_mask[i] != 0 or coef[i] <= 0.0)
    return coef, active


def bootstrap_ci(fit: LegFit, config: IdentifyConfig, level: float = 0.95) -> dict[str, tuple[float, float]]:
    """Percentile bootstrap over stances (``config.bootstrap`` resamplings, seeded): the stances are
    drawn with replacement, the fit redone with the same contact masks and solver. Returns
    {k_n_per_m, c_ns_per_m, l0_m, f_push_n: (low, high)} at ``level``; {} if ``bootstrap`` is 0."""
    if config.bootstrap == 0 or fit.A is None:
        return {}
    rng = np.random.default_rng(config.bootstrap_seed)
    n_st = int(fit.seg.max()) + 1
    rows = [np.flatnonzero(fit.seg == j) for j in range(n_st)]
    draws = np.empty((config.bootstrap, 4))
    for b in range(config.bootstrap):
        idx = np.concatenate([rows[j] for j in rng.integers(0, n_st, n_st)])
        coef, _ = solve(fit.A[idx], fit.f_leg_n[idx], config)
        k = coef[1]
        draws[b] = (k, coef[2], coef[0] / k if k > 0 else math.nan, coef[3] if config.push_term else 0.0)
    q = 100 * (1 - level) / 2
    out = {}
    for j, name in enumerate(("k_n_per_m", "c_ns_per_m", "l0_m", "f_push_n")):
        v = draws[np.isfinite(draws[:, j]), j]
        out[name] = (float(np.percentile(v, q)), float(np.percentile(v, 100 - q))) if v.size else (math.nan, math.nan)
    return out


def residual_by_phase(fit: LegFit, n_bins: int = 10) -> list[tuple[float, float, float]]:
    """Residual (measured - fitted leg force) by stance phase: per bin of ``n_bins`` over [0, 1],
    (phase centre, mean residual N, RMS residual N)."""
    out = []
    if fit.phase is None:
        return out
    r = fit.f_leg_n - fit.f_fit_n
    edges = np.linspace(0.0, 1.0, n_bins + 1)
    b = np.clip(np.digitize(fit.phase, edges) - 1, 0, n_bins - 1)
    for i in range(n_bins):
        m = b == i
        if m.any():
            out.append((float(0.5 * (edges[i] + edges[i + 1])), float(r[m].mean()), float(np.sqrt(np.mean(r[m] ** 2)))))
    return out


def fit_with_contact(sig: Signals, stances: list[Stance], config: IdentifyConfig) -> tuple[LegFit, int]:
    """Fit with the 50 N stance as contact, then (``contact_rule="leg_length"``) re-set the contact
    to l <= the fitted L0 and refit until the contact masks repeat. Returns (fit, iterations)."""
    set_contact(stances, None, sig.t)
    fit = fit_leg_force(sig, stances, config)
    n_iter = 0
    seen = {contact_key(stances)}
    if config.contact_rule == "leg_length":
        for n_iter in range(1, MAX_CONTACT_ITERATIONS + 1):
            k_now = float(fit.coef[1])
            l0_now = float(fit.coef[0]) / k_now if k_now > 0 else math.nan
            if not (math.isfinite(l0_now) and l0_now > 0):
                break  # non-physical: reported by check_physical
            set_contact(stances, l0_now, sig.t)
            key = contact_key(stances)
            if key in seen:  # the contact masks repeat (converged, or toggling one boundary sample)
                break
            seen.add(key)
            fit = fit_leg_force(sig, stances, config)
    return fit, n_iter


def check_physical(k_n_per_m: float, c_ns_per_m: float, l0_m: float) -> None:
    """Raise :class:`IdentificationError` unless k > 0, c >= 0 and L0 > 0 (all finite)."""
    for label, v, ok, rule in (("k", k_n_per_m, k_n_per_m > 0, "> 0 N/m"), ("L0", l0_m, l0_m > 0, "> 0 m"),
                               ("c", c_ns_per_m, c_ns_per_m >= 0, ">= 0 N s/m")):
        if not (math.isfinite(v) and ok):
            raise IdentificationError(f"non-physical fit: {label} = {v:.6g} (must be {rule}); "
                                      "is this running data in the documented frame?")
