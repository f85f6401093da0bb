"""Fixtures shared by the test modules."""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]


def pytest_configure(config) -> None:
    """The compile notice is a message for users (its tests run commands in subprocesses): in the
    test processes it never prints, so what a test captures does not depend on what numba's cache
    holds when the test happens to be the first to run the simulator.

    With several pytest-xdist workers, numba's cache is filled first, by two processes at once
    (``tests/warm_numba.py``), so that the workers do not each compile the simulator
    (``SLIPRUN_TEST_WARM=0`` skips it)."""
    from slip_env.model.kernel import COMPILE_NOTICE

    COMPILE_NOTICE.enabled = False
    runs_tests = not (config.getoption("help", False) or config.getoption("collectonly", False))
    controller = not hasattr(config, "workerinput")
    if runs_tests and controller and _xdist_workers(config) >= 2 and os.environ.get("SLIPRUN_TEST_WARM") != "0":
        from warm_numba import warm

        with tempfile.TemporaryDirectory() as tmp:
            _WARMED.extend(warm(Path(tmp)))
        for line in _WARMED[1]:
            print(f"tests/warm_numba.py: {line} (the tests compile what it did not cache)", file=sys.stderr)


_WARMED: list = []
"""(wall time, failed parts) of the cache warm-up, for the report header."""


def _xdist_workers(config) -> int:
    try:
        return int(config.getoption("numprocesses", 0) or 0)
    except (TypeError, ValueError):  # "auto", "logical": resolved by xdist later
        return 2


def pytest_report_header(config):
    if _WARMED:
        wall, failed = _WARMED
        return [f"numba cache warmed in {wall:.1f} s" + (f" (not all: {'; '.join(failed)})" if failed else "")]
    return []


@pytest.fixture(scope="session")
def repo() -> Path:
    """The repository's root (where ``train.py`` and ``agents/`` are)."""
    return REPO


@pytest.fixture(scope="session")
def table4_action() -> Callable[..., np.ndarray]:
    """``table4_action(p, energy_action=True)``: the env action (float64) that maps to participant
    p's Table 4 weights and E_ref, by the project's own map (:func:`slip_env.strategy.strategy_to_action`)."""
    from slip_env.strategy import strategy_to_action

    def action(p, energy_action: bool = True) -> np.ndarray:
        return strategy_to_action(p.table4_weights, p.table4_e_ref_j if energy_action else None, p.e_min_j)

    return action


@pytest.fixture(scope="session")
def trial_csv(tmp_path_factory) -> Callable[..., Path]:
    """``trial_csv(participant, **kw)``: a synthetic treadmill trial CSV
    (:func:`slip_env.identify.synthetic.write_synthetic_trial` with ``kw``), made once per session."""
    from slip_env.identify.synthetic import write_synthetic_trial

    made: dict[tuple, Path] = {}

    def make(participant: str, **kw) -> Path:
        key = (participant, tuple(sorted(kw.items())))
        if key not in made:
            path = tmp_path_factory.mktemp("trial") / f"{participant}.csv"
            write_synthetic_trial(participant, path, **kw)
            made[key] = path
        return made[key]

    return make


def fuzz_steps(env, seed: int, scale: float, special: float | None, steps: int = 40):
    """Reset ``env`` with ``seed`` and step it with uniform actions, every third one scaled by
    ``scale`` and, if given, one entry of every fifth set to ``special``; yields each step's
    ``(obs, reward, terminated, truncated, info)`` after the reset's observation ``(obs,)``."""
    obs, _ = env.reset(seed=seed)
    yield (obs,)
    rng = np.random.default_rng(seed)
    for t in range(steps):
        a = rng.uniform(-1.0, 1.0, 4) * (scale if t % 3 == 0 else 1.0)
        if special is not None and t % 5 == 4:
            a[rng.integers(4)] = special
        yield env.step(a)


def perturbed_participants():
    """Hypothesis strategy: one of P1-P4 with k x [0.7, 1.3], m x [0.8, 1.2] and c x [0, 2] (the
    envs' fuzz tests)."""
    from hypothesis import strategies as st

    from slip_env.model.participants import PARTICIPANTS, get_participant

    def scaled(name, k, m, c):
        p = get_participant(name)
        return p.replace(k=p.k_n_per_m * k, m=p.mass_kg * m, c=p.c_ns_per_m * c)

    return st.sampled_from(list(PARTICIPANTS)).flatmap(
        lambda name: st.builds(lambda k, m, c: scaled(name, k, m, c),
                               st.floats(0.7, 1.3), st.floats(0.8, 1.2), st.floats(0.0, 2.0)))


def fuzz_strategies() -> dict:
    """The Hypothesis strategies the envs' fuzz tests share, by argument name: ``p``
    (:func:`perturbed_participants`), ``noise``, ``seed``, ``scale`` and ``special`` (the
    arguments of :func:`fuzz_steps` and :func:`check_fuzz_run`)."""
    from hypothesis import strategies as st

    return dict(p=perturbed_participants(), noise=st.floats(0.0, 1.0), seed=st.integers(0, 2**31 - 1),
                scale=st.floats(0.0, 1e6), special=st.sampled_from([None, 1.0, -1.0, 1e30, -1e30, 1e-300]))


def check_fuzz_run(env, seed: int, scale: float, special: float | None,
                   reward_ok: Callable[[float, bool], bool]) -> None:
    """Step ``env`` by :func:`fuzz_steps`: every observation is in the observation space and
    finite, every reward passes ``reward_ok(reward, terminated)``, every info value but
    ``fall_reason`` is finite; the env is reset at each episode's end."""
    steps = fuzz_steps(env, seed, scale, special)
    assert env.observation_space.contains(next(steps)[0])
    for obs, r, term, trunc, info in steps:
        assert env.observation_space.contains(obs) and np.all(np.isfinite(obs))
        assert reward_ok(r, term), (r, term)
        assert all(np.isfinite(v) for k, v in info.items() if k != "fall_reason")
        if term or trunc:
            obs, _ = env.reset()


def pytest_collection_modifyitems(config, items):
    """The slow tests (a Ray cluster emulated on this machine, its nodes killed mid-grid) run one
    after another in one test process when pytest-xdist spreads the suite over several
    (``-n 2 --dist loadgroup``, the default options in pyproject.toml)."""
    for item in items:
        if item.get_closest_marker("slow"):
            item.add_marker(pytest.mark.xdist_group("slow"))


def pytest_addoption(parser):
    parser.addoption(
        "--record-golden", action="store_true", default=False,
        help="re-record tests/golden/ (only under the locked versions of constraints.txt): "
             "python -m pytest tests/test_golden.py --record-golden")


@pytest.fixture
def record_golden(request) -> bool:
    """True when the run was asked to re-record the golden files (``--record-golden``)."""
    return bool(request.config.getoption("--record-golden"))


def same_run(a, b) -> bool:
    """Two one-episode evaluations of a runner are the same run: status, steps, stride, cadence,
    weights, E_ref, time to target and return, bit for bit."""
    ea, eb = a.episodes[0], b.episodes[0]
    return (a.status == b.status and ea.steps == eb.steps and a.stride_m == b.stride_m
            and a.cadence_hz == b.cadence_hz and a.weights == b.weights and a.e_ref_j == b.e_ref_j
            and ea.time_to_target_s == eb.time_to_target_s and a.mean_return == b.mean_return)
