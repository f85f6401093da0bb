"""Fill numba's on-disk cache before the test processes start, in two processes at once.

From an empty cache each pytest-xdist worker compiled the simulator itself, 75-90 s of one core
each (numba's compile events in each worker of the suite), the same machine code twice. The two
parts below compile what the workers need without compiling anything twice, about 47 s on 2 cores
(measured from an empty cache), and the workers then load it from the cache:

- ``single``: the exact scheme's stance integrator, then (once ``batch`` has compiled the dense
  scheme's) ``step.step_stance``, the batch kernel's two SIMD loops, one run (``kernel.run_until``),
  the envs' step, the tests' RK4 reference, ``kernel.run_batch_rows``, ``step_batch`` and ``run_one``;
- ``batch``: the dense scheme's stance integrator, then (once ``single`` has cached
  ``step_stance``) ``kernel.run_batch``, which loads the rest from the cache.

A part waits for the other's flag file for FLAG_WAIT_S at most. Nothing here decides a test's
outcome: whatever is not cached is compiled by the test that needs it, as before.
``python tests/warm_numba.py single|batch DIR`` runs one part (what :func:`warm` runs; DIR holds
the flags).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

PARTS = ("single", "batch")
FLAG_WAIT_S = 120.0
"""How long a part waits for the other's flag (unless the other has failed: its ``failed`` file)
before it compiles what the flag stands for itself."""
TIMEOUT_S = 300.0
"""The longest :func:`warm` waits for its processes (they are killed then; the tests compile)."""


def _wait(flag: Path) -> None:
    deadline = time.monotonic() + FLAG_WAIT_S
    while not flag.exists() and not (flag.parent / "failed").exists() and time.monotonic() < deadline:
        time.sleep(0.1)


def _stance_args():
    """Arguments of one exact-scheme stance (touchdown at 3 m/s), typed as ``step.step_stance``
    passes them (floats, the take-off rule an integer, C-contiguous arrays)."""
    import numpy as np

    from slip_env.model import kernel as K

    return ((-0.3, 0.9, 3.0, -0.5, 20000.0, 50.0, 1.0, 60.0, 9.81, 100.0, 1e-3, 0, 0.0, 1.0),
            np.empty(K.NTO), np.empty((K.WORK_ROWS, 4)))


def _single(tmp: Path) -> None:
    import numpy as np

    from slip_env.model import integrator, integrator_dense, step
    from slip_env.model import kernel as K

    scalars, res, work = _stance_args()
    integrator.stance(*scalars, res, work, 0.0)
    _wait(tmp / "stance_dense")  # the other part's
    params, states = _tiny_batch()
    buf = np.zeros(K.NTD + K.NTO)
    step.step_stance(states[0].copy(), params[0], buf[:K.NTD], buf[K.NTD:], work)
    (tmp / "step_stance").write_text("cached")
    integrator.dop853_lanes(np.zeros(integrator.LANE_BUF_ROWS * integrator.LANES))  # before run_batch needs them
    integrator_dense.dense_lanes(np.zeros(integrator_dense.DENSE_BUF_ROWS * integrator.LANES))
    import gymnasium as gym

    import slip_env  # (registers the envs)

    slip_env.simulate("P1", duration_s=2.0)
    for env_id in ("SlipRun-v0", "SlipRun-v1"):
        env = gym.make(env_id)
        env.reset(seed=0)
        env.step(env.action_space.sample())
        env.close()
    from slip_env.testing import rk4_run_batch

    n, max_steps = len(params), K.max_steps_for(2.0)
    rk4_run_batch(params, states.copy(), max_steps, np.zeros((n, K.NU)), np.zeros((1, 1, K.NR)), False)
    K.run_batch_rows(params, states.copy(), max_steps, np.zeros((n, K.NU)), np.zeros((1, 1, K.NR)), False,
                     np.zeros(1, dtype=np.uint8))
    K.step_batch(params, states.copy(), np.zeros((n, K.NR)), np.ones(n, dtype=np.bool_))
    K.run_one(params[0], states[0].copy(), np.zeros((max_steps, K.NR)))


def _batch(tmp: Path) -> None:
    from slip_env.model import integrator_dense
    from slip_env.testing import run_kernel_batch

    scalars, res, work = _stance_args()
    integrator_dense.stance_dense(*scalars, res, work)
    (tmp / "stance_dense").write_text("cached")
    _wait(tmp / "step_stance")  # the other part's
    run_kernel_batch(*_tiny_batch())


def _tiny_batch():
    from slip_env.model.integrator import LANES
    from slip_env.testing import batch_arrays, random_batch

    who, weights, e_ref = random_batch(LANES, 0)
    return batch_arrays(who, weights, e_ref, duration_s=2.0)


def warm(tmp_dir: Path) -> tuple[float, list[str]]:
    """Run both parts at once (this interpreter, the same environment); returns the wall time and
    one line per part that failed (the tests then compile what it would have cached)."""
    t0 = time.perf_counter()
    procs = {part: subprocess.Popen([sys.executable, __file__, part, str(tmp_dir)], stdout=subprocess.DEVNULL,
                                    stderr=subprocess.PIPE, text=True, cwd=Path(__file__).resolve().parents[1])
             for part in PARTS}
    failed = []
    for part, proc in procs.items():
        try:
            _, err = proc.communicate(timeout=max(1.0, TIMEOUT_S - (time.perf_counter() - t0)))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
            failed.append(f"{part}: timed out after {TIMEOUT_S:.0f} s")
            continue
        if proc.returncode != 0:
            last = (err.strip().splitlines() or ["(no output)"])[-1]
            failed.append(f"{part}: exit {proc.returncode}: {last}")
    return time.perf_counter() - t0, failed


if __name__ == "__main__":
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    flags = Path(sys.argv[2])
    try:
        {"single": _single, "batch": _batch}[sys.argv[1]](flags)
    except BaseException:
        (flags / "failed").write_text(sys.argv[1])  # the other part stops waiting for this one
        raise
