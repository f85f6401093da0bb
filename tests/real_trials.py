"""The real treadmill excerpts shipped in ``slip_env/data/fukuchi2017`` (Fukuchi, Fukuchi & Duarte
2017, PeerJ 5:e3298; see the README there), shared by the tests of identification on real runners."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import pytest

from slip_env.cli.identify import cli_identify
from slip_env.identify.readers import read_forces, read_markers

DATA = Path(str(resources.files("slip_env") / "data" / "fukuchi2017"))
TRIALS = {"RBDS008runT35": 3.5, "RBDS002runT45": 4.5}
MASS_KG = {"RBDS008runT35": 69.0, "RBDS002runT45": 80.0}  # participants.csv (the data set's info sheet)


def files(trial):
    """The forces and markers excerpt of ``trial``."""
    return DATA / f"{trial}forces_6s.txt", DATA / f"{trial}markers_6s.txt"


def copied_files(tmp_path, trial="RBDS002runT45"):
    """Copies of ``trial``'s forces and markers excerpt in ``tmp_path`` (to alter them)."""
    import shutil

    forces, markers = tmp_path / "forces.txt", tmp_path / "markers.txt"
    shutil.copy(files(trial)[0], forces)
    shutil.copy(files(trial)[1], markers)
    return forces, markers


@pytest.fixture(scope="module")
def series():
    """Each trial's forces and markers, read once per test module."""
    return {tr: (read_forces(files(tr)[0]), read_markers(files(tr)[1])) for tr in TRIALS}


def run_cli(tmp_path, trial, *extra):
    """``identify`` on ``trial``'s excerpt at its belt speed into ``tmp_path/runner.toml``: (exit code, path)."""
    fo, ma = files(trial)
    out = tmp_path / "runner.toml"
    args = ["--grf", str(fo), "--markers", str(ma), "--belt-speed", str(TRIALS[trial]), "--out", str(out), *extra]
    return cli_identify(args), out
