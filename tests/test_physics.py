"""Physics of the model (Eq. 4): energy conservation without damping, push-off or tactics;
dissipation with damping; the flight and touchdown geometry of the records.

Energy conservation: with c = 0, f_in = 0 and every tactic off (weights 0,
so k, theta and f_in keep their initial values; f_in0 = 0), the mechanical energy
E = m |v|^2 / 2 + m g y (+ k (L0 - l)^2 / 2 in stance) stays at its initial value to 1e-9
relative over 10 steps with the reference integrator and to 1e-7 with the fast one, at every
apex and inside every stance.

The passive SLIP is not self-stable (MODEL-NOTES point 1), so Table 2's theta0 lets some
participants fall before 10 steps; each participant is run here at a nearby landing angle with
which it completes at least 10 steps (the test checks that it does).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from slip_env import get_participant, simulate
from slip_env.model import kernel as K
from slip_env.model.participants import G_MPS2
from slip_env.trajectory import sample_trajectory

N_STEPS = 10
DURATION_S = 5.0  # >= 12 steps at these cadences
PASSIVE_THETA0_DEG = {"P1": 10.6, "P2": 11.25, "P3": 10.25, "P4": 11.55}
TOL = {"reference": 1e-9, "fast": 1e-7}


def _passive(name):
    return get_participant(name, c=0, theta0=PASSIVE_THETA0_DEG[name], f_in0=0)


def _e0(p):
    return 0.5 * p.mass_kg * p.vx0_mps**2 + p.mass_kg * G_MPS2 * p.y0_m


@pytest.mark.parametrize("integrator", ["reference", "fast"])
@pytest.mark.parametrize("name", sorted(PASSIVE_THETA0_DEG))
def test_energy_conserved_at_each_apex(name, integrator):
    p = _passive(name)
    run = simulate(p, weights=(0, 0, 0), duration_s=DURATION_S, integrator=integrator)
    assert run.n_complete >= N_STEPS, (run.status, run.n_complete)
    e0 = _e0(p)
    vx_apex = run.column("apex_speed_mps")[:N_STEPS]
    y_apex = run.column("apex_height_m")[:N_STEPS]
    e_apex = 0.5 * p.mass_kg * vx_apex**2 + p.mass_kg * G_MPS2 * y_apex  # vy = 0 at an apex
    e_step = run.column("energy_j")[:N_STEPS]  # E(i) of the flight after stance i
    assert np.max(np.abs(e_apex / e0 - 1.0)) <= TOL[integrator]
    assert np.max(np.abs(e_step / e0 - 1.0)) <= TOL[integrator]
    # the controls really are constant (tactics off)
    assert np.all(run.column("k_n_per_m")[:N_STEPS] == p.k_n_per_m)
    assert np.all(run.column("f_in_n")[:N_STEPS] == 0.0)
    assert np.allclose(run.column("theta_rad")[:N_STEPS], p.theta0_rad, rtol=0, atol=1e-15)


def _stance_energy(p, s):
    x, y, vx, vy = s
    l = math.hypot(x, y)
    return 0.5 * p.mass_kg * (vx * vx + vy * vy) + p.mass_kg * G_MPS2 * y + 0.5 * p.k_n_per_m * (p.l0_m - l) ** 2


@pytest.mark.parametrize("name", sorted(PASSIVE_THETA0_DEG))
def test_energy_conserved_inside_stance_reference(name):
    """Dense samples of the reference solution (trajectory module), flight and stance."""
    p = _passive(name)
    traj = sample_trajectory(p, weights=(0, 0, 0), duration_s=DURATION_S, rate_hz=2000.0)
    run = traj["run"]
    assert run.n_complete >= N_STEPS
    t_end = run.records[N_STEPS - 1, K.R_APEX_T]
    sel = traj["time_s"] <= t_end
    st = traj["in_stance"] & sel
    assert st.sum() > 10 * 100  # ~0.2 s of stance per step at 2 kHz
    y = traj["cog_y_m"][sel]
    v2 = traj["cog_vx_mps"][sel] ** 2 + traj["cog_vy_mps"][sel] ** 2
    l = np.hypot(traj["cog_x_m"][sel] - traj["cop_x_m"][sel], y)
    spring = np.where(traj["in_stance"][sel], 0.5 * p.k_n_per_m * (p.l0_m - l) ** 2, 0.0)
    e = 0.5 * p.mass_kg * v2 + p.mass_kg * G_MPS2 * y + spring
    assert np.max(np.abs(e / _e0(p) - 1.0)) <= TOL["reference"]


@pytest.mark.parametrize("name", sorted(PASSIVE_THETA0_DEG))
def test_energy_conserved_inside_stance_fast(name):
    """Every internal node of the fast integrator's stance (its DOP853 steps of dt_s from
    touchdown, as kernel.stance takes them before the take-off event), step by step."""
    p = _passive(name)
    run = simulate(p, weights=(0, 0, 0), duration_s=0.1)  # only for the parameter vector
    par = run.params.copy()
    state = np.zeros(K.NS)
    K.init_state(par, p.k_n_per_m, p.theta0_rad, 0.0, 0.0, p.y0_m, p.vx0_mps, state)
    rec = np.zeros(K.NR)
    td = np.zeros(K.NTD)
    kst = np.zeros((12, 4))
    out = np.zeros(4)
    e0 = _e0(p)
    dt = par[K.P_DT]
    worst = 0.0
    nodes = 0
    for _ in range(N_STEPS):
        K.update_controls(state, par)
        probe = state.copy()
        assert K.pre_stance(probe, par, rec, td) == K.ST_OK
        s = np.array([td[K.TD_XREL], td[K.TD_Y], td[K.TD_VX], td[K.TD_VY]])
        worst = max(worst, abs(_stance_energy(p, s) / e0 - 1.0))
        for _ in range(200):  # stance ~0.2-0.3 s = 10-15 steps of 20 ms
            K.rk_step(s, dt, kst, out, p.k_n_per_m, 0.0, p.l0_m, p.mass_kg, G_MPS2, 0.0, 0.0)
            if math.hypot(out[0], out[1]) >= p.l0_m:  # past take-off: the kernel would cut the step
                break
            s = out.copy()
            nodes += 1
            worst = max(worst, abs(_stance_energy(p, s) / e0 - 1.0))
        assert K.simulate_step(state, par, rec) == K.ST_OK
        assert abs(rec[K.R_E] / e0 - 1.0) <= TOL["fast"]
    assert nodes >= N_STEPS * 5
    assert worst <= TOL["fast"], worst


@pytest.mark.parametrize("integrator", ["reference", "fast"])
def test_damping_dissipates(integrator):
    """c > 0, no push-off, tactics off: E(i) strictly decreases step after step."""
    p = get_participant("P1", theta0=PASSIVE_THETA0_DEG["P1"])
    run = simulate(p, weights=(0, 0, 0), duration_s=2.0, integrator=integrator)
    e = np.concatenate([[_e0(p)], run.column("energy_j")])
    assert len(e) >= 4 and np.all(np.diff(e) < 0.0), e


def test_push_off_adds_energy():
    """f_in > 0 from maximum compression to take-off adds energy to an undamped stance."""
    p = get_participant("P1", c=0, theta0=PASSIVE_THETA0_DEG["P1"], f_in0=200.0)
    run = simulate(p, weights=(0, 0, 0), duration_s=0.5)
    assert run.column("energy_j")[0] > _e0(p) + 1.0


def test_record_geometry():
    """Touchdown at y = L0 cos(theta); stride/period from consecutive touchdowns; apex above
    touchdown; v_ave = apex-to-apex mean horizontal speed (default speed_measure)."""
    run = simulate("P1", duration_s=20.0)
    p = run.participant
    r = run.records[: run.n_complete]
    assert np.allclose(r[:, K.R_TD_Y], p.l0_m * np.cos(r[:, K.R_TH]), rtol=0, atol=1e-15)
    assert np.allclose(r[1:, K.R_STRIDE], np.diff(r[:, K.R_TD_X]), rtol=0, atol=1e-12)
    assert np.allclose(r[1:, K.R_PERIOD], np.diff(r[:, K.R_TD_T]), rtol=0, atol=1e-12)
    assert np.all(r[:, K.R_APEX_Y] > r[:, K.R_TD_Y])
    assert np.all(r[:, K.R_MIN_Y] < r[:, K.R_TD_Y])
    assert np.all((r[:, K.R_TD_T] < r[:, K.R_LO_T]) & (r[:, K.R_LO_T] <= r[:, K.R_APEX_T]))
    apex_t = np.concatenate([[0.0], r[:, K.R_APEX_T]])
    apex_x = np.concatenate([[0.0], r[:, K.R_APEX_X]])
    assert np.allclose(r[:, K.R_SPEED], np.diff(apex_x) / np.diff(apex_t), rtol=1e-12)
