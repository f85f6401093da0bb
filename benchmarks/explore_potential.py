"""The fourth (potential-energy) tactic T_p: its actuator, its base gain and its stability region
(docs/MODEL.md, "The fourth tactic").

    python -m benchmarks.explore_potential [--participants P1,P2,P3,P4] [--json FILE]

For each candidate actuator of T_p (``ModelOptions.potential_tactic``: the landing angle, the leg's
rest length) and each runner, with the Table 4 weights and w_p = 1:

1. **K_p_base by the paper's criterion, the fastest settling.** K_p_base is scanned over a log
   grid at Table 4's E_ref; the settling time is the kernel's (speed within 1 % of v_ref, stride
   within 1 % of its mean and, with T_p on, amplitude within 1 % of A_ref, for every later step).
   A run that falls or does not settle counts as 60 s. The chosen K_p_base is the scanned value
   with the smallest median settling time over the runners; ties (no value settles them) go to
   the value that settled the most runners, then the one with the fewest falls, then the larger.
2. **Reach at the target stride.** With that K_p_base, E_ref is bisected onto the runner's
   experimental stride (Table 5) in 60 s runs and in 600 s runs, and the steady stride, cadence,
   speed and amplitude errors are printed, with T_p's control at the end (landing angle or push
   angle offset, deg, or rest length offset, mm).
   This is done for every scanned K_p_base, not only the chosen one.
3. **Stability region.** Over w_p in {0.25, 0.5, 1, 1.5, 2} x E_ref in Table 4's E_ref +- 20 J
   (9 values), the share of 60 s runs that do not fall, at the chosen K_p_base.
4. **Static evidence.** The three tactics with the initial landing angle theta0 shifted by 1-6 deg
   (the steady angle shifts with it), E_ref bisected onto the stride: the amplitude a landing
   angle offset would give if a tactic could hold it.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
from typing import Any

from slip_env.files import atomic_write


ACTUATORS = ("landing_angle", "rest_length", "push_angle")
K_P_SCAN = (1e-6, 3e-6, 1e-5, 3e-5, 1e-4, 3e-4, 1e-3, 3e-3)
"""K_p_base values scanned (rad/J or m/J)."""
W_P_SCAN = (0.25, 0.5, 1.0, 1.5, 2.0)
E_OFFSETS_J = tuple(range(-20, 21, 5))
UNSETTLED_S = 60.0
DURATIONS_S = (60.0, 600.0)
"""The paper's 60 s runs, and 600 s runs to see where T_p's slow loop ends up."""
STATIC_DTHETA_DEG = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)


def settling_s(summary: Any) -> float:
    return summary.settling_time_s if summary.status == "ok" and summary.settled else UNSETTLED_S


def bracket_and_bisect(p: Any, weights: tuple, options: Any, stride_m: float, centre_j: float,
                       duration_s: float = 60.0) -> tuple[float, Any] | None:
    """E_ref whose steady stride is ``stride_m`` and the run's summary
    (:func:`slip_env.analysis.reproduce.e_ref_for_stride`: 2 J steps out from ``centre_j`` up to
    +-60 J, then bisection to 1e-4 J); None if no bracket of runs that last ``duration_s``."""
    from slip_env.analysis.reproduce import e_ref_for_stride

    found = e_ref_for_stride(p, weights, options, stride_m, centre_j, duration_s)
    return None if found is None else (found[0], found[1].summary)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--participants", default="P1,P2,P3,P4")
    ap.add_argument("--json", help="write every measurement as JSON")
    a = ap.parse_args(argv)
    from slip_env import simulate
    from slip_env.model.options import K_P_BASE, ModelOptions
    from slip_env.model.participants import get_participant

    names = a.participants.split(",")
    out: dict[str, Any] = {}
    for act in ACTUATORS:
        out[act] = res = {"settling_s": {}, "reach": {}}
        print(f"== T_p on the {act.replace('_', ' ')}")
        print(f"{'K_p_base':>9} " + " ".join(f"{n:>7}" for n in names) + "   median settling s (60 = fell or unsettled)")
        rank = {}
        for kp in K_P_SCAN:
            o = ModelOptions(potential_tactic=act, k_p_base=kp)
            sums = [simulate(n, None, None, options=o).summary for n in names]
            ts = [settling_s(x) for x in sums]
            res["settling_s"][f"{kp:g}"] = dict(zip(names, ts))
            n_settled = sum(t < UNSETTLED_S for t in ts)
            n_ok = sum(x.status == "ok" for x in sums)
            rank[kp] = (statistics.median(ts), -n_settled, -n_ok, -kp)
            print(f"{kp:9.0e} " + " ".join(f"{t:7.1f}" for t in ts) + f"   {rank[kp][0]:.1f}   settled {n_settled}, "
                  f"no fall {n_ok}", flush=True)
        kp = min(K_P_SCAN, key=lambda k: rank[k])
        res["k_p_base"] = kp
        print(f"fastest median settling: K_p_base = {kp:g}" + ("  (a tie at 60 s: broken by the most runners settled, "
                                                             "then the most without a fall, then the larger gain)"
                                                             if rank[kp][0] == UNSETTLED_S else ""))
        if kp != K_P_BASE[act]:
            print(f"NOTE: options.K_P_BASE[{act!r}] is {K_P_BASE[act]:g}, not this scan's choice")
        for duration in DURATIONS_S:
            print(f"-- E_ref bisected onto the experimental stride, {duration:g} s runs, Table 4 weights, w_p = 1: "
                  "amplitude error mm / speed error m/s / settled (s) / T_p's control at the end")
            print(f"{'K_p_base':>9} " + " ".join(f"{n:>36}" for n in names))
            for k in K_P_SCAN:
                o = ModelOptions(potential_tactic=act, k_p_base=k)
                cells = []
                for n in names:
                    p = get_participant(n)
                    t = p.targets()
                    w = p.table4_weights + (1.0,)
                    found = bracket_and_bisect(p, w, o, t.stride_m, p.table4_e_ref_j, duration_s=duration)
                    key = f"{n}@{duration:g}s@{k:g}"
                    if found is None:
                        res["reach"][key] = None
                        cells.append("(no run at the stride)")
                        continue
                    e, s = found
                    run = simulate(p, w, e, options=o, duration_s=duration)
                    p_end = _p_end(run)
                    offset = f"{math.degrees(p_end):+.2f}deg" if act != "rest_length" else f"{p_end * 1e3:+.0f}mm"
                    res["reach"][key] = dict(e_ref_j=e, stride_error_mm=(s.stride_m - t.stride_m) * 1e3,
                                             cadence_error_hz=s.cadence_hz - t.cadence_hz,
                                             speed_error_mps=s.speed_mps - p.v_ref_mps, amplitude_mm=s.amplitude_mm,
                                             amplitude_error_mm=s.amplitude_mm - t.amplitude_mm,
                                             settled=s.settled, p_end=p_end)
                    cells.append(f"{s.amplitude_mm - t.amplitude_mm:+6.1f}/{s.speed_mps - p.v_ref_mps:+.3f}/"
                                 f"{'y' if s.settled else 'n'}/{offset}")
                print(f"{k:9.0e} " + " ".join(f"{c:>36}" for c in cells), flush=True)
        o = ModelOptions(potential_tactic=act, k_p_base=kp)
        shares = []
        for n in names:
            p = get_participant(n)
            ok = total = 0
            for wp in W_P_SCAN:
                for de in E_OFFSETS_J:
                    ss = simulate(p, p.table4_weights + (wp,), p.table4_e_ref_j + de, options=o).summary
                    ok += ss.status == "ok"
                    total += 1
            shares.append(ok / total)
        res["stable_share"] = dict(zip(names, shares))
        print(f"stability at K_p_base = {kp:g}: share of 60 s runs without a fall over w_p in {W_P_SCAN} x "
              f"Table 4's E_ref {E_OFFSETS_J[0]:+d}..{E_OFFSETS_J[-1]:+d} J: "
              + ", ".join(f"{n} {x:.2f}" for n, x in zip(names, shares)))
    # the static evidence: the three tactics with the landing angle shifted from the start
    print("== three tactics, the initial (and so the steady) landing angle shifted by d theta, E_ref bisected onto the stride")
    print(f"{'runner':6} {'d theta':>7} {'E_ref J':>8} {'speed err':>9} {'amp mm':>7} {'exp mm':>7} {'amp err mm':>10}")
    out["static_theta"] = {}
    for n in names:
        base = get_participant(n)
        t = base.targets()
        for d in STATIC_DTHETA_DEG:
            p = base.replace(theta0_deg=base.theta0_deg + d)
            found = bracket_and_bisect(p, p.table4_weights, ModelOptions(), t.stride_m, p.table4_e_ref_j)
            if found is None:
                print(f"{n:6} {d:+7.1f} (no run that lasts 60 s reaches the target stride)")
                out["static_theta"][f"{n}{d:+g}"] = None
                continue
            e, s = found
            out["static_theta"][f"{n}{d:+g}"] = dict(e_ref_j=e, amplitude_error_mm=s.amplitude_mm - t.amplitude_mm,
                                                    speed_error_mps=s.speed_mps - p.v_ref_mps)
            print(f"{n:6} {d:+7.1f} {e:8.2f} {s.speed_mps - p.v_ref_mps:+9.4f} {s.amplitude_mm:7.2f} "
                  f"{t.amplitude_mm:7.1f} {s.amplitude_mm - t.amplitude_mm:+10.3f}", flush=True)
    if a.json:
        atomic_write(a.json, json.dumps(out, indent=1))
    return 0


def _p_end(run: Any) -> float:
    """T_p's control at the end of a run (rad or m), re-derived from its records: p sums
    K_p e_P over the steps (the kernel's update_controls; K_p signed, + for the landing angle)."""
    import slip_env.model.kernel as K

    par = run.params
    amps = run.column("amplitude_m")
    e_p = par[K.P_M] * par[K.P_G] * (par[K.P_AREF] - amps[1:-1])  # from the second step (the kernel)
    k_p = par[K.P_TACTICS + 3 * K.NTC + K.TC_GAIN]  # T_p's row of the tactic table, signed
    return float((k_p * e_p).sum())


if __name__ == "__main__":
    sys.exit(main())
