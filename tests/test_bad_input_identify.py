"""Bad input in identify's trial files and column maps: a one-line error naming the file, the line
or the flag, before any work; never a value silently dropped or misread. The trials are copies of
the Fukuchi et al. (2017) excerpts in slip_env/data/fukuchi2017 (PeerJ 5:e3298)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from real_trials import copied_files
from slip_env.cli import main


def _identify_error(capsys, argv):
    """The one error line of ``identify argv`` (exit status 2, nothing written)."""
    rc = main(["identify", *argv])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err and "Warning" not in err, err
    return err


def _with_long_row(path, extra):
    lines = path.read_text().splitlines(keepends=True)
    lines[3] = lines[3].rstrip("\r\n") + extra + "\n"
    path.write_text("".join(lines))


@pytest.mark.parametrize("which, words", [
    ("grf", "forces.txt': line 4 has more than 8 fields (5008: the table has 8 columns"),
    ("markers", "markers.txt': line 4 has more than 19 fields (20: the table has 19 columns"),
    ("csv", "trial.csv': line 4 has more than 6 fields (900: the header names 6 columns"),
])
def test_a_row_with_more_fields_than_its_table_is_refused(which, words, tmp_path, capsys):
    """A row of a forces, markers or trial file with more fields than the table's columns is
    refused naming the file, the line and the count; before, pandas dropped the values beyond
    them with a two-line warning (forces, markers), or the trial failed on a column of NaN."""
    forces, markers = copied_files(tmp_path)
    out = tmp_path / "r.toml"
    if which == "csv":
        csv = tmp_path / "trial.csv"
        csv.write_text("time_s,grf_x_n,grf_y_n,cop_x_m,cog_x_m,cog_y_m\n" + "0,0,0,0,0,1\n" * 2
                       + ",".join(["1"] * 900) + "\n" + "0,0,0,0,0,1\n")
        argv = ["--csv", str(csv), "--out", str(out)]
    else:
        _with_long_row(forces if which == "grf" else markers, "\t1" * (5000 if which == "grf" else 1))
        argv = ["--grf", str(forces), "--markers", str(markers), "--belt-speed", "4.5", "--out", str(out)]
    assert words in _identify_error(capsys, argv)
    assert not out.exists()


def test_a_trailing_separator_is_no_extra_field(tmp_path):
    """Empty fields at a line's end drop no value: such a file reads as before."""
    from slip_env.identify.readers import read_forces

    forces, _ = copied_files(tmp_path)
    before = read_forces(forces)
    head, *rows = forces.read_text().splitlines()
    forces.write_text(head + "\n" + "".join(row + "\t\n" for row in rows))
    after = read_forces(forces)
    assert np.array_equal(before.data["force"], after.data["force"]) and np.array_equal(before.time, after.time)


@pytest.mark.parametrize("flag, value, words", [
    ("--grf-map", "time=Time:frame@300,grf_x=Fx:N,grf_y=Fy:N,cop_x=COPx:mm,grf_x=Fz:N",
     "the column map gives 'grf_x' twice; give each channel once"),
    ("--markers-map", "time=Time:s,unit=mm,time=Time:s", "the column map gives 'time' twice"),
    ("--pelvis-markers", "R.ASIS,L.ASIS,R.ASIS", "--pelvis-markers names 'R.ASIS' more than once"),
    ("--axes", "x,y", "--axes must be 'FORWARD,UP': two different axes, each with its sign"),
    ("--axes", "+x,y", "got '+x,y'"),
])
def test_a_column_map_marker_list_or_axes_that_would_be_misread_is_refused(flag, value, words, tmp_path, capsys):
    """A channel mapped twice (the last won), a pelvis marker named twice, and axes without their
    signs (taken as '+') are refused."""
    forces, markers = copied_files(tmp_path)
    argv = ["--grf", str(forces), "--markers", str(markers), "--belt-speed", "4.5", "--out", str(tmp_path / "r.toml"),
            flag, value]
    assert words in _identify_error(capsys, argv)


@pytest.mark.parametrize("flag", ["--csv", "--grf", "--markers"])
@pytest.mark.parametrize("kind, words", [("fifo", "is not a regular file (a device, FIFO or socket)"),
                                         ("dir", "is a directory, not a file"),
                                         ("zero", "'/dev/zero' is not a regular file"),
                                         ("empty", "'': the file name is empty")])
def test_an_input_that_is_no_regular_file_says_so(flag, kind, words, tmp_path, capsys):
    """A FIFO, a directory or a device as a trial file said it 'does not exist' (and '' named the
    file '.'); it says what it is, as every other input file does."""
    import os

    forces, markers = copied_files(tmp_path)
    bad = {"fifo": tmp_path / "fifo.txt", "dir": tmp_path, "zero": Path("/dev/zero"), "empty": ""}[kind]
    if kind == "fifo":
        os.mkfifo(bad)
    files = {"--csv": ["--csv", str(bad)], "--grf": ["--grf", str(bad), "--markers", str(markers)],
             "--markers": ["--grf", str(forces), "--markers", str(bad)]}[flag]
    err = _identify_error(capsys, [*files, "--belt-speed", "4.5", "--out", str(tmp_path / "r.toml")]
                          if flag != "--csv" else [*files, "--out", str(tmp_path / "r.toml")])
    assert f"{flag} " in err and words in err and "does not exist" not in err


def test_a_csv_with_cr_line_ends_says_so(tmp_path, capsys):
    """CR-only line ends read as one line: the header check reported the first row's values as
    duplicated column names."""
    csv = tmp_path / "cr.csv"
    csv.write_bytes(b"time_s,grf_x_n,grf_y_n,cop_x_m,cog_x_m,cog_y_m\r" + b"0.0,0.0,0.0,0.0,0.0,1.0\r" * 5)
    err = _identify_error(capsys, ["--csv", str(csv), "--out", str(tmp_path / "r.toml")])
    assert "cr.csv': its lines end in CR alone" in err and "more than once" not in err


def test_an_identify_message_prints_plain_numbers_not_numpy_reprs(tmp_path, capsys):
    """A time column that goes back said "(data row 2: np.float64(9.997999999999998) after
    np.float64(10.0))"."""
    csv = tmp_path / "back.csv"
    csv.write_text("time_s,grf_x_n,grf_y_n,cop_x_m,cog_x_m,cog_y_m\n10.0,0,0,0,0,1\n9.998,0,0,0,0,1\n"
                   "9.996,0,0,0,0,1\n")
    err = _identify_error(capsys, ["--csv", str(csv), "--out", str(tmp_path / "r.toml")])
    assert "time_s is not strictly increasing (data row 2: 9.998 after 10.0)" in err and "np." not in err


def test_a_markers_file_shorter_than_the_forces_is_named_when_identify_fails(tmp_path, capsys):
    """A markers file of a few rows cut the trial to them and said only "no stance found"; the
    failure says how much of the forces the markers cover."""
    forces, markers = copied_files(tmp_path)
    markers.write_text("".join(markers.read_text().splitlines(keepends=True)[:5]))
    err = _identify_error(capsys, ["--grf", str(forces), "--markers", str(markers), "--belt-speed", "4.5",
                                   "--out", str(tmp_path / "r.toml")])
    assert f"(the trial is the 0.020 s that --markers '{markers}' covers (4 rows) of the 5.997 s of --grf)" in err, err


@pytest.mark.parametrize("which, rows", [("forces", "header"), ("forces", "every"), ("markers", "header")])
def test_a_separator_at_the_end_of_the_lines_is_read_as_the_file_without_it(which, rows, tmp_path):
    """A Fukuchi file saved with a tab at the end of its header (as a spreadsheet may write it) was
    "layout not recognised"; it now reads as the same series as the file without it."""
    from slip_env.identify.readers import read_forces, read_markers

    forces, markers = copied_files(tmp_path)
    path = forces if which == "forces" else markers
    original = path.read_text()
    lines = original.splitlines(keepends=True)
    upto = 1 if rows == "header" else len(lines)
    altered = tmp_path / f"tab_{path.name}"
    altered.write_text("".join(ln.rstrip("\r\n") + "\t\n" if i < upto else ln for i, ln in enumerate(lines)))
    read = read_forces if which == "forces" else read_markers
    a, b = read(path), read(altered)
    assert np.array_equal(a.time, b.time) and a.data.keys() == b.data.keys()
    assert all(np.array_equal(a.data[k], b.data[k], equal_nan=True) for k in a.data)


def test_a_quoted_cell_with_a_comma_is_one_field(tmp_path, trial_csv, capsys):
    """A trial with a quoted note column ("a, b") was refused as a row longer than its header; a
    row that is longer, quotes or not, still is."""
    from slip_env.identify import read_trial

    src = trial_csv("P1").read_text().splitlines()
    noted = [src[0] + ",note"] + [line + ',"a, b"' for line in src[1:]]
    ok = tmp_path / "noted.csv"
    ok.write_text("\n".join(noted) + "\n")
    plain = read_trial(trial_csv("P1"))
    got = read_trial(ok)
    assert all(np.array_equal(plain[k], got[k]) for k in plain)
    noted[3] += ',"x, y"'
    long = tmp_path / "long.csv"
    long.write_text("\n".join(noted) + "\n")
    err = _identify_error(capsys, ["--csv", str(long), "--out", str(tmp_path / "r.toml")])
    n = len(src[0].split(",")) + 1
    assert f"line 4 has more than {n} fields ({n + 1}: the header names {n} columns" in err, err


@pytest.mark.parametrize("flag, value", [("--axes", "+y,+z"), ("--cog", "grf"), ("--pelvis-markers", "RASI,LASI"),
                                         ("--grf-map", "time=Time:s,grf_x=Fx:N,grf_y=Fy:N,cop_x=COPx:mm")])
def test_a_flag_of_grf_trials_given_with_csv_is_refused(flag, value, tmp_path, trial_csv, capsys):
    """``--axes``, ``--cog`` and ``--pelvis-markers`` were silently ignored with ``--csv`` (a trial
    CSV has its own axes and COG columns); they are refused as ``--grf-map`` was."""
    err = _identify_error(capsys, ["--csv", str(trial_csv("P1")), flag, value, "--out", str(tmp_path / "r.toml")])
    assert f"{flag} goes with --grf, not --csv" in err, err
    assert not (tmp_path / "r.toml").exists()
