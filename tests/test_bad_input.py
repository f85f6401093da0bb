"""Bad input: a ValueError naming the parameter and its allowed range,
and on the command line a one-line error with exit status 2. Never a NaN, a hang or a
silent clip."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from slip_env import ModelOptions, get_participant, load_participant, simulate, simulate_batch
from slip_env.cli import main
from slip_env.model.participants import parse_set

from real_trials import copied_files

NONFINITE = [math.nan, math.inf, -math.inf]


# --------------------------------------------------------------------------- Python API
def test_unknown_participant_lists_known_ones():
    with pytest.raises(ValueError, match=r"unknown participant 'P9'.*P1, P2, P3, P4"):
        get_participant("P9")
    with pytest.raises(ValueError, match=r"unknown participant"):
        simulate("nobody")


@pytest.mark.parametrize("alias,field,value,rng", [
    ("m", "mass_kg", 0.0, r"\(0, 500\]"), ("m", "mass_kg", -70.0, r"\(0, 500\]"),
    ("k", "k_n_per_m", 0.0, r"\(0, 1e\+06\]"), ("k", "k_n_per_m", -1.0, r"\(0, 1e\+06\]"),
    ("L0", "l0_m", 0.0, r"\(0, 3\]"), ("L0", "l0_m", -1.0, r"\(0, 3\]"),
    ("c", "c_ns_per_m", -1.0, r"\[0, 100000\]"),
])
def test_physical_parameter_ranges(alias, field, value, rng):
    with pytest.raises(ValueError, match=field + r" must be finite and in " + rng):
        simulate("P1", duration_s=1.0, **{alias: value})
    with pytest.raises(ValueError, match=field + r" must be finite and in " + rng):
        get_participant("P1").replace(**{field: value})


@pytest.mark.parametrize("bad", NONFINITE)
@pytest.mark.parametrize("alias,field", [("m", "mass_kg"), ("k", "k_n_per_m"), ("c", "c_ns_per_m"),
                                         ("L0", "l0_m"), ("theta0", "theta0_deg"), ("vx0", "vx0_mps"),
                                         ("y0", "y0_m"), ("K_k", "k_k_base"), ("K_theta", "k_theta_base"),
                                         ("K_f", "k_f_base"), ("v_ref", "v_ref_mps")])
def test_nonfinite_participant_values(alias, field, bad):
    with pytest.raises(ValueError, match=field + r" must be finite and in [\[(]"):
        simulate("P1", duration_s=1.0, **{alias: bad})


@pytest.mark.parametrize("weights,label", [((2.1, 1, 1), "w_k"), ((1, -0.1, 1), "w_theta"),
                                           ((1, 1, 2.0001), "w_f"), ((math.nan, 1, 1), "w_k"),
                                           ((1, math.inf, 1), "w_theta")])
def test_weights_outside_range(weights, label):
    with pytest.raises(ValueError, match=rf"weights\.{label} must be finite and in \[0, 2\]"):
        simulate("P1", weights=weights, duration_s=1.0)


def test_weights_shape_and_batch():
    with pytest.raises(ValueError, match=r"3 entries"):
        simulate("P1", weights=(1, 1), duration_s=1.0)
    with pytest.raises(ValueError, match=r"weights must be finite and in \[0, 2\]"):
        simulate_batch("P1", np.array([[1.0, 2.5, 1.0]]), np.array([930.0]), duration_s=1.0)
    with pytest.raises(ValueError, match=r"e_ref_j must be finite"):
        simulate_batch("P1", np.array([[1.0, 1.0, 1.0]]), np.array([math.nan]), duration_s=1.0)


@pytest.mark.parametrize("kw,msg", [
    (dict(e_ref_j=math.nan), r"e_ref_j must be finite and in \(0, 100000\]"),
    (dict(e_ref_j=0.0), r"e_ref_j must be finite and in \(0, 100000\]"),
    (dict(duration_s=0.0), r"duration_s must be finite and in \(0, 3600\]"),
    (dict(duration_s=math.inf), r"duration_s must be finite and in \(0, 3600\]"),
    (dict(integrator="rk4"), r"integrator must be one of fast, reference"),
])
def test_run_arguments(kw, msg):
    with pytest.raises(ValueError, match=msg):
        simulate("P1", **kw)


@pytest.mark.parametrize("kw,msg", [
    (dict(dt_s=math.nan), r"dt_s must be finite and in \[0.0001, 0.05\]"),
    (dict(dt_s=0.5), r"dt_s must be finite and in \[0.0001, 0.05\]"),
    (dict(window_s=0.0), r"window_s must be finite and in \(0, 3600\]"),
    (dict(theta_sign="up"), r"theta_sign must be one of reversed, printed"),
    (dict(speed_measure="foot"), r"speed_measure must be one of apex, touchdown"),
])
def test_model_options(kw, msg):
    with pytest.raises(ValueError, match=msg):
        ModelOptions(**kw)


@pytest.mark.parametrize("items,msg", [
    (["k"], r"--set expects name=value, got 'k'"),
    (["k=abc"], r"--set k: value must be a number, got 'abc'"),
    (["k="], r"--set k: value must be a number"),
    (["foo=1"], r"unknown participant parameter 'foo'; allowed: .*\bk\b"),
    (["=1"], r"unknown participant parameter ''"),
    (["k=nan"], r"k must be finite and in \(0, 1e\+06\]"),
    (["m=-3"], r"m must be finite and in \(0, 500\]"),
    (["c=-0.5"], r"c must be finite and in \[0, 100000\]"),
])
def test_malformed_set(items, msg):
    with pytest.raises(ValueError, match=msg):
        parse_set(items)


@pytest.mark.parametrize("text,msg", [
    ('base = "P1"\nk = = 3\n', r"is not valid TOML"),
    ('base = "P1"\nfoo = 3\n', r"unknown participant parameter 'foo'"),
    ('base = "P1"\nk = -5\n', r"k_n_per_m must be finite and in \(0, 1e\+06\]"),
    ('base = "P1"\nk = nan\n', r"k_n_per_m must be finite and in \(0, 1e\+06\]"),
    ('base = "P1"\nc = -inf\n', r"c_ns_per_m must be finite and in \[0, 100000\]"),
    ('base = "P1"\ntable4_weights = [1, 3, 1]\n', r"table4_weights\.w_theta must be finite and in \[0, 2\]"),
    ('base = "P7"\n', r"unknown participant 'P7'"),
    ('k = 3\n', r"needs a 'name'"),
    ('name = "X"\nk = 3\n', r"missing participant parameters: .*mass_kg"),
])
def test_malformed_toml(tmp_path, text, msg):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=msg):
        load_participant(path)
    with pytest.raises(ValueError, match=msg):
        get_participant(str(path))


EXPERIMENT = "stride_m = 0.8\nstride_sd_m = 0.02\ncadence_hz = 2.7\ncadence_sd_hz = 0.02\namplitude_mm = 45.0\n"


@pytest.mark.parametrize("table,msg", [
    (EXPERIMENT.replace("0.8", '"x"') + "amplitude_sd_mm = 1.0\n",
     r"experiment\.stride_m must be a number in \(0, 10000\], got 'x'"),
    (EXPERIMENT + "amplitude_sd_mm = -1.0\n", r"experiment\.amplitude_sd_mm must be finite and in \[0, 10000\]"),
    (EXPERIMENT, r"experiment lacks amplitude_sd_mm"),
    ('stride_m = "x"\n', r"experiment lacks stride_sd_m, cadence_hz"),
    (EXPERIMENT + "amplitude_sd_mm = 1.0\nspeed = 2\n", r"experiment: unknown key\(s\) speed; keys: stride_m"),
])
def test_malformed_experiment_table_names_the_key(tmp_path, table, msg):
    path = tmp_path / "bad.toml"
    path.write_text('base = "P1"\n[experiment]\n' + table)
    with pytest.raises(ValueError, match=msg):
        load_participant(path)


def test_toml_base_cycles_are_one_line_errors(tmp_path, capsys, monkeypatch):
    """``base`` naming the file itself, or a chain of files returning to one: a ValueError naming
    the chain, not a RecursionError; on the command line one line, exit 2."""
    monkeypatch.chdir(tmp_path)  # a relative base is relative to the working directory
    (tmp_path / "self.toml").write_text('base = "self.toml"\n')
    (tmp_path / "a.toml").write_text('base = "b.toml"\n')
    (tmp_path / "b.toml").write_text('base = "a.toml"\nk = 30000\n')
    (tmp_path / "c.toml").write_text(f'base = "{tmp_path / "a.toml"}"\n')
    with pytest.raises(ValueError, match=r"participant file 'self.toml': its base chain is a cycle \(.*self.toml -> "
                                         r".*self.toml\)"):
        load_participant("self.toml")
    with pytest.raises(ValueError, match=r"its base chain is a cycle \(.*a.toml -> .*b.toml -> .*a.toml\)"):
        get_participant("a.toml")
    with pytest.raises(ValueError, match=r"its base chain is a cycle"):
        get_participant("c.toml")
    for name in ("self.toml", "b.toml"):
        assert "its base chain is a cycle" in _cli_error(capsys, ["simulate", "--participant", name])
    (tmp_path / "d.toml").write_text('base = "e.toml"\nname = "D"\n')  # a chain without a cycle is fine
    (tmp_path / "e.toml").write_text('base = "P2"\nk = 26000\n')
    d = get_participant("d.toml")
    assert (d.name, d.k_n_per_m, d.mass_kg) == ("D", 26000.0, 71.6)


def test_missing_toml_file(tmp_path):
    with pytest.raises(ValueError, match=r"does not exist"):
        get_participant(str(tmp_path / "none.toml"))


def test_non_numeric_value_names_range(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('base = "P1"\nk = "abc"\n')
    with pytest.raises(ValueError, match=r"k_n_per_m must be .*\(0, 1e\+06\]"):
        load_participant(path)


def test_toml_boolean_rejected(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('base = "P1"\nk = true\n')
    with pytest.raises(ValueError, match=r"k_n_per_m"):
        load_participant(path)


def test_directory_as_participant_path(tmp_path):
    with pytest.raises(ValueError):
        get_participant(str(tmp_path) + "/")


def test_batch_rejects_bad_rows_naming_row_and_range():
    from slip_env import simulate_batch

    with pytest.raises(ValueError, match=r"e_ref_j must be finite and in \(0, 100000\] J; row 1"):
        simulate_batch("P1", np.ones((2, 3)), np.array([900.0, 2e5]))
    with pytest.raises(ValueError, match=r"weights must be finite and in \[0, 2\]; row 0"):
        simulate_batch("P1", np.array([[1.0, 2.5, 1.0]]), np.array([900.0]))


# --------------------------------------------------------------------------- command line
def _cli_error(capsys, argv):
    rc = main(argv)
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert rc == 2, (rc, cap.err)
    assert len(lines) == 1, cap.err
    command = f" {argv[0]}" if argv and argv[0] in ("simulate", "reproduce", "identify", "calibrate") else ""
    assert lines[0].startswith(f"python -m slip_env{command}: error: "), lines[0]
    return lines[0]


@pytest.mark.parametrize("argv,needle", [
    (["simulate", "--participant", "P9"], "known: P1, P2, P3, P4"),
    (["simulate", "--set", "m=0"], "m must be finite and in (0, 500]"),
    (["simulate", "--set", "k=-1"], "k must be finite and in (0, 1e+06]"),
    (["simulate", "--set", "L0=0"], "L0 must be finite and in (0, 3]"),
    (["simulate", "--set", "c=-1"], "c must be finite and in [0, 100000]"),
    (["simulate", "--set", "k=nan"], "k must be finite"),
    (["simulate", "--set", "k=inf"], "k must be finite"),
    (["simulate", "--set", "k"], "--set expects name=value"),
    (["simulate", "--set", "k=abc"], "--set k: value must be a number"),
    (["simulate", "--set", "bogus=1"], "unknown participant parameter 'bogus'"),
    (["simulate", "--weights", "0.6,2.2,0.6"], "weights.w_theta must be finite and in [0, 2]"),
    (["simulate", "--weights", "0.6,1.2"], "--weights must be three comma-separated numbers"),
    (["simulate", "--weights", "nan,1,1"], "weights.w_k must be finite and in [0, 2]"),
    (["simulate", "--weights", "-0.1,1,1"], "weights.w_k must be finite and in [0, 2], got -0.1"),
    (["simulate", "--weights", "1,-.5,1"], "weights.w_theta must be finite and in [0, 2], got -0.5"),
    (["simulate", "--weights", "-1"], "--weights must be three comma-separated numbers"),
    (["simulate", "--e-ref", "-5"], "e_ref_j must be finite and in (0, 100000]"),
    (["simulate", "--e-ref", "abc"], "e_ref_j must be a number in (0, 100000]"),
    (["simulate", "--duration", "inf"], "duration_s must be finite and in (0, 3600]"),
    (["simulate", "--dt", "1"], "dt_s must be finite and in [0.0001, 0.05]"),
    (["simulate", "--dt", "fast"], "dt_s must be a number in [0.0001, 0.05]"),
    (["simulate", "--theta-sign", "up"], "theta_sign must be one of reversed, printed"),
    (["simulate", "--integrator", "rk4"], "invalid choice: 'rk4'"),
    (["simulate", "--bogus"], "unrecognized arguments: --bogus"),
    (["reproduce", "--duration", "0"], "duration_s must be finite and in (0, 3600]"),
    (["reproduce", "--window", "-1"], "window_s must be finite and in (0, 3600]"),
    (["frobnicate"], "invalid choice: 'frobnicate'"),
    ([], "a command is required"),
])
def test_cli_one_line_errors(capsys, argv, needle):
    assert needle in _cli_error(capsys, argv)


def test_cli_bad_toml_and_paths(capsys, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('base = "P1"\nk = = 3\n')
    assert "is not valid TOML" in _cli_error(capsys, ["simulate", "--participant", str(bad)])
    neg = tmp_path / "neg.toml"
    neg.write_text('base = "P1"\nL0 = -1\n')
    assert "l0_m must be finite and in (0, 3]" in _cli_error(capsys, ["simulate", "--participant", str(neg)])
    assert "does not exist" in _cli_error(capsys, ["simulate", "--participant", str(tmp_path / "no.toml")])
    line = _cli_error(capsys, ["simulate", "--duration", "1", "--json", str(tmp_path / "no" / "dir" / "x.json")])
    assert "cannot write" in line


@pytest.mark.parametrize("extra, why", [
    (["--lookahead", "safety", "--rollout-bases", "distilled"], "with --lookahead safety"),
    (["--lookahead-strides", "0", "--rollout-bases=distilled"], "with --lookahead-strides 0"),
])
def test_tune_refuses_rollout_bases_that_would_have_no_effect(extra, why, tmp_path):
    """An explicit ``--rollout-bases`` with a look-ahead that takes no bases was accepted and did
    nothing (the JSON listed no base); it is refused before any work. Left to its default it is
    not."""
    from cli_capture import assert_one_line, call_main

    from agents.tune import main, parse_args

    out = tmp_path / "t.json"
    rc, err = call_main(main, ["--participant", "P3", *extra, "--json", str(out)])
    assert_one_line(rc, err, "--rollout-bases goes with --lookahead rollout", why)
    assert not out.exists()
    assert parse_args(["--participant", "P3", "--lookahead", "safety"]).rollout_bases == "distilled"
    assert parse_args(["--participant", "P3", "--lookahead", "safety", "--rollout-bases", "none"]).lookahead == "safety"


@pytest.mark.parametrize("cmd, argv, words", [
    ("agents.tune", ["--participant", "P3", "--policy", ""], "--policy: give a generalist directory"),
    ("agents.tune", ["--participant", "P3", "--json", ""], "cannot write --json '': give a file name"),
    ("agents.grid.cli", ["--participant", "P1", "--out", ""], "cannot write --out '': give a directory name"),
    ("agents.train", ["--participant", "P3", "--log-folder", ""], "cannot write --log-folder '': give a directory name"),
])
def test_an_empty_path_is_refused_before_any_work(cmd, argv, words, capsys, tmp_path, monkeypatch):
    """An empty output or policy path is a one-line error; before, it was taken as the working
    directory (``--out ''`` wrote a whole grid there)."""
    import importlib

    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as e:
        importlib.import_module(cmd).main(argv)
    err = capsys.readouterr().err
    assert e.value.code == 2 and words in err and err.count("\n") == 1, err
    assert list(tmp_path.iterdir()) == []


def test_a_policy_with_pickled_objects_is_refused_without_numpys_advice(tmp_path):
    """numpy's refusal of pickled data suggests loading it unsafely; the policy's error says why
    it is refused instead."""
    import shutil

    from agents.generalist import ADULT_DIR, GeneralistPolicy

    np.savez(tmp_path / "policy.npz", layers=np.array([{"a": 1}], dtype=object))
    shutil.copy(ADULT_DIR / "policy.json", tmp_path / "policy.json")
    with pytest.raises(ValueError, match="it holds pickled objects, which are never loaded") as e:
        GeneralistPolicy(tmp_path)
    assert "allow_pickle" not in str(e.value)


@pytest.mark.parametrize("cmd", ["grid", "tune", "base_gains", "base_gains_out", "identify_plot"])
def test_an_output_onto_an_input_file_is_refused_before_any_work(cmd, tmp_path, capsys):
    """An output path that is one of the command's input files (the participant TOML, a trial
    file) is a one-line error before any work; before, these commands replaced the input."""
    import importlib
    import shutil

    import tomli_w

    from slip_env.model.participants import PARTICIPANTS

    toml = tmp_path / "runner.toml"
    toml.write_text(tomli_w.dumps(PARTICIPANTS["P3"].to_toml_dict()))
    data = Path(__file__).resolve().parents[1] / "slip_env" / "data" / "fukuchi2017"
    forces, markers = tmp_path / "forces.txt", tmp_path / "markers.txt"
    shutil.copy(data / "RBDS002runT45forces_6s.txt", forces)
    shutil.copy(data / "RBDS002runT45markers_6s.txt", markers)
    gains = ["--kk", "-1100", "-900", "100", "--kth", "0.14", "0.16", "0.01", "--kf", "10", "12", "1"]
    module, argv, victim, words = {
        "grid": ("agents.grid.cli", ["--participant", str(toml), "--out", str(tmp_path / "g"), "--json", str(toml)],
                 toml, "is the input --participant"),
        "tune": ("agents.tune", ["--participant", str(toml), "--json", str(toml)], toml, "is the input --participant"),
        "base_gains": ("agents.base_gains", ["--participant", str(toml), *gains, "--json", str(toml)], toml,
                       "is the input --participant"),
        "base_gains_out": ("agents.base_gains", ["--participant", "P1", *gains, "--json", str(tmp_path / "b.toml"),
                                                 "--out", str(tmp_path / "b.toml")], None, "are the same file"),
        "identify_plot": ("slip_env.cli", ["identify", "--grf", str(forces), "--markers", str(markers),
                                           "--belt-speed", "4.5", "--out", str(tmp_path / "r.toml"), "--plot",
                                           str(forces)], forces, "is the input --grf"),
    }[cmd]
    before = {p: p.read_bytes() for p in (toml, forces, markers)}
    try:
        code = importlib.import_module(module).main(argv)  # (slip_env.cli returns its exit status)
    except SystemExit as e:
        code = e.code
    err = capsys.readouterr().err
    assert code == 2 and words in err and err.count("\n") == 1, err
    assert {p: p.read_bytes() for p in before} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["forces.txt", "markers.txt", "runner.toml"]


@pytest.mark.parametrize("name, words", [("fig.bogus", "got .bogus"), ("fig", "got no suffix"), ("fig.txt", "got .txt")])
def test_a_plot_name_matplotlib_cannot_write_is_refused_before_the_run(name, words, tmp_path, capsys, monkeypatch):
    """``--plot`` with a suffix that is no image format is refused before the run (before, after
    it: an hour-long run, then an error naming neither the flag nor, without a suffix, the format)."""
    import slip_env.cli.simulate as S

    monkeypatch.setattr(S, "simulate", lambda *a, **k: pytest.fail("the run started"))
    code = main(["simulate", "--participant", "P1", "--duration", "3600", "--plot", str(tmp_path / name)])
    err = capsys.readouterr().err
    assert code == 2 and f"--plot '{tmp_path / name}': the file name must end in one of" in err and words in err
    assert err.count("\n") == 1 and list(tmp_path.iterdir()) == []


def test_an_error_that_quotes_a_huge_input_stays_a_short_line(capsys):
    """An error line is cut at ERROR_MAX_CHARS (before, a 100,000-character participant name or a
    2 MB cell of a trial file was echoed whole)."""
    from slip_env.cli.common import ERROR_MAX_CHARS, fail

    assert main(["simulate", "--participant", "P" * 100_000]) == 2
    err = capsys.readouterr().err
    assert err.startswith("python -m slip_env simulate: error: unknown participant 'PPP") and "..." in err and len(err) < 400
    with pytest.raises(SystemExit):
        fail("x: ", "a" * 3_000_000)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and len(err) == len("x: error: ") + ERROR_MAX_CHARS + 1 and err.endswith("...\n")


def test_text_for_a_number_flag_without_a_declared_range_claims_none(capsys):
    """A numeric flag whose range is checked elsewhere says only what it must be, not a range it
    does not have (``[-inf, inf]``, ``>= -9223372036854775808``)."""
    from agents.grid.cli import main as grid_main

    for argv, words in ((["--w-step", "abc"], "argument --w-step: must be a number, got 'abc'"),
                        (["--workers", "1.5"], "argument --workers: must be an integer, got '1.5'")):
        with pytest.raises(SystemExit) as e:
            grid_main(["--participant", "P1", *argv])
        err = capsys.readouterr().err
        assert e.value.code == 2 and words in err and "inf" not in err and err.count("\n") == 1, err


@pytest.mark.parametrize("cmd", ["simulate", "simulate_set", "grid", "tune", "base_gains", "train"])
def test_an_apex_below_the_touchdown_height_is_refused_before_any_work(cmd, tmp_path):
    """A runner whose apex is not above its touchdown height L0 cos(theta0) (the model cannot
    place its leg) is refused by every command that takes one, naming the file or --set and the
    parameter; before, they ran (every run apex_below_touchdown) and wrote their outputs."""
    import importlib

    import tomli_w

    from cli_capture import assert_one_line, call_main
    from slip_env.model.participants import PARTICIPANTS

    low = tmp_path / "low.toml"
    low.write_text(tomli_w.dumps({**PARTICIPANTS["P3"].to_toml_dict(), "name": "low", "y0_m": 0.5}))
    module, argv, where = {
        "simulate": ("slip_env.cli", ["simulate", "--participant", str(low), "--json", str(tmp_path / "o.json")],
                     f"--participant '{low}'"),
        "simulate_set": ("slip_env.cli", ["simulate", "--set", "k=20000", "--set", "y0=0.1", "--json",
                                          str(tmp_path / "o.json")], "--set y0=0.1"),
        "grid": ("agents.grid.cli", ["--participant", str(low), "--out", str(tmp_path / "g")], f"--participant '{low}'"),
        "tune": ("agents.tune", ["--participant", str(low), "--json", str(tmp_path / "o.json")],
                 f"--participant '{low}'"),
        "base_gains": ("agents.base_gains", ["--participant", str(low), "--json", str(tmp_path / "o.json")],
                       f"--participant '{low}'"),
        "train": ("agents.train", ["--participant", str(low), "--log-folder", str(tmp_path / "L"), "--grid-dir",
                                   str(tmp_path / "G")], f"--participant '{low}'"),
    }[cmd]
    rc, err = call_main(importlib.import_module(module).main, argv)
    assert_one_line(rc, err, where, "apex height y0_m = ", "is not above the touchdown height L0 cos(theta0)")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["low.toml"]


def test_the_apex_rule_is_identifys_and_leaves_the_library_alone():
    """The rule is one function (identify's check of the runner it writes); a Participant and the
    simulator still take such a start (the fall statuses are tested through it)."""
    from slip_env.model.participants import apex_error

    assert apex_error(1.10, 1.03, 10.7) is None
    assert "y0_m = 1.012 m is not above" in apex_error(1.012, 1.03, 10.7)
    close = apex_error(1.01209, 1.03, 10.7)  # (1.0120906... m: six digits would print the same height twice)
    assert "y0_m = 1.01209 m is not above the touchdown height L0 cos(theta0) = 1.012091 m" in close, close
    assert simulate(get_participant("P1", y0=0.9), duration_s=1.0).summary.status == "apex_below_touchdown"


@pytest.mark.parametrize("module", ["agents.grid.cli", "agents.base_gains"])
def test_more_workers_than_numba_threads_is_refused_with_the_range(module, tmp_path, capsys):
    """``--workers`` beyond the numba threads of the machine was silently clipped to them."""
    import importlib

    from slip_env.simulate import max_threads

    with pytest.raises(SystemExit) as e:
        importlib.import_module(module).main(["--participant", "P1", "--workers", str(max_threads() + 1),
                                              "--json", str(tmp_path / "o.json")])
    err = capsys.readouterr().err
    assert e.value.code == 2 and err.count("\n") == 1, err
    assert f"--workers must be an integer in [1, {max_threads()}], got {max_threads() + 1}" in err
    assert list(tmp_path.iterdir()) == []


def test_a_process_pool_larger_than_the_machine_is_refused_before_any_work(tmp_path, capsys):
    """``--backend processes --workers 1000`` started up to 1,000 processes of about 250 MB each
    (one per shard in flight); a local Ray claimed as many CPUs; train.py's ``--grid-workers`` was
    clipped. Each is refused with the machine's range."""
    from agents.grid import default_workers, run_grid
    from agents.grid.cli import main as grid_main
    from agents.train import main as train_main
    from slip_env.simulate import max_threads

    n = default_workers()
    with pytest.raises(ValueError, match=rf"workers must be an integer in \[1, {n}\], got {n + 1} \(one process each"):
        run_grid("P1", tmp_path / "lib", backend="processes", workers=n + 1, progress=False)
    with pytest.raises(ValueError, match=rf"workers must be an integer in \[1, {n}\]"):
        run_grid("P1", tmp_path / "lib", backend="ray", workers=n + 1, progress=False)
    for command, argv, words in (
            (grid_main, ["--participant", "P1", "--backend", "processes", "--workers", str(n + 1),
                         "--out", str(tmp_path / "g")], f"--workers must be an integer in [1, {n}], got {n + 1}"),
            (train_main, ["--participant", "P3", "--grid-workers", str(max_threads() + 1),
                          "--log-folder", str(tmp_path / "t")], f"--grid-workers must be an integer in [1, {max_threads()}]")):
        with pytest.raises(SystemExit) as e:
            command(argv)
        err = capsys.readouterr().err
        assert e.value.code == 2 and err.count("\n") == 1 and words in err, err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv, words", [
    (["identify", "--plot", ""], "cannot write --plot '': give a file name"),
    (["identify", "--name", ""], "--name '' is empty: give a name"),
    (["identify", "--grf-map", ""], "--grf-map '' is empty: give a column map"),
    (["identify", "--markers-map", ""], "--markers-map '' is empty: give a column map"),
    (["reproduce", "--tactics", "4", "--strategies", ""], "--strategies '' is empty: give a JSON file"),
    (["simulate", "--extra-tactics", ","], "--extra-tactics must be comma-separated names of registered tactics, "
                                           "got ','"),
    (["simulate", "--extra-tactics", ""], "--extra-tactics must be comma-separated names"),
])
def test_an_empty_value_is_refused_not_taken_as_the_flag_left_out(argv, words, tmp_path, capsys, monkeypatch):
    """An empty value was taken as the flag not given: no plot, the file's stem as the name, the
    file's own layout, the default tuning, no extra tactic."""
    import slip_env.cli.reproduce as R  # patched where the command looks it up: patching it in
    import slip_env.cli.simulate as S   # slip_env.analysis.reproduce while slip_env.cli.reproduce was
    # first imported bound the stand-in there for good, and a later test in the process ran it

    monkeypatch.setattr(S, "simulate", lambda *a, **k: pytest.fail("the run started"))
    monkeypatch.setattr(R, "reproduce_four_tactic_runs", lambda *a, **k: pytest.fail("the runs started"))
    if argv[0] == "identify":
        forces, markers = copied_files(tmp_path)
        argv = [*argv, "--grf", str(forces), "--markers", str(markers), "--belt-speed", "4.5",
                "--out", str(tmp_path / "r.toml")]
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and words in err, err
    assert not (tmp_path / "r.toml").exists()


@pytest.mark.parametrize("cmd, flag", [("grid", "--out"), ("grid_json", "--json"), ("reproduce", "--plots"),
                                       ("identify", "--out"), ("train", "--log-folder")])
def test_an_output_name_too_long_for_the_file_system_is_named_as_an_output(cmd, flag, tmp_path):
    """A 300-character output name said "cannot read '...': File name too long"; it says which
    output cannot be written, and why."""
    import importlib

    from cli_capture import assert_one_line, call_main

    long = tmp_path / ("c" * 300)
    module, argv = {
        "grid": ("agents.grid.cli", ["--participant", "P1", "--out", str(long)]),
        "grid_json": ("agents.grid.cli", ["--participant", "P1", "--out", str(tmp_path / "g"), "--json",
                                          str(long / "x.json")]),
        "reproduce": ("slip_env.cli", ["reproduce", "--plots", str(long)]),
        "identify": ("slip_env.cli", ["identify", "--csv", str(tmp_path / "t.csv"), "--out", str(long / "r.toml")]),
        "train": ("agents.train", ["--log-folder", str(long)]),
    }[cmd]
    rc, err = call_main(importlib.import_module(module).main, argv)
    assert_one_line(rc, err, f"cannot write {flag} '{tmp_path}/ccc", "name", "is longer than 255 bytes")
    assert "cannot read" not in err and "File name too long" not in err
    assert list(tmp_path.iterdir()) == []


def test_a_participant_file_with_a_byte_order_mark_says_so(tmp_path, capsys):
    """A UTF-8 byte-order mark before the TOML was reported as "Invalid statement (at line 1,
    column 1)"."""
    bom = tmp_path / "bom.toml"
    bom.write_bytes(b"\xef\xbb\xbfbase = \"P1\"\n")
    line = _cli_error(capsys, ["simulate", "--participant", str(bom)])
    assert f"participant file '{bom}' starts with a UTF-8 byte-order mark, which TOML does not allow" in line
    assert "Invalid statement" not in line


def test_sliprun_alone_or_with_extra_version_arguments_is_one_line(capsys):
    """``sliprun`` alone printed an 18-line usage; ``sliprun --version extra`` ignored the extra
    argument."""
    from agents import cli

    assert cli.main([]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("sliprun: error: a command is required") and "sliprun --help" in err
    assert cli.main(["--version", "extra"]) == 2
    err = capsys.readouterr().err
    assert err == "sliprun: error: --version takes no arguments, got 'extra'\n"


def test_base_gains_out_must_be_a_participant_toml(tmp_path, capsys):
    """``base_gains --out x.txt`` wrote a participant TOML under a name --participant does not read
    as a file; refused before the search, as identify's --out is."""
    from agents.base_gains import main as bg_main

    with pytest.raises(SystemExit) as e:
        bg_main(["--participant", "P1", "--out", str(tmp_path / "x.txt")])
    err = capsys.readouterr().err
    assert e.value.code == 2 and err.count("\n") == 1 and f"--out must be a .toml path, got '{tmp_path}/x.txt'" in err
    assert list(tmp_path.iterdir()) == []


def test_simulate_says_a_duration_shorter_than_one_step_ran_that_step(capsys):
    """``simulate --duration 1e-300`` reported a "1e-300 s" run that ran to t = 0.40 s (a run ends
    at its first apex at or after the duration); normal durations print as before."""
    assert main(["simulate", "--duration", "1e-300"]) == 0
    head = capsys.readouterr().out.splitlines()[0]
    assert "1e-300 s (shorter than one step: ran to the step's apex, t = 0.40 s), fast integrator" in head
    assert main(["simulate", "--duration", "2"]) == 0
    head = capsys.readouterr().out.splitlines()[0]
    assert head == "P1: weights (0.6, 1.2, 0.6), E_ref 936 J, 2 s, fast integrator, options default"
