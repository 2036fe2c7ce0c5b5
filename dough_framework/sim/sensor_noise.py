"""Sensor artefacts of a RealSense D435i, applied to ideal simulated frames.

Depth (Intel's stereo model): the depth imager measures disparity d = f_d B / Z; its
error is Gaussian in d (about 0.08 px), quantised to 1/32 px, so the depth error grows
as Z^2 (sigma_Z = Z^2 sigma_d / (f_d B), about 1.7 mm at 0.6 m). The noise is drawn on
the depth imager's own, coarser pixel grid and carried over to the aligned colour
grid, as aligning depth to colour does. Around raised objects: flying pixels (depths
between foreground and background at a jump) and the stereo shadow (background the
second imager cannot see, no data). Blob dropouts anywhere. Colour: Gaussian noise.

Gaussian samples come from uniform integers through a table of normal quantiles
(65536 levels for depth, 256 for 8-bit colour): exact enough, and several times
faster than drawing normals.
"""

from __future__ import annotations

import functools
import math
import statistics
import sys

import cv2
import numpy as np
from numba import njit

from dough_framework.sim.camera_params import CameraParams
from dough_framework.types import FloatArray, UInt8Array, UInt16Array

F32 = np.float32
Box = tuple[int, int, int, int]  # image rows v0:v1, columns u0:u1


class SensorNoise:
    """The D435i artefact model for one camera; every draw comes from ``rng``."""

    def __init__(self, params: CameraParams, rng: np.random.Generator) -> None:
        p = params
        self.params = p
        self.rng = rng
        self.depth_fx = p.depth_fx_px * p.width / 640.0
        self.fb = self.depth_fx * p.baseline_m  # px * m
        self.step = p.subpixel_px
        self.depth_shape = (
            max(1, round(p.height * self.depth_fx / p.fx)),
            max(1, round(p.width * self.depth_fx / p.fx)),
        )
        self._normal16 = normal_quantiles(65536).astype(F32)
        self._noise_gain = F32(p.disparity_sigma_px / p.subpixel_px / self._corr_std())
        # z16 millimetres of every quantised disparity q (in subpixel steps); 0 = no data.
        q = np.arange(1, 65536, dtype=np.float64)
        mm = np.minimum(np.rint(1000.0 * self.fb / (q * self.step)), 65535)
        self._mm_of_q = np.concatenate([[0], mm]).astype(np.uint16)
        # The depth imager pixel of every colour pixel (row of each image row, column of
        # each image column): what a nearest-neighbour cv2.resize picks.
        index = np.arange(math.prod(self.depth_shape), dtype=F32).reshape(self.depth_shape)
        nearest = cv2.resize(index, (p.width, p.height), interpolation=cv2.INTER_NEAREST)
        self._noise_row = (nearest[:, 0] // self.depth_shape[1]).astype(np.intp)
        self._noise_col = (nearest[0] % self.depth_shape[1]).astype(np.intp)
        levels = np.rint(p.color_sigma * normal_quantiles(256))
        # a draw of 128 or more adds its level's size, a lower one takes it away; the
        # sizes grow away from 128, one grey level at each step: a draw adds one level
        # for each up step below it and takes one away for each down step above it
        size = np.clip(np.abs(levels), 0, 255).astype(np.int64)
        up = np.repeat(np.arange(127, 255), np.diff(size[128:], prepend=0))
        down = np.repeat(np.arange(1, 129), -np.diff(size[:128], append=0))
        # with 255 and 0, which no draw passes, neither is empty
        self._color_steps = tuple(
            tuple(np.uint8(t) for t in steps) for steps in ([*up, 255], [*down, 0])
        )

    def _corr_std(self) -> float:
        """Std of unit white noise after the correlation blur (1 without one)."""
        sigma = self.params.noise_corr_px
        if sigma <= 0:
            return 1.0
        kernel = cv2.getGaussianKernel(_ksize(sigma), sigma)
        return float((kernel**2).sum())

    # ------------------------------------------------------------------ depth
    def depth_frame(self, depth_m: FloatArray, boxes: list[Box]) -> UInt16Array:
        """Noisy z16 depth (mm) from the ideal z-depth (m, float32, changed in place);
        ``boxes`` are the image boxes around raised objects (edge artefacts)."""
        p = self.params
        shadows = [self._stereo_shadow(depth_m[v0:v1, u0:u1]) for v0, v1, u0, u1 in boxes]
        if p.flying_fraction > 0:
            for v0, v1, u0, u1 in boxes:
                self._flying_pixels(depth_m[v0:v1, u0:u1])
        if p.disparity_sigma_px > 0:
            noise = self._disparity_noise()
        else:
            noise = np.zeros(self.depth_shape, F32)
        depth_mm: UInt16Array = _z16(
            depth_m,
            F32(self.fb / self.step),
            noise,
            self._noise_row,
            self._noise_col,
            self._mm_of_q,
        )
        for (v0, v1, u0, u1), shadow in zip(boxes, shadows, strict=True):
            if shadow is not None:
                depth_mm[v0:v1, u0:u1][shadow] = 0
        self._dropouts(depth_mm)
        return depth_mm

    def _disparity_noise(self) -> FloatArray:
        """Disparity noise (subpixel steps) on the depth imager grid."""
        p = self.params
        draw = uniform_integers(self.rng, self.depth_shape, np.uint16)
        noise = _lookup(self._normal16, draw)
        if p.noise_corr_px > 0:
            k = _ksize(p.noise_corr_px)
            noise = cv2.GaussianBlur(noise, (k, k), p.noise_corr_px)
        noise *= self._noise_gain
        return noise

    def _stereo_shadow(self, depth_m: FloatArray) -> np.ndarray | None:
        """Pixels the second imager (baseline along +u) cannot see: background left of
        a raised edge, hidden by a pixel k to its right whose disparity exceeds its own
        by more than k colour pixels."""
        if not self.params.stereo_shadow:
            return None
        shadow: np.ndarray = _hidden(depth_m, F32(self.params.fx * self.params.baseline_m))
        return shadow

    def _flying_pixels(self, depth_m: FloatArray) -> None:
        """Foreground and background depth mixed (in place) at some pixels of every
        depth jump."""
        p = self.params
        kernel = np.ones((3, 3), np.uint8)
        near, far = cv2.erode(depth_m, kernel), cv2.dilate(depth_m, kernel)
        edge = _jumps(near, far, F32(p.flying_edge_m))
        if edge.size == 0:
            return
        chosen = edge[self.rng.random(edge.size) < p.flying_fraction]
        _mix(depth_m, near, far, chosen, self.rng.random(chosen.size).astype(F32))

    def _dropouts(self, depth_mm: UInt16Array) -> None:
        """Small blobs of no data (0), ``dropout_fraction`` of the image on average."""
        p = self.params
        if p.dropout_fraction <= 0 or p.dropout_radius_px <= 0:
            return
        blob_area = math.pi * p.dropout_radius_px**2
        count = int(self.rng.poisson(p.dropout_fraction * p.width * p.height / blob_area))
        u = self.rng.random(count) * p.width
        v = self.rng.random(count) * p.height
        radius = p.dropout_radius_px * (0.5 + self.rng.random(count))
        # np.rint rounds half to even like round(); 1/16 px positions (shift 4)
        blobs = np.rint(np.stack([u, v, radius], axis=1) * 16).astype(np.int64).tolist()
        for cu, cv, r in blobs:
            cv2.circle(depth_mm, (cu, cv), r, 0, -1, cv2.LINE_8, 4)

    # ------------------------------------------------------------------ colour
    def color_frame(self, color: UInt8Array) -> UInt8Array:
        """Colour with Gaussian sensor noise of ``color_sigma`` grey levels (in place
        when ``color`` is C-contiguous)."""
        if self.params.color_sigma <= 0:
            return color
        return self.add_color_noise(color, uniform_integers(self.rng, color.shape, np.uint8))

    def add_color_noise(self, color: UInt8Array, draw: UInt8Array) -> UInt8Array:
        """``color`` plus the grey levels of the uniform ``draw`` (0..255 each, through
        the normal quantile table), saturating at 0 and 255 (in place when ``color``
        is C-contiguous)."""
        out = np.ascontiguousarray(color)
        up, down = self._color_steps
        _add_levels(out.reshape(-1), np.ascontiguousarray(draw).reshape(-1), up, down)
        return out


def uniform_integers(
    rng: np.random.Generator, shape: tuple[int, ...], dtype: type[np.uint8] | type[np.uint16]
) -> np.ndarray:
    """``rng.integers(0, 2**bits, shape, dtype)`` over the whole range of an 8- or 16-bit
    type, the same values at a fraction of the cost: numpy cuts them from 32-bit draws,
    low bits first, which is these draws' little-endian bytes."""
    count = math.prod(shape)
    if sys.byteorder != "little":
        return rng.integers(0, np.iinfo(dtype).max + 1, shape, dtype=dtype)
    words = -(-count * np.dtype(dtype).itemsize // 4)
    return _uint32_words(rng, words).view(dtype)[:count].reshape(shape)


#: Bit generators whose 32-bit draws are the halves of their 64-bit outputs, low half
#: first, the high half kept for the next 32-bit draw (numpy's ``next_uint32``).
_HALVED_64 = ("PCG64", "PCG64DXSM", "SFC64")


def _uint32_words(rng: np.random.Generator, count: int) -> np.ndarray:
    """``rng.integers(0, 2**32, count, dtype=np.uint32)``: the same words, and the
    generator in the same state after. For the generators of ``_HALVED_64`` they are
    the raw 64-bit outputs (``random_raw``, about half the cost of ``integers``) cut
    in two, with the kept half taken first and an odd one out kept as numpy keeps it."""
    bits = rng.bit_generator
    if type(bits).__name__ not in _HALVED_64 or count == 0:
        return rng.integers(0, 2**32, count, dtype=np.uint32)
    state = bits.state
    first = 1 if state["has_uint32"] else 0
    rest = count - first
    raw = bits.random_raw(-(-rest // 2)).view(np.uint32)
    if first or rest % 2:
        out = np.empty(count, np.uint32)
        out[:first] = state["uinteger"]
        out[first:] = raw[:rest]
    else:
        out = raw
    after = dict(bits.state)
    after["has_uint32"], after["uinteger"] = (1, int(raw[-1])) if rest % 2 else (0, 0)
    bits.state = after
    return out


@functools.cache
def normal_quantiles(levels: int) -> FloatArray:
    """The standard normal's quantiles at the ``levels`` cell centres (i + 0.5) / levels
    (the standard library's inverse CDF: scipy.special would cost 0.3-0.5 s to import)."""
    inv_cdf = statistics.NormalDist().inv_cdf
    table = np.array([inv_cdf((i + 0.5) / levels) for i in range(levels)])
    table.flags.writeable = False
    return table


def _ksize(sigma: float) -> int:
    return 2 * math.ceil(3.0 * sigma) + 1


@njit(cache=True, nogil=True, error_model="numpy")  # x / 0 is inf as in numpy
def _z16(
    depth_m: FloatArray,
    scale: np.float32,
    noise: FloatArray,
    noise_row: np.ndarray,
    noise_col: np.ndarray,
    mm_of_q: UInt16Array,
) -> UInt16Array:
    """z16 millimetres of every pixel: its disparity ``scale / depth`` plus the noise of
    its depth imager pixel, in float32, rounded half to even and saturated to 16 bits
    as OpenCV's float-to-16U conversion does (NaN and inf to 65535), then through the
    table of quantised disparities."""
    height, width = depth_m.shape
    out = np.empty((height, width), np.uint16)
    shift = np.float32(2.0**23)  # x + 2**23 - 2**23 rounds 0 <= x < 2**23 half to even
    top = np.float32(65535.0)
    line = np.empty(width, np.float32)  # the noise of row v's depth imager pixels
    q = np.empty(width, np.int32)
    for v in range(height):
        if v == 0 or noise_row[v] != noise_row[v - 1]:
            source = noise[noise_row[v]]
            for u in range(width):
                line[u] = source[noise_col[u]]
        depth = depth_m[v]
        for u in range(width):  # no branches: the loop vectorises
            total = scale / depth[u] + line[u]
            rounded = (total + shift) - shift if total > 0.0 else np.float32(0.0)
            q[u] = np.int32(rounded if total < top else top)  # NaN too
        for u in range(width):
            out[v, u] = mm_of_q[q[u]]
    return out


@njit(cache=True, nogil=True)
def _add_levels(
    color: UInt8Array, draw: UInt8Array, up: tuple[np.uint8, ...], down: tuple[np.uint8, ...]
) -> None:
    """Each ``color`` byte (in place) plus one for each of the ``up`` steps its draw
    exceeds, saturating at 255, then minus one for each of the ``down`` steps it is
    below, saturating at 0, all in 8 bits so that the loop vectorises."""
    for i in range(color.size):
        d, c = draw[i], color[i]
        rise = np.uint8(0)
        for t in up:
            rise += np.uint8(d > t)
        fall = np.uint8(0)
        for t in down:
            fall += np.uint8(d < t)
        added = np.uint8(c + rise)
        added = added if added >= c else np.uint8(255)
        taken = np.uint8(added - fall)
        color[i] = taken if taken <= added else np.uint8(0)


@njit(cache=True, nogil=True, error_model="numpy")
def _hidden(depth_m: FloatArray, focal_baseline: np.float32) -> np.ndarray:
    """Pixels with a pixel k to their right whose disparity (``focal_baseline`` over
    the depth, float32) exceeds theirs by more than k, for k up to the range of the
    disparities (rounded up)."""
    height, width = depth_m.shape
    disparity = np.empty((height, width), np.float32)
    low, high = np.float32(np.inf), np.float32(-np.inf)
    for v in range(height):
        for u in range(width):
            disparity[v, u] = focal_baseline / depth_m[v, u]
            low, high = min(low, disparity[v, u]), max(high, disparity[v, u])
    reach = math.ceil(float(high - low))
    shadow = np.zeros((height, width), np.bool_)
    for v in range(height):
        row, hidden = disparity[v], shadow[v]
        for k in range(1, min(reach, width - 1) + 1):
            for u in range(width - k):  # no early exit: the loop vectorises
                hidden[u] |= row[u + k] - row[u] > k
    return shadow


@njit(cache=True, nogil=True)
def _jumps(near: np.ndarray, far: np.ndarray, edge_m: np.float32) -> np.ndarray:
    """``np.flatnonzero(far - near > edge_m)``: the pixels of a depth jump."""
    found = np.empty(near.size, np.intp)
    count = 0
    for i in range(near.shape[0]):
        for j in range(near.shape[1]):
            found[count] = i * near.shape[1] + j
            count += far[i, j] - near[i, j] > edge_m
    return found[:count]


@njit(cache=True, nogil=True)
def _mix(
    depth_m: FloatArray, near: np.ndarray, far: np.ndarray, chosen: np.ndarray, mix: FloatArray
) -> None:
    """Each ``chosen`` pixel (flat index) of ``depth_m`` to ``near + mix * (far - near)``
    there, in float32 (in place)."""
    width = depth_m.shape[1]
    for k in range(chosen.size):
        i, j = chosen[k] // width, chosen[k] % width
        depth_m[i, j] = near[i, j] + mix[k] * (far[i, j] - near[i, j])


@njit(cache=True, nogil=True)
def _lookup(table: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``table.take(index)`` for a 2-D ``index`` (without numpy's conversion of the index
    to intp)."""
    out = np.empty(index.shape, table.dtype)
    for i in range(index.shape[0]):
        for j in range(index.shape[1]):
            out[i, j] = table[index[i, j]]
    return out
