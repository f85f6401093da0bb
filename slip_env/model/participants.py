"""Participants P1-P4 of Kitagawa et al. (Appl. Sci. 2025, 15(6), 3221), Tables 1-5.

Every number is stored in an immutable record and tagged with its source: the
``source`` entry of each dataclass field's metadata names the table (or section)
it comes from, e.g. ``field_sources(Participant)["k_n_per_m"] == "Table 1"``.

Users define new runners in TOML (:func:`load_participant`) or override any parameter
of an existing one (:meth:`Participant.replace`, CLI ``--set name=value``).

Units: SI throughout (kg, N/m, N s/m, m, m/s, J); the landing angle is stored in
degrees as printed in Table 2 (``theta0_deg``) and converted by the model.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from ..checks import check_name, check_range, is_number, shown
from .tactics import PAPER_TACTICS, POTENTIAL, WEIGHT_RANGE

G_MPS2 = 9.81
"""Gravitational acceleration used throughout (m/s^2); the paper gives no value, 9.81 is
what reproduces Table 3's E_min closest (see docs/MODEL.md)."""

V_REF_MPS = 2.22
"""Reference (treadmill) speed, section 4.1 of the paper."""


def e_min_j(mass_kg: float, l0_m: float, theta0_rad: float, v_ref_mps: float, g: float = G_MPS2) -> float:
    """E_min = m g L0 cos(theta0) + m v_ref^2 / 2 (section 3.2.3): the energy of a runner at the
    reference speed with its COG at the touchdown height, the low end of the paper's E_ref sweep."""
    return mass_kg * g * (l0_m * math.cos(theta0_rad)) + 0.5 * mass_kg * v_ref_mps**2


def _src(source: str, **kw: Any) -> Any:
    return field(metadata={"source": source}, **kw)


@dataclass(frozen=True)
class GaitStats:
    """Mean and SD of stride (m), cadence (steps/s) and amplitude (mm): one side of Table 5."""

    stride_m: float
    stride_sd_m: float
    cadence_hz: float
    cadence_sd_hz: float
    amplitude_mm: float
    amplitude_sd_mm: float

    def as_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class Participant:
    """One runner: SLIP parameters, initial apex state, base gains, weights and targets.

    Field metadata ``source`` names the table each value comes from.
    """

    name: str = _src("Table 1")
    height_m: float = _src("Table 1")
    mass_kg: float = _src("Table 1 (m)")
    k_n_per_m: float = _src("Table 1 (k)")
    c_ns_per_m: float = _src("Table 1 (c)")
    l0_m: float = _src("Table 1 (L0)")
    theta0_deg: float = _src("Table 2 (theta0)")
    vx0_mps: float = _src("Table 2 (vx0)")
    y0_m: float = _src("Table 2 (y0)")
    k_k_base: float = _src("Table 3 (K_k_base), N/m per m/s")
    k_theta_base: float = _src("Table 3 (K_theta_base), rad per m/s")
    k_f_base: float = _src("Table 3 (K_f_base), N per J")
    e_min_j: float = _src("Table 3 (E_min)")
    table4_weights: tuple[float, float, float] = _src("Table 4 (w_k, w_theta, w_f)")
    table4_e_ref_j: float = _src("Table 4 (E_ref)")
    paper_sim: GaitStats | None = _src("Table 5 (Sim)", default=None)
    experiment: GaitStats | None = _src("Table 5 (Exp)", default=None)
    v_ref_mps: float = _src("Section 4.1 (treadmill speed)", default=V_REF_MPS)
    f_in0_n: float = _src("not in the paper: initial push-off force, default 0", default=0.0)
    base_gains_source: str = _src("provenance note", default="Table 3")

    def __post_init__(self) -> None:
        validate_participant(self)

    # ------------------------------------------------------------------ helpers
    @property
    def theta0_rad(self) -> float:
        return math.radians(self.theta0_deg)

    @property
    def base_gains(self) -> tuple[float, float, float]:
        """(K_k_base, K_theta_base, K_f_base), Table 3."""
        return (self.k_k_base, self.k_theta_base, self.k_f_base)

    def e_min_formula_j(self, g: float = G_MPS2) -> float:
        """E_min of section 3.2.3 from this runner's parameters (:func:`e_min_j`; Table 3 rounds it)."""
        return e_min_j(self.mass_kg, self.l0_m, self.theta0_rad, self.v_ref_mps, g)

    def replace(self, **overrides: Any) -> "Participant":
        """A copy with parameters overridden; accepts field names or the short aliases
        of :data:`ALIASES` (``m, k, c, L0, theta0, vx0, y0, K_k, K_theta, K_f, E_min, v_ref``).

        What the copy inherits is what stays true of it (:data:`RESULT_FIELDS`): when a value that
        enters the simulation changes (any field but :data:`DESCRIPTIVE_FIELDS`), ``paper_sim``
        (Table 5's simulation of the paper's exact runner) is dropped, unless the overrides set it.
        """
        resolved: dict[str, Any] = {}
        for key, value in overrides.items():
            name = resolve_field(key)
            _check_once(resolved, name, key, overrides)
            resolved[name] = _coerce(name, value)
        changed = {n for n, v in resolved.items() if v != getattr(self, n)}
        if changed - set(DESCRIPTIVE_FIELDS):
            resolved.update({n: None for n in RESULT_FIELDS if n not in resolved})
        return dataclasses.replace(self, **resolved)

    def targets(self) -> GaitStats:
        """The experimental means of Table 5 (what tuners match by default)."""
        if self.experiment is None:
            raise ValueError(f"participant {self.name!r} has no experimental targets ([experiment] in its TOML)")
        return self.experiment

    def to_toml_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if v is None:
                continue
            if isinstance(v, GaitStats):
                d[f.name] = v.as_dict()
            elif isinstance(v, tuple):
                d[f.name] = list(v)
            else:
                d[f.name] = v
        return d


ALIASES: dict[str, str] = {
    "m": "mass_kg",
    "mass": "mass_kg",
    "k": "k_n_per_m",
    "c": "c_ns_per_m",
    "L0": "l0_m",
    "l0": "l0_m",
    "theta0": "theta0_deg",
    "vx0": "vx0_mps",
    "y0": "y0_m",
    "K_k": "k_k_base",
    "K_theta": "k_theta_base",
    "K_f": "k_f_base",
    "E_min": "e_min_j",
    "e_min": "e_min_j",
    "v_ref": "v_ref_mps",
    "f_in0": "f_in0_n",
    "E_ref": "table4_e_ref_j",
    "e_ref": "table4_e_ref_j",
}

_FIELD_NAMES = {f.name for f in dataclasses.fields(Participant)}

# (low, high, low_inclusive, high_inclusive) for numeric fields; ranges are physical sanity.
RANGES: dict[str, tuple[float, float, bool, bool]] = {
    "height_m": (0.0, 3.0, False, True),
    "mass_kg": (0.0, 500.0, False, True),
    "k_n_per_m": (0.0, 1e6, False, True),
    "c_ns_per_m": (0.0, 1e5, True, True),
    "l0_m": (0.0, 3.0, False, True),
    "theta0_deg": (0.0, 60.0, True, False),
    "vx0_mps": (0.0, 15.0, False, True),
    "y0_m": (0.0, 5.0, False, True),
    "k_k_base": (-1e6, 1e6, True, True),
    "k_theta_base": (-10.0, 10.0, True, True),
    "k_f_base": (-1e4, 1e4, True, True),
    "e_min_j": (0.0, 1e5, False, True),
    "table4_e_ref_j": (0.0, 1e5, False, True),
    "v_ref_mps": (0.0, 15.0, False, True),
    "f_in0_n": (-1e5, 1e5, True, True),
}

GAIT_RANGE = (0.0, 1e4)
"""Allowed value of every :class:`GaitStats` entry (m, steps/s, mm and their SDs), inclusive."""

GAIT_POSITIVE = ("stride_m", "cadence_hz")
""":class:`GaitStats` entries that must be above 0 (a stride or cadence of 0 is no gait, and the
tuners divide by them): (0, 1e4]."""


def _gait_range(key: str) -> tuple[float, float, bool, bool]:
    return (*GAIT_RANGE, key not in GAIT_POSITIVE, True)

DESCRIPTIVE_FIELDS = ("name", "height_m", "base_gains_source", "experiment", "paper_sim")
"""Fields that do not enter the simulation: the name, the body height (stored only), the base gains'
provenance note, the experimental targets (a measurement of the person, what tuners match) and
the paper's simulated result. Changing them keeps :data:`RESULT_FIELDS`."""

RESULT_FIELDS = ("paper_sim",)
"""Results for the exact runner of the paper (Table 5's simulation: its parameters, Table 4's
strategy, the paper's model). A copy that changes any other field no longer has them
(:meth:`Participant.replace`, TOML ``base``, ``--set``). Everything else is inherited: the model
parameters, gains and Table 4's weights and E_ref are settings (the runner's default strategy,
no longer the paper's grid optimum for a changed runner), and ``experiment`` stays the target."""

INIT_NOISE_HALF_WIDTHS = {"theta0_deg": 2.0, "vx0_mps": 0.1, "y0_m": 0.02}
"""Half-widths of the uniform initial-apex perturbation of an episode at ``init_noise = 1`` (the
envs scale them linearly by ``init_noise`` in [0, 1]): theta0 +- 2 deg, vx0 +- 0.1 m/s, y0 +- 0.02 m."""

WEIGHT_LABELS = tuple(t.label for t in (*PAPER_TACTICS, POTENTIAL))
"""The built-in tactics' weights in order; w_p (the fourth, potential-energy tactic) only with
``ModelOptions.potential_tactic`` on. A run's own list is ``ModelOptions.weight_labels`` (with
any extra tactics)."""


def weight_labels(n: int = 3) -> tuple[str, ...]:
    """The names of the first ``n`` built-in tactic weights (3: the paper's, 4: with w_p)."""
    if not 1 <= n <= len(WEIGHT_LABELS):
        raise ValueError(f"the number of tactic weights must be in [1, {len(WEIGHT_LABELS)}], got {n!r}")
    return WEIGHT_LABELS[:n]


def check_weights(weights: Any, name: str = "weights", n: int = 3,
                  labels: tuple[str, ...] | None = None) -> tuple[float, ...]:
    """Validate tactic weights against [0, 2]: ``labels`` (``ModelOptions.weight_labels``), or
    the first ``n`` built-in ones (3: (w_k, w_theta, w_f); 4: with w_p)."""
    labels = weight_labels(n) if labels is None else tuple(labels)
    n = len(labels)
    bad = f"{name} must be {n} numbers ({', '.join(labels)}) in [0, 2], got {shown(weights)}"
    if isinstance(weights, (str, bytes, Mapping)) or getattr(weights, "ndim", 1) != 1:
        raise ValueError(bad)  # a string is not a sequence of numbers ("012" is not (0, 1, 2))
    try:
        items = list(weights)
    except TypeError:
        raise ValueError(bad) from None
    if not all(is_number(x) for x in items):
        raise ValueError(bad)
    w = tuple(float(x) for x in items)
    if len(w) != n:
        extra = " (w_p is given only with the potential_tactic option on)" if len(w) == 4 and n == 3 else ""
        raise ValueError(f"{name} must have {n} entries ({', '.join(labels)}), got {len(w)}{extra}")
    for label, x in zip(labels, w):
        check_range(f"{name}.{label}", x, *WEIGHT_RANGE)
    return w


def validate_participant(p: Participant) -> None:
    check_name("participant name", p.name)  # it names the grid's directory (agents.grid.spec)
    for fname, (lo, hi, li, hi_inc) in RANGES.items():
        check_range(fname, getattr(p, fname), lo, hi, li, hi_inc)
    check_weights(p.table4_weights, "table4_weights")
    for label in ("paper_sim", "experiment"):
        stats = getattr(p, label)
        if stats is not None:
            for f in dataclasses.fields(GaitStats):
                check_range(f"{label}.{f.name}", getattr(stats, f.name), *_gait_range(f.name))


APEX_FIELDS = ("y0_m", "l0_m", "theta0_deg")
"""The fields that decide whether a run can start from the initial apex (:func:`apex_error`)."""


def apex_error(y0_m: float, l0_m: float, theta0_deg: float) -> str | None:
    """Why a run cannot start from the apex at height ``y0_m`` with leg ``l0_m`` placed at
    ``theta0_deg`` (None: it can): the apex must be above the touchdown height L0 cos(theta0), or
    the model cannot place its leg (the run would end at once with status ``apex_below_touchdown``).

    The one rule that identify applies to the runner it writes and every command applies to the
    runner it is given (:func:`slip_env.cli.common.resolve_participant`), before any work. A
    :class:`Participant` may hold such a start: the library simulates it on purpose (the fall
    statuses, the envs' perturbed starts)."""
    y_td = l0_m * math.cos(math.radians(theta0_deg))
    if y0_m > y_td:
        return None
    digits = next((d for d in range(6, 18) if f"{y0_m:.{d}g}" != f"{y_td:.{d}g}"), 17)  # (two heights that differ look it)
    return (f"apex height y0_m = {y0_m:.{digits}g} m is not above the touchdown height L0 cos(theta0) = "
            f"{y_td:.{digits}g} m (l0_m = {l0_m:.6g} m, theta0_deg = {theta0_deg:.6g}): the model could not place its leg")


def _check_once(resolved: Mapping[str, Any], name: str, key: str, given: Mapping[str, Any]) -> None:
    """ValueError if ``name`` was already set under another key (``k`` and ``k_n_per_m`` both)."""
    if name in resolved:
        other = [k for k in given if k != key and ALIASES.get(k, k) == name]
        raise ValueError(f"{name} is given twice ({', '.join(map(repr, [*other, key]))}); give it once")


def resolve_field(key: str) -> str:
    name = ALIASES.get(key, key)
    if name not in _FIELD_NAMES or name == "name":
        allowed = sorted(set(ALIASES) | (_FIELD_NAMES - {"name", "paper_sim", "experiment", "base_gains_source"}))
        raise ValueError(f"unknown participant parameter {key!r}; allowed: {', '.join(allowed)}")
    return name


def _coerce(name: str, value: Any) -> Any:
    if name in ("paper_sim", "experiment"):
        if value is None or isinstance(value, GaitStats):
            return value
        if isinstance(value, Mapping):
            return _gait_stats(name, value)
        raise ValueError(f"{name} must be a table of {', '.join(f.name for f in dataclasses.fields(GaitStats))}")
    if name == "table4_weights":
        return check_weights(value, name)
    if name == "base_gains_source":
        if not isinstance(value, str):
            raise ValueError(f"base_gains_source must be a string, got {shown(value)}")
        return value
    lo, hi, li, hi_inc = RANGES.get(name, (-math.inf, math.inf, True, True))
    return check_range(name, value, lo, hi, li, hi_inc)


def _gait_stats(name: str, table: Mapping[str, Any]) -> GaitStats:
    """A ``[experiment]`` / ``[paper_sim]`` table as :class:`GaitStats`: all six keys, each a number
    in :data:`GAIT_RANGE` (ValueError names the table and the key). A table replaces the base
    participant's whole: a mean is never paired with another source's SD."""
    keys = [f.name for f in dataclasses.fields(GaitStats)]
    unknown = [str(k) for k in table if k not in keys]
    if unknown:
        raise ValueError(f"{name}: unknown key(s) {', '.join(unknown)}; keys: {', '.join(keys)}")
    missing = [k for k in keys if k not in table]
    if missing:
        raise ValueError(f"{name} lacks {', '.join(missing)} (a table needs all of {', '.join(keys)})")
    return GaitStats(**{k: check_range(f"{name}.{k}", table[k], *_gait_range(k)) for k in keys})


def field_sources(cls: type = Participant) -> dict[str, str]:
    """Map each field name to the table it comes from."""
    return {f.name: f.metadata.get("source", "") for f in dataclasses.fields(cls)}


def _p(name: str, height: float, m: float, k_kn: float, c: float, l0: float, theta0: float, vx0: float, y0: float,
       kk: float, kth: float, kf: float, emin: float, w: tuple[float, float, float], eref: float,
       sim: tuple[float, ...], exp: tuple[float, ...]) -> Participant:
    return Participant(
        name=name, height_m=height, mass_kg=m, k_n_per_m=k_kn * 1000.0, c_ns_per_m=c, l0_m=l0,
        theta0_deg=theta0, vx0_mps=vx0, y0_m=y0, k_k_base=kk, k_theta_base=kth, k_f_base=kf, e_min_j=emin,
        table4_weights=w, table4_e_ref_j=eref, paper_sim=GaitStats(*sim), experiment=GaitStats(*exp),
    )


#  Table 1: height, m, k (kN/m), c, L0 | Table 2: theta0 deg, vx0, y0 | Table 3: K_k, K_theta, K_f, E_min
#  Table 4: (w_k, w_theta, w_f), E_ref | Table 5 sim / exp: stride, SD, cadence, SD, amplitude mm, SD
PARTICIPANTS: dict[str, Participant] = {
    "P1": _p("P1", 1.76, 72.4, 28.5, 205, 1.03, 10.7, 2.25, 1.10, -1000, 0.15, 11, 900, (0.6, 1.2, 0.6), 936,
             (0.796, 1.40e-4, 2.79, 5.40e-4, 50.1, 2.85e-2), (0.797, 2.22e-2, 2.79, 2.05e-2, 41.4, 1.05)),
    "P2": _p("P2", 1.72, 71.6, 27.3, 121, 1.02, 11.8, 2.29, 1.05, -1200, 0.16, 10, 890, (0.6, 1.0, 2.0), 926,
             (0.871, 7.00e-4, 2.55, 3.79e-3, 61.8, 2.45e-1), (0.873, 2.31e-2, 2.55, 1.47e-2, 43.4, 1.26)),
    "P3": _p("P3", 1.64, 64.7, 31.8, 264, 0.97, 10.6, 2.29, 1.01, -2000, 0.16, 14, 770, (0.4, 1.0, 0.4), 804,
             (0.819, 8.90e-4, 2.71, 3.37e-3, 56.5, 1.76e-1), (0.817, 2.48e-2, 2.71, 2.12e-2, 46.8, 1.01)),
    "P4": _p("P4", 1.71, 55.0, 20.0, 67, 1.00, 11.7, 2.28, 1.05, -600, 0.15, 8, 660, (1.0, 0.8, 1.8), 710,
             (0.954, 3.70e-4, 2.33, 2.00e-3, 77.9, 1.69e-1), (0.958, 3.05e-2, 2.32, 2.14e-2, 60.2, 1.93)),
}

TABLE5_CI_95: dict[str, dict[str, tuple[float, float]]] = {
    # Table 5, 95 % CI of the mean difference (sim - exp) as printed; amplitude in mm.
    "P1": {"stride_m": (-7.15e-3, 5.15e-3), "cadence_hz": (-8.59e-3, 2.79e-3), "amplitude_mm": (8.43, 9.01)},
    "P2": {"stride_m": (-4.81e-3, 1.93e-3), "cadence_hz": (7.42e-4, 6.26e-3), "amplitude_mm": (18.2, 18.7)},
    "P3": {"stride_m": (-1.86e-3, 4.88e-3), "cadence_hz": (-4.25e-3, 2.25e-3), "amplitude_mm": (9.54, 9.86)},
    "P4": {"stride_m": (-8.05e-3, 1.03e-3), "cadence_hz": (2.58e-3, 9.22e-3), "amplitude_mm": (17.4, 18.0)},
}


PARTICIPANT_FILE_MAX_BYTES = 1024 * 1024
"""Largest participant TOML file read (1 MB; a runner's file is well under 1 kB)."""

BASE_CHAIN_MAX = 32
"""Most participant files one ``base`` chain may read (the file itself included)."""


def load_participant(path: str | Path, base: Participant | None = None, *,
                     _chain: tuple[Path, ...] = ()) -> Participant:
    """Read a participant TOML file.

    Keys are :class:`Participant` field names or :data:`ALIASES` (each field once: ``k`` and
    ``k_n_per_m`` together are an error); values are TOML numbers (a number written as a string,
    ``k = "28500"``, is an error), ``table4_weights`` an array of 3 numbers, ``name`` a
    non-empty name. ``base = "P1"`` (or another TOML file's path) starts from that participant and
    overrides what the file sets, inheriting what stays true (:data:`RESULT_FIELDS`). A relative
    ``base`` path is read from the directory of the file that names it (not the working
    directory), so a file means the same runner wherever the command runs. ``[experiment]`` and
    ``[paper_sim]`` are tables of all :class:`GaitStats` fields. A chain of ``base`` files that
    returns to a file already in it, or longer than :data:`BASE_CHAIN_MAX` files, is an error, and
    so is a file that is not a regular file (a directory, a device, a FIFO) or larger than
    :data:`PARTICIPANT_FILE_MAX_BYTES`. Errors are ``ValueError``.
    """
    from ..files import read_input_text

    path = Path(path)
    try:
        key = path.resolve()
    except (OSError, RuntimeError):
        raise ValueError(f"participant file {str(path)!r}: too many levels of symbolic links (a symlink loop)") from None
    if key in _chain:
        loop = " -> ".join(str(p) for p in (*_chain[_chain.index(key):], key))
        raise ValueError(f"participant file {str(path)!r}: its base chain is a cycle ({loop})")
    if len(_chain) >= BASE_CHAIN_MAX:
        raise ValueError(f"participant file {str(_chain[0])!r}: its base chain is longer than {BASE_CHAIN_MAX} files "
                         f"(the next would be {str(path)!r})")
    text = read_input_text(path, "participant file", PARTICIPANT_FILE_MAX_BYTES)
    if text.startswith("\ufeff"):  # (TOML's parser reports "Invalid statement" at line 1, column 1)
        raise ValueError(f"participant file {str(path)!r} starts with a UTF-8 byte-order mark, which TOML does not "
                         "allow: save it as UTF-8 without the mark")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"participant file {str(path)!r} is not valid TOML: {e}") from None
    except RecursionError:
        raise ValueError(f"participant file {str(path)!r} is nested too deeply") from None
    try:
        return participant_from_dict(data, base=base, origin=str(path), _chain=(*_chain, key),
                                     _dir=path.parent)
    except ValueError as e:  # a value of the file: name the file (a base file's error already names its own)
        msg = str(e)
        if msg.startswith("participant file "):
            raise
        msg = msg[len(f"{path}: "):] if msg.startswith(f"{path}: ") else msg
        raise ValueError(f"participant file {str(path)!r}: {msg}") from None


def participant_from_dict(data: Mapping[str, Any], base: Participant | None = None, origin: str = "dict", *,
                          _chain: tuple[Path, ...] = (), _dir: Path | None = None) -> Participant:
    """A participant from a mapping (a TOML file's content, :func:`load_participant`); ``_chain``:
    the files already being read through ``base`` (to refuse a cycle); ``_dir``: the directory a
    relative ``base`` path is read from (the naming file's)."""
    if not isinstance(data, Mapping):
        raise ValueError(f"{origin}: a participant is a table of parameters, got {shown(data)}")
    data = dict(data)
    base_name = data.pop("base", None)
    if base_name is not None:
        if not isinstance(base_name, str) or not base_name:
            raise ValueError(f"base must be a participant name (P1-P4) or a .toml path, got {shown(base_name)}")
        if is_participant_path(base_name):
            base_path = Path(base_name)
            if _dir is not None and not base_path.is_absolute():
                base_path = _dir / base_path
            base = load_participant(base_path, _chain=_chain)
        else:
            base = get_participant(base_name)
    has_name = "name" in data
    name = data.pop("name", None)
    if has_name:
        check_name("participant name", name)
    seen: dict[str, Any] = {}
    for key in data:
        fname = resolve_field(str(key))
        _check_once(seen, fname, key, data)
        seen[fname] = True
    if base is not None:
        p = base.replace(**data)
        return dataclasses.replace(p, name=name) if has_name else p
    if not has_name:
        raise ValueError(f"{origin}: a participant without 'base' needs a 'name'")
    kwargs: dict[str, Any] = {"name": name}
    for key, value in data.items():
        fname = resolve_field(key)
        kwargs[fname] = _coerce(fname, value)
    required = [f.name for f in dataclasses.fields(Participant)
                if f.default is dataclasses.MISSING and f.name not in kwargs]
    if required:
        raise ValueError(f"{origin}: missing participant parameters: {', '.join(required)}")
    return Participant(**kwargs)


def save_participant(p: Participant, path: str | Path, comment: str = "") -> None:
    import tomli_w

    text = tomli_w.dumps(p.to_toml_dict())
    header = "".join(f"# {line}\n" for line in comment.splitlines()) if comment else ""
    Path(path).write_text(header + text)


def is_participant_path(name: str) -> bool:
    """True if a participant name is a TOML path (ends with .toml or has a /), not a built-in name."""
    return name.endswith(".toml") or "/" in name


def is_paper_participant(p: Participant) -> bool:
    """Is ``p`` one of the paper's runners P1-P4 exactly as published (Tables 1-5), not a runner
    of a participant file or a copy with changed values?"""
    return PARTICIPANTS.get(p.name) == p


def get_participant(name: str | Participant, **overrides: Any) -> Participant:
    """A built-in participant by name (``"P1"``..``"P4"``, case-insensitive) or a TOML path,
    with optional overrides."""
    if isinstance(name, Participant):
        p = name
    elif isinstance(name, str) and is_participant_path(name):
        p = load_participant(name)
    else:
        key = str(name).upper()
        if key not in PARTICIPANTS:
            raise ValueError(f"unknown participant {shown(name)}; known: {', '.join(PARTICIPANTS)} or a path to a .toml file")
        p = PARTICIPANTS[key]
    return p.replace(**overrides) if overrides else p


def parse_set(items: list[str] | None) -> dict[str, float]:
    """Parse CLI ``--set name=value`` items into overrides (ValueError on malformed input)."""
    out: dict[str, float] = {}
    for item in items or []:
        if "=" not in item:
            raise ValueError(f"--set expects name=value, got {item!r}")
        key, _, raw = item.partition("=")
        key = key.strip()
        fname = resolve_field(key)
        try:
            value = float(raw)
        except ValueError:
            raise ValueError(f"--set {key}: value must be a number, got {raw!r}") from None
        lo, hi, li, hi_inc = RANGES.get(fname, (-math.inf, math.inf, True, True))
        check_range(key, value, lo, hi, li, hi_inc)
        out[key] = value
    return out
