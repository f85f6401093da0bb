"""``identify --refine simulate`` (slip_env.identify.simfit) on a shipped real excerpt (Fukuchi,
Fukuchi and Duarte 2017, PeerJ 5:e3298; slip_env/data/fukuchi2017/README.md)."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from slip_env.cli.identify import cli_identify
from slip_env.identify import IdentificationError, IdentifyConfig, identify, to_participant
from slip_env.identify.cog import assemble_trial
from slip_env.identify.readers import read_forces, read_markers
from slip_env.identify.simfit import PARAMS, apply, bounds_for, check_refine, refine_by_simulation

DATA = Path(str(resources.files("slip_env") / "data" / "fukuchi2017"))
TRIAL, V = "RBDS008runT35", 3.5
FORCES, MARKERS = DATA / f"{TRIAL}forces_6s.txt", DATA / f"{TRIAL}markers_6s.txt"
BUDGET = 120


@pytest.fixture(scope="module")
def ident():
    cols, _ = assemble_trial(read_forces(FORCES), read_markers(MARKERS), "pelvis")
    return identify(cols, belt_speed_mps=V, v_ref_mps=V, config=IdentifyConfig(min_steps=10))


@pytest.fixture(scope="module")
def refined(ident):
    return refine_by_simulation(ident, to_participant(ident, "r8"), BUDGET)


def test_refinement_lowers_the_cost_within_its_budget_and_bounds(ident, refined):
    assert refined.n_evals <= BUDGET
    assert refined.accepted and refined.best_cost < refined.start_cost
    box = bounds_for(ident.mass_kg)
    for k in PARAMS:
        assert box[k][0] <= refined.best[k] <= box[k][1], k
    e = ident.experiment
    start, best = refined.start_gait, refined.best_gait
    # the simulated stride and cadence come closer to the measured ones than the least-squares start's
    assert abs(best.stride_m - e.stride_m) < abs(start.stride_m - e.stride_m)
    assert abs(best.cadence_hz - e.cadence_hz) < abs(start.cadence_hz - e.cadence_hz)
    r = apply(ident, refined)
    assert (r.k_n_per_m, r.l0_m, r.theta0_deg) == (refined.best["k_n_per_m"], refined.best["l0_m"],
                                                   refined.best["theta0_deg"])
    assert (r.mass_kg, r.y0_m, r.vx0_mps, r.flight_energy_j) == (ident.mass_kg, ident.y0_m, ident.vx0_mps,
                                                               ident.flight_energy_j)


def _cli(tmp_path, name, *extra):
    out = tmp_path / f"{name}.toml"
    rc = cli_identify(["--grf", str(FORCES), "--markers", str(MARKERS), "--belt-speed", str(V), "--out", str(out),
                       "--bootstrap", "0", "--name", "r8", *extra])
    return rc, out


def test_cli_refine_simulate_writes_the_refined_runner(tmp_path, capsys):
    rc, out = _cli(tmp_path, "refined", "--refine", "simulate", "--refine-evals", str(BUDGET))
    text = capsys.readouterr().out
    assert rc == 0, text
    head = out.read_text()
    assert "refine simulate:" in head and "refine simulate:" in text
    rc0, plain = _cli(tmp_path, "plain")
    assert rc0 == 0
    assert "refine" not in plain.read_text()
    assert head != plain.read_text()


def test_refine_none_is_the_default_bit_for_bit(tmp_path, capsys):
    rc, a = _cli(tmp_path, "a")
    rc2, b = _cli(tmp_path, "b", "--refine", "none")
    capsys.readouterr()
    assert rc == rc2 == 0
    assert a.read_bytes() == b.read_bytes()


@pytest.mark.parametrize("extra, needle", [
    (["--refine", "magic"], "--refine"),
    (["--refine", "simulate", "--refine-evals", "5"], "--refine-evals"),
    (["--refine", "simulate", "--refine-evals", "1e9"], "--refine-evals"),
    (["--refine-evals", "100"], "--refine-evals goes with --refine simulate"),
])
def test_cli_bad_refine_values_one_line_nothing_written(tmp_path, capsys, extra, needle):
    rc, out = _cli(tmp_path, "bad", *extra)
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and needle in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_check_refine():
    check_refine("simulate", 300)
    for method, n in (("magic", 300), ("simulate", 0), ("simulate", 10.5), ("simulate", float("nan"))):
        with pytest.raises(ValueError):
            check_refine(method, n)
    assert np.isfinite(bounds_for(70.0)["f_push_n"]).all()
