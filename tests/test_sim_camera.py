"""The simulated RGB-D camera: geometry, appearance and the D435 artefacts."""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np
import pytest
from reference_data import REFERENCE
from scipy.ndimage import map_coordinates

from dough_framework.errors import ConfigError
from dough_framework.perception.params import PerceptionParams
from dough_framework.perception.pipeline import Perception
from dough_framework.perception.rig import PinholeRig
from dough_framework.perception.targets import CircleTargetParams, design_outline, find_circle
from dough_framework.robot.arm import pin_pose, pose_for
from dough_framework.sim.camera import CameraParams, RenderError, SimCamera, mount_extrinsic
from dough_framework.sim.heightfield import HeightField
from dough_framework.types import Frame

GREEN = (48, 76, 13)  # the real Play-Doh's colour on the original rig (BGR)
CENTRE = (0.172, 0.006)
QUIET: dict[str, Any] = {
    "disparity_sigma_px": 0.0,
    "dropout_fraction": 0.0,
    "flying_fraction": 0.0,
    "color_sigma": 0.0,
}


def empty_field(n: int = 200, cell: float = 0.001) -> HeightField:
    origin = (CENTRE[0] - n * cell / 2, CENTRE[1] - n * cell / 2)
    return HeightField(np.zeros((n, n)), cell, origin)


def box_field(height: float, half: float = 0.02) -> HeightField:
    field = empty_field()
    xx, yy = field.xy()
    inside = (np.abs(xx - CENTRE[0]) <= half) & (np.abs(yy - CENTRE[1]) <= half)
    field.h[inside] = height
    return field


def dome_field(height: float = 0.018, sigma: float = 0.015) -> HeightField:
    field = empty_field()
    xx, yy = field.xy()
    field.h = height * np.exp(-((xx - CENTRE[0]) ** 2 + (yy - CENTRE[1]) ** 2) / (2 * sigma**2))
    return field


def circle(radius: float, n: int = 256) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([CENTRE[0] + radius * np.cos(t), CENTRE[1] + radius * np.sin(t)])


def camera(*, seed: int = 0, **overrides: Any) -> SimCamera:
    return SimCamera(CameraParams(**overrides), np.random.default_rng(seed))


def deproject(cam: SimCamera, depth: np.ndarray) -> np.ndarray:
    """Base-frame points (H, W, 3) of a z16 frame, from the published calibration only."""
    k = cam.intrinsics
    v, u = np.mgrid[0 : k.height, 0 : k.width]
    z = depth * k.depth_scale
    cam_pts = np.stack([(u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z], -1)
    return cam_pts @ cam.camera_to_base[:3, :3].T + cam.camera_to_base[:3, 3]


def test_frame_types_and_intrinsics() -> None:
    cam = camera()
    color, depth = cam.render(dome_field(), GREEN, circle(0.0508))
    assert color.dtype == np.uint8 and color.shape == (480, 640, 3)
    assert depth.dtype == np.uint16 and depth.shape == (480, 640)
    assert cam.intrinsics.depth_scale == 0.001 and cam.intrinsics.fx == 610.0
    assert cam.camera_to_base.shape == (4, 4)
    valid = depth[depth > 0]
    assert valid.min() > 500 and valid.max() < 700  # no wild values, only 0 = no data


def test_empty_plate_is_at_camera_height() -> None:
    _, ideal = camera(enable_noise=False).render(empty_field(), GREEN, None)
    assert np.all(ideal == 600)
    _, noisy = camera().render(empty_field(), GREEN, None)
    assert np.median(noisy[noisy > 0]) == pytest.approx(600, abs=1)


@pytest.mark.parametrize("height_mm", [5.0, 12.3, 20.0])
def test_box_depth_is_camera_height_minus_box(height_mm: float) -> None:
    cam = camera(enable_noise=False)
    _, depth = cam.render(box_field(height_mm / 1000), GREEN, None)
    top = cam.project(np.array([[CENTRE[0], CENTRE[1], height_mm / 1000]]))[0]
    u, v = round(top[0]), round(top[1])
    patch = depth[v - 15 : v + 16, u - 15 : u + 16]
    assert np.all(patch == round(600 - height_mm))
    assert depth[5, 5] == 600


def test_deprojection_recovers_the_height_field() -> None:
    field = dome_field()
    mounts: list[dict[str, Any]] = [{}, {"roll_deg": -5.1, "tilt_deg": 1.85}]  # nominal, real
    for params in mounts:
        cam = camera(enable_noise=False, **params)
        _, depth = cam.render(field, GREEN, None)
        pts = deproject(cam, depth.astype(np.float64)).reshape(-1, 3)
        row = (pts[:, 1] - field.origin[1]) / field.cell
        col = (pts[:, 0] - field.origin[0]) / field.cell
        inside = (row > 1) & (row < 198) & (col > 1) & (col < 198)
        expected = map_coordinates(field.h, [row[inside], col[inside]], order=1)
        assert inside.sum() > 30000
        assert np.abs(pts[inside, 2] - expected).max() < 0.001


def test_printed_outline_is_dark_and_the_sheet_white() -> None:
    cam = camera(enable_noise=False)
    color, _ = cam.render(empty_field(), GREEN, circle(0.0508))
    gray = color.astype(float).mean(axis=2)
    on_line = cam.project(np.column_stack([circle(0.0508, 64), np.zeros(64)]))
    darkest = cv2.erode(gray, np.ones((3, 3)))  # the line is about one pixel wide
    values = darkest[np.rint(on_line[:, 1]).astype(int), np.rint(on_line[:, 0]).astype(int)]
    sheet = float(np.mean(cam.params.sheet_bgr))
    assert np.all(values < 0.6 * sheet)
    off_line = cam.project(np.column_stack([circle(0.0458, 64), np.zeros(64)]))
    away = gray[np.rint(off_line[:, 1]).astype(int), np.rint(off_line[:, 0]).astype(int)]
    assert np.all(np.abs(away - sheet) < 1.0)


def test_dough_has_the_albedo_hue() -> None:
    field = box_field(0.015)
    ideal, _ = camera(enable_noise=False).render(field, GREEN, circle(0.0508))
    cam = camera()
    noisy, _ = cam.render(field, GREEN, circle(0.0508))
    top = cam.project(np.array([[CENTRE[0], CENTRE[1], 0.015]]))[0]
    u, v = round(top[0]), round(top[1])
    # a flat top looks exactly like the albedo (the albedo is the lit colour)
    assert np.abs(ideal[v, u].astype(int) - GREEN).max() <= 1
    patch = noisy[v - 8 : v + 9, u - 8 : u + 9]
    hsv = cv2.cvtColor(patch, cv2.COLOR_BGR2HSV)
    albedo_hue = cv2.cvtColor(np.array([[GREEN]], np.uint8), cv2.COLOR_BGR2HSV)[0, 0, 0]
    assert np.abs(hsv[..., 0].astype(int) - int(albedo_hue)).max() <= 3
    assert np.abs(patch.astype(float).mean(axis=(0, 1)) - GREEN).max() < 1.5


def test_shading_darkens_slopes_away_from_the_light() -> None:
    cam = camera(enable_noise=False, light_dir=[1.0, 0.0, 1.0])
    color, _ = cam.render(dome_field(), GREEN, None)
    toward = cam.project(np.array([[CENTRE[0] + 0.015, CENTRE[1], 0.011]]))[0]
    away = cam.project(np.array([[CENTRE[0] - 0.015, CENTRE[1], 0.011]]))[0]
    lit = color[round(toward[1]), round(toward[0])].astype(int).sum()
    dark = color[round(away[1]), round(away[0])].astype(int).sum()
    assert lit > dark + 20


def gray_at(cam: SimCamera, gray: np.ndarray, y: float) -> float:
    """Grey level of the plate point (CENTRE x, y) in an image of ``cam``."""
    u, v, _ = cam.project(np.array([[CENTRE[0], y, 0.0]]))[0]
    return float(gray[round(v), round(u)])


def test_dough_casts_a_soft_shadow_away_from_the_light() -> None:
    field = box_field(0.018)
    sheet = float(np.mean(CameraParams().sheet_bgr))
    for shadows in (True, False):
        cam = camera(enable_noise=False, light_dir=[0.0, -0.5, 1.0], cast_shadows=shadows)
        gray = cam.render(field, GREEN, None)[0].astype(float).mean(axis=2)
        behind = gray_at(cam, gray, CENTRE[1] + 0.0225)  # 2.5 mm past the +y wall
        lit_side = gray_at(cam, gray, CENTRE[1] - 0.0225)  # the light comes from -y
        assert lit_side == pytest.approx(sheet, abs=1.0)
        if shadows:
            assert behind < 0.85 * sheet
            near = gray_at(cam, gray, CENTRE[1] + 0.0215)
            assert near < gray_at(cam, gray, CENTRE[1] + 0.0275) < sheet - 1  # soft edge
        else:  # only the ground cell at the wall is tilted (height-field normals)
            assert behind == pytest.approx(sheet, abs=3.0)


def test_same_seed_gives_identical_frames() -> None:
    field, outline = dome_field(), circle(0.0508)
    pin = pin_pose(pose_for(0.057, 0.0, 0.158, 0.0))
    a = camera(seed=11).render(field, GREEN, outline, pin)
    b = camera(seed=11).render(field, GREEN, outline, pin)
    c = camera(seed=12).render(field, GREEN, outline, pin)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0]) and not np.array_equal(a[1], c[1])


def test_depth_noise_follows_intels_d435_model() -> None:
    cam = camera(dropout_fraction=0.0, disparity_sigma_px=0.08)  # Intel's nominal
    _, depth = cam.render(empty_field(), GREEN, None)
    values = depth[depth > 0].astype(float)
    # sigma_Z = Z^2 sigma_d / (f_d B) = 0.36 * 0.08 / (337 * 0.05) = 1.71 mm (+ quantisation)
    assert 1.5 < values.std() < 2.0
    assert np.all(depth > 0)
    # the noise lives on the coarser depth-imager grid: neighbours often agree
    same = np.mean(depth[:, 1:] == depth[:, :-1])
    assert same > 0.4


def test_correlated_noise_keeps_its_sigma() -> None:
    cam = camera(dropout_fraction=0.0, disparity_sigma_px=0.08, noise_corr_px=2.0)
    _, depth = cam.render(empty_field(), GREEN, None)
    assert 1.4 < depth.astype(float).std() < 2.1


def test_dropouts_cover_about_the_configured_fraction() -> None:
    cam = camera(**{**QUIET, "dropout_fraction": 0.01}, stereo_shadow=False)
    _, depth = cam.render(empty_field(), GREEN, None)
    assert 0.004 < np.mean(depth == 0) < 0.02


def test_stereo_shadow_left_of_a_raised_edge() -> None:
    cam = camera(**QUIET)
    _, depth = cam.render(box_field(0.02), GREEN, None)
    corner = cam.project(np.array([[CENTRE[0], CENTRE[1] + 0.02, 0.02]]))[0]  # +y edge: left
    v = round(corner[1])
    row = depth[v]
    holes = np.flatnonzero(row == 0)
    # 20 mm at 0.6 m: disparity jump fx B (1/0.58 - 1/0.6) = 1.75 px
    assert 1 <= holes.size <= 2
    assert holes.max() < corner[0] and row[holes.max() + 1] == 580
    assert np.all(row[round(corner[0]) + 45 :] > 0)  # nothing right of the box


def test_flying_pixels_only_at_depth_jumps() -> None:
    quiet = camera(**QUIET, stereo_shadow=False)
    cam = camera(**{**QUIET, "flying_fraction": 1.0}, stereo_shadow=False)
    _, ideal = quiet.render(box_field(0.02), GREEN, None)
    _, flying = cam.render(box_field(0.02), GREEN, None)
    changed = flying != ideal
    assert changed.sum() > 100
    assert np.all((flying[changed] >= 580) & (flying[changed] <= 600))
    jump = cv2.dilate(ideal, np.ones((3, 3))) - cv2.erode(ideal, np.ones((3, 3))) > 4
    assert np.all(jump[changed])


def test_pin_is_drawn_in_depth_and_colour() -> None:
    cam = camera(enable_noise=False)
    pin = pin_pose(pose_for(0.12, 0.0, 0.06, 0.0))
    color, depth = cam.render(empty_field(), GREEN, None, pin)
    top = cam.project(np.array([[0.12, 0.0, 0.034]]))[0]
    u, v = round(top[0]), round(top[1])
    assert depth[v, u] == 600 - 34  # the pin's top, 2 R above the plate
    assert np.abs(color[v, u].astype(int) - cam.params.pin_bgr).max() <= 2
    # the pin lies across its heading: long along u (base y), short along v
    rows, cols = np.nonzero(depth < 590)
    assert np.ptp(cols) == pytest.approx(61, abs=4) and np.ptp(rows) == pytest.approx(35, abs=3)


def test_default_mount_orientation_matches_the_rig() -> None:
    cam = camera(enable_noise=False)
    centre = cam.project(np.array([[CENTRE[0], CENTRE[1], 0.0]]))[0]
    assert centre[:2] == pytest.approx((320.0, 240.0))
    plus_y = cam.project(np.array([[CENTRE[0], CENTRE[1] + 0.01, 0.0]]))[0]
    plus_x = cam.project(np.array([[CENTRE[0] + 0.01, CENTRE[1], 0.0]]))[0]
    assert plus_y[0] < centre[0] - 10 and plus_x[1] < centre[1] - 10  # u ~ -y, v ~ -x


def test_roll_and_tilt_reproduce_the_real_hand_eye_rotation() -> None:
    # the original rig's cloud -> base rotation (reference README)
    real = np.array(
        [
            [0.08870469, -0.9955393, -0.03213995],
            [-0.99605734, -0.08862224, -0.0039837],
            [0.00111761, 0.03236661, -0.99947544],
        ]
    )
    pose = mount_extrinsic(CameraParams(roll_deg=-5.1, tilt_deg=1.85))
    relative = pose[:3, :3].T @ real
    angle = math.degrees(math.acos((np.trace(relative) - 1) / 2))
    assert angle < 0.3
    assert pose[2, 3] == pytest.approx(0.60)


def test_explicit_extrinsic_and_bad_parameters() -> None:
    pose = np.eye(4)
    pose[:3, :3] = np.diag([1.0, -1.0, -1.0])
    pose[:3, 3] = (0.17, 0.0, 0.55)
    cam = camera(enable_noise=False, extrinsic=pose.ravel().tolist())
    _, depth = cam.render(empty_field(), GREEN, None)
    assert np.all(depth == 550)
    with pytest.raises(ConfigError, match="16 numbers"):
        camera(extrinsic=[1.0, 0.0])
    with pytest.raises(ConfigError, match="rigid"):
        camera(extrinsic=(2 * pose).ravel().tolist())
    upward = pose.copy()
    upward[:3, :3] = np.eye(3)
    with pytest.raises(ConfigError, match="look down"):
        camera(extrinsic=upward.ravel().tolist())
    with pytest.raises(RenderError, match="N x 2"):
        camera().render(empty_field(), GREEN, np.zeros((4, 3)))
    with pytest.raises(RenderError, match="albedo"):
        camera().render(empty_field(), (300, 0, 0), None)
    bad = empty_field()
    bad.h[3, 3] = np.nan
    with pytest.raises(RenderError, match="finite"):
        camera().render(bad, GREEN, None)


def top_noise_mm(cloud: np.ndarray) -> float:
    """Std (mm) of a blob's top surface about a quadratic fit, within 15 mm of its
    centre: the depth noise a cloud carries (points in any metric frame)."""
    centre = cloud[:, :2].mean(axis=0)
    core = cloud[np.linalg.norm(cloud[:, :2] - centre, axis=1) < 0.015]
    x, y = core[:, 0] - centre[0], core[:, 1] - centre[1]
    basis = np.column_stack([np.ones_like(x), x, y, x * x, y * y, x * y])
    fit = np.linalg.lstsq(basis, core[:, 2], rcond=None)[0]
    return float((core[:, 2] - basis @ fit).std() * 1000)


def test_default_depth_noise_matches_the_real_captures() -> None:
    captures = sorted((REFERENCE / "captures/dough-colors").glob("pc-*.npy"))
    if not captures:
        pytest.skip("reference captures not available (../shared)")
    real = [top_noise_mm(np.load(path)) for path in captures]
    field = empty_field()
    xx, yy = field.xy()
    r = np.hypot(xx - CENTRE[0], yy - CENTRE[1])
    field.h = np.where(r < 0.028, 0.017 * np.sqrt(np.clip(1 - (r / 0.028) ** 4, 0, None)), 0.0)
    simulated = []
    for seed in range(3):
        cam = camera(seed=seed, dropout_fraction=0.0)
        _, depth = cam.render(field, GREEN, None)
        pts = deproject(cam, depth.astype(np.float64))
        dough = pts[(depth > 0) & (pts[..., 2] > 0.003)]
        simulated.append(top_noise_mm(dough))
    # the real top surfaces carry 0.35-0.51 mm: far below Intel's nominal 1.7 mm
    assert min(real) - 0.05 < min(simulated) and max(simulated) < max(real) + 0.05
    assert min(real) > 0.3 and max(real) < 0.6


def test_perception_reads_simulated_frames() -> None:
    cam = camera(seed=5)
    target = CircleTargetParams(diameter_in=4.0)
    field = box_field(0.016, half=0.02)
    color, depth = cam.render(field, GREEN, design_outline(target))
    frame = Frame(0, 0.0, color, depth, cam.intrinsics, cam.camera_to_base)
    rig, params = PinholeRig(), PerceptionParams()
    found = find_circle(frame, rig, target, params)
    assert found.params["diameter_m"] == pytest.approx(4.0 * 0.0254, rel=0.03)
    perception = Perception(rig, params)
    obs = perception.observe(frame)
    assert obs.n_fragments == 1
    # the box top (16 mm up) is seen in perspective: 600 / 584 larger on the plate
    top_area = 0.04**2 * (600 / 584) ** 2
    assert obs.fragment_areas_m2[0] == pytest.approx(top_area, rel=0.05)
    assert perception.evaluate(obs, found).max_height == pytest.approx(0.016, abs=0.001)
