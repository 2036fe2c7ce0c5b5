"""Run a bench script on the working tree and on an earlier revision, alternately, and
print both outputs with every number the median over the repeats.

Run: ``.venv/bin/python bench/against.py REV [--repeat 5] bench/bench_arm.py [ARGS]``.

On a shared machine the load of other processes changes from minute to minute; taking
turns run by run exposes both trees to the same load, so the ratio of the two numbers
holds where the numbers alone do not. ``REV``'s files (``git archive``) are laid out as
the installed package in a temporary folder and put first on ``PYTHONPATH``; the script
itself is the working tree's, so it must work with both.
"""

from __future__ import annotations

import argparse
import io
import os
import re
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NUMBER = re.compile(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def baseline_tree(rev: str, folder: Path) -> Path:
    """``rev``'s files laid out as the package (plugins, conf, servers inside it)."""
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", rev], capture_output=True, check=True
    ).stdout
    src = folder / "src"
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(src, filter="data")
    package = src / "dough_framework"
    for name in ("plugins", "conf", "servers"):
        (package / name).symlink_to(src / name, target_is_directory=True)
    return src


def medians(outputs: list[str]) -> list[str]:
    """The lines of the outputs with each number the median over the outputs (lines
    whose words differ between runs are taken from the first)."""
    runs = [out.splitlines() for out in outputs]
    lines = []
    for k, line in enumerate(runs[0]):
        same = [r[k] for r in runs if k < len(r) and NUMBER.sub("#", r[k]) == NUMBER.sub("#", line)]
        values = [[float(v) for v in NUMBER.findall(r)] for r in same]
        columns = [statistics.median(col) for col in zip(*values, strict=True)]
        parts = NUMBER.split(line)
        text = parts[0]
        for value, number, rest in zip(columns, NUMBER.findall(line), parts[1:], strict=True):
            decimals = len(number.split(".")[1]) if "." in number and "e" not in number else 0
            sign = "+" if number.startswith("+") else ""
            text += f"{sign}{value:.{decimals}f}" + rest
        lines.append(text)
    return lines


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("rev", help="the earlier revision")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("script", type=Path)
    parser.add_argument("args", nargs=argparse.REMAINDER)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"working tree": None, args.rev: baseline_tree(args.rev, Path(tmp))}
        outputs: dict[str, list[str]] = {label: [] for label in trees}
        for _ in range(args.repeat):
            for label, pythonpath in trees.items():
                env = dict(os.environ)
                if pythonpath is not None:
                    env["PYTHONPATH"] = str(pythonpath)
                proc = subprocess.run(
                    [sys.executable, str(args.script), *args.args],
                    env=env,
                    capture_output=True,
                    text=True,
                )
                if proc.returncode != 0:
                    raise SystemExit(f"{label}: {args.script} failed:\n{proc.stderr[-2000:]}")
                outputs[label].append(proc.stdout)
        print(f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} at the end")
        for label, outs in outputs.items():
            print(f"== {label} (medians of {args.repeat})")
            print("\n".join(medians(outs)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
