"""The grid on a Ray cluster that loses a node, and a driver that is killed and resumed; and the
grid's throughput on one node and on two, in the same session. The cluster is emulated on this
machine (benchmarks/ray_cluster.py: real ``ray start`` nodes, 1 CPU each, loopback addresses).

    python benchmarks/bench_ray.py                       # P1, 110,079 runs of 60 s, 108 shards
    python benchmarks/bench_ray.py --w-step 0.2 --e-step 1           # 400,631 runs, 392 shards (~11 min)

Phases, each a fresh grid store and a real driver (``python -m agents.grid ...``, the local
backend with 2 workers for the reference, ``--backend ray --address ...`` for the others):

1. reference: the local backend (2 worker processes);
2. throughput: the head alone (1 CPU) and the head plus node1 (1 CPU each), ``--repeats`` times
   each, alternated (1, 2, 2, 1, ...) since the machine is shared; medians;
3. node lost: two nodes, node1's raylet SIGKILLed once a quarter of the shards is stored and
   node1 has computed one of them;
4. driver lost: two nodes (node1 replaced by a fresh node), the driver SIGKILLed once 40 % of
   the shards is stored, then the same command again.

Every Ray phase must give the reference's shards byte for byte (the manifests' SHA-256 of every
shard are equal), store every shard, and store no shard twice (log.jsonl has one line per shard
written; a shard Ray recomputed after a fault is still written once). Exit status 1 if any
check fails.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

sys.path[:0] = [str(Path(__file__).resolve().parents[1]), str(Path(__file__).resolve().parent)]  # this checkout
from ray_cluster import REPO, EmulatedCluster, Node  # noqa: E402

from agents.grid import GridSpec  # noqa: E402
from agents.grid.store import CHECKSUM_KEY  # noqa: E402
from slip_env.files import atomic_write_json  # noqa: E402


@dataclass
class Phase:
    """What one phase measured and checked."""

    name: str
    wall_s: float
    runs_per_s: float
    identical: bool
    all_stored: bool
    stored_twice: list[int]
    shards_per_node: dict[str, int] = field(default_factory=dict)
    task_s: float = 0.0
    """Sum of the shards' compute times inside their tasks (log.jsonl wall_s)."""
    task_cpu_s: float = 0.0
    """Sum of the CPU seconds the tasks got (log.jsonl cpu_s): below task_s when the cores were shared."""
    sessions: int = 1
    load_1min: float = 0.0
    notes: list[str] = field(default_factory=list)
    victim_before: int | None = None
    """Node loss: shards the lost node had computed when it was killed."""

    @property
    def ok(self) -> bool:
        return self.identical and self.all_stored and not self.stored_twice


def grid_args(spec: GridSpec, out: Path) -> list[str]:
    four = ["--potential-tactic", spec.options.potential_tactic] if spec.options.n_tactics == 4 else []
    return ["--participant", spec.participant.name, "--w-step", f"{spec.w_step:g}", "--e-step", f"{spec.e_step:g}",
            "--e-span", f"{spec.e_span:g}", "--duration", f"{spec.duration_s:g}", "--shard-runs", str(spec.shard_runs),
            "--out", str(out), "--no-progress", *four]


def driver(spec: GridSpec, out: Path, address: str | None, env: dict[str, str] | None = None) -> subprocess.Popen:
    """A driver process: the grid command on the local backend (2 workers) or on the cluster."""
    backend = ["--workers", "2"] if address is None else ["--backend", "ray", "--address", address]
    return subprocess.Popen([sys.executable, "-m", "agents.grid", *grid_args(spec, out), *backend], cwd=REPO,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def finish(proc: subprocess.Popen, what: str, timeout_s: float = 3600.0) -> str:
    out, err = proc.communicate(timeout=timeout_s)
    if proc.returncode != 0:
        raise RuntimeError(f"{what}: exit status {proc.returncode}: {err.strip()[-2000:]}")
    return out


def stored(spec: GridSpec, out: Path) -> int:
    return len(list(spec.root(out).glob("shard-*.parquet")))


def wait_for_shards(spec: GridSpec, out: Path, n: int, proc: subprocess.Popen) -> None:
    while stored(spec, out) < n:
        if proc.poll() is not None:
            raise RuntimeError(f"the driver ended before {n} shards were stored: {proc.communicate()[1][-2000:]}")
        time.sleep(0.05)


def checksums(spec: GridSpec, out: Path) -> dict[str, str]:
    return json.loads((spec.root(out) / "manifest.json").read_text()).get(CHECKSUM_KEY, {})


def log_sessions(spec: GridSpec, out: Path) -> list[list[dict[str, Any]]]:
    sessions: dict[str, list[dict[str, Any]]] = {}
    for line in (spec.root(out) / "log.jsonl").read_text().splitlines():
        rec = json.loads(line)
        sessions.setdefault(rec["session"], []).append(rec)
    return list(sessions.values())


def check(spec: GridSpec, out: Path, ref: dict[str, str], name: str, wall_s: float, notes: list[str]) -> Phase:
    sums = checksums(spec, out)
    sessions = log_sessions(spec, out)
    seen: dict[int, int] = {}
    per_node: dict[str, int] = {}
    task_s = cpu_s = 0.0
    for rec in (r for s in sessions for r in s):
        task_s += float(rec.get("wall_s", 0.0))
        cpu_s += float(rec.get("cpu_s", 0.0))
        seen[rec["shard"]] = seen.get(rec["shard"], 0) + 1
        node = rec.get("node", "local")
        per_node[node] = per_node.get(node, 0) + 1
    return Phase(name=name, wall_s=round(wall_s, 2), runs_per_s=round(spec.n_runs / wall_s, 1),
                 identical=sums == ref, all_stored=len(sums) == spec.n_shards == stored(spec, out),
                 stored_twice=sorted(i for i, k in seen.items() if k > 1), shards_per_node=per_node,
                 task_s=round(task_s, 1), task_cpu_s=round(cpu_s, 1),
                 sessions=len(sessions), load_1min=round(os.getloadavg()[0], 2), notes=notes)


def run_phase(spec: GridSpec, out: Path, address: str | None, ref: dict[str, str] | None, name: str) -> Phase:
    t0 = time.perf_counter()
    finish(driver(spec, out, address), name)
    wall = time.perf_counter() - t0
    return check(spec, out, ref if ref is not None else checksums(spec, out), name, wall, [])


def node_loss(spec: GridSpec, out: Path, cluster: EmulatedCluster, victim: Node, ref: dict[str, str],
              at_fraction: float = 0.25) -> Phase:
    """Two nodes; ``victim``'s raylet is SIGKILLed once ``at_fraction`` of the shards is stored
    and ``victim`` has computed at least one of them (so it is busy when it dies)."""
    t0 = time.perf_counter()
    proc = driver(spec, out, cluster.address)
    wait_for_shards(spec, out, max(1, int(at_fraction * spec.n_shards)), proc)
    while not any(r.get("node") == victim.ip for s in log_sessions(spec, out) for r in s):
        if proc.poll() is not None:
            raise RuntimeError(f"the grid ended before {victim.name} computed a shard")
        time.sleep(0.05)
    pid = victim.kill_raylet()
    at_kill = stored(spec, out)
    victim_before = sum(1 for s in log_sessions(spec, out) for r in s if r.get("node") == victim.ip)
    finish(proc, "node loss")
    wall = time.perf_counter() - t0
    phase = check(spec, out, ref, "node lost", wall, [])
    phase.notes.append(f"raylet of {victim.name} ({victim.ip}, pid {pid}) SIGKILLed with {at_kill} of {spec.n_shards} "
                       f"shards stored ({victim_before} of them computed on {victim.name}; "
                       f"{phase.shards_per_node.get(victim.ip, 0)} in the end)")
    phase.victim_before = victim_before
    return phase


def driver_loss(spec: GridSpec, out: Path, cluster: EmulatedCluster, ref: dict[str, str],
                at_fraction: float = 0.4) -> Phase:
    """The driver SIGKILLed once ``at_fraction`` of the shards is stored, then run again."""
    t0 = time.perf_counter()
    proc = driver(spec, out, cluster.address)
    wait_for_shards(spec, out, max(1, int(at_fraction * spec.n_shards)), proc)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate()
    at_kill = stored(spec, out)
    t1 = time.perf_counter()
    finish(driver(spec, out, cluster.address), "resumed driver")
    wall = time.perf_counter() - t0
    notes = [f"driver (pid {proc.pid}) SIGKILLed with {at_kill} of {spec.n_shards} shards stored; the same command "
             f"then computed the other {spec.n_shards - at_kill} in {time.perf_counter() - t1:.1f} s"]
    return check(spec, out, ref, "driver lost + resumed", wall, notes)


def print_phase(p: Phase) -> None:
    print(f"{p.name}: {p.wall_s:.1f} s, {p.runs_per_s:,.0f} runs/s; identical to the reference: "
          f"{'yes' if p.identical else 'NO'}; every shard stored: {'yes' if p.all_stored else 'NO'}; "
          f"stored twice: {p.stored_twice or 'none'}; shards per node {p.shards_per_node}; "
          f"task time {p.task_s:.1f} s (CPU {p.task_cpu_s:.1f} s); sessions {p.sessions}; load {p.load_1min}")
    for n in p.notes:
        print(f"    {n}")


def median(xs: list[float]) -> float:
    ys = sorted(xs)
    return ys[len(ys) // 2] if len(ys) % 2 else 0.5 * (ys[len(ys) // 2 - 1] + ys[len(ys) // 2])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--participant", default="P1")
    ap.add_argument("--w-step", type=float, default=0.25)
    ap.add_argument("--e-step", type=float, default=2.0)
    ap.add_argument("--e-span", type=float, default=300.0)
    ap.add_argument("--shard-runs", type=int, default=1024)
    ap.add_argument("--repeats", type=int, default=2,
                    help="one-node and two-node runs each (alternated: 1, 2, 2, 1, ...; the machine is shared)")
    ap.add_argument("--json", default=None, help="also write the phases to this JSON file")
    ap.add_argument("--keep", default=None, help="keep the stores and node logs in this directory")
    args = ap.parse_args(argv)
    spec = GridSpec.build(args.participant, args.w_step, args.e_step, args.e_span, shard_runs=args.shard_runs)
    root = Path(args.keep or tempfile.mkdtemp(prefix="bench_ray_"))
    root.mkdir(parents=True, exist_ok=True)
    try:
        return run_phases(spec, root, args)
    finally:
        if args.keep is None:
            shutil.rmtree(root, ignore_errors=True)  # 8 grid stores and the nodes' logs


def run_phases(spec: GridSpec, root: Path, args: argparse.Namespace) -> int:
    """Every phase, printed as it ends; 0 if every check passed."""
    print(f"grid {spec.participant.name}: {spec.n_runs:,} runs of {spec.duration_s:g} s in {spec.n_shards} shards of "
          f"{spec.shard_runs:,} (w step {spec.w_step:g}, E_ref step {spec.e_step:g} J, span {spec.e_span:g} J); "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}", flush=True)
    phases: list[Phase] = []

    def record(p: Phase) -> Phase:
        phases.append(p)
        print_phase(p)
        sys.stdout.flush()
        return p

    record(run_phase(spec, root / "local", None, None, "reference: local backend, 2 workers"))
    ref = checksums(spec, root / "local")
    ones: list[Phase] = []
    twos: list[Phase] = []
    with EmulatedCluster(root / "cluster", cpus=1) as cluster:
        for r in range(args.repeats):
            for n_nodes in ((1, 2) if r % 2 == 0 else (2, 1)):
                name = f"ray, {n_nodes} node{'s' * (n_nodes > 1)} x 1 CPU (run {r + 1})"
                extra = cluster.add_node() if n_nodes == 2 else None
                p = run_phase(spec, root / f"n{n_nodes}_{r}", cluster.address, ref, name)
                (twos if n_nodes == 2 else ones).append(record(p))
                if extra is not None:
                    extra.stop()
        one_s, two_s = median([p.wall_s for p in ones]), median([p.wall_s for p in twos])
        print(f"throughput, medians of {args.repeats}: one node {one_s:.1f} s = {spec.n_runs / one_s:,.0f} runs/s; "
              f"two nodes {two_s:.1f} s = {spec.n_runs / two_s:,.0f} runs/s; two / one = {one_s / two_s:.2f} x",
              flush=True)
        victim = cluster.add_node()
        record(node_loss(spec, root / "node_lost", cluster, victim, ref))
        victim.stop()
        cluster.add_node()  # a fresh node replaces the lost one
        record(driver_loss(spec, root / "driver_lost", cluster, ref))
    ok = all(p.ok for p in phases)
    print(f"all checks passed: {'yes' if ok else 'NO'}")
    if args.json:
        atomic_write_json(args.json, {"runs": spec.n_runs, "shards": spec.n_shards, "one_node_median_s": one_s,
                                      "two_nodes_median_s": two_s, "phases": [asdict(p) for p in phases]})
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
