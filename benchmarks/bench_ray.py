"""The grid on a Ray cluster that loses a node, and a driver that is killed and resumed; and the
grid's throughput on one node and on two, in the same session. The cluster is emulated on this
machine (agents/grid/testing.py: real ``ray start`` nodes, 1 CPU each, loopback addresses).

    python -m benchmarks.bench_ray                       # P1, 110,079 runs of 60 s, 108 shards
    python -m benchmarks.bench_ray --w-step 0.2 --e-step 1           # 400,631 runs, 392 shards (~11 min)

Phases, each a fresh grid store and a real driver (``python -m agents.grid ...``, the local
backend with 2 workers for the reference, ``--backend ray --address ...`` for the others):

1. reference: the local backend (2 workers: numba threads in one process);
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
import os
import shutil
import sys
import tempfile
from dataclasses import asdict
from pathlib import Path

from agents.grid import GridSpec
from agents.grid.testing import EmulatedCluster, Phase, checksums, driver_loss, node_loss, run_phase
from slip_env.files import atomic_write_json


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
