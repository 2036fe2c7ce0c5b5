"""The calibration objective: mean curves of runs, fit errors, break-up terms."""

from __future__ import annotations

import numpy as np
import pytest
from reference_data import EXP01

from dough_framework.workflows.calibration import (
    IOU_SCALE,
    ROLLS_SCALE,
    _mean_curves,
    fit_error,
    real_curves,
)

LOGS = EXP01


def run(iou: list[float]) -> tuple[np.ndarray, np.ndarray]:
    return np.array(iou), np.full(len(iou), 18.0)


def test_mean_curves_count_the_runs_that_reached_each_iteration() -> None:
    c = _mean_curves([run([0.3, 0.5]), run([0.3, 0.5, 0.2, 0.1])])
    assert list(c.runs) == [2, 2, 1, 1]
    assert c.rolls == pytest.approx(2.0)
    assert c.final_iou == pytest.approx(0.3)
    assert c.iou[2] == pytest.approx(0.2)


def test_identical_curves_score_zero_and_the_break_up_terms_count_for_early_stops() -> None:
    real = {"s": _mean_curves([run([0.3, 0.5, 0.4]), run([0.3, 0.5, 0.45, 0.4, 0.35])])}
    assert fit_error(real, real, use_rolls=True).objective == pytest.approx(0.0)
    longer = {"s": _mean_curves([run([0.3, 0.5, 0.4, 0.4, 0.4, 0.4]), run([0.3, 0.5, 0.5])])}
    without = fit_error(real, longer, use_rolls=False)
    err = fit_error(real, longer, use_rolls=True)
    assert err.rolls_error == pytest.approx(abs(3.5 - 3.0))
    assert err.final_iou_error == pytest.approx(abs(0.45 - 0.375))
    extra = err.rolls_error / ROLLS_SCALE + err.final_iou_error / IOU_SCALE
    assert err.objective - extra == pytest.approx(
        err.iou_rmse / IOU_SCALE + err.max_height_rmse_mm / 1.5
    )
    # weighted by the real runs per iteration: the tail that one run alone reached
    # counts half as much as the iterations both reached
    assert err.iou_rmse < without.iou_rmse


def test_real_kinetic_sand_runs_stopped_after_2_to_16_rolls() -> None:
    if not LOGS.is_dir():
        pytest.skip("reference logs not available")
    real = real_curves(LOGS, "kinetic_sand")
    assert set(real) == {"centroid_2d", "centroid_3d", "highest_point"}
    assert real["centroid_2d"].rolls == pytest.approx(23 / 3)  # 2, 16 and 5 rolls
    assert max(c.runs.size - 1 for c in real.values()) == 16
    assert real["highest_point"].final_iou == pytest.approx(0.339, abs=0.001)
