"""Kernel speed, old vs new vs a naive RK4, interleaved in one process on one numba thread (issue 13).

Run ``python benchmarks/scale_kernels.py [--runs N] [--repeats R] [--seed S] [--json FILE]``, or call
:func:`kernel_speed` (benchmarks/bench_scale.py does). Measured, each repetition in turn so that
background load hits all alike, and reported as medians:

* ``v0``: the kernel as it was before issue 13 (:mod:`kernel_v0`, a frozen copy);
* ``exact``: today's kernel, default options (``stance_scheme="exact"``: bit for bit v0's results);
* ``dense``: today's kernel with ``ModelOptions(stance_scheme="dense")``;
* ``rk4``: :func:`rk4_run_batch` below, a naive numba RK4 at a fixed 2 ms step (events at the cubic
  Hermite root of the last step, reached by one more RK4 step: no iteration), with the kernel's flight,
  tactics and measurements.

The ratios (v0/this, rk4/this) are medians over the repetitions of each repetition's ratio (its kernels
ran back to back, under the same background load).

Cost = wall time of one compiled ``run_batch`` call over a random batch of (participant, weights,
E_ref) combinations, drawn as benchmarks/bench_sim.py draws its batch (participants P1-P4, weights
uniform in [0, 2]^3, E_ref uniform in [E_min, E_min + 300 J], 60 s), / running steps simulated. The
same arrays as ``simulate_batch`` builds; ``numba.set_num_threads(1)``.

Accuracy = the largest |difference| of touchdown x and apex height (m) from the reference integrator
(scipy solve_ivp, DOP853, rtol 1e-11: ``simulate(..., integrator="reference")``) over every complete
step of the first ``n_ref`` runs of the batch (a run whose status or step count differs is counted in
``status_mismatches`` and compared on the steps both have).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from pathlib import Path

_HERE = Path(__file__).resolve().parent
for _p in (str(_HERE.parent), str(_HERE)):  # this checkout's slip_env, and kernel_v0 beside this file
    if _p not in sys.path:
        sys.path.insert(0, _p)

import numba  # noqa: E402
import numpy as np  # noqa: E402
from numba import njit  # noqa: E402

import kernel_v0  # noqa: E402
from slip_env import PARTICIPANTS, simulate  # noqa: E402
from slip_env.model import kernel as K  # noqa: E402
from slip_env.model.options import DEFAULT_OPTIONS, ModelOptions  # noqa: E402
from slip_env.model.participants import get_participant  # noqa: E402
from slip_env.simulate import make_params, make_state, set_gains  # noqa: E402

RK4_DT_S = 0.002
"""Step of the naive RK4 (s)."""

DURATION_S = 60.0
TARGET_US = 1.8
"""Issue 13: <= 1.8 us per running step on one core ..."""
TARGET_VS_RK4 = 4.0
"""... and >= 4 x faster than the naive RK4; agreement with the reference within 1e-6 m."""
TARGET_M = 1e-6


# --------------------------------------------------------------------------- the naive RK4
@njit(cache=True, error_model="numpy")
def _rk4(x, y, vx, vy, h, k, c, l0, m, g, push):
    a1x, a1y, _, _, _ = K.stance_accel(x, y, vx, vy, k, c, l0, m, g, push, 0.0)
    h2 = 0.5 * h
    v2x = vx + h2 * a1x
    v2y = vy + h2 * a1y
    a2x, a2y, _, _, _ = K.stance_accel(x + h2 * vx, y + h2 * vy, v2x, v2y, k, c, l0, m, g, push, 0.0)
    v3x = vx + h2 * a2x
    v3y = vy + h2 * a2y
    a3x, a3y, _, _, _ = K.stance_accel(x + h2 * v2x, y + h2 * v2y, v3x, v3y, k, c, l0, m, g, push, 0.0)
    v4x = vx + h * a3x
    v4y = vy + h * a3y
    a4x, a4y, _, _, _ = K.stance_accel(x + h * v3x, y + h * v3y, v4x, v4y, k, c, l0, m, g, push, 0.0)
    return (x + h / 6.0 * (vx + 2.0 * v2x + 2.0 * v3x + v4x), y + h / 6.0 * (vy + 2.0 * v2y + 2.0 * v3y + v4y),
            vx + h / 6.0 * (a1x + 2.0 * a2x + 2.0 * a3x + a4x), vy + h / 6.0 * (a1y + 2.0 * a2y + 2.0 * a3y + a4y))


@njit(cache=True, error_model="numpy")
def rk4_stance(x0, y0, vx0, vy0, k, c, l0, m, g, f_in, dt, takeoff_rule, floor_y, max_st, res):
    """The stance by classical RK4 at the fixed step ``dt``; an event (maximum compression, take-off,
    lowest point) is placed at the cubic Hermite root of its function over the step in which it fires,
    and the state there is one RK4 step from the step's start. Same ``res`` and statuses as
    ``kernel.stance``."""
    x, y, vx, vy = x0, y0, vx0, vy0
    t = 0.0
    phase = 0
    push = 0.0
    ymin = y0
    t_mc = 0.0
    to_kind = K.EV_TAKEOFF_LEN if takeoff_rule == 0 else K.EV_TAKEOFF_FORCE
    g0, d0, _, ay = K._event(K.EV_MAXCOMP, x, y, vx, vy, k, c, l0, m, g, push, 0.0)
    if g0 >= 0.0:
        phase = 1
        push = f_in
        g0, d0, _, ay = K._event(to_kind, x, y, vx, vy, k, c, l0, m, g, push, 0.0)
    while True:
        kind = K.EV_MAXCOMP if phase == 0 else to_kind
        h = dt
        xn, yn, vxn, vyn = _rk4(x, y, vx, vy, h, k, c, l0, m, g, push)
        g1, d1, _, ayn = K._event(kind, xn, yn, vxn, vyn, k, c, l0, m, g, push, 0.0)
        fired = g1 >= 0.0
        if fired:
            h = K._hermite_root(h, g0, d0, g1, d1)
            xn, yn, vxn, vyn = _rk4(x, y, vx, vy, h, k, c, l0, m, g, push)
            _, _, _, ayn = K._event(kind, xn, yn, vxn, vyn, k, c, l0, m, g, push, 0.0)
        if vy < 0.0 and vyn >= 0.0 and h > 0.0:
            tv = K._hermite_root(h, vy, ay, vyn, ayn)
            ty = _rk4(x, y, vx, vy, tv, k, c, l0, m, g, push)[1]
            ymin = min(ymin, ty)
        ymin = min(ymin, yn)
        x, y, vx, vy, ay = xn, yn, vxn, vyn, ayn
        t += h
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(vx) and math.isfinite(vy)):
            return K.ST_NONFINITE
        if ymin < floor_y:
            return K.ST_FLOOR
        if fired:
            if phase == 0:
                phase = 1
                push = f_in
                t_mc = t
                g0, d0, _, ay = K._event(to_kind, x, y, vx, vy, k, c, l0, m, g, push, 0.0)
            else:
                break
        else:
            g0 = g1
            d0 = d1
        if t > max_st:
            return K.ST_NOLIFT
    res[K.TO_DUR] = t
    res[K.TO_X] = x
    res[K.TO_Y] = y
    res[K.TO_VX] = vx
    res[K.TO_VY] = vy
    res[K.TO_T_MC] = t_mc
    res[K.TO_Y_MIN] = ymin
    return K.ST_OK


@njit(cache=True)
def rk4_run_batch(params, states, max_steps, summaries, records, store):
    """``kernel.run_batch`` (serially) with :func:`rk4_stance` at RK4_DT_S for every stance."""
    n_runs = params.shape[0]
    nsteps = np.zeros(n_runs, dtype=np.int64)
    buf = np.empty(K.NTD + K.NTO)
    td = buf[:K.NTD]
    res = buf[K.NTD:]
    for i in range(n_runs):
        par = params[i]
        state = states[i]
        recs = records[i] if store else np.empty((max_steps, K.NR))
        n = 0
        status = K.ST_OK
        while n < max_steps and state[K.S_T] < par[K.P_DUR]:
            K.update_controls(state, par)
            rec = recs[n]
            n += 1
            status = K.pre_stance(state, par, rec, td)
            if status != K.ST_OK:
                break
            status = rk4_stance(td[K.TD_XREL], td[K.TD_Y], td[K.TD_VX], td[K.TD_VY], state[K.S_K], par[K.P_C],
                                par[K.P_L0], par[K.P_M], par[K.P_G], state[K.S_F], RK4_DT_S, int(par[K.P_TAKEOFF]),
                                par[K.P_FLOOR], par[K.P_MAXST], res)
            if status != K.ST_OK:
                state[K.S_STATUS] = status
                break
            status = K.post_stance(state, par, rec, td, res)
            if status != K.ST_OK:
                break
        nsteps[i] = n
        K.summarize(recs, n, status, par, state, summaries[i])
    return nsteps


# --------------------------------------------------------------------------- the batch
def random_batch(n_runs: int, seed: int) -> tuple[list[str], np.ndarray, np.ndarray]:
    """(participants, weights, E_ref) drawn as benchmarks/bench_sim.py's ``random_batch``."""
    rng = np.random.default_rng(seed)
    names = list(PARTICIPANTS)
    who = [names[i] for i in rng.integers(0, len(names), n_runs)]
    weights = rng.uniform(0.0, 2.0, size=(n_runs, 3))
    e_ref = np.array([PARTICIPANTS[n].e_min_j for n in who]) + rng.uniform(0.0, 300.0, n_runs)
    return who, weights, e_ref


def batch_arrays(who, weights, e_ref, options: ModelOptions = DEFAULT_OPTIONS,
                 duration_s: float = DURATION_S) -> tuple[np.ndarray, np.ndarray]:
    """The (params, states) arrays ``simulate_batch`` builds for these rows."""
    n = len(who)
    params = np.empty((n, K.NP))
    states = np.empty((n, K.NS))
    for i, name in enumerate(who):
        p = get_participant(name)
        params[i] = make_params(p, (1.0, 1.0, 1.0), p.table4_e_ref_j, options, duration_s)
        states[i] = make_state(p, params[i])
        set_gains(params[i], p, weights[i])
    params[:, K.P_EREF] = e_ref
    return params, states


def _run(kind: str, params: np.ndarray, states: np.ndarray, store: bool = False):
    """(wall s, steps, summaries, records) of one batch with kernel ``kind``."""
    st = states.copy()
    max_steps = K.max_steps_for(float(params[0, K.P_DUR]))
    summaries = np.zeros((len(params), K.NU))
    recs = np.zeros((len(params), max_steps, K.NR)) if store else np.zeros((1, 1, K.NR))
    stop = np.zeros(1, dtype=np.uint8)
    t0 = time.perf_counter()
    if kind == "rk4":
        nsteps = rk4_run_batch(params, st, max_steps, summaries, recs, store)
    else:
        mod = kernel_v0 if kind == "v0" else K
        nsteps = mod.run_batch(params, st, max_steps, summaries, recs, store, stop)
    wall = time.perf_counter() - t0
    return wall, int(nsteps.sum()), summaries, recs


KINDS = ("v0", "exact", "dense", "rk4")
"""The kernels measured (see the module docstring)."""


def _max_diff_vs_reference(kind: str, params, states, refs):
    _, _, summ, recs = _run(kind, params, states, store=True)
    worst = 0.0
    mismatches = 0
    compared = 0
    for i, ref in enumerate(refs):
        status = int(summ[i, K.U_STATUS])
        n_fast = int(summ[i, K.U_NSTEPS]) - (0 if status == K.ST_OK else 1)
        if ref.status != K.STATUS_NAMES[status] or ref.n_complete != n_fast:
            mismatches += 1
        n = min(ref.n_complete, n_fast)
        compared += n
        for col in (K.R_TD_X, K.R_APEX_Y):
            d = np.abs(recs[i, :n, col] - ref.records[:n, col])
            worst = max(worst, float(d.max(initial=0.0)))
    return worst, mismatches, compared


def kernel_speed(n_runs: int = 2000, repeats: int = 5, seed: int = 0, n_ref: int = 24,
                 duration_s: float = DURATION_S) -> dict:
    """us per running step of the four kernels (:data:`KINDS`) on one numba thread, measured in turn
    ``repeats`` times over one random batch of ``n_runs`` runs (medians), the ratios, and each
    kernel's largest difference from the reference integrator over the first ``n_ref`` runs."""
    prev_threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        who, weights, e_ref = random_batch(n_runs, seed)
        arrays = {
            "v0": batch_arrays(who, weights, e_ref, DEFAULT_OPTIONS, duration_s),
            "dense": batch_arrays(who, weights, e_ref, DEFAULT_OPTIONS.replace(stance_scheme="dense"), duration_s),
        }
        arrays["exact"] = arrays["rk4"] = arrays["v0"]
        warm = min(n_runs, 16)
        for kind in KINDS:  # compile / load the caches
            p, s = arrays[kind]
            _run(kind, p[:warm], s[:warm])
        samples: dict[str, list[float]] = {k: [] for k in KINDS}
        steps: dict[str, int] = {}
        load_before = os.getloadavg()[0]
        for _ in range(repeats):
            for kind in KINDS:
                p, s = arrays[kind]
                wall, n, _, _ = _run(kind, p, s)
                samples[kind].append(wall / n * 1e6)
                steps[kind] = n
        load_after = os.getloadavg()[0]
        us = {k: float(statistics.median(v)) for k, v in samples.items()}
        # the new kernel with default options gives v0's results bit for bit
        _, _, su0, rec0 = _run("v0", *(a[: min(n_runs, 200)] for a in arrays["v0"]), store=True)
        _, _, su1, rec1 = _run("exact", *(a[: min(n_runs, 200)] for a in arrays["exact"]), store=True)
        identical = bool(np.array_equal(su0, su1) and np.array_equal(rec0, rec1))
        accuracy = {}
        m = min(n_ref, n_runs)
        refs = [simulate(who[i], weights=weights[i], e_ref_j=e_ref[i], duration_s=duration_s, integrator="reference")
                for i in range(m)]
        for kind in KINDS:
            p, s = arrays[kind]
            worst, mism, compared = _max_diff_vs_reference(kind, p[:m], s[:m], refs)
            accuracy[kind] = {"max_diff_m": worst, "status_mismatches": mism, "steps_compared": compared}
    finally:
        numba.set_num_threads(prev_threads)
    def ratio(a: str, b: str) -> float:  # median over the repetitions of each one's a / b (same load)
        return float(statistics.median(x / y for x, y in zip(samples[a], samples[b])))

    ratios = {f"{a}_over_{b}": ratio(a, b) for a, b in (("v0", "exact"), ("v0", "dense"), ("rk4", "v0"),
                                                         ("rk4", "exact"), ("rk4", "dense"))}
    targets = {}
    for kind in ("exact", "dense"):
        targets[kind] = {
            f"le_{TARGET_US}_us": us[kind] <= TARGET_US,
            f"ge_{TARGET_VS_RK4:g}x_rk4": ratios[f"rk4_over_{kind}"] >= TARGET_VS_RK4,
            "within_1e-6_m": accuracy[kind]["max_diff_m"] <= TARGET_M and accuracy[kind]["status_mismatches"] == 0,
        }
    return {
        "us_per_step": us, "samples_us_per_step": samples, "ratios": ratios, "steps": steps,
        "accuracy_vs_reference": accuracy, "exact_bit_identical_to_v0": identical, "targets": targets,
        "settings": {"n_runs": n_runs, "repeats": repeats, "seed": seed, "n_ref": m, "duration_s": duration_s,
                     "rk4_dt_s": RK4_DT_S, "numba_threads": 1},
        "loadavg": [load_before, load_after],
    }


def format_table(r: dict) -> str:
    s = r["settings"]
    lines = [f"{s['n_runs']} random runs of {s['duration_s']:g} s (seed {s['seed']}), 1 numba thread, "
             f"medians of {s['repeats']} interleaved repetitions; load average {r['loadavg'][0]:.2f} -> "
             f"{r['loadavg'][1]:.2f}",
             f"{'kernel':8s} {'us/step':>8s} {'steps':>8s} {'v0/this':>8s} {'rk4/this':>9s}  max |diff| vs reference "
             f"(first {s['n_ref']} runs)"]
    us = r["us_per_step"]
    rat = dict(r["ratios"], v0_over_v0=1.0, rk4_over_rk4=1.0, v0_over_rk4=1.0 / r["ratios"]["rk4_over_v0"])
    for kind in KINDS:
        a = r["accuracy_vs_reference"][kind]
        lines.append(f"{kind:8s} {us[kind]:8.3f} {r['steps'][kind]:8d} {rat[f'v0_over_{kind}']:8.2f} "
                     f"{rat[f'rk4_over_{kind}']:9.2f}  {a['max_diff_m']:.2e} m over {a['steps_compared']} steps, "
                     f"{a['status_mismatches']} status mismatches")
    lines.append("samples (us/step): " + "; ".join(
        f"{k} " + ", ".join(f"{x:.3f}" for x in v) for k, v in r["samples_us_per_step"].items()))
    lines.append(f"exact == v0 bit for bit: {r['exact_bit_identical_to_v0']}")
    lines.append(f"targets (<= {TARGET_US} us/step, >= {TARGET_VS_RK4:g} x rk4, within 1e-6 m): {r['targets']}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--ref-runs", type=int, default=24)
    ap.add_argument("--json", help="write the result to this JSON file")
    args = ap.parse_args(argv)
    r = kernel_speed(args.runs, args.repeats, args.seed, args.ref_runs)
    print(format_table(r))
    if args.json:
        from slip_env.files import atomic_write_json

        atomic_write_json(args.json, r, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
