"""Numeric parameters are checked when the config is built: finite, in the range their
params dataclass declares, the key named in one line; ``dough run`` exits 2 on them."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
import warnings
from pathlib import Path
from typing import Any

import pytest

from dough_framework import cli
from dough_framework.config import RunParams
from dough_framework.errors import ConfigError
from dough_framework.perception.params import PerceptionParams
from dough_framework.planning import PressParams
from dough_framework.plugin_manager import build_plugin_manager
from dough_framework.robot.arm import MotionTiming
from dough_framework.sim.camera_params import CameraParams
from dough_framework.sim.materials import MaterialParams
from dough_framework.sim.world import ArmParams, SceneParams
from dough_framework.validation import BOUNDS, Bounds, check_params

#: The failing cases of issue 13 and the key each message must name.
BAD_RUNS = [
    (["seed=-1"], "seed"),
    (["t_max=nan"], "t_max"),
    (["t_max=-5"], "t_max"),
    (["iou_min=nan"], "iou_min"),
    (["press.gain=nan"], "press.gain"),
    (["press.gain=-5"], "press.gain"),
    (["actuator.timing.roll_s=0"], "actuator.timing.roll_s"),
    (["actuator.timing.roll_s=-1"], "actuator.timing.roll_s"),
    (["perception.voxel_size_m=0"], "perception.voxel_size_m"),
    (["perception.voxel_size_m=nan"], "perception.voxel_size_m"),
    (["material.sink_slope=inf"], "material.sink_slope"),
    (["target.diameter_in=nan"], "target.diameter_in"),
    (["sensor.camera.width=100000", "sensor.camera.height=100000"], "sensor.camera."),
    (["start_point.neighbours=0"], "start_point.neighbours"),
]


def _plugin_params() -> list[type]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pm = build_plugin_manager()
    kinds = ("start_points", "end_points", "shrink", "sensors", "actuators", "targets", "rigs")
    return [e.config for kind in kinds for e in pm.registry(kind).entries()]


SCHEMAS = sorted(
    {
        RunParams,
        PerceptionParams,
        CameraParams,
        MotionTiming,
        MaterialParams,
        PressParams,
        SceneParams,
        ArmParams,
        *_plugin_params(),
    },
    key=lambda c: c.__qualname__,
)


def _outside(bounds: Bounds) -> list[float]:
    """Values just outside each declared bound, and the non-finite ones."""
    out = [math.nan, math.inf, -math.inf]
    if bounds.ge is not None:
        out.append(bounds.ge - max(abs(bounds.ge), 1.0) * 1e-3)
    if bounds.gt is not None:
        out.append(bounds.gt)
    if bounds.le is not None:
        out.append(bounds.le + max(abs(bounds.le), 1.0) * 1e-3)
    if bounds.lt is not None:
        out.append(bounds.lt)
    return out


def _bounded_fields() -> list[tuple[type, str, Bounds]]:
    return [
        (schema, f.name, f.metadata[BOUNDS])
        for schema in SCHEMAS
        for f in dataclasses.fields(schema)
        if BOUNDS in f.metadata
    ]


def test_every_schema_accepts_its_defaults() -> None:
    for schema in SCHEMAS:
        check_params(schema())  # and __post_init__ ran on construction


@pytest.mark.parametrize(
    ("schema", "name", "bounds"),
    _bounded_fields(),
    ids=[f"{s.__name__}.{n}" for s, n, _ in _bounded_fields()],
)
def test_a_value_outside_the_declared_range_is_refused_by_name(
    schema: type, name: str, bounds: Bounds
) -> None:
    default = getattr(schema(), name)
    for bad in _outside(bounds):
        value: Any = [bad] * len(default) if isinstance(default, list) else bad
        with pytest.raises(ConfigError, match=rf"\b{name}\b") as err:
            schema(**{name: value})
        assert "\n" not in str(err.value)


def test_a_list_of_the_wrong_length_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"perception\.crop_min has 2 values; it needs 3"):
        PerceptionParams(crop_min=[0.0, 0.0])


def test_unbounded_floats_must_still_be_finite() -> None:
    with pytest.raises(ConfigError, match=r"press\.z_contact = nan"):
        PressParams(z_contact=math.nan)


def _run(overrides: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> int:
    """``dough run`` in this process (the same entry point as the command)."""
    try:
        code = cli.main(["run", *overrides, f"hydra.run.dir={tmp_path}", "observers=[]"])
    except SystemExit as exc:
        code = int(exc.code or 0)
    return code


@pytest.mark.parametrize(("overrides", "key"), BAD_RUNS, ids=[" ".join(o) for o, _ in BAD_RUNS])
def test_dough_run_refuses_bad_numbers_in_one_line(
    overrides: list[str], key: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = _run(overrides, tmp_path, capsys)
    err = [line for line in capsys.readouterr().err.splitlines() if "warning:" not in line]
    assert code == 2
    assert len(err) == 1 and err[0].startswith("dough run: error: ") and key in err[0], err
    assert not (tmp_path / "recording.mcap").exists()  # refused before anything ran


def test_the_command_exits_2_without_a_traceback(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "dough_framework.cli", "run", "t_max=nan", "seed=3"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "t_max = nan" in proc.stderr
