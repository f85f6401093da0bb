"""Tune one runner with the generalist in a single run.

    python -m agents.tune --participant runner.toml [--policy auto|paper|adult|DIR] [--json FILE]

One run of SlipRun-v1 (60 s) with a generalist policy (:mod:`agents.generalist`) on the runner,
whose ``[experiment]`` table gives the targets. Prints the steady strategy (weights and E_ref, the means over the steady
window), stride, cadence and amplitude against the targets, the time to target (the apex time from
which every stride stays within 2 mm of the target; ``-`` if never) and the cost (strides
simulated). ``--json`` writes the same as a JSON object: ``status`` (``met``: no fall and the
steady window within the target, ``not_met``, or the fall's reason), ``participant``, ``weights``,
``e_ref_j``, ``stride_m``, ``cadence_hz``, ``amplitude_mm``, the targets and errors,
``time_to_target_s`` (null if never reached), ``strides_simulated`` (the run's strides plus the
look-ahead's), ``lookahead``, ``lookahead_strides``, ``lookahead_strides_simulated``,
``lookahead_replaced`` (steps that ran another action than the policy's), ``rollout_bases``,
``wall_s``, ``policy`` and ``out_of_distribution``.

``--lookahead rollout|safety`` and ``--lookahead-strides N`` (default 16; 0 = off, the policy's
actions as they are): before each step the run is simulated N strides ahead from a copy of its
state, with the policy in the loop (:mod:`agents.lookahead`).
- ``rollout`` (the default): the policy's action and 8 nudged ones are each looked ahead, and the
  step runs the one that stays nearest the target stride and cadence over the N strides (the
  policy's on a tie); where every one of them falls, as ``safety``.
- ``safety``: where the policy's look-ahead would fall, the step runs the first fallback action
  whose look-ahead does not; elsewhere the policy's action.
Off, the run and its output are those of the policy alone.

``--rollout-bases distilled|none``: where the policy's directory holds distilled rounds
(``distilled/round_<r>/``, :mod:`agents.distill`; the adult generalist has two), the rollout also
takes each round as a base: its own action and 8 nudges, looked ahead with that round in the loop
(27 candidates for two rounds), and the cheapest of all runs. ``none`` looks ahead with the policy
alone. The JSON's ``rollout_bases`` lists the rounds taken. The flag goes with the rollout
look-ahead: ``distilled`` given with ``--lookahead safety`` or ``--lookahead-strides 0`` is refused.

``--policy``: ``auto`` (the default) takes the shipped generalist (``paper``, trained on the
paper's population, ``agents/models/generalist/``) for a runner inside that population's ranges,
and the adult generalist (``adult``, ``agents/models/generalist_adult/``, trained on the adult
population over 2-5 m/s) for any other runner, and says which in one line; ``paper``, ``adult`` or
a directory with ``policy.npz`` and ``policy.json`` take that policy (a directory named like one of
these words is given as a path, ``./auto``).

A runner whose parameters lie outside the population the generalist was trained on
(:func:`slip_env.population.outside_support`: mass, leg length, stiffness, damping, base gains,
initial apex and speed, each against the range the population draws) is named before the run in one
line, ``out of distribution: v_ref_mps 3.5 (1.28 above the trained 2.22..2.22, 57.7%), ...``, and
again in the JSON as ``"out_of_distribution"``: a list of ``{"parameter", "value", "low", "high",
"beyond", "beyond_relative"}`` (``beyond`` in the parameter's unit, relative to the nearer end of the
range; empty inside the population). The run is made all the same: its status says whether it met
the target or fell.

Exit status 0 whatever the outcome; 2 with one line on stderr for bad input (checked first).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from typing import Any, Sequence

from slip_env.cli.args import add_flags, check_settings, flag_of, from_flags, participant_setting, setting
from slip_env.cli.common import Parser, check_output, resolve_participant, run
from slip_env.files import check_outputs
from slip_env.model.participants import get_participant, is_participant_path
from slip_env.population import outside_support, population_support

from .distill import ROLLOUT_BASES
from .lookahead import LOOKAHEAD_MODES, LOOKAHEAD_STRIDES, MAX_LOOKAHEAD_STRIDES

LABEL = "python -m agents.tune: "


@dataclass
class Args:
    """The command line (one flag per field, generated) and its defaults."""

    participant: str = participant_setting(extra=" (with [experiment] targets)")
    policy: str = setting("auto", "auto (the paper's generalist for a runner inside its population, else the adult "
                          "one), paper, adult, or a generalist directory (policy.npz, policy.json)", metavar="POLICY")
    json: str | None = setting(None, "write the result as JSON here", metavar="FILE")
    init_noise: float = setting(0.0, "initial-state perturbation", low=0.0, high=1.0)
    seed: int = setting(0, "seed of the initial-state perturbation", low=0, high=2**32 - 1)
    lookahead: str = setting("rollout", "rollout (the nudged action nearest the target over the look-ahead, "
                             "with the safety fallback) or safety (only the fallback where the policy would fall)",
                             choices=LOOKAHEAD_MODES)
    lookahead_strides: int = setting(LOOKAHEAD_STRIDES, "look-ahead in strides (0 = off)",
                                     low=0, high=MAX_LOOKAHEAD_STRIDES)
    rollout_bases: str = setting("distilled", "distilled (the rollout also looks ahead with the policy's distilled "
                                 "rounds, <policy>/distilled/round_<r>/, where it has them) or none (the policy alone)",
                                 choices=ROLLOUT_BASES)

    def __post_init__(self) -> None:
        check_settings(self, label=flag_of)


def parse_args(argv: Sequence[str] | None) -> Args:
    ap = Parser(prog="python -m agents.tune", description=__doc__.split("\n\n")[0] if __doc__ else None)
    add_flags(ap, Args)
    a = from_flags(Args, ap.parse_args(argv))
    words = list(sys.argv[1:] if argv is None else argv)
    given = any(w == "--rollout-bases" or w.startswith("--rollout-bases=") for w in words)  # (whole flag names only)
    if given and a.rollout_bases == "distilled" and (a.lookahead != "rollout" or not a.lookahead_strides):
        why = f"--lookahead {a.lookahead}" if a.lookahead != "rollout" else "--lookahead-strides 0"
        raise ValueError(f"--rollout-bases goes with --lookahead rollout and --lookahead-strides of 1 or more; "
                         f"with {why} it would have no effect")
    return a


def choose_policy(p: Any, policy: str = "auto") -> tuple[Any, str | None]:
    """The generalist for runner ``p`` (see the module docstring) and, for ``auto``, the line that
    says which it took and why (None otherwise)."""
    from .generalist import ADULT_DIR, GeneralistPolicy

    if policy == "paper":
        return GeneralistPolicy(), None
    if policy == "adult":
        return GeneralistPolicy(ADULT_DIR), None
    if policy != "auto":
        return GeneralistPolicy(policy), None
    outside = outside_support(p, population_support("paper"))
    if not outside:
        return GeneralistPolicy(), "policy: the paper's generalist (the runner lies inside the paper's population)"
    names = ", ".join(o.parameter for o in outside)
    return (GeneralistPolicy(ADULT_DIR),
            f"policy: the adult generalist (the runner lies outside the paper's population in {names})")


def tune(participant: Any, policy: Any = None, *, init_noise: float = 0.0, seed: int = 0,
         lookahead: str = "rollout", lookahead_strides: int = LOOKAHEAD_STRIDES,
         rollout_bases: str = "distilled") -> dict[str, Any]:
    """The generalist's run on ``participant`` as the JSON-ready result (see the module docstring),
    with the command's defaults: ``policy`` None is ``--policy auto``, and the run has the
    ``lookahead`` filter of ``lookahead_strides`` strides (0 = off; :mod:`agents.lookahead`), the
    rollout with the policy's distilled rounds as more bases unless ``rollout_bases`` is ``"none"``
    (:func:`agents.distill.rollout_bases`)."""
    from .distill import rollout_bases as distilled_rounds
    from .generalist import met_in_run, run_generalist
    from .lookahead import make_filter

    if rollout_bases not in ROLLOUT_BASES:
        raise ValueError(f"rollout bases must be one of {', '.join(ROLLOUT_BASES)}; got {rollout_bases!r}")
    p = get_participant(participant)
    pol = policy if policy is not None else choose_policy(p)[0]
    target = p.targets()
    outside = [o.as_dict() for o in outside_support(p, population_support(getattr(pol, "population", "paper")))]
    bases = distilled_rounds(pol) if lookahead == "rollout" and lookahead_strides and rollout_bases == "distilled" else []
    la = make_filter(pol, lookahead, lookahead_strides, tuple(bases))
    t0 = time.perf_counter()
    ev = run_generalist(pol, [p], seed=seed, init_noise=init_noise, lookahead=la)[0]
    wall = time.perf_counter() - t0
    la_steps = 0 if la is None or la.strides_simulated is None else int(la.strides_simulated[0])
    la_replaced = 0 if la is None or la.replaced is None else int(la.replaced[0])
    ep = ev.episodes[0]

    def num(x: float) -> float | None:
        return float(x) if math.isfinite(x) else None

    status = ev.status if ev.n_falls else ("met" if met_in_run(ev) else "not_met")
    return {
        "status": status, "participant": p.name, "weights": [num(w) for w in ev.weights], "e_ref_j": num(ev.e_ref_j),
        "stride_m": num(ev.stride_m), "cadence_hz": num(ev.cadence_hz), "amplitude_mm": num(ev.amplitude_mm),
        "target_stride_m": target.stride_m, "target_cadence_hz": target.cadence_hz,
        "target_amplitude_mm": target.amplitude_mm, "stride_error_m": num(ev.stride_error_m),
        "cadence_error_hz": num(ev.cadence_error_hz), "amplitude_error_mm": num(ev.amplitude_error_mm),
        "time_to_target_s": ep.time_to_target_s, "steps_to_target": ep.steps_to_target,
        "strides_simulated": int(ep.steps) + la_steps, "lookahead": lookahead if lookahead_strides else None,
        "lookahead_strides": lookahead_strides, "rollout_bases": [str(b.path) for b in bases],
        "lookahead_strides_simulated": la_steps, "lookahead_replaced": la_replaced,
        "wall_s": round(wall, 4), "init_noise": init_noise, "seed": seed,
        "policy": str(getattr(pol, "path", pol)), "out_of_distribution": outside,
    }


def out_of_distribution_line(p: Any, population: str = "paper") -> str | None:
    """The one line said before the run when runner ``p`` lies outside the trained population (None
    inside it): each parameter outside, its value, by how much and the trained range."""
    outside = outside_support(p, population_support(population))
    if not outside:
        return None
    return "out of distribution: " + "; ".join(o.describe() for o in outside)


def _count(n: int, noun: str) -> str:
    """``n`` and the noun, plural unless n is 1 (``1 stride``, ``16 strides``)."""
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def report(r: dict[str, Any]) -> str:
    def f(x: float | None, fmt: str) -> str:
        return "-" if x is None else format(x, fmt)

    w = r["weights"]
    err_s = None if r["stride_error_m"] is None else r["stride_error_m"] * 1e3
    tt = "-" if r["time_to_target_s"] is None else f"{r['time_to_target_s']:.1f} s (step {r['steps_to_target']})"
    return "\n".join([
        f"runner {r['participant']}: one run of SlipRun-v1 with {r['policy']}",
        f"steady strategy: w_k {f(w[0], '.3f')}, w_theta {f(w[1], '.3f')}, w_f {f(w[2], '.3f')}, "
        f"E_ref {f(r['e_ref_j'], '.1f')} J",
        f"{'':16}{'run':>9}{'target':>9}{'error':>10}",
        f"{'stride (m)':16}{f(r['stride_m'], '9.4f')}{r['target_stride_m']:9.4f}{f(err_s, '+8.2f'):>8} mm",
        f"{'cadence (1/s)':16}{f(r['cadence_hz'], '9.4f')}{r['target_cadence_hz']:9.4f}"
        f"{f(r['cadence_error_hz'], '+10.4f'):>10}",
        f"{'amplitude (mm)':16}{f(r['amplitude_mm'], '9.1f')}{r['target_amplitude_mm']:9.1f}"
        f"{f(r['amplitude_error_mm'], '+10.1f'):>10}",
        f"time to target: {tt}",
        f"cost: {_count(r['strides_simulated'], 'stride')} simulated, {r['wall_s']:.3f} s" + (
            "" if not r["lookahead_strides"] else
            f" (look-ahead, {r['lookahead']}"
            + (f" with {_count(len(r['rollout_bases']), 'distilled base')}" if r["rollout_bases"] else "")
            + f", {_count(r['lookahead_strides'], 'stride')}: {r['lookahead_strides_simulated']} "
            f"of them; {_count(r['lookahead_replaced'], 'step')} ran another action than the policy's)"),
        f"status: {r['status']}",
    ])


def main(argv: Sequence[str] | None = None) -> int:
    def command() -> int:
        a = parse_args(argv)
        check_output("--json", a.json)
        check_outputs([("--json", a.json)],
                      inputs=[("--participant", a.participant if is_participant_path(a.participant) else None)])
        p = resolve_participant(a.participant)
        p.targets()  # (the runner needs [experiment] targets)
        pol, why = choose_policy(p, a.policy)
        if why is not None:
            print(why, flush=True)
        line = out_of_distribution_line(p, pol.population)
        if line is not None:
            print(line, flush=True)
        r = tune(p, pol, init_noise=a.init_noise, seed=a.seed, lookahead=a.lookahead,
                 lookahead_strides=a.lookahead_strides, rollout_bases=a.rollout_bases)
        print(report(r))
        if a.json is not None:
            from slip_env.files import atomic_write_json

            atomic_write_json(a.json, r)
        return 0

    return run(LABEL, command)


if __name__ == "__main__":
    sys.exit(main())
