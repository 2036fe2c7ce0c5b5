"""A calibration board held by the simulated arm, drawn into the simulated frames.

The board's printed texture is mapped onto its plane by the homography of the camera
(supersampled 4 x 4 per pixel, so its edges are anti-aliased like a real lens's) and
shaded like the sheet; its depth is the z-depth of the board plane along every
pixel's ray. It is drawn before the lens blur and the sensor noise, so both apply to
it as to the rest of the frame.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from dough_framework.rig_calibration.board import BoardSpec
from dough_framework.sim.camera import Float32Array, SimCamera
from dough_framework.types import FloatArray, UInt8Array

#: Sub-pixels per pixel (per axis) of the board's coverage and texture.
_SUPERSAMPLE = 4
#: Grey levels of the printed black and white under the flat light.
_INK, _PAPER = 25.0, 235.0

Box = tuple[int, int, int, int]


class HeldBoard:
    """The board ``spec`` on the end effector, its frame at ``ee_to_board`` (4x4)."""

    def __init__(self, spec: BoardSpec, ee_to_board: FloatArray) -> None:
        self.spec = spec
        self.ee_to_board = np.asarray(ee_to_board, dtype=np.float64)
        self._texture: tuple[float, Float32Array, float] | None = None

    def draw(
        self, camera: SimCamera, ee_pose: FloatArray, depth: Float32Array, color: UInt8Array
    ) -> Box | None:
        """Draw the board held at ``ee_pose`` into ``depth`` (m) and ``color`` where it
        is nearer than what is there; returns the image box it touched."""
        k = camera.intrinsics
        to_cam = np.linalg.inv(camera.camera_to_base) @ ee_pose @ self.ee_to_board
        m = self.spec.margin_m
        w, h = self.spec.size_m
        outline = np.array([[-m, -m, 0.0], [w + m, -m, 0.0], [w + m, h + m, 0.0], [-m, h + m, 0.0]])
        cam = outline @ to_cam[:3, :3].T + to_cam[:3, 3]
        if np.any(cam[:, 2] <= 0):
            return None
        u = k.fx * cam[:, 0] / cam[:, 2] + k.cx
        v = k.fy * cam[:, 1] / cam[:, 2] + k.cy
        u0, u1 = max(math.floor(u.min()) - 1, 0), min(math.ceil(u.max()) + 2, k.width)
        v0, v1 = max(math.floor(v.min()) - 1, 0), min(math.ceil(v.max()) + 2, k.height)
        if u0 >= u1 or v0 >= v1:
            return None
        ppm, texture, origin = self._texture_for(k.fx / float(cam[:, 2].min()))
        s = _SUPERSAMPLE
        # texture -> board (m) -> image pixel -> sub-pixel of the window
        tex_to_board = np.array(
            [[1 / ppm, 0, -origin / ppm], [0, 1 / ppm, -origin / ppm], [0, 0, 1]]
        )
        board_to_image = k.as_matrix() @ to_cam[:3][:, [0, 1, 3]]
        image_to_window = np.array(
            [[s, 0, s * (0.5 - u0) - 0.5], [0, s, s * (0.5 - v0) - 0.5], [0, 0, 1]]
        )
        warp = image_to_window @ board_to_image @ tex_to_board
        size = (s * (u1 - u0), s * (v1 - v0))
        fine = cv2.warpPerspective(texture, warp, size, flags=cv2.INTER_LINEAR)
        cover = cv2.warpPerspective(np.ones_like(texture), warp, size, flags=cv2.INTER_LINEAR)
        grey = cv2.resize(fine, (u1 - u0, v1 - v0), interpolation=cv2.INTER_AREA)
        alpha = cv2.resize(cover, (u1 - u0, v1 - v0), interpolation=cv2.INTER_AREA)

        normal, point = to_cam[:3, 2], to_cam[:3, 3]
        uu, vv = np.meshgrid(np.arange(u0, u1), np.arange(v0, v1))
        facing = normal[0] * (uu - k.cx) / k.fx + normal[1] * (vv - k.cy) / k.fy + normal[2]
        with np.errstate(divide="ignore", invalid="ignore"):
            z = float(normal @ point) / facing
        win = np.s_[v0:v1, u0:u1]
        front = (alpha > 0.5) & (z > 0) & (z < depth[win])
        depth[win] = np.where(front, z, depth[win]).astype(np.float32)
        a = np.where((z > 0) & (z < depth[win] + 1e-6), alpha, 0.0)[..., None]
        shade = self._shade(camera, ee_pose)
        board = (_INK + (_PAPER - _INK) * grey / 255.0)[..., None] * shade
        mixed = color[win].astype(np.float32) * (1.0 - a) + board * a
        color[win] = np.clip(np.rint(mixed), 0, 255).astype(np.uint8)
        return v0, v1, u0, u1

    def _texture_for(self, px_per_m: float) -> tuple[float, Float32Array, float]:
        """The board texture at about one texel per sub-pixel (cached per octave)."""
        wanted = 2.0 ** math.ceil(math.log2(px_per_m * _SUPERSAMPLE))
        if self._texture is None or self._texture[0] != wanted:
            image, origin = self.spec.texture(wanted)
            self._texture = (wanted, image.astype(np.float32), origin)
        return self._texture

    def _shade(self, camera: SimCamera, ee_pose: FloatArray) -> float:
        """Lambertian shade of the board face relative to the flat sheet."""
        p = camera.params
        light = np.asarray(p.light_dir, dtype=np.float64)
        light /= np.linalg.norm(light)
        face = -(ee_pose @ self.ee_to_board)[:3, 2]  # the printed side faces -z
        lit = p.ambient + (1.0 - p.ambient) * max(float(face @ light), 0.0)
        flat = p.ambient + (1.0 - p.ambient) * float(light[2])
        return lit / flat
