"""The generalist on held-out runners, against the simplest tuners that could do the job.

    python -m benchmarks.bench_generalist [--policy DIR] [--out DIR] [--n-test 200] [--n-cmaes 20]
        [--population paper|adult] [--real TOML ...] [--lookahead-strides N]

Runners (the same for every method, with the same initial states):
  * ``test``: test-population runners 0..n-1 (:func:`slip_env.population.test_runners`, never
    trained on) at ``init_noise=1``, runner i's initial state drawn with seed i;
  * ``paper``: P1-P4 and the identified P2 (a synthetic NOISY trial, identified), from
    their nominal initial apex (init_noise 0).

Methods, each one run of 60 s per runner unless said otherwise:
  * ``generalist``: the shipped generalist (or ``--policy``), SlipRun-v1;
  * ``lookahead``: the same with the look-ahead safety filter (``python -m agents.tune --lookahead
    safety``; :mod:`agents.lookahead`, ``--lookahead-strides``, default that of agents.tune; 0 leaves
    this row and the next out); its cost counts the look-ahead's strides;
  * ``rollout``: the same with the rollout look-ahead (``--lookahead rollout --rollout-bases none``),
    its cost counted in the same way;
  * ``distilled``: where the policy has distilled rounds (:mod:`agents.distill`), the rollout with
    them as more bases, agents.tune's default for such a policy; its cost counted in the same way;
  * ``integral``: the online integral tuner on E_ref (:class:`agents.baseline.IntegralTuner`,
    SlipRun-v0 step mode), its gain chosen on training-population runners (the best share met,
    then the shortest median time to target, over :data:`GAINS_J_PER_M`);
  * ``tactics``: the analytic tactics alone, weights 1 at the physical energy estimate E*
    (SlipRun-v1's neutral action), no tuning;
  * ``cmaes``: CMA-ES per runner over the constant strategy (1,200 runs of 60 s at most, stopped
    at the target), its result then run once from the runner's initial state; on the first
    ``--n-cmaes`` test runners; its cost is its runs' steps plus that run.

Per method: runners that met the target in their run (no fall, steady window within +-2 mm and
+-0.01 steps/s, and a time to target), falls, time to target (median, 90th percentile, max, over
those that met it), simulated steps and wall time per runner. Prints one table, writes
``generalist.json`` and ``generalist.png`` (the share of runners at target against time) in --out.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np


GAINS_J_PER_M = (5.0, 10.0, 15.0, 20.0)
"""The integral tuner's gains tried on the training population."""
GAIN_RUNNERS = (100_000, 100_050)
"""Training-population indices the gain is chosen on (not the generalist's validation set)."""


def one_thread() -> None:
    import torch

    torch.set_num_threads(1)


def row_of(name: str, evals: list[Any], wall_s: float, extra_steps: Any = 0) -> dict[str, Any]:
    """One table row; ``extra_steps``: the steps simulated beside the runs, in all or per runner."""
    from agents.generalist import summarize

    r = summarize(evals).as_dict()
    n = len(evals)
    extra = int(np.sum(extra_steps))
    return {"method": name, **r, "steps_per_runner": (r["steps"] + extra) / n, "wall_per_runner_s": wall_s / n}


def integral_evals(runners: list[Any], gain: float, seeds: list[int], init_noise: float) -> list[Any]:
    from agents.baseline import IntegralTuner
    from agents.evaluate import evaluate_policy

    return [evaluate_policy(IntegralTuner(p, gain_j_per_m=gain), p, seed=s, init_noise=init_noise,
                            env_id="SlipRun-v0", decision="step") for p, s in zip(runners, seeds)]


class Neutral:
    """SlipRun-v1's neutral action: weights 1 at E* (the analytic tactics, untuned)."""

    def predict(self, obs: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        obs = np.asarray(obs)
        return np.zeros((*obs.shape[:-1], 4), dtype=np.float32), None


def choose_gain(population: str = "paper") -> tuple[float, list[dict[str, Any]]]:
    from agents.generalist import summarize
    from slip_env.population import train_runners

    lo, hi = GAIN_RUNNERS
    runners = train_runners(hi - lo, start=lo, population=population)
    seeds = list(range(len(runners)))
    rows = []
    for g in GAINS_J_PER_M:
        r = summarize(integral_evals(runners, g, seeds, 1.0))
        rows.append({"gain_j_per_m": g, **r.as_dict()})
    best = max(rows, key=lambda r: (r["met"], -(r["time_median_s"] or 1e9)))
    return float(best["gain_j_per_m"]), rows


def started_as(p: Any, seed: int, init_noise: float) -> Any:
    """``p`` with the initial apex an env row seeded with ``seed`` gives it at ``init_noise``."""
    import math

    from slip_env.env.core import initial_apex

    theta0, vx0, y0 = initial_apex(p, init_noise, np.random.default_rng(seed))
    return p.replace(theta0_deg=math.degrees(theta0), vx0_mps=vx0, y0_m=y0)


def cmaes_evals(runners: list[Any], seeds: list[int], init_noise: float) -> tuple[list[Any], int]:
    """CMA-ES per runner, tuned from the initial apex the runner's episode starts from (a constant
    strategy's steady stride depends on it), then that strategy's run from there."""
    from agents.baseline import TacticsPolicy
    from agents.cmaes import CMAESConfig, run_cmaes
    from agents.evaluate import evaluate_policy

    evals, cost = [], 0
    for p, s in zip(runners, seeds):
        q = started_as(p, s, init_noise)
        res = run_cmaes(q, CMAESConfig(seed=0, stop_at_target=True, threads=1))
        cost += res.strides_simulated
        evals.append(evaluate_policy(TacticsPolicy(res.weights, res.e_ref_j, participant=q), q,
                                     env_id="SlipRun-v0", decision="step"))
    return evals, cost


class PerRow:
    """A fixed action per row (SB3-style predict)."""

    def __init__(self, actions: np.ndarray):
        self.actions = actions.astype(np.float32)

    def predict(self, obs: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        return self.actions.copy(), None


def survivable(runners: list[Any], noise: float) -> np.ndarray:
    """Per runner (row i seeded with i): whether any of 81 constant strategies (each weight in
    {0, 1, 2}, E_ref in {E* - 40, E*, E* + 40} J) runs its 60 s from that initial state without a
    fall (:func:`agents.generalist.runnable_starts`). A runner none survives falls before any
    tactic can act: a fall there is the model's."""
    from agents.generalist import runnable_starts

    return runnable_starts(runners, noise, seed=0)


def plot(path: Path, curves: dict[str, list[Any]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from agents.generalist import met_in_run

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    t = np.linspace(0, 60, 241)
    for name, evals in curves.items():
        times = np.array([e.episodes[0].time_to_target_s for e in evals if met_in_run(e)])
        ax.plot(t, [(times <= x).sum() / len(evals) for x in t], label=f"{name} (n={len(evals)})")
    ax.set_xlabel("time to target (s)")
    ax.set_ylabel("share of held-out runners at target")
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def table(rows: list[dict[str, Any]]) -> str:
    def f(x: Any, fmt: str) -> str:
        return "-" if x is None else format(x, fmt)

    lines = [f"{'runners':8} {'method':11} {'met':>9} {'falls':>6} {'median':>8} {'p90':>7} {'max':>7} "
             f"{'steps/runner':>13} {'wall/runner':>12}"]
    for r in rows:
        lines.append(f"{r['runners']:8} {r['method']:11} {r['met']:>4}/{r['n']:<4} {r['falls']:>6} "
                     f"{f(r['time_median_s'], '7.1f'):>7}s {f(r['time_p90_s'], '6.1f'):>6}s "
                     f"{f(r['time_max_s'], '6.1f'):>6}s {r['steps_per_runner']:13,.0f} {r['wall_per_runner_s'] * 1e3:10.1f}ms")
    return "\n".join(lines)


LOOKAHEAD_ROWS = ("lookahead", "rollout", "distilled")
"""The rows whose cost counts look-ahead strides per runner."""

SPEED_BINS = ((2.0, 3.0), (3.0, 4.0), (4.0, 5.0))
MASS_BINS = ((45.0, 60.0), (60.0, 70.0), (70.0, 90.0))


def lookahead_evals(gen: Any, runners: list[Any], seeds: list[int], noise: float, strides: int,
                    mode: str = "safety", bases: tuple[Any, ...] = ()) -> tuple[list[Any], np.ndarray]:
    """The generalist with the look-ahead filter ``mode`` (``safety`` or ``rollout``, with the more
    rollout ``bases``) on each runner: (evaluations, look-ahead strides per runner)."""
    from agents.generalist import run_generalist
    from agents.lookahead import make_filter

    if noise > 0:
        la = make_filter(gen, mode, strides, bases)
        return run_generalist(gen, runners, seed=0, init_noise=noise, lookahead=la), la.strides_simulated.copy()
    evals, cost = [], []
    for p, s in zip(runners, seeds):
        la = make_filter(gen, mode, strides, bases)
        evals.append(run_generalist(gen, [p], seed=s, init_noise=noise, lookahead=la)[0])
        cost.append(int(la.strides_simulated[0]))
    return evals, np.array(cost, dtype=np.int64)


def methods_on(runners: list[Any], seeds: list[int], noise: float, gen: Any, gain: float,
               k_cmaes: int, lookahead_strides: int = 0) -> dict[str, tuple[list[Any], float, int]]:
    """Every method on one set of runners: {method: (evaluations, wall s, extra steps: in all, or per
    runner for the look-ahead rows)}."""
    from agents.evaluate import evaluate_runners
    from agents.generalist import run_generalist

    methods: dict[str, Any] = {}
    t = time.perf_counter()
    methods["generalist"] = (run_generalist(gen, runners, seed=0, init_noise=noise) if noise > 0 else
                             [run_generalist(gen, [p], seed=s, init_noise=noise)[0] for p, s in zip(runners, seeds)],
                             time.perf_counter() - t, 0)
    from agents.distill import rollout_bases

    bases = tuple(rollout_bases(gen))
    for name, mode, more in (("lookahead", "safety", ()), ("rollout", "rollout", ()), ("distilled", "rollout", bases)):
        if lookahead_strides and (name != "distilled" or bases):
            t = time.perf_counter()
            ev, cost = lookahead_evals(gen, runners, seeds, noise, lookahead_strides, mode, more)
            methods[name] = (ev, time.perf_counter() - t, cost)
    t = time.perf_counter()
    methods["integral"] = (integral_evals(runners, gain, seeds, noise), time.perf_counter() - t, 0)
    t = time.perf_counter()
    methods["tactics"] = (evaluate_runners(Neutral(), runners, seed=0, init_noise=noise) if noise > 0 else
                          [evaluate_runners(Neutral(), [p], seed=s, init_noise=noise)[0] for p, s in zip(runners, seeds)],
                          time.perf_counter() - t, 0)
    if k_cmaes:
        t = time.perf_counter()
        ev, cost = cmaes_evals(runners[:k_cmaes], seeds[:k_cmaes], noise)
        methods["cmaes"] = (ev, time.perf_counter() - t, cost)
    return methods


def bin_rows(set_name: str, runners: list[Any], methods: dict[str, Any], ok_start: np.ndarray) -> list[dict[str, Any]]:
    """Per method and per speed and mass bin: met / n and falls, on every start and on the starts
    some constant strategy runs (``ok_start``)."""
    from agents.generalist import met_in_run

    rows = []
    for key, bins, unit in (("v_ref_mps", SPEED_BINS, "m/s"), ("mass_kg", MASS_BINS, "kg")):
        for lo, hi in bins:
            sel = [i for i, p in enumerate(runners) if lo <= getattr(p, key) < hi or (hi == bins[-1][1] and getattr(p, key) == hi)]
            for m, (ev, _, _) in methods.items():
                idx = [i for i in sel if i < len(ev)]
                okx = [i for i in idx if ok_start[i]]
                rows.append({"runners": set_name, "bin": f"{lo:g}-{hi:g} {unit}", "method": m, "n": len(idx),
                             "met": sum(1 for i in idx if met_in_run(ev[i])),
                             "falls": sum(1 for i in idx if ev[i].n_falls), "n_runnable": len(okx),
                             "met_runnable": sum(1 for i in okx if met_in_run(ev[i])),
                             "falls_runnable": sum(1 for i in okx if ev[i].n_falls)})
    return rows


def main_adult(a: argparse.Namespace) -> int:
    """``--population adult``: the adult population's held-out runners (binned by speed and mass),
    the real runners (``--real``), and the paper's population and P1-P4 as before."""
    from agents.generalist import GeneralistPolicy, met_in_run
    from slip_env.files import atomic_write_json
    from slip_env.model.participants import get_participant
    from slip_env.population import test_runners

    from benchmarks.bench_v1 import identified_p2

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    gen = GeneralistPolicy(a.policy)
    gains = {}
    for pop in ("adult", "paper"):
        t = time.perf_counter()
        gains[pop], _ = choose_gain(pop)
        print(f"integral tuner's gain chosen on {pop} training runners {GAIN_RUNNERS[0]}..{GAIN_RUNNERS[1] - 1}: "
              f"{gains[pop]:g} J/m ({time.perf_counter() - t:.0f} s)", flush=True)
    t = time.perf_counter()
    adult = test_runners(a.n_test, population="adult")
    print(f"{a.n_test} adult test runners drawn ({time.perf_counter() - t:.0f} s)", flush=True)
    sets: dict[str, tuple[list[Any], list[int], float, float, int]] = {
        "adult": (adult, list(range(a.n_test)), 1.0, gains["adult"], a.n_cmaes),
        "test": (test_runners(a.n_test), list(range(a.n_test)), 1.0, gains["paper"], 0),
        "paper": ([get_participant(x) for x in ("P1", "P2", "P3", "P4")] + [get_participant(identified_p2(out))],
                  [0] * 5, 0.0, gains["paper"], 0),
    }
    if a.real:
        real = [get_participant(f) for f in a.real]
        sets["real"] = (real, [0] * len(real), 0.0, gains["adult"], len(real))
    rows, bins, per_runner, runnable = [], [], {}, {}
    for set_name, (runners, seeds, noise, gain, k) in sets.items():
        methods = methods_on(runners, seeds, noise, gen, gain, k, a.lookahead_strides)
        t = time.perf_counter()
        ok = survivable(runners, noise)  # (at init_noise 0 every row starts from the runner's own apex)
        print(f"{set_name}: starts some constant strategy runs: {int(ok.sum())}/{len(ok)} "
              f"({time.perf_counter() - t:.0f} s)", flush=True)
        runnable[set_name] = ok.tolist()
        for m, (ev, wall, extra) in methods.items():
            rows.append({"runners": set_name, **row_of(m, ev, wall, extra)})
            okx = [i for i in range(len(ev)) if ok[i]]
            rows[-1].update({"n_runnable": len(okx), "met_runnable": sum(1 for i in okx if met_in_run(ev[i])),
                             "falls_runnable": sum(1 for i in okx if ev[i].n_falls)})
        if set_name == "adult":
            bins = bin_rows(set_name, runners, methods, ok)
        per_runner[set_name] = {m: [{"runner": e.participant, "status": e.status, "met": bool(met_in_run(e)),
                                     "stride_error_m": e.stride_error_m, "cadence_error_hz": e.cadence_error_hz,
                                     "time_to_target_s": e.episodes[0].time_to_target_s}
                                    for e in v[0]] for m, v in methods.items()}
        print(f"{set_name}: done", flush=True)
    text = table(rows) + "\n\non the starts some constant strategy runs (met / runnable, falls):\n" + "\n".join(
        f"  {r['runners']:8} {r['method']:11} {r['met_runnable']}/{r['n_runnable']}, falls {r['falls_runnable']}"
        for r in rows) + "\n\nadult runners by bin (met/n, falls; on runnable starts met/n, falls):\n" + "\n".join(
        f"  {r['bin']:10} {r['method']:11} {r['met']}/{r['n']}, {r['falls']}; {r['met_runnable']}/{r['n_runnable']}, "
        f"{r['falls_runnable']}" for r in bins)
    print(text)
    atomic_write_json(out / "generalist_adult.json", {"gains_j_per_m": gains, "rows": rows, "bins": bins,
                                                      "runners": per_runner, "runnable": runnable,
                                                      "policy": str(gen.path), "table": text})
    print(f"wrote {out / 'generalist_adult.json'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--policy", default=None, help="generalist directory (default: the shipped one)")
    ap.add_argument("--out", default="bench_generalist", help="output directory")
    ap.add_argument("--n-test", type=int, default=200, help="test-population runners (1..10000)")
    ap.add_argument("--n-cmaes", type=int, default=20, help="of them, tuned by CMA-ES too (0..n-test)")
    ap.add_argument("--population", default="paper", choices=("paper", "adult"),
                    help="paper: the benchmark as it was; adult: the adult population's held-out runners by speed "
                         "and mass bin, the real runners (--real), then the paper's population and P1-P4")
    ap.add_argument("--real", nargs="+", default=None, metavar="TOML",
                    help="with --population adult: identified runners (with their base gains) to run too")
    from agents.lookahead import LOOKAHEAD_STRIDES, MAX_LOOKAHEAD_STRIDES

    ap.add_argument("--lookahead-strides", type=int, default=LOOKAHEAD_STRIDES,
                    help=f"the look-ahead rows' look-ahead in strides (1..{MAX_LOOKAHEAD_STRIDES}; 0 = no look-ahead rows)")
    a = ap.parse_args(argv)
    if not 0 <= a.lookahead_strides <= MAX_LOOKAHEAD_STRIDES:
        ap.error(f"--lookahead-strides must be in [0, {MAX_LOOKAHEAD_STRIDES}]")
    if not 1 <= a.n_test <= 10_000 or not 0 <= a.n_cmaes <= a.n_test:
        ap.error("--n-test must be in [1, 10000] and --n-cmaes in [0, n-test]")
    if a.real and a.population != "adult":
        ap.error("--real is used only with --population adult")
    for f in a.real or ():
        if not Path(f).is_file():
            ap.error(f"--real: {f!r} does not exist")
    one_thread()
    if a.population == "adult":
        return main_adult(a)
    from agents.generalist import GeneralistPolicy
    from slip_env.files import atomic_write_json
    from slip_env.model.participants import get_participant
    from slip_env.population import test_runners

    from benchmarks.bench_v1 import identified_p2

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    gen = GeneralistPolicy(a.policy)
    t = time.perf_counter()
    gain, gain_rows = choose_gain()
    print(f"integral tuner's gain chosen on training runners {GAIN_RUNNERS[0]}..{GAIN_RUNNERS[1] - 1}: "
          f"{gain:g} J/m ({time.perf_counter() - t:.0f} s)", flush=True)
    for r in gain_rows:
        print(f"  g = {r['gain_j_per_m']:4.0f} J/m: {r['met']}/{r['n']} met, {r['falls']} falls, "
              f"median {r['time_median_s'] if r['time_median_s'] is None else round(r['time_median_s'], 1)} s")
    sets = {"test": (test_runners(a.n_test), list(range(a.n_test)), 1.0),
            "paper": ([get_participant(x) for x in ("P1", "P2", "P3", "P4")] + [get_participant(identified_p2(out))],
                      [0] * 5, 0.0)}
    rows, curves, per_runner, rows_extra = [], {}, {}, []
    for set_name, (runners, seeds, noise) in sets.items():
        k = a.n_cmaes if set_name == "test" else len(runners)
        methods = methods_on(runners, seeds, noise, gen, gain, k, a.lookahead_strides)
        if k:
            sub = {m: (v[0][:k], v[1] * k / len(runners), v[2][:k] if m in LOOKAHEAD_ROWS else 0)
                   for m, v in methods.items() if m != "cmaes"}
        for m, (ev, wall, extra) in methods.items():
            rows.append({"runners": set_name, **row_of(m, ev, wall, extra)})
        if set_name == "test" and k:
            for m, (ev, wall, extra) in sub.items():
                rows.append({"runners": f"test[:{k}]", **row_of(m, ev, wall, extra)})
        if set_name == "test":
            curves = {m: v[0] for m, v in methods.items() if m != "cmaes"}
        per_runner[set_name] = {m: [{"runner": e.participant, "status": e.status, "met": bool(e.meets_target),
                                     "stride_error_m": e.stride_error_m, "cadence_error_hz": e.cadence_error_hz,
                                     "time_to_target_s": e.episodes[0].time_to_target_s}
                                    for e in v[0]] for m, v in methods.items()}
        print(f"{set_name}: done", flush=True)
    t = time.perf_counter()
    surv = survivable(sets["test"][0], 1.0)
    print(f"test runners some constant strategy runs without a fall: {int(surv.sum())}/{len(surv)} "
          f"({time.perf_counter() - t:.0f} s)", flush=True)
    for m in [m for m in ("generalist", *LOOKAHEAD_ROWS, "integral", "tactics") if m in per_runner["test"]]:
        recs = per_runner["test"][m]
        fell_surv = sum(1 for r, sv in zip(recs, surv) if sv and r["status"] != "ok")
        met_surv = sum(1 for r, sv in zip(recs, surv) if sv and r["met"] and r["time_to_target_s"] is not None)
        rows_extra.append({"method": m, "survivable": int(surv.sum()), "met": met_surv, "falls": fell_surv})
    text = table(rows) + "\n\non the test runners that some constant strategy runs without a fall:\n" + "\n".join(
        f"  {r['method']:11} met {r['met']}/{r['survivable']}, falls {r['falls']}" for r in rows_extra)
    print(text)
    plot(out / "generalist.png", curves)
    atomic_write_json(out / "generalist.json", {"gain_j_per_m": gain, "gain_sweep": gain_rows, "rows": rows,
                                                "runners": per_runner, "policy": str(gen.path), "table": text,
                                                "survivable": surv.tolist(), "on_survivable": rows_extra})
    print(f"wrote {out / 'generalist.json'} and {out / 'generalist.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
