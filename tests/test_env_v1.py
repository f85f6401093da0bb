"""SlipRun-v1's contract: spaces, the action centre E*, the control lag, rewards in (0, 1], a fall
that ends the episode with reward 0, the added observations, and v0's guarantees kept (checkers,
determinism, vector equals single, fuzz); the out-of-the-box SB3 route builds and learns."""

from __future__ import annotations

from slip_env.env.registration import MAX_EPISODE_STEPS

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from conftest import check_fuzz_run, fuzz_strategies
from gymnasium.utils.env_checker import check_env as gym_check_env
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from slip_env import PARTICIPANTS, get_participant, simulate
from slip_env.env import SlipRunEnv, SlipRunV1Env, SlipRunV1VectorEnv
from slip_env.env.core import CONTROL_FILTER, E_REF_HALF_SPAN_J, OBS_NAMES_V1, OBS_SPEC_V1, STRIDE_OBS_COARSE_M
from slip_env.env.indices import C_REWARD
from slip_env.model.participants import G_MPS2
from slip_env.strategy import feasible_energy_j

V1 = "SlipRun-v1"
IDX = {n: i for i, n in enumerate(OBS_NAMES_V1)}


def episode(env, action, seed=0, max_steps=10_000):
    """(rewards, infos, terminated) of one episode under a constant action or a callable t -> action."""
    env.reset(seed=seed)
    rewards, infos = [], []
    for t in range(max_steps):
        _, r, term, trunc, info = env.step(action(t) if callable(action) else action)
        rewards.append(r)
        infos.append(info)
        if term or trunc:
            return np.array(rewards), infos, term
    raise AssertionError("episode did not end")


# --------------------------------------------------------------------------- registration, checkers, spaces
@pytest.mark.parametrize("decision,energy_action", [("step", True), ("step", False), ("episode", True)])
def test_checkers_pass_without_warnings(decision, energy_action):
    env = gym.make(V1, decision=decision, energy_action=energy_action)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(env.unwrapped)
        sb3_check_env(env.unwrapped)
        sb3_check_env(env)


def test_registered_beside_v0_with_the_documented_spaces():
    assert {"SlipRun-v0", V1} <= set(gym.registry)
    env = gym.make(V1, participant="P2")
    assert isinstance(env.unwrapped, SlipRunV1Env) and env.spec.max_episode_steps == MAX_EPISODE_STEPS
    assert env.observation_space.shape == (19,) and env.observation_space.dtype == np.float32
    assert env.action_space.shape == (4,) and np.all(env.action_space.low == -1) and np.all(env.action_space.high == 1)
    assert np.array_equal(env.observation_space.low, np.array([f[2] for f in OBS_SPEC_V1], dtype=np.float32))
    assert np.array_equal(env.observation_space.high, np.array([f[3] for f in OBS_SPEC_V1], dtype=np.float32))
    assert gym.make(V1, energy_action=False).action_space.shape == (3,)
    # v0 is unchanged: its 14 observations are v1's first 14
    v0 = gym.make("SlipRun-v0", participant="P2")
    assert v0.observation_space.shape == (14,)
    assert np.array_equal(v0.observation_space.low, env.observation_space.low[:14])
    vec = gym.make_vec(V1, num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(vec, SlipRunV1VectorEnv) and vec.single_observation_space.shape == (19,)


# --------------------------------------------------------------------------- the action centre
def test_feasible_energy_is_the_documented_physics():
    """E* = m v^2/2 + m g (L0 cos(theta) + g t_f^2 / 8) with t_f = stride / v - 2 L0 sin(theta) / v
    and theta the steady landing angle, recomputed here for a made-up runner."""
    p = get_participant("P1").replace(m=71.0, L0=0.93, K_theta=0.05, theta0=20.0, vx0=2.0)
    theta = math.radians(20.0) + 0.05 * (2.22 - 2.0)
    stride = 0.85
    t_f = stride / 2.22 - 2 * 0.93 * math.sin(theta) / 2.22
    want = 0.5 * 71.0 * 2.22**2 + 71.0 * G_MPS2 * (0.93 * math.cos(theta) + G_MPS2 * t_f**2 / 8)
    assert feasible_energy_j(p, stride) == pytest.approx(want, rel=1e-12)
    assert feasible_energy_j(p, 0.9) > feasible_energy_j(p, 0.85)  # a longer stride needs more energy


@pytest.mark.parametrize("name", list(PARTICIPANTS))
def test_neutral_action_runs_weights_one_at_the_estimate(name):
    """Action 0 = weights 1 and E_ref = E*, from the first step (the controls start there), so the
    episode is simulate()'s run of that strategy; it runs near the target (within 4 cm)."""
    p = get_participant(name)
    e_star = feasible_energy_j(p, p.targets().stride_m)
    env = SlipRunV1Env(name)
    records = []
    rewards, infos, fell = episode(env, lambda t: records.append(env.last_record) or np.zeros(4, dtype=np.float32))
    records = records[1:] + [env.last_record]  # (each appended before its own step)
    assert not fell
    assert all(i["e_ref_j"] == pytest.approx(e_star, abs=1e-9) for i in infos)
    assert all(i["w_k"] == i["w_theta"] == i["w_f"] == 1.0 for i in infos)
    ref = simulate(name, weights=(1.0, 1.0, 1.0), e_ref_j=e_star)
    assert np.array_equal(np.array(records), ref.records)
    assert abs(ref.summary.stride_m - p.targets().stride_m) < 0.04


def test_energy_action_spans_the_documented_range():
    env = SlipRunV1Env("P3", control_filter=1.0)
    p = get_participant("P3")
    e_star = feasible_energy_j(p, p.targets().stride_m)
    env.reset(seed=0)
    for a3 in (-1.0, -0.5, 0.25, 1.0):
        _, _, _, _, info = env.step(np.array([0.0, 0.0, 0.0, a3], dtype=np.float32))
        assert info["e_ref_j"] == pytest.approx(e_star + E_REF_HALF_SPAN_J * a3, abs=1e-9)
    _, _, _, _, info = env.step(np.array([-1.0, 0.5, 1.0, 0.0], dtype=np.float32))
    assert (info["w_k"], info["w_theta"], info["w_f"]) == pytest.approx((0.0, 1.5, 2.0))


def test_controls_follow_the_action_with_the_documented_lag():
    """u_k = u_0 + (goal - u_0)(1 - (1 - f)^k) in step mode; the episode decision holds the first
    action at once (no lag); control_filter=1 applies each action at once."""
    p = get_participant("P3")
    e_star = feasible_energy_j(p, p.targets().stride_m)
    a = np.array([0.4, -0.2, 0.0, 1.0], dtype=np.float32)
    env = SlipRunV1Env("P3")
    env.reset(seed=0)
    f = CONTROL_FILTER
    for k in range(1, 8):
        _, _, _, _, info = env.step(a)
        frac = 1.0 - (1.0 - f) ** k
        assert info["e_ref_j"] == pytest.approx(e_star + E_REF_HALF_SPAN_J * frac, abs=1e-9)
        assert info["w_k"] == pytest.approx(1.0 + float(a[0]) * frac, abs=1e-12)
        assert info["w_theta"] == pytest.approx(1.0 + float(a[1]) * frac, abs=1e-12)
    held = SlipRunV1Env("P3", decision="episode")
    held.reset(seed=0)
    assert held.step(a)[4]["e_ref_j"] == pytest.approx(e_star + E_REF_HALF_SPAN_J, abs=1e-9)
    with pytest.raises(ValueError, match=r"control_filter must be finite and in \(0, 1\]"):
        SlipRunV1Env("P3", control_filter=0.0)


# --------------------------------------------------------------------------- rewards and falls
def test_reward_is_the_documented_closeness_mean_in_0_1():
    env = SlipRunV1Env("P1", w_speed=0.5)
    rng = np.random.default_rng(3)
    rewards, infos, _ = episode(env, lambda t: rng.uniform(-1, 1, 4).astype(np.float32))
    t = get_participant("P1").targets()
    for r, i in zip(rewards, infos):
        if i["status"] != 0:
            continue
        es = (i["stride_m"] - t.stride_m) / 0.005 if i["cadence_hz"] > 0 else 0.0
        ec = (i["cadence_hz"] - t.cadence_hz) / 0.02 if i["cadence_hz"] > 0 else 0.0
        ev = (i["speed_mps"] - 2.22) / 0.02
        c = [1 / (1 + abs(e)) for e in (es, ec, ev)]
        assert r == pytest.approx((c[0] + c[1] + 0.5 * c[2]) / 2.5, rel=1e-9, abs=1e-12)
        shares = (c[0] / 2.5, c[1] / 2.5, 0.5 * c[2] / 2.5)  # each term's share, summing to the reward
        assert (i["reward_stride"], i["reward_cadence"], i["reward_speed"]) == pytest.approx(shares, rel=1e-9)
        assert i["reward_stride"] + i["reward_cadence"] + i["reward_speed"] == pytest.approx(r, rel=1e-12)
        assert 0.0 < r <= 1.0
    ok = np.array([i["status"] == 0 for i in infos])
    assert ok.sum() > 10 and 0.0 < rewards[ok].min() and rewards.max() <= 1.0
    assert np.all(rewards[~ok] == 0.0)  # a fall (if any) pays nothing


def test_reward_has_a_slope_at_every_stride_error():
    """No flattening above 10 cm: the stride term halves as a large error doubles."""
    stride = simulate("P3", weights=(1, 1, 1), e_ref_j=805.7).summary.stride_m
    terms = []
    for offset in (0.0, 0.002, 0.01, 0.1, 0.2, 0.4):  # the same run (E_ref fixed), targets further off
        env = SlipRunV1Env("P3", energy_action=False, e_ref_j=805.7, target_stride_m=stride + offset)
        _, infos, _ = episode(env, np.zeros(3, dtype=np.float32))
        terms.append(np.mean([i["reward_stride"] for i in infos[-40:]]))
    assert all(a > b for a, b in zip(terms, terms[1:]))  # strictly decreasing in the error
    assert terms[-1] / terms[-2] == pytest.approx(0.5, abs=0.05) and terms[-2] / terms[-3] == pytest.approx(0.5, abs=0.05)


def test_fall_ends_the_episode_with_reward_zero_and_never_pays():
    env = SlipRunV1Env("P1", control_filter=1.0)
    rewards, infos, fell = episode(env, np.array([0.0, -1.0, 0.0, -1.0], dtype=np.float32))  # w_theta 0, E* - 40 J
    assert fell and infos[-1]["status"] != 0 and "fall_reason" in infos[-1]
    assert rewards[-1] == 0.0 and infos[-1]["reward_fall"] == 0.0
    assert np.all(rewards[:-1] > 0.0)
    survived, _, fell2 = episode(SlipRunV1Env("P1"), np.zeros(4, dtype=np.float32))
    assert not fell2 and survived.sum() > rewards.sum()


# --------------------------------------------------------------------------- observations
def test_observation_holds_the_controls_in_effect_and_a_coarse_stride_error():
    p = get_participant("P4")
    e_star = feasible_energy_j(p, p.targets().stride_m)
    env = SlipRunV1Env("P4")
    obs, _ = env.reset(seed=0)
    assert np.all(obs[[IDX["w_k_in_effect"], IDX["w_theta_in_effect"], IDX["w_f_in_effect"],
                       IDX["e_ref_in_effect"]]] == 0.0)
    rng = np.random.default_rng(1)
    for _ in range(30):
        obs, _, term, trunc, info = env.step(rng.uniform(-0.5, 0.5, 4).astype(np.float32))
        assert obs[IDX["w_k_in_effect"]] == pytest.approx(info["w_k"] - 1.0, abs=1e-6)
        assert obs[IDX["w_f_in_effect"]] == pytest.approx(info["w_f"] - 1.0, abs=1e-6)
        assert obs[IDX["e_ref_in_effect"]] == pytest.approx((info["e_ref_j"] - e_star) / E_REF_HALF_SPAN_J, abs=1e-6)
        if info["cadence_hz"] > 0:
            want = (info["stride_m"] - p.targets().stride_m) / STRIDE_OBS_COARSE_M
            assert obs[IDX["stride_error_coarse"]] == pytest.approx(np.clip(want, -10, 10), abs=1e-6)
        assert not (term or trunc)


# --------------------------------------------------------------------------- v0's guarantees, kept
def test_same_seed_same_actions_bit_identical():
    runs = []
    for _ in range(2):
        env = SlipRunV1Env("P2", init_noise=0.7)
        rng = np.random.default_rng(5)
        r, infos, _ = episode(env, lambda t: rng.uniform(-1, 1, 4).astype(np.float32), seed=9)
        runs.append((r, [i["stride_m"] for i in infos]))
    assert np.array_equal(runs[0][0], runs[1][0]) and runs[0][1] == runs[1][1]


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_vector_equals_sync_vector_of_single_envs(mode):
    kw = dict(init_noise=0.6, duration_s=4.0, participant="P3")
    sync = gym.make_vec(V1, num_envs=4, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode}, **kw)
    vec = gym.make_vec(V1, num_envs=4, vectorization_mode="vector_entry_point", autoreset_mode=mode, **kw)
    for x, y in zip(sync.reset(seed=11), vec.reset(seed=11)):
        assert data_equivalence(x, y, exact=True)
    rng = np.random.default_rng(0)
    n_term = n_trunc = 0
    for t in range(80):
        a = rng.uniform(-1.0, 1.0, size=(4, 4)).astype(np.float32)
        a[:, 1] = np.where(rng.random(4) < 0.3, -1.0, a[:, 1])  # w_theta = 0 sometimes: falls
        ref, got = sync.step(a), vec.step(a)
        for x, y in zip(ref, got):
            assert data_equivalence(x, y, exact=True), t
        n_term += int(ref[2].sum())
        n_trunc += int(ref[3].sum())
    assert n_term > 0 and n_trunc > 0


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(lag=st.sampled_from([0.05, 0.25, 1.0]), **fuzz_strategies())
def test_fuzz_observations_and_rewards_stay_finite_and_bounded(p, noise, seed, lag, scale, special):
    env = SlipRunV1Env(p, init_noise=noise, control_filter=lag, duration_s=10.0)
    check_fuzz_run(env, seed, scale, special, lambda r, term: (0.0 < r <= 1.0) or (term and r == 0.0))


def test_unknown_and_bad_arguments_name_the_parameter():
    with pytest.raises(ValueError, match="unknown SlipRun-v1 argument"):
        SlipRunV1Env("P1", term_clip=1e6)  # v0's clip is not a v1 argument: v1 has no penalty
    with pytest.raises(ValueError, match="e_ref_half_span_j"):
        SlipRunV1Env("P1", e_ref_half_span_j=-1.0)
    with pytest.raises(ValueError, match="unknown SlipRun-v0 argument"):
        SlipRunEnv("P1", control_filter=0.5)  # v0 is unchanged: no lag argument


# --------------------------------------------------------------------------- the out-of-the-box route
def test_sb3_defaults_build_and_learn_through_make_vec_env():
    """The issue's plain route: PPO("MlpPolicy", make_vec_env("SlipRun-v1", ...)) with SB3's defaults."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    torch.set_num_threads(1)
    venv = make_vec_env(V1, n_envs=2, env_kwargs={"participant": "P3"}, seed=0)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, seed=0, device="cpu")
    model.learn(256)
    act, _ = model.predict(venv.reset(), deterministic=True)
    assert act.shape == (2, 4) and np.all(np.isfinite(act))


# --------------------------------------------------------------------------- input contract (as v0's)
@pytest.mark.parametrize("energy_action,shape", [(True, (1, 4)), (True, (2, 2)), (True, (3,)), (False, (4,)),
                                                  (False, (1, 3))])
def test_single_action_must_have_exactly_the_space_shape(energy_action, shape):
    env = SlipRunV1Env("P3", energy_action=energy_action)
    env.reset(seed=0)
    dim = 4 if energy_action else 3
    with pytest.raises(ValueError, match=rf"action must have shape \({dim},\)"):
        env.step(np.zeros(shape))
    assert env.step(np.zeros(dim))[2:4] == (False, False)


@pytest.mark.parametrize("shape", [(16,), (4, 4, 1), (4, 3), (1, 4)])
def test_vector_action_must_have_exactly_num_envs_by_dim(shape):
    vec = SlipRunV1VectorEnv(4)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions must have shape \(4, 4\)"):
        vec.step(np.zeros(shape))
    vec.step(np.zeros((4, 4)))


def test_failed_resets_change_nothing():
    """v1's E* follows the participant: a half-applied reset would mix it with the old rows."""
    vec, twin = SlipRunV1VectorEnv(4, init_noise=0.5), SlipRunV1VectorEnv(4, init_noise=0.5)
    single, single_twin = SlipRunV1Env("P1", init_noise=0.5), SlipRunV1Env("P1", init_noise=0.5)
    a = np.zeros((4, 4))
    for v in (vec, twin):
        v.reset(seed=1)
        v.step(a)
    for e in (single, single_twin):
        e.reset(seed=1)
        e.step(a[0])
    cfgs = vec._batch.cfgs.copy()
    with pytest.raises(ValueError, match=r"options\['participant'\]\[3\]: unknown participant"):
        vec.reset(seed=2, options={"participant": ["P4", "P4", "P4", "P0"]})
    with pytest.raises(ValueError, match=r"^seed must be"):
        vec.reset(seed=2.0, options={"participant": "P4"})
    with pytest.raises(ValueError, match=r"init_noise"):
        single.reset(seed=2, options={"participant": "P4", "init_noise": 1.1})
    assert np.array_equal(vec._batch.cfgs, cfgs) and single.participant.name == "P1"
    for _ in range(4):
        assert np.array_equal(vec.step(a)[0], twin.step(a)[0])
        out, ref = single.step(a[0]), single_twin.step(a[0])
        assert np.array_equal(out[0], ref[0]) and out[1:4] == ref[1:4]
        if out[2] or out[3]:  # the episode ended: the next resets draw from the same generator
            assert np.array_equal(single.reset()[0], single_twin.reset()[0])


def test_each_version_is_one_object_chosen_at_construction():
    """SlipRun-v0 and SlipRun-v1 are each one EnvVersion (settings, reward, observation length,
    action rule); the envs, Gymnasium's ids and their entry points are read from it."""
    from slip_env.env.registration import ENTRY_POINTS
    from slip_env.env.versions import VERSIONS, env_version

    assert sorted(VERSIONS) == [0, 1]
    for n, v in VERSIONS.items():
        assert v.number == n and ENTRY_POINTS[v.env_id] == v.entry_points and v.env_id in gym.registry
    env0, env1 = SlipRunEnv("P2"), SlipRunV1Env("P2", e_ref_half_span_j=25.0, control_filter=0.5)
    for env, v in ((env0, VERSIONS[0]), (env1, VERSIONS[1])):
        cfg = env.config
        assert env.observation_space.shape == (v.obs_dim(cfg.amplitude_on),)
        assert type(cfg.settings) is v.settings and type(cfg.reward) is v.reward
        rule = v.rule(cfg.participant, cfg.settings, cfg.reward, cfg.target_stride_m)
        assert (cfg.e_ref_low_j, cfg.e_ref_span_j, cfg.control_filter) == (
            rule.e_ref_low_j, rule.e_ref_span_j, rule.control_filter)
    assert env1.config.e_ref_span_j == 50.0 and env1.config.control_filter == 0.5
    assert env0.config.e_ref_low_j == get_participant("P2").e_min_j and env0.config.control_filter == 1.0
    with pytest.raises(ValueError, match=r"version must be one of 0, 1, got 2$"):
        env_version(2)


def test_a_new_version_is_one_object_and_one_registry_entry(monkeypatch):
    """A toy SlipRun-v2, defined in this test alone: v1's settings and closeness reward with a
    narrower E_ref range (E* +- 10 J), made known by one entry in VERSIONS; its env runs through the
    same batch and compiled step."""
    import dataclasses

    from slip_env.env import versions
    from slip_env.env.v1 import V1
    from slip_env.env.version import REWARD_CLOSENESS, EnvVersion

    def rule(p, settings, reward, stride_m):
        r = V1.rule(p, settings, reward, stride_m)
        return dataclasses.replace(r, e_ref_low_j=r.default_e_ref_j - 10.0, e_ref_span_j=20.0)

    v2 = EnvVersion(2, "SlipRun-v2", V1.settings, V1.reward, ("", ""), V1.obs_dims, REWARD_CLOSENESS, rule)
    monkeypatch.setitem(versions.VERSIONS, 2, v2)

    class SlipRunV2Env(SlipRunV1Env):
        version = 2

    env = SlipRunV2Env("P1", control_filter=1.0)
    with pytest.raises(ValueError, match="unknown SlipRun-v2 argument"):
        SlipRunV2Env("P1", term_clip=1.0)
    env.reset(seed=0)
    low = env.action_to_controls(np.array([0.0, 0.0, 0.0, -1.0]))[1]
    high = env.action_to_controls(np.array([0.0, 0.0, 0.0, 1.0]))[1]
    assert (low, high) == pytest.approx((env.config.e_ref_j - 10.0, env.config.e_ref_j + 10.0), abs=1e-9)
    assert env.observation_space.shape == (v2.obs_dim(),) and env.config.cfg()[C_REWARD] == REWARD_CLOSENESS
    obs, r, term, trunc, info = env.step(np.zeros(4))
    assert env.observation_space.contains(obs) and (0.0 < r <= 1.0 or (term and r == 0.0))
