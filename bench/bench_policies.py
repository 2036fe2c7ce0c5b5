"""Median time per call of each planning policy on a realistic observation, one core.

Run: ``.venv/bin/python bench/bench_policies.py [--repeats N]``. The observation is a
reference capture of the original rig (about 2000 points, read from ../shared when
present) or else a synthetic noisy dome of 2000 points; its outline has 300 vertices
and the target is T4.0 at the rig's target centre.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from functools import partial  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from dough_framework.dcd import dcd  # noqa: E402
from dough_framework.geometry import circle_polygon, fill_polygon  # noqa: E402
from dough_framework.plugin_manager import build_plugin_manager  # noqa: E402
from dough_framework.types import Observation, Target  # noqa: E402

CENTER = np.array([0.172, 0.006])
CAPTURE = (
    Path(__file__).resolve().parents[1].parent
    / "shared/reference/robotic-dough-shaping/captures/dough-colors/pc-green1.npy"
)
CAMERA_TO_BASE = np.array(
    [
        [0.08870469, -0.9955393, -0.03213995, 0.175572],
        [-0.99605734, -0.08862224, -0.0039837, 0.0246511],
        [0.00111761, 0.03236661, -0.99947544, 0.595534 + 0.005468627771547538],
    ]
)


def polar_outline(xy: np.ndarray, n: int = 300) -> np.ndarray:
    """A star-shaped outline of ``n`` vertices: the farthest point per angular bin."""
    c = xy.mean(axis=0)
    d = xy - c
    ang = np.arctan2(d[:, 1], d[:, 0])
    bins = ((ang + np.pi) / (2 * np.pi) * n).astype(int) % n
    radius = np.zeros(n)
    np.maximum.at(radius, bins, np.hypot(d[:, 0], d[:, 1]))
    filled = radius > 0
    centres = -np.pi + (np.arange(n) + 0.5) * 2 * np.pi / n
    radius = np.interp(centres, centres[filled], radius[filled], period=2 * np.pi)
    return c + (radius + 0.00075)[:, None] * np.column_stack([np.cos(centres), np.sin(centres)])


def observation(rng: np.random.Generator) -> tuple[str, Observation]:
    if CAPTURE.is_file():
        cloud = (
            np.load(CAPTURE, allow_pickle=False) @ CAMERA_TO_BASE[:, :3].T + CAMERA_TO_BASE[:, 3]
        )
        # put the blob off-centre inside the target, as early in a run
        cloud[:, :2] += CENTER + [0.012, 0.0] - cloud[:, :2].mean(axis=0)
        source = f"reference capture {CAPTURE.name}"
    else:
        xy = CENTER + [0.012, 0.0] + rng.uniform(-1, 1, size=(6000, 2)) * [0.038, 0.034]
        rho2 = ((xy - CENTER - [0.012, 0.0]) ** 2 / [0.038**2, 0.034**2]).sum(axis=1)
        xy = xy[rho2 < 1][:2000]
        z = 0.018 * (1 - rho2[rho2 < 1][:2000]) + rng.normal(0, 0.0005, len(xy))
        cloud = np.column_stack([xy, z])
        source = "synthetic dome"
    outline = polar_outline(cloud[:, :2])
    obs = Observation(
        frame_index=0,
        stamp=0.0,
        mask=np.zeros((2, 2), dtype=bool),
        labels=np.zeros((2, 2), dtype=np.int32),
        n_fragments=1,
        outline=outline,
        cloud=cloud,
    )
    return f"{source}: {len(cloud)} points, outline {len(outline)} vertices", obs


def median_ms(call: Callable[[], Any], repeats: int) -> float:
    call()  # warm caches (the DCD target disc is built once per target)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        call()
        times.append(time.perf_counter() - t0)
    return 1000.0 * statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    args = parser.parse_args()
    pm = build_plugin_manager()
    ctx = pm.context({}, 0, Path("."))
    what, obs = observation(np.random.default_rng(0))
    target = Target(name="T4.0", outline=circle_polygon(CENTER, 0.0508, 256), center=CENTER)
    spill = Observation(**{**obs.__dict__, "outline": obs.outline + [0.03, 0.0]})
    print(f"observation: {what}; target T4.0 (256 vertices); median of {args.repeats} calls")

    def create(kind: str, name: str, **values: Any) -> Any:
        return pm.registry(kind).create(name, ctx, values)

    def press(h: float) -> float:
        return 0.06 - 0.4 * h

    calls: list[tuple[str, Callable[[], Any]]] = []
    for name in ("centroid_2d", "centroid_3d", "highest_point", "dcd"):
        calls.append((f"start_point={name}", partial(create("start_points", name), obs, target)))
    start = create("start_points", "highest_point")(obs, target)
    for name in ("target", "current"):
        policy = create("end_points", name, n_rays=72)
        calls.append((f"end_point={name} (72 rays)", partial(policy, obs, target, start)))
    for name in ("forward", "side"):
        policy = create("shrink", name)
        calls.append((f"shrink={name} (fires)", partial(policy, spill, target, press)))
        calls.append((f"shrink={name} (idle)", partial(policy, obs, target, press)))
    disc = fill_polygon(target.outline, 0.0015)
    disc3 = np.column_stack([disc, np.zeros(len(disc))])
    calls.append(
        (
            f"dcd loss + gradient ({len(obs.cloud)} vs {len(disc)} points)",
            partial(dcd, obs.cloud, disc3, 1000.0, scale=0.0508),
        )
    )
    rows = [(label, median_ms(call, args.repeats)) for label, call in calls]
    width = max(len(r[0]) for r in rows)
    for label, ms in rows:
        print(f"  {label:<{width}}  {ms:8.3f} ms")


if __name__ == "__main__":
    main()
