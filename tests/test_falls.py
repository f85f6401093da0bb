"""Falls and failures: each reason produced by a crafted case, nothing ever NaN; and the runs
that must not fall (base gains and Table 4 weights for P1-P4, 60 s)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from slip_env import ModelOptions, PARTICIPANTS, simulate
from slip_env.model import kernel as K
from slip_env.model.options import DEFAULT_OPTIONS, STATUS_NAMES

V_REF = 2.22


def _assert_no_nan(run):
    assert np.all(np.isfinite(run.records)), run.records
    for key, v in run.summary.as_dict().items():
        if isinstance(v, float):
            assert math.isfinite(v), (key, v)
    json.dumps(run.to_json_dict(), allow_nan=False)  # raises on NaN/inf anywhere


# (name, simulate kwargs, integrators to check): the expected status is the name
CRAFTED = [
    # apex (y0) below the touchdown height L0 cos(theta0) = 1.012 m: the leg cannot be placed
    ("apex_below_touchdown", dict(y0=0.95), ("fast", "reference")),
    # a spring 10 x softer than P1's: the COG sinks below floor_frac * L0 = 0.515 m in the first stance
    ("below_floor", dict(k=3000), ("fast", "reference")),
    # slow approach onto a leg placed far ahead: the mass vaults back
    ("backwards", dict(vx0=0.3, theta0=30), ("fast", "reference")),
    # vertical leg, almost no forward speed, heavy damper: the mass settles on the leg and the
    # stance exceeds max_stance_s = 1 s
    ("no_liftoff", dict(theta0=0, vx0=1e-3, c=5000), ("fast", "reference")),
    # a 1e-4 mg runner on P1's damper: leg rate c/m = 2e9 rad/s > kernel.MAX_LEG_RATE_RAD_S (this
    # used to run for minutes, the step shrinking as 1/m)
    ("too_stiff", dict(m=1e-7), ("fast", "reference")),
    # a leg of 5e-324 m (the open lower end of L0's range): its length underflows to 0 inside the
    # first stance (this used to raise ZeroDivisionError); the reference integrator is not run here
    ("nonfinite", dict(L0=5e-324), ("fast",)),
]

# (status, simulate kwargs, integrators): cases that need their own weights, E_ref or duration
CRAFTED_RUNS = [
    # the TOML (P1 with f_in0 = 1e5 N, c = 1e5 N s/m, K_theta = 10, ...): after two steps the
    # runner reaches its touchdown height at the apex and leaves the ground at once; the zero-time
    # step used to raise ZeroDivisionError (simulate, env.step) or, in a batch, to corrupt every
    # later row. The reference integrator does not see an event at the stance's first instant and
    # goes on (apex_below_touchdown two steps later): only the fast one is checked.
    ("zero_time_step", dict(weights=(0.0, 1.9, 0.0), e_ref_j=900.0, duration_s=60.0, f_in0=1e5, c=1e5, K_theta=10,
                            vx0=2.235, theta0=4.648, y0=1.194), ("fast",)),
    # a 10 kg runner on a 3 cm leg hops at ~22 steps/s, more than max_run_steps allows: it used to stop
    # at the record capacity and report "ok" with a run of 6 s out of 10
    ("step_limit", dict(weights=(1.1, 1.5, 0.6), e_ref_j=28.0, duration_s=10.0, L0=0.03, y0=0.035, k=8e5, c=300, m=10,
                        theta0=14, vx0=2.3, v_ref=2.24), ("fast", "reference")),
]


def test_extreme_stiffness_stays_finite():
    """A 1 g runner on a 1e6 N/m spring (omega = 3e4 rad/s) used to blow up a fixed 20 ms step;
    nothing is NaN. Its leg is faster than kernel.MAX_LEG_RATE_RAD_S, so the run now ends at its
    first stance as too_stiff (the stiffness-scaled step would be 19 us)."""
    run = simulate("P1", duration_s=2.0, m=0.001, k=1e6, c=0)
    assert run.status != "nonfinite"
    assert run.status == "too_stiff" and len(run.records) == 1
    _assert_no_nan(run)


@pytest.mark.parametrize("status,overrides,integrators", CRAFTED, ids=[c[0] for c in CRAFTED])
def test_crafted_fall(status, overrides, integrators):
    for integrator in integrators:
        run = simulate("P1", duration_s=5.0, integrator=integrator, **overrides)
        assert run.status == status, (integrator, run.status)
        assert run.summary.status == status
        assert run.n_complete == len(run.records) - 1  # the failing step is not a complete one
        assert len(run.strides()) == run.n_complete
        assert not run.summary.settled
        _assert_no_nan(run)


@pytest.mark.parametrize("status,kwargs,integrators", CRAFTED_RUNS, ids=[c[0] for c in CRAFTED_RUNS])
def test_crafted_failure(status, kwargs, integrators):
    for integrator in integrators:
        run = simulate("P1", integrator=integrator, **kwargs)
        assert run.status == status, (integrator, run.status)
        assert run.n_complete == len(run.records) - 1
        assert len(run.strides()) == run.n_complete
        assert not run.summary.settled
        assert run.summary.t_end_s < kwargs["duration_s"]
        _assert_no_nan(run)
    if status == "step_limit":  # the step after max_run_steps complete ones
        assert len(run.records) == K.max_run_steps(kwargs["duration_s"]) + 1 == K.max_steps_for(kwargs["duration_s"])


def test_zero_time_step_in_the_env_is_a_fall():
    """The env's step path (kernel.simulate_step) ends the same run at the same step, as a fall
    named zero_time_step (env.step used to raise ZeroDivisionError)."""
    from slip_env.env import SlipRunEnv
    from slip_env.strategy import strategy_to_action

    kw = dict(CRAFTED_RUNS[0][1])
    weights, e_ref, duration = kw.pop("weights"), kw.pop("e_ref_j"), kw.pop("duration_s")
    p = PARTICIPANTS["P1"].replace(**kw)
    env = SlipRunEnv(p, duration_s=duration, decision="episode")
    action = strategy_to_action(weights, e_ref, p.e_min_j)
    w_env, e_env = env.action_to_controls(action)
    run = simulate(p, w_env, e_env, duration_s=duration)
    assert run.status == "zero_time_step"
    env.reset(seed=0)
    for n in range(1, 1000):
        _, _, term, trunc, info = env.step(action)
        if term or trunc:
            break
    assert term and not trunc and info["fall_reason"] == "zero_time_step" and n == len(run.records)


def test_no_liftoff_from_max_stance_option():
    run = simulate("P1", duration_s=5.0, options=ModelOptions(max_stance_s=0.05))
    assert run.status == "no_liftoff" and len(run.records) == 1
    _assert_no_nan(run)


def test_fall_after_some_steps():
    """A passive runner (no tactics, Table 2 start) of P2 falls after a few complete steps;
    the completed steps are kept, the summary covers them, nothing is NaN."""
    run = simulate("P2", weights=(0, 0, 0), c=0, duration_s=10.0)
    assert run.status == "backwards"
    assert run.n_complete >= 3
    assert run.summary.n_steps == len(run.records)
    assert run.summary.t_end_s == pytest.approx(run.column("apex_time_s")[-1])
    _assert_no_nan(run)


def _kernel_run(par, k, theta, f_in, p):
    state = np.zeros(K.NS)
    K.init_state(par, k, theta, f_in, 0.0, p.y0_m, p.vx0_mps, state)
    recs = np.zeros((8, K.NR))
    status, n = K.run_one(par, state, recs)
    return int(status), int(n), state


@pytest.mark.parametrize("control", ["k", "theta", "f_in"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_nonfinite_control_in_kernel(control, bad):
    """Validation rejects non-finite inputs before the kernel; inside the kernel a non-finite
    control (crafted directly in the state vector) ends the run as 'nonfinite'."""
    p = PARTICIPANTS["P1"]
    par = simulate(p, duration_s=0.1).params.copy()
    par[K.P_DUR] = 5.0
    ctrl = {"k": p.k_n_per_m, "theta": p.theta0_rad, "f_in": 0.0}
    ctrl[control] = bad
    status, n, state = _kernel_run(par, ctrl["k"], ctrl["theta"], ctrl["f_in"], p)
    assert STATUS_NAMES[status] == "nonfinite" and n == 1
    assert state[K.S_STATUS] == K.ST_NONFINITE
    # and after a good first step: corrupt a control between steps
    state = np.zeros(K.NS)
    K.init_state(par, p.k_n_per_m, p.theta0_rad, 0.0, 0.0, p.y0_m, p.vx0_mps, state)
    rec = np.zeros(K.NR)
    assert K.simulate_step(state, par, rec) == K.ST_OK
    state[{"k": K.S_K, "theta": K.S_TH, "f_in": K.S_F}[control]] = bad
    assert K.simulate_step(state, par, rec) == K.ST_NONFINITE


def test_nonfinite_gain_in_kernel():
    """A non-finite gain (written unvalidated with simulate.set_tactics) poisons the control
    after the first tactic update: the run ends 'nonfinite' at step 2."""
    from slip_env.simulate import set_tactics

    p = PARTICIPANTS["P1"]
    par = simulate(p, duration_s=0.1).params.copy()
    par[K.P_DUR] = 5.0
    set_tactics(par, p, (math.nan, 1.0, 1.0), DEFAULT_OPTIONS)
    status, n, _ = _kernel_run(par, p.k_n_per_m, p.theta0_rad, 0.0, p)
    assert STATUS_NAMES[status] == "nonfinite" and n == 2


@pytest.mark.parametrize("name", tuple(PARTICIPANTS))
def test_base_gains_stable(name):
    """Base gains (weights 1, Table 4 E_ref), 60 s: no fall, speed at v_ref (within 0.5 %),
    settled (Fig. 3a: steady after about 10 s)."""
    p = PARTICIPANTS[name]
    run = simulate(p, weights=(1.0, 1.0, 1.0), e_ref_j=p.table4_e_ref_j, duration_s=60.0)
    s = run.summary
    assert s.status == "ok"
    assert s.t_end_s >= 60.0
    assert abs(s.speed_mps - V_REF) <= 0.005 * V_REF, s.speed_mps
    assert s.settled and s.settling_time_s < 40.0, s.settling_time_s
    _assert_no_nan(run)


@pytest.mark.parametrize("name", tuple(PARTICIPANTS))
def test_table4_reproduction_targets(name):
    """The simulator's targets, Table 4 weights and E_ref, default options: 60 s without falling, speed
    within 0.5 % of 2.22 m/s, stride and cadence within 3 % of the paper's simulation
    (Table 5), amplitude within 15 %."""
    p = PARTICIPANTS[name]
    s = simulate(p, duration_s=60.0).summary
    assert s.status == "ok" and s.t_end_s >= 60.0
    assert abs(s.speed_mps - V_REF) <= 0.005 * V_REF, s.speed_mps
    assert abs(s.stride_m / p.paper_sim.stride_m - 1) <= 0.03, s.stride_m
    assert abs(s.cadence_hz / p.paper_sim.cadence_hz - 1) <= 0.03, s.cadence_hz
    assert abs(s.amplitude_mm / p.paper_sim.amplitude_mm - 1) <= 0.15, s.amplitude_mm
