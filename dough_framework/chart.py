"""Line charts drawn with OpenCV: stacked panels of series over one shared x axis.

The run report's plot (IoU and max height over time). Every run has OpenCV loaded;
matplotlib took about a second of each run to import and draw the same panels. The
axes follow matplotlib's defaults: a fitted range is the data's (a single value widened
by 5 % of itself) plus 5 % margins, with ticks at 1, 2, 2.5 or 5 times a power of ten,
as many as fit the panel; a series is a line through its points with a marker on each,
broken where a value is not finite.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from dough_framework.types import FloatArray, UInt8Array

BGR = tuple[int, int, int]

#: matplotlib's colour cycle, as BGR: "C0" blue, "C1" orange, "C3" red.
BLUE: BGR = (180, 119, 31)
ORANGE: BGR = (14, 127, 255)
RED: BGR = (40, 39, 214)
INK: BGR = (0, 0, 0)
GRID: BGR = (228, 228, 228)
LEGEND_EDGE: BGR = (204, 204, 204)
WHITE: BGR = (255, 255, 255)

FONT = cv2.FONT_HERSHEY_SIMPLEX
TEXT_SCALE = 0.42
TITLE_SCALE = 0.52
SHIFT = 4  #: fixed-point bits of drawn coordinates: sub-pixel anti-aliased lines
LINE_PX = 1
DASH_PX = (7.0, 5.0)  #: on, off
TICK_PX = 5
#: Panels' box as fractions of the image (left, right, top, bottom) and the gap between
#: panels as a fraction of one panel's height.
BOX = (0.095, 0.98, 0.06, 0.9)
GAP = 0.1
#: Least pixels between ticks along x and along y (matplotlib: 3 and 2 font sizes).
TICK_SPACING_PX = (42, 28)
NICE_STEPS = (1.0, 2.0, 2.5, 5.0, 10.0)


@dataclass(frozen=True)
class Series:
    """One line of a panel: ``y`` at the chart's x values; ``marker_px`` the radius of
    the dot on each point."""

    y: Sequence[float]
    label: str
    color: BGR
    dashed: bool = False
    marker_px: float = 2.5


@dataclass(frozen=True)
class Panel:
    """One plot: its series, y-axis label, y range (``None``: fitted to the data), and
    whether it shows a legend (lower right)."""

    series: Sequence[Series]
    ylabel: str
    ylim: tuple[float, float] | None = None
    legend: bool = False


def fitted_range(values: Sequence[float]) -> tuple[float, float]:
    """The axis range of ``values`` (their finite ones; 0-1 if there are none)."""
    finite = [v for v in values if math.isfinite(v)]
    if not finite:
        return 0.0, 1.0
    lo, hi = min(finite), max(finite)
    if lo == hi:
        pad = 0.05 * abs(lo) if lo != 0.0 else 0.05
        lo, hi = lo - pad, hi + pad
    margin = 0.05 * (hi - lo)
    return lo - margin, hi + margin


def ticks(lo: float, hi: float, most: int) -> tuple[list[float], int]:
    """Tick values in ``[lo, hi]`` at the finest nice step giving at most ``most``
    intervals over the range, and the decimals that print that step exactly."""
    span = hi - lo
    power = 10.0 ** math.floor(math.log10(span / most))
    step = next(s * power for s in NICE_STEPS if s * power * most >= span * (1 - 1e-9))
    decimals = max(0, -math.floor(math.log10(step) + 1e-9))
    while abs(round(step, decimals) - step) > 1e-9 * step:
        decimals += 1
    first, last = math.ceil(lo / step - 1e-9), math.floor(hi / step + 1e-9)
    return [round(k * step, decimals) + 0.0 for k in range(first, last + 1)], decimals


def _text(img: UInt8Array, text: str, x: float, y: float, align: str, scale: float) -> None:
    """``text`` at ``(x, y)``: ``align`` is two letters, horizontal (l, c, r) and vertical
    (t, m, b) for which side of the text lies on the point."""
    (w, h), _ = cv2.getTextSize(text, FONT, scale, 1)
    dx = {"l": 0.0, "c": -0.5 * w, "r": -w}[align[0]]
    dy = {"t": h, "m": 0.5 * h, "b": 0.0}[align[1]]
    cv2.putText(img, text, (round(x + dx), round(y + dy)), FONT, scale, INK, 1, cv2.LINE_AA)


def _vertical_text(img: UInt8Array, text: str, x: float, y: float) -> None:
    """``text`` read bottom to top, centred on ``(x, y)``."""
    (w, h), base = cv2.getTextSize(text, FONT, TEXT_SCALE, 1)
    line = np.full((h + base + 2, w + 2, 3), 255, dtype=np.uint8)
    cv2.putText(line, text, (1, h + 1), FONT, TEXT_SCALE, INK, 1, cv2.LINE_AA)
    strip = cv2.rotate(line, cv2.ROTATE_90_COUNTERCLOCKWISE)
    r0, c0 = round(y - 0.5 * strip.shape[0]), round(x - 0.5 * strip.shape[1])
    box = img[r0 : r0 + strip.shape[0], c0 : c0 + strip.shape[1]]
    np.minimum(box, strip, out=box)  # dark text over the white margin


def _fixed(points: FloatArray) -> np.ndarray:
    """Pixel coordinates as OpenCV's fixed-point integers."""
    return np.round(points * (1 << SHIFT)).astype(np.int32)


def _dashes(points: FloatArray) -> list[FloatArray]:
    """The drawn pieces of a dashed polyline."""
    on, off = DASH_PX
    along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points, axis=0).T))])
    pieces = []
    for start in np.arange(0.0, along[-1], on + off):
        end = min(start + on, along[-1])
        at = np.concatenate([[start], along[(along > start) & (along < end)], [end]])
        pieces.append(
            np.column_stack(
                [np.interp(at, along, points[:, 0]), np.interp(at, along, points[:, 1])]
            )
        )
    return pieces


def _draw_lines(img: UInt8Array, points: FloatArray, series: Series) -> None:
    """The lines between consecutive finite points (solid or dashed)."""
    finite = np.isfinite(points).all(axis=1)
    for run in np.split(points, np.flatnonzero(np.diff(finite)) + 1):
        if len(run) < 2 or not np.isfinite(run).all():
            continue
        for piece in _dashes(run) if series.dashed else [run]:
            cv2.polylines(img, [_fixed(piece)], False, series.color, LINE_PX, cv2.LINE_AA, SHIFT)


def _draw_dots(img: UInt8Array, points: FloatArray, series: Series) -> None:
    """A dot on each finite point."""
    radius = round(series.marker_px * (1 << SHIFT))
    for u, v in _fixed(points[np.isfinite(points).all(axis=1)]):
        cv2.circle(img, (int(u), int(v)), radius, series.color, -1, cv2.LINE_AA, SHIFT)


def _legend(img: UInt8Array, series: Sequence[Series], right: float, bottom: float) -> None:
    """The series' samples and labels in a box inside the lower right corner."""
    row_px, sample_px, pad = 20, 24, 8
    width = (
        pad * 3
        + sample_px
        + max(cv2.getTextSize(s.label, FONT, TEXT_SCALE, 1)[0][0] for s in series)
    )
    x0, y0 = right - pad - width, bottom - pad - row_px * len(series) - pad
    cv2.rectangle(img, (round(x0), round(y0)), (round(right - pad), round(bottom - pad)), WHITE, -1)
    cv2.rectangle(
        img, (round(x0), round(y0)), (round(right - pad), round(bottom - pad)), LEGEND_EDGE, 1
    )
    for k, s in enumerate(series):
        y = y0 + pad + row_px * (k + 0.5)
        _draw_lines(img, np.array([[x0 + pad, y], [x0 + pad + sample_px, y]]), s)
        _draw_dots(img, np.array([[x0 + pad + 0.5 * sample_px, y]]), s)
        _text(img, s.label, x0 + 2 * pad + sample_px, y, "lm", TEXT_SCALE)


def draw_chart(
    x: Sequence[float],
    panels: Sequence[Panel],
    title: str,
    xlabel: str,
    size_px: tuple[int, int] = (700, 600),
) -> UInt8Array:
    """The panels stacked top to bottom over the shared ``x`` (ticks labelled on the
    bottom one), ``title`` above them; a white BGR image of ``size_px`` (width, height)."""
    width, height = size_px
    img = np.full((height, width, 3), 255, dtype=np.uint8)
    left, right = BOX[0] * width, BOX[1] * width
    top, bottom = BOX[2] * height, BOX[3] * height
    panel_px = (bottom - top) / (len(panels) + GAP * (len(panels) - 1))
    x_lo, x_hi = fitted_range(x)
    x_ticks, x_decimals = ticks(
        x_lo, x_hi, max(2, min(9, int((right - left) // TICK_SPACING_PX[0])))
    )
    to_u = (right - left) / (x_hi - x_lo)
    xs = np.asarray(x, dtype=np.float64)
    for k, panel in enumerate(panels):
        p_top = top + k * panel_px * (1 + GAP)
        p_bottom = p_top + panel_px
        y_lo, y_hi = panel.ylim or fitted_range([v for s in panel.series for v in s.y])
        y_ticks, y_decimals = ticks(y_lo, y_hi, max(2, min(9, int(panel_px // TICK_SPACING_PX[1]))))
        to_v = panel_px / (y_hi - y_lo)
        for t in x_ticks:
            u = round(left + (t - x_lo) * to_u)
            cv2.line(img, (u, round(p_top)), (u, round(p_bottom)), GRID, 1)
            cv2.line(img, (u, round(p_bottom)), (u, round(p_bottom) + TICK_PX), INK, 1)
            if k == len(panels) - 1:
                _text(img, f"{t:.{x_decimals}f}", u, p_bottom + TICK_PX + 4, "ct", TEXT_SCALE)
        for t in y_ticks:
            v = round(p_bottom - (t - y_lo) * to_v)
            cv2.line(img, (round(left), v), (round(right), v), GRID, 1)
            cv2.line(img, (round(left) - TICK_PX, v), (round(left), v), INK, 1)
            _text(img, f"{t:.{y_decimals}f}", left - TICK_PX - 3, v, "rm", TEXT_SCALE)
        # the series inside the panel only: drawn on a view of its box
        r0, c0 = round(p_top), round(left)
        box = img[r0 : round(p_bottom) + 1, c0 : round(right) + 1]
        for s in panel.series:
            points = np.column_stack(
                [
                    left - c0 + (xs - x_lo) * to_u,
                    p_bottom - r0 - (np.asarray(s.y, dtype=np.float64) - y_lo) * to_v,
                ]
            )
            _draw_lines(box, points, s)
            _draw_dots(box, points, s)
        cv2.rectangle(img, (round(left), round(p_top)), (round(right), round(p_bottom)), INK, 1)
        _vertical_text(img, panel.ylabel, 0.025 * width, 0.5 * (p_top + p_bottom))
        if panel.legend:
            _legend(img, panel.series, right, p_bottom)
    _text(img, title, 0.5 * (left + right), 0.5 * top, "cm", TITLE_SCALE)
    _text(img, xlabel, 0.5 * (left + right), height - 0.03 * height, "cb", TEXT_SCALE)
    return img
