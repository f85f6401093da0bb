"""Long sweeps that survive any interruption: a crash-safe, checksummed store of Parquet shards
(:mod:`.store`, with its append-only checksum log :mod:`.checksum_log`) and the loop that runs a
sweep into it and resumes it (:func:`run_sweep`).

A sweep is ``n_shards`` tables, each computed independently. :func:`run_sweep` takes the store's
lock, checks or writes the manifest, finds the shards already finished (checksums verified),
stores each new shard as it arrives, hands every table (new or stored before) to the caller's
reduction, and seals the store. What a shard holds, how it is computed and what is reduced from it
belong to the caller: :func:`agents.grid.run_grid` is one."""

from .run import ShardResult, SweepOutcome, run_sweep, sigterm_as_interrupt
from .store import ShardStore, ShardWarning, StoreLockedError

__all__ = ["ShardResult", "ShardStore", "ShardWarning", "StoreLockedError", "SweepOutcome", "run_sweep",
           "sigterm_as_interrupt"]
