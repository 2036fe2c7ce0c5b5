"""Wall time of the paper's A-E grid on the local parallel launcher, and its scaling.

Run: ``.venv/bin/python bench/bench_sweep.py [--experiments A C D E] [--workers 2]
[--scaling C] [--overhead N] [--out DIR] [-- extra overrides]``.

The grid is ``dough run experiment=X`` for each experiment (a joblib sweep each; B is
A without kinetic sand and needs no runs of its own: the report reuses A's), 132 runs
of 300 s simulated. ``--scaling X`` then runs experiment X once per worker count of
``--scaling-workers`` (default 1 2) and prints the speed-up. ``--overhead N``
measures what one more job adds to a sweep on one worker: a sweep of N ``max_rolls=0``
seeds against one of a single seed (the up-front check, the job's composition, its
plugin manager, one frame, the report and Hydra's job files), wall and CPU time. CPU
load of other processes skews the numbers: the load average before and after is
printed with them.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import yaml

from dough_framework.experiments.sweep_progress import read_sweep


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown CPU"


def run_sweep(experiment: str, workers: int, out: Path, extra: list[str]) -> dict[str, float]:
    """One ``dough run experiment=X`` with ``workers`` processes; its timings."""
    sweep = out / f"{workers}w" / experiment
    cmd = [
        sys.executable,
        "-m",
        "dough_framework.cli",
        "run",
        f"+experiment={experiment}" if _needs_plus() else f"experiment={experiment}",
        f"hydra.sweep.dir={sweep}",
        f"hydra.launcher.n_jobs={workers}",
        *extra,
    ]
    start = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{proc.stderr[-3000:]}")
    state = read_sweep(sweep)
    job_walls = [j.wall_s for j in state.jobs if j.wall_s is not None]
    return {
        "runs": float(len(state.jobs)),
        "failed": float(state.count("failed")),
        "wall_s": wall,
        "job_wall_mean_s": sum(job_walls) / len(job_walls) if job_walls else float("nan"),
    }


def job_overhead(jobs: int, out: Path, extra: list[str]) -> tuple[float, float]:
    """Wall and CPU seconds one more ``max_rolls=0`` job adds to a one-worker sweep."""

    def sweep(n: int) -> tuple[float, float]:
        cmd = [sys.executable, "-m", "dough_framework.cli", "run", "-m"]
        cmd += [f"seed={','.join(str(k) for k in range(n))}", "max_rolls=0"]
        cmd += [f"hydra.sweep.dir={out / f'overhead{n}'}", "hydra.launcher.n_jobs=1", *extra]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        if proc.returncode != 0:
            raise SystemExit(f"{' '.join(cmd)} failed:\n{proc.stderr[-3000:]}")
        cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
        return wall, cpu

    one, many = sweep(1), sweep(jobs)
    return (many[0] - one[0]) / (jobs - 1), (many[1] - one[1]) / (jobs - 1)


def _needs_plus() -> bool:
    """True until conf/config.yaml lists the experiment group in its defaults."""
    conf = Path(__file__).resolve().parents[1] / "conf" / "config.yaml"
    defaults = yaml.safe_load(conf.read_text())["defaults"]
    return not any(isinstance(d, dict) and "experiment" in d for d in defaults)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiments", nargs="*", default=["A", "C", "D", "E"])
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--scaling", default="C", help="experiment for the 1..N scaling ('' none)")
    parser.add_argument("--scaling-workers", nargs="+", type=int, default=[1, 2])
    parser.add_argument("--overhead", type=int, default=0, help="jobs for the per-job overhead")
    parser.add_argument("--out", type=Path, default=Path("outputs/bench_sweep"))
    parser.add_argument("extra", nargs="*", help="extra Hydra overrides for every run")
    args = parser.parse_args()

    print(f"machine: {os.cpu_count()} cores, {_cpu_model()}; load before {os.getloadavg()}")
    total_runs = total_wall = 0.0
    results: dict[str, dict[str, float]] = {}
    for name in args.experiments:
        r = run_sweep(name, args.workers, args.out, args.extra)
        results[name] = r
        total_runs += r["runs"]
        total_wall += r["wall_s"]
        print(
            f"experiment {name}: {r['runs']:.0f} runs ({r['failed']:.0f} failed) in "
            f"{r['wall_s']:.1f} s with {args.workers} workers; {r['job_wall_mean_s']:.1f} s per run"
        )
    if args.experiments:
        print(
            f"grid {'+'.join(args.experiments)}: {total_runs:.0f} runs in {total_wall:.1f} s "
            f"({total_wall / 60:.2f} min) with {args.workers} workers, "
            f"{60 * total_runs / total_wall:.1f} runs/min; load after {os.getloadavg()}"
        )
    scaling: dict[int, dict[str, float]] = {}
    if args.scaling:
        for workers in args.scaling_workers:
            scaling[workers] = run_sweep(args.scaling, workers, args.out / "scaling", args.extra)
            r = scaling[workers]
            print(
                f"scaling {args.scaling}: {workers} workers: {r['runs']:.0f} runs in "
                f"{r['wall_s']:.1f} s ({60 * r['runs'] / r['wall_s']:.1f} runs/min)"
            )
        base = scaling[min(scaling)]["wall_s"]
        for workers, r in sorted(scaling.items()):
            print(f"  speed-up with {workers} workers: {base / r['wall_s']:.2f}x")
    overhead: dict[str, float] = {}
    if args.overhead > 1:
        wall, cpu = job_overhead(args.overhead, args.out / "overhead", args.extra)
        overhead = {"jobs": args.overhead, "wall_s": wall, "cpu_s": cpu}
        print(
            f"per-job overhead ({args.overhead} max_rolls=0 jobs on 1 worker against 1): "
            f"{wall:.2f} s wall, {cpu:.2f} s CPU; load after {os.getloadavg()[0]:.1f}"
        )
    summary = {
        "grid": results,
        "scaling": scaling,
        "overhead": overhead,
        "load_after": os.getloadavg(),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "bench_sweep.json").write_text(json.dumps(summary, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
