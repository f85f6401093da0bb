"""Golden outputs: they must not change.

* ``golden/reproduce.json``: ``python -m slip_env reproduce --json`` (every number).
* ``golden/comparison_P3_seed0.json``: ``python train.py --participant P3 --seed 0 --json``; its
  ``base``, ``paper_table4``, ``grid`` and ``cmaes`` rows (wall times and the store path inside the
  grid row's note aside).

**Under the locked versions** (``constraints.txt``: every installed package at its locked version)
both are compared bit for bit, except the ``cmaes`` row (below). **Under any other versions**, and
for the ``cmaes`` row always, every float is compared within ``REL_TOL = 1e-12`` relative, and the
rest (integers, booleans, strings, list lengths) exactly. An
error column (``stride_error_m`` = stride - target, and so on) is the difference of two close
numbers, so its tolerance is relative to the quantity it is the error of (``stride_m``,
``cadence_hz``, ``amplitude_mm``), not to the error itself.

Which values depend on library arithmetic: the ``cmaes`` row. CMA-ES draws its samples with numpy's
generator and adapts its covariance with numpy's eigendecomposition, and ``cma`` 4.0-4.6 and numpy
2.2-2.4 move its best point in the 14th-15th digit (``e_ref_j`` 805.6396874935265 with cma 4.6.0,
805.6396874935282 with cma 4.4.4-4.5.0). Its bits depend on the CPU too, under the very same
versions: numpy's eigendecomposition runs in OpenBLAS, which picks its kernels for the CPU it starts
on. On one AMD EPYC with the locked versions, OpenBLAS's Zen and Haswell kernels give
805.6396874935298 and its Sandybridge kernels 805.6396874935265 (``OPENBLAS_CORETYPE``), so a bit
for bit comparison of this row fails on a new machine; it is compared within ``REL_TOL`` on every
install. Every other golden value comes from SlipRun's own compiled kernel and has been identical
under every version and machine tried. Re-record the files with
``python -m pytest tests/test_golden.py --record-golden`` after updating the lock (CONTRIBUTING.md):
it refuses unless every locked package is at its version, and keeps the PPO rows and the meta of
the comparison file (they come from a 500 k-step training run). Review the diff: a change beyond
the last digits is a change of behaviour, not of the lock.
"""

from __future__ import annotations

import json
import math
import re
import sys
from importlib import metadata
from pathlib import Path

import pytest

from slip_env.cli import main as cli_main

GOLDEN = Path(__file__).resolve().parent / "golden"
LOCK = Path(__file__).resolve().parents[1] / "constraints.txt"
REL_TOL = 1e-12
IGNORED = ("wall_s", "note", "grid_path")
#: an error column -> the quantity its tolerance is relative to
ERROR_SCALE = {"stride_error_m": "stride_m", "cadence_error_hz": "cadence_hz",
               "amplitude_error_mm": "amplitude_mm"}


def locked_versions(lock: Path = LOCK) -> dict[str, str]:
    """``{name: version}`` of every ``name==version`` line of the constraints file (local version
    labels such as ``+cpu`` dropped, as pip's ``==`` does)."""
    out = {}
    for line in lock.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, _, version = line.partition("==")
            out[name.strip().lower().replace("_", "-")] = version.strip().split("+", 1)[0]
    return out


def version_mismatches(lock: Path = LOCK) -> list[str]:
    """The locked packages installed at another version (or missing), as ``name have != locked``."""
    bad = []
    for name, want in locked_versions(lock).items():
        try:
            have = metadata.version(name).split("+", 1)[0]
        except metadata.PackageNotFoundError:
            continue  # an extra that is not installed cannot change a result
        if have != want:
            bad.append(f"{name} {have} != {want}")
    return bad


UNDER_LOCK = not version_mismatches()


#: rows whose values come from library arithmetic, compared within REL_TOL on every install
LIBRARY_ROWS = ("cmaes",)


def assert_close(got, want, path="", scale=None, exact=None):
    """``got == want`` bit for bit under the lock (``exact``, by default ``UNDER_LOCK``), else within
    REL_TOL (see the module docstring)."""
    if UNDER_LOCK if exact is None else exact:
        assert got == want, path
        return
    if isinstance(want, dict):
        assert isinstance(got, dict) and got.keys() == want.keys(), path
        for k in want:
            ref = want.get(ERROR_SCALE.get(k, k))
            assert_close(got[k], want[k], f"{path}.{k}", ref if isinstance(ref, float) else None, False)
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), path
        for i, (g, w) in enumerate(zip(got, want)):
            assert_close(g, w, f"{path}[{i}]", scale, False)
    elif isinstance(want, float) and not isinstance(want, bool) and isinstance(got, float):
        ref = abs(scale) if scale is not None else abs(want)
        assert math.isclose(got, want, rel_tol=0.0, abs_tol=REL_TOL * ref) or got == want, (
            f"{path}: {got!r} != {want!r} (tolerance {REL_TOL} x {ref!r})")
    else:
        assert got == want, path


def comparison_rows(tmp_path):
    """The base, paper_table4, grid (coarse, run here) and cmaes rows of ``train.py --participant P3
    --seed 0``."""
    from agents import train
    from slip_env import get_participant

    args = train.Args(participant="P3", seed=0, grid_dir=str(tmp_path / "grids"), progress=False)
    p = get_participant("P3")
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    study = train.Study(participant=p, target=p.targets(), args=args, run_dir=run_dir)
    return train.paper_rows(study) + [dict(train.grid_row(study)), dict(train.cmaes_row(study))]


def refuse_to_record_off_the_lock():
    bad = version_mismatches()
    if bad:
        pytest.fail("--record-golden needs the locked versions; installed: " + "; ".join(bad))


def test_reproduce_json_is_the_golden_file(tmp_path, record_golden):
    out = tmp_path / "reproduce.json"
    assert cli_main(["reproduce", "--json", str(out)]) == 0
    if record_golden:
        refuse_to_record_off_the_lock()
        (GOLDEN / "reproduce.json").write_text(out.read_text())
    assert_close(json.loads(out.read_text()), json.loads((GOLDEN / "reproduce.json").read_text()))


def test_comparison_rows_of_train_py_are_the_golden_ones(tmp_path, record_golden):
    rows = comparison_rows(tmp_path)
    path = GOLDEN / "comparison_P3_seed0.json"
    if record_golden:
        refuse_to_record_off_the_lock()
        comparison = json.loads(path.read_text())
        new = {r["method"]: r for r in rows}
        comparison["rows"] = [{k: (old[k] if k in IGNORED and k in old else v) for k, v in new[old["method"]].items()}
                              if old["method"] in new else old for old in comparison["rows"]]
        path.write_text(json.dumps(comparison, indent=2) + "\n")
    golden = {r["method"]: r for r in json.loads(path.read_text())["rows"]}
    for row in rows:
        want = {k: v for k, v in golden[row["method"]].items() if k not in IGNORED}
        got = {k: v for k, v in row.items() if k not in IGNORED}
        assert_close(got, want, row["method"], exact=UNDER_LOCK and row["method"] not in LIBRARY_ROWS)
    assert rows[2]["note"].startswith("coarse grid (w step 0.5, E_ref step 1 J, 37,625 runs) run here")


def test_the_lock_pins_every_direct_dependency():
    """Every requirement of pyproject.toml (extras included) has a line in constraints.txt."""
    import tomllib

    meta = tomllib.loads((LOCK.parent / "pyproject.toml").read_text())["project"]
    reqs = list(meta["dependencies"]) + [r for extra in meta["optional-dependencies"].values() for r in extra]
    locked = locked_versions()
    names = {re.split(r"[<>=!~\[; ]", r, maxsplit=1)[0].lower().replace("_", "-") for r in reqs}
    assert names - {"sliprun"} <= set(locked), sorted(names - set(locked))


def test_the_tolerance_comparison_catches_a_change_beyond_it(monkeypatch):
    """The unpinned comparison is not a pass-through: 2e-12 relative fails, 5e-13 passes, and an
    error column is judged on its quantity's scale."""
    monkeypatch.setattr(sys.modules[__name__], "UNDER_LOCK", False)
    row = {"stride_m": 0.8177159032128063, "stride_error_m": 0.0007159032128063458, "n": 3}
    assert_close({**row, "stride_m": row["stride_m"] * (1 + 5e-13)}, row)
    assert_close({**row, "stride_error_m": row["stride_error_m"] + 1.9e-14}, row)
    with pytest.raises(AssertionError):
        assert_close({**row, "stride_m": row["stride_m"] * (1 + 2e-12)}, row)
    with pytest.raises(AssertionError):
        assert_close({**row, "stride_error_m": row["stride_error_m"] + 5e-12}, row)
    with pytest.raises(AssertionError):
        assert_close({**row, "n": 4}, row)


def test_only_the_library_rows_are_compared_within_the_tolerance_under_the_lock():
    """Under the lock a row of SlipRun's own arithmetic must match bit for bit; the cmaes row (numpy's
    eigendecomposition, CPU-dependent in its last bits) within REL_TOL, and no further."""
    row = {"e_ref_j": 805.6396874935265, "n": 3}
    moved = {**row, "e_ref_j": 805.6396874935298}  # as OpenBLAS's Zen kernels give it
    assert "cmaes" in LIBRARY_ROWS and "grid" not in LIBRARY_ROWS
    with pytest.raises(AssertionError):
        assert_close(moved, row, "grid", exact=True)
    assert_close(moved, row, "cmaes", exact=False)
    with pytest.raises(AssertionError):
        assert_close({**row, "e_ref_j": row["e_ref_j"] * (1 + 2e-12)}, row, "cmaes", exact=False)
