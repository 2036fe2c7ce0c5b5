"""sensor=realsense through the real librealsense SDK, without a camera: frames are
injected through ``rs.software_device`` (a fake D435 with a depth and a colour sensor)
and through a recording made that way."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dough_framework.errors import ConfigError, HardwareError

rs = pytest.importorskip("pyrealsense2")
from dough_framework.plugins.sensors.realsense import (  # noqa: E402
    RealsenseParams,
    extrinsic_from,
    open_camera,
)

DEPTH_MM = 600  # the plate, 0.6 m below the camera
BUMP_MM = 580  # the dough, 20 mm high
W, H = 64, 48  # depth; colour is twice that


def _intrinsics(width: int, height: int, f: float) -> Any:
    k = rs.intrinsics()
    k.width, k.height, k.fx, k.fy = width, height, f, f
    k.ppx, k.ppy = width / 2.0, height / 2.0
    k.model = rs.distortion.none
    k.coeffs = [0.0] * 5
    return k


class FakeD435:
    """A software device shaped like a D435: depth (Z16) and colour (BGR8) sensors with
    intrinsics, depth units and the depth->colour extrinsic, fed by a daemon thread."""

    def __init__(self, hole: bool = False) -> None:
        self.device = rs.software_device()
        self.device.register_info(rs.camera_info.name, "fake D435")
        self.device.register_info(rs.camera_info.serial_number, "0000")
        self.depth_sensor = self.device.add_sensor("Stereo Module")
        self.color_sensor = self.device.add_sensor("RGB Camera")
        depth = rs.video_stream()
        depth.type, depth.index, depth.uid = rs.stream.depth, 0, 0
        depth.width, depth.height, depth.fps, depth.bpp = W, H, 30, 2
        depth.fmt, depth.intrinsics = rs.format.z16, _intrinsics(W, H, 60.0)
        color = rs.video_stream()
        color.type, color.index, color.uid = rs.stream.color, 0, 1
        color.width, color.height, color.fps, color.bpp = 2 * W, 2 * H, 30, 3
        color.fmt, color.intrinsics = rs.format.bgr8, _intrinsics(2 * W, 2 * H, 120.0)
        self.depth_profile = self.depth_sensor.add_video_stream(depth).as_video_stream_profile()
        self.color_profile = self.color_sensor.add_video_stream(color).as_video_stream_profile()
        self.depth_sensor.add_read_only_option(rs.option.depth_units, 0.001)
        identity = rs.extrinsics()
        identity.rotation = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        identity.translation = [0.0, 0.0, 0.0]
        self.depth_profile.register_extrinsics_to(self.color_profile, identity)
        self.device.create_matcher(rs.matchers.default)
        self.hole = hole
        self.sent = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def depth_image(self) -> np.ndarray:
        depth = np.full((H, W), DEPTH_MM, np.uint16)
        depth[20:28, 28:36] = BUMP_MM
        if self.hole:
            depth[5:9, 5:9] = 0  # no data, as behind a stereo shadow
        return depth

    def color_image(self, n: int) -> np.ndarray:
        color = np.full((2 * H, 2 * W, 3), 255, np.uint8)
        color[40:56, 56:72] = (40, 160, 40)  # green dough over the bump
        color[0, 0] = (n % 256, 0, 0)  # the frame number, to follow frames
        return color

    def inject(self, n: int) -> None:
        stamp = n * 1000.0 / 30.0
        for sensor, profile, pixels, bpp, width in (
            (self.depth_sensor, self.depth_profile, self.depth_image(), 2, W),
            (self.color_sensor, self.color_profile, self.color_image(n), 3, 2 * W),
        ):
            frame = rs.software_video_frame()
            frame.pixels, frame.bpp, frame.stride = pixels, bpp, bpp * width
            frame.timestamp, frame.frame_number = stamp, n
            frame.domain, frame.profile = rs.timestamp_domain.hardware_clock, profile
            sensor.on_video_frame(frame)
        self.sent = n + 1

    def start(self, rate_hz: float = 120.0) -> None:
        def feed() -> None:
            n = 0
            while not self._stop.wait(1.0 / rate_hz):
                self.inject(n)
                n += 1

        self._thread = threading.Thread(target=feed, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)


@pytest.fixture
def fake() -> Iterator[FakeD435]:
    camera = FakeD435()
    yield camera
    camera.stop()


def _params(**values: Any) -> RealsenseParams:
    base: dict[str, Any] = dict(
        width=2 * W, height=2 * H, depth_width=W, depth_height=H, fps=30, timeout_ms=2000
    )
    return RealsenseParams(**{**base, **values})


def _clock() -> float:
    return 12.5


def test_colour_and_aligned_depth_with_the_sdk_intrinsics(fake: FakeD435) -> None:
    camera = open_camera(
        _params(spatial=False, temporal=False, hole_filling=False, frames_per_capture=1),
        _clock,
        fake.device,
    )
    fake.start()
    try:
        frame = camera.capture()
        second = camera.capture()
    finally:
        camera.close()
    assert frame.color.shape == (2 * H, 2 * W, 3) and frame.color.dtype == np.uint8
    assert frame.depth is not None and frame.depth.shape == (2 * H, 2 * W)  # aligned to colour
    k = frame.intrinsics
    assert k is not None and (k.width, k.height, k.fx, k.cx) == (2 * W, 2 * H, 120.0, W)
    assert k.depth_scale == pytest.approx(0.001, rel=1e-6)
    # Same field of view and no offset: the bump lands under the dough in the colour image.
    assert np.all(frame.depth[42:54, 58:70] == BUMP_MM)
    assert np.all(frame.depth[80:, :] == DEPTH_MM)
    assert tuple(frame.color[45, 60]) == (40, 160, 40)
    assert frame.stamp == 12.5 and (frame.index, second.index) == (0, 1)
    assert second.color[0, 0, 0] != frame.color[0, 0, 0]  # a newer frame each time


def test_hole_filling_and_smoothing_filters(fake: FakeD435) -> None:
    fake.hole = True
    raw = open_camera(
        _params(spatial=False, temporal=False, hole_filling=False, frames_per_capture=1),
        _clock,
        fake.device,
    )
    fake.start()
    try:
        unfiltered = raw.capture().depth
    finally:
        raw.close()
    filtered_camera = open_camera(_params(), _clock, fake.device)  # spatial+temporal+holes
    try:
        filtered = filtered_camera.capture().depth
    finally:
        filtered_camera.close()
    assert unfiltered is not None and filtered is not None
    assert np.count_nonzero(unfiltered[10:18, 10:18] == 0) > 0  # the hole, aligned
    assert np.count_nonzero(filtered[10:18, 10:18] == 0) == 0  # filled
    assert abs(int(filtered[90, 120]) - DEPTH_MM) <= 1  # the plate stays where it is


def test_decimation_still_gives_depth_at_colour_resolution(fake: FakeD435) -> None:
    camera = open_camera(
        _params(decimation=2, spatial=False, temporal=False, frames_per_capture=2),
        _clock,
        fake.device,
    )
    fake.start()
    try:
        frame = camera.capture()
    finally:
        camera.close()
    assert frame.depth is not None and frame.depth.shape == (2 * H, 2 * W)
    valid = frame.depth[frame.depth > 0]
    assert valid.size > 0 and set(np.unique(valid)) <= {BUMP_MM, DEPTH_MM}


def test_no_frames_is_a_timeout_error(fake: FakeD435) -> None:
    camera = open_camera(_params(timeout_ms=300, frames_per_capture=1), _clock, fake.device)
    started = time.monotonic()
    try:
        with pytest.raises(HardwareError, match="no colour \\+ depth frames within 0.3 s"):
            camera.capture()
    finally:
        camera.close()
    assert time.monotonic() - started < 2.0


def test_a_resolution_the_device_lacks_is_named(fake: FakeD435) -> None:
    with pytest.raises(HardwareError, match="no color stream 640x480@30; it offers 128x96@30"):
        open_camera(_params(width=640, height=480), _clock, fake.device)


def test_record_and_play_back(fake: FakeD435, tmp_path: Path) -> None:
    bag = tmp_path / "session.db3"  # librealsense 2.59 writes ROS 2 bags only
    params = _params(spatial=False, temporal=False, hole_filling=False, frames_per_capture=1)
    recorder = open_camera(
        RealsenseParams(**{**params.__dict__, "bag_record": str(bag)}), _clock, fake.device
    )
    live = []
    try:
        for n in range(12):  # frame by frame, so nothing is dropped
            fake.inject(n)
            if n >= 2:
                live.append(recorder.capture())
    finally:
        recorder.close()
    assert bag.exists() and bag.stat().st_size > 0
    replay = {**params.__dict__, "bag_playback": str(bag), "timeout_ms": 500}
    player = open_camera(RealsenseParams(**replay), _clock)
    played = []
    try:
        with pytest.raises(HardwareError, match="no more frames"):
            while True:
                played.append(player.capture())
    finally:
        player.close()
    numbers = [int(f.color[0, 0, 0]) for f in played]
    # every recorded frame comes back, in order (frame 0 went before the streams synced)
    assert numbers[-len(live) :] == [int(f.color[0, 0, 0]) for f in live] == list(range(2, 12))
    first = played[-1]
    assert first.intrinsics == live[-1].intrinsics  # intrinsics and depth scale recorded
    assert first.depth is not None and live[-1].depth is not None
    assert np.array_equal(first.depth, live[-1].depth)
    assert np.array_equal(first.color[1:], live[-1].color[1:])


def test_a_missing_recording_or_camera_is_one_line(tmp_path: Path) -> None:
    with pytest.raises(HardwareError, match="cannot play .*nope.db3"):
        open_camera(_params(bag_playback=str(tmp_path / "nope.db3")), _clock)
    if len(rs.context().query_devices()) == 0:  # a machine without a camera
        with pytest.raises(HardwareError, match="no RealSense camera found: plug the D435i"):
            open_camera(_params(), _clock)
    with pytest.raises(ConfigError, match="not both"):
        open_camera(_params(bag_playback="a.db3", bag_record="b.db3"), _clock)


def test_camera_to_base_comes_from_the_config(fake: FakeD435) -> None:
    hand_eye = [  # the original rig's cloud -> base transform (reference README)
        [0.08870469, -0.9955393, -0.03213995, 0.175572],
        [-0.99605734, -0.08862224, -0.0039837, 0.0246511],
        [0.00111761, 0.03236661, -0.99947544, 0.595534],
        [0.0, 0.0, 0.0, 1.0],
    ]
    flat = [v for row in hand_eye for v in row]
    camera = open_camera(_params(camera_to_base=flat, frames_per_capture=1), _clock, fake.device)
    fake.start()
    try:
        frame = camera.capture()
    finally:
        camera.close()
    assert frame.camera_to_base is not None
    assert np.allclose(frame.camera_to_base, hand_eye)
    with pytest.raises(ConfigError, match="16 numbers"):
        extrinsic_from([1.0, 2.0])
    with pytest.raises(ConfigError, match="not a rigid transform"):
        extrinsic_from([2.0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1])
