"""Settings and errors of the identification pipeline (paper section 4.1)."""

from __future__ import annotations

from dataclasses import dataclass

from ..checks import check_choice, check_range
from ..model.options import AMPLITUDES, DEFAULT_OPTIONS

SOLVERS = ("bounded", "lstsq")
"""Least-squares solvers of the leg-force fit: ``bounded`` (default) = k >= 0, k L0 >= 0, c >= 0
by ``scipy.optimize.lsq_linear``, used only when the unconstrained solution breaks a bound (so a fit
inside the bounds is bit for bit the unconstrained one); ``lstsq`` = unconstrained
(``numpy.linalg.lstsq``), a fit outside the bounds is refused (the behaviour before the option)."""

APEX_SPEEDS = ("auto", "cog", "impulse")
"""How the horizontal speed at each flight's apex (vx0 and the flight energy E_ref) is measured:
``cog`` (the behaviour before the option) = the slope of a line fitted to the COG's x over the
flight's middle; ``auto`` (default) = ``cog``, unless its mean apex speed is below the COG's mean
speed over the trial (``Identification.speed_mps``), which no centre of mass does (in flight it keeps
its speed, in stance the horizontal force brakes, then propels), and then ``impulse``;
``impulse`` = the centre of mass's flight speed from the horizontal GRF (in flight
the centre of mass moves at a constant horizontal speed, in stance it changes by the horizontal
impulse / m; over the cycle between two consecutive apexes its mean speed is the COG's mean speed
there), so the COG enters only through its mean speed over a cycle (see ``gait.flights_between``).
A marker COG such as the pelvis centroid is not the centre of mass in flight: on runner 2 of
Fukuchi et al. 2017 (4.5 m/s) its mid-flight speed is 4.4798 m/s, below the mean speed 4.4999 m/s,
against 4.5962 m/s by ``impulse`` (docs, "Real runners")."""

CONTACT_RULES = ("leg_length", "threshold")
"""Contact (foot on the belt) in the model force: where l <= the fitted L0 (iterated), or the 50 N stance."""


class IdentificationError(ValueError):
    """Bad input or a failed identification; the message is one line naming the problem."""


@dataclass(frozen=True)
class IdentifyConfig:
    """Settings of the identification pipeline.

    Attributes:
        cutoff_hz: low-pass cutoff (Hz), section 4.1: 20.
        filter_order: Butterworth order (section 4.1: 4; zero-lag = applied forwards and backwards).
        stance_threshold_n: stance where the filtered resultant GRF >= this (N), section 4.1: 50.
        min_steps: fewer complete steps is an error (default 10).
        edge_trim_s: the COP is trusted from this long (s) after the 50 N touchdown crossing to this
            long before the take-off crossing; also the regression window of ``filter_model=False``.
        push_term: fit Eq. 4's push-off force f_push along with Eq. 11 (see the package docstring).
        filter_model: filter the model's regressors like the data (see the package docstring).
        contact_rule: contact in the model force, one of :data:`CONTACT_RULES`.
        min_stance_s: shorter supra-threshold segments are ignored as spikes (s).
        time_jitter: allowed relative deviation of a sample interval from the median interval.
        amplitude: amplitude definition, one of ``options.AMPLITUDES`` (the simulator's default).
        solver: one of :data:`SOLVERS`.
        bootstrap: number of bootstrap resamplings over stances for the confidence intervals (0: none).
        bootstrap_seed: seed of the bootstrap resampling.
        apex_speed: how the apex horizontal speed is measured, one of :data:`APEX_SPEEDS`
            (``Identification.apex_speed`` is the rule ``auto`` chose).
    """

    cutoff_hz: float = 20.0
    filter_order: int = 4
    stance_threshold_n: float = 50.0
    min_steps: int = 10
    edge_trim_s: float = 0.03
    push_term: bool = True
    filter_model: bool = True
    contact_rule: str = "leg_length"
    min_stance_s: float = 0.08
    time_jitter: float = 0.01
    amplitude: str = DEFAULT_OPTIONS.amplitude
    solver: str = "bounded"
    bootstrap: int = 0
    bootstrap_seed: int = 0
    apex_speed: str = "auto"

    def __post_init__(self) -> None:
        check_choice("solver", self.solver, SOLVERS)
        check_range("bootstrap", self.bootstrap, 0, 100_000)
        check_range("bootstrap_seed", self.bootstrap_seed, 0, 2**32 - 1)
        check_range("cutoff_hz", self.cutoff_hz, 0.0, 1e4, False, True)
        check_range("filter_order", self.filter_order, 1, 12)
        check_range("stance_threshold_n", self.stance_threshold_n, 0.0, 1e5, False, True)
        check_range("min_steps", self.min_steps, 2, 1e6)
        check_range("edge_trim_s", self.edge_trim_s, 0.0, 1.0)
        check_range("min_stance_s", self.min_stance_s, 0.0, 10.0)
        check_range("time_jitter", self.time_jitter, 0.0, 0.5)
        check_choice("contact_rule", self.contact_rule, CONTACT_RULES)
        check_choice("amplitude", self.amplitude, AMPLITUDES)
        check_choice("apex_speed", self.apex_speed, APEX_SPEEDS)


DEFAULT_CONFIG = IdentifyConfig()

FIT_METHODS = {
    "bounded": {},
    "lstsq": {"solver": "lstsq"},
    "eq11": {"solver": "lstsq", "push_term": False, "filter_model": False, "contact_rule": "threshold"},
}
"""Named fits (``identify --fit``): ``bounded`` (default: Eq. 11 + push-off term, filter-matched,
leg-length contact, bounds k, c, k L0 >= 0), ``lstsq`` (the same, unconstrained: a non-physical
fit is refused) and ``eq11`` (the literal Eq. 11: no push term, unfiltered model, contact = the
50 N stance, unconstrained). Each maps to :class:`IdentifyConfig` fields."""


def fit_config(method: str, **kw) -> IdentifyConfig:
    """The :class:`IdentifyConfig` of a named fit (:data:`FIT_METHODS`), with extra fields ``kw``."""
    check_choice("fit", method, tuple(FIT_METHODS))
    return IdentifyConfig(**{**FIT_METHODS[method], **kw})
