"""Grid search (agents.grid): the best-match criterion and the command line's argument errors and
exit codes (the stored rows, crash safety and the Ray backend: tests/test_grid.py)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from agents import grid as G
from slip_env import PARTICIPANTS


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "agents.grid", *args]


# --------------------------------------------------------------------------- best match
def _frame(rows):
    cols = ["run", "w_k", "w_theta", "w_f", "e_ref_j", "status", "stride_m", "cadence_hz", "speed_mps",
            "amplitude_mm", "settling_time_s", "settled"]
    return pd.DataFrame([dict(zip(cols, r)) for r in rows])


def test_best_match_criterion():
    p = PARTICIPANTS["P1"]  # experiment: stride 0.797 m, cadence 2.79 steps/s, v_ref 2.22 m/s
    df = _frame([
        (0, 0.0, 0.0, 0.0, 900.0, "below_floor", 0.797, 2.79, 2.22, 40.0, 60.0, False),  # perfect but fell
        (1, 0.1, 0.0, 0.0, 900.0, "ok", 0.797, 2.79, 2.2221, 40.0, 9.0, True),          # speed off by 0.0021
        (2, 0.2, 0.0, 0.0, 900.0, "ok", 0.800, 2.77, 2.2185, 45.0, 9.0, True),          # 3 mm, -0.02
        (3, 0.3, 0.0, 0.0, 901.0, "ok", 0.795, 2.80, 2.2219, 46.0, 9.0, True),          # -2 mm, +0.01
        (4, 0.4, 0.0, 0.0, 902.0, "ok", 0.797, 2.79, 2.2200, 47.0, 60.0, False),        # never settled
        (5, 0.5, 0.0, 0.0, 903.0, "ok", 0.797, 2.81, 2.2390, 47.0, 9.0, True),          # speed off
    ])
    b = G.best_match(df, p)
    assert b["run"] == 3 and b["weights"] == (0.3, 0.0, 0.0) and b["e_ref_j"] == 901.0
    assert b["stride_error_m"] == pytest.approx(-0.002) and b["cadence_error_hz"] == pytest.approx(0.01)
    assert b["amplitude_error_mm"] == pytest.approx(46.0 - 41.4)
    assert b["match_error"] == pytest.approx(np.hypot(0.002 / 0.797, 0.01 / 2.79))
    assert (b["n_runs"], b["n_ok"], b["n_speed_ok"]) == (6, 5, 2)
    assert G.speed_objective(df, 2.22).tolist() == [False, False, True, True, False, False]
    # a looser speed objective admits run 1 (exact stride and cadence); dropping `settled` run 4
    assert G.best_match(df, p, speed_tol_mps=0.0025)["run"] == 1
    assert G.best_match(df, p, require_settled=False)["run"] == 4
    # targets as a mapping
    assert G.best_match(df, {"stride_m": 0.800, "cadence_hz": 2.77})["run"] == 2
    with pytest.raises(ValueError, match="speed objective"):
        G.best_match(df[df["status"] != "ok"], p)
    with pytest.raises(ValueError, match="stride_m"):
        G.best_match(df, {"cadence_hz": 2.7})


def test_nearest_table4_and_within_target():
    t4 = G.nearest_table4({"weights": (0.4, 1.0, 0.5), "e_ref_j": 800.0}, "P3")
    assert t4["own"]["participant"] == "P3" and t4["own"]["weight_diff"] == [0.0, 0.0, 0.1]
    assert t4["own"]["e_above_min_diff_j"] == -4.0  # 800 - 770 = 30 J vs Table 4's 804 - 770 = 34 J
    assert t4["nearest"]["participant"] == "P3" and t4["nearest"]["max_weight_diff"] == pytest.approx(0.1)
    # E_ref is compared above each runner's E_min: P1's 936 J (E_min + 36) matches P2's 926 J (E_min + 36)
    far = G.nearest_table4({"weights": (0.6, 1.0, 2.0), "e_ref_j": 936.0}, "P1")
    assert far["nearest"]["participant"] == "P2" and far["nearest"]["e_above_min_diff_j"] == 0.0
    df = _frame([
        (0, 0, 0, 0, 900.0, "ok", 0.7989, 2.7801, 2.2181, 0, 0, True),   # 1.9 mm, -0.0099: inside
        (1, 0, 0, 0, 900.0, "ok", 0.7991, 2.7801, 2.2181, 0, 0, True),   # 2.1 mm: outside
        (2, 0, 0, 0, 900.0, "ok", 0.7970, 2.8001, 2.2181, 0, 0, True),   # cadence +0.0101: outside
        (3, 0, 0, 0, 900.0, "ok", 0.7970, 2.7900, 2.2221, 0, 0, True),   # speed objective missed
        (4, 0, 0, 0, 900.0, "backwards", 0.797, 2.79, 2.22, 0, 0, False),
    ])
    assert G.within_target(df, "P1").tolist() == [True, False, False, False, False]


# --------------------------------------------------------------------------- CLI
@pytest.mark.parametrize("argv, needle", [
    (["--participant", "P9"], "unknown participant"),
    (["--participant", "P1", "--w-step", "0"], "w_step"),
    (["--participant", "P1", "--w-step", "-0.1"], "w_step"),
    (["--participant", "P1", "--e-step", "0"], "e_step"),
    (["--participant", "P1", "--e-span", "-1"], "e_span"),
    (["--participant", "P1", "--workers", "0"], "workers"),
    (["--participant", "P1", "--backend", "dask"], "backend"),
    (["--participant", "P1", "--address", "1.2.3.4:6379"], "address"),
    (["--participant", "P1", "--w-step", "abc"], "w-step"),
    ([], "participant"),
])
def test_cli_bad_arguments_exit_2(argv, needle, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        G.main([*argv, "--out", str(tmp_path)])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err and err.startswith("python -m agents.grid: error:")
    assert not any(tmp_path.iterdir())


def _unwritable_dir(tmp_path: Path) -> Path:
    """A directory in which no file can be created, or skip (root ignores permission bits)."""
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o555)
    try:
        (d / "probe").touch()
    except OSError:
        return d
    (d / "probe").unlink()
    pytest.skip("permission bits do not stop this user (root)")


@pytest.mark.parametrize("case", ["out_is_file", "out_under_file", "out_in_proc", "out_read_only",
                                  "json_in_proc", "json_read_only", "json_is_dir", "json_dir_missing"])
def test_cli_unwritable_out_or_json_exit_2_before_work(case, tmp_path, capsys):
    """An --out or --json that cannot be written: one line, exit status 2, no grid computed
    (before, --json under /proc failed only after the whole grid had run)."""
    afile = tmp_path / "afile"
    afile.write_text("x")
    out, js, needle = tmp_path / "out", None, "--out"
    if case == "out_is_file":
        out = afile
    elif case == "out_under_file":
        out = afile / "sub"
    elif case == "out_in_proc":
        if not Path("/proc/self").is_dir():
            pytest.skip("no /proc")
        out = Path("/proc/sliprun-test-out")
    elif case == "out_read_only":
        out = _unwritable_dir(tmp_path) / "out"
    else:
        needle = "--json"
        if case == "json_in_proc":
            if not Path("/proc/self").is_dir():
                pytest.skip("no /proc")
            js = "/proc/sliprun-test.json"
        elif case == "json_read_only":
            js = str(_unwritable_dir(tmp_path) / "s.json")
        elif case == "json_is_dir":
            js = str(tmp_path)
        else:
            js = str(tmp_path / "missing" / "s.json")
    before = sorted(p.name for p in tmp_path.iterdir())
    argv = ["--participant", "P1", "--w-step", "1", "--e-step", "20", "--e-span", "40", "--workers", "1",
            "--no-progress", "--out", str(out)] + (["--json", js] if js else [])
    with pytest.raises(SystemExit) as exc:
        G.main(argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2
    assert err.count("\n") == 1 and err.startswith(f"python -m agents.grid: error: cannot write {needle} "), err
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing created, nothing computed
    if case == "json_read_only" or case == "out_read_only":
        assert not any((tmp_path / "ro").iterdir())


def test_cli_subprocess_exit_code_and_summary(tmp_path, repo):
    bad = subprocess.run(_cli("--participant", "P1", "--e-span", "-5"), cwd=repo, capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "e_span" in bad.stderr
    ok = subprocess.run(_cli("--participant", "P3", "--w-step", "1", "--e-step", "20", "--e-span", "40",
                             "--workers", "1", "--out", str(tmp_path), "--no-progress", "--json",
                             str(tmp_path / "s.json")), cwd=repo, capture_output=True, text=True, timeout=300)
    assert ok.returncode == 0, ok.stderr
    assert "81 runs" in ok.stdout and "best match" in ok.stdout
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["n_runs"] == 81 and sum(s["status_counts"].values()) == 81
