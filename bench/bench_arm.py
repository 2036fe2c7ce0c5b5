"""Time per call of the simulated WidowX-250s: FK, IK and planning one roll, one core.

Run: ``.venv/bin/python bench/bench_arm.py [--strokes N]``. The strokes are seeded
random rolls around the target centre (S within 2 cm, 1-6 cm long, every direction,
one in five a Side-Shrink), pressed to z_ee = 0.052 like the original's
0.06 - 0.4 h_S. Also reports how many strokes had a segment stretched by the joint
velocity limit (and by how much), and how many ``speed_limit="raise"`` would refuse.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import math  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from dough_framework.robot.arm import (  # noqa: E402
    MotionTiming,
    Unreachable,
    WidowX250s,
    plan_stroke,
    pose_for,
)
from dough_framework.types import Stroke  # noqa: E402


def random_strokes(n: int, seed: int = 0) -> list[Stroke]:
    rng = np.random.default_rng(seed)
    strokes = []
    for k in range(n):
        s = np.array([0.172, 0.006]) + rng.normal(0.0, 0.02, 2)
        yaw = float(rng.uniform(-math.pi, math.pi))
        e = s + rng.uniform(0.01, 0.06) * np.array([math.cos(yaw), math.sin(yaw)])
        start, end = (float(s[0]), float(s[1]), 0.052), (float(e[0]), float(e[1]), 0.052)
        if k % 5 == 0:
            strokes.append(Stroke("shrink_side", start, end, yaw, pin_along_motion=True))
        else:
            strokes.append(Stroke("roll", start, end, yaw))
    return strokes


def per_call_ms(fn: object, calls: list[object]) -> float:
    times = []
    for arg in calls:
        t0 = time.perf_counter()
        fn(arg)  # type: ignore[operator]
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--strokes", type=int, default=300)
    n = parser.parse_args().strokes
    arm = WidowX250s()
    timing = MotionTiming()
    strokes = random_strokes(n)
    poses = [pose_for(s.start[0], s.start[1], s.start[2], s.yaw) for s in strokes]
    joints = [arm.ik(p) for p in poses]
    print(f"fk           {per_call_ms(arm.fk, list(joints)):7.3f} ms median")
    print(f"ik           {per_call_ms(arm.ik, list(poses)):7.3f} ms median")
    plan_ms = per_call_ms(lambda s: plan_stroke(arm, s, timing), list(strokes))
    print(f"plan_stroke  {plan_ms:7.3f} ms median ({n} strokes)")

    extra = [plan_stroke(arm, s, timing).duration_s - timing.motion_s for s in strokes]
    stretched = [x for x in extra if x > 1e-9]
    print(
        f"stretched by the velocity limit: {len(stretched)}/{n} strokes"
        + (
            f", mean +{statistics.mean(stretched):.3f} s, max +{max(stretched):.3f} s"
            if stretched
            else ""
        )
    )
    strict = MotionTiming(speed_limit="raise")
    refused = 0
    for s in strokes:
        try:
            plan_stroke(arm, s, strict)
        except Unreachable:
            refused += 1
    print(f"refused with speed_limit='raise': {refused}/{n} strokes")


if __name__ == "__main__":
    main()
