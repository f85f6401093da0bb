"""Fast (numba) vs reference (scipy solve_ivp) integrator, batch vs single runs, and the
metrics module vs the kernel's own summary.

Agreement target: per-step touchdown x and apex height within 1e-6 m over the first 50 steps of
each participant's Table 4 run (60 s, default options); summaries within 1e-5 relative.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import stats

from slip_env import PARTICIPANTS, simulate, simulate_batch
from slip_env.model import kernel as K
from slip_env.analysis.metrics import (experimental_n, implied_experimental_n, paper_ci_check, steady_mask, steps_frame,
                              table5_comparison, welch_ci, window_stats)
from slip_env.simulate import Summary

NAMES = tuple(PARTICIPANTS)
N_CHECK = 50
POS_TOL_M = 1e-6
REL_TOL = 1e-5


@pytest.fixture(scope="module")
def table4_runs():
    return {n: (simulate(n), simulate(n, integrator="reference")) for n in NAMES}


@pytest.mark.parametrize("name", NAMES)
def test_per_step_agreement(table4_runs, name):
    fast, ref = table4_runs[name]
    assert fast.status == ref.status == "ok"
    assert fast.n_complete >= N_CHECK and ref.n_complete >= N_CHECK
    for col in ("touchdown_x_m", "apex_height_m"):
        d = np.abs(fast.column(col)[:N_CHECK] - ref.column(col)[:N_CHECK])
        assert d.max() <= POS_TOL_M, f"{name} {col}: max |fast - ref| = {d.max():.3g} m"


@pytest.mark.parametrize("name", NAMES)
def test_summary_agreement(table4_runs, name):
    fast, ref = table4_runs[name]
    fs, rs = fast.summary.as_dict(), ref.summary.as_dict()
    for f in dataclasses.fields(Summary):
        a, b = fs[f.name], rs[f.name]
        if isinstance(a, float):
            assert abs(a - b) <= REL_TOL * abs(b), f"{name} {f.name}: fast {a!r} vs reference {b!r}"
        else:
            assert a == b, f"{name} {f.name}: fast {a!r} vs reference {b!r}"


def test_batch_equals_single_runs():
    """simulate_batch (parallel numba) gives the same summaries as one simulate() per row."""
    rng = np.random.default_rng(1234)
    names = list(NAMES) * 3
    w = rng.uniform(0.0, 2.0, size=(len(names), 3))
    w[: len(NAMES)] = [PARTICIPANTS[n].table4_weights for n in NAMES]
    e = np.array([PARTICIPANTS[n].e_min_j + rng.uniform(0, 300) for n in names])
    out = simulate_batch(names, w, e, duration_s=30.0)
    for i, n in enumerate(names):
        s = simulate(n, weights=w[i], e_ref_j=e[i], duration_s=30.0).summary
        assert out["status_name"][i] == s.status
        assert out["n_steps"][i] == s.n_steps
        for key in ("stride_m", "cadence_hz", "speed_mps", "settling_time_s", "t_end_s"):
            assert out[key][i] == getattr(s, key), (i, n, key)
        assert out["amplitude_m"][i] * 1e3 == pytest.approx(s.amplitude_mm, rel=1e-14)


def test_step_batch_equals_run_one():
    """Stepping runners one step at a time (the env's path) reproduces run_one's records."""
    names = list(NAMES)
    runs = [simulate(n, duration_s=5.0) for n in names]
    n_steps = min(len(r.records) for r in runs)
    params = np.stack([r.params for r in runs])
    states = np.stack([np.zeros(K.NS) for _ in names])
    for i, r in enumerate(runs):
        p = r.participant
        K.init_state(params[i], p.k_n_per_m, p.theta0_rad, p.f_in0_n, 0.0, p.y0_m, p.vx0_mps, states[i])
    rec = np.zeros((len(names), K.NR))
    active = np.ones(len(names), dtype=np.bool_)
    for j in range(n_steps):
        st = K.step_batch(params, states, rec, active)
        assert np.all(st == K.ST_OK)
        for i, r in enumerate(runs):
            np.testing.assert_array_equal(rec[i], r.records[j])


# --------------------------------------------------------------------------- metrics
@pytest.mark.parametrize("name", NAMES)
def test_metrics_window_matches_kernel_summary(table4_runs, name):
    run = table4_runs[name][0]
    s = run.summary
    ws = window_stats(run)
    assert int(ws["n_window"]) == s.n_window == steady_mask(run).sum()
    for key, sd in (("stride_m", "stride_sd_m"), ("cadence_hz", "cadence_sd_hz"), ("speed_mps", "speed_sd_mps"),
                    ("amplitude_mm", "amplitude_sd_mm")):
        assert ws[key] == pytest.approx(getattr(s, key), rel=1e-12)
        assert ws[f"{key}_sd"] == pytest.approx(getattr(s, sd), rel=1e-9)
    # the window is the last window_s seconds
    t_apex = run.column("apex_time_s")
    mask = steady_mask(run)
    assert t_apex[mask].min() >= t_apex[-1] - run.options.window_s
    assert t_apex[~mask][1:].max() < t_apex[-1] - run.options.window_s
    df = steps_frame(run)
    assert len(df) == run.n_complete and df["in_window"].sum() == s.n_window
    assert not df.isna().any().any()
    assert df["cadence_hz"].iloc[0] == 0.0 and not df["has_stride"].iloc[0]


def test_welch_ci_matches_scipy():
    rng = np.random.default_rng(7)
    a = rng.normal(0.80, 0.01, size=40)
    b = rng.normal(0.79, 0.03, size=90)
    ours = welch_ci(a.mean(), a.std(ddof=1), a.size, b.mean(), b.std(ddof=1), b.size)
    ci = stats.ttest_ind(a, b, equal_var=False).confidence_interval(0.95)
    assert ours.lo == pytest.approx(ci.low, rel=1e-10)
    assert ours.hi == pytest.approx(ci.high, rel=1e-10)
    assert ours.diff == pytest.approx(a.mean() - b.mean(), rel=1e-12)


def test_table5_comparison(table4_runs):
    run = table4_runs["P1"][0]
    df = table5_comparison(run)
    assert list(df.index) == ["stride_m", "cadence_hz", "amplitude_mm"]
    assert (df["exp_n"] == experimental_n(run.participant)).all()
    assert experimental_n(run.participant) == round(120 * 2.79)  # 2 min x cadence (Table 5)
    r = df.loc["stride_m"]
    assert r["sim_n"] == run.summary.n_window
    assert r["diff"] == pytest.approx(run.summary.stride_m - 0.797, rel=1e-12)
    assert r["ci_lo"] < r["diff"] < r["ci_hi"]
    assert (r["paper_ci_lo"], r["paper_ci_hi"]) == (-7.15e-3, 5.15e-3)


def test_paper_ci_implies_about_52_steps_for_p1():
    """Table 5's printed CIs for P1 are reproduced by Welch's formula with n_exp ~ 52 for all
    three metrics (our assumed n_exp, 2 min x cadence = 335, gives intervals ~2.6 x narrower)."""
    p = PARTICIPANTS["P1"]
    ns = [implied_experimental_n(p, m) for m in ("stride_m", "cadence_hz", "amplitude_mm")]
    assert all(50 < n < 55 for n in ns), ns
    chk = paper_ci_check(p)
    assert np.all((chk["width_ratio"] > 2.4) & (chk["width_ratio"] < 2.8))


@pytest.mark.parametrize("overrides", [{"k": 1e6}, {"c": 40000.0}, {"c": 1e5}, {"k": 2e5, "c": 5000.0}])
def test_stiff_and_damped_legs_agree(overrides):
    """The fast step shrinks with sqrt(k/m) + c/m (kernel.STIFF_STEP): extreme but allowed k and c
    give the reference integrator's outcome too."""
    fast = simulate("P1", weights=(1.0, 1.0, 1.0), duration_s=3.0, **overrides)
    ref = simulate("P1", weights=(1.0, 1.0, 1.0), duration_s=3.0, integrator="reference", **overrides)
    assert fast.status == ref.status
    n = min(fast.n_complete, ref.n_complete)
    assert np.abs(fast.records[:n, K.R_APEX_Y] - ref.records[:n, K.R_APEX_Y]).max(initial=0.0) <= 1e-7
    assert np.abs(fast.records[:n, K.R_TD_X] - ref.records[:n, K.R_TD_X]).max(initial=0.0) <= 1e-7
