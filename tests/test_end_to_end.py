"""Identification's whole path on a short trial: a synthetic treadmill trial written by the simulator ->
``python -m slip_env identify`` -> runner.toml -> ``train.py --participant runner.toml`` (smoke
settings) -> a comparison JSON whose target is the identified runner's measured means."""

from __future__ import annotations

import json

import pytest

from agents import train
from slip_env import get_participant, simulate
from slip_env.cli import main as cli_main
from slip_env.identify.synthetic import NOISY

SMOKE = ["--timesteps", "2000", "--eval-freq", "1000", "--coarse-w-step", "1.0", "--coarse-e-step", "50",
         "--grid-workers", "1", "--cmaes-evals", "8", "--no-progress"]


@pytest.fixture(scope="module")
def runner_toml(tmp_path_factory, trial_csv):
    tmp = tmp_path_factory.mktemp("e2e")
    csv = trial_csv("P4", duration_s=20.0, noise=NOISY, seed=1)
    toml = tmp / "runner.toml"
    assert cli_main(["identify", "--csv", str(csv), "--out", str(toml), "--name", "runner"]) == 0
    return tmp, toml


def test_identified_runner_loads_and_runs(runner_toml):
    _, toml = runner_toml
    p = get_participant(str(toml))
    truth = get_participant("P4")
    assert p.name == "runner"
    assert abs(p.mass_kg / truth.mass_kg - 1) < 0.03
    assert abs(p.l0_m / truth.l0_m - 1) < 0.03
    assert p.experiment is not None and p.experiment.stride_m > 0.5
    run = simulate(str(toml), duration_s=20.0)
    assert run.status == "ok"


def test_train_py_on_the_identified_runner(runner_toml):
    tmp, toml = runner_toml
    out = tmp / "cmp.json"
    argv = ["--participant", str(toml), *SMOKE, "--log-folder", str(tmp / "logs"), "--grid-dir",
            str(tmp / "grids"), "--json", str(out)]
    assert train.main(argv) == 0
    cmp = json.loads(out.read_text())
    p = get_participant(str(toml))
    assert cmp["participant"] == "runner"
    assert cmp["target"]["stride_m"] == pytest.approx(p.experiment.stride_m)
    assert cmp["target"]["cadence_hz"] == pytest.approx(p.experiment.cadence_hz)
    methods = {row["method"] for row in cmp["rows"]}
    assert {"base", "grid", "cmaes", "ppo_step", "ppo_episode"} <= methods
