"""Whole-process wall time and peak memory of ``dough`` commands, optionally against
an earlier revision on the same machine at the same time.

Run: ``.venv/bin/python bench/bench_startup.py [--repeat 5] [--baseline REV]
[--only version run0 run]``.

Figures: ``dough --version``; ``dough run max_rolls=0`` (startup, one frame, the
report); the default ``dough run`` (a 300 s simulated episode); a bare
``python -c pass`` for scale. Each figure is the median of ``--repeat`` runs. With
``--baseline REV`` the files of ``REV`` (``git archive``) are laid out as the installed
package in a temporary folder and run through ``PYTHONPATH`` with the same interpreter;
the two trees alternate run by run, so load from other processes on a shared machine
hits both alike, and the ratio is what to compare across days.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from against import baseline_tree

#: figure -> ``dough`` arguments (``None``: a bare interpreter).
FIGURES: dict[str, list[str] | None] = {
    "python": None,
    "version": ["--version"],
    "run0": ["run", "max_rolls=0"],
    "run": ["run"],
}


def measure(
    args: list[str] | None, out: Path, pythonpath: Path | None
) -> tuple[float, float, float]:
    """Wall seconds, CPU seconds (user + system) and peak RSS (MiB) of one process."""
    if args is None:
        cmd = [sys.executable, "-c", "pass"]
    else:
        cmd = [sys.executable, "-m", "dough_framework.cli", *args]
        if args[0] == "run":
            cmd.append(f"hydra.run.dir={out}")
    env = dict(os.environ)
    if pythonpath is not None:
        env["PYTHONPATH"] = str(pythonpath)
    return run_process(cmd, out.parent, env)


def run_process(cmd: list[str], cwd: Path, env: dict[str, str]) -> tuple[float, float, float]:
    """Wall seconds, CPU seconds and peak RSS (MiB) of ``cmd``; exits on its failure."""
    start = time.perf_counter()
    proc = subprocess.Popen(
        cmd, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    stderr = proc.stderr.read().decode() if proc.stderr else ""
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{stderr[-2000:]}")
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--baseline", default=None, help="git revision to compare against")
    parser.add_argument("--only", nargs="+", choices=list(FIGURES), default=list(FIGURES))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        trees: dict[str, Path | None] = {"now": None}
        if args.baseline:
            trees[args.baseline] = baseline_tree(args.baseline, Path(tmp))
            for pythonpath in trees.values():  # compile numba's caches of a fresh tree once
                measure(FIGURES["run0"], Path(tmp) / "warm", pythonpath)
        print(
            f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}; median of {args.repeat}"
        )
        for figure in args.only:
            samples: dict[str, list[tuple[float, float, float]]] = {label: [] for label in trees}
            for i in range(args.repeat):
                for label, pythonpath in trees.items():
                    out = Path(tmp) / f"{figure}-{label}-{i}"
                    samples[label].append(measure(FIGURES[figure], out, pythonpath))
            med = {
                k: [statistics.median(s) for s in zip(*v, strict=True)] for k, v in samples.items()
            }
            line = "  ".join(
                f"{label} {w:.2f} s wall {c:.2f} s CPU {m:.0f} MiB"
                for label, (w, c, m) in med.items()
            )
            if args.baseline:
                now, base = med["now"], med[args.baseline]
                line += f"  ratio wall {now[0] / base[0]:.2f} CPU {now[1] / base[1]:.2f}"
            print(f"{figure:8s} {line}")
        print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
