"""Per-frame cost of perception + evaluation at 640x480 on one core.

    .venv/bin/python bench/bench_perception.py [-n 200]

Prints the median over N repetitions of ``Perception.observe`` + ``evaluate`` and of
its stages (segmentation, raw cloud, voxel grid + outlier removal, metrics) for a
synthetic pinhole RGB-D frame (depth image) and, when ../shared is present, for a real
capture of the original rig (affine calibration, recorded cloud).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from dough_framework.perception.cloud import filter_cloud  # noqa: E402
from dough_framework.perception.params import PerceptionParams  # noqa: E402
from dough_framework.perception.pipeline import Perception  # noqa: E402
from dough_framework.perception.rig import AffineRig, PinholeRig, Rig  # noqa: E402
from dough_framework.perception.synthetic import Blob, Scene, render  # noqa: E402
from dough_framework.perception.targets import CircleTargetParams, find_circle  # noqa: E402
from dough_framework.types import Frame  # noqa: E402

CAPTURES = (
    Path(__file__).resolve().parents[1].parent
    / "shared/reference/robotic-dough-shaping/captures/dough-colors"
)


def median_ms(fn: Callable[[], object], n: int) -> float:
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)) * 1e3


def bench(label: str, rig: Rig, frame: Frame, target_frame: Frame, n: int) -> None:
    params = PerceptionParams()
    perception = Perception(rig, params)
    target = find_circle(target_frame, rig, CircleTargetParams(detect=False), params)
    obs = perception.observe(frame)
    perception.evaluate(obs, target)  # warm the target cache
    dough = cv2.dilate(obs.labels.astype(np.uint8), np.ones((9, 9), np.uint8)) > 0
    raw = rig.cloud_base(frame, dough)
    stages = {
        "segmentation": lambda: perception.segment(frame),
        "raw cloud": lambda: rig.cloud_base(frame, dough),
        "voxel+outlier": lambda: filter_cloud(raw, params),
        "metrics": lambda: perception.evaluate(obs, target),
    }
    total = median_ms(lambda: perception.evaluate(perception.observe(frame), target), n)
    print(f"\n{label}: {int(obs.mask.sum())} dough px, {len(raw)} raw -> {len(obs.cloud)} points")
    print(f"  {'observe + evaluate':<20s} {total:7.3f} ms")
    for name, fn in stages.items():
        print(f"  {name:<20s} {median_ms(fn, n):7.3f} ms")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("-n", type=int, default=200, help="repetitions (median)")
    args = parser.parse_args()
    cv2.setNumThreads(1)
    print(f"median of {args.n}, one thread (cv2, OpenMP, BLAS)")
    rng = np.random.default_rng(0)
    scene = Scene(blobs=[Blob((0.172, 0.006), 0.03, 0.018, (40, 120, 30))], noise=3.0)
    frame = render(scene, rng=rng)
    assert frame.depth is not None
    noise = rng.normal(0.0, 1.7, frame.depth.shape)  # ~1.7 mm at 0.6 m (D435)
    frame.depth = np.clip(np.rint(frame.depth + noise), 0, 65535).astype(np.uint16)
    bench("synthetic 640x480, pinhole, depth image", PinholeRig(), frame, frame, args.n)
    if CAPTURES.is_dir():
        real = Frame(
            1,
            0.0,
            np.asarray(cv2.imread(str(CAPTURES / "green1.png")), dtype=np.uint8),
            points_camera=np.load(CAPTURES / "pc-green1.npy"),
        )
        bench("real green1, original rig, recorded cloud", AffineRig(), real, real, args.n)


if __name__ == "__main__":
    main()
