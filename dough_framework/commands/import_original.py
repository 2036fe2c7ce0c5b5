"""``dough import-original DIR OUT``: the original rig's captures as a recording."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


def add_parser(sub: Any) -> None:
    parser = sub.add_parser(
        "import-original",
        help="turn the original rig's captures (PNG + cloud .npy) into a recording",
    )
    parser.add_argument("captures", type=Path, help="folder with targets/ and dough-colors/")
    parser.add_argument("out", type=Path, help="the recording to write (.mcap)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dough_framework.workflows.import_original import import_original  # open3d, mcap

    path = import_original(args.captures, args.out)
    print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB)")
    return 0
