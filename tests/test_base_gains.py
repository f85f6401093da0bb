"""Base-gain search (agents.base_gains): rows equal direct simulations, the fastest-settling
criterion, Table 3 comparison and argument errors."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from agents import base_gains as B
from slip_env import PARTICIPANTS, simulate

SMALL = dict(kk=(-1500.0, -500.0, 500.0), kth=(0.10, 0.20, 0.05), kf=(5.0, 15.0, 5.0))  # 27 runs


@pytest.fixture(scope="module")
def small_table():
    return B.search_table("P1", **SMALL, workers=1, progress=False)


def test_default_ranges_cover_table3():
    kk, kth, kf = (B.GainAxis(n, *r).values() for n, r in
                   (("K_k", B.DEFAULT_KK), ("K_theta", B.DEFAULT_KTH), ("K_f", B.DEFAULT_KF)))
    assert (len(kk), len(kth), len(kf)) == (81, 61, 81)
    for p in PARTICIPANTS.values():  # Table 3 lies on the default grid
        assert np.isclose(kk, p.k_k_base).any() and np.isclose(kth, p.k_theta_base).any()
        assert np.isclose(kf, p.k_f_base).any()


def test_rows_equal_direct_simulations(small_table):
    df = small_table
    assert len(df) == 27 and df.attrs["e_ref_j"] == PARTICIPANTS["P1"].table4_e_ref_j == 936.0
    assert sorted(set(df["k_theta_base"])) == [0.1, 0.15, 0.2]
    for r in df.iloc[[0, 13, 26]].itertuples():
        p = PARTICIPANTS["P1"].replace(K_k=r.k_k_base, K_theta=r.k_theta_base, K_f=r.k_f_base)
        s = simulate(p, weights=(1, 1, 1), e_ref_j=936.0).summary
        assert (r.status, r.settled, r.n_steps) == (s.status, s.settled, s.n_steps)
        assert r.settling_time_s == pytest.approx(s.settling_time_s, rel=1e-12, abs=1e-12)
        assert r.speed_mps == pytest.approx(s.speed_mps, rel=1e-12)


def test_fastest_criterion(small_table):
    v_ref = PARTICIPANTS["P1"].v_ref_mps
    best = B.fastest(small_table, v_ref)
    valid = small_table[(small_table["status"] == "ok") & small_table["settled"]
                        & ((small_table["speed_mps"] - v_ref).abs() <= B.SPEED_TOL_MPS)]
    assert best["n_settled"] == len(valid) > 0
    assert best["settling_time_s"] == valid["settling_time_s"].min()
    for key, (lo, hi) in (("k_k_base", SMALL["kk"][:2]), ("k_theta_base", SMALL["kth"][:2]),
                          ("k_f_base", SMALL["kf"][:2])):
        assert (key in best["on_range_edge"]) == (best[key] in (lo, hi))
    # synthetic: a fall or an unsettled run never wins, ties go to the smaller speed error
    df = pd.DataFrame({
        "run": [0, 1, 2, 3, 4], "k_k_base": [-1.0, -2.0, -3.0, -4.0, -5.0], "k_theta_base": [0.1] * 5,
        "k_f_base": [1.0] * 5, "status": ["below_floor", "ok", "ok", "ok", "ok"],
        "settled": [False, False, True, True, True], "settling_time_s": [0.0, 1.0, 5.0, 5.0, 6.0],
        "speed_mps": [2.22, 2.22, 2.2215, 2.2205, 2.22], "stride_sd_m": [0.0] * 5, "stride_m": [0.8] * 5,
        "cadence_hz": [2.7] * 5,
    })
    assert B.fastest(df, 2.22)["k_k_base"] == -4.0
    df.attrs["bounds"] = {"k_k_base": (-5.0, -1.0), "k_theta_base": (0.1, 0.1), "k_f_base": (0.0, 1.0)}
    assert B.fastest(df, 2.22)["on_range_edge"] == ["k_f_base"]  # a fixed axis is not an edge
    with pytest.raises(ValueError, match="no gains"):
        B.fastest(df.iloc[:2], 2.22)


def test_search_reports_table3_beside_ours():
    res = B.search("P2", **SMALL, workers=1, progress=False)
    p = PARTICIPANTS["P2"]
    t = res["table3"]
    assert (t["k_k_base"], t["k_theta_base"], t["k_f_base"]) == p.base_gains
    s = simulate(p, weights=(1, 1, 1), e_ref_j=p.table4_e_ref_j).summary
    assert t["settling_time_s"] == s.settling_time_s and t["status"] == s.status
    assert res["n_runs"] == 27 and sum(res["status_counts"].values()) == 27
    assert res["ranges"]["k_k_base"] == list(SMALL["kk"])


@pytest.mark.parametrize("kw, needle", [
    (dict(kk=(0.0, -100.0, 10.0)), "K_k range"),
    (dict(kth=(0.0, 0.2, 0.0)), "K_theta step"),
    (dict(kf=(0.0, float("nan"), 1.0)), "K_f high"),
    (dict(e_ref_j=-5.0), "e_ref_j"),
    (dict(workers=0), "workers"),
])
def test_bad_arguments(kw, needle):
    with pytest.raises(ValueError, match=needle):
        B.search_table("P1", **{**SMALL, **kw}, progress=False)


@pytest.mark.parametrize("argv, needle", [
    (["--participant", "P7"], "unknown participant"),
    (["--participant", "P1", "--kf", "0", "10", "-1"], "K_f step"),
    (["--participant", "P1", "--kk", "1", "2"], "--kk"),
    (["--participant", "P1", "--e-ref", "0"], "e_ref_j"),
])
def test_cli_bad_arguments_exit_2(argv, needle, capsys):
    with pytest.raises(SystemExit) as exc:
        B.main(argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2 and err.count("\n") == 1 and needle in err


def test_cli_runs(tmp_path, repo):
    out = tmp_path / "b.json"
    res = subprocess.run([sys.executable, "-m", "agents.base_gains", "--participant", "P3", "--kk", "-2000", "-1000",
                          "1000", "--kth", "0.16", "0.16", "0.01", "--kf", "14", "14", "1", "--no-progress",
                          "--json", str(out)], cwd=repo, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert "Table 3" in res.stdout and "ours" in res.stdout
    d = json.loads(out.read_text())
    assert d["n_runs"] == 2 and d["table3"]["k_k_base"] == -2000.0


def test_cli_out_writes_the_participant_with_the_gains_found(tmp_path, capsys):
    from slip_env.model.participants import get_participant, load_participant

    out = tmp_path / "p3.toml"
    assert B.main(["--participant", "P3", "--kk", "-2000", "-1000", "1000", "--kth", "0.16", "0.16", "0.01",
                   "--kf", "14", "14", "1", "--no-progress", "--out", str(out)]) == 0
    q = load_participant(out)
    text = capsys.readouterr().out
    gains = text.split("ours   : ")[1].split(" ->")[0]
    assert gains == f"K_k {q.k_k_base:g}, K_theta {q.k_theta_base:g}, K_f {q.k_f_base:g}"
    assert q.k_k_base in (-2000.0, -1000.0) and "agents.base_gains" in q.base_gains_source
    assert q.replace(k_k_base=-1200.0, base_gains_source="Table 3") == get_participant("P3").replace(
        k_k_base=-1200.0, base_gains_source="Table 3")
