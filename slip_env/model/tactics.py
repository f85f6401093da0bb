"""The motion tactics as a table: one :class:`Tactic` per tactic, and every layer iterates over it.

A tactic is a control law applied once per running step (after each apex, from the measurements of
the step just run)::

    u(i+1) = u(i) + w K_base e(i)

with ``e`` one of the model's error :data:`SIGNALS`, ``u`` one of its :data:`ACTUATORS`, ``K_base``
the tactic's base gain and ``w`` its weight (the tuned quantity, in :data:`WEIGHT_RANGE`). The
paper's three tactics (Eq. 5-10) and the fourth, potential-energy tactic (docs/MODEL.md, "The
fourth tactic") are rows of this table:

==============  =======  ====================  ==================  ======================
tactic          weight   signal e(i)           actuator u          base gain K_base
==============  =======  ====================  ==================  ======================
stiffness       w_k      e_v(i)                leg stiffness k     K_k_base (Table 3)
landing_angle   w_theta  e_v(i) - e_v(i-1)     landing angle theta -/+ K_theta_base (Table 3; ``theta_sign``)
push_off        w_f      E_ref - E(i)          push-off force f_in K_f_base (Table 3)
potential       w_p      m g (A_ref - A(i))    T_p's control p     +/- K_p_base (``potential_tactic``)
==============  =======  ====================  ==================  ======================

The compiled kernel knows the signals and the actuators (they are the model's physics), not the
tactics: :func:`kernel_rows` writes each active tactic as one row of codes and gains into the
run's parameters, and ``kernel.update_controls`` applies the rows in order. A new tactic that
combines an existing signal with an existing actuator is therefore one :class:`Tactic` and one
:func:`register_tactic` call; ``ModelOptions(extra_tactics=(name,))`` switches it on, and
simulate, the envs, the grid and CMA-ES take one more weight (its label last). A new signal or
actuator is new physics: a code here and a branch in ``kernel.update_controls``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

if TYPE_CHECKING:  # annotations only: participants and options import this module
    from .options import ModelOptions
    from .participants import Participant

SIGNALS = ("speed_error", "speed_error_change", "energy_error", "potential_error")
"""The error signals a tactic can use (kernel codes = index): the speed error e_v(i) = v_ref -
v_ave(i) (m/s), its change e_v(i) - e_v(i-1) (m/s), the energy error E_ref - E(i) (J) and the
potential-energy error m g (A_ref - A(i)) (J)."""

ACTUATORS = ("stiffness", "landing_angle", "push_off_force", "potential_control")
"""What a tactic can drive (kernel codes = index): the leg stiffness k (N/m), the landing angle
theta (rad), the push-off force f_in (N) and T_p's control p (what it offsets is the
``potential_tactic`` option: the landing angle, the rest length or the push-off's angle)."""

WEIGHT_RANGE = (0.0, 2.0)
"""Allowed tactic weights w_j (section 3.2.3: 0.0 <= w <= 2.0)."""

MAX_TACTICS = 8
"""Tactics one run can have at once: the rows of the kernel's parameter vector
(``layout.PARAMS``) reserved for them."""

TACTIC_COLUMNS = ("signal", "actuator", "gain", "scale", "first_update")
"""The kernel's row of one tactic: signal and actuator codes, the gain K = w K_base, a unit
factor on the change (pi/180 for a landing angle whose gain is in degrees) and the first control
update it acts in."""


@dataclass(frozen=True)
class Tactic:
    """One motion tactic (module docstring).

    Attributes:
        name: its name (``ModelOptions.extra_tactics`` names registered tactics by it).
        label: its weight's name in every table, column and CLI (``w_k``, ...); unique.
        signal: one of :data:`SIGNALS`.
        actuator: one of :data:`ACTUATORS`.
        base_gain: ``(participant, options) -> K_base``, signed as the control law adds it
            (units: the actuator's per the signal's).
        first_update: the first control update it acts in (1: after the first step; the fourth
            tactic waits for the second, docs/MODEL.md).
        unit_scale: ``options -> factor`` on the change (1: the gain is in SI units).
        description: one line for docs and tables.
    """

    name: str
    label: str
    signal: str
    actuator: str
    base_gain: Callable[["Participant", "ModelOptions"], float]
    first_update: int = 1
    unit_scale: Callable[["ModelOptions"], float] = lambda options: 1.0
    description: str = ""

    def __post_init__(self) -> None:
        if self.signal not in SIGNALS:
            raise ValueError(f"tactic {self.name!r}: signal must be one of {', '.join(SIGNALS)}; got {self.signal!r}")
        if self.actuator not in ACTUATORS:
            raise ValueError(f"tactic {self.name!r}: actuator must be one of {', '.join(ACTUATORS)}; "
                             f"got {self.actuator!r}")
        if self.first_update not in (1, 2):
            raise ValueError(f"tactic {self.name!r}: first_update must be 1 or 2; got {self.first_update!r}")

    def kernel_row(self, p: "Participant", options: "ModelOptions", weight: float) -> tuple[float, ...]:
        """This tactic's row of the kernel's parameters (:data:`TACTIC_COLUMNS`) at ``weight``."""
        return (float(SIGNALS.index(self.signal)), float(ACTUATORS.index(self.actuator)),
                weight * self.base_gain(p, options), float(self.unit_scale(options)), float(self.first_update))


def _theta_base(p: "Participant", options: "ModelOptions") -> float:
    # Eq. 6 as printed adds K_theta (e_v(i) - e_v(i-1)); "reversed" (the default) subtracts it
    return (-1.0 if options.theta_sign == "reversed" else 1.0) * p.k_theta_base


def _theta_scale(options: "ModelOptions") -> float:
    return math.pi / 180.0 if options.angle_units == "deg" else 1.0


def _potential_base(p: "Participant", options: "ModelOptions") -> float:
    # a steeper landing (smaller theta) lowers the amplitude; a longer rest length, or a push-off
    # turned forward, lowers it too, so those actuators take the error with the other sign
    k = options.k_p_base_value
    return k if options.potential_tactic == "landing_angle" else -k


STIFFNESS = Tactic("stiffness", "w_k", "speed_error", "stiffness", lambda p, o: p.k_k_base,
                   description="leg stiffness from the speed error (Eq. 5, 8)")
LANDING_ANGLE = Tactic("landing_angle", "w_theta", "speed_error_change", "landing_angle", _theta_base,
                       unit_scale=_theta_scale,
                       description="landing angle from the change of the speed error (Eq. 6, 9)")
PUSH_OFF = Tactic("push_off", "w_f", "energy_error", "push_off_force", lambda p, o: p.k_f_base,
                  description="push-off force from the energy error (Eq. 7, 10)")
POTENTIAL = Tactic("potential", "w_p", "potential_error", "potential_control", _potential_base, first_update=2,
                   description="T_p's control from the potential-energy (amplitude) error (docs/MODEL.md)")

PAPER_TACTICS = (STIFFNESS, LANDING_ANGLE, PUSH_OFF)
"""The paper's three tactics, in the order of every weight vector."""

BUILTIN_TACTICS = tuple(t.name for t in (*PAPER_TACTICS, POTENTIAL))
"""The names of the built-in tactics (the fourth is switched on by ``potential_tactic``)."""

_REGISTRY: dict[str, Tactic] = {t.name: t for t in (*PAPER_TACTICS, POTENTIAL)}


def register_tactic(tactic: Tactic) -> Tactic:
    """Make ``tactic`` available to ``ModelOptions(extra_tactics=(tactic.name,))``; its name and
    label must be new (ValueError otherwise). Returns it."""
    if not isinstance(tactic, Tactic):
        raise TypeError(f"register_tactic takes a Tactic, got {type(tactic).__name__}")
    if tactic.name in _REGISTRY:
        raise ValueError(f"a tactic named {tactic.name!r} is already registered")
    if any(t.label == tactic.label for t in _REGISTRY.values()):
        raise ValueError(f"a tactic with the weight label {tactic.label!r} is already registered")
    _REGISTRY[tactic.name] = tactic
    return tactic


ENTRY_POINT_GROUP = "sliprun.tactics"
"""The entry-point group through which an installed package offers tactics: each entry point is a
:class:`Tactic` (or a callable returning one), registered under its name the first time an
unknown tactic is asked for, so that ``--extra-tactics NAME`` works from the command line too."""

_plugins_loaded = False


def _load_plugins() -> None:
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        obj = ep.load()
        tactic = obj if isinstance(obj, Tactic) else obj()
        if not isinstance(tactic, Tactic) or tactic.name != ep.name:
            raise ValueError(f"entry point {ep.name!r} of {ENTRY_POINT_GROUP!r} ({ep.value}) is not a Tactic named "
                             f"{ep.name!r}")
        if tactic.name not in _REGISTRY:
            register_tactic(tactic)


def registered_tactic(name: str) -> Tactic:
    """The registered tactic ``name`` (ValueError naming the registered ones if unknown); an
    unknown name first loads the installed packages' tactics (:data:`ENTRY_POINT_GROUP`)."""
    if name not in _REGISTRY:
        _load_plugins()
    try:
        return _REGISTRY[name]
    except KeyError:
        extra = ", ".join(n for n in _REGISTRY if n not in BUILTIN_TACTICS) or "none"
        raise ValueError(f"no tactic named {name!r} is registered (registered beside the built-in ones: {extra}; "
                         f"register_tactic, or an entry point in {ENTRY_POINT_GROUP!r})") from None


def active_tactics(options: "ModelOptions") -> tuple[Tactic, ...]:
    """The tactics of a run with ``options``, in weight order: the paper's three, the fourth
    (``potential_tactic`` on), then ``extra_tactics`` in their order."""
    out = PAPER_TACTICS + ((POTENTIAL,) if options.potential_tactic != "off" else ())
    return out + tuple(registered_tactic(n) for n in options.extra_tactics)


__all__ = ["SIGNALS", "ACTUATORS", "WEIGHT_RANGE", "MAX_TACTICS", "TACTIC_COLUMNS", "Tactic", "STIFFNESS",
           "LANDING_ANGLE", "PUSH_OFF", "POTENTIAL", "PAPER_TACTICS", "BUILTIN_TACTICS", "ENTRY_POINT_GROUP", "register_tactic", "registered_tactic",
           "active_tactics"]
