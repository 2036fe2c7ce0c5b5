"""Per-frame cost of the loop's decision path: perception + evaluation + planning.

Frames come from one simulated episode (640x480 colour + depth); each is then pushed
through the same Perception and Planner the kernel builds, once per start-point policy.
Prints the median milliseconds per frame (wall, then CPU: the steadier number on a
shared machine) and the split between the stages, one thread (OpenMP and OpenCV):
``python bench/bench_frame.py [REPEATS]``.
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import cv2  # noqa: E402

from dough_framework import hookimpl  # noqa: E402
from dough_framework.app import compose_config  # noqa: E402
from dough_framework.context import RunContext  # noqa: E402
from dough_framework.kernel import run_episode  # noqa: E402
from dough_framework.perception.params import PerceptionParams  # noqa: E402
from dough_framework.perception.pipeline import Perception  # noqa: E402
from dough_framework.planning import Planner, PressParams  # noqa: E402
from dough_framework.plugin_manager import build_plugin_manager  # noqa: E402
from dough_framework.types import Frame  # noqa: E402


class _KeepFrames:
    def __init__(self) -> None:
        self.frames: list[Frame] = []

    @hookimpl
    def dough_after_capture(self, frame: Frame, ctx: Any) -> None:
        self.frames.append(frame)


def main(repeats: int = 3) -> None:
    warnings.simplefilter("ignore")
    cv2.setNumThreads(1)
    keep = _KeepFrames()
    pm = build_plugin_manager(extra=(keep,))
    config = compose_config(["observers=[]"], pm)
    with tempfile.TemporaryDirectory() as tmp:
        result = run_episode(config, Path(tmp), pm)
        ctx = (  # the context API since issue 14; before it, the plain dataclass
            pm.context(config, 0, Path(tmp))
            if hasattr(pm, "context")
            else RunContext(config, 0, Path(tmp), pm)  # type: ignore[call-arg]
        )
        rig = pm.registry("rigs").create(config["rig"]["name"], ctx, config["rig"])
        target = result.target
        assert target is not None
        perception = Perception(rig, PerceptionParams(**config["perception"]))
        print(
            f"{len(keep.frames)} frames of {keep.frames[0].color.shape[1]}x"
            f"{keep.frames[0].color.shape[0]}, median of {repeats} passes, one thread"
        )
        for start in ("centroid_2d", "centroid_3d", "highest_point", "dcd"):
            planner = Planner(
                start=pm.registry("start_points").create(start, ctx, {}),
                end=pm.registry("end_points").create("target", ctx, {}),
                shrink=pm.registry("shrink").create("disabled", ctx, {}),
                press=PressParams(),
            )
            wall: list[list[float]] = [[], [], []]  # perceive, evaluate, plan
            cpu: list[list[float]] = [[], [], []]
            for _ in range(repeats):
                for frame in keep.frames:
                    t = [(time.perf_counter(), time.process_time())]
                    obs = perception.observe(frame)
                    t.append((time.perf_counter(), time.process_time()))
                    perception.evaluate(obs, target)
                    t.append((time.perf_counter(), time.process_time()))
                    planner.plan(obs, target)
                    t.append((time.perf_counter(), time.process_time()))
                    for k in range(3):
                        wall[k].append(t[k + 1][0] - t[k][0])
                        cpu[k].append(t[k + 1][1] - t[k][1])
            med = [1000 * statistics.median(v) for v in wall]
            med_cpu = [1000 * statistics.median(v) for v in cpu]
            print(
                f"{start:14s} total {sum(med):6.2f} ms  (perceive {med[0]:5.2f}, "
                f"evaluate {med[1]:5.2f}, plan {med[2]:5.2f}); CPU {sum(med_cpu):6.2f} ms "
                f"(perceive {med_cpu[0]:5.2f}, evaluate {med_cpu[1]:5.2f}, plan {med_cpu[2]:5.2f})"
            )


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3)
