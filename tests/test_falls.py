"""Falls and failures: each reason produced by a crafted case, nothing ever NaN; and the runs
that must not fall (base gains and Table 4 weights for P1-P4, 60 s)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from slip_env import ModelOptions, PARTICIPANTS, simulate
from slip_env.model import kernel as K
from slip_env.model.options import STATUS_NAMES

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
    # "nonfinite" cannot be reached through validated inputs (the fast step shrinks with the leg's
    # stiffness, kernel.STIFF_STEP): it is crafted at kernel level below.
]


def test_extreme_stiffness_stays_finite():
    """A 1 g runner on a 1e6 N/m spring (omega = 3e4 rad/s) used to blow up a fixed 20 ms step;
    the stiffness-scaled step integrates it, and nothing is NaN."""
    run = simulate("P1", duration_s=2.0, m=0.001, k=1e6, c=0)
    assert run.status != "nonfinite"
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
    """A non-finite gain (written unvalidated with simulate.set_gains) poisons the control
    after the first tactic update: the run ends 'nonfinite' at step 2."""
    from slip_env.simulate import set_gains

    p = PARTICIPANTS["P1"]
    par = simulate(p, duration_s=0.1).params.copy()
    par[K.P_DUR] = 5.0
    set_gains(par, p, (math.nan, 1.0, 1.0))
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
    """Issue 2 targets, Table 4 weights and E_ref, default options: 60 s without falling, speed
    within 0.5 % of 2.22 m/s, stride and cadence within 3 % of the paper's simulation
    (Table 5), amplitude within 15 %."""
    p = PARTICIPANTS[name]
    s = simulate(p, duration_s=60.0).summary
    assert s.status == "ok" and s.t_end_s >= 60.0
    assert abs(s.speed_mps - V_REF) <= 0.005 * V_REF, s.speed_mps
    assert abs(s.stride_m / p.paper_sim.stride_m - 1) <= 0.03, s.stride_m
    assert abs(s.cadence_hz / p.paper_sim.cadence_hz - 1) <= 0.03, s.cadence_hz
    assert abs(s.amplitude_mm / p.paper_sim.amplitude_mm - 1) <= 0.15, s.amplitude_mm
