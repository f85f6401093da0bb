"""Bytes a grid store writes per shard for its checksums, at 100, 1,000 and 14,292 shards (the
four-tactic grid of P1 at the paper's steps), side by side in one run:

* ``log``: this store (``slip_env.sweep.store.ShardStore``): each shard appends one line to
  ``checksums.jsonl``; the manifest is written twice (when the sweep starts and when it is sealed).
  Measured: every shard is really written (a 2-row table), and the manifest and log sizes are
  read from the disk after each write.
* ``rewrite``: the scheme before, where every shard rewrote the manifest with every checksum so
  far. Its bytes are the size of the manifest after each shard, summed: the manifest of k
  checksums is measured (``json.dumps`` as the store writes it) at k = 0, 1 and 2 and at the last
  k; every entry has the same length, so the size is exactly linear in k, which the benchmark
  checks at the last k before summing.

    python -m benchmarks.bench_manifest [--shards 100,1000,14292]

The four-tactic grid's manifest is the one ``agents.grid`` writes for it (P1, weight step 0.1,
E_ref step 1 J over 300 J, fourth tactic on the landing angle: 58.5 M runs in 14,292 shards).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import pyarrow as pa

from agents.grid import GridSpec, ShardStore
from slip_env.sweep.store import CHECKSUM_KEY
from slip_env.model.options import ModelOptions


def four_tactic_manifest() -> dict:
    spec = GridSpec.build("P1", options=ModelOptions(potential_tactic="landing_angle"))
    return json.loads(json.dumps(spec.manifest(), default=str))


def rewrite_bytes(manifest: dict, n: int) -> int:
    """Bytes the per-shard rewrite writes for ``n`` shards (see the module docstring)."""
    def size(k: int) -> int:
        table = {f"shard-{i:06d}.parquet": "0" * 64 for i in range(k)}
        return len((json.dumps({**manifest, CHECKSUM_KEY: table}, indent=2) + "\n").encode())

    s1, s2 = size(1), size(2)
    entry = s2 - s1
    if size(n) != s1 + (n - 1) * entry:
        raise RuntimeError("the manifest's size is not linear in its entries")
    return sum(s1 + (k - 1) * entry for k in range(1, n + 1))


def log_bytes(manifest: dict, n: int) -> tuple[int, int, float]:
    """(bytes of checksums.jsonl, bytes of the two manifest writes, seconds per shard write) for a
    store of ``n`` shards really written."""
    table = pa.table({"run": [0, 1], "x": [0.0, 0.5]})
    with tempfile.TemporaryDirectory() as d:
        store = ShardStore(Path(d) / "s", n, lambda i: 2)
        with store:
            store.create(manifest)
            first = store.manifest_path.stat().st_size
            t0 = time.perf_counter()
            for i in range(n):
                store.write(i, table)
            per_write = (time.perf_counter() - t0) / n
            log = store.log.path.stat().st_size
            unchanged = store.manifest_path.stat().st_size == first
            store.seal()
            sealed = store.manifest_path.stat().st_size
        if not unchanged:
            raise RuntimeError("the manifest was rewritten while the shards were written")
    return log, first + sealed, per_write


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--shards", default="100,1000,14292", help="shard counts, comma-separated")
    a = ap.parse_args(argv)
    counts = [int(x) for x in a.shards.split(",")]
    manifest = four_tactic_manifest()
    print(f"{'shards':>7} {'log B/shard':>12} {'manifest B (2 writes)':>22} {'log scheme B/shard':>19} "
          f"{'rewrite B/shard':>16} {'rewrite total':>14} {'ratio':>8} {'write ms':>9}")
    for n in counts:
        log, man, per_write = log_bytes(manifest, n)
        new = (log + man) / n
        old = rewrite_bytes(manifest, n)
        print(f"{n:>7,} {log / n:>12.1f} {man:>22,} {new:>19.1f} {old / n:>16,.0f} {old / 1e9:>11.3f} GB "
              f"{old / n / new:>7.0f}x {per_write * 1e3:>9.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
