"""Per-frame cost of the loop's decision path: perception + evaluation + planning.

Frames come from one simulated episode (640x480 colour + depth); each is then pushed
through the same Perception and Planner the kernel builds, once per start-point policy.
Prints the median milliseconds per frame (wall, then CPU: the steadier number on a
shared machine) and the split between the stages, one thread (OpenMP and OpenCV):
``python bench/bench_frame.py [--repeats N] [--baseline REV]``.

``--baseline REV`` also loads REV's ``dough_framework.perception`` package into this
process and runs its perception + evaluation and this tree's on the same frames, taking
turns frame by frame: on a machine whose load changes from second to second the ratio
of the two is steadier than that of two processes run minutes apart.
"""

from __future__ import annotations

import argparse
import importlib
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
import numpy as np  # noqa: E402
from against import baseline_tree  # noqa: E402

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


def import_baseline(rev: str, folder: Path, package: str, modules: list[str]) -> dict[str, Any]:
    """REV's ``package.module`` for each of ``modules`` that REV has, imported into this
    process under their usual names (what they import of each other is REV's too;
    everything else this tree's), then this tree's put back; name -> REV's module."""
    pkg = importlib.import_module(package)
    theirs = baseline_tree(rev, folder).joinpath(*package.split("."))
    modules = [m for m in modules if (theirs / f"{m}.py").exists()]
    names = [f"{package}.{m}" for m in modules]
    ours = {n: sys.modules.pop(n) for n in names if n in sys.modules}
    search = list(pkg.__path__)
    pkg.__path__[:] = [str(theirs)]
    try:
        return {m: importlib.import_module(n) for m, n in zip(modules, names, strict=True)}
    finally:
        for n in names:
            sys.modules.pop(n, None)
        sys.modules.update(ours)
        pkg.__path__[:] = search
        for n, module in ours.items():
            setattr(pkg, n.rsplit(".", 1)[1], module)


def baseline_perception(rev: str, folder: Path, rig: Any, params: PerceptionParams) -> Any:
    """REV's Perception for ``rig`` and ``params`` (every module of the perception
    package REV's)."""
    loaded = [
        n.rsplit(".", 1)[1] for n in sys.modules if n.startswith("dough_framework.perception.")
    ]
    old = import_baseline(rev, folder, "dough_framework.perception", sorted(loaded))
    old_rig = object.__new__(getattr(old["rig"], type(rig).__name__))
    vars(old_rig).update(vars(rig))
    return old["pipeline"].Perception(old_rig, params)


def against(
    perception: Perception, baseline: Any, frames: list[Frame], target: Any, n: int
) -> None:
    """CPU time of perception + evaluation, this tree's and the baseline's in turns."""
    cpu: dict[str, list[float]] = {"now": [], "baseline": []}
    same = True
    for k in range(n):
        pair = [("now", perception), ("baseline", baseline)]
        for frame in frames:
            seen = {}
            for label, p in pair if k % 2 == 0 else pair[::-1]:
                t0 = time.process_time()
                obs = p.observe(frame)
                seen[label] = (obs.cloud, obs.outline, p.evaluate(obs, target))
                cpu[label].append(time.process_time() - t0)
            (c1, o1, m1), (c2, o2, m2) = seen.values()
            same &= np.array_equal(c1, c2) and np.array_equal(o1, o2) and repr(m1) == repr(m2)
    now, before = (1000 * statistics.median(cpu[k]) for k in ("now", "baseline"))
    ratios = statistics.median(a / b for a, b in zip(cpu["now"], cpu["baseline"], strict=True))
    print(
        f"perceive + evaluate CPU, frame by frame in turns: {now:.2f} ms now, {before:.2f} ms "
        f"baseline; per-frame ratio {ratios:.3f} (median of {len(cpu['now'])}); clouds, "
        f"outlines and metrics {'identical' if same else 'DIFFERENT'}"
    )


def main(repeats: int = 3, baseline: str | None = None) -> None:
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
        params = PerceptionParams(**config["perception"])
        perception = Perception(rig, params)
        if baseline is not None:
            before = baseline_perception(baseline, Path(tmp) / "baseline", rig, params)
            against(perception, before, keep.frames, target, max(repeats, 2))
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
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--baseline", help="an earlier revision to compare perception with")
    args = parser.parse_args()
    main(args.repeats, args.baseline)
