"""The grid on a real multi-node Ray cluster emulated on this machine (agents/grid/testing.py:
``ray start`` head + worker nodes, 1 CPU each): a node killed mid-grid (SIGKILL to its raylet),
a driver killed mid-grid and resumed, the driver's own resubmission when Ray's retries are
spent, and a cluster left without a CPU (one error line, then resumed on a new node). Each must
store every shard exactly once, byte for byte the local backend's.

Slow (minutes): skipped by default; run with ``python -m pytest -m slow tests/test_ray_cluster.py``.
Skipped when Ray is not installed.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pandas as pd
import pytest

pytest.importorskip("ray")
pytestmark = pytest.mark.slow

from agents import grid as G
from agents.grid import run as grid_run
from slip_env.sweep.store import ShardWarning

from agents.grid import testing as bench_ray
from agents.grid.testing import EmulatedCluster

# 22,599 runs of 60 s in 89 shards: long enough that both nodes are busy when one is killed
SPEC = G.GridSpec.build("P1", w_step=0.25, e_step=10.0, e_span=300.0, shard_runs=256)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    df = G.run_grid(SPEC, out, workers=2, progress=False).load()
    return df, bench_ray.checksums(SPEC, out)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    with EmulatedCluster(tmp_path_factory.mktemp("cluster"), cpus=1) as c:
        yield c


def _assert_complete_and_identical(out, phase, reference):
    df_ref, sums_ref = reference
    assert phase.identical and phase.all_stored, phase
    assert phase.stored_twice == [], phase
    pd.testing.assert_frame_equal(G.load_grid(out, SPEC), df_ref)
    assert bench_ray.checksums(SPEC, out) == sums_ref


def test_one_node_equals_local(cluster, reference, tmp_path):
    phase = bench_ray.run_phase(SPEC, tmp_path, cluster.address, reference[1], "one node")
    _assert_complete_and_identical(tmp_path, phase, reference)
    assert set(phase.shards_per_node) == {cluster.nodes[0].ip}


def test_node_killed_mid_grid(cluster, reference, tmp_path):
    """SIGKILL to the second node's raylet while it computes: the grid completes on the head,
    every shard stored once, identical to the local backend."""
    victim = cluster.add_node()
    phase = bench_ray.node_loss(SPEC, tmp_path, cluster, victim, reference[1])
    _assert_complete_and_identical(tmp_path, phase, reference)
    assert phase.victim_before >= 1  # it was working when it died
    assert phase.sessions == 1 and sum(phase.shards_per_node.values()) == SPEC.n_shards
    assert phase.shards_per_node[cluster.nodes[0].ip] >= SPEC.n_shards - phase.shards_per_node.get(victim.ip, 0)
    victim.stop()


def test_driver_killed_mid_grid_then_resumed(cluster, reference, tmp_path):
    extra = cluster.add_node()
    try:
        phase = bench_ray.driver_loss(SPEC, tmp_path, cluster, reference[1])
        _assert_complete_and_identical(tmp_path, phase, reference)
        assert phase.sessions == 2  # the killed driver's and the resumed one's, no shard in both
    finally:
        extra.stop()  # the next test's cluster: the head and its own node


def _kill_when_busy(root: Path, victim, shards_on_victim: int = 1) -> tuple[threading.Thread, list[int]]:
    """A thread that SIGKILLs ``victim``'s raylet and workers once ``shards_on_victim`` of its shards
    are stored and one of its workers computes a shard at that moment (so a task is lost: Ray
    runs most shards on the driver's node, and a victim killed while idle fails no task; polled
    every 10 ms, a shard takes about 0.1 s); the list gets the number of shards stored then."""
    killed: list[int] = []

    def kill() -> None:
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline:
            log = (root / "log.jsonl").read_text() if (root / "log.jsonl").exists() else ""
            if log.count(f'"node": "{victim.ip}"') >= shards_on_victim and victim.running("_ray_shard"):
                killed.append(len(list(root.glob("shard-*.parquet"))))
                victim.kill_raylet()
                return
            time.sleep(0.01)

    thread = threading.Thread(target=kill, daemon=True)
    thread.start()
    return thread, killed


def test_driver_resubmits_when_ray_retries_are_spent(cluster, reference, tmp_path, monkeypatch):
    """With Ray's own retries off, the tasks lost with a killed node fail; the driver submits
    those shards again (one line each) and still stores every shard exactly once."""
    monkeypatch.setattr(grid_run, "RAY_TASK_RETRIES", 0)
    victim = cluster.add_node()
    killer, killed = _kill_when_busy(SPEC.root(tmp_path), victim, shards_on_victim=0)
    with pytest.warns(ShardWarning, match=r"shard \d+: its Ray task failed \(\w+Error"):
        df = G.run_grid(SPEC, tmp_path, backend="ray", address=cluster.address, progress=False).load()
    killer.join(timeout=5)
    assert killed and killed[0] < SPEC.n_shards, "the node was not killed mid-grid"
    pd.testing.assert_frame_equal(df, reference[0])
    phase = bench_ray.check(SPEC, tmp_path, reference[1], "resubmit", 1.0, [])
    assert phase.ok and phase.sessions == 1, phase
    victim.stop()


def test_cluster_without_cpu_gives_up_then_resumes(reference, tmp_path, tmp_path_factory, monkeypatch, capfd):
    """A head that only coordinates (0 CPUs) and one worker node, which dies mid-grid: with no
    CPU left the command gives up after RAY_NO_CPU_TIMEOUT_S with one error line (exit 1) that
    says how many shards are stored; every one of them is intact and the grid is not marked
    complete. The same command on a cluster with a new node computes only the missing shards,
    and the grid equals the local backend's."""
    monkeypatch.setattr(grid_run, "RAY_NO_CPU_TIMEOUT_S", 3.0)
    monkeypatch.setattr(grid_run, "RAY_WAIT_S", 1.0)
    root = SPEC.root(tmp_path)
    with EmulatedCluster(tmp_path_factory.mktemp("cpuless"), cpus=1, head_cpus=0) as c:
        victim = c.add_node()
        argv = [*bench_ray.grid_args(SPEC, tmp_path), "--backend", "ray", "--address", c.address]
        killer, killed = _kill_when_busy(root, victim)
        capfd.readouterr()
        assert G.main(argv) == 1
        killer.join(timeout=5)
        err = capfd.readouterr().err
        stored = len(list(root.glob("shard-*.parquet")))
        assert killed and stored < SPEC.n_shards, "the node was not killed mid-grid"
        assert err == (f"python -m agents.grid: error: no Ray node with a CPU for 3 s, {SPEC.n_shards - stored} "
                       f"shards left; {stored} of {SPEC.n_shards} shards are stored in {root}; run the same "
                       "command to resume\n")  # the whole of stderr, Ray's own lines included
        assert not (root / "complete.json").exists()
        first = bench_ray.checksums(SPEC, tmp_path)
        assert len(first) == stored and all(reference[1][name] == digest for name, digest in first.items())
        victim.stop()
        c.add_node()
        assert G.main(argv) == 0
    phase = bench_ray.check(SPEC, tmp_path, reference[1], "resumed", 1.0, [])
    assert phase.ok and phase.sessions == 2, phase
    pd.testing.assert_frame_equal(G.load_grid(tmp_path, SPEC), reference[0])
