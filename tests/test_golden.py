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
