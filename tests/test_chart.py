"""Line charts drawn with OpenCV: matplotlib's default axis ranges and ticks, the data
where the axes put it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dough_framework.chart import BLUE, BOX, Panel, Series, draw_chart, fitted_range, ticks


def test_fitted_range_adds_margins_and_widens_a_single_value() -> None:
    assert fitted_range([0.0, 300.0]) == pytest.approx((-15.0, 315.0))
    assert fitted_range([20.0, 20.0]) == pytest.approx((18.9, 21.1))
    assert fitted_range([0.0]) == pytest.approx((-0.055, 0.055))
    assert fitted_range([math.nan, 2.0, 4.0]) == pytest.approx((1.9, 4.1))
    assert fitted_range([]) == fitted_range([math.nan]) == (0.0, 1.0)


@pytest.mark.parametrize(
    ("lo", "hi", "most", "expected", "decimals"),
    [  # what matplotlib's default locator and formatter show for these ranges
        (0.0, 1.0, 8, [0.0, 0.2, 0.4, 0.6, 0.8, 1.0], 1),
        (18.9, 21.1, 8, [19.0, 19.5, 20.0, 20.5, 21.0], 1),
        (-0.055, 0.055, 9, [-0.04, -0.02, 0.0, 0.02, 0.04], 2),
        (-15.0, 315.0, 9, [0.0, 50.0, 100.0, 150.0, 200.0, 250.0, 300.0], 0),
        (9.5, 21.5, 8, [10.0, 12.0, 14.0, 16.0, 18.0, 20.0], 0),
        (0.0, 1.0, 3, [0.0, 0.5, 1.0], 1),
        (0.1, 1.0, 4, [0.25, 0.5, 0.75, 1.0], 2),
    ],
)
def test_ticks_are_nice_steps_within_the_range(
    lo: float, hi: float, most: int, expected: list[float], decimals: int
) -> None:
    values, digits = ticks(lo, hi, most)
    assert values == pytest.approx(expected) and digits == decimals
    assert all(math.copysign(1.0, v) > 0 for v in values if v == 0.0)  # no "-0.0" label


def test_chart_puts_each_point_where_the_axes_say_and_breaks_lines_at_nan() -> None:
    x, y = [0.0, 1.0, 2.0, 3.0], [0.2, math.nan, 0.8, 0.5]
    img = draw_chart(x, [Panel([Series(y, "IoU", BLUE)], "IoU", ylim=(0.0, 1.0))], "t", "x")
    assert img.shape == (600, 700, 3) and img.dtype == np.uint8
    left, right, top, bottom = BOX[0] * 700, BOX[1] * 700, BOX[2] * 600, BOX[3] * 600
    x_lo, x_hi = fitted_range(x)

    def pixel(xv: float, yv: float) -> tuple[int, int]:
        u = left + (xv - x_lo) / (x_hi - x_lo) * (right - left)
        return round(bottom - yv * (bottom - top)), round(u)

    for xv, yv in zip(x, y, strict=True):
        if math.isfinite(yv):
            assert tuple(img[pixel(xv, yv)]) == BLUE
    blue = np.abs(img.astype(int) - BLUE).sum(axis=2) < 60
    r, c = pixel(2.5, 0.65)  # on the line from the third point to the fourth
    assert blue[r - 1 : r + 2, c - 1 : c + 2].any()
    r, c = pixel(1.0, 0.5)  # where a line from the first to the third would pass
    assert not blue[r - 3 : r + 4, c - 3 : c + 4].any()
