"""How many human-like targets can the SLIP model reach? The adult population's draws, by speed.

    python -m benchmarks.bench_adult_population [--n 300] [--compare-gains 8] [--json FILE]

The adult population (:mod:`slip_env.population`, ``population="adult"``; docs/MODEL.md, "The
adult population") draws a runner (body, leg, speed 2-5 m/s) and a human-like target stride and
cadence at its speed, and accepts the draw only if a run of the model reaches that target. This
script takes the first candidate of each of test indices 0..n-1 (an unbiased sample of the human-
like draws, before any rejection) and prints, per speed bin (2-3, 3-4, 4-5 m/s) and per mass bin,
the share the model reaches and why the others are not: ``no_flight`` (the target cadence leaves no
flight time with that leg), ``no_gains`` (no base gains of the coarse rule hold v_ref),
``not_reached`` (gains hold it, but no E_ref of the search gives the target within 2 mm and 0.01
steps/s). That share is a finding about the model (weights 1, the base gains of the rule), not
only about the population.

``--compare-gains N``: the base-gain rule (the coarse grid :data:`slip_env.population.ADULT_GAIN_GRID`)
against the fine search of docs/MODEL.md "Real runners" (``agents.base_gains`` on K_k -8000..0 step
250, K_theta 0..0.6 step 0.02, K_f 0..80 step 2: 41,943 runs) on the first N candidates for which the
rule finds gains and the first N for which it finds none: whether each finds gains, their settling
times, and the wall time of each.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter
from typing import Any

import numpy as np

SPEED_BINS = ((2.0, 3.0), (3.0, 4.0), (4.0, 5.0))
MASS_BINS = ((45.0, 60.0), (60.0, 70.0), (70.0, 90.0))
REASONS = ("reached", "no_flight", "no_gains", "not_reached")
FINE = ((-8000.0, 0.0, 250.0), (0.0, 0.6, 0.02), (0.0, 80.0, 2.0))


def first_candidates(n: int) -> list[Any]:
    from slip_env.population import adult_stream, adult_candidate

    return [adult_candidate(adult_stream("test", i), name=f"adult-test-{i}") for i in range(n)]


def bin_table(cands: list[Any], key: str, bins: tuple[tuple[float, float], ...], unit: str) -> list[dict[str, Any]]:
    rows = []
    for lo, hi in bins:
        sel = [c for c in cands if lo <= getattr(c.participant, key) < hi or (hi == bins[-1][1] and getattr(c.participant, key) == hi)]
        cnt = Counter(c.reason for c in sel)
        rows.append({"bin": f"{lo:g}-{hi:g} {unit}", "n": len(sel), **{r: cnt.get(r, 0) for r in REASONS},
                     "share_reached": cnt.get("reached", 0) / len(sel) if sel else None})
    cnt = Counter(c.reason for c in cands)
    rows.append({"bin": "all", "n": len(cands), **{r: cnt.get(r, 0) for r in REASONS},
                 "share_reached": cnt.get("reached", 0) / len(cands)})
    return rows


def show(rows: list[dict[str, Any]], title: str) -> str:
    lines = [f"{title:12} {'n':>4} {'reached':>8} {'no_flight':>9} {'no_gains':>8} {'not_reached':>11} {'share':>7}"]
    for r in rows:
        share = "-" if r["share_reached"] is None else f"{r['share_reached']:.1%}"
        lines.append(f"{r['bin']:12} {r['n']:4d} {r['reached']:8d} {r['no_flight']:9d} {r['no_gains']:8d} "
                     f"{r['not_reached']:11d} {share:>7}")
    return "\n".join(lines)


def compare_gains(cands: list[Any], n: int) -> list[dict[str, Any]]:
    import dataclasses

    from agents.base_gains import fastest, search_table
    from slip_env.population import adult_base_gains
    from slip_env.strategy import feasible_energy_j

    rows = []
    pick = ([c for c in cands if c.reason in ("reached", "not_reached")][:n]
            + [c for c in cands if c.reason == "no_gains"][:n])
    for c in pick:
        q = c.participant
        e = feasible_energy_j(q, c.target_stride_m)
        t = time.perf_counter()
        g = adult_base_gains(q, e)
        t_coarse = time.perf_counter() - t
        settle_coarse = None
        if g is not None:
            from slip_env.simulate import simulate

            s = simulate(dataclasses.replace(q, k_k_base=g[0], k_theta_base=g[1], k_f_base=g[2]), weights=(1, 1, 1),
                         e_ref_j=e).summary
            settle_coarse = float(s.settling_time_s)
        t = time.perf_counter()
        df = search_table(q, kk=FINE[0], kth=FINE[1], kf=FINE[2], e_ref_j=e, progress=False, workers=1)
        t_fine = time.perf_counter() - t
        try:
            f = fastest(df, q.v_ref_mps)
            fine = (f.k_k_base, f.k_theta_base, f.k_f_base)
            settle_fine: float | None = f.settling_time_s
        except ValueError:
            fine, settle_fine = None, None
        rows.append({"runner": q.name, "v_ref_mps": q.v_ref_mps, "coarse": g, "coarse_settle_s": settle_coarse,
                     "coarse_wall_s": t_coarse, "fine": fine, "fine_settle_s": settle_fine, "fine_wall_s": t_fine})
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=300, help="candidates (test indices 0..n-1; 1..10000)")
    ap.add_argument("--compare-gains", type=int, default=0, help="compare the gain rule with the fine search on N (0..n)")
    ap.add_argument("--json", default=None, help="write the tables as JSON here")
    a = ap.parse_args(argv)
    if not 1 <= a.n <= 10_000:
        ap.error(f"--n must be in [1, 10000], got {a.n}")
    if not 0 <= a.compare_gains <= a.n:
        ap.error(f"--compare-gains must be in [0, {a.n}] (--n), got {a.compare_gains}")
    if a.json is not None:
        from slip_env.cli.common import check_output

        check_output("--json", a.json)
    t = time.perf_counter()
    cands = first_candidates(a.n)
    wall = time.perf_counter() - t
    speed = bin_table(cands, "v_ref_mps", SPEED_BINS, "m/s")
    mass = bin_table(cands, "mass_kg", MASS_BINS, "kg")
    print(f"{a.n} human-like candidates of the adult population (first draw of test indices 0..{a.n - 1}), "
          f"{wall / a.n * 1e3:.0f} ms per candidate")
    print(show(speed, "speed"))
    print(show(mass, "mass"))
    out: dict[str, Any] = {"n": a.n, "by_speed": speed, "by_mass": mass, "ms_per_candidate": wall / a.n * 1e3}
    if a.compare_gains:
        rows = compare_gains(cands, a.compare_gains)

        def f(x: Any) -> str:
            return "-" if x is None else f"{x:.1f}"

        print("base gains: the coarse rule (315 runs) against the fine search (41,943 runs), at E*")
        for r in rows:
            g = "none" if r["coarse"] is None else "{:.0f}/{:.2f}/{:.0f}".format(*r["coarse"])
            h = "none" if r["fine"] is None else "{:.0f}/{:.2f}/{:.0f}".format(*r["fine"])
            print(f"  {r['runner']:14} v {r['v_ref_mps']:.2f}: coarse {g:16} settles {f(r['coarse_settle_s']):>5} s "
                  f"({r['coarse_wall_s']:.2f} s); fine {h:16} settles {f(r['fine_settle_s']):>5} s ({r['fine_wall_s']:.1f} s)")
        both = [r for r in rows if r["fine"] is not None]
        found = sum(1 for r in both if r["coarse"] is not None)
        print(f"  the fine search finds gains for {len(both)}/{len(rows)}, the rule for {found} of those "
              f"(and for {sum(1 for r in rows if r['fine'] is None and r['coarse'] is not None)} others); "
              f"wall {np.mean([r['coarse_wall_s'] for r in rows]):.2f} s against {np.mean([r['fine_wall_s'] for r in rows]):.1f} s per runner")
        out["gains"] = rows
    if a.json is not None:
        from slip_env.files import atomic_write_json

        atomic_write_json(a.json, out)
        print(f"wrote {a.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
