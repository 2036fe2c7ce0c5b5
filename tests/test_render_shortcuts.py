"""The simulated camera's shortcuts give exactly what the direct computation gives."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.special import ndtri

from dough_framework.robot.arm import MotionTiming, pin_pose, ready_pose
from dough_framework.sim.camera import CameraParams, SimCamera, _extent
from dough_framework.sim.heightfield import HeightField
from dough_framework.sim.sensor_noise import SensorNoise, uniform_integers


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
@pytest.mark.parametrize("shape", [(480, 640, 3), (7, 5, 3), (1,), (3, 3)])
def test_uniform_integers_are_the_generators_integers(
    dtype: type[np.uint8] | type[np.uint16], shape: tuple[int, ...]
) -> None:
    ours, numpys = np.random.default_rng(4), np.random.default_rng(4)
    for _ in range(3):  # and the generator goes on the same
        fast = uniform_integers(ours, shape, dtype)
        direct = numpys.integers(0, np.iinfo(dtype).max + 1, shape, dtype=dtype)
        assert fast.dtype == dtype and fast.shape == shape
        np.testing.assert_array_equal(fast, direct)
    assert ours.random() == numpys.random()


@pytest.mark.parametrize("generator", ["PCG64", "PCG64DXSM", "SFC64", "Philox", "MT19937"])
def test_uniform_integers_keep_the_generators_half_word(generator: str) -> None:
    """Odd word counts leave half a 64-bit output kept in the generator; the next draws,
    ours or numpy's, of any kind, take it as numpy would."""
    make = getattr(np.random, generator)
    ours, numpys = np.random.Generator(make(7)), np.random.Generator(make(7))
    for shape in [(3,), (1,), (2, 2), (5,), (480, 640, 3), (7,), (6,)]:
        fast = uniform_integers(ours, shape, np.uint8)  # 1, 1, 1, 2, 230400, 2, 2 words
        direct = numpys.integers(0, 256, shape, dtype=np.uint8)
        np.testing.assert_array_equal(fast, direct)
        odd = int(ours.integers(0, 2**32, 1, dtype=np.uint32)[0])
        assert odd == int(numpys.integers(0, 2**32, 1, dtype=np.uint32)[0])
        assert ours.normal() == numpys.normal()


@pytest.mark.parametrize("sigma", [0.5, 1.7])
def test_blur_of_the_drawn_boxes_is_the_blur_of_the_frame(sigma: float) -> None:
    cam = SimCamera(CameraParams(blur_sigma_px=sigma), np.random.default_rng(0))
    outline = np.array([[0.12, -0.04], [0.22, -0.04], [0.22, 0.05], [0.12, 0.05]])
    sheet = cam._sheet_with_outline(outline)
    rng = np.random.default_rng(1)
    height, width = sheet.shape[:2]
    for _ in range(20):
        color = sheet.copy()
        boxes = []
        for _ in range(int(rng.integers(1, 3))):  # boxes anywhere, at the edges too
            v0, u0 = int(rng.integers(0, height - 1)), int(rng.integers(0, width - 1))
            v1 = min(v0 + int(rng.integers(1, 150)), height)
            u1 = min(u0 + int(rng.integers(1, 150)), width)
            color[v0:v1, u0:u1] = rng.integers(0, 256, (v1 - v0, u1 - u0, 3), dtype=np.uint8)
            boxes.append((v0, v1, u0, u1))
        expected = cv2.GaussianBlur(color, (0, 0), sigma)
        np.testing.assert_array_equal(cam._blurred(color, outline, boxes), expected)


def test_rendered_frame_blur_matches_a_whole_frame_blur() -> None:
    """A frame of a dough and the pin, with the noise off: the window-only blur equals
    blurring the unblurred frame whole."""
    params = CameraParams(enable_noise=False)
    field = HeightField(np.zeros((200, 200)), 0.001, (0.07, -0.09))
    field.h[60:140, 70:130] = 0.015
    sharp = SimCamera(CameraParams(enable_noise=False, blur_sigma_px=0.0), np.random.default_rng(0))
    blurred = SimCamera(params, np.random.default_rng(0))
    unblurred, _ = sharp.render(field, (48, 76, 13), None)
    color, _ = blurred.render(field, (48, 76, 13), None)
    np.testing.assert_array_equal(color, cv2.GaussianBlur(unblurred, (0, 0), params.blur_sigma_px))


@pytest.mark.parametrize("sigma", [0.5, 2.0, 90.0])
def test_colour_noise_is_the_saturating_add_then_subtract(sigma: float) -> None:
    """Every grey level under every draw: one saturating add of the signed level equals
    adding its positive part and then subtracting its negative part, each saturating."""
    noise = SensorNoise(CameraParams(color_sigma=sigma), np.random.default_rng(0))
    grey, draw = np.meshgrid(np.arange(256, dtype=np.uint8), np.arange(256, dtype=np.uint8))
    levels = np.rint(sigma * ndtri((np.arange(256) + 0.5) / 256.0))
    up = np.clip(levels, 0, 255).astype(np.uint8)[draw]
    down = np.clip(-levels, 0, 255).astype(np.uint8)[draw]
    expected = cv2.subtract(cv2.add(grey, up), down)
    np.testing.assert_array_equal(noise.add_color_noise(grey, draw), expected)


def test_normal_quantile_tables_are_scipys() -> None:
    """The noise tables from the standard library's inverse CDF equal scipy's ndtri where
    the camera uses them: the 65536 depth levels as float32 bit for bit, the 256 colour
    levels to 1e-15 and their rounded grey steps at any colour sigma."""
    from dough_framework.sim.sensor_noise import normal_quantiles

    depth = (np.arange(65536) + 0.5) / 65536.0
    assert np.array_equal(
        normal_quantiles(65536).astype(np.float32), ndtri(depth).astype(np.float32)
    )
    colour, reference = normal_quantiles(256), ndtri((np.arange(256) + 0.5) / 256.0)
    assert np.max(np.abs(colour - reference)) < 1e-15
    for sigma in np.linspace(0.05, 20.0, 400):
        assert np.array_equal(np.rint(sigma * colour), np.rint(sigma * reference))


@pytest.mark.parametrize("blur", [0.5, 0.0])
def test_a_frame_after_others_is_the_frame_of_a_new_camera(blur: float) -> None:
    """The buffers the last frame left (its boxes put back) draw what fresh ones draw,
    through doughs that move and vanish, the pin and the outline coming and going."""
    params = CameraParams(blur_sigma_px=blur)
    outline = np.array([[0.12, -0.04], [0.22, -0.04], [0.22, 0.05], [0.12, 0.05]])
    pin = pin_pose(ready_pose(MotionTiming()))
    cam = SimCamera(params, np.random.default_rng(3))
    doughs = [(80, 70, 0.015), (100, 90, 0.02), (0, 0, 0.0), (90, 30, 0.01), (60, 60, 0.012)]
    for k, (x, y, high) in enumerate(doughs):  # each over the last one's box
        field = HeightField(np.zeros((200, 200)), 0.001, (0.07, -0.09))
        field.h[x : x + 40, y : y + 30] = high
        new = SimCamera(params, np.random.default_rng())
        new.rng.bit_generator.state = cam.rng.bit_generator.state
        scene = (field, (48, 76, 13), None if k == 3 else outline, pin if k % 2 == 0 else None)
        for ours, theirs in zip(cam.render(*scene), new.render(*scene), strict=True):
            np.testing.assert_array_equal(ours, theirs)


def test_the_fields_extent_in_one_pass_is_numpys() -> None:
    """Rows and columns with dough, the highest cell and the finite check of one
    compiled pass equal numpy's, on fields of every sign, empty or not finite."""
    rng = np.random.default_rng(0)
    for trial in range(600):
        n, m = (int(k) for k in rng.integers(1, 30, 2))
        h = np.where(rng.random((n, m)) < rng.random() * 0.3, rng.normal(size=(n, m)), 0.0)
        if trial % 20 == 0:
            h[rng.integers(0, n), rng.integers(0, m)] = [np.nan, np.inf, -np.inf][trial % 3]
        extent = _extent(h)
        if not np.all(np.isfinite(h)):
            assert extent is None
            continue
        assert extent is not None
        rows, cols = np.flatnonzero((h > 0).any(axis=1)), np.flatnonzero((h > 0).any(axis=0))
        if rows.size == 0:
            assert extent[1] < 0
        else:
            assert extent[:4] == (rows[0], rows[-1], cols[0], cols[-1])
        assert extent[4] == h.max()
