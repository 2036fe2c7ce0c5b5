"""Progress of a Hydra sweep: runs done, running, failed, and the time left.

:class:`SweepProgress` is a Hydra callback (``hydra.callbacks``; the experiment configs
enable it). When a job ends it writes ``job_status.json`` into the job's folder and
prints one status line; the state of a sweep is always read back from its folder, so
the same line is available from another terminal while the sweep runs::

    dough sweep-status outputs/experiments/A/<time>

A job folder is one with Hydra's ``.hydra/`` inside. It is *failed* when its status
says so or cannot be read, or it holds ``error.txt`` (the app writes it for a run that
raised) or ``failed.txt`` (a run that ended on a failure: sensor, perception, veto,
actuator, roll), *done* when it has a status, else *running* (or killed). The number of
jobs comes from the basic sweeper's grid in ``multirun.yaml``.
"""

from __future__ import annotations

import functools
import json
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.utils import JobReturn, JobStatus
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from dough_framework.progress import clear, draw, is_terminal, time_left_s, timing

STATUS_FILE = "job_status.json"
ERROR_FILE = "error.txt"
FAILED_FILE = "failed.txt"


def grid_size(params: dict[str, str], overrides: Sequence[str]) -> int | None:
    """Number of jobs the basic sweeper makes of ``params`` plus command-line
    ``overrides`` (later keys replace earlier ones); None if they cannot be parsed."""
    items = [f"{k}={v}" for k, v in params.items()] + list(overrides)
    try:
        parsed = OverridesParser.create().parse_overrides(items)
    except Exception:  # any grammar or sweep type the basic sweeper itself would refuse
        return None
    sizes: dict[str, int] = {}
    for override in parsed:
        key = override.get_key_element()
        if override.is_sweep_override():
            if not override.is_discrete_sweep():
                return None
            sizes[key] = len(list(override.sweep_string_iterator()))
        else:
            sizes[key] = 1
    return math.prod(sizes.values())


def sweep_grid_size(config: DictConfig) -> int | None:
    """Jobs in the sweep described by a multirun config (None: not a basic sweep)."""
    hydra_cfg = config.get("hydra")
    if hydra_cfg is None or "BasicSweeper" not in str(hydra_cfg.sweeper.get("_target_", "")):
        return None
    node = hydra_cfg.sweeper.get("params")
    params = {} if node is None else OmegaConf.to_container(node, resolve=False)
    assert isinstance(params, dict)
    overrides = [str(o) for o in hydra_cfg.overrides.task]
    return grid_size({str(k): str(v) for k, v in params.items()}, overrides)


def error_summary(text: str) -> str:
    """The line of an error text that names the error (a traceback's last line)."""
    lines = [line.strip() for line in text.strip().splitlines() if line.strip()]
    return lines[-1] if lines else "unknown error"


@dataclass
class JobState:
    """One job folder of a sweep."""

    path: Path
    state: str  # "done" | "failed" | "running"
    error: str | None = None
    wall_s: float | None = None
    ended: float | None = None  # wall-clock time its status was written


@dataclass
class SweepState:
    """What a sweep folder says about its jobs."""

    path: Path
    total: int | None
    started: float | None  # wall-clock time of the multirun start (multirun.yaml)
    jobs: list[JobState] = field(default_factory=list)

    def count(self, state: str) -> int:
        return sum(1 for j in self.jobs if j.state == state)

    @property
    def finished(self) -> int:
        return self.count("done") + self.count("failed")

    def time_left_s(self, now: float) -> float | None:
        """Remaining wall time at the sweep's average rate so far (None: unknown)."""
        if self.started is None:
            return None
        return time_left_s(self.finished, self.total, now - self.started)

    def over(self) -> bool:
        """Every job of the grid has finished."""
        return self.total is not None and self.finished >= self.total

    def line(self, now: float | None = None, compact: bool = False) -> str:
        """The one-line status: finished / failed / running / waiting, the rate, the
        elapsed time and the time left (``compact``, for a bar: no waiting, no
        elapsed time)."""
        now = time.time() if now is None else now
        failed, running = self.count("failed"), self.count("running")
        total = "?" if self.total is None else str(self.total)
        name = (
            f"{self.path.parent.name}/{self.path.name}" if self.path.parent.name else self.path.name
        )
        parts = [f"sweep {name}: {self.finished}/{total}" + ("" if compact else " finished")]
        parts.append(f"{failed} failed")
        parts.append(f"{running} running")
        if self.total is not None and not compact:
            parts.append(f"{max(self.total - self.finished - running, 0)} waiting")
        if self.started is None:
            parts.append("time left unknown")
        else:
            ends = [j.ended for j in self.jobs if j.ended is not None]
            end = max(ends) if self.over() and ends else now
            timed = timing(self.finished, self.total, end - self.started, "runs")
            parts += [p for p in timed if not (compact and p.endswith("elapsed"))]
        return ", ".join(parts)


def read_job(path: Path) -> JobState:
    """The state of one job folder (see the module docstring)."""
    status: dict[str, Any] = {}
    status_file = path / STATUS_FILE
    ended = status_file.stat().st_mtime if status_file.is_file() else None
    error = None
    if status_file.is_file():  # written when the job ended: unreadable, it ended badly
        try:
            loaded = json.loads(status_file.read_text())
        except (OSError, ValueError) as exc:
            loaded = None
            error = f"{STATUS_FILE} unreadable ({type(exc).__name__}): the job's end is unknown"
        status = loaded if isinstance(loaded, dict) else {}
        if error is None and not status:
            error = f"{STATUS_FILE} holds no status object: the job's end is unknown"
    error = status.get("error", error)
    for error_file in (path / ERROR_FILE, path / FAILED_FILE):
        if error is None and error_file.is_file():
            error = error_summary(error_file.read_text(errors="replace"))
    if error is not None:
        state = "failed"
    elif status:
        state = "done"
    else:
        state = "running"
    wall = status.get("wall_s")
    return JobState(path, state, error, float(wall) if wall is not None else None, ended)


@functools.lru_cache(maxsize=16)
def _grid_total(multirun: Path, mtime_ns: int) -> int | None:
    """Jobs of the sweep in ``multirun`` as of ``mtime_ns`` (parsed once per process:
    a worker reads its sweep at the end of every job)."""
    try:
        cfg = OmegaConf.load(multirun)
        return sweep_grid_size(cfg) if isinstance(cfg, DictConfig) else None
    except Exception:  # a truncated or foreign multirun.yaml: counts stay unknown
        return None


def read_sweep(path: Path) -> SweepState:
    """Read a sweep folder (the one holding ``multirun.yaml``)."""
    multirun = path / "multirun.yaml"
    total = started = None
    if multirun.is_file():
        stat = multirun.stat()
        started = stat.st_mtime
        total = _grid_total(multirun, stat.st_mtime_ns)
    jobs = sorted(p.parent for p in path.glob("**/.hydra") if p.parent != path)
    return SweepState(path, total, started, [read_job(j) for j in jobs])


class SweepProgress(Callback):
    """Hydra callback: a status file per job and the sweep's status as jobs end (a bar
    redrawn in place on a terminal, a line per job otherwise), the final one once."""

    def __init__(self, stream: str = "stderr") -> None:
        self.stream = stream
        self._job_start: dict[str, float] = {}

    @property
    def _out(self) -> TextIO:
        return sys.stderr if self.stream == "stderr" else sys.stdout

    def _print(self, text: str) -> None:
        print(text, file=self._out, flush=True)

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        total = sweep_grid_size(config)
        launcher = str(config.hydra.launcher.get("_target_", "?")).rsplit(".", 1)[-1]
        jobs = "an unknown number of" if total is None else str(total)
        self._print(f"sweep: {jobs} runs with {launcher} into {config.hydra.sweep.dir}")

    def on_job_start(self, config: DictConfig, **kwargs: Any) -> None:
        self._job_start[str(config.hydra.runtime.output_dir)] = time.time()

    def on_job_end(self, config: DictConfig, job_return: JobReturn, **kwargs: Any) -> None:
        if config.hydra.mode is None or config.hydra.mode.name != "MULTIRUN":
            return
        out = Path(str(config.hydra.runtime.output_dir))
        start = self._job_start.pop(str(out), None)
        status: dict[str, Any] = {"wall_s": None if start is None else time.time() - start}
        if job_return.status == JobStatus.FAILED:
            status["error"] = error_summary(repr(job_return._return_value))
        elif (out / ERROR_FILE).is_file():
            status["error"] = error_summary((out / ERROR_FILE).read_text(errors="replace"))
        else:
            value = job_return.return_value
            status["return_value"] = value if isinstance(value, int | float | str) else None
        (out / STATUS_FILE).write_text(json.dumps(status, indent=1) + "\n")
        state = read_sweep(Path(str(config.hydra.sweep.dir)))
        if state.over() or state.started is None:  # the end prints the final line; a
            return  # worker that cannot see the sweep folder (a Ray node) has no line
        if is_terminal(self._out):
            fraction = state.finished / state.total if state.total else None
            draw(self._out, state.line(compact=True), fraction)
        else:
            self._print(state.line())

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        state = read_sweep(Path(str(config.hydra.sweep.dir)))
        if is_terminal(self._out):
            clear(self._out)
        self._print(state.line())
        for job in state.jobs:
            if job.state == "failed":
                self._print(f"  failed: {job.path.name}: {job.error}")


def status(paths: Sequence[Path]) -> int:
    """Print the status line of each sweep folder and every job not done; 2 on a bad path."""
    for path in paths:
        if not (path / "multirun.yaml").is_file():
            print(f"{path}: no multirun.yaml; give a sweep folder", file=sys.stderr)
            return 2
        state = read_sweep(path)
        print(state.line())
        for job in state.jobs:
            if job.state != "done":
                detail = f": {job.error}" if job.error else ""
                print(f"  {job.state}: {job.path.relative_to(path)}{detail}")
    return 0
