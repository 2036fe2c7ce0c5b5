"""Dough segmentation: saturated dough against the white sheet, its shadows and prints.

Colour model (CIE Lab, OpenCV 8-bit scaling undone): a pixel is dough when its chroma
``C* = hypot(a*, b*)`` and its saturation ``C* / sqrt(C*^2 + L*^2)`` are both high.
The white sheet has neither; a shadow darkens the sheet but keeps it unsaturated; the
black printed outline is dark and unsaturated; a pale print (the blue target discs of
the original captures, saturation <= 0.47) is chromatic but washed out. Every dough
colour tried (green, orange, purple, red, yellow, blue) is saturated (>= 0.57).
The strict mask is then grown to the half-way colour between sheet and dough (in the
a*b* plane, so dark ink and shadows never count) within a few pixels, which puts the
boundary where a pixel is half dough. Holes (specular highlights) are filled; every
fragment is kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt
from numba import njit

from dough_framework.perception.params import PerceptionParams
from dough_framework.types import BoolArray, UInt8Array

#: OpenCV images (cv2's stubs type results as ``Mat | ndarray`` unions).
CvMask = np.ndarray
CvFloat = np.ndarray

#: Saturation below which a pixel counts as sheet when estimating the sheet colour.
SHEET_SATURATION = 0.2


@dataclass
class Segmentation:
    """Dough fragments of one image, largest first.

    ``contours[i]`` is fragment ``i + 1``'s outer boundary through its boundary pixel
    centres (``(M, 2)`` int32 pixel (u, v)); ``areas_px[i]`` its pixel count (holes
    filled). ``mask`` is the union of all fragments.
    """

    mask: BoolArray
    contours: list[npt.NDArray[np.int32]]
    areas_px: list[int]

    @property
    def n_fragments(self) -> int:
        return len(self.contours)

    def labels(self, keep: list[int] | None = None) -> npt.NDArray[np.int32]:
        """Label image: fragment ``keep[k]`` (0-based, default all) gets label k + 1."""
        order = range(self.n_fragments) if keep is None else keep
        labels = np.zeros(self.mask.shape, dtype=np.int32)
        for k, i in enumerate(order):
            cv2.drawContours(labels, self.contours, i, k + 1, thickness=cv2.FILLED)
        return labels


def _square(px: int) -> CvMask:
    return np.ones((px, px), dtype=np.uint8)


def segment(color: UInt8Array, roi: BoolArray, params: PerceptionParams) -> Segmentation:
    """Find every dough fragment of ``color`` (BGR) inside ``roi``.

    A half-resolution pass finds where dough may be; the full-resolution model then
    runs only in the bounding box of those candidates (with a margin).
    """
    h, w = roi.shape
    mask = np.zeros((h, w), dtype=bool)
    box = _candidate_box(color, roi, params)
    if box is None:
        return Segmentation(mask, [], [])
    y0, y1, x0, x1 = box
    sub = _dough_pixels(color[y0:y1, x0:x1], roi[y0:y1, x0:x1].astype(np.uint8), params)
    contours, _ = cv2.findContours(sub, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return Segmentation(mask, [], [])
    filled = np.zeros(sub.shape, dtype=np.int32)
    for i in range(len(contours)):
        cv2.drawContours(filled, contours, i, i + 1, thickness=cv2.FILLED)
    counts = np.bincount(filled.ravel(), minlength=len(contours) + 1)[1:]
    order = np.argsort(-counts, kind="stable")
    mask[y0:y1, x0:x1] = filled > 0
    return Segmentation(
        mask=mask,
        contours=[contours[i].reshape(-1, 2).astype(np.int32) + [x0, y0] for i in order],
        areas_px=[int(counts[i]) for i in order],
    )


def _candidate_box(
    color: UInt8Array, roi: BoolArray, params: PerceptionParams
) -> tuple[int, int, int, int] | None:
    """(y0, y1, x0, x1) around every half-resolution dough pixel, or None."""
    ys, xs = np.nonzero(roi.any(axis=1))[0], np.nonzero(roi.any(axis=0))[0]
    if len(ys) == 0:
        return None
    y0, y1, x0, x1 = int(ys[0]), int(ys[-1]) + 1, int(xs[0]), int(xs[-1]) + 1
    small = _every_other_pixel(color[y0:y1, x0:x1])
    found = _strict(small, np.ascontiguousarray(roi[y0:y1:2, x0:x1:2]).astype(np.uint8), params)
    rows, cols = np.nonzero(found.any(axis=1))[0], np.nonzero(found.any(axis=0))[0]
    if len(rows) == 0:
        return None
    m = 2 * params.seg_refine_px + 2 * params.seg_open_px + 8  # full-resolution margin
    return (
        max(y0, y0 + 2 * int(rows[0]) - m),
        min(y1, y0 + 2 * int(rows[-1]) + 2 + m),
        max(x0, x0 + 2 * int(cols[0]) - m),
        min(x1, x0 + 2 * int(cols[-1]) + 2 + m),
    )


@njit(cache=True, nogil=True)
def _every_other_pixel(image: UInt8Array) -> UInt8Array:  # pragma: no cover (compiled)
    """``image[::2, ::2]`` (H x W x 3) as a contiguous array."""
    h, w = (image.shape[0] + 1) // 2, (image.shape[1] + 1) // 2
    out = np.empty((h, w, 3), np.uint8)
    for y in range(h):
        for x in range(w):
            for c in range(3):
                out[y, x, c] = image[2 * y, 2 * x, c]
    return out


def _strict(bgr: UInt8Array, roi: CvMask, params: PerceptionParams) -> CvMask:
    """0/1 mask of pixels that pass both colour tests (before morphology)."""
    lum, a, b = cv2.split(cv2.cvtColor(bgr, cv2.COLOR_BGR2LAB))
    return _strict_from_lab(lum, a, b, roi, params)[0]


def _strict_from_lab(
    lum: CvMask,
    a: CvMask,
    b: CvMask,
    roi: CvMask,
    params: PerceptionParams,
) -> tuple[CvMask, CvFloat]:
    """The strict mask and the squared chroma (OpenCV ops: this is the hot loop)."""
    da = cv2.absdiff(a, 128)  # type: ignore[call-overload]
    db = cv2.absdiff(b, 128)  # type: ignore[call-overload]
    c2 = cv2.add(cv2.multiply(da, da, dtype=cv2.CV_32F), cv2.multiply(db, db, dtype=cv2.CV_32F))
    # s >= s_min  <=>  C*^2 (1 - s_min^2) >= s_min^2 L*^2, with L* = L * 100 / 255
    l2 = cv2.multiply(lum, lum, scale=_lum_scale(params.seg_min_saturation), dtype=cv2.CV_32F)
    chroma_ok = cv2.compare(c2, float(params.seg_min_chroma) ** 2, cv2.CMP_GE)  # type: ignore[call-overload]
    strict = cv2.compare(c2, l2, cv2.CMP_GE) & chroma_ok
    return cv2.bitwise_and(strict, strict, mask=roi) // 255, c2


def _lum_scale(saturation: float) -> float:
    s2 = saturation**2
    return s2 / max(1.0 - s2, 1e-9) * (100.0 / 255.0) ** 2


def _dough_pixels(bgr: UInt8Array, roi: CvMask, params: PerceptionParams) -> CvMask:
    """0/1 mask of dough pixels: strict colour test, opening, half-way refinement."""
    lum, a, b = cv2.split(cv2.cvtColor(bgr, cv2.COLOR_BGR2LAB))
    strict, c2 = _strict_from_lab(lum, a, b, roi, params)
    if params.seg_open_px > 1:
        strict = cv2.morphologyEx(strict, cv2.MORPH_OPEN, _square(params.seg_open_px))
    if params.seg_refine_px <= 0 or not strict.any():
        return strict
    near = cv2.dilate(strict, _square(2 * params.seg_refine_px + 1)) & roi
    ring = cv2.dilate(near, _square(9)) & ~near & roi
    sheet = ring & (c2 < _lum_scale(SHEET_SATURATION) * lum.astype(np.float32) ** 2)
    if not sheet.any():
        return strict
    dough_ab, sheet_ab = _medians(a, b, strict), _medians(a, b, sheet)
    v = dough_ab - sheet_ab
    vv = float(v @ v)
    if vv <= 1.0:
        return strict
    t = (a - sheet_ab[0]) * v[0] + (b - sheet_ab[1]) * v[1]
    grown: CvMask = strict | (near & (t >= 0.5 * vv))
    return grown


@njit(cache=True, nogil=True)
def _medians(
    a: CvMask, b: CvMask, where: CvMask
) -> npt.NDArray[np.float32]:  # pragma: no cover (compiled)
    """``np.median`` of ``a`` and of ``b`` (uint8) over the pixels ``where`` is nonzero
    (at least one), from their histograms: the middle value or the mean of the two,
    in float32."""
    hist = np.zeros((2, 256), np.int64)
    for y in range(where.shape[0]):
        for x in range(where.shape[1]):
            if where[y, x]:
                hist[0, a[y, x]] += 1
                hist[1, b[y, x]] += 1
    n = hist[0].sum()
    out = np.empty(2, np.float32)
    for c in range(2):
        middle = np.searchsorted(np.cumsum(hist[c]), np.array([(n - 1) // 2, n // 2]), side="right")
        out[c] = (middle[0] + middle[1]) / 2
    return out
