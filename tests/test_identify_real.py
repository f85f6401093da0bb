"""Identification on real treadmill data: the readers, the COG methods, the bounded fit and the
CLI, on the shipped excerpts of two real trials (Fukuchi, Fukuchi and Duarte 2017, PeerJ
5:e3298; slip_env/data/fukuchi2017/README.md)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from slip_env.cli.identify import cli_identify
from slip_env.identify import IdentificationError, IdentifyConfig, identify
from slip_env.identify.cog import COG_METHODS, assemble_trial, fill_gaps, rigid_fill
from slip_env.identify.config import FIT_METHODS, fit_config
from slip_env.identify.readers import (FUKUCHI_FORCE_RATE_HZ, parse_axes, parse_column_map, read_forces, read_markers,
                                       regular_clock)

from real_trials import DATA, MASS_KG, TRIALS, files, run_cli as _cli, series  # noqa: F401 (series: a fixture)

CFG = IdentifyConfig(min_steps=10)


# --------------------------------------------------------------------------- readers
def test_excerpts_and_participants_ship_with_the_package():
    assert (DATA / "README.md").read_text().count("PeerJ 5:e3298") >= 1
    info = pd.read_csv(DATA / "participants.csv")
    assert dict(zip(info.Subject, info.mass_kg)) == {2: 80.0, 8: 69.0}


def test_fukuchi_layout_recognised_and_on_one_clock(series):
    f, m = series["RBDS008runT35"]
    assert f.rate_hz == FUKUCHI_FORCE_RATE_HZ and f.n == 1800 and f.time[0] == 0.0
    assert m.rate_hz == pytest.approx(150.0, rel=1e-5) and m.n == 900
    assert set(m.data) == {"R.ASIS", "L.ASIS", "R.PSIS", "L.PSIS", "R.Iliac.Crest", "L.Iliac.Crest"}
    raw = pd.read_csv(files("RBDS008runT35")[0], sep="\t")
    np.testing.assert_array_equal(f.data["force"][:, 1], raw.Fy.to_numpy())  # Fy is up
    np.testing.assert_allclose(f.data["cop"][:, 0], raw.COPx.to_numpy() / 1e3)  # mm -> m
    rawm = pd.read_csv(files("RBDS008runT35")[1], sep="\t")
    np.testing.assert_allclose(m.data["R.ASIS"][:, 1], rawm["R.ASISY"].to_numpy() / 1e3)
    # the printed times (1 ms) are within half a millisecond of the regular 150 Hz clock
    assert np.abs(m.time - rawm.Time.to_numpy()).max() <= 0.5e-3 + 1e-9


def test_delimited_reader_with_a_column_map_gives_the_same_series(tmp_path, series):
    f, _ = series["RBDS002runT45"]
    raw = pd.read_csv(files("RBDS002runT45")[0], sep="\t")
    # another lab: comma-separated, seconds, forces in kN, COP in m, z up (forward +x, up +z)
    df = pd.DataFrame({"t": (raw.Time - 1) / 300.0, "Fap": raw.Fx / 1e3, "Fml": -raw.Fz / 1e3, "Fv": raw.Fy / 1e3,
                       "CoP_AP": raw.COPx / 1e3, "CoP_ML": -raw.COPz / 1e3})
    path = tmp_path / "lab.csv"
    df.to_csv(path, index=False)
    g = read_forces(path, "time=t:s,grf_x=Fap:kN,grf_y=Fml:kN,grf_z=Fv:kN,cop_x=CoP_AP:m,cop_y=CoP_ML:m", "+x,+z")
    assert g.rate_hz == pytest.approx(300.0, rel=1e-9)
    np.testing.assert_allclose(g.data["force"][:, :2], f.data["force"][:, :2], atol=1e-9)
    np.testing.assert_allclose(g.data["cop"][:, 0], f.data["cop"][:, 0], atol=1e-12)


@pytest.mark.parametrize("edit", ["byte_order_mark", "quoted_header"])
def test_a_spreadsheet_saved_header_reads_as_the_original(tmp_path, series, edit):
    """A UTF-8 byte-order mark before the header, or double quotes around each column name (as a
    spreadsheet saves CSV), change nothing in the series read (the Fukuchi et al. 2017 excerpts)."""
    trial = "RBDS002runT45"
    f, m = series[trial]
    for src, reader, ref in ((files(trial)[0], read_forces, f), (files(trial)[1], read_markers, m)):
        head, rest = src.read_text().split("\n", 1)
        if edit == "byte_order_mark":
            head = "\ufeff" + head
        else:
            head = "\t".join(f'"{c}"' for c in head.split("\t"))
        path = tmp_path / src.name
        path.write_text(head + "\n" + rest, encoding="utf-8")
        got = reader(path)
        assert np.array_equal(got.time, ref.time)
        assert set(got.data) == set(ref.data)
        assert all(np.array_equal(got.data[k], ref.data[k], equal_nan=True) for k in ref.data)


def _write_mot(path, f):
    n = f.n
    cols = {"time": f.time, "ground_force_vx": f.data["force"][:, 0], "ground_force_vy": f.data["force"][:, 1],
            "ground_force_vz": f.data["force"][:, 2], "ground_force_px": f.data["cop"][:, 0],
            "ground_force_py": f.data["cop"][:, 1], "ground_force_pz": f.data["cop"][:, 2]}
    head = f"trial.mot\nversion=1\nnRows={n}\nnColumns={len(cols)}\ninDegrees=yes\nendheader\n"
    body = "\t".join(cols) + "\n" + "\n".join("\t".join(f"{cols[c][i]:.10g}" for c in cols) for i in range(n)) + "\n"
    path.write_text(head + body)


def _write_trc(path, m, unit="mm"):
    names = list(m.data)
    s = 1e3 if unit == "mm" else 1.0
    lines = [f"PathFileType\t4\t(X/Y/Z)\t{path.name}",
             "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
             f"150\t150\t{m.n}\t{len(names)}\t{unit}\t150\t1\t{m.n}",
             "Frame#\tTime\t" + "\t\t\t".join(names) + "\t\t",
             "\t\t" + "\t".join(f"X{i + 1}\tY{i + 1}\tZ{i + 1}" for i in range(len(names)))]
    for i in range(m.n):
        vals = []
        for nm in names:
            v = m.data[nm][i] * s
            vals += ["" if not np.isfinite(x) else f"{x:.10g}" for x in v]
        lines.append(f"{i + 1}\t{m.time[i]:.6f}\t" + "\t".join(vals))
    path.write_text("\n".join(lines) + "\n")


def test_opensim_mot_and_trc_round_trip(tmp_path, series):
    f, m = series["RBDS002runT45"]
    _write_mot(tmp_path / "grf.mot", f)
    _write_trc(tmp_path / "markers.trc", m)
    g = read_forces(tmp_path / "grf.mot")
    k = read_markers(tmp_path / "markers.trc")
    assert "OpenSim .mot" in g.meta["layout"] and "OpenSim .trc" in k.meta["layout"]
    np.testing.assert_allclose(g.data["force"], f.data["force"], rtol=1e-9, atol=1e-9)
    st = f.data["force"][:, 1] > 0
    np.testing.assert_allclose(g.data["cop"][st], f.data["cop"][st], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(k.data["L.PSIS"], m.data["L.PSIS"], rtol=1e-9, atol=1e-12)  # NaN where not seen
    assert np.isnan(k.data["L.PSIS"]).any()
    a, _ = assemble_trial(f, m)
    b, _ = assemble_trial(g, k)
    for c in a:
        on = a["grf_y_n"] > 0 if c == "cop_x_m" else slice(None)  # the COP only exists in stance
        np.testing.assert_allclose(b[c][on], a[c][on], rtol=1e-7, atol=1e-9)
    ka = identify(a, belt_speed_mps=4.5, config=CFG).k_n_per_m
    assert identify(b, belt_speed_mps=4.5, config=CFG).k_n_per_m == pytest.approx(ka, rel=1e-6)


def test_c3d_markers_through_ezc3d(tmp_path, series):
    ezc3d = pytest.importorskip("ezc3d")
    _, m = series["RBDS008runT35"]
    c = ezc3d.c3d()
    names = list(m.data)
    pts = np.ones((4, len(names), m.n))
    for j, nm in enumerate(names):
        pts[:3, j, :] = (m.data[nm] * 1e3).T
    c["parameters"]["POINT"]["RATE"]["value"] = [150.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = names
    c.add_parameter("POINT", "UNITS", ["mm"])
    c["data"]["points"] = pts
    c.write(str(tmp_path / "m.c3d"))
    k = read_markers(tmp_path / "m.c3d")
    assert k.rate_hz == 150.0 and list(k.data) == names
    np.testing.assert_allclose(k.data["R.ASIS"], m.data["R.ASIS"], rtol=1e-6)


C3D_ORIGIN_MM = np.array([0.0, 0.0, -40.0])
"""FORCE_PLATFORM:ORIGIN of the written plate (mm, in the plate's frame): the transducer origin
40 mm below the centre of the working surface (the C3D manual: z down, so ORIGIN(3) < 0)."""


def _write_c3d(path, f, m, up="y", plates=1, unit="mm"):
    """A C3D of a trial as a lab writes it: the markers of ``m`` (mm, 150 Hz POINT data; none if
    ``m`` is None) and the forces of ``f`` as type-2 force platforms (ANALOG channels Fx Fy Fz Mx My
    Mz at 300 Hz, in each plate's frame, z down, moments about the transducer origin; none if ``f``
    is None), in a lab frame with y or z up, lengths in ``unit`` (POINT:UNITS: mm or m).

    The analogs are the plate's components of the ground reaction force on the runner, as BTK,
    OpenSim and ezc3d read a type-2 plate (ezc3d's force is the plate frame turned to the lab by
    the CORNERS, the COP is -My/Fz, Mx/Fz about the surface centre). With ``plates=2`` the trial is
    split over two plates side by side (a split-belt treadmill): each carries part of the force at
    its own COP, and the two wrenches add up to the trial's."""
    import ezc3d

    # project (x forward, y up, z lateral) -> lab: y up is the same frame; z up is (x, -z, y)
    P = np.eye(3) if up == "y" else np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    vert = P @ np.array([0.0, 1.0, 0.0])
    ex = np.array([1.0, 0, 0])
    ez = -vert  # the plate's z points down
    R = np.stack([ex, np.cross(ez, ex), ez], axis=1)  # columns: the plate's axes in the lab
    u = {"mm": 1.0, "m": 1e-3}[unit]  # mm -> unit
    c3 = ezc3d.c3d()
    names = list(m.data) if m is not None else []
    n_pt = m.n if m is not None else f.n // 2
    pts = np.ones((4, len(names), n_pt))
    for j, nm in enumerate(names):
        pts[:3, j, :] = (m.data[nm] * 1e3 * u @ P.T).T
    c3["parameters"]["POINT"]["RATE"]["value"] = [150.0]
    c3["parameters"]["POINT"]["LABELS"]["value"] = names
    c3.add_parameter("POINT", "UNITS", [unit])
    c3["data"]["points"] = pts
    if f is None:
        c3.write(str(path))
        return path
    force = f.data["force"] @ P.T
    cop_mm = f.data["cop"] * 1e3 * u @ P.T  # in unit
    assert np.all(cop_mm @ vert == 0.0)  # the COP is on the surface (height 0)
    half = (1000.0 * u, (250.0 if plates == 2 else 500.0) * u)  # a 2 m x 1 m belt, or two 0.5 m halves
    centres = [P @ np.array([2000.0, 0.0, 1000.0]) * u]
    loads = [(force, cop_mm)]
    if plates == 2:  # 40 % of the load on the left plate, 250 mm left of the COP; the rest on the right
        d = P @ np.array([0.0, 0.0, 250.0]) * u
        centres = [centres[0] + d, centres[0] - d]
        alpha = 0.4
        loads = [(alpha * force, cop_mm + d), ((1 - alpha) * force, cop_mm - alpha / (1 - alpha) * d)]
    analogs, labels, corners = [], [], []
    for i, (c, (fl, cl)) in enumerate(zip(centres, loads)):
        a, b = half
        corners.append(np.stack([c + a * R[:, 0] + b * R[:, 1], c - a * R[:, 0] + b * R[:, 1],
                                 c - a * R[:, 0] - b * R[:, 1], c + a * R[:, 0] - b * R[:, 1]], axis=1))
        f_pl = fl @ R
        r_pl = (cl - c) @ R
        m_pl = np.cross(r_pl + C3D_ORIGIN_MM * u, f_pl)  # about the transducer origin, N unit
        analogs += [f_pl.T, m_pl.T]
        labels += [f"{q}{i + 1}" for q in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")]
    an = c3["parameters"]["ANALOG"]
    an["RATE"]["value"] = [300.0]
    an["LABELS"]["value"] = labels
    an["UNITS"]["value"] = ["N", "N", "N", f"N{unit}", f"N{unit}", f"N{unit}"] * plates
    c3["data"]["analogs"] = np.concatenate(analogs, axis=0)[None]
    fp = c3["parameters"]["FORCE_PLATFORM"]
    fp["USED"]["value"] = [plates]
    fp["TYPE"]["value"] = [2] * plates
    fp["CORNERS"]["value"] = np.stack(corners, axis=2)  # (3, 4, plates)
    fp["ORIGIN"]["value"] = np.stack([C3D_ORIGIN_MM * u] * plates, axis=1)  # (3, plates)
    fp["CHANNEL"]["value"] = np.arange(1, 6 * plates + 1).reshape(plates, 6).T  # (6, plates), 1-based, int
    c3.write(str(path))
    return path


@pytest.mark.parametrize("up, plates, unit", [("y", 1, "mm"), ("z", 1, "mm"), ("z", 1, "m"), ("z", 2, "mm")])
def test_c3d_forces_through_ezc3d(tmp_path, series, up, plates, unit):
    """A type-2 force platform written with the real runner 8's forces reads back as the source:
    the force to float32 rounding, the COP (from the moments) to its propagation, at 300 Hz, in SI
    from a file in mm or m (POINT:UNITS, which ezc3d gives the COP in)."""
    pytest.importorskip("ezc3d")
    from slip_env.identify.readers_c3d import read_c3d_forces

    f, m = series["RBDS008runT35"]
    axes = "+x,+y" if up == "y" else "+x,+z"
    path = _write_c3d(tmp_path / "trial.c3d", f, m, up, plates, unit)
    g = read_c3d_forces(path, axes)
    h = read_forces(path, axes=axes)  # the identify command's reader, by the .c3d suffix
    for k in ("force", "cop"):
        np.testing.assert_array_equal(h.data[k], g.data[k])
    assert g.rate_hz == 300.0 and h.rate_hz == 300.0 and g.n == f.n == 1800
    assert f"C3D ({plates} force platform(s)" in g.meta["layout"]
    np.testing.assert_allclose(g.time, f.time, rtol=0, atol=1e-12)
    eps = 2.0 ** -24  # float32 rounds to nearest: relative error at most 2^-24
    # one plate: each component is one float32 rounding (CORNERS make the turn a signed permutation);
    # two plates: the sum of two such, each at most eps of its part (|part| <= |total|)
    np.testing.assert_allclose(g.data["force"], f.data["force"], rtol=plates * eps, atol=0)
    # the COP is -My/Fz, Mx/Fz of rounded moments and forces: with r the COP from the surface centre
    # and o the ORIGIN, |M| <= (|r| + |o|) |F| and the error is at most 3 eps (|r| + |o|) |F| / Fz;
    # 4 eps, plus 1e-12 m for the float64 arithmetic of the weighting
    st = f.data["force"][:, 1] > 0
    fn = np.linalg.norm(f.data["force"], axis=1)
    r = np.linalg.norm(f.data["cop"] - np.array([2.0, 0.0, 1.0]), axis=1) * 1e3 + (250.0 if plates == 2 else 0.0)
    tol = 4 * eps * (r + np.linalg.norm(C3D_ORIGIN_MM)) * fn / np.where(st, f.data["force"][:, 1], 1.0) * 1e-3
    if plates == 2:  # r above: + 250 mm (each plate's COP from its centre); the 40/60 weighting of the
        tol = tol * 2.5  # two plates' errors and of their rounded weights (COPs 417 mm apart): x 2.5
    err = np.abs(g.data["cop"] - f.data["cop"]).max(axis=1)
    assert st.sum() > 600 and np.all(err[st] <= tol[st] + 1e-12), (err[st] / (tol[st] + 1e-12)).max()
    assert np.all(np.isfinite(g.data["cop"]))


def test_c3d_without_force_platform_is_a_one_line_error(tmp_path):
    ezc3d = pytest.importorskip("ezc3d")
    c = ezc3d.c3d()  # FORCE_PLATFORM:USED = 0, no analogs
    c["parameters"]["POINT"]["RATE"]["value"] = [150.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = ["RASI"]
    c["data"]["points"] = np.ones((4, 1, 30))
    c.write(str(tmp_path / "markers_only.c3d"))
    with pytest.raises(IdentificationError, match=r"^--grf: .*markers_only\.c3d.* has no force platform") as e:
        read_forces(tmp_path / "markers_only.c3d")
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("up, sign, axes, needle", [
    ("z", 1.0, "+x,+y", "points along +z, but axes '+x,+y' put up along +y"),  # a z-up lab read as y up
    ("y", -1.0, "+x,+y", "points along -y, but axes '+x,+y' put up along +y"),  # the force on the plate
])
def test_c3d_forces_not_upward_is_a_one_line_error(tmp_path, series, up, sign, axes, needle):
    pytest.importorskip("ezc3d")
    f, m = series["RBDS008runT35"]
    f = type(f)(f.time, {"force": sign * f.data["force"], "cop": f.data["cop"]}, f.units, f.source, f.rate_hz)
    path = _write_c3d(tmp_path / "trial.c3d", f, None, up)
    with pytest.raises(IdentificationError, match=r"^--grf: .*trial\.c3d.*: the platforms' mean force \(\d+(\.\d+)? N\) "
                       + re.escape(needle)) as e:
        read_forces(path, axes=axes)
    assert "\n" not in str(e.value) and "--axes" in str(e.value)


def test_c3d_forces_of_two_samples_is_a_one_line_error(tmp_path, series):
    pytest.importorskip("ezc3d")
    f, _ = series["RBDS008runT35"]
    i = np.flatnonzero(f.data["force"][:, 1] > 500)[:2]  # two samples of stance: upward, finite
    f = type(f)(f.time[:2], {"force": f.data["force"][i], "cop": f.data["cop"][i]}, f.units, f.source, f.rate_hz)
    path = _write_c3d(tmp_path / "short.c3d", f, None)
    with pytest.raises(IdentificationError, match=r"^--grf: .*short\.c3d.* has 2 analog sample\(s\) of its force "
                                                  r"platforms; need a few seconds$"):
        read_forces(path)


def _flat(d, prefix=""):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _flat(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v


def test_cli_identify_from_c3d_equals_the_text_layout(tmp_path, series):
    """``python -m slip_env identify --grf forces.c3d --markers markers.c3d`` (runner 8 written as a
    lab's C3D, z up, read with --axes) gives the parameters of the same data in the Fukuchi text
    layout. The reference's markers are the shipped ones with their 150 Hz clock printed in full:
    the shipped file prints time to 1 ms, and the clock fitted to it (150 Hz within 1e-5) moves the
    cadence SD by 8e-5 relative, which is the text's clock, not the C3D."""
    pytest.importorskip("ezc3d")
    import subprocess
    import sys
    import tomllib

    f, m = series["RBDS008runT35"]
    forces = _write_c3d(tmp_path / "forces.c3d", f, None, up="z")
    markers = _write_c3d(tmp_path / "markers.c3d", None, m, up="z")
    raw = pd.read_csv(files("RBDS008runT35")[1], sep="\t")
    raw["Time"] = np.arange(len(raw)) / 150.0
    raw.to_csv(tmp_path / "markers.txt", sep="\t", index=False, float_format="%.9f", na_rep="NaN")
    args = ["--belt-speed", "3.5", "--cog", "pelvis", "--name", "r8"]
    assert cli_identify(["--grf", str(files("RBDS008runT35")[0]), "--markers", str(tmp_path / "markers.txt"),
                         "--out", str(tmp_path / "txt.toml"), *args]) == 0
    root = Path(__file__).resolve().parents[1]
    res = subprocess.run([sys.executable, "-m", "slip_env", "identify", "--grf", str(forces), "--markers", str(markers),
                          "--axes", "+x,+z", "--out", str(tmp_path / "r.toml"), *args], cwd=tmp_path,
                         capture_output=True, text=True, timeout=300,
                         env={**__import__("os").environ, "PYTHONPATH": str(root)})
    assert res.returncode == 0, res.stderr
    assert "C3D (1 force platform(s), ezc3d)" in res.stdout and "16 complete steps" in res.stdout
    a = dict(_flat(tomllib.loads((tmp_path / "txt.toml").read_text())))
    b = dict(_flat(tomllib.loads((tmp_path / "r.toml").read_text())))
    assert a.keys() == b.keys()
    # float32 rounding (2^-24 = 6e-8 relative) of forces and markers moves a fitted value by at most
    # 1e-6 relative (measured: 1e-7); a spread over steps (the SDs) is a difference of close values,
    # so its floor is the rounding of a lab coordinate, 2^-24 x 2 m = 1.2e-7 m (1.2e-4 mm)
    floor = {"experiment.amplitude_sd_mm": 1.2e-4, "experiment.stride_sd_m": 1.2e-7}
    for k, v in a.items():
        if isinstance(v, float):
            assert b[k] == pytest.approx(v, rel=1e-6, abs=floor.get(k, 0.0)), k
        else:
            assert b[k] == v, k


def test_c3d_without_ezc3d_names_the_extra(tmp_path, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_ezc3d(name, *a, **kw):
        if name == "ezc3d":
            raise ImportError("no ezc3d")
        return real_import(name, *a, **kw)

    (tmp_path / "x.c3d").write_bytes(b"\x02\x50" + b"\x00" * 510)
    monkeypatch.setattr(builtins, "__import__", no_ezc3d)
    with pytest.raises(IdentificationError, match=r"sliprun\[c3d\]"):
        read_forces(tmp_path / "x.c3d")


def test_clock_axes_and_map_checks():
    t = np.round(np.arange(100) / 150.0, 3)
    clock, rate = regular_clock(t, "--markers", "Time")
    assert rate == pytest.approx(150.0, rel=1e-4)
    with pytest.raises(IdentificationError, match="not uniformly sampled"):
        regular_clock(np.r_[t[:50], t[50:] + 0.003], "--markers", "Time")
    ex, ey, ez = parse_axes("-y,+z")
    assert list(ex) == [0, -1, 0] and list(ey) == [0, 0, 1] and list(ez) == [-1, 0, 0]
    with pytest.raises(IdentificationError, match="axes"):
        parse_axes("+x,+x")
    assert parse_column_map("time=T:frame@300,grf_x=A:N,grf_y=B:kN,cop_x=C:mm", "--grf")["grf_y"] == ("B", "kN")
    with pytest.raises(IdentificationError, match="unit 'inch' of cop_x"):
        parse_column_map("time=T:s,grf_x=A:N,grf_y=B:N,cop_x=C:inch", "--grf")
    with pytest.raises(IdentificationError, match="lacks cop_x"):
        parse_column_map("time=T:s,grf_x=A:N,grf_y=B:N", "--grf")


# --------------------------------------------------------------------------- COG
def test_rigid_fill_recovers_a_hidden_pelvis_marker(series):
    _, m = series["RBDS008runT35"]
    names = ["R.ASIS", "L.ASIS", "R.PSIS", "L.PSIS"]
    data = {n: m.data[n].copy() for n in names}
    truth = data["L.PSIS"][300:330].copy()  # 200 ms: longer than the spline fill takes
    data["L.PSIS"][300:330] = np.nan
    with pytest.raises(IdentificationError, match="missing for 200 ms"):
        fill_gaps(data["L.PSIS"], m.time, 0.1, "--markers", "x", "L.PSIS")
    filled, n = rigid_fill(data, names)
    assert n == 30
    err = np.abs(filled["L.PSIS"][300:330] - truth).max()
    assert err < 0.01  # m: a pelvis is nearly rigid (skin motion of a few mm)


@pytest.mark.parametrize("trial", list(TRIALS))
def test_cog_methods_agree_in_height_and_differ_in_excursion(series, trial):
    f, m = series[trial]
    pel, ip = assemble_trial(f, m, "pelvis")
    grf, ig = assemble_trial(f, m, "grf")
    assert ip.method == "pelvis" and ig.method == "grf"
    assert abs(ip.height_m - ig.height_m) < 0.005  # the markers anchor the grf method's height
    assert 0.03 < ip.excursion_m < 0.12 and 0.03 < ig.excursion_m < 0.12
    with pytest.raises(IdentificationError, match="no COG columns"):
        assemble_trial(f, m, "columns")
    with pytest.raises(IdentificationError, match="needs --markers"):
        assemble_trial(f, None, "pelvis")


# --------------------------------------------------------------------------- fit
@pytest.mark.parametrize("trial", list(TRIALS))
@pytest.mark.parametrize("cog", ["pelvis", "grf"])
def test_bounded_fit_is_physical_on_real_runners(series, trial, cog):
    f, m = series[trial]
    cols, _ = assemble_trial(f, m, cog)
    v = TRIALS[trial]
    ident = identify(cols, belt_speed_mps=v, v_ref_mps=v, config=IdentifyConfig(min_steps=10, bootstrap=50))
    assert ident.c_ns_per_m >= 0.0 and 5e3 <= ident.k_n_per_m <= 60e3 and 0.8 <= ident.l0_m <= 1.3
    assert abs(ident.mass_kg / MASS_KG[trial] - 1) < 0.05
    assert ident.r2 >= 0.9
    lo, hi = ident.ci["k_n_per_m"]
    assert lo <= ident.k_n_per_m <= hi
    # the unconstrained fit, where a bound is active, is the non-physical one the bound replaces
    if ident.active_bounds:
        with pytest.raises(IdentificationError, match="non-physical"):
            identify(cols, belt_speed_mps=v, config=IdentifyConfig(min_steps=10, solver="lstsq"))
    # stride = belt speed / cadence (touchdown to touchdown), within the SD of the cadence
    e = ident.experiment
    assert e.stride_m * e.cadence_hz == pytest.approx(v, rel=0.02)


def test_bounded_equals_unconstrained_inside_the_bounds():
    from slip_env.identify.synthetic import synthetic_trial

    cols, _ = synthetic_trial("P1", duration_s=6.0, warmup_s=30.0)
    a = identify(cols, config=IdentifyConfig(solver="lstsq"))
    b = identify(cols)
    assert b.active_bounds == ()
    assert (a.k_n_per_m, a.c_ns_per_m, a.l0_m, a.f_push_n) == (b.k_n_per_m, b.c_ns_per_m, b.l0_m, b.f_push_n)


def test_fit_methods():
    assert tuple(FIT_METHODS) == ("bounded", "lstsq", "eq11")
    lit = fit_config("eq11")
    assert (lit.push_term, lit.filter_model, lit.contact_rule, lit.solver) == (False, False, "threshold", "lstsq")
    with pytest.raises(ValueError, match="fit"):
        fit_config("magic")
    with pytest.raises(ValueError, match="solver"):
        IdentifyConfig(solver="magic")


# --------------------------------------------------------------------------- CLI
@pytest.mark.parametrize("cog", ["pelvis", "grf"])
def test_cli_identifies_a_real_runner(tmp_path, capsys, cog):
    rc, out = _cli(tmp_path, "RBDS008runT35", "--cog", cog, "--plot", str(tmp_path / "fit.png"), "--name", "r8")
    text = capsys.readouterr().out
    assert rc == 0, text
    head = out.read_text()
    assert "active bounds:" in head and "bootstrap CI" in head and "residual" in head and f"COG: {cog}" in head
    assert "v_ref_mps = 3.5" in head
    assert (tmp_path / "fit.png").stat().st_size > 10_000


@pytest.mark.parametrize("extra, needle", [
    (["--cog", "columns"], "no COG columns"),
    (["--pelvis-markers", "RASI,NOPE"], "no marker 'NOPE'"),
    (["--grf-map", "time=Time:s,grf_x=Fx:N,grf_y=Fy:N,cop_x=COPx:inch"], "unit 'inch'"),
    (["--grf-map", "time=Time:frame@300,grf_x=Fx:N,grf_y=Fy:N,cop_x=COPx:m"], "cop"),
    (["--markers-map", "time=Time:s,unit=m"], "check the unit"),
    (["--apex-speed", "pelvis"], "--apex-speed"),
])
def test_cli_bad_input_one_line_nothing_written(tmp_path, capsys, extra, needle):
    rc, out = _cli(tmp_path, "RBDS002runT45", "--plot", str(tmp_path / "fit.png"), *extra)
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and needle in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_cli_needs_belt_speed_and_one_input(tmp_path, capsys):
    fo, ma = files("RBDS008runT35")
    assert cli_identify(["--grf", str(fo), "--markers", str(ma), "--out", str(tmp_path / "o.toml")]) == 2
    assert "--belt-speed" in capsys.readouterr().err
    assert cli_identify(["--out", str(tmp_path / "o.toml")]) == 2
    assert "either --csv" in capsys.readouterr().err
    (tmp_path / "lab.txt").write_text("a\tb\n1\t2\n")
    assert cli_identify(["--grf", str(tmp_path / "lab.txt"), "--belt-speed", "3", "--out", str(tmp_path / "o.toml")]) == 2
    assert "layout not recognised" in capsys.readouterr().err
    assert not (tmp_path / "o.toml").exists()


def test_columns_method_reads_the_files_cog(tmp_path, series):
    """--cog columns: a lab file with COG columns (here the pelvis centroid, written in mm with the
    forces) gives the same trial and fit as the pelvis method it came from."""
    f, m = series["RBDS008runT35"]
    pel, _ = assemble_trial(f, m, "pelvis")
    df = pd.DataFrame({"time_ms": pel["time_s"] * 1e3, "Fx": pel["grf_x_n"], "Fy": pel["grf_y_n"],
                       "COPx": pel["cop_x_m"] * 1e3, "COGx": pel["cog_x_m"] * 1e3, "COGy": pel["cog_y_m"] * 1e3})
    path = tmp_path / "lab.txt"
    df.to_csv(path, sep=";", index=False, float_format="%.9f")
    g = read_forces(path, "time=time_ms:ms,grf_x=Fx:N,grf_y=Fy:N,cop_x=COPx:mm,cog_x=COGx:mm,cog_y=COGy:mm")
    cols, info = assemble_trial(g, None, "columns")
    assert info.method == "columns" and info.markers == ()
    for c in pel:
        np.testing.assert_allclose(cols[c], pel[c], rtol=0, atol=1e-8)
    a = identify(pel, belt_speed_mps=3.5, config=CFG)
    b = identify(cols, belt_speed_mps=3.5, config=CFG)
    assert b.k_n_per_m == pytest.approx(a.k_n_per_m, rel=1e-5) and b.l0_m == pytest.approx(a.l0_m, rel=1e-6)


@pytest.mark.parametrize("text, needle", [
    ("trial.mot\nversion=1\ntime\tground_force_vx\n0\t1\n", "no 'endheader'"),
    ("trial.mot\nendheader\ntime\tF1\n0\t1\n0.01\t1\n0.02\t1\n", "no complete force plate"),
    ("trial.mot\nendheader\ntime\tp_vx\tp_vy\tp_vz\tp_px\tp_py\n0\t1\t1\t1\t1\t1\n", "missing p_pz"),
])
def test_mot_errors_name_the_file_and_column(tmp_path, text, needle):
    (tmp_path / "g.mot").write_text(text)
    with pytest.raises(IdentificationError, match=needle) as e:
        read_forces(tmp_path / "g.mot")
    assert "g.mot" in str(e.value) and "\n" not in str(e.value)


def test_trc_errors_name_the_unit_and_rate(tmp_path, series):
    _, m = series["RBDS008runT35"]
    _write_trc(tmp_path / "m.trc", m, unit="mm")
    text = (tmp_path / "m.trc").read_text()
    (tmp_path / "inch.trc").write_text(text.replace("\tmm\t150", "\tin\t150", 1))
    with pytest.raises(IdentificationError, match="Units 'in' is not one of m, cm, mm"):
        read_markers(tmp_path / "inch.trc")
    lines = text.splitlines()
    lines[2] = lines[2].replace("150\t150", "100\t100", 1)
    (tmp_path / "rate.trc").write_text("\n".join(lines) + "\n")
    with pytest.raises(IdentificationError, match="DataRate says 100"):
        read_markers(tmp_path / "rate.trc")
    (tmp_path / "not.trc").write_text("hello\n" * 10)
    with pytest.raises(IdentificationError, match="not a .trc file"):
        read_markers(tmp_path / "not.trc")
    # metres: the same markers
    _write_trc(tmp_path / "m_m.trc", m, unit="m")
    np.testing.assert_allclose(read_markers(tmp_path / "m_m.trc").data["R.ASIS"], m.data["R.ASIS"], atol=1e-12)


def test_delimited_markers_with_a_map_and_frame_clock(tmp_path, series):
    _, m = series["RBDS008runT35"]
    df = pd.DataFrame({"frame": np.arange(1, m.n + 1)})
    for nm in ("R.ASIS", "L.ASIS", "R.PSIS", "L.PSIS"):
        for j, ax in enumerate("XYZ"):
            df[f"{nm}_{ax}"] = m.data[nm][:, j] * 1e2  # cm
    df.to_csv(tmp_path / "mk.csv", index=False)
    k = read_markers(tmp_path / "mk.csv", "time=frame:frame@150,unit=cm")
    assert k.rate_hz == 150.0 and set(k.data) == {"R.ASIS", "L.ASIS", "R.PSIS", "L.PSIS"}
    np.testing.assert_allclose(k.data["R.ASIS"], m.data["R.ASIS"], atol=1e-12)
    with pytest.raises(IdentificationError, match="frame column 'frame' must count 1 by 1"):
        df.assign(frame=df.frame * 2).to_csv(tmp_path / "bad.csv", index=False)
        read_markers(tmp_path / "bad.csv", "time=frame:frame@150,unit=cm")


def test_base_gains_at_the_runners_speed_hold_a_real_runner(series):
    """Table 3's gains (searched at 2.22 m/s) let runner 8 (3.5 m/s, shipped excerpt, pelvis COG)
    fall; agents.base_gains at its own v_ref finds gains with which the default strategy runs 60 s
    and settles at v_ref (docs/MODEL.md, "Real runners")."""
    from agents.base_gains import search, with_gains
    from slip_env import simulate
    from slip_env.identify import to_participant

    f, m = series["RBDS008runT35"]
    cols, _ = assemble_trial(f, m, "pelvis")
    p = to_participant(identify(cols, belt_speed_mps=3.5, v_ref_mps=3.5), name="r8")
    assert p.v_ref_mps == 3.5 and p.base_gains_source.startswith("Table 3")
    res = search(p, kk=(-8000.0, 0.0, 500.0), kth=(0.0, 0.6, 0.04), kf=(0.0, 80.0, 4.0), progress=False)
    assert res.table3.status != "ok"
    q = with_gains(p, res)
    s = simulate(q, weights=(1.0, 1.0, 1.0), e_ref_j=q.table4_e_ref_j, duration_s=60.0).summary
    assert s.status == "ok" and s.settled and abs(s.speed_mps - 3.5) <= 0.002
    assert (q.k_k_base, q.k_theta_base, q.k_f_base) != (p.k_k_base, p.k_theta_base, p.k_f_base)


def test_c3d_that_is_not_one_is_a_one_line_error(tmp_path):
    pytest.importorskip("ezc3d")
    (tmp_path / "bad.c3d").write_text("garbage\nmore\n")
    for reader, label in ((read_forces, "--grf"), (read_markers, "--markers")):
        with pytest.raises(IdentificationError, match=f"{label}: cannot read .*bad.c3d.* as C3D") as e:
            reader(tmp_path / "bad.c3d")
        assert "\n" not in str(e.value)
