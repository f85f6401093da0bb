"""Modelling choices the paper leaves open, as named options with documented defaults.

Each default was chosen by the calibration study in ``docs/MODEL.md`` (``python -m
slip_env calibrate``). The evidence is summarised beside each option here.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from ..checks import check_range
from .layout import STATUS_NAMES  # noqa: F401  (re-exported: the names of the status codes)
from .tactics import BUILTIN_TACTICS, MAX_TACTICS, Tactic, active_tactics, registered_tactic

THETA_SIGNS = ("reversed", "printed")
SPEED_MEASURES = ("apex", "touchdown")
EV_INITS = ("zero", "first", "initial")
TAKEOFFS = ("length", "force")
AMPLITUDES = ("half_peak_to_peak", "peak_to_peak", "apex_above_touchdown")
ANGLE_UNITS = ("rad", "deg")
POTENTIAL_TACTICS = ("off", "landing_angle", "rest_length", "push_angle")
"""What the fourth, potential-energy tactic T_p drives (docs/MODEL.md, "The fourth tactic"):
nothing (the paper's three-tactic model), the landing angle, the leg's rest length or the
push-off's direction."""

K_P_BASE = {"landing_angle": 3e-4, "rest_length": 1e-3, "push_angle": 1e-3}
"""T_p's base gain K_p_base per actuator (rad/J for the landing angle, m/J for the rest length),
found by the paper's criterion, the fastest settling (docs/MODEL.md, "The fourth tactic")."""
STANCE_SCHEMES = ("exact", "dense")

MIN_STEP_S = 1e-4
"""Smallest step of the fast integrator (s): the lower end of ``dt_s`` and, through
``kernel.MAX_LEG_RATE_RAD_S``, of the stiffness-scaled step. It bounds the work of a run: a run of
60 s takes at most about (60 s + max_stance_s) / MIN_STEP_S ~ 1.2e6 integration steps (~0.5 s of
CPU; the former lower end, 1e-5 s, took 1.4 s for an ordinary 60 s run of P1); docs/MODEL.md,
"Falls and failures"."""

RANGES: dict[str, tuple[float, float, bool, bool]] = {
    "floor_frac": (0.0, 1.0, False, False),
    "max_stance_s": (0.0, 60.0, False, True),
    "dt_s": (MIN_STEP_S, 0.05, True, True),
    "rtol": (1e-14, 1e-3, True, True),
    "window_s": (0.0, 3600.0, False, True),
    "settle_tol": (0.0, 1.0, False, True),
}
"""(low, high, low_inclusive, high_inclusive) of the numeric options (checked on construction)."""

K_P_BASE_RANGE = (0.0, 1.0, True, True)
"""Allowed ``k_p_base``: [0, 1] (rad/J or m/J; the defaults are about 1e-4)."""


@dataclass(frozen=True)
class ModelOptions:
    """Open modelling choices (see docs/MODEL.md, "Open choices", for the calibration evidence).

    Attributes:
        theta_sign: ``"reversed"`` applies ``theta(i+1) = theta(i) - K_theta (e_v(i) - e_v(i-1))``;
            ``"printed"`` uses Eq. 6's ``+``. With the printed sign every participant falls within
            a few steps (MODEL-NOTES point 1, confirmed by our calibration).
        speed_measure: what v_ave(i) is: ``"apex"`` (apex-to-apex mean horizontal speed of step i)
            or ``"touchdown"`` (between the last two touchdowns).
        ev_init: e_v(-1) for the first theta update: ``"zero"``, ``"first"`` (= e_v(0), so the
            first update is zero) or ``"initial"`` (= v_ref - vx0, the speed error of the
            initial apex state of Table 2).
        takeoff: ``"length"`` (leg back at L0, as the paper states) or ``"force"`` (the first of
            zero leg force and l = L0).
        amplitude: per-step COG amplitude: ``"peak_to_peak"`` (highest minus lowest COG point of
            the step, section 4.2 read literally), ``"half_peak_to_peak"``, or
            ``"apex_above_touchdown"`` (apex height minus touchdown height L0 cos theta).
        angle_units: units in which K_theta acts on theta: ``"rad"`` or ``"deg"``.
        floor_frac: a fall is declared when the COG drops below ``floor_frac * L0``.
        max_stance_s: a stance longer than this is "no_liftoff"; (0, 60] s.
        dt_s: largest step of the fast integrator (8th-order Dormand-Prince, fixed step with exact
            event location), in [MIN_STEP_S, 0.05] = [0.1 ms, 50 ms]; stiff or heavily damped legs
            use ``kernel.STIFF_STEP / (sqrt(k/m) + c/m)`` when that is shorter (never for P1-P4),
            and a leg that would need less than MIN_STEP_S ends the run as ``too_stiff``.
        rtol: relative tolerance of the reference integrator (scipy solve_ivp, DOP853);
            atol is ``rtol * 1e-2`` in SI units.
        window_s: steady-state window for summaries: the last ``window_s`` seconds of the run.
        settle_tol: relative band for the settling time (speed within ``settle_tol`` of v_ref
            and stride within ``settle_tol`` of the window mean, for every later step; with
            the fourth tactic on, the amplitude within ``settle_tol`` of A_ref too).
        potential_tactic: the fourth, potential-energy tactic T_p (docs/MODEL.md, "The fourth
            tactic"): ``"off"`` (default: the paper's three tactics, every output as before),
            ``"landing_angle"``, ``"rest_length"`` or ``"push_angle"`` (what T_p's control offsets). With it on,
            runs take four weights (w_k, w_theta, w_f, w_p) and an amplitude reference.
        k_p_base: T_p's base gain K_p_base (rad/J or m/J); None (default) takes
            :data:`K_P_BASE` of the actuator. Only with the tactic on.
        extra_tactics: names of registered tactics (:func:`slip_env.model.tactics.register_tactic`)
            run after the built-in ones, each with one more weight (its label last); ``()`` (the
            default) runs none, every output as before.
        stance_scheme: how the fast integrator solves a stance: ``"exact"`` (DOP853 steps of
            ``dt_s``, every event located by Newton iteration on the length of the step, each
            iterate one more integration; the calibrated default) or ``"dense"`` (DOP853 steps
            ``kernel.DENSE_STEP_FACTOR`` = 1.25 times as long, the events and the lowest point found
            on the step's 7th-order dense output, SciPy's DOP853 interpolant, with no further
            integration: 1.5 x faster than "exact" one run at a time, 1.1 x in a batch, where both run 4
            stances at a time in SIMD instructions). Measured against the reference integrator: <= 4e-8 m per
            step over the first 50 steps of the Table 4 runs ("exact": <= 1.4e-9 m) and <= 5e-7 m
            over random 60 s runs ("exact": <= 2e-8 m); docs/MODEL.md, "Integrators".
    """

    theta_sign: str = "reversed"
    speed_measure: str = "apex"
    ev_init: str = "initial"
    takeoff: str = "length"
    amplitude: str = "half_peak_to_peak"
    angle_units: str = "rad"
    floor_frac: float = 0.5
    max_stance_s: float = 1.0
    dt_s: float = 0.02
    rtol: float = 1e-11
    window_s: float = 20.0
    settle_tol: float = 0.01
    potential_tactic: str = "off"
    k_p_base: float | None = None
    stance_scheme: str = "exact"
    extra_tactics: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for name, allowed in (
            ("theta_sign", THETA_SIGNS),
            ("speed_measure", SPEED_MEASURES),
            ("ev_init", EV_INITS),
            ("takeoff", TAKEOFFS),
            ("amplitude", AMPLITUDES),
            ("angle_units", ANGLE_UNITS),
            ("potential_tactic", POTENTIAL_TACTICS),
            ("stance_scheme", STANCE_SCHEMES),
        ):
            v = getattr(self, name)
            if v not in allowed:
                raise ValueError(f"{name} must be one of {', '.join(allowed)}; got {v!r}")
        for name, (lo, hi, lo_inc, hi_inc) in RANGES.items():
            check_range(name, getattr(self, name), lo, hi, lo_inc, hi_inc)
        if self.k_p_base is not None:
            if self.potential_tactic == "off":
                raise ValueError("k_p_base is set only with potential_tactic on ("
                                 + ", ".join(POTENTIAL_TACTICS[1:]) + ")")
            check_range("k_p_base", self.k_p_base, *K_P_BASE_RANGE)
        if isinstance(self.extra_tactics, list):  # as read back from as_dict's JSON
            object.__setattr__(self, "extra_tactics", tuple(self.extra_tactics))
        if not isinstance(self.extra_tactics, tuple) or not all(isinstance(n, str) for n in self.extra_tactics):
            raise ValueError(f"extra_tactics must be a tuple of tactic names; got {self.extra_tactics!r}")
        if len(set(self.extra_tactics)) != len(self.extra_tactics):
            raise ValueError(f"extra_tactics names a tactic twice: {self.extra_tactics!r}")
        for name in self.extra_tactics:
            if name in BUILTIN_TACTICS:
                raise ValueError(f"extra_tactics: {name!r} is a built-in tactic (the potential tactic is "
                                 "potential_tactic's)")
            registered_tactic(name)
        if self.n_tactics > MAX_TACTICS:
            raise ValueError(f"at most {MAX_TACTICS} tactics per run; these options have {self.n_tactics}")
        if self.potential_tactic == "push_angle" and self.stance_scheme != "exact":
            raise ValueError("potential_tactic push_angle needs stance_scheme exact (the dense scheme has no "
                             "perpendicular push-off)")

    @property
    def tactics(self) -> tuple[Tactic, ...]:
        """The tactics of a run, in weight order (:func:`slip_env.model.tactics.active_tactics`)."""
        return active_tactics(self)

    @property
    def n_tactics(self) -> int:
        """The number of tactics, and of weights: 3 (the paper's), 4 with the potential-energy
        tactic, and one more per extra tactic."""
        return 3 + (self.potential_tactic != "off") + len(self.extra_tactics)

    @property
    def weight_labels(self) -> tuple[str, ...]:
        """The weights' names, in order (``w_k``, ``w_theta``, ``w_f``, then ``w_p``, ...)."""
        return tuple(t.label for t in self.tactics)

    @property
    def k_p_base_value(self) -> float:
        """K_p_base in use (0 with the tactic off)."""
        if self.potential_tactic == "off":
            return 0.0
        return K_P_BASE[self.potential_tactic] if self.k_p_base is None else float(self.k_p_base)

    def as_dict(self) -> dict[str, Any]:
        """Every option, except the fourth tactic's while it is off, the stance scheme while it
        is the default "exact" and the extra tactics while there are none (so that the JSON of
        every output of the default model is what it was before these options existed)."""
        d = dataclasses.asdict(self)
        if self.potential_tactic == "off":
            del d["potential_tactic"], d["k_p_base"]
        if self.stance_scheme == "exact":
            del d["stance_scheme"]
        if not self.extra_tactics:
            del d["extra_tactics"]
        else:
            d["extra_tactics"] = list(self.extra_tactics)
        return d

    def replace(self, **kw: Any) -> "ModelOptions":
        return dataclasses.replace(self, **kw)

    # integer codes for the kernel
    @property
    def codes(self) -> tuple[int, int, int, int, int, int]:
        return (
            THETA_SIGNS.index(self.theta_sign),
            SPEED_MEASURES.index(self.speed_measure),
            EV_INITS.index(self.ev_init),
            TAKEOFFS.index(self.takeoff),
            AMPLITUDES.index(self.amplitude),
            ANGLE_UNITS.index(self.angle_units),
        )


DEFAULT_OPTIONS = ModelOptions()
