"""The test suite's numba cache warm-up (``tests/warm_numba.py``, run by ``conftest.py`` before the
xdist workers start) never holds the suite up: a part that fails is reported on one line and the
other part stops waiting for it at once."""

from __future__ import annotations

import time

import pytest
import warm_numba


@pytest.mark.parametrize("there", ["failed", "step_stance"])
def test_a_wait_ends_when_its_flag_or_the_other_part_s_failure_is_there(tmp_path, monkeypatch, there):
    """``failed``: the other part has failed; ``step_stance``: the flag waited for."""
    monkeypatch.setattr(warm_numba, "FLAG_WAIT_S", 60.0)
    (tmp_path / there).write_text("x")
    t0 = time.monotonic()
    warm_numba._wait(tmp_path / "step_stance")
    assert time.monotonic() - t0 < 5.0


def test_a_wait_is_bounded(tmp_path, monkeypatch):
    monkeypatch.setattr(warm_numba, "FLAG_WAIT_S", 0.3)
    t0 = time.monotonic()
    warm_numba._wait(tmp_path / "never")
    assert 0.3 <= time.monotonic() - t0 < 5.0


def test_a_part_that_fails_is_one_line_and_leaves_the_failed_flag(tmp_path, monkeypatch):
    """An unknown part fails in its process: warm() returns its exit and last error line, and the
    process wrote the ``failed`` file that ends the other part's waits."""
    monkeypatch.setattr(warm_numba, "PARTS", ("no_such_part",))
    wall, failed = warm_numba.warm(tmp_path)
    assert len(failed) == 1
    assert failed[0].startswith("no_such_part: exit 1: KeyError") and "\n" not in failed[0]
    assert (tmp_path / "failed").read_text() == "no_such_part"
    assert wall < warm_numba.TIMEOUT_S
