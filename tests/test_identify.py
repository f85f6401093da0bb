"""Identification of SLIP parameters from treadmill trials: recovery on synthetic
trials, the participant TOML, the CLI and every bad-input case."""

import math

import numpy as np
import pytest

from slip_env import get_participant, load_participant, simulate
from slip_env.cli.identify import cli_identify
from slip_env.identify import (CONTACT_RULES, IdentificationError, IdentifyConfig, check_physical, identify,
                               nearest_participant, read_trial, to_participant)
from slip_env.model.participants import save_participant
from slip_env.identify.synthetic import CSV_COLUMNS, NOISY, synthetic_trial, write_synthetic_trial, write_trial_csv

# Short trials keep the tests fast (the 2 min trials are in benchmarks/bench_identify.py).
TRIAL_S = 30.0


def rel(a, b):
    return abs(a / b - 1.0)


@pytest.fixture(scope="module")
def trials():
    cache = {}

    def get(name, noise=(0.0, 0.0), duration_s=TRIAL_S, **kw):
        key = (name, tuple(noise), duration_s, tuple(sorted(kw.items())))
        if key not in cache:
            cache[key] = synthetic_trial(name, duration_s=duration_s, noise=noise, **kw)
        return cache[key]

    return get


@pytest.fixture(scope="module")
def p1_csv(tmp_path_factory, trials):
    path = tmp_path_factory.mktemp("trial") / "p1.csv"
    cols, truth = trials("P1")
    write_trial_csv(cols, path)
    return path, truth


def check_targets(ident, truth):
    e = ident.experiment
    assert ident.n_steps == truth["n_steps"]
    assert abs(e.stride_m - truth["stride_m"]) < 1e-3
    assert abs(e.cadence_hz - truth["cadence_hz"]) < 0.01
    assert abs(e.amplitude_mm - truth["amplitude_mm"]) < 1.0
    # and against the run's own summary (its last 20 s, inside the trial)
    s = truth["summary"]
    assert abs(e.stride_m - s["stride_m"]) < 1e-3
    assert abs(e.cadence_hz - s["cadence_hz"]) < 0.01
    assert abs(e.amplitude_mm - s["amplitude_mm"]) < 1.0


# --------------------------------------------------------------------------- apex speed
def test_impulse_apex_speed_recovers_the_simulators(trials):
    """In the simulator's own trial the COG is the centre of mass, so ``apex_speed="impulse"`` (from
    the horizontal GRF) and ``"cog"`` (the COG's mid-flight slope) both give the simulated apex speed."""
    for noise in ((0.0, 0.0), NOISY):
        cols, truth = trials("P1", noise=noise)
        a = identify(cols)
        assert a.apex_speed == "cog" and a.cog_apex_speed_mps == a.vx0_mps  # auto: a centre of mass's COG
        c = identify(cols, config=IdentifyConfig(apex_speed="cog"))
        assert (c.vx0_mps, c.flight_energy_j, c.k_n_per_m, c.apex_speed) == (a.vx0_mps, a.flight_energy_j,
                                                                              a.k_n_per_m, "cog")
        b = identify(cols, config=IdentifyConfig(apex_speed="impulse"))
        assert abs(b.vx0_mps - truth["apex_speed_mps"]) < 5e-4 and abs(a.vx0_mps - truth["apex_speed_mps"]) < 5e-4
        assert b.k_n_per_m == a.k_n_per_m and b.y0_m == a.y0_m and b.vx0_mps != a.vx0_mps
    with pytest.raises(ValueError, match="apex_speed must be one of auto, cog, impulse"):
        IdentifyConfig(apex_speed="pelvis")


# --------------------------------------------------------------------------- recovery
@pytest.mark.parametrize("name", ["P1", "P2", "P3", "P4"])
def test_recovery_noise_free(trials, name):
    cols, truth = trials(name)
    ident = identify(cols)
    assert rel(ident.k_n_per_m, truth["k_n_per_m"]) < 0.01
    assert rel(ident.c_ns_per_m, truth["c_ns_per_m"]) < 0.01
    assert rel(ident.l0_m, truth["l0_m"]) < 0.01
    assert rel(ident.mass_kg, truth["mass_kg"]) < 1e-3
    assert rel(ident.f_push_n, truth["f_in_n"]) < 0.02
    assert abs(ident.theta0_deg - truth["theta_deg"]) < 0.1
    assert abs(ident.y0_m - truth["apex_height_m"]) < 1e-4
    assert abs(ident.vx0_mps - truth["apex_speed_mps"]) < 1e-3
    assert abs(ident.flight_energy_j - truth["energy_j"]) < 0.5
    assert ident.r2 > 0.9999
    check_targets(ident, truth)


@pytest.mark.parametrize("name", ["P1", "P3"])
def test_recovery_noisy(trials, name):
    cols, truth = trials(name, NOISY)
    ident = identify(cols)
    assert rel(ident.k_n_per_m, truth["k_n_per_m"]) < 0.03
    assert rel(ident.c_ns_per_m, truth["c_ns_per_m"]) < 0.03
    assert rel(ident.l0_m, truth["l0_m"]) < 0.03
    check_targets(ident, truth)


def test_mass_option_overrides_grf_estimate(trials):
    cols, _ = trials("P1")
    assert identify(cols, mass_kg=80.0).mass_kg == 80.0
    assert identify(cols).mass_source.startswith("mean vertical GRF")


def test_literal_pipeline_is_biased_by_the_filter(trials):
    """Eq. 11 on the 20 Hz filtered force with an unfiltered model: the smeared force steps bias c
    by tens of percent -- the reason for the filter-matched model (measured, see the bench)."""
    cols, truth = trials("P1")
    literal = identify(cols, config=IdentifyConfig(filter_model=False))
    matched = identify(cols)
    assert rel(literal.c_ns_per_m, truth["c_ns_per_m"]) > 0.1
    assert rel(matched.c_ns_per_m, truth["c_ns_per_m"]) < 0.01
    assert literal.r2 < matched.r2


def test_over_ground_trial_with_belt_speed_zero(trials):
    cols_t, _ = trials("P4")
    cols_g, truth = trials("P4", belt_speed_mps=0.0)
    # treadmill frame: the COP moves backwards with the belt during stance
    st = np.hypot(cols_t["grf_x_n"], cols_t["grf_y_n"]) > 0
    v_cop = np.diff(cols_t["cop_x_m"])[st[1:] & st[:-1]] / np.diff(cols_t["time_s"])[0]
    np.testing.assert_allclose(v_cop, -truth["v_ref_mps"], atol=1e-6)
    a = identify(cols_t)
    b = identify(cols_g, belt_speed_mps=0.0)
    assert b.k_n_per_m == pytest.approx(a.k_n_per_m, rel=1e-6)
    assert b.experiment.stride_m == pytest.approx(a.experiment.stride_m, abs=1e-7)
    # the wrong frame is refused, not fitted as a runner of twice (or zero) the speed
    with pytest.raises(IdentificationError, match=r"cog_x_m moves \+2.22 m/s on average, but on a treadmill"):
        identify(cols_g)
    with pytest.raises(IdentificationError, match="the runner stays in place, as on a treadmill, but the belt speed"):
        identify(cols_t, belt_speed_mps=0.0)


def test_noise_is_reproducible():
    a, _ = synthetic_trial("P2", duration_s=2.0, noise=NOISY, seed=3, warmup_s=1.0)
    b, _ = synthetic_trial("P2", duration_s=2.0, noise=NOISY, seed=3, warmup_s=1.0)
    c, _ = synthetic_trial("P2", duration_s=2.0, noise=NOISY, seed=4, warmup_s=1.0)
    assert all(np.array_equal(a[k], b[k]) for k in CSV_COLUMNS)
    assert not np.array_equal(a["grf_y_n"], c["grf_y_n"])


def test_contact_rules_and_config_validation(trials):
    assert CONTACT_RULES == ("leg_length", "threshold")
    with pytest.raises(ValueError, match="contact_rule"):
        IdentifyConfig(contact_rule="magic")
    with pytest.raises(ValueError, match="amplitude"):
        IdentifyConfig(amplitude="rms")
    with pytest.raises(ValueError, match="cutoff_hz"):
        IdentifyConfig(cutoff_hz=0.0)


# --------------------------------------------------------------------------- participant TOML
def test_toml_round_trip_and_simulate(tmp_path, trials):
    cols, truth = trials("P2")
    ident = identify(cols)
    p = to_participant(ident, name="runner")
    assert p.k_n_per_m == ident.k_n_per_m and p.l0_m == ident.l0_m and p.c_ns_per_m == ident.c_ns_per_m
    assert p.table4_weights == (1.0, 1.0, 1.0)
    assert p.table4_e_ref_j == ident.flight_energy_j
    assert p.f_in0_n == ident.f_push_n
    assert p.experiment == ident.experiment
    near = nearest_participant(ident.mass_kg)
    assert near.name == "P2" and p.base_gains == near.base_gains and "P2" in p.base_gains_source
    assert p.e_min_j == pytest.approx(p.e_min_formula_j(), rel=1e-12)
    path = tmp_path / "runner.toml"
    save_participant(p, path, "comment")
    assert load_participant(path) == p
    assert get_participant(str(path)) == p
    run = simulate(str(path), duration_s=60.0)
    assert run.status == "ok" and run.summary.settled
    assert run.summary.speed_mps == pytest.approx(p.v_ref_mps, rel=1e-3)
    # the trial's amplitude is the fourth tactic's reference (issue "a potential-energy tactic")
    from slip_env.model import kernel as K
    from slip_env.model.options import ModelOptions

    run4 = simulate(str(path), duration_s=2.0, options=ModelOptions(potential_tactic="landing_angle"))
    assert run4.params[K.P_AREF] == ident.experiment.amplitude_mm * 1e-3
    assert abs(ident.experiment.amplitude_mm - truth["amplitude_mm"]) < 1.0


def test_nearest_participant_by_mass():
    assert nearest_participant(50.0).name == "P4"
    assert nearest_participant(65.0).name == "P3"
    assert nearest_participant(72.1).name == "P1"
    assert nearest_participant(71.7).name == "P2"


# --------------------------------------------------------------------------- CLI
def test_cli_end_to_end(tmp_path, p1_csv, capsys):
    csv, truth = p1_csv
    out = tmp_path / "runner.toml"
    png = tmp_path / "fit.png"
    rc = cli_identify(["--csv", str(csv), "--out", str(out), "--plot", str(png)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert png.stat().st_size > 10_000
    p = get_participant(str(out))
    assert p.name == "runner"
    assert rel(p.k_n_per_m, truth["k_n_per_m"]) < 0.01
    text = out.read_text()
    assert "R^2 = " in text and "base_gains_source" in text and "complete steps" in text
    assert "wrote" in captured.out and "R^2" in captured.out
    assert simulate(str(out), duration_s=10.0).status == "ok"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["fit.png", "runner.toml"]  # no temp files left


def test_cli_mass_and_v_ref_options(tmp_path, p1_csv, capsys):
    csv, _ = p1_csv
    out = tmp_path / "r.toml"
    assert cli_identify(["--csv", str(csv), "--out", str(out), "--mass", "70", "--v-ref", "2.22", "--name", "x"]) == 0
    p = load_participant(out)
    assert p.mass_kg == 70.0 and p.name == "x" and p.v_ref_mps == 2.22


def _bad(tmp_path, capsys, cols=None, text=None, extra=(), name="bad.csv"):
    csv = tmp_path / name
    if text is not None:
        csv.write_text(text)
    elif cols is not None:
        write_trial_csv(cols, csv)
    out = tmp_path / "out.toml"
    png = tmp_path / "out.png"
    rc = cli_identify(["--csv", str(csv), "--out", str(out), "--plot", str(png), *extra])
    err = capsys.readouterr().err
    assert rc == 2
    assert not out.exists() and not png.exists()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("python -m slip_env identify: error: ")
    return lines[0]


def _csv_text(cols, header=None):
    header = header or list(CSV_COLUMNS)
    rows = np.column_stack([cols[c] for c in CSV_COLUMNS])
    return ",".join(header) + "\n" + "\n".join(",".join(f"{v:.10g}" for v in r) for r in rows) + "\n"


@pytest.fixture(scope="module")
def short_cols():
    """8 s of P1: enough steps for every check except the ones a test breaks on purpose."""
    cols, _ = synthetic_trial("P1", duration_s=8.0, warmup_s=30.0)
    return cols


def test_bad_missing_column(tmp_path, capsys, short_cols):
    cols = {k: v for k, v in short_cols.items()}
    header = [c for c in CSV_COLUMNS if c != "cop_x_m"]
    rows = np.column_stack([cols[c] for c in header])
    text = ",".join(header) + "\n" + "\n".join(",".join(f"{v:.10g}" for v in r) for r in rows) + "\n"
    msg = _bad(tmp_path, capsys, text=text)
    assert "missing column" in msg and "cop_x_m" in msg


def test_bad_misnamed_column(tmp_path, capsys, short_cols):
    header = ["time_s", "grf_x_n", "grf_y", "cop_x_m", "cog_x_m", "cog_y_m"]
    msg = _bad(tmp_path, capsys, text=_csv_text(short_cols, header))
    assert "grf_y_n" in msg and "'grf_y'" in msg


def test_extra_columns_ignored(tmp_path, capsys, short_cols):
    import pandas as pd

    df = pd.DataFrame({c: short_cols[c] for c in CSV_COLUMNS})
    df.insert(2, "marker_z_m", 0.5)
    csv = tmp_path / "extra.csv"
    df.to_csv(csv, index=False)
    data = read_trial(csv)
    assert set(data) == set(CSV_COLUMNS)
    assert np.array_equal(data["grf_y_n"], df["grf_y_n"].to_numpy())


def test_bad_non_monotonic_time(tmp_path, capsys, short_cols):
    cols = dict(short_cols)
    t = cols["time_s"].copy()
    t[100], t[101] = t[101], t[100]
    cols["time_s"] = t
    assert "not strictly increasing" in _bad(tmp_path, capsys, cols)


def test_bad_non_uniform_time(tmp_path, capsys, short_cols):
    cols = {k: np.delete(v, np.arange(500, 520)) for k, v in short_cols.items()}  # a 20 ms gap
    assert "not uniformly sampled" in _bad(tmp_path, capsys, cols)


def test_bad_nan_sample(tmp_path, capsys, short_cols):
    cols = dict(short_cols)
    g = cols["grf_y_n"].copy()
    g[1234] = np.nan
    cols["grf_y_n"] = g
    msg = _bad(tmp_path, capsys, cols)
    assert "grf_y_n" in msg and "NaN" in msg and "row 1235" in msg


def test_bad_non_numeric(tmp_path, capsys, short_cols):
    text = _csv_text(short_cols).replace("\n0.1,", "\n0.1x,", 1)
    assert "time_s" in _bad(tmp_path, capsys, text=text)


def test_bad_no_stance(tmp_path, capsys, short_cols):
    cols = dict(short_cols)
    cols["grf_x_n"] = np.zeros_like(cols["grf_x_n"])
    cols["grf_y_n"] = np.full_like(cols["grf_y_n"], 20.0)
    assert "no stance found" in _bad(tmp_path, capsys, cols)


def test_bad_too_few_steps(tmp_path, capsys):
    cols, truth = synthetic_trial("P1", duration_s=3.0, warmup_s=30.0)
    assert truth["n_steps"] < 10
    msg = _bad(tmp_path, capsys, cols)
    assert f"only {truth['n_steps']} complete step" in msg and "at least 10" in msg


def test_bad_low_rate(tmp_path, capsys):
    cols, _ = synthetic_trial("P1", duration_s=8.0, warmup_s=30.0, rate_hz=100.0)
    assert "below 200 Hz" in _bad(tmp_path, capsys, cols)


def test_bad_non_physical_fit(tmp_path, capsys, short_cols):
    """Leg force growing with leg length (F' = const - F in stance): k < 0."""
    cols = dict(short_cols)
    fx, fy = cols["grf_x_n"], cols["grf_y_n"]
    f = np.hypot(fx, fy)
    st = f > 0
    scale = np.where(st, (f.max() + 100.0 - f) / np.where(st, f, 1.0), 0.0)
    cols["grf_x_n"], cols["grf_y_n"] = fx * scale, fy * scale
    msg = _bad(tmp_path, capsys, cols)
    assert "non-physical fit" in msg and "k = -" in msg


@pytest.mark.parametrize("k, c, l0, label", [(0.0, 100.0, 1.0, "k"), (-5.0, 100.0, 1.0, "k"),
                                             (2e4, -1.0, 1.0, "c"), (2e4, 100.0, 0.0, "L0"),
                                             (2e4, 100.0, -1.0, "L0"), (math.nan, 1.0, 1.0, "k")])
def test_check_physical(k, c, l0, label):
    with pytest.raises(IdentificationError, match=f"non-physical fit: {label} = "):
        check_physical(k, c, l0)


def test_check_physical_accepts_zero_damping():
    check_physical(2e4, 0.0, 1.0)


@pytest.mark.parametrize("extra, fragment", [
    (["--mass", "-3"], "--mass"), (["--v-ref", "0"], "--v-ref"), (["--belt-speed", "nan"], "--belt-speed"),
    (["--mass", "abc"], "--mass"),
])
def test_bad_cli_values(tmp_path, capsys, short_cols, extra, fragment):
    assert fragment in _bad(tmp_path, capsys, short_cols, extra=extra)


def test_bad_paths(tmp_path, capsys, short_cols):
    csv = tmp_path / "ok.csv"
    write_trial_csv(short_cols, csv)
    assert cli_identify(["--csv", str(tmp_path / "nope.csv"), "--out", str(tmp_path / "o.toml")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert cli_identify(["--csv", str(csv), "--out", str(tmp_path / "o.txt")]) == 2
    assert ".toml" in capsys.readouterr().err
    assert cli_identify(["--csv", str(csv), "--out", str(tmp_path / "no" / "o.toml")]) == 2
    assert "directory" in capsys.readouterr().err
    assert cli_identify(["--out", str(tmp_path / "o.toml")]) == 2
    assert "--csv" in capsys.readouterr().err
    assert not (tmp_path / "o.toml").exists()


def test_bad_synthetic_arguments():
    with pytest.raises(ValueError, match="noise"):
        synthetic_trial("P1", duration_s=1.0, noise=(0.01,))
    with pytest.raises(ValueError, match="duration_s"):
        synthetic_trial("P1", duration_s=0.0)
    with pytest.raises(ValueError, match="belt_speed_mps"):
        synthetic_trial("P1", duration_s=1.0, belt_speed_mps=-1.0)


def test_write_synthetic_trial_file(tmp_path):
    path = tmp_path / "t.csv"
    truth = write_synthetic_trial("P4", path, duration_s=2.0, warmup_s=1.0)
    data = read_trial(path)
    assert data["time_s"][0] == 0.0 and data["time_s"][-1] == pytest.approx(2.0, abs=1e-3)
    assert truth["participant"] == "P4" and truth["belt_speed_mps"] == 2.22
    assert path.read_text().splitlines()[0] == ",".join(CSV_COLUMNS)


# --------------------------------------------------------------------------- frame, units, output names
def _mirrored(cols):
    """The same trial with its x axis running backwards."""
    return {c: (-v if c in ("grf_x_n", "cop_x_m", "cog_x_m") else v) for c, v in cols.items()}


def test_bad_mirrored_x_axis(tmp_path, capsys, short_cols):
    """A treadmill trial whose x axis runs backwards: refused (fitted, a 30 s P1 trial gave k +16.8 %, c +73 %)."""
    msg = _bad(tmp_path, capsys, _mirrored(short_cols))
    assert "runs towards -x" in msg and "negate grf_x_n, cop_x_m and cog_x_m" in msg


def test_bad_mirrored_over_ground_trial(tmp_path, capsys):
    cols, _ = synthetic_trial("P1", duration_s=8.0, warmup_s=30.0, belt_speed_mps=0.0)
    assert "runs towards -x" in _bad(tmp_path, capsys, _mirrored(cols), extra=["--belt-speed", "0"])
    assert cli_identify(["--csv", str(_write(tmp_path, cols)), "--out", str(tmp_path / "ok.toml"),
                         "--belt-speed", "0"]) == 0  # the same trial the right way round is fine


def test_bad_frame_belt_speed_given_twice(tmp_path, capsys):
    """Positions already in the belt frame (here: over ground) read with the default belt speed:
    refused in one line (accepted, they wrote a runner of twice the stride and speed)."""
    cols, _ = synthetic_trial("P1", duration_s=8.0, warmup_s=30.0, belt_speed_mps=0.0)
    msg = _bad(tmp_path, capsys, cols)
    assert "cog_x_m moves +2.2" in msg and "need belt speed 0 (--belt-speed 0)" in msg


def test_bad_duplicated_column(tmp_path, capsys, short_cols):
    """A column given twice: refused by name (a parser would silently use one of them)."""
    csv = _write(tmp_path, short_cols)
    lines = csv.read_text().splitlines()
    lines[0] += ",cog_x_m"
    lines[1:] = [ln + ",0.0" for ln in lines[1:]]
    msg = _bad(tmp_path, capsys, text="\n".join(lines) + "\n")
    assert "column(s) 'cog_x_m' appear more than once in the header" in msg


def _write(tmp_path, cols):
    path = tmp_path / "trial.csv"
    write_trial_csv(cols, path)
    return path


def test_direction_check_accepts_noisy_trials(trials):
    from slip_env.identify.stances import check_running_direction, filter_trial, find_stances
    from slip_env.identify.trial import validate_trial

    cols, _ = trials("P3", NOISY)
    sig = filter_trial(cols, validate_trial(cols), 2.22, IdentifyConfig())
    complete = find_stances(sig, IdentifyConfig())
    check_running_direction(sig, complete)  # raises if wrong
    m = _mirrored(cols)
    with pytest.raises(IdentificationError, match=rf"in {len(complete)} of {len(complete)} stances"):
        check_running_direction(filter_trial(m, validate_trial(m), 2.22, IdentifyConfig()), complete)


def test_bad_overflowing_positions_one_line_and_no_lapack_noise(tmp_path, capfd, short_cols):
    """Positions x 1e300: a range error naming the column, and nothing else on stderr (LAPACK
    writes its noise to the file descriptor, hence capfd)."""
    cols = {c: (v * 1e300 if c.endswith("_m") else v) for c, v in short_cols.items()}
    rc = cli_identify(["--csv", str(_write(tmp_path, cols)), "--out", str(tmp_path / "o.toml")])
    err = capfd.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1, err
    assert "column cop_x_m must be in [-10000, 10000] m" in err and not (tmp_path / "o.toml").exists()


@pytest.mark.parametrize("column, scale, words", [("cog_y_m", 1e3, "column cog_y_m must be in (0, 5] m, got 973"),
                                                  ("grf_y_n", 1e6, "column grf_y_n must be in [-100000, 100000] N")])
def test_bad_units(tmp_path, capsys, short_cols, column, scale, words):
    cols = dict(short_cols)
    cols[column] = cols[column] * scale
    assert words in _bad(tmp_path, capsys, cols)


def test_output_names_long_and_too_long(tmp_path, capsys, short_cols):
    """A 250-byte --out name is written; a 256-byte one fails before any work, naming the user's
    path (not a temporary name)."""
    csv = _write(tmp_path, short_cols)
    ok = tmp_path / ("r" * 245 + ".toml")
    # (--name: the default, the file's stem, would be longer than a runner's name may be, 64)
    assert cli_identify(["--csv", str(csv), "--out", str(ok), "--name", "long"]) == 0
    assert load_participant(ok).name == "long"
    capsys.readouterr()
    bad = tmp_path / ("s" * 251 + ".toml")
    assert cli_identify(["--csv", str(csv), "--out", str(bad), "--name", "long"]) == 2
    cap = capsys.readouterr()
    assert cap.out == "" and len(cap.err.strip().splitlines()) == 1
    assert f"--out '{bad}'" in cap.err and "longer than 255 bytes" in cap.err and ".tmp-" not in cap.err
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([csv.name, ok.name])
