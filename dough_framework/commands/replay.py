"""``dough replay PATH [--check]``: replay a recording through perception and planning.

The recording's own stored config chooses every policy; sensor and actuator are the
replay plugins. ``--check`` exits 1 when any iteration differs from what was recorded
(metrics, S, E, action, stroke, stop reason) and prints each difference.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from dough_framework.recording.replay_session import TOLERANCE


def add_parser(sub: Any) -> None:
    parser = sub.add_parser(
        "replay", help="replay a recording through perception and planning (--check: compare)"
    )
    parser.add_argument("recording", type=Path, help="the recording (.mcap)")
    parser.add_argument(
        "--check", action="store_true", help="exit 1 on any divergence from the recording"
    )
    parser.add_argument(
        "--tol",
        type=float,
        default=TOLERANCE,
        help=f"relative and absolute float tolerance (default {TOLERANCE:g})",
    )
    parser.add_argument(
        "--output", type=Path, default=None, help="keep the replay's run folder here"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dough_framework.workflows.replay import check_replay  # the kernel: open3d, numba

    report = check_replay(args.recording, tolerance=args.tol, output_dir=args.output)
    rec, result = report.recording, report.result
    print(
        f"{rec.path}: {len(rec.records)} recorded iterations, {len(result.records)} replayed; "
        f"stop: recorded {rec.stop_reason!r}, now {result.stop_reason!r}"
    )
    for d in report.divergences:
        print(f"  {d}")
    if not report.divergences:
        print("no divergence")
        return 0
    print(f"{len(report.divergences)} divergences")
    return 1 if args.check else 0
