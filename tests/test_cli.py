"""Command line smoke tests: ``simulate`` and ``reproduce`` produce the JSON keys the command line promises
(point 8), the CSV and the plots; option flags cover every ModelOptions field."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import pandas as pd
import pytest

from slip_env import PARTICIPANTS, ModelOptions, simulate
from slip_env.cli import build_parser, main, option_flag, options_from_args
from toy_tactic import TOY_NAME

STRIDE_KEYS = {"touchdown_time_s", "touchdown_x_m", "liftoff_time_s", "apex_height_m", "apex_speed_mps",
               "min_height_m", "speed_mps", "energy_j", "k_n_per_m", "theta_deg", "f_in_n"}
SUMMARY_KEYS = {"stride_m", "cadence_hz", "speed_mps", "amplitude_mm", "settling_time_s"}
GAIT_KEYS = {"stride_m", "stride_sd_m", "cadence_hz", "cadence_sd_hz", "amplitude_mm", "amplitude_sd_mm"}


def test_simulate_json_csv_plot(tmp_path, capsys):
    js, csv, png = tmp_path / "run.json", tmp_path / "run.csv", tmp_path / "run.png"
    rc = main(["simulate", "--participant", "P1", "--weights", "0.6,1.2,0.6", "--e-ref", "936", "--duration", "20",
               "--set", "c=205", "--json", str(js), "--csv", str(csv), "--plot", str(png)])
    out = capsys.readouterr().out
    assert rc == 0
    assert "status ok" in out and "stride (m)" in out and "cadence (steps/s)" in out
    data = json.loads(js.read_text())
    assert data["status"] == "ok"
    assert SUMMARY_KEYS <= set(data["summary"])
    assert len(data["strides"]) > 40 and all(STRIDE_KEYS <= set(s) for s in data["strides"])
    # the JSON is the same run as the Python API's
    ref = simulate("P1", weights=(0.6, 1.2, 0.6), e_ref_j=936, duration_s=20)
    assert data["summary"]["stride_m"] == ref.summary.stride_m
    assert [s["touchdown_x_m"] for s in data["strides"]] == [s["touchdown_x_m"] for s in ref.strides()]
    df = pd.read_csv(csv)
    assert len(df) == len(data["strides"])
    assert {"touchdown_x_m", "apex_height_m", "speed_mps", "energy_j", "in_window"} <= set(df.columns)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000


def test_simulate_reference_options_and_set(tmp_path, capsys):
    js = tmp_path / "r.json"
    rc = main(["simulate", "--participant", "P2", "--duration", "3", "--integrator", "reference",
               "--set", "k=30000", "--set", "c=0", "--theta-sign", "reversed", "--speed-measure", "touchdown",
               "--ev-init", "zero", "--takeoff", "force", "--amplitude", "peak_to_peak", "--angle-units", "deg",
               "--dt", "0.01", "--json", str(js)])
    capsys.readouterr()
    assert rc == 0
    data = json.loads(js.read_text())
    assert data["integrator"] == "reference"
    assert data["options"]["speed_measure"] == "touchdown" and data["options"]["dt_s"] == 0.01
    assert data["options"]["amplitude"] == "peak_to_peak" and data["options"]["takeoff"] == "force"
    assert data["strides"][0]["k_n_per_m"] == 30000.0


def test_participant_toml(tmp_path, capsys):
    toml = tmp_path / "me.toml"
    toml.write_text('base = "P3"\nname = "P3-stiff"\nk = 35000\n')
    js = tmp_path / "me.json"
    assert main(["simulate", "--participant", str(toml), "--duration", "5", "--json", str(js)]) == 0
    assert "P3-stiff" in capsys.readouterr().out
    data = json.loads(js.read_text())
    assert data["participant"] == "P3-stiff" and data["strides"][0]["k_n_per_m"] == 35000.0


def test_every_model_option_has_a_flag():
    ap = build_parser()
    sub = next(a for a in ap._actions if a.dest == "command").choices
    for cmd in ("simulate", "reproduce"):
        flags = {s for a in sub[cmd]._actions for s in a.option_strings}
        for f in dataclasses.fields(ModelOptions):
            assert option_flag(f.name) in flags, (cmd, f.name)
    assert option_flag("dt_s") == "--dt" and option_flag("theta_sign") == "--theta-sign"
    # a value given for every field reaches ModelOptions
    values = {"theta_sign": "printed", "speed_measure": "touchdown", "ev_init": "first", "takeoff": "force",
              "amplitude": "apex_above_touchdown", "angle_units": "deg", "floor_frac": "0.4", "max_stance_s": "2",
              "dt_s": "0.01", "rtol": "1e-9", "window_s": "10", "settle_tol": "0.02",
              "potential_tactic": "landing_angle", "k_p_base": "2e-4", "stance_scheme": "dense",
              "extra_tactics": TOY_NAME}
    assert set(values) == {f.name for f in dataclasses.fields(ModelOptions)}, "update this test's values"
    argv = ["simulate"] + [x for k, v in values.items() for x in (option_flag(k), v)]
    opts = options_from_args(ap.parse_args(argv))
    for k, v in values.items():
        got = getattr(opts, k)
        assert got == (v if isinstance(got, str) else (v,) if isinstance(got, tuple) else float(v)), k


def test_reproduce_json_and_plots(tmp_path, capsys):
    js, plots = tmp_path / "rep.json", tmp_path / "plots"
    rc = main(["reproduce", "--json", str(js), "--plots", str(plots)])
    out = capsys.readouterr().out
    assert rc == 0
    for name in PARTICIPANTS:
        assert f"\n{name} " in out
    data = json.loads(js.read_text())
    assert set(data) == set(PARTICIPANTS)
    for name, entry in data.items():
        assert {"base", "table4", "paper_sim", "experiment"} <= set(entry)
        for run in ("base", "table4"):
            assert SUMMARY_KEYS <= set(entry[run]) and entry[run]["status"] == "ok"
        assert set(entry["paper_sim"]) == GAIT_KEYS and set(entry["experiment"]) == GAIT_KEYS
        assert entry["paper_sim"]["stride_m"] == PARTICIPANTS[name].paper_sim.stride_m
        assert entry["table4"]["stride_m"] == simulate(name).summary.stride_m
        for fig in ("fig3a", "fig3b"):
            png = plots / f"{fig}_{name}.png"
            assert png.read_bytes()[:4] == b"\x89PNG", png


def test_module_entry_point():
    """``python -m slip_env`` in a fresh interpreter (``__main__`` -> ``cli.main``): bad input
    gives exit status 2 and exactly one line on stderr (the success path is tested in-process)."""
    bad = subprocess.run([sys.executable, "-m", "slip_env", "simulate", "--participant", "P0"], capture_output=True,
                         text=True, timeout=120)
    assert bad.returncode == 2
    assert bad.stderr.count("\n") == 1 and "unknown participant 'P0'" in bad.stderr


@pytest.mark.parametrize("command", ["identify", "calibrate"])
def test_dispatch_help(command, capsys):
    """identify / calibrate hand their arguments to their module's cli_* function."""
    import importlib
    import importlib.util

    func = {"identify": "cli_identify", "calibrate": "cli_calibrate"}[command]
    if importlib.util.find_spec(f"slip_env.cli.{command}") is None or \
            not hasattr(importlib.import_module(f"slip_env.cli.{command}"), func):
        rc = main([command])  # not written yet: a one-line error, not a traceback
        assert rc == 2 and "not available" in capsys.readouterr().err
        return
    rc = main([command, "--help"])
    out = capsys.readouterr().out
    assert rc == 0 and command in out


# --------------------------------------------------------------------------- outputs: checked first, all or nothing
HAS_PROC = __import__("pathlib").Path("/proc/self").is_dir()
"""Linux: /proc accepts no new file, even for root (whom os.access lets through)."""


def _one_line_error(capsys, argv):
    rc = main(argv)
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert rc == 2 and len(lines) == 1, cap.err
    assert cap.out == "", "the error must come before any work (nothing printed)"
    return lines[0]


@pytest.mark.skipif(not HAS_PROC, reason="needs /proc")
def test_simulate_unwritable_output_fails_before_work_and_leaves_nothing(tmp_path, capsys):
    ok = tmp_path / "ok.json"
    line = _one_line_error(capsys, ["simulate", "--duration", "2", "--json", str(ok), "--csv", "/proc/x.csv"])
    assert "--csv '/proc/x.csv'" in line and "does not accept new files" in line
    assert not ok.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.skipif(not HAS_PROC, reason="needs /proc")
def test_reproduce_unwritable_output_leaves_no_plots(tmp_path, capsys):
    plots = tmp_path / "plots"
    line = _one_line_error(capsys, ["reproduce", "--duration", "1", "--plots", str(plots), "--json", "/proc/r.json"])
    assert "--json '/proc/r.json'" in line
    assert not plots.exists()
    line = _one_line_error(capsys, ["reproduce", "--duration", "1", "--plots", "/proc/plots"])
    assert "--plots '/proc/plots'" in line


def test_reproduce_plots_path_that_is_a_file(tmp_path, capsys):
    f = tmp_path / "plots"
    f.write_text("")
    assert "--plots" in _one_line_error(capsys, ["reproduce", "--duration", "1", "--plots", str(f)])
    assert f.read_text() == ""


def test_simulate_without_steady_window_reports_null(tmp_path, capsys):
    """A run shorter than one step has no step in its steady window: its means are null (JSON) and
    '-' (printed), not 0.0."""
    js = tmp_path / "tiny.json"
    assert main(["simulate", "--duration", "1e-9", "--json", str(js)]) == 0
    out = capsys.readouterr().out
    summary = json.loads(js.read_text())["summary"]
    assert summary["n_window"] == 0
    for key in ("stride_m", "stride_sd_m", "cadence_hz", "speed_mps", "amplitude_mm", "settling_time_s"):
        assert summary[key] is None, key
    row = next(line for line in out.splitlines() if line.startswith("stride (m)"))
    assert row.split()[2:4] == ["-", "-"]  # ours, sd; the paper's and the experiment's stay
    short = simulate("P1", duration_s=0.2).summary  # same rule in the API
    assert short.n_window == 0 and short.as_dict()["stride_m"] is None and short.stride_m == 0.0
    assert simulate("P1", duration_s=5.0).summary.as_dict()["stride_m"] > 0.5


def test_calibrate_json_is_valid_json(tmp_path, capsys):
    """Unstable combinations score inf: written as null, never as an Infinity token."""
    js = tmp_path / "cal.json"
    assert main(["calibrate", "--duration", "3", "--json", str(js)]) == 0
    capsys.readouterr()
    text = js.read_text()

    def refuse(token):
        raise AssertionError(f"{token} is not JSON")

    data = json.loads(text, parse_constant=refuse)
    scores = [r["score"] for r in data["rows"]]
    assert None in scores and all(s is None or s >= 0 for s in scores)
    assert all(r["stable_runs"] == 8 for r in data["rows"] if r["score"] is not None)


@pytest.mark.parametrize("value", ["inf", "nan", "-1", "x"])
def test_calibrate_bad_duration_names_the_range(value, capsys):
    line = _one_line_error(capsys, ["calibrate", "--duration", value])
    assert "duration_s must be" in line and "(0, 3600]" in line


@pytest.mark.parametrize("module", ["calibrate", "identify"])
def test_command_module_run_directly_prints_one_line(module):
    """``python -m slip_env.cli.<command>``: exactly the error line on stderr (no runpy warning)."""
    r = subprocess.run([sys.executable, "-m", f"slip_env.cli.{module}", "--bogus"], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2 and r.stdout == ""
    assert len(r.stderr.splitlines()) == 1 and "error:" in r.stderr, r.stderr


def test_output_checks_try_the_directory(tmp_path):
    """check_output / check_output_dir create (and remove) a probe file instead of trusting
    permission bits, which root ignores: /proc refuses files even to root."""
    from pathlib import Path

    from slip_env.cli.common import check_output, check_output_dir

    afile = tmp_path / "afile"
    afile.write_text("x")
    assert check_output("--json", tmp_path / "s.json") == tmp_path / "s.json"
    assert check_output_dir("--out", tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]  # the probes are gone, nothing made
    with pytest.raises(ValueError, match=r"cannot write --out .*'.*afile' is not a directory"):
        check_output_dir("--out", afile / "sub")
    with pytest.raises(ValueError, match=r"cannot write --out .*: it is a file, not a directory"):
        check_output_dir("--out", afile)
    if Path("/proc/self").is_dir():
        with pytest.raises(ValueError, match=r"cannot write --json '/proc/x.json': directory '/proc' does not accept new files"):
            check_output("--json", "/proc/x.json")
        with pytest.raises(ValueError, match=r"cannot write --out '/proc/a/b': directory '/proc' does not accept new files"):
            check_output_dir("--out", "/proc/a/b")
