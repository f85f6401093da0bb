"""The fourth, potential-energy tactic T_p (ModelOptions.potential_tactic; docs/MODEL.md, "The fourth
tactic"): off leaves every output as it was; on, it is the kernel's documented feedback, the same in
the fast and the reference integrator, and bad input is refused before any work."""

from __future__ import annotations

import numpy as np
import pytest

from slip_env import simulate, simulate_batch
from slip_env.model import kernel as K
from slip_env.model.layout import RECORD
from slip_env.model.options import K_P_BASE, POTENTIAL_TACTICS, ModelOptions
from slip_env.model.participants import get_participant

ACTUATORS = [a for a in POTENTIAL_TACTICS if a != "off"]


def test_off_is_the_default_and_its_json_has_no_new_keys():
    o = ModelOptions()
    assert o.potential_tactic == "off" and o.n_tactics == 3 and o.k_p_base_value == 0.0
    assert "potential_tactic" not in o.as_dict() and "k_p_base" not in o.as_dict()
    assert "potential_tactic" in ModelOptions(potential_tactic="push_angle").as_dict()


@pytest.mark.parametrize("actuator", ACTUATORS)
def test_w_p_zero_runs_the_three_tactic_model_bit_for_bit(actuator):
    # K_p = 0: the control p stays 0, so every record is the three-tactic run's
    a = simulate("P2", None, None)
    b = simulate("P2", get_participant("P2").table4_weights + (0.0,), None,
                 options=ModelOptions(potential_tactic=actuator))
    assert a.status == b.status == "ok"
    assert np.array_equal(a.records, b.records)


@pytest.mark.parametrize("actuator", ACTUATORS)
def test_the_control_is_the_documented_sum_of_feedbacks(actuator):
    o = ModelOptions(potential_tactic=actuator)
    run = simulate("P3", None, None, options=o, duration_s=5)
    par = run.params
    amps = run.column("amplitude_m")
    e_p = par[K.P_M] * par[K.P_G] * (par[K.P_AREF] - amps)
    sign = 1.0 if actuator == "landing_angle" else -1.0
    # the first update (after step 0, whose amplitude starts at the initial apex) is skipped
    expected_p = sign * par[K.P_KP] * np.concatenate([[0.0, 0.0], np.cumsum(e_p[1:-1])])
    three = simulate("P3", None, None, duration_s=5)  # the three tactics alone, for the landing angle's part
    assert par[K.P_KP] == K_P_BASE[actuator] and par[K.P_AREF] == pytest.approx(0.0468)
    if actuator == "landing_angle":  # the recorded landing angle is theta + p
        theta_tactic = run.column("theta_rad") - expected_p
        assert abs(theta_tactic[0] - three.column("theta_rad")[0]) < 1e-15
        assert np.abs(expected_p).max() > 1e-4
    else:  # the landing height L0 cos(theta) shows the rest length in effect
        l0 = run.column("touchdown_height_m") / np.cos(run.column("theta_rad"))
        if actuator == "rest_length":
            assert np.allclose(l0, par[K.P_L0] + expected_p, rtol=0, atol=1e-12)
        else:
            assert np.allclose(l0, par[K.P_L0], rtol=0, atol=1e-12)
    assert not np.array_equal(run.column("amplitude_m"), three.column("amplitude_m")[: len(amps)])


@pytest.mark.parametrize("actuator", ACTUATORS)
def test_fast_and_reference_integrators_agree_with_the_tactic_on(actuator):
    o = ModelOptions(potential_tactic=actuator)
    a = simulate("P3", None, None, options=o, duration_s=4)
    b = simulate("P3", None, None, options=o, duration_s=4, integrator="reference")
    assert a.status == b.status == "ok" and len(a.records) == len(b.records)
    cols = [RECORD.index(f) for f in ("apex_x_m", "apex_height_m", "touchdown_x_m", "min_height_m")]
    assert np.abs(a.records[:, cols] - b.records[:, cols]).max() < 1e-6


@pytest.mark.parametrize("actuator", ACTUATORS)
def test_batch_rows_are_single_runs(actuator):
    o = ModelOptions(potential_tactic=actuator)
    w = np.array([[1.0, 1.0, 1.0, 1.0], [0.6, 1.2, 0.6, 0.5], [1.5, 0.3, 1.0, 2.0]])
    e = np.array([805.0, 810.0, 800.0])
    batch = simulate_batch("P3", w, e, options=o, duration_s=10, threads=1)
    for i in range(3):
        s = simulate("P3", w[i], e[i], options=o, duration_s=10).summary
        assert batch["stride_m"][i] == s.stride_m and batch["amplitude_m"][i] * 1e3 == s.amplitude_mm


@pytest.mark.parametrize("call, message", [
    (lambda: simulate("P1", (1, 1, 1, 1), None), "w_p is given only with the potential_tactic option on"),
    (lambda: simulate("P1", (1, 1, 1), None, options=ModelOptions(potential_tactic="landing_angle")), "must have 4"),
    (lambda: simulate("P1", (1, 1, 1, 2.5), None, options=ModelOptions(potential_tactic="landing_angle")),
     "weights.w_p"),
    (lambda: simulate("P1", None, None, amplitude_ref_m=0.04), "only with the potential_tactic option on"),
    (lambda: simulate("P1", None, None, options=ModelOptions(potential_tactic="landing_angle"), amplitude_ref_m=-1),
     "amplitude_ref_m"),
    (lambda: ModelOptions(potential_tactic="hip"), "potential_tactic must be one of"),
    (lambda: ModelOptions(k_p_base=1e-4), "only with potential_tactic on"),
    (lambda: ModelOptions(potential_tactic="push_angle", k_p_base=5.0), "k_p_base"),
    (lambda: simulate_batch("P1", np.ones((2, 3)), np.array([900.0, 900.0]),
                            options=ModelOptions(potential_tactic="rest_length")), r"\(N, 4\)"),
])
def test_bad_input_is_one_clear_error(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_a_participant_without_an_experiment_needs_an_amplitude_reference():
    import dataclasses

    p = dataclasses.replace(get_participant("P3"), name="noexp", experiment=None)
    with pytest.raises(ValueError, match="amplitude_ref_m is needed"):
        simulate(p, None, None, options=ModelOptions(potential_tactic="landing_angle"))
    run = simulate(p, None, None, options=ModelOptions(potential_tactic="landing_angle"), amplitude_ref_m=0.05,
                   duration_s=2)
    assert run.status == "ok" and run.params[K.P_AREF] == 0.05
