"""Golden outputs recorded on main before the restructure (issue 8): they must not change.

* ``golden/reproduce.json``: ``python -m slip_env reproduce --json`` (every number, bit for bit).
* ``golden/comparison_P3_seed0.json``: ``python train.py --participant P3 --seed 0 --json``; its
  ``base``, ``paper_table4``, ``grid`` and ``cmaes`` rows must come out identical (wall times and
  the store path inside the grid row's note aside).
"""

from __future__ import annotations

import json
from pathlib import Path

from slip_env.cli import main as cli_main

GOLDEN = Path(__file__).resolve().parent / "golden"


def test_reproduce_json_is_bit_for_bit_the_golden_file(tmp_path):
    out = tmp_path / "reproduce.json"
    assert cli_main(["reproduce", "--json", str(out)]) == 0
    assert json.loads(out.read_text()) == json.loads((GOLDEN / "reproduce.json").read_text())


def test_comparison_rows_of_train_py_are_the_golden_ones(tmp_path):
    """The base, paper_table4, grid (coarse, run here) and cmaes rows of ``train.py --participant P3
    --seed 0``, identical to the golden file but for wall times and the store's path."""
    from agents import train
    from slip_env import get_participant

    args = train.Args(participant="P3", seed=0, grid_dir=str(tmp_path / "grids"), progress=False)
    p = get_participant("P3")
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    study = train.Study(participant=p, target=p.targets(), args=args, run_dir=run_dir)
    rows = train.paper_rows(study) + [dict(train.grid_row(study)), dict(train.cmaes_row(study))]
    golden = {r["method"]: r for r in json.loads((GOLDEN / "comparison_P3_seed0.json").read_text())["rows"]}
    for row in rows:
        want = {k: v for k, v in golden[row["method"]].items() if k not in ("wall_s", "note", "grid_path")}
        got = {k: v for k, v in row.items() if k not in ("wall_s", "note", "grid_path")}
        assert got == want, row["method"]
    assert rows[2]["note"].startswith("coarse grid (w step 0.5, E_ref step 1 J, 37,625 runs) run here")
