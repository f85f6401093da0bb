"""The unrolled kernel: with default options it gives the results of the kernel before it bit
for bit (its outputs, recorded in golden/kernel_v0.json, see :func:`test_recording_is_of_these_cases`);
the unrolled DOP853 step is the tableau's loop, operation for operation; the dense scheme
(``ModelOptions(stance_scheme="dense")``, off by default) agrees with the reference integrator within
1e-6 m per step."""

from __future__ import annotations

import inspect
import json
from pathlib import Path

import numpy as np
import pytest

from slip_env import PARTICIPANTS, ModelOptions, simulate, simulate_batch
from slip_env.model import integrator
from slip_env.model import kernel as K
from slip_env.model.dop853 import unrolled_source
from slip_env.model.options import DEFAULT_OPTIONS
from slip_env.testing import batch_arrays, kernel_digest, random_batch, rk4_run_batch, run_kernel_batch

DENSE = DEFAULT_OPTIONS.replace(stance_scheme="dense")
NAMES = tuple(PARTICIPANTS)
V0 = json.loads((Path(__file__).resolve().parent / "golden" / "kernel_v0.json").read_text())
"""SHA-256 digests of the old kernel's outputs (steps, summaries, records, final states) for the
cases below; how they were made is in the file's ``source``."""

OPTION_SETS = [
    DEFAULT_OPTIONS,
    DEFAULT_OPTIONS.replace(takeoff="force", speed_measure="touchdown", amplitude="peak_to_peak", ev_init="first"),
    DEFAULT_OPTIONS.replace(dt_s=0.0073, angle_units="deg", theta_sign="printed"),
    DEFAULT_OPTIONS.replace(dt_s=0.05, floor_frac=0.8, max_stance_s=0.25),
]
LEG_OVERRIDES = [{"k": 1e6}, {"c": 1e5}, {"k": 2e5, "c": 5000.0}, {"m": 20.0, "k": 1e6}, {"theta0": 0.0, "vx0": 1e-3}]


def option_case(opt_i: int):
    """(params, states) of the random batch of option set ``opt_i`` (160 runs of 30 s, seed 100 + i)."""
    who, w, e = random_batch(160, seed=100 + opt_i)
    return batch_arrays(who, w, e, OPTION_SETS[opt_i], duration_s=30.0)


def leg_case(overrides: dict):
    """(params, states) of one 5 s base-gains run of P1 with ``overrides``."""
    from slip_env.model.participants import get_participant
    from slip_env.simulate import make_params, make_state

    q = get_participant(PARTICIPANTS["P1"], **overrides)
    par = make_params(q, (1.0, 1.0, 1.0), None, DEFAULT_OPTIONS, 5.0)[None, :]
    return par, make_state(q, par[0])[None, :]


def test_recording_is_of_these_cases():
    """The recording covers exactly the cases this file builds (and in this order)."""
    assert [c["case"] for c in V0["cases"]] == [f"options[{i}]" for i in range(len(OPTION_SETS))] + \
        [f"legs{o}" for o in LEG_OVERRIDES]


@pytest.mark.parametrize("opt_i", range(len(OPTION_SETS)))
def test_default_scheme_is_bit_for_bit_the_old_kernel(opt_i):
    """Random (participant, weights, E_ref) runs, falls included, with several option sets: every
    record, summary and final state identical to the old kernel's (their recorded digests)."""
    out = run_kernel_batch(*option_case(opt_i))
    assert len(set(out[1][:, K.U_STATUS].astype(int))) >= 2  # some runs fall
    assert kernel_digest(out) == V0["cases"][opt_i]["sha256"]


@pytest.mark.parametrize("case_i", range(len(LEG_OVERRIDES)))
def test_stiff_damped_and_odd_legs_bit_for_bit(case_i):
    """The stiffness-scaled step, a located event right at a step's start, odd geometry: v0's result."""
    out = run_kernel_batch(*leg_case(LEG_OVERRIDES[case_i]))
    assert kernel_digest(out) == V0["cases"][len(OPTION_SETS) + case_i]["sha256"]


def test_unrolled_step_is_the_loop_operation_for_operation():
    """``dop853_step`` (unrolled) == ``rk_step`` (the tableau's loop) bit for bit, tiny, zero, negative
    and NaN steps included."""
    rng = np.random.default_rng(5)
    kst = np.empty((K.N_STAGES, 4))
    out = np.empty(4)
    hs = [0.0, -0.0, 5e-324, 1e-301, 1e-300, 2e-300, 1e-12, 1e-4, 0.02, 0.05, -0.01, float("nan"), float("inf")]
    for trial in range(400):
        s = np.array([rng.uniform(-0.5, 0.5), rng.uniform(0.5, 1.1), rng.uniform(-1, 6), rng.uniform(-2, 2)])
        h = hs[trial % len(hs)] if trial < 2 * len(hs) else float(rng.uniform(0.0, 0.05))
        k, c, l0, m, push = rng.uniform(1e3, 1e6), rng.uniform(0, 1e4), rng.uniform(0.8, 1.2), rng.uniform(20, 120), \
            rng.uniform(0, 500)
        K.rk_step(s, h, kst, out, k, c, l0, m, 9.81, push, 0.0)
        ax, ay, _, _, _ = K.stance_accel(s[0], s[1], s[2], s[3], k, c, l0, m, 9.81, push, 0.0)
        got = np.array(K.dop853_step(s[0], s[1], s[2], s[3], ax, ay, h, k, c, l0, m, 9.81, push, 0.0))
        assert np.array_equal(got, out, equal_nan=True), (trial, h, got - out)


def _normalized(src: str) -> str:
    """Code lines without comments, continuation lines joined."""
    lines, cur = [], ""
    for raw in src.splitlines():
        line = raw.split("#")[0].strip()
        if not line:
            continue
        cur = f"{cur} {line}" if cur else line
        if cur.count("(") == cur.count(")"):
            lines.append(cur.replace("( ", "("))
            cur = ""
    return "\n".join(lines)


@pytest.mark.parametrize("fn, with_stages", [(integrator.dop853_core, False), (K.dop853_step_stages, True)])
def test_unrolled_steps_are_generated_from_the_tableau(fn, with_stages):
    src = _normalized(inspect.getsource(fn.py_func))
    assert unrolled_source(with_stages) in src


# --------------------------------------------------------------------------- the dense scheme
def test_dense_scheme_is_an_option_off_by_default():
    assert ModelOptions().stance_scheme == "exact"
    with pytest.raises(ValueError, match="stance_scheme must be one of exact, dense"):
        ModelOptions(stance_scheme="fast")
    a = simulate("P2", duration_s=10.0)
    b = simulate("P2", duration_s=10.0, options=DENSE)
    assert a.n_complete == b.n_complete and not np.array_equal(a.records, b.records)


@pytest.fixture(scope="module")
def reference_runs():
    return {n: simulate(n, integrator="reference") for n in NAMES}


@pytest.mark.parametrize("name", NAMES)
def test_dense_scheme_agrees_with_the_reference(reference_runs, name):
    """The agreement target for the dense scheme: per-step touchdown x and apex height within
    1e-6 m over the first 50 steps of each Table 4 run (measured: <= 4e-8 m), summaries within 1e-5."""
    ref = reference_runs[name]
    run = simulate(name, options=DENSE)
    assert run.status == ref.status == "ok" and run.n_complete == ref.n_complete
    for col in ("touchdown_x_m", "apex_height_m"):
        d = np.abs(run.column(col)[:50] - ref.column(col)[:50])
        assert d.max() <= 1e-6, (name, col, d.max())
    for key in ("stride_m", "cadence_hz", "speed_mps", "amplitude_mm"):
        a, b = getattr(run.summary, key), getattr(ref.summary, key)
        assert abs(a - b) <= 1e-5 * abs(b), (name, key, a, b)


def test_dense_scheme_random_runs_agree_with_the_reference():
    """Random strategies (falls included): the same statuses and step counts as the reference, every
    step within 1e-6 m."""
    who, w, e = random_batch(10, seed=7)
    out = simulate_batch(who, w, e, duration_s=20.0, options=DENSE, records=True)
    for i in range(len(who)):
        ref = simulate(who[i], weights=w[i], e_ref_j=e[i], duration_s=20.0, integrator="reference")
        assert out["status_name"][i] == ref.status and out["n_steps"][i] == ref.summary.n_steps
        n = ref.n_complete
        for col in (K.R_TD_X, K.R_APEX_Y, K.R_MIN_Y):
            assert np.abs(out["records"][i, :n, col] - ref.records[:n, col]).max(initial=0.0) <= 1e-6


@pytest.mark.parametrize("overrides", [{"k": 1e6}, {"c": 40000.0}, {"k": 2e5, "c": 5000.0}])
def test_dense_scheme_stiff_and_damped_legs(overrides):
    fast = simulate("P1", weights=(1.0, 1.0, 1.0), duration_s=3.0, options=DENSE, **overrides)
    ref = simulate("P1", weights=(1.0, 1.0, 1.0), duration_s=3.0, integrator="reference", **overrides)
    assert fast.status == ref.status
    n = min(fast.n_complete, ref.n_complete)
    assert np.abs(fast.records[:n, K.R_APEX_Y] - ref.records[:n, K.R_APEX_Y]).max(initial=0.0) <= 1e-6
    assert np.abs(fast.records[:n, K.R_TD_X] - ref.records[:n, K.R_TD_X]).max(initial=0.0) <= 1e-6


def test_naive_rk4_is_what_it_claims():
    """The naive RK4 (2 ms) benchmarks/scale_kernels.py times is within ~1e-6 m of the reference on a
    Table 4 run."""
    p = PARTICIPANTS["P1"]
    par, st = batch_arrays(["P1"], np.array([p.table4_weights]), np.array([p.table4_e_ref_j]), duration_s=10.0)
    max_steps = K.max_steps_for(10.0)
    summ, recs = np.zeros((1, K.NU)), np.zeros((1, max_steps, K.NR))
    rk4_run_batch(par, st.copy(), max_steps, summ, recs, True)
    ref = simulate("P1", duration_s=10.0, integrator="reference")
    n = ref.n_complete
    assert int(summ[0, K.U_NSTEPS]) == ref.summary.n_steps
    assert 1e-8 < np.abs(recs[0, :n, K.R_TD_X] - ref.records[:n, K.R_TD_X]).max() < 2e-6
