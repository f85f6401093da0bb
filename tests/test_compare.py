"""agents.compare: rows, the JSON document and its schema check, the table and the figure."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from agents import compare
from slip_env.model.participants import get_participant
from slip_env.simulate import simulate

P = get_participant("P2")
T = P.targets()


def _rows():
    rows = []
    for i, m in enumerate(compare.METHODS):
        rows.append(compare.make_row(m, weights=(1.0, 0.5 + 0.1 * i, 1.5), e_ref_j=920.0 + i, stride_m=0.873 + 0.001 * i,
                                     cadence_hz=2.55 - 0.004 * i, speed_mps=2.2201, amplitude_mm=60.0 + i, target=T,
                                     strides_simulated=1000 * i, wall_s=0.5 * i, note=f"row {i}"))
    return rows


def test_make_row_computes_errors_target_and_speed_flags():
    r = compare.make_row("grid", weights=(0.6, 1.0, 2.0), e_ref_j=926.0, stride_m=0.8745, cadence_hz=2.545,
                         speed_mps=2.2215, amplitude_mm=61.8, target=T, strides_simulated=123, wall_s=1.5)
    assert r["stride_error_m"] == pytest.approx(0.0015) and r["cadence_error_hz"] == pytest.approx(-0.005)
    assert r["amplitude_error_mm"] == pytest.approx(61.8 - 43.4)
    assert r["meets_target"] and r["speed_ok"]
    far = compare.make_row("grid", weights=(0.6, 1.0, 2.0), e_ref_j=926.0, stride_m=0.8755, cadence_hz=2.545,
                           speed_mps=2.2225, amplitude_mm=61.8, target=T, strides_simulated=123, wall_s=1.5)
    assert not far["meets_target"] and not far["speed_ok"]  # 2.5 mm; 2.5 mm/s
    nan = float("nan")
    fell = compare.make_row("cmaes", weights=(1, 1, 1), e_ref_j=900.0, stride_m=nan, cadence_hz=nan, speed_mps=nan,
                            amplitude_mm=nan, target=T, strides_simulated=5, wall_s=0.1, status="backwards")
    assert fell["stride_m"] is None and not fell["meets_target"]
    # the same fall read back from JSON, where NaN is written as null (slip_env.files.finite_json)
    back = compare.make_row("cmaes", weights=(1, 1, 1), e_ref_j=900.0, stride_m=None, cadence_hz=None,
                            speed_mps=None, amplitude_mm=None, target=T, strides_simulated=5, wall_s=0.1,
                            status="backwards")
    assert back == fell
    with pytest.raises(ValueError, match="method"):
        compare.make_row("random", weights=(1, 1, 1), e_ref_j=900.0, stride_m=0.8, cadence_hz=2.7, speed_mps=2.22,
                         amplitude_mm=50.0, target=T, strides_simulated=0, wall_s=0.0)


def test_row_from_summary_uses_the_run():
    s = simulate(P, weights=P.table4_weights).summary
    r = compare.row_from_summary("paper_table4", weights=P.table4_weights, e_ref_j=P.table4_e_ref_j, summary=s, target=T,
                                 strides_simulated=0, wall_s=0.01)
    assert r["stride_m"] == s.stride_m and r["amplitude_mm"] == s.amplitude_mm
    assert r["stride_error_m"] == pytest.approx(s.stride_m - 0.873)


def test_document_validates_and_holds_participant_and_target(tmp_path):
    doc = compare.comparison_document(P, reversed(_rows()))
    assert [r["method"] for r in doc["rows"]] == list(compare.METHODS)  # sorted into table order
    compare.validate_comparison(doc)
    assert doc["participant"] == "P2" and doc["target"]["stride_m"] == 0.873
    assert doc["target"]["paper_amplitude_error_mm"] == pytest.approx(61.8 - 43.4)  # Table 5: +18.4 mm
    path = compare.write_json(doc, tmp_path / "sub" / "c.json")
    assert json.loads(path.read_text()) == json.loads(json.dumps(doc))
    assert not list((tmp_path / "sub").glob(".tmp-*"))


@pytest.mark.parametrize("mutate, words", [
    (lambda d: d.pop("participant"), "participant"),
    (lambda d: d["rows"].pop(), "exactly one per method"),
    (lambda d: d["rows"].append(copy.deepcopy(d["rows"][0])), "exactly one per method"),
    (lambda d: d["rows"][2].pop("wall_s"), "wall_s"),
    (lambda d: d["rows"][2].__setitem__("stride_error_m", 0.5), "stride_error_m"),
    (lambda d: d["rows"][1].__setitem__("meets_target", not d["rows"][1]["meets_target"]), "meets_target"),
    (lambda d: d["rows"][3].__setitem__("weights", [1.0, 2.5, 1.0]), "weights"),
    (lambda d: d["rows"][3].__setitem__("strides_simulated", -1), "strides_simulated"),
    (lambda d: d["rows"][0].__setitem__("speed_mps", float("nan")), "speed_mps"),
    (lambda d: d["target"].pop("cadence_hz"), "cadence_hz"),
])
def test_validation_rejects_broken_documents(mutate, words):
    doc = compare.comparison_document(P, _rows())
    mutate(doc)
    with pytest.raises(ValueError, match=words):
        compare.validate_comparison(doc)


def test_table_lists_every_method():
    text = compare.format_table(compare.comparison_document(P, _rows()))
    for m in compare.METHODS:
        assert f"\n{m} " in text
    assert "+8.7 to +18.4 mm" in text


@pytest.mark.parametrize("with_grid", [True, False])
def test_figure_is_a_png(tmp_path, with_grid):
    doc = compare.comparison_document(P, _rows())
    rng = np.random.default_rng(0)
    s = rng.uniform(0.7, 1.1, 5000)
    args = (s, 2.22 / s + rng.normal(0, 0.01, s.size), rng.uniform(890, 1190, s.size)) if with_grid else ()
    path = compare.plot_comparison(doc, tmp_path / "fig.png", *args, max_points=1000)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000
