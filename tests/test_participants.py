"""Participant data equals the paper's Tables 1-5 (typed again here, independently of
slip_env/participants.py, from the shared MODEL-NOTES.md and the paper's tables), every field
carries its table, and TOML files / overrides build the participants users ask for."""

from __future__ import annotations

import dataclasses
import math

import pytest

from slip_env.model import participants as P
from slip_env.model.participants import GaitStats, Participant

# Table 1: height m, mass kg, k kN/m, c Ns/m, L0 m
TABLE1 = {
    "P1": (1.76, 72.4, 28.5, 205, 1.03),
    "P2": (1.72, 71.6, 27.3, 121, 1.02),
    "P3": (1.64, 64.7, 31.8, 264, 0.97),
    "P4": (1.71, 55.0, 20.0, 67, 1.00),
}
# Table 2: theta0 deg, vx0 m/s, y0 m
TABLE2 = {"P1": (10.7, 2.25, 1.10), "P2": (11.8, 2.29, 1.05), "P3": (10.6, 2.29, 1.01), "P4": (11.7, 2.28, 1.05)}
# Table 3: K_k_base, K_theta_base, K_f_base, E_min J
TABLE3 = {"P1": (-1000, 0.15, 11, 900), "P2": (-1200, 0.16, 10, 890), "P3": (-2000, 0.16, 14, 770),
          "P4": (-600, 0.15, 8, 660)}
# Table 4: w_k, w_theta, w_f, E_ref J
TABLE4 = {"P1": (0.6, 1.2, 0.6, 936), "P2": (0.6, 1.0, 2.0, 926), "P3": (0.4, 1.0, 0.4, 804),
          "P4": (1.0, 0.8, 1.8, 710)}
# Table 5: (mean, SD) sim then exp, for stride m, cadence steps/s, amplitude mm
TABLE5_SIM = {
    "P1": ((0.796, 1.40e-4), (2.79, 5.40e-4), (50.1, 2.85e-2)),
    "P2": ((0.871, 7.00e-4), (2.55, 3.79e-3), (61.8, 2.45e-1)),
    "P3": ((0.819, 8.90e-4), (2.71, 3.37e-3), (56.5, 1.76e-1)),
    "P4": ((0.954, 3.70e-4), (2.33, 2.00e-3), (77.9, 1.69e-1)),
}
TABLE5_EXP = {
    "P1": ((0.797, 2.22e-2), (2.79, 2.05e-2), (41.4, 1.05)),
    "P2": ((0.873, 2.31e-2), (2.55, 1.47e-2), (43.4, 1.26)),
    "P3": ((0.817, 2.48e-2), (2.71, 2.12e-2), (46.8, 1.01)),
    "P4": ((0.958, 3.05e-2), (2.32, 2.14e-2), (60.2, 1.93)),
}
# Table 5: printed 95 % CI of the mean difference, stride m, cadence steps/s, amplitude mm
TABLE5_CI = {
    "P1": ((-7.15e-3, 5.15e-3), (-8.59e-3, 2.79e-3), (8.43, 9.01)),
    "P2": ((-4.81e-3, 1.93e-3), (7.42e-4, 6.26e-3), (18.2, 18.7)),
    "P3": ((-1.86e-3, 4.88e-3), (-4.25e-3, 2.25e-3), (9.54, 9.86)),
    "P4": ((-8.05e-3, 1.03e-3), (2.58e-3, 9.22e-3), (17.4, 18.0)),
}
NAMES = ("P1", "P2", "P3", "P4")


def _same(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0)


def test_exactly_four_participants():
    assert tuple(P.PARTICIPANTS) == NAMES


@pytest.mark.parametrize("name", NAMES)
def test_tables_1_to_4(name):
    p = P.PARTICIPANTS[name]
    h, m, k_kn, c, l0 = TABLE1[name]
    th, vx, y = TABLE2[name]
    kk, kth, kf, emin = TABLE3[name]
    wk, wth, wf, eref = TABLE4[name]
    got = (p.height_m, p.mass_kg, p.k_n_per_m, p.c_ns_per_m, p.l0_m, p.theta0_deg, p.vx0_mps, p.y0_m,
           p.k_k_base, p.k_theta_base, p.k_f_base, p.e_min_j, *p.table4_weights, p.table4_e_ref_j)
    want = (h, m, k_kn * 1000.0, c, l0, th, vx, y, kk, kth, kf, emin, wk, wth, wf, eref)
    for label, g, w in zip(("height", "m", "k", "c", "L0", "theta0", "vx0", "y0", "K_k", "K_theta", "K_f", "E_min",
                            "w_k", "w_theta", "w_f", "E_ref"), got, want):
        assert _same(g, w), f"{name} {label}: {g} != {w}"
    assert p.name == name
    assert _same(p.v_ref_mps, 2.22)  # section 4.1: treadmill at 2.22 m/s
    assert p.base_gains == (kk, kth, kf)


@pytest.mark.parametrize("name", NAMES)
def test_table5(name):
    p = P.PARTICIPANTS[name]
    for stats, want in ((p.paper_sim, TABLE5_SIM[name]), (p.experiment, TABLE5_EXP[name])):
        got = ((stats.stride_m, stats.stride_sd_m), (stats.cadence_hz, stats.cadence_sd_hz),
               (stats.amplitude_mm, stats.amplitude_sd_mm))
        for (gm, gs), (wm, ws) in zip(got, want):
            assert _same(gm, wm) and _same(gs, ws), f"{name}: {got} != {want}"
    assert p.targets() == p.experiment
    ci = P.TABLE5_CI_95[name]
    for metric, (lo, hi) in zip(("stride_m", "cadence_hz", "amplitude_mm"), TABLE5_CI[name]):
        assert _same(ci[metric][0], lo) and _same(ci[metric][1], hi), (name, metric)


def test_field_sources_name_their_tables():
    src = P.field_sources(Participant)
    expected = {
        "height_m": "Table 1", "mass_kg": "Table 1", "k_n_per_m": "Table 1", "c_ns_per_m": "Table 1",
        "l0_m": "Table 1", "theta0_deg": "Table 2", "vx0_mps": "Table 2", "y0_m": "Table 2",
        "k_k_base": "Table 3", "k_theta_base": "Table 3", "k_f_base": "Table 3", "e_min_j": "Table 3",
        "table4_weights": "Table 4", "table4_e_ref_j": "Table 4", "paper_sim": "Table 5",
        "experiment": "Table 5", "v_ref_mps": "Section 4.1",
    }
    for fname, table in expected.items():
        assert src[fname].startswith(table), f"{fname}: source {src[fname]!r}, expected {table}"
    # every field has a non-empty source
    assert all(src[f.name] for f in dataclasses.fields(Participant)), src


def test_e_min_formula_close_to_table3():
    # section 3.2.3: E_min = m g L0 cos(theta0) + m v_ref^2 / 2; Table 3 rounds to 10 J
    # (the formula gives 897, 878, 765, 664 J; P2 is the farthest, 12.3 J below 890).
    formula = {n: P.PARTICIPANTS[n].e_min_formula_j() for n in NAMES}
    for name, value in formula.items():
        _, m, _, _, l0 = TABLE1[name]
        th = math.radians(TABLE2[name][0])
        assert _same(value, m * 9.81 * l0 * math.cos(th) + 0.5 * m * 2.22**2)
    assert [round(formula[n]) for n in NAMES] == [897, 878, 765, 664]


def test_records_are_immutable():
    p = P.PARTICIPANTS["P1"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.mass_kg = 80.0  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.experiment.stride_m = 1.0  # type: ignore[misc]


def test_get_participant_and_overrides():
    assert P.get_participant("p3") is P.PARTICIPANTS["P3"]
    q = P.get_participant("P1", m=80, k=30000, c=0, L0=1.1, theta0=11, vx0=2.3, y0=1.2, K_k=-900, K_theta=0.2,
                          K_f=12, v_ref=2.5)
    assert (q.mass_kg, q.k_n_per_m, q.c_ns_per_m, q.l0_m, q.theta0_deg, q.vx0_mps, q.y0_m) == \
        (80.0, 30000.0, 0.0, 1.1, 11.0, 2.3, 1.2)
    assert (q.k_k_base, q.k_theta_base, q.k_f_base, q.v_ref_mps) == (-900.0, 0.2, 12.0, 2.5)
    # everything not overridden is P1's
    assert q.table4_weights == (0.6, 1.2, 0.6) and q.e_min_j == 900.0
    assert P.PARTICIPANTS["P1"].mass_kg == 72.4  # the original is untouched
    assert P.parse_set(["k=30000", "c = 0"]) == {"k": 30000.0, "c": 0.0}


def test_toml_new_participant_and_base(tmp_path):
    new = tmp_path / "runner.toml"
    new.write_text(
        'name = "R1"\nheight_m = 1.8\nmass_kg = 70.0\nk_n_per_m = 25000.0\nc_ns_per_m = 100.0\nl0_m = 1.0\n'
        "theta0_deg = 11.0\nvx0_mps = 2.25\ny0_m = 1.05\nk_k_base = -1000.0\nk_theta_base = 0.15\n"
        "k_f_base = 10.0\ne_min_j = 850.0\ntable4_weights = [1.0, 1.0, 1.0]\ntable4_e_ref_j = 880.0\n"
        "[experiment]\nstride_m = 0.8\nstride_sd_m = 0.02\ncadence_hz = 2.7\ncadence_sd_hz = 0.02\n"
        "amplitude_mm = 45.0\namplitude_sd_mm = 1.0\n"
    )
    r = P.get_participant(str(new))
    assert r.name == "R1" and r.k_n_per_m == 25000.0 and r.table4_weights == (1.0, 1.0, 1.0)
    assert r.experiment == GaitStats(0.8, 0.02, 2.7, 0.02, 45.0, 1.0) and r.paper_sim is None
    based = tmp_path / "p2_soft.toml"
    based.write_text('base = "P2"\nname = "P2-soft"\nk = 20000\n')
    s = P.load_participant(based)
    assert s.name == "P2-soft" and s.k_n_per_m == 20000.0 and s.mass_kg == 71.6
    # save/load round trip
    out = tmp_path / "saved.toml"
    P.save_participant(s, out, comment="test")
    assert P.load_participant(out) == s


# --------------------------------------------------------------------------- inherited values
def test_a_changed_runner_inherits_only_what_stays_true(tmp_path):
    """``base = "P1"`` with a changed parameter: the parameters, Table 4's strategy and the
    experimental targets are inherited, Table 5's simulation of the paper's runner is not."""
    p1 = P.PARTICIPANTS["P1"]
    stiff = tmp_path / "stiff.toml"
    stiff.write_text('base = "P1"\nname = "P1-stiff"\nk = 30000\n')
    s = P.load_participant(stiff)
    assert s.k_n_per_m == 30000.0 and s.mass_kg == p1.mass_kg and s.c_ns_per_m == p1.c_ns_per_m
    assert s.table4_weights == p1.table4_weights and s.table4_e_ref_j == p1.table4_e_ref_j
    assert s.experiment == p1.experiment
    assert s.paper_sim is None
    # the same rule for --set / keyword overrides, whatever the changed field
    for kw in ({"k": 30000}, {"c": 0}, {"v_ref": 2.5}, {"table4_e_ref_j": 950}, {"f_in0": 10.0},
               {"table4_weights": (1, 1, 1)}):
        assert P.get_participant("P1", **kw).paper_sim is None, kw
    # what does not enter the simulation keeps it; so does a value set to what it was
    for kw in ({"height_m": 1.9}, {"base_gains_source": "x"}, {"k": p1.k_n_per_m},
               {"experiment": {"stride_m": 0.8, "stride_sd_m": 0.02, "cadence_hz": 2.7, "cadence_sd_hz": 0.02,
                               "amplitude_mm": 45.0, "amplitude_sd_mm": 1.0}}):
        assert p1.replace(**kw).paper_sim == p1.paper_sim, kw
    renamed = tmp_path / "renamed.toml"
    renamed.write_text('base = "P1"\nname = "P1-tall"\nheight_m = 1.9\n')
    assert P.load_participant(renamed).paper_sim == p1.paper_sim
    # a file that gives its own [paper_sim] keeps it; its own [experiment] replaces the base's
    own = tmp_path / "own.toml"
    own.write_text('base = "P1"\nk = 30000\n'
                   "[paper_sim]\nstride_m = 0.81\nstride_sd_m = 0.001\ncadence_hz = 2.7\ncadence_sd_hz = 0.001\n"
                   "amplitude_mm = 50.0\namplitude_sd_mm = 0.1\n"
                   "[experiment]\nstride_m = 0.8\nstride_sd_m = 0.02\ncadence_hz = 2.6\ncadence_sd_hz = 0.02\n"
                   "amplitude_mm = 45.0\namplitude_sd_mm = 1.0\n")
    o = P.load_participant(own)
    assert o.paper_sim == GaitStats(0.81, 0.001, 2.7, 0.001, 50.0, 0.1)
    assert o.experiment == GaitStats(0.8, 0.02, 2.6, 0.02, 45.0, 1.0)
    assert P.PARTICIPANTS["P1"].paper_sim is not None  # the built-in is untouched


def test_a_changed_runner_shows_no_paper_results(tmp_path, capsys):
    """simulate's 'paper sim' column and the Table 5 comparison's paper columns belong to the
    paper's runner: a changed copy that keeps the name P1 shows neither."""
    from slip_env import simulate
    from slip_env.analysis.metrics import table5_comparison
    from slip_env.cli import main

    toml = tmp_path / "p1k.toml"
    toml.write_text('base = "P1"\nk = 30000\n')  # keeps the name P1
    comp = table5_comparison(simulate(str(toml), duration_s=30.0))
    assert "paper_sim_mean" not in comp.columns and "paper_ci_lo" not in comp.columns
    assert "exp_mean" in comp.columns  # the targets stay
    assert {"paper_sim_mean", "paper_ci_lo"} <= set(table5_comparison(simulate("P1", duration_s=30.0)).columns)
    assert main(["simulate", "--participant", str(toml), "--duration", "30"]) == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines() if line.startswith("stride (m)")]
    assert rows[0][4:] == ["-", "0.7970"]  # paper sim: -, experiment: Table 5's


@pytest.mark.parametrize("name", ["/abs/path", "../../x", "..", "a/b", "x y", ".hidden", "x" * 65])
def test_toml_name_rejected(tmp_path, name):
    """A TOML ``name`` must be a safe path component (it names the grid's directory): letters,
    digits, _-.+, not starting with '.', at most 64 characters. With and without ``base``."""
    import tomli_w

    path = tmp_path / "p.toml"
    path.write_text(tomli_w.dumps({"base": "P1", "name": name}))
    with pytest.raises(ValueError, match=r"participant name must be 1 to 64 characters from letters, digits and _-\.\+"):
        P.load_participant(path)
    full = P.PARTICIPANTS["P1"].to_toml_dict()  # every field, no base
    path.write_text(tomli_w.dumps({**full, "name": name}))
    with pytest.raises(ValueError, match=r"participant name must be 1 to 64 characters"):
        P.load_participant(path)
    path.write_text(tomli_w.dumps({**full, "name": "R1-ok"}))  # the same file with a safe name loads
    assert P.load_participant(path).name == "R1-ok"
