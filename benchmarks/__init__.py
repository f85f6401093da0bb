"""Benchmarks and explorations of SlipRun: scripts on the package's public API, run from the
checkout's root as modules, e.g. ``python -m benchmarks.bench_sim`` (docs/BENCHMARKS.md lists them).
Not installed with the package; the helpers they share with the tests are in :mod:`slip_env.testing`
and :mod:`agents.grid.testing`."""
