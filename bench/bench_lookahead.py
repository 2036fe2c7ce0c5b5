"""Planning time per iteration of the ``lookahead`` policy in a 300 s episode, one core.

Run: ``.venv/bin/python bench/bench_lookahead.py [--material play_doh] [--target t4_0]
[--seed 0] [--max-rolls N] [--set key=value ...]``. The episode runs on the simulated
rig with experiment H's honest setting (30 % material spread, the arm's positioning
errors); the planning time of an iteration is the process CPU time between its
evaluation and its plan (BLAS and OpenMP held to one thread). Prints the median and
the 90th percentile, how many candidates were rolled per iteration and the episode's
CPU time.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from dough_framework import hookimpl  # noqa: E402
from dough_framework.app import compose_config  # noqa: E402
from dough_framework.kernel import run_episode  # noqa: E402
from dough_framework.plugin_manager import build_plugin_manager  # noqa: E402

HONEST = [
    "material.spread=0.3",
    "actuator.calibration_error_m=0.0015",
    "actuator.repeatability_m=0.001",
]


class PlanClock:
    """CPU time from each evaluation to its plan."""

    def __init__(self) -> None:
        self.started = 0.0
        self.seconds: list[float] = []
        self.evaluated: list[float] = []

    @hookimpl
    def dough_after_evaluate(self, **kwargs: Any) -> None:
        self.started = time.process_time()

    @hookimpl
    def dough_after_plan(self, record: Any, **kwargs: Any) -> None:
        self.seconds.append(time.process_time() - self.started)
        if record.plan is not None:
            self.evaluated.append(record.plan.estimates.get("evaluated", float("nan")))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--material", default="play_doh")
    parser.add_argument("--target", default="t4_0")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-rolls", type=int, default=None)
    parser.add_argument("--set", nargs="*", default=[], help="more Hydra overrides")
    args = parser.parse_args()
    clock = PlanClock()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pm = build_plugin_manager(extra=(clock,))
    overrides = [
        "observers=[]",
        "policy=lookahead",
        f"material={args.material}",
        f"target={args.target}",
        f"seed={args.seed}",
        *HONEST,
        *([] if args.max_rolls is None else [f"max_rolls={args.max_rolls}"]),
        *args.set,
    ]
    with tempfile.TemporaryDirectory() as tmp:
        wall, cpu = time.perf_counter(), time.process_time()
        result = run_episode(compose_config(overrides, pm), Path(tmp), pm)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    planned = clock.seconds[:-1] or clock.seconds  # the last iteration only stops
    final = result.records[-1].metrics
    print(f"lookahead, {args.material} {args.target} seed {args.seed}: {len(planned)} plans")
    print(
        f"planning CPU time per iteration: median {statistics.median(planned):.3f} s, "
        f"p90 {float(np.percentile(planned, 90)):.3f} s, max {max(planned):.3f} s"
    )
    print(f"candidates rolled per iteration: median {statistics.median(clock.evaluated):.0f}")
    print(
        f"episode: {cpu:.1f} s CPU ({wall:.1f} s wall), final IoU "
        f"{float('nan') if final is None else final.iou:.3f} ({result.stop_reason})"
    )


if __name__ == "__main__":
    main()
