"""SlipRun-v0 (single env): checkers, registration, equivalence with simulate(), determinism,
action contract, episode ends, reward, reset options, rendering and a property-based fuzz."""

from __future__ import annotations

import importlib
import re
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from conftest import check_fuzz_run, fuzz_strategies
from gymnasium.utils.env_checker import check_env as gym_check_env
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import slip_env
import slip_env.model.kernel as K
from slip_env import PARTICIPANTS, get_participant, simulate
from slip_env.env import INFO_KEYS, OBS_NAMES, SlipRunEnv
from slip_env.env.registration import ENV_ID, register_envs
from slip_env.env.render import FRAME_SHAPE, MASS

LAYOUTS = [(d, e) for d in ("step", "episode") for e in (True, False)]


def run_episode(env, actions, seed=None, max_steps=10_000):
    """Steps until the episode ends; actions is one action or a callable step -> action."""
    obs, _ = env.reset(seed=seed)
    out = {"obs": [obs], "rew": [], "rec": [], "info": []}
    for t in range(max_steps):
        a = actions(t) if callable(actions) else actions
        obs, r, term, trunc, info = env.step(a)
        out["obs"].append(obs)
        out["rew"].append(r)
        out["rec"].append(env.unwrapped.last_record)
        out["info"].append(info)
        if term or trunc:
            out["end"] = (term, trunc)
            break
    return out


# --------------------------------------------------------------------------- checkers
@pytest.mark.parametrize("decision,energy_action", LAYOUTS)
def test_checkers_pass_without_warnings(decision, energy_action):
    env = gym.make(ENV_ID, decision=decision, energy_action=energy_action)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(env.unwrapped)  # includes the render check through env.spec
        sb3_check_env(env.unwrapped)
        sb3_check_env(env)  # through gym.make's wrappers (PassiveEnvChecker, OrderEnforcing)


# --------------------------------------------------------------------------- registration
def test_registration_plain_id_and_repeat_is_silent():
    assert ENV_ID in gym.registry
    spec = gym.spec(ENV_ID)
    assert spec.entry_point == "slip_env.env:SlipRunEnv"
    assert spec.vector_entry_point == "slip_env.vector_env:SlipRunVectorEnv"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        register_envs()
        register_envs()
        importlib.reload(slip_env)  # importing the package again registers again: silently
    env = gym.make("SlipRun-v0", participant="P3")
    assert isinstance(env.unwrapped, SlipRunEnv)
    assert env.unwrapped.participant.name == "P3"
    assert slip_env.SlipRunEnv is SlipRunEnv


def test_module_prefixed_id_works_without_prior_import():
    code = ("import sys, gymnasium as gym; assert 'slip_env' not in sys.modules; "
            "e = gym.make('slip_env:SlipRun-v0', participant='P2'); o, _ = e.reset(seed=0); "
            "print(type(e.unwrapped).__name__, e.unwrapped.participant.name, o.shape)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["SlipRunEnv", "P2", "(14,)"]


# --------------------------------------------------------------------------- equivalence
@pytest.mark.parametrize("name", list(PARTICIPANTS))
def test_constant_table4_action_reproduces_simulate_records(name, table4_action):
    p = PARTICIPANTS[name]
    env = SlipRunEnv(name)
    a = table4_action(p)
    weights, e_ref = env.action_to_controls(a)
    assert np.allclose(weights, p.table4_weights, rtol=0, atol=1e-12)
    assert abs(e_ref - p.table4_e_ref_j) < 1e-9
    ep = run_episode(env, a, seed=0)
    run = simulate(name, weights=weights, e_ref_j=e_ref)
    assert ep["end"] == (False, True)  # truncated at 60 s, no fall
    assert np.array_equal(np.array(ep["rec"]), run.records)
    assert ep["info"][-1]["apex_time_s"] >= 60.0 > ep["info"][-2]["apex_time_s"]


def test_episode_decision_holds_first_action(table4_action):
    p = PARTICIPANTS["P1"]
    a0 = table4_action(p)
    rng = np.random.default_rng(1)
    env = SlipRunEnv("P1", decision="episode", duration_s=10.0)
    ep = run_episode(env, lambda t: a0 if t == 0 else rng.uniform(-1, 1, 4), seed=0)
    weights, e_ref = env.action_to_controls(a0)
    run = simulate("P1", weights=weights, e_ref_j=e_ref, duration_s=10.0)
    assert np.array_equal(np.array(ep["rec"]), run.records)
    assert {(i["w_k"], i["e_ref_j"]) for i in ep["info"]} == {(weights[0], e_ref)}


def test_step_decision_follows_every_action():
    env = SlipRunEnv("P1", duration_s=5.0)
    acts = [np.array([-0.4, 0.2, -0.4, -0.76]), np.array([0.0, 0.0, 0.0, -0.7])]
    ep = run_episode(env, lambda t: acts[t % 2], seed=0)
    assert [i["e_ref_j"] for i in ep["info"][:4]] == pytest.approx([936.0, 945.0, 936.0, 945.0], abs=1e-9)


def test_no_energy_action_uses_constructor_e_ref():
    env = SlipRunEnv("P2", energy_action=False, e_ref_j=930.0, duration_s=3.0)
    assert env.action_space.shape == (3,)
    ep = run_episode(env, np.zeros(3, dtype=np.float32), seed=0)
    run = simulate("P2", weights=(1.0, 1.0, 1.0), e_ref_j=930.0, duration_s=3.0)
    assert np.array_equal(np.array(ep["rec"]), run.records)


# --------------------------------------------------------------------------- determinism
def test_same_seed_same_actions_bit_identical():
    def actions(t):
        return np.random.default_rng(t).uniform(-1, 1, 4).astype(np.float32) * [0.5, 0.5, 0.5, 0.1] + [0, 0, 0, -0.75]

    runs = [run_episode(SlipRunEnv("P3", init_noise=0.8, duration_s=8.0), actions, seed=7) for _ in range(2)]
    assert np.array_equal(np.array(runs[0]["obs"]), np.array(runs[1]["obs"]))
    assert runs[0]["rew"] == runs[1]["rew"]
    other = run_episode(SlipRunEnv("P3", init_noise=0.8, duration_s=8.0), actions, seed=8)
    assert not np.array_equal(runs[0]["obs"][0], other["obs"][0])


def test_init_noise_within_documented_ranges():
    env = SlipRunEnv("P1", init_noise=1.0)
    p = env.participant
    for seed in range(20):
        env.reset(seed=seed)
        s = env.kernel_state
        assert abs(np.degrees(s[K.S_TH]) - p.theta0_deg) <= 2.0
        assert abs(s[K.S_VX] - p.vx0_mps) <= 0.1
        assert abs(s[K.S_Y] - p.y0_m) <= 0.02
    env0 = SlipRunEnv("P1")
    o1, _ = env0.reset(seed=1)
    o2, _ = env0.reset(seed=2)
    assert np.array_equal(o1, o2)  # no noise: Table 2 start whatever the seed


# --------------------------------------------------------------------------- action contract
def test_out_of_range_actions_are_clipped():
    big = run_episode(SlipRunEnv("P1", duration_s=3.0), np.array([5.0, -7.0, 1.5, -3.0]), seed=0)
    edge = run_episode(SlipRunEnv("P1", duration_s=3.0), np.array([1.0, -1.0, 1.0, -1.0]), seed=0)
    assert np.array_equal(np.array(big["obs"]), np.array(edge["obs"]))
    assert big["rew"] == edge["rew"]
    assert big["info"][0]["w_k"] == 2.0 and big["info"][0]["w_theta"] == 0.0
    assert big["info"][0]["e_ref_j"] == PARTICIPANTS["P1"].e_min_j


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_actions_raise(bad):
    env = SlipRunEnv("P1")
    env.reset(seed=0)
    a = np.zeros(4)
    a[2] = bad
    with pytest.raises(ValueError, match="finite"):
        env.step(a)


@pytest.mark.parametrize("bad", [np.zeros(3), np.zeros(5), "abc", [[0, 0], [0, 0], [0, 0]]])
def test_wrong_action_shape_raises(bad):
    env = SlipRunEnv("P1")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(bad)


@pytest.mark.parametrize("kwargs,name", [
    ({"decision": "sometimes"}, "decision"), ({"duration_s": 0.0}, "duration_s"),
    ({"duration_s": float("nan")}, "duration_s"), ({"w_stride": -1.0}, "w_stride"),
    ({"scale_stride_m": 0.0}, "scale_stride_m"), ({"term_clip": 0.0}, "term_clip"),
    ({"init_noise": 1.5}, "init_noise"), ({"target_stride_m": -0.8}, "target_stride_m"),
    ({"participant": "P9"}, "participant"), ({"render_mode": "window"}, "render_mode"),
    ({"fall_penalty": float("inf")}, "fall_penalty"), ({"e_ref_j": -5.0}, "e_ref_j"),
])
def test_bad_constructor_arguments_raise(kwargs, name):
    with pytest.raises(ValueError, match=name):
        SlipRunEnv(**kwargs)


def test_step_before_reset_raises():
    with pytest.raises(RuntimeError, match="reset"):
        SlipRunEnv("P1").step(np.zeros(4))


@pytest.mark.parametrize("shape", [(2, 2), (1, 4), (4, 1), (), (8,), (1, 1, 4)])
def test_action_must_have_exactly_the_space_shape(shape):
    """The issue's (2, 2) and (1, 4), and every other shape with or without 4 entries: a ValueError
    naming both shapes, before anything changes (the env steps on as if nothing was tried)."""
    env, twin = SlipRunEnv("P1", init_noise=0.5), SlipRunEnv("P1", init_noise=0.5)
    env.reset(seed=4)
    twin.reset(seed=4)
    a = np.array([0.1, -0.2, 0.3, -0.6])
    env.step(a)
    twin.step(a)
    state = env.kernel_state
    with pytest.raises(ValueError, match=rf"action must have shape \(4,\).*got shape {re.escape(str(shape))}"):
        env.step(np.zeros(shape))
    assert np.array_equal(env.kernel_state, state)
    assert np.array_equal(env.step(a)[0], twin.step(a)[0])


def test_action_shape_follows_the_action_space():
    env = SlipRunEnv("P1", energy_action=False)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(3,\).*got shape \(4,\)"):
        env.step(np.zeros(4))
    with pytest.raises(ValueError, match=r"shape \(3,\).*got shape \(1, 3\)"):
        env.action_to_controls(np.zeros((1, 3)))
    assert env.action_space.contains(np.zeros(3, np.float32))
    env.step(np.zeros(3))  # the exact shape steps


def test_action_lists_ints_and_float32_are_the_same_action():
    """Box.contains semantics: a list or tuple of numbers is an array of its shape; ints and float32
    are numbers (float64 is used at full precision)."""
    outs = []
    for a in ([0, 0, 0, -1], (0.0, 0.0, 0.0, -1.0), np.array([0, 0, 0, -1]), np.array([0, 0, 0, -1], np.float32)):
        env = SlipRunEnv("P1", duration_s=2.0)
        outs.append(run_episode(env, a, seed=0)["obs"])
    assert all(np.array_equal(np.array(o), np.array(outs[0])) for o in outs[1:])


@pytest.mark.parametrize("bad,match", [
    (["1", "2", "3", "4"], "dtype <U1"), (np.zeros(4, dtype=complex), "dtype complex128"),
    (np.array([0, 0, 0, None]), "dtype object"), ([[0, 0], [0]], "array of numbers"),
    (None, "shape"),
])
def test_non_numeric_actions_raise(bad, match):
    env = SlipRunEnv("P1")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=f"action.*{match}"):
        env.step(bad)


@pytest.mark.parametrize("seed", [1.5, -1, True, "3", [3], np.float64(2.0)])
def test_bad_seed_raises_before_anything_changes(seed):
    env, twin = SlipRunEnv("P1", init_noise=1.0), SlipRunEnv("P1", init_noise=1.0)
    for e in (env, twin):
        e.reset(seed=2)
        e.step(np.zeros(4))
    with pytest.raises(ValueError, match=r"^seed must be None or an integer >= 0, got "):
        env.reset(seed=seed)
    assert np.array_equal(env.step(np.zeros(4))[0], twin.step(np.zeros(4))[0])  # mid-episode, untouched
    assert np.array_equal(env.reset()[0], twin.reset()[0])  # the generator too


def test_numpy_integer_seed_is_the_python_int_seed():
    a, b = SlipRunEnv("P1", init_noise=1.0), SlipRunEnv("P1", init_noise=1.0)
    assert np.array_equal(a.reset(seed=np.int64(7))[0], b.reset(seed=7)[0])


@pytest.mark.parametrize("options,match", [
    ([("participant", "P2")], r"options must be None or a dict"),
    ({"speed": 3}, r"unknown reset option\(s\) \['speed'\]; allowed: participant, init_noise"),
    ({"reset_mask": np.ones(1, bool)}, r"unknown reset option"),
    ({"participant": "P9"}, r"options\['participant'\]: unknown participant 'P9'"),
    ({"participant": ["P2"]}, r"options\['participant'\]: unknown participant"),
    ({"init_noise": -0.1}, r"init_noise must be finite and in \[0, 1\]"),
    ({"init_noise": "half"}, r"init_noise must be a number in \[0, 1\]"),
    ({"participant": "P4", "init_noise": 2.0}, r"init_noise"),  # a good participant is not applied either
    ({"participant": "P4", "init_noise": 0.5, "x": 1}, r"unknown reset option"),
])
def test_bad_reset_options_raise_before_anything_changes(options, match):
    env, twin = SlipRunEnv("P1", init_noise=0.2), SlipRunEnv("P1", init_noise=0.2)
    for e in (env, twin):
        e.reset(seed=5)
        e.step(np.zeros(4))
    config, noise = env.config, env.get_state()[1]["init_noise"]
    with pytest.raises(ValueError, match=match):
        env.reset(seed=9, options=options)
    assert env.config is config and np.array_equal(env.get_state()[1]["init_noise"], noise)
    assert np.array_equal(env.step(np.zeros(4))[0], twin.step(np.zeros(4))[0])
    assert np.array_equal(env.reset()[0], twin.reset()[0])


def test_failed_first_reset_still_needs_a_reset():
    env = SlipRunEnv("P1")
    with pytest.raises(ValueError, match="participant"):
        env.reset(seed=0, options={"participant": "P9"})
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(4))


def test_step_after_truncation_raises_until_reset(table4_action):
    env = SlipRunEnv("P2", duration_s=1.0)
    ep = run_episode(env, table4_action(PARTICIPANTS["P2"]), seed=0)
    assert ep["end"] == (False, True)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(table4_action(PARTICIPANTS["P2"]))
    env.reset()
    assert env.step(table4_action(PARTICIPANTS["P2"]))[2:4] == (False, False)


# --------------------------------------------------------------------------- episode ends
def test_fall_terminates_with_reason_and_penalty():
    low = get_participant("P1", y0=0.9)  # apex below the touchdown height L0 cos(theta0) = 1.012 m
    env = SlipRunEnv(low, fall_penalty=50.0)
    env.reset(seed=0)
    obs, r, term, trunc, info = env.step(np.zeros(4))
    assert term is True and trunc is False
    assert info["fall_reason"] == "apex_below_touchdown"
    n_left = 60.0 * PARTICIPANTS["P1"].targets().cadence_hz
    assert r == pytest.approx(-(50.0 + 100.0 * 3 * n_left), rel=1e-12)
    assert info["reward_fall"] == r and info["status"] == 1
    assert env.observation_space.contains(obs)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(4))  # the episode is over


def test_fall_during_run_terminates():
    # extreme weights (w_k = w_f = 2, w_theta = 0) at E_ref = E_min: the apex sinks below the
    # touchdown height within a few steps
    env = SlipRunEnv("P1", duration_s=60.0)
    ep = run_episode(env, np.array([1.0, -1.0, 1.0, -1.0]), seed=0)
    assert ep["end"] == (True, False)
    assert ep["info"][-1]["fall_reason"] in slip_env.STATUS_NAMES[1:]
    assert ep["info"][-1]["apex_time_s"] == 0.0  # metrics of the failing step are 0
    assert all(np.isfinite(ep["rew"]))


def test_duration_truncates_like_simulate(table4_action):
    env = SlipRunEnv("P4", duration_s=2.0)
    ep = run_episode(env, table4_action(PARTICIPANTS["P4"]), seed=0)
    assert ep["end"] == (False, True)
    assert len(ep["rew"]) == simulate("P4", duration_s=2.0).summary.n_steps
    assert ep["obs"][-1][OBS_NAMES.index("time_frac")] == 1.0


# --------------------------------------------------------------------------- reward, obs, info
def test_reward_is_the_documented_equation():
    env = SlipRunEnv("P2", w_stride=2.0, w_cadence=0.5, w_speed=1.5, scale_stride_m=0.01, scale_cadence_hz=0.05,
                     scale_speed_mps=0.03, term_clip=40.0, duration_s=4.0)
    tgt = PARTICIPANTS["P2"].targets()
    ep = run_episode(env, np.array([0.1, -0.1, 0.3, -0.7]), seed=0)

    def q(e):
        return e * e / (1 + e * e / 40.0)

    for k, (r, info) in enumerate(zip(ep["rew"], ep["info"])):
        es = 0.0 if k == 0 else (info["stride_m"] - tgt.stride_m) / 0.01
        ec = 0.0 if k == 0 else (info["cadence_hz"] - tgt.cadence_hz) / 0.05
        ev = (info["speed_mps"] - 2.22) / 0.03
        expect = -(2.0 * q(es) + 0.5 * q(ec) + 1.5 * q(ev))
        assert r == pytest.approx(expect, rel=1e-12, abs=1e-12)
        assert r == pytest.approx(info["reward_stride"] + info["reward_cadence"] + info["reward_speed"], abs=1e-12)
    assert ep["info"][0]["stride_m"] == 0.0 and ep["info"][0]["reward_stride"] == 0.0
    assert ep["info"][1]["stride_m"] > 0.5


def test_reward_discriminates_millimetres():
    # the stride term of the default reward, measured through the env with the target moved
    def stride_term(err_m):
        run = simulate("P1", weights=(1.0, 1.0, 1.0), e_ref_j=936.0, duration_s=2.0)
        stride = run.column("stride_m")[1]
        env = SlipRunEnv("P1", e_ref_j=936.0, energy_action=False, duration_s=2.0, target_stride_m=stride - err_m)
        env.reset(seed=0)
        env.step(np.zeros(3))
        return env.step(np.zeros(3))[4]["reward_stride"]

    assert stride_term(0.002) < stride_term(0.001) < stride_term(0.0) == 0.0
    assert stride_term(0.002) - stride_term(0.001) < -0.1  # 2 mm vs 1 mm: 0.12 per step
    assert stride_term(0.10) < stride_term(0.05) < stride_term(0.02)  # still increasing at 10 cm


def test_targets_default_to_table5_and_can_be_overridden():
    env = SlipRunEnv("P3")
    assert (env.config.target_stride_m, env.config.target_cadence_hz) == (0.817, 2.71)
    env2 = SlipRunEnv("P3", target_stride_m=0.83, target_cadence_hz=2.6)
    assert (env2.config.target_stride_m, env2.config.target_cadence_hz) == (0.83, 2.6)


def test_observation_table_and_info_keys(table4_action):
    env = SlipRunEnv("P1")
    assert len(OBS_NAMES) == env.observation_space.shape[0] == 14
    assert np.all(np.isfinite(env.observation_space.low)) and np.all(np.isfinite(env.observation_space.high))
    for name in OBS_NAMES:
        assert name in SlipRunEnv.__doc__
    obs, _ = env.reset(seed=0)
    assert obs[:6].tolist() == [0.0] * 6  # no step yet
    p = env.participant
    assert obs[OBS_NAMES.index("k_rel")] == 1.0
    assert obs[OBS_NAMES.index("apex_height_m")] == np.float32(p.y0_m)
    obs, r, term, trunc, info = env.step(table4_action(p))
    assert set(INFO_KEYS) | {"status"} == set(info)
    assert obs[OBS_NAMES.index("stride_m")] == 0.0 and obs[OBS_NAMES.index("speed_mps")] > 2.0
    obs, r, term, trunc, info = env.step(table4_action(p))
    assert obs[OBS_NAMES.index("stride_m")] == np.float32(info["stride_m"])


def test_reset_options_switch_participant_and_noise():
    env = SlipRunEnv("P1", target_cadence_hz=2.7)
    obs, _ = env.reset(seed=0, options={"participant": "P4"})
    assert env.participant.name == "P4"
    assert env.config.target_stride_m == PARTICIPANTS["P4"].targets().stride_m  # follows P4
    assert env.config.target_cadence_hz == 2.7  # given to the constructor: kept
    assert obs[OBS_NAMES.index("apex_height_m")] == np.float32(PARTICIPANTS["P4"].y0_m)
    env.reset()
    assert env.participant.name == "P4"  # options persist
    o1, _ = env.reset(seed=3, options={"init_noise": 0.5})
    o2, _ = env.reset(seed=3)
    assert np.array_equal(o1, o2) and o1[OBS_NAMES.index("apex_height_m")] != np.float32(PARTICIPANTS["P4"].y0_m)
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"speed": 3})
    with pytest.raises(ValueError, match="init_noise"):
        env.reset(options={"init_noise": -0.1})


# --------------------------------------------------------------------------- render
def test_render_rgb_array(table4_action):
    env = gym.make(ENV_ID, render_mode="rgb_array", duration_s=5.0)
    env.reset(seed=0)
    for _ in range(5):
        env.step(table4_action(PARTICIPANTS["P1"]))
    img = env.render()
    assert img.shape == FRAME_SHAPE == (400, 600, 3) and img.dtype == np.uint8
    assert np.any(np.all(img == MASS, axis=-1))  # the mass is drawn
    assert len(np.unique(img.reshape(-1, 3), axis=0)) >= 5  # sky, ground, trace, leg, mass, feet
    with pytest.warns(UserWarning, match="render_mode"):
        assert SlipRunEnv("P1").render() is None  # no render mode: nothing, with a warning


# --------------------------------------------------------------------------- fuzz
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(decision=st.sampled_from(["step", "episode"]), **fuzz_strategies())
def test_fuzz_observations_and_rewards_stay_finite(p, noise, seed, decision, scale, special):
    env = SlipRunEnv(p, init_noise=noise, decision=decision, duration_s=10.0)
    check_fuzz_run(env, seed, scale, special, lambda r, term: np.isfinite(r))
