"""Synthetic RGB-D frames with known ground truth, for tests and benches.

A pinhole camera looks straight down at the plate; the sheet is white with a printed
black circle; dough pieces are flat-topped cylinders of a given colour. Depth is the
exact ray cast (uint16 millimetres). This is a fixture generator, not the simulator:
the simulated rig renders its height field with ``dough_framework.sim``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from dough_framework.perception.rig import TARGET_CENTER_M
from dough_framework.types import CameraIntrinsics, FloatArray, Frame

SHEET_BGR = (208, 212, 214)
INK_BGR = (35, 35, 38)


@dataclass(frozen=True)
class Blob:
    """A cylinder of dough: centre (base xy, m), radius and height (m), BGR colour."""

    center: tuple[float, float]
    radius: float
    height: float
    bgr: tuple[int, int, int]


@dataclass
class Scene:
    """What a synthetic frame shows and how the camera sees it."""

    blobs: list[Blob] = field(default_factory=list)
    target_center: tuple[float, float] = TARGET_CENTER_M
    target_radius: float = 0.0508
    line_width: float = 0.001
    camera_height: float = 0.6
    roll_deg: float = 0.0
    shadow: float = 0.0  # darkening of the sheet on one side of the blobs (0..1)
    noise: float = 0.0  # colour noise sigma (grey levels)
    intrinsics: CameraIntrinsics = field(
        default_factory=lambda: CameraIntrinsics(640, 480, 610.0, 610.0, 320.0, 240.0)
    )


def camera_to_base(scene: Scene) -> FloatArray:
    """Camera above the target centre looking down; image u along base -y, v along -x
    (as on the original rig), turned by ``roll_deg`` about the optical axis."""
    a = math.radians(scene.roll_deg)
    roll = np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])
    down = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    m = np.eye(4)
    m[:3, :3] = down @ roll
    m[:3, 3] = [scene.target_center[0], scene.target_center[1], scene.camera_height]
    return m


def render(scene: Scene, index: int = 0, rng: np.random.Generator | None = None) -> Frame:
    """An RGB-D frame of ``scene`` (colour noise from ``rng`` when ``scene.noise``)."""
    k = scene.intrinsics
    ext = camera_to_base(scene)
    rot, t = ext[:3, :3], ext[:3, 3]
    u, v = np.meshgrid(np.arange(k.width, dtype=np.float64), np.arange(k.height))
    rays = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u)], axis=-1) @ rot.T
    hit_z = np.zeros(u.shape)  # height of the surface each ray meets
    color = np.empty((*u.shape, 3), dtype=np.float64)
    plate = t[:2] + (-t[2] / rays[..., 2])[..., None] * rays[..., :2]
    color[:] = SHEET_BGR
    dist = np.hypot(plate[..., 0] - scene.target_center[0], plate[..., 1] - scene.target_center[1])
    color[np.abs(dist - scene.target_radius) <= scene.line_width / 2] = INK_BGR
    for blob in scene.blobs:
        if scene.shadow > 0:
            d = np.hypot(plate[..., 0] - blob.center[0] - 0.01, plate[..., 1] - blob.center[1])
            color[d <= blob.radius] *= 1.0 - scene.shadow
    for blob in sorted(scene.blobs, key=lambda b: b.height):
        top = t[:2] + ((blob.height - t[2]) / rays[..., 2])[..., None] * rays[..., :2]
        on = np.hypot(top[..., 0] - blob.center[0], top[..., 1] - blob.center[1]) <= blob.radius
        on &= blob.height >= hit_z
        hit_z[on] = blob.height
        color[on] = blob.bgr
    if scene.noise > 0:
        gen = rng if rng is not None else np.random.default_rng(index)
        color += gen.normal(0.0, scene.noise, color.shape)
    depth_m = (t[2] - hit_z) / (-rays[..., 2]) * 1.0  # along the optical axis: ray z = 1
    depth = np.rint(depth_m / k.depth_scale).astype(np.uint16)
    return Frame(
        index=index,
        stamp=float(index),
        color=np.clip(np.rint(color), 0, 255).astype(np.uint8),
        depth=depth,
        intrinsics=k,
        camera_to_base=ext,
    )
