"""Sensor ``realsense``: an Intel RealSense D435(i) through pyrealsense2.

Colour (BGR8) and depth (Z16) at the configured resolution and rate, depth filtered
with the SDK's post-processing blocks in Intel's recommended order (decimation ->
disparity -> spatial -> temporal -> depth -> hole filling; decimation off by default
since aligning a decimated depth image to full-resolution colour leaves gaps), then
aligned to colour (``rs.align``). Intrinsics come from the colour stream profile and the
depth scale from the depth sensor. Each capture runs ``frames_per_capture`` consecutive
framesets through the filters (the temporal filter needs a few) and returns the last.

``bag_record`` records everything the camera streams; ``bag_playback`` replays such a
file instead of a live camera (frame by frame, not in real time). librealsense 2.59, what
pip installs today, writes ROS 2 bags (``.db3``) and refuses ``.bag``; older versions
write ROS 1 ``.bag`` files, which it still plays. ``camera_to_base`` is the hand-eye
result (16 numbers, row-major 4x4, camera optical frame -> robot base, metres).

pyrealsense2 is optional (``pip install 'dough-framework[realsense]'``): without it the
sensor is still registered and selecting it raises one clear :class:`HardwareError`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from dough_framework import hookimpl
from dough_framework.context import RunContext
from dough_framework.errors import ConfigError, HardwareError
from dough_framework.hardware.clock import monotonic_clock
from dough_framework.registry import Params
from dough_framework.types import CameraIntrinsics, FloatArray, Frame
from dough_framework.validation import bounded

INSTALL_HINT = "sensor=realsense needs pyrealsense2: pip install 'dough-framework[realsense]'"
#: pyrealsense2 once a camera opens (:func:`_load_sdk`): loading the plugins does not
#: import it (0.03 s).
rs: Any = None


def _load_sdk() -> None:
    """Import pyrealsense2 as :data:`rs`; without the optional extra, say how to add it."""
    global rs
    if rs is None:
        try:
            import pyrealsense2
        except ImportError as exc:
            raise HardwareError(f"{INSTALL_HINT} ({exc})") from None
        rs = pyrealsense2


@dataclass
class RealsenseParams(Params):
    """Streams, filters, recording/playback and the extrinsic of the RealSense camera.

    ``hole_filling_mode``: 0 fill from left, 1 farthest from around, 2 nearest from
    around (the SDK's modes). ``decimation`` 1 means off.
    """

    name: str = "realsense"
    serial: str | None = None
    width: int = bounded(640, ge=16, le=4096)
    height: int = bounded(480, ge=16, le=4096)
    depth_width: int = bounded(640, ge=16, le=4096)
    depth_height: int = bounded(480, ge=16, le=4096)
    fps: int = bounded(30, ge=1, le=300)
    timeout_ms: int = bounded(5000, ge=1)
    frames_per_capture: int = bounded(5, ge=1, le=1000)
    decimation: int = bounded(1, ge=1, le=8)
    spatial: bool = True
    spatial_alpha: float = bounded(0.5, ge=0.0, le=1.0)
    spatial_delta: float = bounded(20.0, ge=0.0)
    temporal: bool = True
    temporal_alpha: float = bounded(0.4, ge=0.0, le=1.0)
    temporal_delta: float = bounded(20.0, ge=0.0)
    hole_filling: bool = True
    hole_filling_mode: int = bounded(1, ge=0, le=2)
    bag_record: str | None = None
    bag_playback: str | None = None
    camera_to_base: list[float] | None = None


def extrinsic_from(values: list[float] | None) -> FloatArray | None:
    """The configured camera-to-base transform as a 4x4 matrix (checked to be rigid)."""
    if values is None:
        return None
    matrix = np.asarray(values, dtype=np.float64)
    if matrix.shape != (16,) or not np.all(np.isfinite(matrix)):
        raise ConfigError("realsense: camera_to_base must be 16 numbers (row-major 4x4)")
    matrix = matrix.reshape(4, 4)
    rotation = matrix[:3, :3]
    if not (
        np.allclose(matrix[3], (0.0, 0.0, 0.0, 1.0))
        and np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-3)
        and abs(np.linalg.det(rotation) - 1.0) < 1e-3
    ):
        raise ConfigError(
            "realsense: camera_to_base is not a rigid transform (rotation must be "
            "orthonormal, last row 0 0 0 1); paste the hand-eye result as printed"
        )
    return matrix


class RealsenseCamera:
    """Streams colour and depth from one RealSense device (live, software or playback).

    ``device`` is any ``rs.device``; with ``record_to`` its streams are recorded through
    ``rs.recorder``. ``strict`` profiles must match the configured size and rate (a
    playback device offers only what was recorded, so it is not strict).
    """

    def __init__(
        self,
        device: Any,
        params: RealsenseParams,
        clock: Callable[[], float],
        source: str,
        strict: bool = True,
        record_to: str | None = None,
    ) -> None:
        self.params = params
        self.source = source
        self._clock = clock
        self._index = 0
        self.camera_to_base = extrinsic_from(params.camera_to_base)
        if record_to is not None:
            try:
                device = rs.recorder(record_to, device)
            except RuntimeError as exc:
                raise HardwareError(f"RealSense: cannot record to {record_to}: {exc}") from None
        self._device = device
        depth_sensor, color_sensor = _find_sensors(device, source)
        depth_profile = _pick(
            depth_sensor,
            rs.stream.depth,
            (rs.format.z16,),
            params.depth_width,
            params.depth_height,
            params.fps,
            strict,
            source,
        )
        color_profile = _pick(
            color_sensor,
            rs.stream.color,
            (rs.format.bgr8, rs.format.rgb8),
            params.width,
            params.height,
            params.fps,
            strict,
            source,
        )
        self._rgb = color_profile.format() == rs.format.rgb8
        depth_scale = float(depth_sensor.get_option(rs.option.depth_units))
        k = color_profile.as_video_stream_profile().get_intrinsics()
        self.intrinsics = CameraIntrinsics(
            width=int(k.width),
            height=int(k.height),
            fx=float(k.fx),
            fy=float(k.fy),
            cx=float(k.ppx),
            cy=float(k.ppy),
            depth_scale=depth_scale,
        )
        self._filters = _filters(params)
        self._align = rs.align(rs.stream.color)
        self._syncer = rs.syncer(1)  # keeps the newest frameset: captures are fresh
        self._sensors = []
        try:
            for sensor, profile in ((depth_sensor, depth_profile), (color_sensor, color_profile)):
                sensor.open(profile)
                self._sensors.append(sensor)
                sensor.start(self._syncer)
        except RuntimeError as exc:
            self.close()
            raise HardwareError(f"RealSense {source}: cannot start the streams: {exc}") from None

    def capture(self) -> Frame:
        """The next aligned colour + depth frame (raises HardwareError on a timeout)."""
        filtered: Any = None
        for _ in range(self.params.frames_per_capture):
            filtered = self._next_frameset()
            for block in self._filters:
                filtered = block.process(filtered)
        aligned = self._align.process(filtered.as_frameset())
        depth = np.asanyarray(aligned.get_depth_frame().get_data()).copy()
        color = np.asanyarray(aligned.get_color_frame().get_data()).copy()
        if self._rgb:
            color = np.ascontiguousarray(color[..., ::-1])
        frame = Frame(
            index=self._index,
            stamp=self._clock(),
            color=color,
            depth=depth,
            intrinsics=self.intrinsics,
            camera_to_base=None if self.camera_to_base is None else self.camera_to_base.copy(),
        )
        self._index += 1
        return frame

    def _next_frameset(self) -> Any:
        """The next frameset holding both a depth and a colour frame."""
        timeout_s = self.params.timeout_ms / 1000.0
        deadline = time.monotonic() + timeout_s
        while True:
            left_ms = int((deadline - time.monotonic()) * 1000)
            try:
                if left_ms <= 0:
                    raise RuntimeError("Frame did not arrive in time")
                frames = self._syncer.wait_for_frames(left_ms)
            except RuntimeError:
                raise HardwareError(self._timeout_message(timeout_s)) from None
            if frames.get_depth_frame() and frames.get_color_frame():
                return frames

    def _timeout_message(self, timeout_s: float) -> str:
        if self._device.is_playback():
            return f"RealSense playback of {self.source}: the recording has no more frames"
        return (
            f"RealSense {self.source}: no colour + depth frames within {timeout_s:g} s; "
            "check the USB 3 cable and port (rs-enumerate-devices), or raise "
            "sensor.timeout_ms"
        )

    def close(self) -> None:
        """Stop the streams; a recording is complete once this returns."""
        for sensor in self._sensors:
            try:
                sensor.stop()
                sensor.close()
            except RuntimeError:
                pass
        self._sensors = []
        self._syncer = None
        self._align = None
        self._device = None


def _find_sensors(device: Any, source: str) -> tuple[Any, Any]:
    depth = color = None
    for sensor in device.query_sensors():
        profiles = sensor.get_stream_profiles()
        streams = {p.stream_type() for p in profiles}
        if depth is None and rs.stream.depth in streams:
            depth = sensor
        elif color is None and rs.stream.color in streams:
            color = sensor
    if depth is None or color is None:
        raise HardwareError(
            f"RealSense {source} has no {'depth' if depth is None else 'colour'} sensor; "
            "use a D400-series camera (D435i)"
        )
    return depth, color


def _pick(
    sensor: Any,
    stream: Any,
    formats: tuple[Any, ...],
    width: int,
    height: int,
    fps: int,
    strict: bool,
    source: str,
) -> Any:
    candidates = [
        p.as_video_stream_profile()
        for p in sensor.get_stream_profiles()
        if p.stream_type() == stream and p.format() in formats
    ]
    if not strict and candidates:
        return candidates[0]
    for fmt in formats:
        for p in candidates:
            if (p.width(), p.height(), p.fps(), p.format()) == (width, height, fps, fmt):
                return p
    offered = sorted({f"{p.width()}x{p.height()}@{p.fps()}" for p in candidates})
    raise HardwareError(
        f"RealSense {source}: no {stream.name} stream {width}x{height}@{fps}; it offers "
        f"{', '.join(offered[:8]) or 'none'}"
    )


def _filters(params: RealsenseParams) -> list[Any]:
    """The depth post-processing chain, in Intel's recommended order."""
    blocks: list[Any] = []
    if params.decimation > 1:
        decimation = rs.decimation_filter()
        decimation.set_option(rs.option.filter_magnitude, params.decimation)
        blocks.append(decimation)
    if params.spatial or params.temporal:
        blocks.append(rs.disparity_transform(True))
        if params.spatial:
            spatial = rs.spatial_filter()
            spatial.set_option(rs.option.filter_smooth_alpha, params.spatial_alpha)
            spatial.set_option(rs.option.filter_smooth_delta, params.spatial_delta)
            blocks.append(spatial)
        if params.temporal:
            temporal = rs.temporal_filter()
            temporal.set_option(rs.option.filter_smooth_alpha, params.temporal_alpha)
            temporal.set_option(rs.option.filter_smooth_delta, params.temporal_delta)
            blocks.append(temporal)
        blocks.append(rs.disparity_transform(False))
    if params.hole_filling:
        holes = rs.hole_filling_filter()
        holes.set_option(rs.option.holes_fill, params.hole_filling_mode)
        blocks.append(holes)
    return blocks


def open_camera(
    params: RealsenseParams, clock: Callable[[], float], device: Any = None
) -> RealsenseCamera:
    """The camera of ``params``: ``device`` when given (e.g. an ``rs.software_device``),
    else the playback of ``bag_playback``, else the live camera (``serial`` or the
    only one)."""
    _load_sdk()
    if params.bag_playback and params.bag_record:
        raise ConfigError("realsense: set bag_playback or bag_record, not both")
    if device is not None:
        return RealsenseCamera(device, params, clock, "software device", True, params.bag_record)
    context = rs.context()
    if params.bag_playback:
        try:
            playback = context.load_device(params.bag_playback)
        except RuntimeError as exc:
            raise HardwareError(
                f"RealSense: cannot play {params.bag_playback}: {exc}; check the path"
            ) from None
        playback.as_playback().set_real_time(False)
        return RealsenseCamera(playback, params, clock, params.bag_playback, strict=False)
    devices = list(context.query_devices())
    if params.serial:
        devices = [d for d in devices if d.get_info(rs.camera_info.serial_number) == params.serial]
    if not devices:
        wanted = f" with serial {params.serial}" if params.serial else ""
        raise HardwareError(
            f"no RealSense camera{wanted} found: plug the D435i into a USB 3 port, install "
            "the udev rules (docs/HARDWARE.md), or replay a file with sensor.bag_playback=FILE"
        )
    if len(devices) > 1 and not params.serial:
        serials = [d.get_info(rs.camera_info.serial_number) for d in devices]
        raise ConfigError(f"several RealSense cameras ({', '.join(serials)}): set sensor.serial")
    live = devices[0]
    name = f"{live.get_info(rs.camera_info.name)} {live.get_info(rs.camera_info.serial_number)}"
    return RealsenseCamera(live, params, clock, name, True, params.bag_record)


def make_realsense(params: RealsenseParams, ctx: RunContext) -> RealsenseCamera:
    """The RealSense camera (live or a recording), stamped on the run's hardware clock."""
    return open_camera(params, monotonic_clock(ctx))


@hookimpl
def dough_register_sensors(register: Any) -> None:
    register(
        "realsense",
        make_realsense,
        config=RealsenseParams,
        description="Intel RealSense D435(i): aligned colour + depth (pyrealsense2 extra)",
    )
