"""The pipeline (:func:`identify`): a trial in, the runner's SLIP parameters and targets out, as
named stages (package docstring, steps 1-9), and the participant it makes (:func:`to_participant`)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..checks import check_range
from ..model.participants import PARTICIPANTS, V_REF_MPS, GaitStats, Participant, apex_error, e_min_j
from .config import DEFAULT_CONFIG, IdentificationError, IdentifyConfig
from .fit import LegFit, bootstrap_ci, check_physical, fit_with_contact, residual_by_phase
from .gait import Flight, estimate_mass, flights_between, gait_targets, touchdown_geometry
from .stances import Signals, Stance, check_running_direction, filter_trial, find_stances, leg_stances
from .trial import validate_trial


@dataclass(frozen=True)
class Diagnostics:
    """What the stages saw, for plots and checks: the filtered signals, the stances (with their
    contact masks), the flights, the leg-force fit and the number of contact iterations."""

    signals: Signals
    stances: list[Stance]
    flights: list[Flight]
    fit: LegFit
    contact_iterations: int

    @property
    def theta_sd_deg(self) -> float:
        return float(np.std([s.theta_deg for s in self.stances], ddof=1))


@dataclass
class Identification:
    """Result of :func:`identify` (SI units; amplitude in mm as in Table 5)."""

    mass_kg: float
    mass_source: str
    k_n_per_m: float
    c_ns_per_m: float
    l0_m: float
    f_push_n: float
    theta0_deg: float
    vx0_mps: float
    y0_m: float
    flight_energy_j: float
    experiment: GaitStats
    n_steps: int
    r2: float
    rms_n: float
    rate_hz: float
    belt_speed_mps: float
    v_ref_mps: float
    config: IdentifyConfig
    speed_mps: float
    n_regression_samples: int
    apex_speed: str = "cog"
    """the apex-speed rule used (``config.apex_speed``, with ``auto`` resolved to ``cog`` or ``impulse``)"""
    cog_apex_speed_mps: float = float("nan")
    """the mean apex speed by the ``cog`` rule (what ``auto`` compares with ``speed_mps``)"""
    active_bounds: tuple[str, ...] = ()
    ci: dict[str, tuple[float, float]] = field(default_factory=dict)
    residual_phase: list[tuple[float, float, float]] = field(default_factory=list)
    diagnostics: Diagnostics | None = field(default=None, repr=False)

    @property
    def cog_apex_below_mean_speed(self) -> bool:
        """The COG's apex speed (``cog`` rule) is below its mean speed: it is not the centre of mass in
        flight (:func:`not_a_centre_of_mass`); False when the ``cog`` rule was not measured."""
        return not_a_centre_of_mass(self.cog_apex_speed_mps, self.speed_mps)

    def summary_dict(self) -> dict[str, Any]:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "diagnostics"}
        d["experiment"] = self.experiment.as_dict()
        d["config"] = dataclasses.asdict(self.config)
        return d


def not_a_centre_of_mass(cog_apex_speed_mps: float, speed_mps: float) -> bool:
    """A COG whose mean apex speed is below its mean speed over the trial is not the centre of mass in
    flight: the centre of mass keeps its horizontal speed in flight, and the horizontal force brakes,
    then propels, in stance, so its apex speed is above its mean speed (``apex_speed = "auto"``)."""
    return bool(cog_apex_speed_mps < speed_mps)


FRAME_DRIFT_MPS = 0.25
"""On a treadmill the runner stays in place: the COG's mean speed in the trial's frame is at most
this, or this fraction of the belt speed if more (a 10 s trial drifting 2.5 m would leave the
belt); over ground (belt speed 0) it is at least this (the runner advances)."""


def check_frame(data: dict[str, np.ndarray], belt_speed_mps: float) -> float:
    """Step 3 (check): the trial's frame fits the belt speed; returns the COG's mean speed in the
    trial's frame (m/s, a least-squares slope of ``cog_x_m``). A trial already in the belt frame
    (or recorded over ground) read with the belt speed, or a treadmill trial read with belt speed
    0, raises :class:`IdentificationError`: moved into the belt frame a second time (or not at
    all) it would fit a runner of about twice (or zero) the speed, with a good-looking R^2."""
    t = np.asarray(data["time_s"], dtype=np.float64)
    drift = float(np.polyfit(t - t[0], np.asarray(data["cog_x_m"], dtype=np.float64), 1)[0])
    if belt_speed_mps > 0.0:
        limit = max(FRAME_DRIFT_MPS, FRAME_DRIFT_MPS * belt_speed_mps)
        if abs(drift) > limit:
            raise IdentificationError(
                f"cog_x_m moves {drift:+.3g} m/s on average, but on a treadmill (belt speed {belt_speed_mps:g} m/s) "
                f"the runner stays in place (at most {limit:.3g} m/s): positions already in the belt frame, or a "
                "trial recorded over ground, need belt speed 0 (--belt-speed 0)")
    elif abs(drift) < FRAME_DRIFT_MPS:
        raise IdentificationError(
            f"cog_x_m moves {drift:+.3g} m/s on average: the runner stays in place, as on a treadmill, but the belt "
            f"speed is 0 (over ground the runner advances at least {FRAME_DRIFT_MPS:g} m/s): give the treadmill's "
            "belt speed (--belt-speed)")
    return drift


def nearest_participant(mass_kg: float) -> Participant:
    """The paper's participant (P1-P4) nearest in mass (Table 1)."""
    return min(PARTICIPANTS.values(), key=lambda p: (abs(p.mass_kg - mass_kg), p.name))


def identify(data: dict[str, np.ndarray], mass_kg: float | None = None, v_ref_mps: float = V_REF_MPS,
             belt_speed_mps: float | None = None, config: IdentifyConfig = DEFAULT_CONFIG) -> Identification:
    """Run the pipeline of the package docstring on a trial (arrays keyed by ``trial.REQUIRED_COLUMNS``).

    Args:
        mass_kg: runner mass (kg), (0, 500]; ``None`` = mean vertical GRF over whole cycles / g.
        v_ref_mps: reference speed written to the participant (m/s), (0, 15]; section 4.1: 2.22.
        belt_speed_mps: treadmill belt speed (m/s), [0, 15]; ``None`` = ``v_ref_mps``; 0 for a trial
            recorded over ground.

    Raises :class:`IdentificationError` (a ``ValueError``) with a one-line message.
    """
    v_ref = check_range("v_ref_mps", v_ref_mps, 0.0, 15.0, False, True)
    v_b = v_ref if belt_speed_mps is None else check_range("belt_speed_mps", belt_speed_mps, 0.0, 15.0)
    if mass_kg is not None:
        check_range("mass_kg", mass_kg, 0.0, 500.0, False, True)
    rate = validate_trial(data, config)
    check_frame(data, v_b)
    sig = filter_trial(data, rate, v_b, config)
    complete = find_stances(sig, config)
    check_running_direction(sig, complete)
    stances = leg_stances(sig, complete, config)
    fit, n_iter = fit_with_contact(sig, stances, config)
    r2, rms = fit.r2_rms()
    k, c, l0 = fit.k_n_per_m, fit.c_ns_per_m, fit.l0_m
    if config.solver == "bounded" and ("k" in fit.active or "k L0" in fit.active):
        free = np.linalg.lstsq(fit.A, fit.f_leg_n, rcond=None)[0]
        raise IdentificationError(f"non-physical fit: k = {free[1]:.6g} N/m, k L0 = {free[0]:.6g} N unconstrained, and "
                                  f"the bounded fit puts {' and '.join(b for b in fit.active if b != 'c')} on its bound "
                                  "0 (k > 0 and L0 > 0 are needed): the data show no leg spring; is this running data "
                                  "in the documented frame?")
    check_physical(k, c, l0)
    m, mass_source = estimate_mass(sig, complete, mass_kg)
    touchdown_geometry(sig, stances, l0, config)
    flights = flights_between(sig, stances, m, config)
    gait = gait_targets(stances, flights, v_b, config)  # its speed and targets do not use the flight speeds
    cog_vx0 = float(np.mean([f.vx_mps for f in flights]))
    rule = config.apex_speed
    if rule == "auto":
        rule = "impulse" if not_a_centre_of_mass(cog_vx0, gait.speed_mps) else "cog"
        if rule == "impulse":
            flights = flights_between(sig, stances, m, dataclasses.replace(config, apex_speed="impulse"))
    elif rule == "impulse":
        cog_vx0 = float("nan")  # (not measured)
    return Identification(
        mass_kg=m, mass_source=mass_source, k_n_per_m=k, c_ns_per_m=c, l0_m=l0, f_push_n=fit.f_push_n(config),
        theta0_deg=float(np.mean([s.theta_deg for s in stances])),
        vx0_mps=float(np.mean([f.vx_mps for f in flights])), y0_m=float(np.mean([f.y_ap_m for f in flights])),
        flight_energy_j=float(np.mean([f.energy_j for f in flights])), experiment=gait.experiment,
        n_steps=len(stances), r2=r2, rms_n=rms, rate_hz=rate, belt_speed_mps=v_b, v_ref_mps=v_ref, config=config,
        speed_mps=gait.speed_mps, n_regression_samples=int(fit.f_leg_n.size), active_bounds=fit.active,
        ci=bootstrap_ci(fit, config), residual_phase=residual_by_phase(fit), apex_speed=rule, cog_apex_speed_mps=cog_vx0,
        diagnostics=Diagnostics(signals=sig, stances=stances, flights=flights, fit=fit, contact_iterations=n_iter),
    )


# --------------------------------------------------------------------------- output
def to_participant(ident: Identification, name: str = "runner", height_m: float | None = None) -> Participant:
    """The identified runner as a :class:`Participant` (see the module docstring for each field).

    ``height_m`` (not measurable from the trial and unused by the simulator) defaults to the
    nearest participant's. Raises :class:`IdentificationError` if a value is out of range or the
    apex is below the touchdown height (the leg could not be placed).
    """
    near = nearest_participant(ident.mass_kg)
    theta = math.radians(ident.theta0_deg)
    low = apex_error(ident.y0_m, ident.l0_m, ident.theta0_deg)
    if low is not None:
        raise IdentificationError(low)
    e_min = e_min_j(ident.mass_kg, ident.l0_m, theta, ident.v_ref_mps)  # section 3.2.3
    try:
        return Participant(
            name=name, height_m=near.height_m if height_m is None else float(height_m),
            mass_kg=ident.mass_kg, k_n_per_m=ident.k_n_per_m, c_ns_per_m=ident.c_ns_per_m, l0_m=ident.l0_m,
            theta0_deg=ident.theta0_deg, vx0_mps=ident.vx0_mps, y0_m=ident.y0_m,
            k_k_base=near.k_k_base, k_theta_base=near.k_theta_base, k_f_base=near.k_f_base, e_min_j=e_min,
            table4_weights=(1.0, 1.0, 1.0), table4_e_ref_j=ident.flight_energy_j, paper_sim=None,
            experiment=ident.experiment, v_ref_mps=ident.v_ref_mps, f_in0_n=ident.f_push_n,
            base_gains_source=(f"Table 3, {near.name} (nearest in mass: {near.mass_kg:g} kg vs "
                               f"{ident.mass_kg:.1f} kg identified)"),
        )
    except ValueError as e:
        raise IdentificationError(f"identified value out of range: {e}") from None


def fit_diagnostics_lines(ident: Identification) -> list[str]:
    """The fit's solver, active bounds, bootstrap intervals and residual by stance phase (text lines)."""
    c = ident.config
    lines = [f"solver: {c.solver}; active bounds: {', '.join(ident.active_bounds) if ident.active_bounds else 'none'}"
             + (" (held at 0 instead of a negative value)" if ident.active_bounds else "")]
    if ident.ci:
        ci = ident.ci
        lines.append(f"95 % bootstrap CI over stances ({c.bootstrap} resamplings, seed {c.bootstrap_seed}): "
                     f"k {ci['k_n_per_m'][0]:.6g}..{ci['k_n_per_m'][1]:.6g} N/m, "
                     f"c {ci['c_ns_per_m'][0]:.4g}..{ci['c_ns_per_m'][1]:.4g} N s/m, "
                     f"L0 {ci['l0_m'][0]:.5g}..{ci['l0_m'][1]:.5g} m, "
                     f"f_push {ci['f_push_n'][0]:.4g}..{ci['f_push_n'][1]:.4g} N")
    if ident.residual_phase:
        lines.append("residual (measured - fitted leg force) by stance phase, mean/RMS N: " + ", ".join(
            f"{p:.2f}: {m:+.0f}/{r:.0f}" for p, m, r in ident.residual_phase))
    return lines


def auto_reason(ident: Identification) -> str:
    """Why ``apex_speed = "auto"`` chose ``impulse`` (empty otherwise)."""
    if ident.config.apex_speed != "auto" or ident.apex_speed != "impulse":
        return ""
    return (f"; chosen by --apex-speed auto: the COG's apex speed {ident.cog_apex_speed_mps:.4f} m/s is below its "
            f"mean speed {ident.speed_mps:.4f} m/s, which a centre of mass is not (this COG is not one in flight)")


def toml_comment(ident: Identification, csv: str = "") -> str:
    """Header comment of the participant TOML: provenance, goodness of fit, assumptions."""
    c = ident.config
    e = ident.experiment
    return "\n".join([
        "SLIP runner identified by `python -m slip_env identify` (slip_env.identify; paper section 4.1, Eq. 11)",
        f"source: {csv or '(in memory)'}, {ident.rate_hz:.6g} Hz, {ident.n_steps} complete steps",
        f"filter: {c.filter_order}th-order zero-lag Butterworth low-pass at {c.cutoff_hz:g} Hz; "
        f"stance: filtered resultant GRF >= {c.stance_threshold_n:g} N",
        f"fit (Eq. 11{' + push-off term' if c.push_term else ''}, "
        f"{'filter-matched model' if c.filter_model else 'unfiltered model'}, contact: {c.contact_rule}, "
        f"{ident.n_regression_samples} samples): R^2 = {ident.r2:.6f}, residual RMS = {ident.rms_n:.3f} N",
        f"k = {ident.k_n_per_m:.6g} N/m, c = {ident.c_ns_per_m:.6g} N s/m, L0 = {ident.l0_m:.6g} m, "
        f"f_push = {ident.f_push_n:.6g} N (-> f_in0_n)",
        *fit_diagnostics_lines(ident),
        f"mass: {ident.mass_source}",
        f"frame: treadmill, belt speed {ident.belt_speed_mps:g} m/s (x_belt = x + v_b t); "
        f"mean speed over the belt {ident.speed_mps:.4f} m/s",
        f"targets: stride {e.stride_m:.4f} m (SD {e.stride_sd_m:.3g}), cadence {e.cadence_hz:.4f} steps/s "
        f"(SD {e.cadence_sd_hz:.3g}), amplitude ({c.amplitude}) {e.amplitude_mm:.2f} mm (SD {e.amplitude_sd_mm:.3g})",
        "table4_e_ref_j = the measured mean flight energy 1/2 m vx^2 + m g y at the apex; "
        "table4_weights = (1, 1, 1); e_min_j = m g L0 cos(theta0) + m v_ref^2 / 2",
        *(() if ident.apex_speed == "cog" else (
            "apex speed (vx0_mps, and vx in table4_e_ref_j): impulse = the centre of mass's flight speed from the "
            "horizontal GRF (constant in flight, changed by the impulse in stance; mean over each apex-to-apex "
            "cycle = the COG's)" + auto_reason(ident),)),
        "height_m: not measured by the trial: --height if given, else the nearest participant's (Table 1); "
        "stored only, unused by the simulator",
    ])
