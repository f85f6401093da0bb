"""Dense trajectories (slip_env.trajectory): same steps as the reference integrator, physics
consistent between samples."""

import math

import numpy as np
import pytest

from slip_env import get_participant, simulate
from slip_env.model import kernel as K
from slip_env.model.participants import G_MPS2
from slip_env.trajectory import TRAJECTORY_FIELDS, leg_geometry, sample_trajectory


@pytest.fixture(scope="module")
def p1():
    return sample_trajectory("P1", duration_s=8.0, rate_hz=1000.0)


def test_records_equal_reference_simulate(p1):
    ref = simulate("P1", duration_s=8.0, integrator="reference")
    assert np.array_equal(p1["run"].records, ref.records)
    assert p1["run"].summary == ref.summary
    assert p1["run"].integrator == "reference"


def test_records_equal_with_weights_and_overrides():
    kw = dict(weights=(1.0, 1.0, 1.0), e_ref_j=920.0, duration_s=3.0, k=30000.0)
    tr = sample_trajectory("P2", rate_hz=500.0, **kw)
    ref = simulate("P2", integrator="reference", **kw)
    assert np.array_equal(tr["run"].records, ref.records)


def test_grid_and_fields(p1):
    t = p1["time_s"]
    for name in TRAJECTORY_FIELDS:
        assert p1[name].shape == t.shape, name
    assert p1["in_stance"].dtype == bool
    assert t[0] == 0.0
    np.testing.assert_allclose(np.diff(t), 1e-3, rtol=1e-9)
    t_last_apex = p1["run"].records[-1, K.R_APEX_T]
    assert t[-1] <= t_last_apex < t[-1] + 1e-3
    assert all(np.all(np.isfinite(p1[n])) for n in TRAJECTORY_FIELDS if n != "in_stance")


def test_newton_second_law_in_stance_and_flight(p1):
    """m a (central differences of the sampled velocity) = GRF - m g away from the force steps."""
    m = get_participant("P1").mass_kg
    dt = 1e-3
    ax = np.gradient(p1["cog_vx_mps"], dt)
    ay = np.gradient(p1["cog_vy_mps"], dt)
    st = p1["in_stance"].astype(int)
    # skip samples next to touchdown, take-off and maximum compression (force discontinuities)
    near = np.zeros_like(st, dtype=bool)
    edges = np.flatnonzero(np.diff(st)) + 1
    mc = p1["run"].column("max_compression_time_s")
    for e in list(edges) + list(np.round(mc * 1000).astype(int)):
        near[max(e - 3, 0): e + 3] = True
    ok = ~near
    ok[:2] = ok[-2:] = False
    err_x = np.abs(m * ax - p1["grf_x_n"])[ok]
    err_y = np.abs(m * ay - (p1["grf_y_n"] - m * G_MPS2))[ok]
    assert err_x.max() < 0.5 and err_y.max() < 0.5  # N; peak GRF ~ 3000 N


def test_positions_integrate_velocities(p1):
    dt = 1e-3
    for pos, vel in (("cog_x_m", "cog_vx_mps"), ("cog_y_m", "cog_vy_mps")):
        d = np.diff(p1[pos]) / dt
        v_mid = 0.5 * (p1[vel][1:] + p1[vel][:-1])
        assert np.abs(d - v_mid).max() < 5e-3  # m/s, trapezoid error with accel steps


def test_stance_geometry_matches_records(p1):
    run = p1["run"]
    p = run.participant
    geo = leg_geometry(p1)
    st = p1["in_stance"]
    assert np.nanmax(geo["l_m"]) <= p.l0_m + 1e-9
    assert np.all(np.isnan(geo["l_m"][~st]))
    # flight: no force
    assert np.all(p1["grf_x_n"][~st] == 0.0) and np.all(p1["grf_y_n"][~st] == 0.0)
    # COP during stance i = touchdown x + L0 sin(theta_i); constant within a stance
    starts = np.flatnonzero(np.diff(st.astype(int)) == 1) + 1
    foot = run.column("touchdown_x_m") + p.l0_m * np.sin(run.column("theta_rad"))
    assert len(starts) == len(foot)
    np.testing.assert_allclose(p1["cop_x_m"][starts], foot, atol=1e-12)
    # first stance sample: touchdown at most one sample (1 ms) earlier, y = L0 cos(theta) - |vy| dt
    t_td = run.column("touchdown_time_s")
    assert np.all((p1["time_s"][starts] >= t_td) & (p1["time_s"][starts] < t_td + 1e-3))
    y_td = run.column("touchdown_height_m")
    assert np.all(np.abs(p1["cog_y_m"][starts] - y_td) < 1e-3 * 1.5)


def test_leg_force_at_touchdown_is_damping_only(p1):
    """At touchdown l = L0 and no push: F = -c l' (> 0, compressing) -- the force step."""
    p = get_participant("P1")
    st = p1["in_stance"]
    geo = leg_geometry(p1)
    i = int(np.flatnonzero(st)[0])
    f = math.hypot(p1["grf_x_n"][i], p1["grf_y_n"][i])
    k = p1["run"].records[0, K.R_K]
    expected = k * (p.l0_m - geo["l_m"][i]) - p.c_ns_per_m * geo["l_dot_mps"][i]
    assert f == pytest.approx(expected, rel=1e-9)
    assert f > 50.0


@pytest.mark.parametrize("rate", [0.0, -5.0, float("nan"), 1e6])
def test_bad_rate(rate):
    with pytest.raises(ValueError, match="rate_hz"):
        sample_trajectory("P1", duration_s=1.0, rate_hz=rate)


def test_falling_run_stops_at_last_complete_apex():
    from slip_env import DEFAULT_OPTIONS

    opts = DEFAULT_OPTIONS.replace(theta_sign="printed")  # falls within a few steps (docs/MODEL.md)
    tr = sample_trajectory("P1", duration_s=20.0, options=opts)
    ref = simulate("P1", duration_s=20.0, options=opts, integrator="reference")
    run = tr["run"]
    assert run.status == ref.status != "ok"
    assert np.array_equal(run.records, ref.records)
    t_apex = run.records[run.n_complete - 1, K.R_APEX_T]
    assert tr["time_s"][-1] <= t_apex < tr["time_s"][-1] + 1e-3
