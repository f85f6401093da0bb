"""The grid streamed through the driver: the incremental summary (GridReducer) equals the
whole-DataFrame functions, run_grid never reads the whole grid back, and loading is
column-selective and sampled."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from agents import grid as G
from slip_env.sweep.store import ShardStore
from slip_env import PARTICIPANTS, get_participant

TINY = dict(w_step=1.0, e_step=20.0, e_span=40.0, shard_runs=10)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny")
    res = G.run_grid("P1", out, **TINY, workers=1, progress=False)
    return out, res, G.load_grid(out, "P1", **TINY)


def _doc(x) -> str:
    """A comparable text of a summary or best match (NaN-safe)."""
    return json.dumps(x.as_dict(), sort_keys=True, default=str)


def _with_ties(df: pd.DataFrame) -> pd.DataFrame:
    """The tiny grid with planted cases: two runs exactly on the experiment (a tie of the match
    error, in different shards: run 75's shard is reduced before run 12's below), a feasible run
    whose error is NaN (it must rank last), and two runs at P1's Table 4 setting (the first wins)."""
    p = PARTICIPANTS["P1"]
    d = df.copy()
    for r in (75, 12):
        d.loc[r, ["status", "stride_m", "cadence_hz", "speed_mps", "settled"]] = \
            ["ok", p.experiment.stride_m, p.experiment.cadence_hz, p.v_ref_mps, True]
    d.loc[3, ["status", "stride_m", "speed_mps", "settled"]] = ["ok", np.nan, p.v_ref_mps, True]
    for r in (60, 31):
        d.loc[r, ["w_k", "w_theta", "w_f", "e_ref_j"]] = [*p.table4_weights, p.table4_e_ref_j]
    return d


def _reduce(df: pd.DataFrame, order, **kw) -> G.GridReducer:
    red = G.GridReducer(get_participant("P1"), **kw)
    for i in order:
        red.update(df.iloc[i * 10:(i + 1) * 10])
    return red


@pytest.mark.parametrize("tol, settled", [(G.SPEED_TOL_MPS, True), (1.0, False), (1.0, True), (0.05, False)])
def test_reducer_equals_whole_dataframe(tiny, tol, settled):
    _, _, df = tiny
    d = _with_ties(df)
    assert set(d["status"].astype(str)) - {"ok"}, "falls must be part of the case"
    whole = G.best_match(d, "P1", tol, settled)
    if tol == 1.0:
        assert whole.run == 12 and whole.match_error == 0.0  # the tie goes to the lower run
    for order in (range(9), [8, 7, 6, 5, 4, 3, 2, 1, 0], [5, 0, 7, 3, 8, 1, 6, 2, 4]):
        red = _reduce(d, order, speed_tol_mps=tol, require_settled=settled)
        assert red.best() == whole, list(order)
        assert red.status_counts == G.status_counts(d)
        if settled:
            assert _doc(red.summary()) == _doc(G.summarize_grid(d, "P1", tol))
    s = _reduce(d, range(9), speed_tol_mps=tol).summary()
    assert s.table4_run is not None and s.table4_run["stride_m"] == float(d.loc[31, "stride_m"])
    if tol == 1.0:
        assert s.n_within_target >= 2


def test_reducer_takes_a_resolved_participant():
    """The reducer is a lower layer: the entry points (run_grid, summarize_stored) resolve the
    participant once and hand it down; a name is a one-line error naming what to pass."""
    with pytest.raises(ValueError, match="GridReducer takes a resolved participant .* got str"):
        G.GridReducer("P1")


def test_reducer_without_a_feasible_run(tiny):
    _, _, df = tiny
    d = df[df["status"].astype(str) != "ok"].reset_index(drop=True)
    with pytest.raises(ValueError) as whole:
        G.best_match(d, "P1")
    red = G.GridReducer(get_participant("P1")).update(d.iloc[:5]).update(d.iloc[5:])
    with pytest.raises(ValueError) as streamed:
        red.best()
    assert str(streamed.value) == str(whole.value) and "among" in str(whole.value)
    assert _doc(red.summary()) == _doc(G.summarize_grid(d, "P1"))


def test_run_grid_summary_equals_the_whole_dataframe_functions(tiny):
    out, res, df = tiny
    assert _doc(res.summary) == _doc(G.summarize_grid(df, "P1"))
    assert res.best() == G.best_match(df, "P1")
    root = G.grid_dir(out, "P1", **TINY)
    complete = json.loads((root / "complete.json").read_text())
    assert complete["status_counts"] == G.status_counts(df) and complete["total_steps"] == int(df["n_steps"].sum())
    log = [json.loads(line) for line in (root / "log.jsonl").read_text().splitlines()]
    assert sorted(r["shard"] for r in log) == list(range(9))
    assert all(0.0 <= r["cpu_s"] <= r["wall_s"] + 0.01 for r in log)  # CPU the shard got, next to its wall time
    red = G.summarize_stored(out, "P1", **TINY)
    assert _doc(red.summary()) == _doc(res.summary)
    assert G.summarize_stored(out, "P1", w_step=1.0, e_step=10.0, e_span=40.0) is None  # not stored


def test_run_grid_streams_and_resumes_identically(tiny, tmp_path, monkeypatch):
    """run_grid never reads the whole grid back (ShardStore.read is off limits); a grid
    interrupted after 4 shards and resumed gives the same summary and the same stored rows."""
    _, res, df = tiny

    def no_whole_read(self, *a, **k):
        raise AssertionError("run_grid read the whole grid into memory")

    real_write = ShardStore.write
    calls = []

    def stop_after_4(self, i, table):
        calls.append(i)
        if len(calls) == 5:
            raise KeyboardInterrupt
        return real_write(self, i, table)

    monkeypatch.setattr(ShardStore, "read", no_whole_read)
    monkeypatch.setattr(ShardStore, "write", stop_after_4)
    with pytest.raises(KeyboardInterrupt):
        G.run_grid("P1", tmp_path, **TINY, workers=1, progress=False)
    monkeypatch.setattr(ShardStore, "write", real_write)
    again = G.run_grid("P1", tmp_path, **TINY, workers=2, progress=False)
    assert again.shards_computed == 5
    assert _doc(again.summary) == _doc(res.summary)
    monkeypatch.undo()
    pd.testing.assert_frame_equal(again.load(), df)


def test_load_grid_columns_and_sample(tiny):
    out, _, df = tiny
    cols = ["run", "stride_m", "status"]
    part = G.load_grid(out, "P1", **TINY, columns=cols)
    pd.testing.assert_frame_equal(part, df[cols])
    s = G.load_grid(out, "P1", **TINY, columns=cols, sample=25, seed=3)
    assert len(s) == 25 and s.attrs["rows_matched"] == 81 and list(s.columns) == cols
    assert s["run"].is_monotonic_increasing and s["run"].is_unique
    pd.testing.assert_frame_equal(s.reset_index(drop=True), df.loc[s["run"], cols].reset_index(drop=True))
    pd.testing.assert_frame_equal(G.load_grid(out, "P1", **TINY, columns=cols, sample=25, seed=3), s)  # reproducible
    assert G.load_grid(out, "P1", **TINY, columns=cols, sample=25, seed=4)["run"].tolist() != s["run"].tolist()
    ok = G.load_grid(out, "P1", **TINY, columns=["run", "stride_m"], statuses=["ok"])
    n_ok = int((df["status"].astype(str) == "ok").sum())
    assert 0 < n_ok < 81 and ok.attrs["rows_matched"] == n_ok
    assert ok["run"].tolist() == df.loc[df["status"].astype(str) == "ok", "run"].tolist()
    half = G.load_grid(out, "P1", **TINY, columns=["run"], statuses=["ok"], sample=0.5)
    assert len(half) == round(0.5 * n_ok) and set(half["run"]) <= set(ok["run"])
    assert len(G.load_grid(out, "P1", **TINY, sample=1000)) == 81  # more than there are: all of them
    fig = G.read_complete(G.grid_dir(out, "P1", **TINY), columns=["stride_m"], statuses=["ok"], sample=5)
    assert len(fig) == 5 and fig.attrs["rows_matched"] == n_ok


@pytest.mark.parametrize("bad", [0, -3, 0.0, 1.5, "10", True])
def test_load_grid_rejects_a_bad_sample(tiny, bad):
    out, _, _ = tiny
    with pytest.raises(ValueError, match=r"^sample must be a number of rows >= 1 or a fraction in \(0, 1\], got"):
        G.load_grid(out, "P1", **TINY, sample=bad)


@pytest.mark.parametrize("bad, needle", [(["falling"], "statuses must be among ok, "), ("ok", "statuses must be a list")])
def test_load_grid_rejects_unknown_statuses(tiny, bad, needle):
    out, _, _ = tiny
    with pytest.raises(ValueError, match=needle) as e:
        G.load_grid(out, "P1", **TINY, statuses=bad)
    assert "\n" not in str(e.value)
