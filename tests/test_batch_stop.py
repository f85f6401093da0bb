"""simulate_batch(stop=event): a batch on a thread of its own, which Ctrl-C does not reach, stops
within one running step when another thread sets the event (the local grid backend relies on it)."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from slip_env.simulate import BatchStopped, simulate_batch


def test_a_set_event_stops_the_batch_at_once():
    n = 2000  # about 2 M running steps: seconds of work
    w = np.ones((n, 3))
    e = np.full(n, 940.0)
    simulate_batch("P1", w[:2], e[:2], duration_s=1.0, threads=1)  # compiled before the clock starts
    stop = threading.Event()
    out: dict = {}

    def work() -> None:
        try:
            out["result"] = simulate_batch("P1", w, e, duration_s=3600.0, threads=1, stop=stop)
        except BaseException as ex:  # noqa: BLE001
            out["error"] = ex

    t = threading.Thread(target=work)
    t.start()
    time.sleep(0.3)
    t0 = time.perf_counter()
    stop.set()
    t.join(30)
    assert not t.is_alive() and time.perf_counter() - t0 < 5.0
    assert isinstance(out.get("error"), BatchStopped) and "result" not in out


def test_an_event_never_set_changes_nothing():
    w = np.array([[1.0, 1.0, 1.0], [0.5, 1.5, 0.2]])
    e = np.array([940.0, 950.0])
    a = simulate_batch("P1", w, e, duration_s=5.0, threads=1)
    b = simulate_batch("P1", w, e, duration_s=5.0, threads=1, stop=threading.Event())
    assert set(a) == set(b)
    for k in a:
        assert np.array_equal(a[k], b[k]), k
