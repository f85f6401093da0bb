"""The kernel over the whole documented parameter box: never an exception, never a hang, never a
row that disagrees with simulate().

Every participant range (``participants.RANGES``), the weights ([0, 2]), E_ref
(``simulate.E_REF_RANGE``), the duration (``simulate.DURATION_RANGE``) and every option
(``options.RANGES``, the choice tuples and, in 30 % of the groups, the dense stance scheme) is
drawn, edges included (the bounds themselves, or the nearest float inside an open bound, e.g. a
5e-324 m leg), for more than 10,000 runs. Each run goes
through ``simulate()`` (its CPU time bounded), ``simulate_batch`` on one and on two numba threads
(every summary entry identical to simulate()'s) and, for a sample, the env's step path.
"""

from __future__ import annotations

import faulthandler
import math
import time
from dataclasses import dataclass

import numpy as np
import pytest

from slip_env import PARTICIPANTS, ModelOptions, simulate, simulate_batch
from slip_env.env import SlipRunEnv
from slip_env.model import options as O
from slip_env.model.layout import SUMMARY
from slip_env.model.participants import RANGES, WEIGHT_RANGE, Participant
from slip_env.simulate import DEFAULT_DURATION_S, DURATION_RANGE, E_REF_RANGE, Summary
from slip_env.strategy import E_REF_SPAN_J

N_RUNS = 10_000
"""Runs drawn (at least)."""
CPU_S_PER_60S_RUN = 1.0
"""Largest CPU time of one simulate() call per 60 s of simulated time (the issue's 'no hang')."""
ROWS_PER_GROUP = 25
"""Rows sharing one (options, duration) draw, i.e. one simulate_batch call, at the default cost."""
ENV_EVERY = 12
"""One row of every ENV_EVERY-th group also runs through the env's step path."""
SEED = 20250321
WATCHDOG_S = 600
"""A hang inside compiled code cannot be interrupted: past this, the test process dumps its
tracebacks and exits (a failure instead of a suite that never ends)."""

CHOICES = {"theta_sign": O.THETA_SIGNS, "speed_measure": O.SPEED_MEASURES, "ev_init": O.EV_INITS,
           "takeoff": O.TAKEOFFS, "amplitude": O.AMPLITUDES, "angle_units": O.ANGLE_UNITS}


# --------------------------------------------------------------------------- the sampler
def edge_value(rng: np.random.Generator, lo: float, hi: float, lo_inc: bool, hi_inc: bool) -> float:
    """A bound of [lo, hi] (open bounds: the nearest float inside, or a hair inside)."""
    if rng.random() < 0.5:
        if lo_inc:
            return lo
        return float(np.nextafter(lo, hi)) if rng.random() < 0.5 else lo + (hi - lo) * 1e-9
    return hi if hi_inc else float(np.nextafter(hi, lo))


def draw_value(rng: np.random.Generator, bounds: tuple[float, float, bool, bool], nominal: float) -> float:
    """One value in the range: an edge (12 %), near ``nominal`` (48 %), log-uniform (20 %; for a
    range with a negative end, a log-uniform magnitude with a random sign) or uniform (20 %)."""
    lo, hi, lo_inc, hi_inc = bounds
    u = rng.random()
    if u < 0.12:
        return edge_value(rng, lo, hi, lo_inc, hi_inc)
    if u < 0.6 and nominal != 0.0:
        v = nominal * math.exp(rng.normal(0.0, 0.3))
    elif u < 0.8:
        top = max(abs(lo), abs(hi))
        v = math.exp(rng.uniform(math.log(top * 1e-12), math.log(top)))
        if lo < 0.0 and rng.random() < 0.5:
            v = -v
    else:
        v = rng.uniform(lo, hi)
    v = min(max(v, lo), hi)
    if (v == lo and not lo_inc) or (v == hi and not hi_inc):
        v = edge_value(rng, lo, hi, lo_inc, hi_inc)
    return float(v)


def draw_runner(rng: np.random.Generator) -> tuple[Participant, tuple[float, float, float], float]:
    """(participant, weights, E_ref): 35 % near a paper participant (so that many runs last), the
    rest with each parameter drawn over its whole range (70 %) or kept."""
    base = PARTICIPANTS[str(rng.choice(list(PARTICIPANTS)))]
    near = rng.random() < 0.35
    over = {}
    for name, bounds in RANGES.items():
        nominal = float(getattr(base, name))
        if near:
            if rng.random() < 0.5 and nominal != 0.0:
                over[name] = min(max(nominal * math.exp(rng.normal(0.0, 0.05)), bounds[0]), bounds[1])
        elif rng.random() < 0.7:
            over[name] = draw_value(rng, bounds, nominal)
    u = rng.random()
    if near or u < 0.3:
        w = np.array(base.table4_weights) * np.exp(rng.normal(0.0, 0.3, 3))
    elif u < 0.45:
        w = rng.choice(WEIGHT_RANGE, size=3)
    else:
        w = rng.uniform(*WEIGHT_RANGE, size=3)
    w = np.clip(w, *WEIGHT_RANGE)
    p = base.replace(**over)
    e_typical = p.e_min_j + rng.uniform(0.0, 300.0)
    if near:
        e_ref = min(e_typical, E_REF_RANGE[1])
    else:
        e_ref = draw_value(rng, (E_REF_RANGE[0], E_REF_RANGE[1], False, True), min(e_typical, E_REF_RANGE[1]))
    return p, (float(w[0]), float(w[1]), float(w[2])), float(e_ref)


def draw_options(rng: np.random.Generator) -> ModelOptions:
    """Default options (70 %) or each option drawn with probability 1/2 over its choices or range."""
    if rng.random() < 0.7:
        return ModelOptions()
    kw: dict = {name: str(rng.choice(allowed)) for name, allowed in CHOICES.items() if rng.random() < 0.5}
    for name, bounds in O.RANGES.items():
        if rng.random() < 0.5:
            kw[name] = draw_value(rng, bounds, float(getattr(O.DEFAULT_OPTIONS, name)))
    return ModelOptions(**kw)


def draw_duration(rng: np.random.Generator) -> float:
    """60 s (85 %), else an edge of (0, 3600] or a value inside it."""
    if rng.random() < 0.85:
        return DEFAULT_DURATION_S
    lo, hi = DURATION_RANGE
    return float(rng.choice([float(np.nextafter(lo, hi)), 1e-3, rng.uniform(lo, 60.0), rng.uniform(60.0, 600.0),
                             hi]))


def relative_cost(options: ModelOptions, duration_s: float) -> float:
    """Work of a run relative to a default 60 s one (steps ~ duration / dt)."""
    return max(1.0, duration_s / DEFAULT_DURATION_S) * max(1.0, O.DEFAULT_OPTIONS.dt_s / options.dt_s)


@dataclass
class Group:
    """Rows that share options and duration (one simulate_batch call)."""

    options: ModelOptions
    duration_s: float
    runners: list[tuple[Participant, tuple[float, float, float], float]]


def draw_groups(seed: int, n_runs: int) -> list[Group]:
    """Groups of rows until ``n_runs`` rows. A group's size shrinks with its cost (small dt_s, long
    duration) so that the test stays within its time; a long duration is run at dt_s >= the
    default (the small-dt_s edge is covered at 60 s and by test_worst_case_work_is_bounded)."""
    rng = np.random.default_rng(seed)
    scheme_rng = np.random.default_rng(seed + 1)  # its own stream: the other draws are as before it existed
    groups: list[Group] = []
    total = 0
    while total < n_runs:
        options = draw_options(rng)
        if scheme_rng.random() < 0.3:
            options = options.replace(stance_scheme="dense")
        duration = draw_duration(rng)
        if duration > DEFAULT_DURATION_S and options.dt_s < O.DEFAULT_OPTIONS.dt_s:
            options = options.replace(dt_s=O.DEFAULT_OPTIONS.dt_s)
        rows = max(1, int(ROWS_PER_GROUP / relative_cost(options, duration)))
        groups.append(Group(options, duration, [draw_runner(rng) for _ in range(rows)]))
        total += rows
    return groups


# --------------------------------------------------------------------------- checks
def batch_summary(batch: dict[str, np.ndarray], i: int) -> Summary:
    """Row i of a simulate_batch result as simulate() reports a summary (same conversions)."""
    return Summary.from_array(np.array([batch[name][i] for name in SUMMARY.fields]))


def assert_finite_result(run, where: str) -> None:
    assert np.all(np.isfinite(run.records)), f"{where}: non-finite record entry"
    for key, v in run.summary.as_dict().items():
        if isinstance(v, float):
            assert math.isfinite(v), f"{where}: summary {key} = {v!r}"


def env_episode(p: Participant, action: np.ndarray, duration_s: float, options: ModelOptions):
    """Run the env with a constant action to its end; (status name, records, (w, E_ref))."""
    env = SlipRunEnv(p, duration_s=duration_s, options=options)
    weights, e_ref = env.action_to_controls(action)
    env.reset(seed=0)
    recs, status = [], None
    for _ in range(100_000):
        _, _, term, trunc, info = env.step(action)
        recs.append(env.last_record)
        status = info.get("fall_reason", "ok")
        if term or trunc:
            break
    else:  # pragma: no cover
        raise AssertionError("the env's episode did not end")
    return status, np.array(recs), (weights, e_ref)


# --------------------------------------------------------------------------- tests
def test_sampler_covers_every_range_and_its_edges():
    """The draws reach both ends of every documented range (the bound or the float next to it)."""
    groups = draw_groups(SEED, N_RUNS)
    runners = [r for g in groups for r in g.runners]
    assert len(runners) >= N_RUNS
    for name, (lo, hi, lo_inc, hi_inc) in RANGES.items():
        vals = np.array([float(getattr(p, name)) for p, _, _ in runners])
        low_edge = lo if lo_inc else float(np.nextafter(lo, hi))
        high_edge = hi if hi_inc else float(np.nextafter(hi, lo))
        assert vals.min() == low_edge and vals.max() == high_edge, name
    w = np.array([w for _, w, _ in runners])
    assert w.min() == WEIGHT_RANGE[0] and w.max() == WEIGHT_RANGE[1]
    e = np.array([e for _, _, e in runners])
    assert e.min() == float(np.nextafter(E_REF_RANGE[0], 1.0)) and e.max() == E_REF_RANGE[1]
    for name, (lo, hi, lo_inc, hi_inc) in O.RANGES.items():
        vals = np.array([float(getattr(g.options, name)) for g in groups])
        assert vals.min() == (lo if lo_inc else float(np.nextafter(lo, hi))), name
        assert vals.max() == (hi if hi_inc else float(np.nextafter(hi, lo))), name
    for name, allowed in CHOICES.items():
        assert {getattr(g.options, name) for g in groups} == set(allowed), name
    assert {g.options.stance_scheme for g in groups} == set(O.STANCE_SCHEMES)
    durations = {g.duration_s for g in groups}
    assert float(np.nextafter(0.0, 1.0)) in durations and DURATION_RANGE[1] in durations


def test_whole_box_no_exception_no_hang_batch_equals_simulate():
    """>= 10,000 runs over the box: simulate() never raises, takes at most 1 s of CPU per 60 s
    simulated, returns only finite numbers; simulate_batch on 1 and 2 threads gives every row
    exactly simulate()'s summary; a sample through the env ends with simulate()'s status after the
    same steps with the same records."""
    faulthandler.dump_traceback_later(WATCHDOG_S, exit=True)
    try:
        _check_whole_box()
    finally:
        faulthandler.cancel_dump_traceback_later()


def _check_whole_box() -> None:
    groups = draw_groups(SEED, N_RUNS)
    rng = np.random.default_rng(SEED + 1)
    statuses: dict[str, int] = {}
    n_env = 0
    worst = (0.0, None)
    t_start = time.perf_counter()
    for gi, g in enumerate(groups):
        parts = [p for p, _, _ in g.runners]
        weights = np.array([w for _, w, _ in g.runners])
        e_ref = np.array([e for _, _, e in g.runners])
        one = simulate_batch(parts, weights, e_ref, duration_s=g.duration_s, options=g.options, threads=1)
        two = simulate_batch(parts, weights, e_ref, duration_s=g.duration_s, options=g.options, threads=2)
        for i, (p, w, e) in enumerate(g.runners):
            where = f"group {gi} row {i}: {p!r} weights={w} e_ref={e!r} duration={g.duration_s!r} {g.options!r}"
            t0 = time.thread_time()
            run = simulate(p, w, e, duration_s=g.duration_s, options=g.options)
            cpu = time.thread_time() - t0
            budget = CPU_S_PER_60S_RUN * max(1.0, g.duration_s / DEFAULT_DURATION_S)
            assert cpu <= budget, f"{where}: {cpu:.2f} s of CPU (budget {budget:.2f} s)"
            worst = max(worst, (cpu / budget, where))
            assert_finite_result(run, where)
            statuses[run.status] = statuses.get(run.status, 0) + 1
            assert batch_summary(one, i) == run.summary, f"{where}: simulate_batch (1 thread) differs"
            assert batch_summary(two, i) == run.summary, f"{where}: simulate_batch (2 threads) differs"
            assert one["status_name"][i] == two["status_name"][i] == run.status, where
        # the env's action maps E_ref into [e_min_j, e_min_j + 300 J], which can pass simulate()'s
        # E_REF_RANGE when e_min_j is near its top: such rows are not compared
        env_rows = [p for p in parts if p.e_min_j + E_REF_SPAN_J <= E_REF_RANGE[1]]
        if gi % ENV_EVERY == 0 and env_rows:
            p = env_rows[0]
            action = rng.uniform(-1.0, 1.0, 4)
            status, recs, (w, e) = env_episode(p, action, g.duration_s, g.options)
            run = simulate(p, w, e, duration_s=g.duration_s, options=g.options)
            where = f"env, group {gi}: {p!r} action={action.tolist()} {g.options!r}"
            assert status == run.status, where
            assert len(recs) == len(run.records), where
            assert np.array_equal(recs[: run.n_complete], run.records[: run.n_complete]), where
            n_env += 1
    wall = time.perf_counter() - t_start
    n = sum(statuses.values())
    print(f"\n{n} runs in {len(groups)} groups, {wall:.1f} s; statuses {statuses}; {n_env} env episodes; "
          f"largest CPU / budget {worst[0]:.3f}")
    assert n >= N_RUNS
    assert statuses.get("ok", 0) >= N_RUNS // 10, "the sample should contain many complete runs"
    assert len(statuses) >= 6, statuses  # the box reaches most ways a run can end
    assert n_env >= 25


def test_worst_case_work_is_bounded():
    """The most work a 60 s run can take: a stance that lasts max_stance_s = 60 s at the smallest
    step dt_s = 0.1 ms (a vertical leg with vx0 = 5e-324 m/s balances until the stance limit), and
    an ordinary P1 run at that step; each well under 1 s of CPU."""
    opts = ModelOptions(dt_s=O.MIN_STEP_S, max_stance_s=O.RANGES["max_stance_s"][1])
    simulate("P1", duration_s=1.0, options=opts)  # load the compiled code
    cases = {"60 s stance": dict(theta0=0.0, vx0=5e-324, c=5000.0), "P1 run": {}}
    for label, kw in cases.items():
        t0 = time.thread_time()
        run = simulate("P1", duration_s=60.0, options=opts, **kw)
        cpu = time.thread_time() - t0
        assert cpu < CPU_S_PER_60S_RUN, (label, cpu)
        assert run.status == ("no_liftoff" if kw else "ok"), (label, run.status)


@pytest.mark.parametrize("threads", [1, 2])
def test_batch_rows_after_a_failing_row_are_unaffected(threads):
    """The issue's row: simulate_batch used to return it and every row after it as ('ok', 0 steps).
    Rows before, at and after it (ordered either way) come out as simulate() gives them."""
    p = PARTICIPANTS["P1"].replace(f_in0_n=1e5, c_ns_per_m=1e5, k_theta_base=10, vx0_mps=2.235, theta0_deg=4.648,
                                   y0_m=1.194)
    rng = np.random.default_rng(3)
    w = np.round(rng.uniform(0.0, 2.0, size=(40, 3)), 1)
    w[20] = (0.0, 1.9, 0.0)  # the row that raised ZeroDivisionError
    e = np.full(len(w), 900.0)
    for order in (slice(None), slice(None, None, -1)):
        out = simulate_batch(p, w[order], e[order], threads=threads)
        for i, (wi, ei) in enumerate(zip(w[order], e[order])):
            s = simulate(p, tuple(wi), ei).summary
            assert (out["status_name"][i], out["n_steps"][i], out["stride_m"][i]) == (s.status, s.n_steps, s.stride_m)
        assert "zero_time_step" in set(out["status_name"])
