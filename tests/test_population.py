"""The runner population (slip_env.population) and participant="population" in the envs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from slip_env import simulate
from slip_env.model.participants import PARTICIPANTS
from slip_env.population import (PARAMETER_RANGES, TARGET_OFFSET_J, TEST_SIZE, draw_runner, test_runners,
                                 train_runners)
from slip_env.strategy import feasible_energy_j


def test_draw_is_deterministic_and_splits_differ():
    a, b = draw_runner("train", 7), draw_runner("train", 7)
    assert a == b
    t = draw_runner("test", 7)
    assert t.participant.name == "pop-test-7" and a.participant.name == "pop-train-7"
    assert t.participant.mass_kg != a.participant.mass_kg  # another seed stream
    assert [p.name for p in test_runners(3, start=5)] == ["pop-test-5", "pop-test-6", "pop-test-7"]
    assert train_runners(2)[1] == draw_runner("train", 1).participant


@pytest.mark.parametrize("index", range(6))
def test_drawn_runner_within_ranges_and_target_feasible(index):
    d = draw_runner("test", index)
    p, base = d.participant, PARTICIPANTS[d.base]
    for name, (kind, lo, hi) in PARAMETER_RANGES.items():
        v, b = getattr(p, name), getattr(base, name)
        if kind == "scale":
            a, c = sorted((b * lo, b * hi))  # (base gains may be negative)
            assert a - 1e-9 <= v <= c + 1e-9, name
        else:
            assert b + lo - 1e-12 <= v <= b + hi + 1e-12, name
    assert p.e_min_j == p.e_min_formula_j()
    e_star = feasible_energy_j(p, base.targets().stride_m)
    lo, hi = TARGET_OFFSET_J
    assert lo - 1e-9 <= d.target_e_ref_j - e_star <= hi + 1e-9
    # the target is a run the model does: weights 1 at the target's E_ref give exactly it
    s = simulate(p, weights=(1.0, 1.0, 1.0), e_ref_j=d.target_e_ref_j).summary
    assert s.status == "ok" and s.settled
    assert s.stride_m == p.experiment.stride_m and s.cadence_hz == p.experiment.cadence_hz
    assert abs(s.speed_mps - p.v_ref_mps) <= 0.02


@pytest.mark.parametrize("split, index, needle", [("valid", 0, "split"), ("test", TEST_SIZE, "index"),
                                                  ("train", -1, "index"), ("test", 1.5, "index")])
def test_bad_draw_arguments(split, index, needle):
    with pytest.raises(ValueError, match=needle):
        draw_runner(split, index)


def test_env_draws_a_runner_at_every_reset():
    env = gym.make("SlipRun-v1", participant="population", init_noise=1.0)
    names = []
    for seed in (0, 1, 2):
        env.reset(seed=seed)
        names.append(env.unwrapped.participant.name)
    assert len(set(names)) == 3 and all(n.startswith("pop-train-") for n in names)
    env.reset(seed=0)
    assert env.unwrapped.participant.name == names[0]  # the same seed, the same runner
    cfg = env.unwrapped.config
    assert cfg.target_stride_m == env.unwrapped.participant.experiment.stride_m
    env.reset()
    assert env.unwrapped.participant.name not in names[:1]  # unseeded: the stream goes on
    env.reset(options={"participant": "P2"})  # one runner, picked
    assert env.unwrapped.participant.name == "P2"
    env.reset()
    assert env.unwrapped.participant.name == "P2"
    env.reset(seed=1, options={"participant": "population"})
    assert env.unwrapped.participant.name == names[1]


def test_population_episode_runs_and_is_reproducible():
    def run(seed):
        env = gym.make("SlipRun-v1", participant="population", init_noise=1.0)
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(20):
            obs, r, term, trunc, info = env.step(np.zeros(4, dtype=np.float32))
            out.append(obs)
            assert 0.0 <= r <= 1.0
            if term or trunc:
                break
        return np.array(out)

    np.testing.assert_array_equal(run(3), run(3))


def test_vector_env_draws_one_runner_per_row_like_single_envs():
    n = 3
    venv = gym.make_vec("SlipRun-v1", num_envs=n, vectorization_mode="vector_entry_point", participant="population",
                        init_noise=1.0)
    obs, _ = venv.reset(seed=10)
    names = [c.participant.name for c in venv.unwrapped.configs]
    assert len(set(names)) == n
    for i in range(n):
        env = gym.make("SlipRun-v1", participant="population", init_noise=1.0)
        o, _ = env.reset(seed=10 + i)
        assert env.unwrapped.participant.name == names[i]
        np.testing.assert_array_equal(o, obs[i])


def test_population_rejects_a_fixed_target():
    for kw in ({"target_stride_m": 0.8}, {"target_cadence_hz": 2.7}, {"e_ref_j": 950.0}):
        with pytest.raises(ValueError, match=f"{next(iter(kw))} must be None with participant='population'"):
            gym.make("SlipRun-v1", participant="population", **kw)


def test_initial_apex_is_the_apex_a_seeded_row_starts_from():
    from slip_env.env import SlipRunV1Env
    from slip_env.env.core import initial_apex
    from slip_env.model import kernel as K

    p = draw_runner("test", 4).participant
    env = SlipRunV1Env(p, init_noise=0.7)
    env.reset(seed=5)
    s = env.kernel_state
    theta0, vx0, y0 = initial_apex(p, 0.7, np.random.default_rng(5))
    assert (s[K.S_TH], s[K.S_VX], s[K.S_Y]) == (theta0, vx0, y0)
    assert initial_apex(p, 0.0, np.random.default_rng(5)) == (p.theta0_rad, p.vx0_mps, p.y0_m)
    assert theta0 != p.theta0_rad


def test_the_population_lies_inside_its_support_and_a_faster_runner_does_not():
    import dataclasses

    from slip_env.population import SUPPORT_FIELDS, outside_support, population_support

    support = population_support()
    assert tuple(support) == SUPPORT_FIELDS and all(lo <= hi for lo, hi in support.values())
    for r in test_runners(8):
        assert outside_support(r) == [], r.name
    for name in ("P1", "P2", "P3", "P4"):
        assert outside_support(PARTICIPANTS[name]) == []
    lo, hi = support["v_ref_mps"]
    fast = dataclasses.replace(PARTICIPANTS["P2"], v_ref_mps=3.5)
    (o,) = outside_support(fast)
    assert (o.parameter, o.value, o.low, o.high) == ("v_ref_mps", 3.5, lo, hi)
    assert o.beyond == 3.5 - hi and o.describe().startswith("v_ref_mps 3.5 (")
    slow = dataclasses.replace(PARTICIPANTS["P2"], k_n_per_m=support["k_n_per_m"][0] - 100.0)
    (o,) = outside_support(slow)
    assert o.parameter == "k_n_per_m" and o.beyond == -100.0 and "below the trained" in o.describe()


# ------------------------------------------------------------------ the adult population
def test_paper_population_is_the_default_and_unchanged():
    for i in (0, 3):
        assert draw_runner("test", i) == draw_runner("test", i, population="paper")
    assert test_runners(2) == test_runners(2, population="paper")


@pytest.mark.parametrize("index", range(3))
def test_adult_runner_is_human_like_and_reachable(index):
    from slip_env.population import ADULT_CADENCE_HZ, ADULT_RANGES, CADENCE_TOL_HZ

    d = draw_runner("test", index, population="adult")
    p = d.participant
    assert d == draw_runner("test", index, population="adult") and p.name == f"adult-test-{index}"
    assert p != draw_runner("train", index, population="adult").participant
    lo, hi, _ = ADULT_RANGES["v_ref_mps"]
    assert lo <= p.v_ref_mps <= hi
    h_lo, h_hi, _ = ADULT_RANGES["height_m"]
    b_lo, b_hi, _ = ADULT_RANGES["bmi_kg_per_m2"]
    assert h_lo <= p.height_m <= h_hi and b_lo - 1e-9 <= p.mass_kg / p.height_m**2 <= b_hi + 1e-9
    r_lo, r_hi, _ = ADULT_RANGES["l0_per_height"]
    assert r_lo - 1e-9 <= p.l0_m / p.height_m <= r_hi + 1e-9
    k_lo, k_hi, _ = ADULT_RANGES["k_dimensionless"]
    assert k_lo - 1e-9 <= p.k_n_per_m * p.l0_m / (p.mass_kg * 9.81) <= k_hi + 1e-9
    # human-like: the cadence band at v_ref (and stride x cadence = v_ref, so the stride follows)
    a, b = ADULT_CADENCE_HZ
    o_lo, o_hi, _ = ADULT_RANGES["cadence_offset_hz"]
    c0 = a + b * (p.v_ref_mps - 2.22)
    assert c0 + o_lo - CADENCE_TOL_HZ <= p.experiment.cadence_hz <= c0 + o_hi + CADENCE_TOL_HZ
    # reachable: weights 1 at the target's E_ref, from the runner's own start, give exactly it
    s = simulate(p, weights=(1.0, 1.0, 1.0), e_ref_j=d.target_e_ref_j).summary
    assert s.status == "ok" and s.settled and abs(s.speed_mps - p.v_ref_mps) <= 0.002
    assert s.stride_m == p.experiment.stride_m and s.cadence_hz == p.experiment.cadence_hz
    # the start is on the gait: at v_ref, with the target run's energy
    assert p.vx0_mps == p.v_ref_mps
    assert abs(0.5 * p.mass_kg * p.vx0_mps**2 + p.mass_kg * 9.81 * p.y0_m - d.target_e_ref_j) < 1e-6 * d.target_e_ref_j


def test_adult_candidates_report_why_they_are_not_reached():
    from slip_env.population import adult_candidate

    rng = np.random.default_rng(5)
    reasons = [adult_candidate(rng).reason for _ in range(12)]
    assert set(reasons) <= {"reached", "no_flight", "no_gains", "not_reached"}
    assert "reached" in reasons and len(set(reasons)) >= 2


def test_bad_population_name():
    with pytest.raises(ValueError, match="population"):
        draw_runner("test", 0, population="adults")
    with pytest.raises(ValueError, match="population"):
        test_runners(2, population="")


def test_runnable_starts_tells_a_start_no_strategy_runs():
    from agents.generalist import runnable_starts
    from slip_env.model.participants import get_participant

    p = draw_runner("test", 0, population="adult").participant
    ok = runnable_starts([p, get_participant("P1")], 0.0)
    assert ok.tolist() == [True, True]  # the adult runner's own start is on its gait
    # a start far below the touchdown height with no speed left: every strategy falls at once
    bad = p.replace(vx0=0.3 * p.v_ref_mps, y0=p.l0_m * 0.9)
    assert runnable_starts([bad], 0.0).tolist() == [False]


def test_env_draws_adult_runners_from_the_bank():
    from slip_env.population import ADULT_TRAIN_BANK

    env = gym.make("SlipRun-v1", participant="population", population="adult", init_noise=1.0)
    for seed in (0, 1):
        env.reset(seed=seed)
        name = env.unwrapped.participant.name
        assert name.startswith("adult-train-") and int(name.rsplit("-", 1)[1]) < ADULT_TRAIN_BANK


@pytest.mark.parametrize("kw, needle", [({"participant": "P1", "population": "adult"}, "population"),
                                        ({"participant": "population", "population": "kids"}, "population"),
                                        ({"participant": "P1", "normalize_obs": 1}, "normalize_obs")])
def test_env_population_bad_settings(kw, needle):
    with pytest.raises(ValueError, match=needle):
        gym.make("SlipRun-v1", **kw)


def test_normalize_obs_rescales_the_runner_scaled_entries():
    from slip_env.env.v1 import OBS_NORMALIZED

    p = draw_runner("test", 1, population="adult").participant
    envs = [gym.make("SlipRun-v1", participant=p, init_noise=1.0, normalize_obs=flag) for flag in (False, True)]
    obs = [e.reset(seed=3)[0] for e in envs]
    a = np.array([0.1, -0.2, 0.0, 0.3], dtype=np.float32)
    for _ in range(4):
        obs = [e.step(a)[0] for e in envs]
    raw, norm = obs
    others = [i for i in range(raw.size) if i not in OBS_NORMALIZED]
    assert np.array_equal(raw[others], norm[others])
    m_g_l0 = p.mass_kg * 9.81 * p.l0_m
    expect = {0: raw[0] / p.experiment.stride_m, 1: raw[1] / p.experiment.cadence_hz, 2: raw[2] / p.v_ref_mps,
              6: raw[6] * 100.0 / m_g_l0, 10: raw[10] / p.l0_m, 11: raw[11] / p.v_ref_mps}
    for i, v in expect.items():
        assert norm[i] == pytest.approx(v, rel=1e-6), OBS_NORMALIZED[i]
    assert raw[0] > 0.3 and abs(norm[0] - 1.0) < 0.5  # a stride in metres, then about 1 target stride


def test_adult_support_holds_its_runners_and_names_the_rest():
    from slip_env.population import outside_support, population_support

    sup = population_support("adult")
    assert population_support() == population_support("paper") != sup
    for i in range(3):
        assert outside_support(draw_runner("test", i, population="adult").participant, sup) == []
    p = draw_runner("test", 0, population="adult").participant
    out = outside_support(p.replace(v_ref=5.5, m=40.0), sup)
    assert [o.parameter for o in out] == ["mass_kg", "v_ref_mps"]
    assert out[1].beyond == pytest.approx(0.5)
    # a paper-population runner at 2.22 m/s lies outside the paper support only if changed
    assert [o.parameter for o in outside_support(p)] != []  # (an adult runner is not a P1-P4 one)
    with pytest.raises(ValueError, match="population"):
        population_support("adults")


def test_mixed_population_draws_both_and_leaves_paper_draws_alone():
    env = gym.make("SlipRun-v1", participant="population", population="mixed", init_noise=1.0)
    names = []
    for seed in range(8):
        env.reset(seed=seed)
        names.append(env.unwrapped.participant.name)
    assert any(n.startswith("adult-train-") for n in names) and any(n.startswith("pop-train-") for n in names)
    paper = gym.make("SlipRun-v1", participant="population", init_noise=1.0)
    named = gym.make("SlipRun-v1", participant="population", population="paper", init_noise=1.0)
    for seed in (0, 1):
        a, b = paper.reset(seed=seed)[0], named.reset(seed=seed)[0]
        assert paper.unwrapped.participant == named.unwrapped.participant and np.array_equal(a, b)


def test_bench_adult_population_counts_every_candidate(repo):
    import subprocess
    import sys

    def bench(*argv: str) -> subprocess.CompletedProcess:  # as a user runs it (tests import no benchmark)
        return subprocess.run([sys.executable, "-m", "benchmarks.bench_adult_population", *argv], cwd=repo,
                              capture_output=True, text=True, timeout=300)

    r = bench("--n", "6")
    assert r.returncode == 0, r.stderr
    rows = [line.split() for line in r.stdout.splitlines() if line.startswith("all")]
    assert len(rows) == 2  # speed and mass tables
    for row in rows:
        n, reached, no_flight, no_gains, not_reached = map(int, row[1:6])
        assert n == 6 and reached + no_flight + no_gains + not_reached == 6
    r = bench("--n", "0")
    assert r.returncode == 2 and "--n must be in [1, 10000]" in r.stderr
