"""Speed of the simulated dough: physics per roll, and one full episode on one core.

Run: ``.venv/bin/python bench/bench_sim.py [--rolls N] [--no-episode]``.

1. Physics: a seeded series of Highest-Point-like strokes (from the highest cell to
   the T4.0 outline, turning direction every roll, the original press law) on the
   moulded start, per material; median and 90th percentile wall time per roll, and
   CPU time (less sensitive to other processes on a shared machine).
2. Episode: the default run (Play-Doh, Highest-Point, Target, T4.0, 300 s: 44 rolls,
   45 rendered frames, perception and planning) through the kernel, then a profile of
   a second episode split into physics, rendering, arm planning, perception, policies.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import cProfile  # noqa: E402
import math  # noqa: E402
import pstats  # noqa: E402
import statistics  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from dough_framework.sim.dough import DoughPhysics  # noqa: E402
from dough_framework.sim.initial import InitialShape, moulded_cylinder  # noqa: E402
from dough_framework.sim.materials import load_material  # noqa: E402

CENTRE = (0.172, 0.006)
TARGET_R = 0.0508

#: Where an episode's time goes: label -> qualified function names (own + callees).
PARTS = {
    "physics (DoughPhysics.roll)": ("dough.py", "roll"),
    "rendering (SimCamera.render)": ("camera.py", "render"),
    "arm planning (plan_stroke)": ("arm.py", "plan_stroke"),
    "perception (observe)": ("pipeline.py", "observe"),
    "metrics (evaluate)": ("pipeline.py", "evaluate"),
    "policies (Planner.plan)": ("planning.py", "plan"),
}


def physics_times(material: str, rolls: int) -> tuple[list[float], list[float]]:
    """Wall and CPU seconds of each of ``rolls`` strokes."""
    rng = np.random.default_rng(0)
    params = load_material(material)
    shape = InitialShape(height_m=params.moulded_height_m)
    field = moulded_cylinder(0.24, 0.001, CENTRE, shape, rng, 80.0)
    physics = DoughPhysics(params)
    xx, yy = field.xy()
    wall, cpu = [], []
    for k in range(rolls):
        i, j = np.unravel_index(int(np.argmax(field.h)), field.shape)
        start = (float(xx[i, j]), float(yy[i, j]))
        a = 2.4 * k
        end = (CENTRE[0] + TARGET_R * math.cos(a), CENTRE[1] + TARGET_R * math.sin(a))
        z_ee = 0.06 - 0.4 * float(field.h.max())
        t0, c0 = time.perf_counter(), time.process_time()
        physics.roll(field, start, end, z_ee, rng=rng)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return wall, cpu


def _p90(values: list[float]) -> float:
    return sorted(values)[int(0.9 * (len(values) - 1))]


def episode(profile: bool) -> tuple[float, float, int, pstats.Stats | None]:
    """Wall and CPU seconds and rolls of the default episode (and its profile)."""
    from dough_framework.app import compose_config
    from dough_framework.kernel import run_episode
    from dough_framework.plugin_manager import build_plugin_manager

    pm = build_plugin_manager()
    config = compose_config(["observers=[]"], pm)
    with tempfile.TemporaryDirectory() as out:
        profiler = cProfile.Profile() if profile else None
        t0, c0 = time.perf_counter(), time.process_time()
        if profiler:
            profiler.enable()
        result = run_episode(config, Path(out), pm)
        if profiler:
            profiler.disable()
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    rolls = sum(1 for r in result.records if r.roll is not None)
    return wall, cpu, rolls, pstats.Stats(profiler) if profiler else None


def breakdown(stats: pstats.Stats) -> list[tuple[str, float]]:
    raw = stats.stats  # type: ignore[attr-defined]
    total = max(ct for (_, _, name), (_, _, _, ct, _) in raw.items() if name == "run_episode")
    rows = []
    for label, (file, func) in PARTS.items():
        rows.append(
            (
                label,
                sum(
                    ct
                    for (path, _, name), (_, _, _, ct, _) in raw.items()
                    if name == func and path.endswith(file)
                ),
            )
        )
    rows.append(("everything else (kernel, hooks, Python)", total - sum(t for _, t in rows)))
    rows.append(("total (profiled)", total))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rolls", type=int, default=44)
    parser.add_argument("--no-episode", action="store_true")
    args = parser.parse_args()

    print(f"physics, {args.rolls} rolls on the 240 x 240 grid at 1 mm:")
    for material in ("play_doh", "plasticine", "kinetic_sand"):
        wall, cpu = physics_times(material, args.rolls)
        print(
            f"  {material:13s} wall median {1e3 * statistics.median(wall):6.1f} ms, "
            f"p90 {1e3 * _p90(wall):6.1f} ms; CPU median {1e3 * statistics.median(cpu):6.1f} ms"
        )
    if args.no_episode:
        return
    episode(profile=False)  # warm-up: imports, plugin manager, caches
    seconds, cpu, rolls, _ = episode(profile=False)
    print(
        f"episode (Play-Doh, Highest-Point, T4.0, 300 s): {seconds:.2f} s wall, "
        f"{cpu:.2f} s CPU, {rolls} rolls"
    )
    _, _, _, stats = episode(profile=True)
    assert stats is not None
    print("where the time goes (profiled episode, cumulative seconds):")
    for label, part in breakdown(stats):
        print(f"  {label:42s} {part:6.2f} s")


if __name__ == "__main__":
    main()
