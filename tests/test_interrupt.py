"""Ctrl-C is honoured within about a second in simulate(), simulate_batch() and a grid run on one
worker: a real process gets SIGINT in the middle of a long compiled computation."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

LATENCY_S = 2.0
"""Largest time from SIGINT to the process's exit (the uninterrupted work left is >= 4 s of CPU)."""
SIGNAL_AFTER_S = 0.5
"""Delay between the child's 'start' line (its compiled code is loaded) and the signal."""

SIMULATE = """
from slip_env import ModelOptions, simulate
simulate("P1", duration_s=1.0, options=ModelOptions(dt_s=1e-4))
print("start", flush=True)
simulate("P1", duration_s=3600.0, options=ModelOptions(dt_s=1e-4))  # ~4 s of CPU in one call
print("finished", flush=True)
"""

BATCH = """
import numpy as np
from slip_env import simulate_batch
w, e = np.ones((20_000, 3)), np.full(20_000, 936.0)
simulate_batch("P1", w[:2], e[:2], threads=1)
print("start", flush=True)
simulate_batch("P1", w, e, threads=1)  # ~14 s of CPU in one call
print("finished", flush=True)
"""


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # background jobs inherit SIGINT ignored


def _interrupt(argv: list[str], repo, started) -> tuple[subprocess.CompletedProcess, float]:
    """Start argv, wait for ``started(proc)``, SIGINT it (as Ctrl-C does); (result, latency)."""
    proc = subprocess.Popen(argv, cwd=repo, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_default_sigint)
    try:
        started(proc)
        time.sleep(SIGNAL_AFTER_S)
        assert proc.poll() is None, proc.communicate()
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
        latency = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return subprocess.CompletedProcess(argv, proc.returncode, out, err), latency


def _reads_start(proc: subprocess.Popen) -> None:
    assert proc.stdout.readline().strip() == "start"


@pytest.mark.parametrize("code", [SIMULATE, BATCH], ids=["simulate", "simulate_batch"])
def test_ctrl_c_stops_a_long_compiled_call(code, repo):
    res, latency = _interrupt([sys.executable, "-c", code], repo, _reads_start)
    assert "finished" not in res.stdout
    assert res.returncode != 0 and "KeyboardInterrupt" in res.stderr, res.stderr
    assert latency < LATENCY_S, f"{latency:.2f} s from SIGINT to exit"


def test_ctrl_c_stops_a_one_worker_grid_mid_shard(tmp_path, repo):
    """``--workers 1`` computes the shard in the driver itself: Ctrl-C used to wait for the whole
    shard (thousands of runs); now the run stops at once, exits 130 and stores no partial shard."""
    args = [sys.executable, "-m", "agents.grid", "--participant", "P2", "--w-step", "0.25", "--e-step", "5",
            "--e-span", "40", "--shard-runs", "8192", "--workers", "1", "--out", str(tmp_path), "--no-progress"]

    def manifest_written(proc: subprocess.Popen) -> None:
        deadline = time.monotonic() + 120
        while not list(tmp_path.glob("P2/*/manifest.json")):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the grid did not start"
            time.sleep(0.01)

    res, latency = _interrupt(args, repo, manifest_written)
    assert res.returncode == 130, res.stderr
    assert "interrupted: 0 of 1 shards are stored" in res.stderr, res.stderr
    assert not list(tmp_path.glob("P2/*/shard-*.parquet"))
    assert latency < LATENCY_S, f"{latency:.2f} s from SIGINT to exit"
