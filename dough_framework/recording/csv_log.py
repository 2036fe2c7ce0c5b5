"""Per-run CSV logs in the original rig's format, written by sim runs and read from both.

Row 1 is one quoted JSON cell with the run's parameters (``material``,
``start_method``, ``end_method``, ``enable_shrink``, ``side_shrink``,
``termination_condition``, ``termination_value``, ``target_shape`` {``type``,
``params`` {``center`` [u, v] px, ``radius`` px}}, ...); row 2 is :data:`HEADER`;
then one row per iteration (iteration 0 is before the first roll). The original wrote
names with dashes (``play-doh``, ``centroid-2d``); :class:`RunLog` gives the
framework's plugin names (``play_doh``, ``centroid_2d``).
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np

from dough_framework.errors import DoughError
from dough_framework.types import FloatArray, IterationRecord, Target

HEADER = ["Iteration", "Time (s)", "IoU", "Max dough height (m)", "Dough height at S (m)"]


class LogError(DoughError):
    """A run log (CSV) is unreadable or not in the original rig's format."""


def _dashed(name: Any) -> str:
    return str(name or "").replace("_", "-")


def _section_name(config: dict[str, Any], key: str, default: str) -> str:
    section = config.get(key)
    return str(section.get("name", default)) if isinstance(section, dict) else default


def log_params(config: dict[str, Any], target: Target | None) -> dict[str, Any]:
    """Row 1 of a log: the original's run parameters from a resolved run config.

    The target shape is the original's circle when the target knows its pixel centre
    and radius (``center_px``/``radius_px`` params), else its name and params as they are.
    No wall-clock start time is written: logs of identical runs are identical.
    """
    shrink = _section_name(config, "shrink", "disabled")
    shape: dict[str, Any] | None = None
    if target is not None:
        p = target.params
        if "center_px" in p and "radius_px" in p:
            shape = {
                "type": "circle",
                "params": {"center": p["center_px"], "radius": p["radius_px"]},
            }
        else:
            shape = {"type": target.name, "params": dict(p)}
    return {
        "material": _dashed(_section_name(config, "material", "")),
        "start_method": _dashed(_section_name(config, "start_point", "")),
        "end_method": _dashed(_section_name(config, "end_point", "")),
        "enable_shrink": shrink != "disabled",
        "side_shrink": shrink == "side",
        "termination_condition": "time",
        "termination_value": float(config.get("t_max", 300.0)),
        "iou_min": config.get("iou_min"),
        "max_rolls": config.get("max_rolls"),
        "seed": config.get("seed"),
        "target_shape": shape,
    }


def _cell(value: float | None) -> str:
    return "" if value is None else repr(float(value))


class LogWriter:
    """Writes a run log row by row, flushing each row (a killed run keeps its rows)."""

    def __init__(self, path: Path, params: dict[str, Any]) -> None:
        self.path = path
        self._file: IO[str] = open(path, "w", newline="")  # noqa: SIM115 (closed in close())
        self._csv = csv.writer(self._file)
        self._csv.writerow([json.dumps(params, default=_plain_number)])
        self._csv.writerow(HEADER)
        self._file.flush()

    def write(self, record: IterationRecord) -> None:
        """One iteration's row: the paper's pixel IoU, max height and height at S."""
        m = record.metrics
        self._csv.writerow(
            [
                str(record.iteration),
                _cell(record.time_s),
                "" if m is None else _cell(m.iou_px),
                "" if m is None else _cell(m.max_height),
                _cell(record.height_at_s),
            ]
        )
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def _plain_number(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON data")


@dataclass
class RunLog:
    """One run log, from the real rig or a simulated run.

    Arrays have one entry per iteration; a missing value (no metrics, no plan) is NaN.
    """

    path: Path
    params: dict[str, Any]
    material: str
    start_method: str
    end_method: str
    shrink: str  # disabled / forward / side
    t_max: float
    target_center_px: tuple[float, float] | None
    target_radius_px: float | None
    iteration: np.ndarray
    time_s: FloatArray
    iou: FloatArray
    max_height_m: FloatArray
    height_at_s_m: FloatArray

    @property
    def final_iou(self) -> float:
        """IoU of the last iteration that has one (NaN when none has)."""
        valid = self.iou[~np.isnan(self.iou)]
        return float(valid[-1]) if valid.size else math.nan


def _float(text: str) -> float:
    return math.nan if text.strip() == "" else float(text)


def _target(params: dict[str, Any]) -> tuple[tuple[float, float] | None, float | None]:
    shape = params.get("target_shape") or {}
    p = shape.get("params") or {} if isinstance(shape, dict) else {}
    center = p.get("center")
    radius = p.get("radius")
    c = None if center is None else (float(center[0]), float(center[1]))
    return c, None if radius is None else float(radius)


def read_log(path: str | Path) -> RunLog:
    """Read one CSV log (real exp01 or simulated); raises :class:`LogError`."""
    path = Path(path)
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise LogError(f"{path}: cannot read run log: {exc}") from None
    if len(rows) < 2 or len(rows[0]) != 1:
        raise LogError(f"{path}: not a run log (row 1 must be one JSON cell of run parameters)")
    try:
        params = json.loads(rows[0][0])
    except json.JSONDecodeError as exc:
        raise LogError(f"{path}: row 1 is not JSON: {exc}") from None
    if not isinstance(params, dict):
        raise LogError(f"{path}: row 1 is not a JSON object of run parameters")
    if rows[1] != HEADER:
        raise LogError(f"{path}: row 2 is {rows[1]}, expected {HEADER}")
    body = [r for r in rows[2:] if r]
    try:
        cols = [[_float(r[i]) for r in body] for i in range(len(HEADER))]
    except (ValueError, IndexError):
        bad = next(i for i, r in enumerate(body) if len(r) != len(HEADER) or not _parses(r))
        raise LogError(f"{path}: row {bad + 3} is not {len(HEADER)} numbers: {body[bad]}") from None
    shrink = "disabled"
    if params.get("enable_shrink"):
        shrink = "side" if params.get("side_shrink") else "forward"
    center, radius = _target(params)
    return RunLog(
        path=path,
        params=params,
        material=str(params.get("material", "")).replace("-", "_"),
        start_method=str(params.get("start_method", "")).replace("-", "_"),
        end_method=str(params.get("end_method", "")).replace("-", "_"),
        shrink=shrink,
        t_max=float(params.get("termination_value", math.nan)),
        target_center_px=center,
        target_radius_px=radius,
        iteration=np.asarray(cols[0], dtype=np.int64),
        time_s=np.asarray(cols[1]),
        iou=np.asarray(cols[2]),
        max_height_m=np.asarray(cols[3]),
        height_at_s_m=np.asarray(cols[4]),
    )


def _parses(row: list[str]) -> bool:
    try:
        [_float(c) for c in row]
    except ValueError:
        return False
    return True


def read_logs(folder: str | Path, pattern: str = "*.csv") -> list[RunLog]:
    """Every log matching ``pattern`` in ``folder`` (not recursive), sorted by name."""
    folder = Path(folder)
    if not folder.is_dir():
        raise LogError(f"{folder}: no such folder of run logs")
    return [read_log(p) for p in sorted(folder.glob(pattern))]
