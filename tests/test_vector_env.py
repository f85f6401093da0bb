"""SlipRunVectorEnv and the SB3 adapter: make_vec, exact equality with N single envs (through
Gymnasium's SyncVectorEnv, both autoreset modes), per-row participants, reset masks, and the
Stable-Baselines3 VecEnv (PPO, terminal observations, SubprocVecEnv workers)."""

from __future__ import annotations

import re
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode

import slip_env  # noqa: F401  (registers SlipRun-v0)
from slip_env.env import SlipRunEnv
from slip_env.env import SlipRunVectorEnv


def random_actions(rng, n, dim=4):
    """Mostly sensible actions (E_ref near E_min + 30..75 J) with some extremes that make falls."""
    a = rng.uniform(-1.3, 1.3, size=(n, dim)).astype(np.float32)
    if dim == 4:
        a[:, 3] = rng.uniform(-0.8, -0.5, size=n)
    return a


def test_make_vec_vector_entry_point():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # Gymnasium's own notice that a newer version (SlipRun-v1) is registered is expected
        warnings.filterwarnings("ignore", message=".*SlipRun-v0 is out of date", category=DeprecationWarning)
        venv = gym.make_vec("SlipRun-v0", num_envs=5, vectorization_mode="vector_entry_point", participant="P2")
        venv_default = gym.make_vec("SlipRun-v0", num_envs=2)  # vector entry point is the default
    assert isinstance(venv, SlipRunVectorEnv) and isinstance(venv_default, SlipRunVectorEnv)
    assert venv.num_envs == 5 and venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert venv.single_observation_space.shape == (14,) and venv.observation_space.shape == (5, 14)
    assert venv.single_action_space.shape == (4,) and venv.action_space.shape == (5, 4)
    obs, info = venv.reset(seed=0)
    assert obs.shape == (5, 14) and obs.dtype == np.float32 and info == {}
    assert all(c.participant.name == "P2" for c in venv.configs)


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@pytest.mark.parametrize("decision", ["step", "episode"])
def test_vector_equals_sync_vector_of_single_envs(mode, decision):
    """Observations, rewards, flags and the whole info dict equal Gymnasium's SyncVectorEnv over
    single SlipRunEnvs, step by step, through falls, truncations and autoresets."""
    kw = dict(init_noise=0.6, duration_s=4.0, participant="P3", decision=decision)
    sync = gym.make_vec("SlipRun-v0", num_envs=4, vectorization_mode="sync",
                        vector_kwargs={"autoreset_mode": mode}, **kw)
    vec = gym.make_vec("SlipRun-v0", num_envs=4, vectorization_mode="vector_entry_point", autoreset_mode=mode, **kw)
    for x, y in zip(sync.reset(seed=11), vec.reset(seed=11)):
        assert data_equivalence(x, y, exact=True)
    rng = np.random.default_rng(0)
    n_term = n_trunc = 0
    for t in range(80):
        a = random_actions(rng, 4)
        ref, got = sync.step(a), vec.step(a)
        for x, y in zip(ref, got):
            assert data_equivalence(x, y, exact=True), t
        n_term += int(ref[2].sum())
        n_trunc += int(ref[3].sum())
    assert n_term > 0 and n_trunc > 0  # both kinds of episode end were exercised


def test_per_row_participants_equal_single_envs():
    names = ["P1", "P2", "P3", "P4", "P2"]
    vec = SlipRunVectorEnv(len(names), participant=names, init_noise=[0.0, 0.3, 0.0, 1.0, 0.5], duration_s=3.0)
    singles = [SlipRunEnv(n, init_noise=s, duration_s=3.0) for n, s in zip(names, [0.0, 0.3, 0.0, 1.0, 0.5])]
    obs, _ = vec.reset(seed=100)
    for i, e in enumerate(singles):
        o, _ = e.reset(seed=100 + i)
        assert np.array_equal(o, obs[i])
    rng = np.random.default_rng(5)
    done = np.zeros(len(names), dtype=bool)
    for _ in range(12):
        a = random_actions(rng, len(names)) * 0.3 + np.array([0, 0, 0, -0.5], np.float32)
        obs, rew, term, trunc, info = vec.step(a)
        for i, e in enumerate(singles):
            if done[i]:
                continue
            o, r, te, tr, inf = e.step(a[i])
            assert np.array_equal(o, obs[i]) and r == rew[i] and (te, tr) == (term[i], trunc[i])
            assert inf["stride_m"] == info["stride_m"][i]
            done[i] = te or tr


def test_reset_mask_and_disabled_mode():
    vec = SlipRunVectorEnv(3, duration_s=1.0, autoreset_mode="Disabled")
    vec.reset(seed=0)
    a = np.tile(np.array([-0.4, 0.2, -0.4, -0.76], np.float32), (3, 1))
    ended = np.zeros(3, dtype=bool)
    while not ended.any():
        _, _, term, trunc, _ = vec.step(a)
        ended = term | trunc
    with pytest.raises(RuntimeError, match="reset_mask"):
        vec.step(a)
    before = vec.kernel_states
    obs, _ = vec.reset(options={"reset_mask": np.array([True, False, False]), "participant": "P4"})
    after = vec.kernel_states
    assert after[0, 0] == 0.0 and np.array_equal(before[1:], after[1:])  # only row 0 reset
    assert [c.participant.name for c in vec.configs] == ["P4", "P1", "P1"]
    with pytest.raises(ValueError, match="reset_mask"):
        vec.reset(options={"reset_mask": np.zeros(3, dtype=bool)})
    with pytest.raises(ValueError, match="reset_mask"):
        vec.reset(options={"reset_mask": [True, False, True]})


def test_vector_bad_input():
    with pytest.raises(ValueError, match="num_envs"):
        SlipRunVectorEnv(0)
    with pytest.raises(ValueError, match="participant"):
        SlipRunVectorEnv(3, participant=["P1", "P2"])
    with pytest.raises(ValueError, match="autoreset_mode"):
        SlipRunVectorEnv(2, autoreset_mode="sometimes")
    vec = SlipRunVectorEnv(2)
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        vec.step(np.array([[0, 0, 0, 0], [0, np.nan, 0, 0]], np.float32))
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.zeros((3, 4)))


def stepped_twins(n=8, seed=3, **kw):
    """Two equal vector envs, reset with ``seed`` and stepped twice (init_noise 1: autoresets and
    resets draw from the rows' generators, so a changed generator shows)."""
    kw = {"init_noise": 1.0, "duration_s": 1.0, **kw}
    a, b = SlipRunVectorEnv(n, **kw), SlipRunVectorEnv(n, **kw)
    acts = np.tile(np.array([-0.4, 0.2, -0.4, -0.76], np.float32), (n, 1))
    for v in (a, b):
        v.reset(seed=seed)
        v.step(acts)
        v.step(acts)
    return a, b, acts


def assert_twins_stay_equal(a, b, acts, steps=6):
    """Both envs give identical observations and rewards from here on, through autoresets and a reset."""
    assert [c.participant.name for c in a.configs] == [c.participant.name for c in b.configs]
    assert np.array_equal(a._batch.init_noise, b._batch.init_noise)
    assert np.array_equal(a.kernel_states, b.kernel_states)
    for _ in range(steps):
        oa, ra, *_ = a.step(acts)
        ob, rb, *_ = b.step(acts)
        assert np.array_equal(oa, ob) and np.array_equal(ra, rb)
    assert np.array_equal(a.reset()[0], b.reset()[0])


@pytest.mark.parametrize("shape", [(4, 64), (256,), (2, 64, 2), (4,), (1, 4), (65, 4), (64, 3), (64, 4, 1)])
def test_vector_actions_must_have_exactly_num_envs_by_action_dim(shape):
    """The issue's (4, 64), (256,) and (2, 64, 2) for N=64, and their kin: a ValueError naming both
    shapes; nothing is stepped (the env goes on exactly as its twin)."""
    a, b, acts = stepped_twins(64)
    with pytest.raises(ValueError, match=rf"actions must have shape \(64, 4\).*got shape {re.escape(str(shape))}"):
        a.step(np.zeros(shape, np.float32))
    with pytest.raises(ValueError, match=r"actions must have shape \(64, 4\)"):
        a.step_arrays(np.zeros(shape))
    with pytest.raises(ValueError, match=r"actions must have shape \(64, 4\)"):
        a.action_to_controls(np.zeros(shape))
    assert_twins_stay_equal(a, b, acts)


def test_vector_action_shape_of_one_row_and_without_energy_action():
    one = SlipRunVectorEnv(1)
    one.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(1, 4\).*got shape \(4,\)"):
        one.step(np.zeros(4))
    one.step(np.zeros((1, 4)))
    three = SlipRunVectorEnv(2, energy_action=False)
    three.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2, 3\).*got shape \(2, 4\)"):
        three.step(np.zeros((2, 4)))
    obs_list = three.step([[0, 0, 0], [0.1, 0, 0]])[0]  # nested lists of numbers are an array of their shape
    assert obs_list.shape == (2, 14)
    with pytest.raises(ValueError, match="dtype <U1"):
        three.step([["0", "0", "0"], ["0", "0", "0"]])


@pytest.mark.parametrize("options,match", [
    ({"participant": ["P2", "P2", "P2", "P2", "P9", "P2", "P2", "P2"]},
     r"^options\['participant'\]\[4\]: unknown participant 'P9'"),  # the case
    ({"participant": "P9"}, r"^options\['participant'\]: unknown participant 'P9'"),
    ({"participant": ["P2"] * 3}, r"options\['participant'\] must be one value or a list of num_envs=8 values, got 3"),
    ({"participant": ["P2"] * 9}, r"got 9 values"),
    ({"participant": "P4", "init_noise": [0.1] * 7 + [1.5]}, r"^options\['init_noise'\]\[7\]: init_noise must be"),
    ({"init_noise": [0.1] * 7}, r"options\['init_noise'\] must be one value or a list of num_envs=8"),
    ({"init_noise": -1.0}, r"^options\['init_noise'\]: init_noise must be"),
    ({"participant": "P4", "speed": 3}, r"unknown reset option\(s\) \['speed'\]; allowed: participant, init_noise, "
                                        r"reset_mask"),
    ([("participant", "P4")], r"options must be None or a dict"),
    ({"participant": "P4", "reset_mask": np.ones(3, bool)}, r"reset_mask.*shape \(8,\)"),
    ({"participant": "P4", "reset_mask": np.zeros(8, bool)}, r"reset_mask.*at least one row"),
    # a per-row list is checked in every entry, also those of rows the mask does not reset
    ({"participant": ["P4"] * 7 + ["P9"], "reset_mask": np.eye(8, dtype=bool)[0]}, r"\['participant'\]\[7\]"),
])
def test_failed_vector_reset_changes_nothing(options, match):
    """Validate everything, then apply: a failing reset leaves configs, noise, states and the rows'
    generators as they were (the issue: rows 0-3 were already changed)."""
    a, b, acts = stepped_twins(8)
    with pytest.raises(ValueError, match=match):
        a.reset(seed=11, options=options)
    assert_twins_stay_equal(a, b, acts)


@pytest.mark.parametrize("seed", [1.5, -1, True, "ab", [0, 1], [0, 1, 2, 3], [0, 1.5, 2], [0, -1, 2], {0: 1},
                                  np.zeros((3, 1), int)])
def test_vector_bad_seed_is_a_one_line_value_error(seed):
    a, b, acts = stepped_twins(3)
    with pytest.raises(ValueError, match=r"^seed must be None or an integer >= 0, or a list of num_envs=3 "
                                         r"entries each None or an integer >= 0; got [^\n]*$"):
        a.reset(seed=seed)
    assert_twins_stay_equal(a, b, acts)


def test_vector_seeds_gymnasium_allows():
    """None, an int s (rows s + i), numpy's integers, and one entry per row (int or None, a list, a
    tuple or an integer array) as SyncVectorEnv reads them."""
    ref = SlipRunVectorEnv(3, init_noise=1.0).reset(seed=5)[0]
    for seed in (np.int64(5), [5, 6, 7], (5, 6, 7), np.array([5, 6, 7])):
        assert np.array_equal(SlipRunVectorEnv(3, init_noise=1.0).reset(seed=seed)[0], ref)
    mixed = SlipRunVectorEnv(3, init_noise=1.0).reset(seed=[5, None, 7])[0]
    assert np.array_equal(mixed[[0, 2]], ref[[0, 2]])
    single = SlipRunEnv("P1", init_noise=1.0).reset(seed=6)[0]
    assert np.array_equal(ref[1], single)


def test_vector_per_row_options_as_arrays_and_lists():
    vec = SlipRunVectorEnv(3)
    vec.reset(seed=0, options={"init_noise": np.array([0.0, 0.5, 1.0]), "participant": ("P1", "P2", "P3")})
    assert vec._batch.init_noise.tolist() == [0.0, 0.5, 1.0]
    assert [c.participant.name for c in vec.configs] == ["P1", "P2", "P3"]
    vec.reset(options={"participant": ["P4", "P4", "P4"], "reset_mask": np.array([False, True, False])})
    assert [c.participant.name for c in vec.configs] == ["P1", "P4", "P3"]  # only the masked row takes its entry


def test_vector_render_mode_and_step_before_reset():
    with pytest.raises(ValueError, match=r"render_mode must be None or one of 'rgb_array', got 'human'"):
        SlipRunVectorEnv(2, render_mode="human")
    vec = SlipRunVectorEnv(2)
    with pytest.raises(RuntimeError, match=r"reset\(\) before step\(\)"):
        vec.step(np.zeros((2, 4)))
    with pytest.raises(ValueError, match="participant"):
        vec.reset(seed=0, options={"participant": "P9"})
    with pytest.raises(RuntimeError, match="reset"):  # a failed first reset is no reset
        vec.step(np.zeros((2, 4)))


def test_vector_render_frames():
    vec = SlipRunVectorEnv(2, render_mode="rgb_array")
    vec.reset(seed=0)
    vec.step(np.zeros((2, 4)))
    frames = vec.render()
    assert len(frames) == 2 and all(f.shape == (400, 600, 3) and f.dtype == np.uint8 for f in frames)


# --------------------------------------------------------------------------- SB3 adapter
def test_sb3_adapter_matches_vector_env_and_marks_episode_ends():
    from agents.vec_env import SlipRunSB3VecEnv

    venv = SlipRunSB3VecEnv(num_envs=3, participant="P1", duration_s=2.0)
    ref = SlipRunVectorEnv(3, participant="P1", duration_s=2.0, autoreset_mode=AutoresetMode.SAME_STEP)
    venv.seed(21)
    obs = venv.reset()
    robs, _ = ref.reset(seed=21)
    assert np.array_equal(obs, robs)
    rng = np.random.default_rng(2)
    seen_trunc = seen_term = False
    for _ in range(30):
        a = random_actions(rng, 3)
        obs, rew, dones, infos = venv.step(a)
        robs, rrew, rterm, rtrunc, rinfo = ref.step(a)
        assert np.array_equal(obs, robs) and np.array_equal(rew, rrew.astype(np.float32))
        assert np.array_equal(dones, rterm | rtrunc) and rew.dtype == np.float32
        for i in np.flatnonzero(dones):
            assert np.array_equal(infos[i]["terminal_observation"], rinfo["final_obs"][i])
            assert infos[i]["TimeLimit.truncated"] == (bool(rtrunc[i]) and not rterm[i])
            seen_trunc |= infos[i]["TimeLimit.truncated"]
            seen_term |= "fall_reason" in infos[i]
        for i in np.flatnonzero(~dones):
            assert "terminal_observation" not in infos[i] and infos[i]["TimeLimit.truncated"] is False
    assert seen_trunc and seen_term
    assert venv.get_attr("render_mode") == [None] * 3
    assert [p.name for p in venv.get_attr("participant")] == ["P1"] * 3
    assert venv.env_is_wrapped(gym.Wrapper) == [False] * 3
    assert venv.env_method("action_to_controls", np.zeros((3, 4)))[0].shape == (3, 4)
    with pytest.raises(AttributeError):
        venv.get_attr("no_such_attribute")
    with pytest.raises(ValueError, match="every env"):
        venv.set_attr("render_mode", None, indices=[0])


def test_sb3_adapter_seed_and_options_reproducible():
    from agents.vec_env import SlipRunSB3VecEnv

    venv = SlipRunSB3VecEnv(num_envs=2, init_noise=1.0)
    venv.seed(3)
    o1 = venv.reset()
    venv.seed(3)
    o2 = venv.reset()
    assert np.array_equal(o1, o2)
    venv.set_options([{"participant": "P4"}, {}])
    venv.reset()
    assert [p.name for p in venv.get_attr("participant")] == ["P4", "P1"]


@pytest.mark.parametrize("shape", [(12,), (4, 3), (3, 4, 1), (4,), (3, 3)])
def test_sb3_adapter_step_async_takes_exactly_n_envs_by_action_dim(shape):
    """SB3 passes (n_envs, action_dim); anything else is refused at step_async, before it is stored."""
    from agents.vec_env import SlipRunSB3VecEnv

    venv, twin = SlipRunSB3VecEnv(num_envs=3), SlipRunSB3VecEnv(num_envs=3)
    a = np.zeros((3, 4), np.float32)
    for v in (venv, twin):
        v.seed(1)
        v.reset()
        v.step(a)
    with pytest.raises(ValueError, match=rf"actions must have shape \(3, 4\).*got shape {re.escape(str(shape))}"):
        venv.step_async(np.zeros(shape, np.float32))
    with pytest.raises(RuntimeError, match="step_async"):
        venv.step_wait()  # nothing was stored
    with pytest.raises(ValueError, match="finite"):
        venv.step(np.full((3, 4), np.nan, np.float32))
    assert np.array_equal(venv.step(a)[0], twin.step(a)[0])


def test_sb3_adapter_seed_and_options_are_checked_when_set():
    from agents.vec_env import SlipRunSB3VecEnv

    venv, twin = SlipRunSB3VecEnv(num_envs=2, init_noise=1.0), SlipRunSB3VecEnv(num_envs=2, init_noise=1.0)
    for v in (venv, twin):
        v.seed(4)
        v.set_options([{"participant": "P3"}, {}])
    for bad in (1.5, -2, True, "4"):
        with pytest.raises(ValueError, match=r"^seed must be None or an integer >= 0, got "):
            venv.seed(bad)
    for bad, match in [
        ([{"participant": "P3"}, {"participant": "P9"}],
         r"^options\[1\]: options\['participant'\]: unknown participant"),
        ({"participant": "P9"}, r"^options\['participant'\]: unknown participant 'P9'"),
        ({"init_noise": 3.0}, r"init_noise must be finite and in \[0, 1\]"),
        ([{}], r"options must be None, a dict or a list of num_envs=2 dicts"),
        ([{}, "P2"], r"options must be None, a dict or a list of num_envs=2 dicts"),
        ({"reset_mask": np.ones(2, bool)},
         r"unknown reset option\(s\) \['reset_mask'\]; allowed: participant, init_noise"),
    ]:
        with pytest.raises(ValueError, match=match):
            venv.set_options(bad)
    obs, ref = venv.reset(), twin.reset()  # what was set before the failed calls is used
    assert np.array_equal(obs, ref)
    assert [p.name for p in venv.get_attr("participant")] == ["P3", "P1"]


def test_sb3_adapter_set_attr_and_env_method_contract():
    from agents.vec_env import SlipRunSB3VecEnv

    venv = SlipRunSB3VecEnv(num_envs=2)
    venv.reset()
    for name in ("num_envs", "autoreset_mode", "participant", "no_such_attribute"):
        with pytest.raises(ValueError, match=rf"^set_attr: attr_name must be one of render_mode, got '{name}'"):
            venv.set_attr(name, 3)
    with pytest.raises(ValueError, match=r"render_mode must be None or one of 'rgb_array', got 'human'"):
        venv.set_attr("render_mode", "human")
    with pytest.raises(ValueError, match=r"indices must select every env \(None or all of 0..1\), got \[1\]"):
        venv.set_attr("render_mode", "rgb_array", indices=[1])
    assert venv.venv.num_envs == 2 and venv.render_mode is None and venv.venv.render_mode is None
    venv.set_attr("render_mode", "rgb_array")
    assert venv.get_attr("render_mode") == ["rgb_array"] * 2 and venv.render_mode == "rgb_array"
    venv.step(np.zeros((2, 4)))
    assert venv.render().shape == (800, 600, 3)  # SB3 tiles the two frames, one above the other
    for name in ("no_such_method", "_reset", "num_envs", "_batch"):
        with pytest.raises(ValueError, match=rf"^env_method: method_name must name a public method of "
                                             rf"SlipRunVectorEnv, got '{name}'"):
            venv.env_method(name)
    with pytest.raises(ValueError, match="indices must select every env"):
        venv.env_method("action_to_controls", np.zeros((2, 4)), indices=[0])
    out = venv.env_method("action_to_controls", np.zeros((2, 4)), indices=[1, 0])
    assert len(out) == 2 and out[0].shape == (2, 4)


def test_ppo_learns_on_adapter():
    from stable_baselines3 import PPO

    from agents.vec_env import SlipRunSB3VecEnv

    venv = SlipRunSB3VecEnv(num_envs=4, participant="P2", duration_s=3.0)
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=128)
    assert model.num_timesteps == 128
    actions, _ = model.predict(venv.reset(), deterministic=True)
    assert actions.shape == (4, 4)


def test_subproc_workers_make_env_from_module_prefixed_id():
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    venv = make_vec_env("slip_env:SlipRun-v0", n_envs=2, seed=0, vec_env_cls=SubprocVecEnv,
                        env_kwargs={"participant": "P3", "duration_s": 2.0})
    try:
        obs = venv.reset()
        a = np.tile(np.array([-0.6, 0.0, -0.6, -0.77], np.float32), (2, 1))
        for _ in range(8):
            obs, rew, dones, infos = venv.step(a)
        assert obs.shape == (2, 14) and np.all(np.isfinite(rew))
        assert [p.name for p in venv.get_attr("participant")] == ["P3", "P3"]
    finally:
        venv.close()
