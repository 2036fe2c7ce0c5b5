"""Median time per frame of the simulated RGB-D camera at 640 x 480, one core.

Run: ``.venv/bin/python bench/bench_camera.py [--repeats N] [--baseline REV]``. The
scene is the logs' start (a 28 mm radius, 18 mm high moulded cylinder with a rounded edge, lightly
wobbled) on a 0.26 m grid, the T4.0 outline and the pin at the ready pose; each case
reports the median and the 90th percentile, then a profile of the default case says
where the time goes (own time of the camera's functions and of the numpy/OpenCV calls).
``--baseline REV`` first renders the default case with REV's camera and this tree's in
turns in this process (CPU time; the frames compared bit for bit).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import cProfile  # noqa: E402
import pstats  # noqa: E402
import statistics  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from bench_frame import import_baseline  # noqa: E402

from dough_framework.geometry import circle_polygon  # noqa: E402
from dough_framework.robot.arm import MotionTiming, pin_pose, ready_pose  # noqa: E402
from dough_framework.sim.camera import CameraParams, SimCamera  # noqa: E402
from dough_framework.sim.heightfield import HeightField  # noqa: E402

CENTER = (0.172, 0.006)
GREEN = (48, 76, 13)


def start_blob(cell: float, size: float = 0.26) -> HeightField:
    """The logs' starting blob: rounded cylinder, 28 mm radius, 18 mm high."""
    n = round(size / cell)
    field = HeightField(np.zeros((n, n)), cell, (CENTER[0] - size / 2, CENTER[1] - size / 2))
    xx, yy = field.xy()
    r = np.hypot(xx - CENTER[0], yy - CENTER[1])
    angle = np.arctan2(yy - CENTER[1], xx - CENTER[0])
    radius = 0.028 + 0.0006 * np.cos(3 * angle)
    edge, height = 0.004, 0.018
    inner = radius - edge
    rim = np.sqrt(np.clip(edge**2 - (r - inner) ** 2, 0.0, None))
    field.h = np.where(r <= inner, height, np.where(r < radius, height - edge + rim, 0.0))
    return field


def time_frames(
    cam: SimCamera, args: tuple[object, ...], repeats: int
) -> tuple[list[float], list[float]]:
    """Wall-clock and CPU milliseconds of each frame (CPU time is the steadier number
    on a shared machine)."""
    cam.render(*args)  # type: ignore[arg-type]  # warm the outline cache
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        cam.render(*args)  # type: ignore[arg-type]
        wall.append((time.perf_counter() - t0) * 1e3)
        cpu.append((time.process_time() - c0) * 1e3)
    return wall, cpu


def against(rev: str, scene: tuple[object, ...], repeats: int) -> None:
    """CPU time of REV's camera and this tree's on the default case, in turns."""
    with tempfile.TemporaryDirectory() as tmp:
        modules = ["camera", "camera_params", "heightfield", "sensor_noise"]
        old = import_baseline(rev, Path(tmp), "dough_framework.sim", modules)["camera"]
    cams = {
        "now": SimCamera(CameraParams(), np.random.default_rng(0)),
        "baseline": old.SimCamera(old.CameraParams(), np.random.default_rng(0)),
    }
    cpu: dict[str, list[float]] = {k: [] for k in cams}
    same = True
    for k in range(repeats):
        frames = {}
        for label in list(cams) if k % 2 == 0 else list(cams)[::-1]:
            t0 = time.process_time()
            frames[label] = cams[label].render(*scene)
            cpu[label].append((time.process_time() - t0) * 1e3)
        same &= all(np.array_equal(a, b) for a, b in zip(*frames.values(), strict=True))
    now, before = (statistics.median(cpu[k]) for k in cams)
    print(
        f"default case in turns with {rev}: CPU {now:.2f} ms now, {before:.2f} ms before "
        f"({now / before:.3f}x), {repeats} frames each, {'bit-identical' if same else 'DIFFERENT'}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=100)
    parser.add_argument("--baseline", help="an earlier revision to compare the camera with")
    args = parser.parse_args()
    repeats = args.repeats
    cv2.setNumThreads(1)
    outline = circle_polygon(CENTER, 0.0508)
    pin = pin_pose(ready_pose(MotionTiming()))
    if args.baseline:
        against(args.baseline, (start_blob(0.001), GREEN, outline, pin), repeats)
    cases = [
        ("default (noise, 1 mm grid, pin)", CameraParams(), start_blob(0.001), pin),
        ("no pin", CameraParams(), start_blob(0.001), None),
        ("0.5 mm grid", CameraParams(), start_blob(0.0005), pin),
        ("noise off", CameraParams(enable_noise=False), start_blob(0.001), pin),
        ("empty plate", CameraParams(), HeightField(np.zeros((260, 260)), 0.001, (0, 0)), None),
    ]
    print(f"{'case':34s} {'median ms':>10s} {'p90 ms':>8s} {'CPU ms':>8s}")
    for label, params, field, pin_here in cases:
        cam = SimCamera(params, np.random.default_rng(0))
        wall, cpu = time_frames(cam, (field, GREEN, outline, pin_here), repeats)
        p90 = float(np.percentile(wall, 90))
        print(f"{label:34s} {statistics.median(wall):10.2f} {p90:8.2f} {statistics.mean(cpu):8.2f}")

    cam = SimCamera(CameraParams(), np.random.default_rng(0))
    field = start_blob(0.001)
    cam.render(field, GREEN, outline, pin)
    profile = cProfile.Profile()
    profile.enable()
    for _ in range(repeats):
        cam.render(field, GREEN, outline, pin)
    profile.disable()
    stats = pstats.Stats(profile)
    rows = []
    for (path, _line, name), (_cc, _nc, tottime, _ct, _callers) in stats.stats.items():  # type: ignore[attr-defined]
        where = os.path.basename(path) if path.startswith("/") else "builtin"
        rows.append((tottime / repeats * 1e3, f"{where}:{name}"))
    print("\nwhere the time goes (own time per frame, default case):")
    for ms, name in sorted(rows, reverse=True)[:14]:
        print(f"  {ms:6.2f} ms  {name}")


if __name__ == "__main__":
    main()
