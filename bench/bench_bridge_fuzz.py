"""Fuzz rate of the WidowX bridge over loopback (the fuzz of tests/bridge_fuzz.py).

Run: ``.venv/bin/python bench/bench_bridge_fuzz.py [--cases N] [--seed S]``. Prints the
case count, the replies by type or error code, and the rate in frames per second over
the whole run, the checks after each batch of 100 included (a fresh client's hello,
status, stroke and stop).
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import bridge_fuzz  # noqa: E402
from widowx_helpers import running_bridge  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=3000)
    parser.add_argument("--seed", type=int, default=13)
    args = parser.parse_args()
    logging.getLogger("widowx_bridge").setLevel(logging.ERROR)  # every drop is logged
    with running_bridge(time_scale=bridge_fuzz.TIME_SCALE, hello_timeout_s=1.0) as bridge:
        started = time.perf_counter()
        tally = bridge_fuzz.run(bridge, args.cases, seed=args.seed)
        elapsed = time.perf_counter() - started
    print(
        f"cases: {tally.cases} frames in {tally.batches} batches, {tally.connections} connections"
    )
    print("replies:", ", ".join(f"{k} {v}" for k, v in sorted(tally.replies.items())))
    print(f"fuzz rate: {tally.cases / elapsed:.0f} frames/s ({elapsed:.1f} s, checks included)")


if __name__ == "__main__":
    main()
