"""A runner population: a documented, seeded distribution of runners for training and testing
policies that tune runners they have never seen.

Each runner is one of the paper's participants (P1-P4, drawn uniformly) with its parameters
scaled within the spread that the four participants themselves span, a feasible target drawn for
it, and a name that says where it came from (``pop-<split>-<index>``). Drawing is deterministic:
runner ``index`` of a split is a function of (:data:`POPULATION_SEED`, the split, ``index``)
alone, so the splits are fixed, disjoint and reproducible on any machine.

The distribution (:data:`PARAMETER_RANGES`, uniform in each range, independent)
    ========================  ===============  =================================================
    parameter                 range            source / reason
    ========================  ===============  =================================================
    base participant          P1, P2, P3, P4   Tables 1-3 (the paper's runners)
    mass m                    x 0.90 .. 1.10   Table 1: 55.0-72.4 kg (+-14 % around the mean)
    leg length L0             x 0.97 .. 1.03   Table 1: 0.97-1.03 m (+-3 %)
    stiffness k               x 0.85 .. 1.15   Table 1: 20.0-31.8 kN/m (+-23 %)
    damping c                 x 0.70 .. 1.30   Table 1: 67-264 N s/m (+-60 %)
    base gains K_k, K_theta,  x 0.90 .. 1.10   Table 3 (the base gains settle their own runner
    K_f                                        fastest; kept near them so the tactics stabilise)
    initial apex theta0       + -1 .. +1 deg   Table 2: 10.6-11.8 deg
    initial apex vx0          + -0.03 .. +0.03 Table 2: 2.25-2.29 m/s
    initial apex y0           + -0.02 .. +0.02 Table 2: 1.01-1.10 m
    ========================  ===============  =================================================

    E_min follows from the drawn parameters by the formula of section 3.2.3. The ranges stay
    inside the spread of P1-P4 (most of them well inside it) because the paper's base gains are
    tuned to their own runner: the tactics are only known to stabilise runners near it.
    Published adult running data spans more (body mass roughly 50-90 kg); this population does
    not claim to cover them.

Feasible targets
    A runner's target stride and cadence are those of a run that the model can do: weights 1 and
    E_ref = E* + delta, delta uniform in :data:`TARGET_OFFSET_J` (E* is
    :func:`slip_env.strategy.feasible_energy_j` at the base participant's Table 5 stride: about
    -6 .. +12 cm of stride around it). The draw is accepted only if that run, from the runner's
    initial apex, finishes its 60 s without a fall, settles, and holds v_ref within the speed
    objective; otherwise the runner is drawn again (from the same seeded stream). So every target
    is reachable by a constant strategy; its SDs are 0, its amplitude that of that run.

    An episode's initial state can still be perturbed (``init_noise``). At ``init_noise = 1`` some
    initial states cannot be run at all: 2 of the 32 validation runners fall within 2 steps with
    every one of 135 constant strategies tried, and 18 of the first 200 test runners with every one
    of 81 (docs/MODEL.md, "The runner population"; benchmarks/bench_generalist.py), before any
    tactic acts. A fall there is the model's, not the policy's.

The adult population
    ``population="adult"`` (:data:`POPULATIONS`; every function here takes it, ``"paper"`` above
    is the default and unchanged): adult runners over 2-5 m/s, each with a human-like target
    stride and cadence at its speed, base gains from a coarse base-gain search
    (:data:`ADULT_GAIN_GRID`), a start on its target gait, and accepted only if a run of the model
    reaches the target (:func:`adult_candidate`; docs/MODEL.md, "The adult population").

Splits
    ``train``: any index in [0, 2^31); an env with ``participant="population"`` draws a new index
    at every reset. ``test``: the held-out runners, indices [0, :data:`TEST_SIZE`). The two splits
    come from different seed streams, so no test runner is ever trained on.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from dataclasses import dataclass
from typing import Any, Iterator

import numpy as np

from .checks import check_choice, check_int
from .measure import CADENCE_TOL_HZ, STRIDE_TOL_M, speed_objective_met
from .model.participants import G_MPS2, INIT_NOISE_HALF_WIDTHS, PARTICIPANTS, V_REF_MPS, GaitStats, Participant
from .strategy import feasible_energy_j

POPULATION_SEED = 20250313
"""Seed of the population (the paper's publication date, Appl. Sci. 2025, 15(6), 3221: 13 March 2025)."""

SPLITS = {"train": 0, "test": 1}
"""The splits and their seed streams."""

TRAIN_SIZE = 2**31
"""Train indices are in [0, TRAIN_SIZE)."""

TEST_SIZE = 10_000
"""Test indices are in [0, TEST_SIZE) (benchmarks use the first 200)."""

BASES = ("P1", "P2", "P3", "P4")

PARAMETER_RANGES: dict[str, tuple[str, float, float]] = {
    # field: (kind, low, high); "scale": value x U(low, high), "shift": value + U(low, high)
    "mass_kg": ("scale", 0.90, 1.10),
    "l0_m": ("scale", 0.97, 1.03),
    "k_n_per_m": ("scale", 0.85, 1.15),
    "c_ns_per_m": ("scale", 0.70, 1.30),
    "k_k_base": ("scale", 0.90, 1.10),
    "k_theta_base": ("scale", 0.90, 1.10),
    "k_f_base": ("scale", 0.90, 1.10),
    "theta0_deg": ("shift", -1.0, 1.0),
    "vx0_mps": ("shift", -0.03, 0.03),
    "y0_m": ("shift", -0.02, 0.02),
}
"""How each parameter of the base participant is drawn (the module docstring's table)."""

TARGET_OFFSET_J = (-10.0, 20.0)
"""E_ref of the target run, relative to E* (J)."""

MAX_ATTEMPTS = 1000
"""Draws per runner before giving up (an error: the distribution would be broken)."""


@dataclass(frozen=True)
class DrawnRunner:
    """One runner of the population and how it was drawn."""

    participant: Participant
    split: str
    index: int
    base: str
    target_e_ref_j: float
    attempts: int


def _stream(split: str, index: int) -> np.random.Generator:
    return np.random.default_rng([POPULATION_SEED, SPLITS[split], index])


def _candidate(rng: np.random.Generator) -> tuple[str, Participant, float]:
    base_name = BASES[int(rng.integers(len(BASES)))]
    base = PARTICIPANTS[base_name]
    values = {}
    for name, (kind, lo, hi) in PARAMETER_RANGES.items():
        u = float(rng.uniform(lo, hi))
        values[name] = getattr(base, name) * u if kind == "scale" else getattr(base, name) + u
    q = dataclasses.replace(base, **values)
    q = dataclasses.replace(q, e_min_j=q.e_min_formula_j(), paper_sim=None, experiment=None,
                            table4_weights=(1.0, 1.0, 1.0), base_gains_source=f"Table 3 ({base_name}, scaled)")
    e_target = feasible_energy_j(q, base.targets().stride_m) + float(rng.uniform(*TARGET_OFFSET_J))
    return base_name, q, e_target


SUPPORT_FIELDS = ("mass_kg", "l0_m", "k_n_per_m", "c_ns_per_m", "k_k_base", "k_theta_base", "k_f_base",
                  "theta0_deg", "vx0_mps", "y0_m", "v_ref_mps")
"""The runner parameters :func:`population_support` bounds: the drawn ones (:data:`PARAMETER_RANGES`)
and the speed, which every base participant runs at (section 4.1: 2.22 m/s, not drawn)."""


def population_support(population: str = "paper") -> dict[str, tuple[float, float]]:
    """The range of each parameter of :data:`SUPPORT_FIELDS` that the population can draw: the union
    over the base participants of ``value x [low, high]`` (scaled) or ``value + [low, high]``
    (shifted), and the base participants' own values for the fields that are not drawn. A runner
    outside these ranges was never seen in training (:func:`outside_support`). For ``"adult"``: the
    ranges its draws can take (:func:`adult_support`)."""
    check_choice("population", population, POPULATIONS + ("mixed",))
    if population == "adult":
        return adult_support()
    if population == "mixed":  # (an env's mixture of both, MIXED_ADULT_SHARE: the union of the two)
        a, b = population_support("paper"), adult_support()
        return {k: (min(a[k][0], b[k][0]), max(a[k][1], b[k][1])) if k in b else a[k] for k in a}
    out: dict[str, tuple[float, float]] = {}
    for name in SUPPORT_FIELDS:
        los, his = [], []
        for b in BASES:
            v = float(getattr(PARTICIPANTS[b], name))
            if name in PARAMETER_RANGES:
                kind, lo, hi = PARAMETER_RANGES[name]
                ends = (v * lo, v * hi) if kind == "scale" else (v + lo, v + hi)
            else:
                ends = (v, v)
            los.append(min(ends))
            his.append(max(ends))
        out[name] = (min(los), max(his))
    return out


@dataclass(frozen=True)
class OutsideSupport:
    """One parameter of a runner outside the population's range: by how much (``value - high`` above
    it, ``value - low`` below it, in the parameter's unit) and relative to the range's nearer end."""

    parameter: str
    value: float
    low: float
    high: float

    @property
    def beyond(self) -> float:
        return self.value - self.high if self.value > self.high else self.value - self.low

    @property
    def beyond_relative(self) -> float:
        end = self.high if self.value > self.high else self.low
        return self.beyond / abs(end) if end else float("inf")

    def as_dict(self) -> dict[str, float | str]:
        return {"parameter": self.parameter, "value": self.value, "low": self.low, "high": self.high,
                "beyond": self.beyond, "beyond_relative": self.beyond_relative}

    def describe(self) -> str:
        sign = "above" if self.value > self.high else "below"
        return (f"{self.parameter} {self.value:.6g} ({abs(self.beyond):.3g} {sign} the trained "
                f"{self.low:.6g}..{self.high:.6g}, {abs(self.beyond_relative):.1%})")


def outside_support(p: Participant, support: dict[str, tuple[float, float]] | None = None) -> list[OutsideSupport]:
    """The parameters of runner ``p`` outside the population's ranges (:func:`population_support`, or
    ``support``), in the order of :data:`SUPPORT_FIELDS`; empty for a runner the population could
    draw parameter by parameter (the population's runners themselves, for example)."""
    support = population_support() if support is None else support
    out = []
    for name, (lo, hi) in support.items():
        v = float(getattr(p, name))
        if not lo <= v <= hi:
            out.append(OutsideSupport(name, v, lo, hi))
    return out


def initial_corners(q: Participant) -> Iterator[Participant]:
    """``q`` started from each corner of the initial-state box at ``init_noise = 1``
    (:data:`slip_env.model.participants.INIT_NOISE_HALF_WIDTHS`)."""
    hw = INIT_NOISE_HALF_WIDTHS
    for s_th, s_vx, s_y in itertools.product((-1.0, 1.0), repeat=3):
        yield dataclasses.replace(q, theta0_deg=q.theta0_deg + s_th * hw["theta0_deg"],
                                  vx0_mps=q.vx0_mps + s_vx * hw["vx0_mps"], y0_m=q.y0_m + s_y * hw["y0_m"])


def _runs_well(q: Participant, e_ref_j: float) -> object:
    """The run's summary if weights 1 at ``e_ref_j`` run 60 s, settle and hold v_ref; else None."""
    from .simulate import simulate

    s = simulate(q, weights=(1.0, 1.0, 1.0), e_ref_j=e_ref_j).summary
    ok = bool(speed_objective_met(s.status == "ok", s.settled, s.speed_mps, q.v_ref_mps))
    return s if ok else None


# =========================================================================== the adult population
POPULATIONS = ("paper", "adult")
"""The named populations: ``"paper"`` (the default, everything above: P1-P4 scaled, 2.22 m/s) and
``"adult"`` (adult runners over 2-5 m/s with human-like targets; docs/MODEL.md, "The adult
population")."""

ADULT_STREAM = 2
"""The adult population's seed streams are ``[POPULATION_SEED, split, index, ADULT_STREAM]``: no
adult runner shares a stream with a ``"paper"`` runner."""

ADULT_RANGES: dict[str, tuple[float, float, str]] = {
    # name: (low, high, source); each drawn uniformly and independently
    "height_m": (1.60, 1.90, "Table 1: 1.64-1.76 m; Fukuchi et al. 2017 (PeerJ 5:e3298) runners 2 and 8: 1.83, 1.80 m"),
    "bmi_kg_per_m2": (18.8, 24.2, "Table 1: BMI 18.8 (P4) - 24.2 (P2); Fukuchi runners 2 and 8: 23.9, 21.3"),
    "l0_per_height": (0.585, 0.608, "Table 1: L0 / height 0.585-0.593; Fukuchi runners identified: 0.597-0.608"),
    "k_dimensionless": (21.7, 48.6, "k L0 / (m g), Table 1: 37.1-48.6; Fukuchi runners identified: 21.7-25.2"),
    "c_ns_per_m": (0.0, 264.0, "Table 1: 67-264 N s/m; Fukuchi runners identified: 0-129 N s/m"),
    "v_ref_mps": (2.0, 5.0, "the speeds of the task (Fukuchi et al. 2017 ran 2.5, 3.5 and 4.5 m/s)"),
    "cadence_offset_hz": (-0.25, 0.25, "Table 5 (exp): 2.32-2.79 steps/s at 2.22 m/s, the mean +- 0.24"),
}
"""How an adult runner is drawn (docs/MODEL.md, "The adult population"); mass = BMI x height^2,
L0 = height x ``l0_per_height``, k = ``k_dimensionless`` m g / L0."""

ADULT_CADENCE_HZ = (2.59, 0.0965)
"""The human-like cadence at speed v (steps/s): ``a + b (v - 2.22)``, the line through the mean of
Table 5's experimental cadences at 2.22 m/s (2.59) and Fukuchi runner 2's 2.812 steps/s at 4.5 m/s
(it gives 2.714 at 3.5 m/s, where Fukuchi runner 8 ran 2.704). A runner's target cadence is this
plus ``cadence_offset_hz``; its target stride is v_ref / cadence (stride x cadence = speed)."""

ADULT_GAIN_GRID = ((-8000.0, 0.0, 2000.0), (0.0, 0.6, 0.1), (0.0, 80.0, 10.0))
"""The base-gain rule of an adult runner: the criterion of ``agents.base_gains`` (weights 1, fastest
settling among the runs that meet the speed objective; ties to the smaller |speed - v_ref|, then
the smaller stride SD, then the first) on a coarse grid of K_k (N/m per m/s), K_theta (rad per
m/s) and K_f (N per J), each (low, high, step): 5 x 7 x 9 = 315 runs at E_ref = E*. The fine
search of "Real runners" is 41,943 runs (2-17 s per runner on this machine); the comparison is
``python -m benchmarks.bench_adult_population --compare-gains N``."""

ADULT_E_GRID_J = (-20.0, 200.0, 4.0)
"""E_ref searched for the target stride (relative to E*: low, high, step), then refined."""

ADULT_E_FINE_J = 0.25
"""The refinement's E_ref step (J), within one coarse step either side of the best coarse run."""

# A human-like target is reached when a run of the model is within the tuners' target tolerances
# of it (slip_env.measure.STRIDE_TOL_M, CADENCE_TOL_HZ: 2 mm, 0.01 steps/s).


def _grid(lo: float, hi: float, step: float) -> np.ndarray:
    return np.round(lo + np.arange(int(np.floor((hi - lo) / step + 1e-9)) + 1) * step, 10)


@dataclass(frozen=True)
class AdultCandidate:
    """One draw of the adult population before acceptance: the runner (initial apex on its target
    gait, its base gains once found), its human-like target and what became of it: ``reason`` is
    ``"reached"``, ``"no_flight"`` (the target cadence leaves no flight time with this leg),
    ``"no_gains"`` (no gains of :data:`ADULT_GAIN_GRID` hold v_ref) or ``"not_reached"`` (no run
    of the E_ref search within the tolerances)."""

    participant: Participant
    target_stride_m: float
    target_cadence_hz: float
    reason: str
    e_ref_j: float
    gains_runs: int


def adult_stream(split: str, index: int) -> np.random.Generator:
    """The seeded stream of the adult population's runner ``index`` of ``split`` (its first
    candidate is :func:`adult_candidate` of it)."""
    return np.random.default_rng([POPULATION_SEED, SPLITS[split], index, ADULT_STREAM])


def _batch(q: Participant, gains: np.ndarray | None, e_ref: np.ndarray) -> dict[str, np.ndarray]:
    from .simulate import simulate_batch

    if gains is None:
        plist: list[Participant] | Participant = q
    else:
        plist = [dataclasses.replace(q, k_k_base=float(a), k_theta_base=float(b), k_f_base=float(c)) for a, b, c in gains]
    return simulate_batch(plist, np.ones((len(e_ref), 3)), e_ref, threads=1)


def _objective(out: dict[str, np.ndarray], v_ref: float) -> np.ndarray:
    return speed_objective_met(out["status_name"] == "ok", out["settled"] > 0.5, out["speed_mps"], v_ref)


def adult_base_gains(q: Participant, e_ref_j: float) -> tuple[float, float, float] | None:
    """The base gains of :data:`ADULT_GAIN_GRID`'s rule for runner ``q`` at ``e_ref_j`` (None if no
    gains of the grid hold v_ref)."""
    axes = [_grid(*a) for a in ADULT_GAIN_GRID]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    out = _batch(q, g, np.full(len(g), e_ref_j))
    ok = _objective(out, q.v_ref_mps)
    if not ok.any():
        return None
    idx = np.flatnonzero(ok)
    key = np.lexsort((idx, out["stride_sd_m"][idx], np.abs(out["speed_mps"][idx] - q.v_ref_mps),
                      out["settling_time_s"][idx]))
    a, b, c = g[idx[key[0]]]
    return float(a), float(b), float(c)


def _reach(q: Participant, e_star: float, stride: float, cadence: float) -> tuple[float, Any] | None:
    """The E_ref whose run (weights 1) meets the speed objective with its stride and cadence within
    the tolerances of (stride, cadence) and closest to the stride; None if none does."""
    lo, hi, step = ADULT_E_GRID_J
    e = e_star + _grid(lo, hi, step)
    out = _batch(q, None, e)
    ok = _objective(out, q.v_ref_mps)
    if not ok.any():
        return None
    err = np.where(ok, np.abs(out["stride_m"] - stride), np.inf)
    best = int(np.argmin(err))
    fine = e[best] + _grid(-step, step, ADULT_E_FINE_J)
    fine = fine[fine > 0.0]
    out = _batch(q, None, fine)
    ok = _objective(out, q.v_ref_mps) & (np.abs(out["stride_m"] - stride) <= STRIDE_TOL_M) & (
        np.abs(out["cadence_hz"] - cadence) <= CADENCE_TOL_HZ)
    if not ok.any():
        return None
    i = int(np.argmin(np.where(ok, np.abs(out["stride_m"] - stride), np.inf)))
    return float(fine[i]), {k: float(v[i]) for k, v in out.items() if k != "status_name"}


def adult_candidate(rng: np.random.Generator, name: str = "adult") -> AdultCandidate:
    """One candidate of the adult population from ``rng`` (docs/MODEL.md, "The adult population")."""
    u = {k: float(rng.uniform(lo, hi)) for k, (lo, hi, _) in ADULT_RANGES.items()}
    h = u["height_m"]
    m = u["bmi_kg_per_m2"] * h * h
    l0 = h * u["l0_per_height"]
    k = u["k_dimensionless"] * m * G_MPS2 / l0
    v = u["v_ref_mps"]
    a, b = ADULT_CADENCE_HZ
    cadence = a + b * (v - V_REF_MPS) + u["cadence_offset_hz"]
    stride = v / cadence
    # the stance sweeps about v t_c with t_c = pi sqrt(m / k) (half a period of the leg spring):
    # the landing angle that fits it, and the flight that fills the rest of the step
    t_c = math.pi * math.sqrt(m / k)
    t_f = 1.0 / cadence - t_c
    sweep = v * t_c / (2.0 * l0)
    base = PARTICIPANTS["P2"]
    theta = math.asin(min(sweep, 0.8))
    y0 = l0 * math.cos(theta) + G_MPS2 * max(t_f, 0.0) ** 2 / 8.0
    q = dataclasses.replace(base, name=name, height_m=h, mass_kg=m, l0_m=l0, k_n_per_m=k, c_ns_per_m=u["c_ns_per_m"],
                            v_ref_mps=v, theta0_deg=math.degrees(theta), vx0_mps=v, y0_m=y0, paper_sim=None,
                            experiment=None, table4_weights=(1.0, 1.0, 1.0), base_gains_source="adult rule")
    q = dataclasses.replace(q, e_min_j=q.e_min_formula_j())
    n_g = int(np.prod([len(_grid(*a)) for a in ADULT_GAIN_GRID]))
    if t_f <= 0.0 or sweep > 0.8:
        return AdultCandidate(q, stride, cadence, "no_flight", math.nan, 0)
    e_star = feasible_energy_j(q, stride)
    gains = adult_base_gains(q, e_star)
    if gains is None:
        return AdultCandidate(q, stride, cadence, "no_gains", math.nan, n_g)
    q = dataclasses.replace(q, k_k_base=gains[0], k_theta_base=gains[1], k_f_base=gains[2],
                            base_gains_source=f"adult rule (coarse base-gain search at E* = {e_star:.1f} J)")
    r = _reach(q, e_star, stride, cadence)
    if r is None:
        return AdultCandidate(q, stride, cadence, "not_reached", math.nan, n_g)
    # start on the gait: the apex at v_ref with the target run's energy, and the run from there
    e_ref, s = r
    y_apex = (e_ref - 0.5 * m * v * v) / (m * G_MPS2)
    if y_apex > l0 * math.cos(theta):
        q = dataclasses.replace(q, y0_m=y_apex)
        r = _reach(q, e_star, stride, cadence)
        if r is None:
            return AdultCandidate(q, stride, cadence, "not_reached", math.nan, n_g)
        e_ref, s = r
    target = GaitStats(stride_m=s["stride_m"], stride_sd_m=0.0, cadence_hz=s["cadence_hz"], cadence_sd_hz=0.0,
                       amplitude_mm=s["amplitude_m"] * 1e3, amplitude_sd_mm=0.0)
    q = dataclasses.replace(q, experiment=target, table4_e_ref_j=e_ref)
    return AdultCandidate(q, stride, cadence, "reached", e_ref, n_g)


def adult_support() -> dict[str, tuple[float, float]]:
    """The ranges the adult population's runners can take: mass, L0, stiffness and damping from
    :data:`ADULT_RANGES` (k from the extremes of m / L0 and k L0 / (m g)), the base gains from
    :data:`ADULT_GAIN_GRID`, and v_ref. The start (theta0, vx0, y0) follows from the runner's
    gait, so it is not bounded here."""
    r = {k: (lo, hi) for k, (lo, hi, _) in ADULT_RANGES.items()}
    (h0, h1), (b0, b1), (q0, q1), (s0, s1) = r["height_m"], r["bmi_kg_per_m2"], r["l0_per_height"], r["k_dimensionless"]
    m0, m1 = b0 * h0 * h0, b1 * h1 * h1
    # k = s m g / L0 = s g BMI h / r
    k0, k1 = s0 * G_MPS2 * b0 * h0 / q1, s1 * G_MPS2 * b1 * h1 / q0
    (kk, kth, kf) = ADULT_GAIN_GRID
    return {"mass_kg": (m0, m1), "l0_m": (h0 * q0, h1 * q1), "k_n_per_m": (k0, k1), "c_ns_per_m": r["c_ns_per_m"],
            "k_k_base": (kk[0], kk[1]), "k_theta_base": (kth[0], kth[1]), "k_f_base": (kf[0], kf[1]),
            "v_ref_mps": r["v_ref_mps"]}


MIXED_ADULT_SHARE = 0.5
"""An env with ``population="mixed"`` draws each new runner from the adult bank with this
probability, else from the ``"paper"`` population (one policy for both)."""

ADULT_TRAIN_BANK = 1024
"""An env with ``participant="population"`` and ``population="adult"`` draws training runners
``0 .. ADULT_TRAIN_BANK - 1`` (each drawn once per process and kept: a draw costs about 0.1-0.5 s,
the base-gain rule and the E_ref search, against 6 ms for a ``"paper"`` runner)."""


@functools.lru_cache(maxsize=None)
def _draw_adult(split: str, index: int) -> DrawnRunner:
    rng = adult_stream(split, index)
    for attempt in range(1, MAX_ATTEMPTS + 1):
        c = adult_candidate(rng, name=f"adult-{split}-{index}")
        if c.reason == "reached":
            return DrawnRunner(participant=c.participant, split=split, index=index, base="adult",
                               target_e_ref_j=c.e_ref_j, attempts=attempt)
    raise RuntimeError(f"adult population: no reachable runner in {MAX_ATTEMPTS} draws for {split} index {index}")


def draw_runner(split: str = "train", index: int = 0, population: str = "paper") -> DrawnRunner:
    """Runner ``index`` of ``split`` of ``population`` (:data:`POPULATIONS`; deterministic; see the
    module docstring and, for ``"adult"``, :func:`adult_candidate`)."""
    check_choice("population", population, POPULATIONS)
    check_choice("split", split, tuple(SPLITS))
    size = TRAIN_SIZE if split == "train" else TEST_SIZE
    index = check_int("index", index, 0, size - 1)
    if population == "adult":
        return _draw_adult(split, index)
    rng = _stream(split, index)
    for attempt in range(1, MAX_ATTEMPTS + 1):
        base_name, q, e_target = _candidate(rng)
        s = _runs_well(q, e_target)
        if s is None:
            continue
        target = GaitStats(stride_m=s.stride_m, stride_sd_m=0.0, cadence_hz=s.cadence_hz,  # type: ignore[attr-defined]
                           cadence_sd_hz=0.0, amplitude_mm=s.amplitude_mm, amplitude_sd_mm=0.0)  # type: ignore
        p = dataclasses.replace(q, name=f"pop-{split}-{index}", experiment=target, table4_e_ref_j=e_target)
        return DrawnRunner(participant=p, split=split, index=index, base=base_name, target_e_ref_j=e_target,
                           attempts=attempt)
    raise RuntimeError(f"population: no feasible runner in {MAX_ATTEMPTS} draws for {split} index {index}")


def test_runners(n: int = 200, start: int = 0, population: str = "paper") -> list[Participant]:
    """The held-out runners ``start .. start + n - 1`` of the test split of ``population``."""
    check_choice("population", population, POPULATIONS)
    n = check_int("n", n, 1, TEST_SIZE)
    start = check_int("start", start, 0, TEST_SIZE - n)
    return [draw_runner("test", i, population).participant for i in range(start, start + n)]


test_runners.__test__ = False  # type: ignore[attr-defined]  # (not a test when pytest sees it imported)


def train_runners(n: int, start: int = 0, population: str = "paper") -> list[Participant]:
    """Training runners ``start .. start + n - 1`` of ``population`` (e.g. to choose a baseline's
    gain on them)."""
    check_choice("population", population, POPULATIONS)
    n = check_int("n", n, 1, 1_000_000)
    start = check_int("start", start, 0, TRAIN_SIZE - n)
    return [draw_runner("train", i, population).participant for i in range(start, start + n)]


__all__ = ["POPULATIONS", "ADULT_TRAIN_BANK", "MIXED_ADULT_SHARE", "ADULT_RANGES", "ADULT_CADENCE_HZ", "ADULT_GAIN_GRID", "AdultCandidate", "adult_base_gains",
           "adult_candidate", "POPULATION_SEED", "SPLITS", "TRAIN_SIZE", "TEST_SIZE", "PARAMETER_RANGES", "TARGET_OFFSET_J",
           "SUPPORT_FIELDS", "DrawnRunner", "OutsideSupport", "draw_runner", "initial_corners", "outside_support",
           "population_support", "test_runners", "train_runners"]
