"""Bench: replay speed, recording overhead and recording size (numbers, no asserts).

    .venv/bin/python bench/bench_replay.py [--rolls 44] [--repeat 3] [--small]

1. Records a simulated run of ``--rolls`` rolls (default 44, a 300 s run of the paper)
   with the recorder, and replays it through perception and planning (``dough replay
   --check``) pinned to one core: iterations per second of the replay loop, and of the
   reading of the file alone (everything; what a replay reads; the records only, as
   ``dough report`` reads them). Target (issue 16): >= 200 iterations/s.
2. Runs the same episode with and without the recorder, in turns: the recorder's share
   of the episode time (medians, and the median ratio within each pair). Target (issue
   16): <= 5 % wall.
3. Bytes per iteration of the recording.
``--small`` uses the fixtures' 320 x 240 camera instead of the D435i's 640 x 480.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
import warnings
from pathlib import Path
from typing import Any

from dough_framework.app import compose_config
from dough_framework.kernel import run_episode
from dough_framework.plugin_manager import DoughPluginManager, build_plugin_manager
from dough_framework.recording.reader import read_recording
from dough_framework.workflows.replay import check_replay

#: Observation hooks: with only the recorder observing, their time is the recorder's.
OBSERVER_HOOKS = {
    "dough_run_start",
    "dough_after_capture",
    "dough_after_evaluate",
    "dough_after_plan",
    "dough_after_roll",
    "dough_run_end",
}
SMALL = ["+resolution=qvga"]  # conf/resolution/qvga.yaml


def episodes(
    config: dict, pm: DoughPluginManager, repeat: int, tmp: Path, compression: str
) -> dict[str, Any]:
    """Wall and CPU time of the episode without and with the recorder (alternating),
    and the loop thread's time inside the recorder's hooks."""
    in_hooks = [0.0]
    started: list[float] = []

    def before(name: str, impls: object, kwargs: object) -> None:
        started.append(time.perf_counter())

    def after(outcome: object, name: str, impls: object, kwargs: object) -> None:
        if name in OBSERVER_HOOKS:
            in_hooks[0] += time.perf_counter() - started[-1]
        started.pop()

    undo = pm.add_hookcall_monitoring(before, after)
    out: dict[str, Any] = {"wall": {"off": [], "on": []}, "cpu": {"off": [], "on": []}}
    out["hooks"] = []
    for i in range(repeat):
        for mode in ("off", "on"):
            cfg = dict(config)
            recorder = {"name": "recorder", "compression": compression}
            cfg["observers"] = {"recorder": recorder} if mode == "on" else {}
            in_hooks[0] = 0.0
            wall, cpu = time.perf_counter(), time.process_time()
            out["result"] = run_episode(cfg, tmp / f"{mode}{i}", pm)
            out["wall"][mode].append(time.perf_counter() - wall)
            out["cpu"][mode].append(time.process_time() - cpu)
            if mode == "on":
                out["hooks"].append(in_hooks[0])
    undo()
    return out


def replays(path: Path, pm: DoughPluginManager, repeat: int) -> dict[str, Any]:
    """CPU seconds (one core) of reading ``path`` (everything; what a replay reads;
    records only, as ``dough report`` does) and of ``dough replay --check`` on it, and
    the number of divergences."""
    if hasattr(os, "sched_setaffinity"):  # one core for every thread of the process
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    reads: dict[str, dict[str, bool]] = {
        "full": {},
        "replay": {"observations": False},
        "records": {"frames": False, "observations": False},
    }
    times: dict[str, list[float]] = {name: [] for name in [*reads, "check"]}
    diverged = 0
    for _ in range(repeat):
        for name, parts in reads.items():
            t0 = time.process_time()
            read_recording(path, **parts)
            times[name].append(time.process_time() - t0)
        t0 = time.process_time()
        diverged = len(check_replay(path, pm).divergences)
        times["check"].append(time.process_time() - t0)
    out: dict[str, Any] = {name: statistics.median(v) for name, v in times.items()}
    out["diverged"] = diverged
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rolls", type=int, default=44)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--small", action="store_true", help="320 x 240 camera")
    parser.add_argument("--compression", default="zstd", help="recorder compression")
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    pm = build_plugin_manager()
    overrides = [f"max_rolls={args.rolls}", "t_max=1e9", "iou_min=1.0"]
    config = compose_config([*overrides, *(SMALL if args.small else [])], pm)
    with tempfile.TemporaryDirectory(prefix="dough-bench-") as tmp:
        ep = episodes(config, pm, args.repeat, Path(tmp), args.compression)
        path = Path(tmp) / "on0" / "recording.mcap"
        size = path.stat().st_size
        rp = replays(path, pm, args.repeat)
    n = len(ep["result"].records)
    wall = {k: statistics.median(v) for k, v in ep["wall"].items()}
    cpu = {k: statistics.median(v) for k, v in ep["cpu"].items()}
    hooks = statistics.median(ep["hooks"])
    camera = "320 x 240" if args.small else "640 x 480"
    print(f"camera {camera}, {n} iterations, recorder compression {args.compression}")
    print(
        f"episode, no recorder     {wall['off']:7.2f} s wall ({wall['off'] / n * 1e3:5.1f} ms/it)"
    )
    print(f"episode, recorder        {wall['on']:7.2f} s wall: {pct(wall['on'], wall['off'])}")
    print(f"  pair by pair           {pct(*paired(ep['wall']))} wall (median of the ratios)")
    print(
        f"  CPU (all threads)      {cpu['on']:7.2f} s vs {cpu['off']:.2f} s: "
        f"{pct(cpu['on'], cpu['off'])}; pair by pair {pct(*paired(ep['cpu']))}"
    )
    print(
        f"  loop in recorder hooks {hooks:7.2f} s: {100 * hooks / wall['on']:.1f} % of the episode"
    )
    t_read, t_check = rp["replay"], rp["check"]
    print(f"read all (one core)      {rp['full']:7.3f} s ({n / rp['full']:5.0f} iterations/s)")
    print(f"read for replay          {t_read:7.3f} s ({n / t_read:5.0f} iterations/s)")
    print(f"read records only        {rp['records']:7.3f} s")
    print(
        f"replay --check (1 core)  {t_check:7.3f} s ({n / t_check:5.0f} iterations/s with reading, "
    )
    print(
        f"                         {n / (t_check - t_read):5.0f} iterations/s without); "
        f"{rp['diverged']} divergences"
    )
    print(f"recording size           {size / 1e6:7.2f} MB ({size / n / 1e3:.1f} kB/iteration)")


def paired(times: dict[str, list[float]]) -> tuple[float, float]:
    """The median ratio of each run with the recorder to the run without it just before
    (on a shared machine the load changes less within a pair than over all runs), as
    (ratio, 1) for :func:`pct`."""
    ratios = [on / off for off, on in zip(times["off"], times["on"], strict=True)]
    return statistics.median(ratios), 1.0


def pct(new: float, old: float) -> str:
    return f"{100 * (new - old) / old:+.1f} %"


if __name__ == "__main__":
    main()
