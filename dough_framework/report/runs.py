"""Finding and loading the runs a report is made of.

A report reads any mix of:

* run folders of ``dough run`` (single runs or jobs of a sweep): ``log.csv`` (the
  original rig's CSV format, read by :mod:`dough_framework.recording.csv_log`), the recording
  (``*.mcap``, :mod:`dough_framework.recording.reader`; it adds the stop reason, the action of
  every iteration and the Chamfer distance), Hydra's ``.hydra/`` (the resolved config and
  the command-line overrides) and ``error.txt`` for a run that failed;
* folders of original-format CSV logs, such as the real exp01 logs.

Every run becomes a :class:`RunData` keyed by its :class:`Condition`. Files that are not
runs, or that are cut or corrupt, are listed in :attr:`Collection.skipped` with the
reason (and warned about), never fatal.
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import OmegaConf

from dough_framework.errors import DoughError
from dough_framework.experiments.conditions import FACTORS, TARGET_INCHES, Condition
from dough_framework.experiments.sweep_progress import ERROR_FILE, STATUS_FILE, error_summary
from dough_framework.progress import Progress
from dough_framework.recording.csv_log import LogError, RunLog, read_log
from dough_framework.recording.reader import Recording, RecordingWarning, read_recording
from dough_framework.types import FloatArray

#: Overrides that never make a run a different condition.
_NOT_VARIANT = {*FACTORS, "seed", "experiment"}
#: Files a run folder or sweep folder may hold besides the runs themselves.
_KNOWN_FILES = {"multirun.yaml", STATUS_FILE, ERROR_FILE}
_STOPS_AT_LIMIT = ("time limit", "max rolls")


class ReportError(DoughError):
    """A report cannot be made (no such folder, nothing readable in it)."""


@dataclass
class RunData:
    """One run: its condition, per-iteration series and how it ended.

    Series come from the CSV log (one entry per iteration; NaN where missing):
    ``iou`` is the paper's pixel IoU, heights are metres. ``actions`` and ``chamfer_m``
    come from the recording (None without one). ``error`` is set for a failed run (its
    series may be empty).
    """

    path: Path
    source: str  # "sim" (a run folder) or "real" (a loose CSV log)
    condition: Condition
    variant: str = ""  # other overrides (sim) or the sub-folder of a CSV log
    seed: int | None = None
    sweep: str | None = None  # experiment name from Hydra's choices
    t_max: float = math.nan
    time_s: FloatArray = field(default_factory=lambda: np.empty(0))
    iou: FloatArray = field(default_factory=lambda: np.empty(0))
    max_height_m: FloatArray = field(default_factory=lambda: np.empty(0))
    iteration: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    chamfer_m: FloatArray | None = None
    actions: list[str | None] | None = None
    stop_reason: str | None = None
    error: str | None = None

    @property
    def failed(self) -> bool:
        return self.error is not None

    def _last(self, values: FloatArray) -> float:
        valid = values[~np.isnan(values)] if values.size else values
        return float(valid[-1]) if valid.size else math.nan

    @property
    def initial_iou(self) -> float:
        valid = self.iou[~np.isnan(self.iou)] if self.iou.size else self.iou
        return float(valid[0]) if valid.size else math.nan

    @property
    def final_iou(self) -> float:
        return self._last(self.iou)

    @property
    def max_iou(self) -> float:
        return float(np.nanmax(self.iou)) if np.any(~np.isnan(self.iou)) else math.nan

    @property
    def final_max_height_m(self) -> float:
        return self._last(self.max_height_m)

    @property
    def final_chamfer_m(self) -> float:
        return math.nan if self.chamfer_m is None else self._last(self.chamfer_m)

    @property
    def rolls(self) -> int:
        """Rolls executed: the last logged iteration (iteration 0 precedes the first)."""
        return int(self.iteration[-1]) if self.iteration.size else 0

    @property
    def end_reason(self) -> str:
        """Why the run ended: the recorded stop reason, else what the log shows."""
        if self.stop_reason:
            return self.stop_reason
        if not self.time_s.size:
            return "no iterations logged"
        if math.isnan(self.t_max) or self._last(self.time_s) >= self.t_max:
            return "time limit"
        return "before t_max (reason not logged)"

    @property
    def stopped_early(self) -> bool:
        """Ended before its time (or roll) limit, for whatever reason."""
        return not self.end_reason.startswith(_STOPS_AT_LIMIT)

    @property
    def shrink_used(self) -> bool | None:
        """Whether any iteration executed a shrink action (None: not recorded)."""
        if self.actions is None:
            return None
        return any(a is not None and a.startswith("shrink") for a in self.actions)


@dataclass
class Collection:
    """Everything found under the folders of a report."""

    runs: list[RunData] = field(default_factory=list)
    skipped: list[tuple[Path, str]] = field(default_factory=list)
    duplicates: list[Path] = field(default_factory=list)

    def skip(self, path: Path, reason: str) -> None:
        self.skipped.append((path, reason))
        warnings.warn(f"{path}: skipped: {reason}", stacklevel=3)


def target_from_radius(radius_px: float | None) -> str:
    """Paper target name for a detected circle radius, as the original's log file names
    round it (1 px = 1 mm at the plate): nearest of T3.5/T4.0/T4.5 within 0.3 inch."""
    if radius_px is None or not math.isfinite(radius_px):
        return "unknown"
    return target_from_inches(2.0 * radius_px / 25.4)


def _condition_from_log(log: RunLog) -> Condition:
    return Condition(
        material=log.material or "unknown",
        start_point=log.start_method or "unknown",
        end_point=log.end_method or "unknown",
        shrink=log.shrink,
        target=target_from_radius(log.target_radius_px),
    )


def target_from_inches(inches: float) -> str:
    """Paper target name of a circle diameter: nearest of T3.5/T4.0/T4.5 within 0.3 in."""
    name, size = min(TARGET_INCHES.items(), key=lambda kv: abs(kv[1] - inches))
    return name if abs(size - inches) <= 0.3 else f"d{inches:.1f}in"


def _condition_from_config(config: dict[str, Any], choices: dict[str, str]) -> Condition:
    """The factors as chosen on Hydra's command line / defaults (``choices``), else the
    plugin names in the resolved config (a target circle by its diameter)."""
    values = []
    for factor in FACTORS:
        section = config.get(factor)
        name = section.get("name") if isinstance(section, dict) else None
        if factor in choices:
            values.append(choices[factor])
        elif factor == "target" and isinstance(section, dict) and "diameter_in" in section:
            values.append(target_from_inches(float(section["diameter_in"])))
        else:
            values.append(str(name) if name else "unknown")
    return Condition(*values)


def _variant(overrides: list[str]) -> str:
    """The command-line overrides that are not a factor, the seed or the experiment."""
    kept = []
    for item in overrides:
        key = item.lstrip("+~").split("=", 1)[0]
        if key not in _NOT_VARIANT and not key.startswith("hydra"):
            kept.append(item)
    return ",".join(sorted(kept))


def _load_yaml(path: Path) -> Any:
    return OmegaConf.to_container(OmegaConf.load(path), resolve=False)


def _hydra_info(folder: Path) -> tuple[dict[str, Any] | None, list[str], dict[str, str]]:
    """Resolved config, task overrides and config-group choices of a Hydra job folder."""
    hydra_dir = folder / ".hydra"
    config: dict[str, Any] | None = None
    overrides: list[str] = []
    choices: dict[str, str] = {}
    if (hydra_dir / "config.yaml").is_file():
        loaded = _load_yaml(hydra_dir / "config.yaml")
        config = loaded if isinstance(loaded, dict) else None
    if (hydra_dir / "overrides.yaml").is_file():
        loaded = _load_yaml(hydra_dir / "overrides.yaml")
        overrides = [str(o) for o in loaded] if isinstance(loaded, list) else []
    if (hydra_dir / "hydra.yaml").is_file():
        loaded = _load_yaml(hydra_dir / "hydra.yaml")
        found = loaded.get("hydra", {}).get("runtime", {}).get("choices", {})
        if isinstance(found, dict):
            choices = {str(k): str(v) for k, v in found.items() if v not in (None, "null")}
    return config, overrides, choices


def _recording_file(folder: Path) -> Path | None:
    files = sorted(folder.glob("*.mcap"))
    return files[0] if files else None


def _apply_recording(run: RunData, rec: Recording) -> None:
    by_iteration = {r.iteration: r for r in rec.records}
    iterations = [int(i) for i in run.iteration] if run.iteration.size else sorted(by_iteration)
    run.actions = [
        None if by_iteration.get(i) is None else by_iteration[i].action for i in iterations
    ]
    chamfer = []
    for i in iterations:
        record = by_iteration.get(i)
        chamfer.append(
            math.nan if record is None or record.metrics is None else record.metrics.chamfer
        )
    run.chamfer_m = np.asarray(chamfer, dtype=np.float64)
    last = rec.records[-1] if rec.records else None
    run.stop_reason = rec.stop_reason or (None if last is None else last.stop_reason)
    if not rec.complete and run.stop_reason is None:
        run.stop_reason = "recording not closed (run killed or still running)"


def load_run_folder(folder: Path, out: Collection) -> RunData | None:
    """The run in a ``dough run`` output folder (None and a skip note if unreadable)."""
    try:
        config, overrides, choices = _hydra_info(folder)
    except Exception as exc:  # a cut or foreign YAML file in .hydra/
        out.skip(folder / ".hydra", f"unreadable Hydra files ({type(exc).__name__}: {exc})")
        config, overrides, choices = None, [], {}
    log: RunLog | None = None
    log_path = folder / "log.csv"
    if log_path.is_file():
        try:
            log = read_log(log_path)
        except LogError as exc:
            out.skip(log_path, str(exc).removeprefix(f"{log_path}: "))
    error = None
    if (folder / ERROR_FILE).is_file():
        error = error_summary((folder / ERROR_FILE).read_text(errors="replace"))
    if config is not None:
        condition = _condition_from_config(config, choices)
    elif log is not None:
        condition = _condition_from_log(log)
    else:
        if error is None and not log_path.is_file():
            out.skip(folder, "no log.csv and no .hydra/config.yaml: not a run folder")
        if error is None:
            return None
        condition = Condition(*("unknown",) * len(FACTORS))
    cfg = config or {}
    seed = cfg.get("seed", None if log is None else log.params.get("seed"))
    run = RunData(
        path=folder,
        source="sim",
        condition=condition,
        variant=_variant(overrides),
        seed=None if seed is None else int(seed),
        sweep=choices.get("experiment"),
        t_max=float(cfg.get("t_max", math.nan if log is None else log.t_max)),
        error=error,
    )
    if log is not None:
        _apply_log(run, log)
    elif error is None:
        run.error = (
            "no readable log.csv (still running, or stopped before its first iteration)"
            if not log_path.is_file()
            else "log.csv unreadable"
        )
    recording = _recording_file(folder)
    if recording is not None:
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", RecordingWarning)
                rec = read_recording(recording, frames=False, observations=False)
            for w in caught:
                out.skip(recording, f"partly read: {w.message}")
            _apply_recording(run, rec)
        except Exception as exc:  # RecordingError, or anything a damaged file raises
            reason = str(exc).removeprefix(f"{recording}: ")
            out.skip(recording, reason if isinstance(exc, DoughError) else f"{exc!r}")
    return run


def _apply_log(run: RunData, log: RunLog) -> None:
    run.time_s = log.time_s
    run.iou = log.iou
    run.max_height_m = log.max_height_m
    run.iteration = log.iteration


def load_csv_log(path: Path, variant: str, out: Collection) -> RunData | None:
    """A loose original-format CSV log (real rig or copied sim log)."""
    try:
        log = read_log(path)
    except LogError as exc:
        out.skip(path, str(exc).removeprefix(f"{path}: "))
        return None
    seed = log.params.get("seed")
    run = RunData(
        path=path,
        source="real" if seed is None else "sim",
        condition=_condition_from_log(log),
        variant=variant,
        seed=None if seed is None else int(seed),
        t_max=log.t_max,
    )
    _apply_log(run, log)
    return run


def _is_report_folder(folder: Path) -> bool:
    """An earlier report's output (not read, not warned about)."""
    return (folder / "report.md").is_file() and (folder / "report.json").is_file()


def _is_run_folder(folder: Path) -> bool:
    return (folder / ".hydra").is_dir() or (folder / "log.csv").is_file()


def collect(
    roots: list[Path], exclude: Path | None = None, progress: Progress | None = None
) -> Collection:
    """Every run under ``roots`` (run folders, sweeps, folders of CSV logs); ``progress``
    counts the runs read (its total is set once the folders are listed).

    Sim runs with the same condition, variant and seed are the same deterministic run
    (B repeats A's runs): only the first is kept, the others are listed as duplicates.
    """
    out = Collection()
    excluded = None if exclude is None else exclude.resolve()
    found: list[tuple[Path, str | None]] = []  # a run folder (None) or a CSV log's variant
    for root in roots:
        if not root.exists():
            raise ReportError(f"{root}: no such file or folder; give a run, sweep or log folder")
        if root.is_file():
            if root.suffix == ".csv":
                found.append((root, ""))
            else:
                out.skip(root, "not a run log (.csv) or run folder")
            continue
        for folder, dirs, files in os.walk(root):
            here = Path(folder)
            dirs[:] = sorted(d for d in dirs if not d.startswith("."))
            if _is_report_folder(here) or (excluded is not None and here.resolve() == excluded):
                dirs[:] = []
                continue
            if _is_run_folder(here):
                dirs[:] = []
                found.append((here, None))
                continue
            variant = "" if here == root else here.relative_to(root).as_posix()
            for name in sorted(files):
                path = here / name
                if name.startswith(".") or name in _KNOWN_FILES:
                    continue
                if name.endswith(".csv"):
                    found.append((path, variant))
                else:
                    out.skip(path, "not a run log (.csv) or run folder")
    if progress is not None:
        progress.total = len(found)
    for path, log_variant in found:
        if log_variant is None:
            _add(out, load_run_folder(path, out))
        else:
            _add(out, load_csv_log(path, log_variant, out))
        if progress is not None:
            progress.update()
    _dedupe(out)
    if not out.runs:
        raise ReportError(
            f"no runs found in {', '.join(map(str, roots))}: give a folder of `dough run` "
            "outputs (run or sweep) or of original-format CSV logs"
        )
    return out


def _add(out: Collection, run: RunData | None) -> None:
    if run is not None:
        out.runs.append(run)


def _dedupe(out: Collection) -> None:
    seen: set[tuple[Condition, str, int]] = set()
    kept = []
    for run in out.runs:
        if run.source == "sim" and run.seed is not None and not run.failed:
            key = (run.condition, run.variant, run.seed)
            if key in seen:
                out.duplicates.append(run.path)
                continue
            seen.add(key)
        kept.append(run)
    out.runs = kept
