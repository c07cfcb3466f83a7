"""docs/metrics.md metrics against hand-computed values, and the result CSV round trip."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vsphs.study.metrics import compute_metrics, metrics_of, tracking_error
from vsphs.study.report import compare_results, format_markdown, format_text, to_json
from vsphs.engine.results import Result, read_result

DEG = math.pi / 180


def synthetic() -> np.ndarray:
    t = np.arange(0.0, 5.0 + 1e-12, 1.0)                       # 0 1 2 3 4 5
    e_deg = np.array([9.0, 1.0, -2.0, 3.0, 0.0, 2.0])         # x1d - phi in degrees
    phi = np.full_like(t, 0.5)
    data = np.zeros(len(t), dtype=[("time", float), ("reference.angle_ref", float),
                                   ("plant.angle", float), ("plant.pump_energy", float)])
    data["time"] = t
    data["plant.angle"] = phi
    data["reference.angle_ref"] = phi + e_deg * DEG
    data["plant.pump_energy"] = np.linspace(0.0, 12.5, len(t))
    return data


def test_tracking_error_is_reference_minus_angle_in_degrees():
    e = tracking_error(synthetic(), "reference.angle_ref", "plant.angle")
    np.testing.assert_allclose(e, [9.0, 1.0, -2.0, 3.0, 0.0, 2.0], rtol=0, atol=1e-12)


def test_metrics_over_window_by_hand():
    """Window [1, 5] holds e = 1, -2, 3, 0, 2: max|e| = 3, mean = 4/5 = 0.8,
    population variance = ((0.2)^2 + (2.8)^2 + (2.2)^2 + (0.8)^2 + (1.2)^2)/5 = 14.8/5."""
    data = synthetic()
    e = tracking_error(data, "reference.angle_ref", "plant.angle")
    m = compute_metrics(data["time"], e, (1.0, 5.0))
    assert m.samples == 5
    assert m.M_e == pytest.approx(3.0, abs=1e-12)
    assert m.mu_e == pytest.approx(0.8, abs=1e-12)
    assert m.sigma_e == pytest.approx(math.sqrt(14.8 / 5), abs=1e-12)
    # the sample at t = 0 (e = 9) is outside the window and must not count
    assert compute_metrics(data["time"], e, (0.0, 5.0)).M_e == pytest.approx(9.0)


def test_metrics_of_result_with_energy():
    res = Result(scenario="s", data=synthetic(), metric_window=(1.0, 5.0),
                 metric_error=("reference.angle_ref", "plant.angle"),
                 metric_energy="plant.pump_energy", controller="deso", paper_case=1)
    m = metrics_of(res)
    assert m.energy == 12.5 and m.M_e == pytest.approx(3.0)


def test_empty_window_gives_nan():
    data = synthetic()
    m = compute_metrics(data["time"], np.zeros(len(data)), (10.0, 20.0))
    assert m.samples == 0 and math.isnan(m.M_e)


def test_result_csv_round_trip_is_exact(tmp_path):
    data = synthetic()
    data["plant.angle"] += np.array([1e-17, 1 / 3, math.pi, -2.5e-300, 7.0, 1e300])
    res = Result(scenario="s", data=data, controller="pid", metric_window=(1.0, 5.0),
                 parameters={"plant": {"load_mass": 10.0}})
    path = res.write(tmp_path / "r.csv")
    back = read_result(path)
    assert back.data.dtype.names == data.dtype.names
    for name in data.dtype.names:
        assert np.array_equal(back.data[name], data[name]), name
    assert back.controller == "pid" and back.metric_window == (1.0, 5.0)
    assert back.parameter("plant.load_mass") == 10.0


def test_report_table_has_paper_figures():
    rows = []
    for ctrl in ("deso", "seso", "pid"):
        rows.append(Result(scenario="case1_slow", data=synthetic(), controller=ctrl,
                           metric_window=(1.0, 5.0), paper_case=1))
    cmp = compare_results(rows)
    assert [r.controller for r in cmp.rows] == ["pid", "seso", "deso"]   # paper's order
    text = format_text(cmp)
    assert "0.8354" in text and "0.0960" in text and "1.0033" in text
    assert "| DESO-OFRBC |" in format_markdown(cmp)
    js = to_json(cmp)
    assert js["paper_best_sigma_e"] == "deso"
    assert js["rows"][2]["paper_M_e"] == 0.8354
