"""TacticsPolicy (the paper's constant tactics as a policy) and the shared evaluation."""

from __future__ import annotations

import numpy as np
import pytest

from agents.baseline import TacticsPolicy
from agents.evaluate import evaluate_policy
from slip_env import PARTICIPANTS, simulate
from slip_env.env import SlipRunEnv


@pytest.mark.parametrize("name", list(PARTICIPANTS))
def test_predictions_map_back_to_table4(name):
    p = PARTICIPANTS[name]
    pi = TacticsPolicy.table4(name)
    env = SlipRunEnv(name)
    obs, _ = env.reset(seed=0)
    a, state = pi.predict(obs, deterministic=True)
    assert state is None and a.shape == (4,)
    weights, e_ref = env.action_to_controls(a)
    assert np.allclose(weights, p.table4_weights, rtol=0, atol=1e-15)
    assert e_ref == pytest.approx(p.table4_e_ref_j, abs=1e-9)
    batch, _ = pi.predict(np.stack([obs] * 5))
    assert batch.shape == (5, 4) and np.all(batch == a)
    base, _ = TacticsPolicy.base_gains(name).predict(obs)
    assert np.array_equal(base[:3], np.zeros(3)) and base[3] == a[3]


def test_three_component_layout_and_validation():
    pi = TacticsPolicy((0.6, 1.2, 0.6), participant="P1", energy_action=False)
    a, _ = pi.predict(np.zeros(14))
    assert a.shape == (3,) and np.allclose(a, [-0.4, 0.2, -0.4])
    with pytest.raises(ValueError, match="e_ref_j"):
        TacticsPolicy((1, 1, 1), 930.0, energy_action=False)
    with pytest.raises(ValueError, match="e_ref_j"):
        TacticsPolicy((1, 1, 1), 1300.0, participant="P1")  # above E_min + 300 J
    with pytest.raises(ValueError, match="w_theta"):
        TacticsPolicy((1, 2.5, 1))


@pytest.mark.parametrize("name", list(PARTICIPANTS))
def test_evaluation_equals_simulator_summary(name):
    """The shared evaluation's steady window is the simulator's (kernel.summarize)."""
    for pi in (TacticsPolicy.base_gains(name), TacticsPolicy.table4(name)):
        ev = evaluate_policy(pi, participant=name)
        s = simulate(name, weights=ev.weights, e_ref_j=ev.e_ref_j).summary
        assert ev.weights == pytest.approx(pi.weights, abs=1e-15) and ev.e_ref_j == pytest.approx(pi.e_ref_j)
        assert ev.n_falls == 0 and ev.episode_steps == (s.n_steps,) and ev.n_window == s.n_window
        for got, want in ((ev.stride_m, s.stride_m), (ev.cadence_hz, s.cadence_hz), (ev.speed_mps, s.speed_mps),
                          (ev.amplitude_mm, s.amplitude_mm), (ev.stride_sd_m, s.stride_sd_m)):
            assert got == pytest.approx(want, rel=1e-11)


def test_mean_return_is_the_sum_of_env_rewards():
    pi = TacticsPolicy.table4("P2")
    env = SlipRunEnv("P2", init_noise=0.5, duration_s=10.0)
    total = []
    for i in range(3):
        obs, _ = env.reset(seed=40 + i)
        ret, done = 0.0, False
        while not done:
            obs, r, term, trunc, _ = env.step(pi.predict(obs)[0])
            ret += r
            done = term or trunc
        total.append(ret)
    ev = evaluate_policy(pi, participant="P2", n_episodes=3, seed=40, init_noise=0.5, duration_s=10.0)
    assert ev.returns == pytest.approx(tuple(total), rel=1e-12)
    assert ev.mean_return == pytest.approx(np.mean(total), rel=1e-12)
    assert len(set(ev.returns)) == 3  # the noise makes the episodes differ


def test_evaluation_counts_falls_and_runs_sb3_models():
    from stable_baselines3 import PPO

    from agents.vec_env import SlipRunSB3VecEnv

    falling = TacticsPolicy((2.0, 0.0, 2.0), PARTICIPANTS["P1"].e_min_j, participant="P1")
    ev = evaluate_policy(falling, participant="P1", n_episodes=2)
    assert ev.n_falls == 2 and ev.fall_reasons == ("apex_below_touchdown",) * 2 and ev.mean_return < -1e4
    model = PPO("MlpPolicy", SlipRunSB3VecEnv(num_envs=2, participant="P4", duration_s=2.0), n_steps=8,
                batch_size=16, n_epochs=1, seed=0, device="cpu")
    with pytest.raises(ValueError, match="this model does not say which"):  # (an SB3 model names no env)
        evaluate_policy(model, participant="P4", n_episodes=2, duration_s=2.0)
    ev = evaluate_policy(model, participant="P4", n_episodes=2, duration_s=2.0, env_id="SlipRun-v0")
    assert ev.n_episodes == 2 and np.isfinite(ev.mean_return) and ev.participant == "P4"
    with pytest.raises(ValueError, match="n_episodes"):
        evaluate_policy(falling, n_episodes=0)


# --------------------------------------------------------------------------- the online integral tuner
def test_integral_tuner_applies_its_rule_once_per_step():
    """E_ref(i+1) = E_ref(i) - g (stride(i) - target), from E_min + start, weights held, recomputed
    here from the env's own info."""
    from agents.baseline import IntegralTuner

    p = PARTICIPANTS["P2"]
    tuner = IntegralTuner("P2", gain_j_per_m=12.0, start_offset_j=60.0, weights=(0.8, 1.0, 1.2))
    env = SlipRunEnv("P2")
    obs, _ = env.reset(seed=0)
    act, state = tuner.predict(obs, episode_start=np.array([True]))
    e_expected = p.e_min_j + 60.0
    for _ in range(40):
        obs, _, term, trunc, info = env.step(act)
        assert info["e_ref_j"] == pytest.approx(e_expected, abs=1e-9)
        assert (info["w_k"], info["w_theta"], info["w_f"]) == pytest.approx((0.8, 1.0, 1.2), abs=1e-12)
        if info["stride_m"] > 0:
            e_expected -= 12.0 * (float(np.float32(info["stride_m"])) - p.targets().stride_m)
        act, state = tuner.predict(obs, state=state)
        assert not (term or trunc)


def test_integral_tuner_rows_are_independent_and_reset_on_episode_start():
    from agents.baseline import IntegralTuner

    tuner = IntegralTuner("P3")
    obs = np.zeros((3, 14), dtype=np.float32)
    obs[:, 0] = [0.9, 0.8, 0.0]  # strides: too long, too short, none yet
    start = tuner.start_e_ref_j()
    _, state = tuner.predict(obs, state=np.full(3, start), episode_start=np.array([False, False, True]))
    t = PARTICIPANTS["P3"].targets().stride_m
    assert state == pytest.approx([start - 10 * (0.9 - t), start - 10 * (float(np.float32(0.8)) - t), start],
                                  rel=1e-6)
    with pytest.raises(ValueError, match=r"gain_j_per_m must be finite and in \(0, 10000\]"):
        IntegralTuner("P3", gain_j_per_m=0.0)
    with pytest.raises(ValueError, match=r"start_offset_j must be finite and in \[0, 300\]"):
        IntegralTuner("P3", start_offset_j=400.0)


@pytest.mark.parametrize("name", list(PARTICIPANTS))
def test_integral_tuner_meets_the_target_in_one_run(name):
    """The documented default gain and start tune P1-P4 in a single 60 s run (docs/TUNING.md)."""
    from agents.baseline import IntegralTuner

    ev = evaluate_policy(IntegralTuner(name), participant=name)
    assert ev.n_falls == 0 and ev.meets_target, (ev.stride_error_m, ev.cadence_error_hz)
    ep = ev.episodes[0]
    assert ep.time_to_target_s is not None and 10.0 < ep.time_to_target_s < 60.5
    assert ep.weights == (1.0, 1.0, 1.0)
