"""Latency of actuator=widowx over loopback against the bridge's simulated backend.

Run: ``.venv/bin/python bench/bench_widowx_bridge.py [--strokes N]``. Prints, per
stroke of the paper's roll (about 11 waypoints): the client's own planning and checks,
a check-only request (the bridge's IK of every pose, no motion) and an executed stroke
streamed at ``time_scale=0`` (set-points as fast as the bridge sends them; the simulated
world is a stand-in that only counts strokes, so no dough physics is timed).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from pathlib import Path

from dough_framework.servers.widowx_bridge.backend_sim import SimBackend
from dough_framework.servers.widowx_bridge.server import BridgeServer

from dough_framework.plugin_manager import build_plugin_manager
from dough_framework.types import RollResult, Stroke


class _CountingWorld:
    def __init__(self) -> None:
        self.t = 0.0

    def now(self) -> float:
        return self.t

    def execute(self, stroke: Stroke) -> RollResult:
        self.t += 6.93
        return RollResult(ok=True, duration_s=6.93)


def _ms(samples: list[float]) -> str:
    return f"median {1000 * statistics.median(samples):.1f} ms, max {1000 * max(samples):.1f} ms"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--strokes", type=int, default=20)
    args = parser.parse_args()
    server = BridgeServer(SimBackend(_CountingWorld(), time_scale=0.0), port=0).start()
    pm = build_plugin_manager()
    ctx = pm.context({}, 0, Path("."))
    registry = pm.registry("actuators")
    times: dict[str, list[float]] = {"check-only": [], "executed": []}
    try:
        for dry_run, label in ((True, "check-only"), (False, "executed")):
            arm = registry.create("widowx", ctx, {"port": server.address[1], "dry_run": dry_run})
            try:
                for k in range(args.strokes):
                    angle = 2 * math.pi * k / args.strokes
                    end = (0.17 + 0.04 * math.cos(angle), 0.005 + 0.04 * math.sin(angle), 0.052)
                    stroke = Stroke("roll", (0.17, 0.005, 0.052), end, angle)
                    started = time.perf_counter()
                    arm.execute(stroke)
                    times[label].append(time.perf_counter() - started)
            finally:
                arm.close()
    finally:
        server.close()
    steps = server.backend.commands / max(len(times["executed"]), 1)
    print(f"{args.strokes} strokes each, loopback, sim backend")
    print(f"check-only stroke (client plan + bridge IK of every pose): {_ms(times['check-only'])}")
    print(f"executed stroke ({steps:.0f} set-points, time_scale 0): {_ms(times['executed'])}")


if __name__ == "__main__":
    main()
