"""``dough sweep-status DIR...``: how far a running or finished sweep has got."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from dough_framework.experiments.sweep_progress import status


def add_parser(sub: Any) -> None:
    parser = sub.add_parser(
        "sweep-status", help="runs done, running, failed and time left of a sweep folder"
    )
    parser.add_argument("sweeps", nargs="+", type=Path, help="sweep folder(s) (multirun.yaml)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    return status(args.sweeps)
