"""``dough report DIR [DIR ...] [--out OUT]``: tables, figures and JSON from runs."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def add_parser(sub: Any) -> None:
    parser = sub.add_parser(
        "report",
        help="report on runs: a run or sweep folder, or a folder of original-format CSV logs",
        description=(
            "Read every run under the given folders (dough run outputs, sweeps, folders of "
            "the original rig's CSV logs such as the real exp01 logs) and write report.md, "
            "report.json and PNG figures: a table per experiment and condition, the paper's "
            "curves, sim beside real where both exist, and the paper's findings checked."
        ),
    )
    parser.add_argument(
        "dirs", nargs="+", type=Path, metavar="DIR", help="run, sweep or log folder"
    )
    parser.add_argument(
        "--out", type=Path, default=Path("outputs/report"), help="output folder (outputs/report)"
    )
    parser.add_argument(
        "--synthetic",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="run experiment F's synthetic DCD deformation (default: when F runs are present)",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dough_framework.progress import Progress
    from dough_framework.report.build import build_report  # matplotlib: 0.5 s to import

    with Progress(None, "report: reading", "runs") as progress:
        report = build_report(args.dirs, args.out, synthetic=args.synthetic, progress=progress)
    data = report.data
    counts = f"{len(data['runs'])} runs, {len(data['failed'])} failed"
    print(
        f"report: {report.out / 'report.md'} ({counts}, {len(data['skipped'])} files skipped, "
        f"{len(report.figures)} figures)"
    )
    return 0
