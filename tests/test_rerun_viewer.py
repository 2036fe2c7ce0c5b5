"""The rerun observer writes an .rrd that rerun's own reader reads back."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from dough_framework.plugins.observers.rerun_viewer import RerunParams, RerunViewer
from record_samples import context, drive
from rerun.chunk import RrdReader

from dough_framework.errors import ConfigError
from dough_framework.plugin_manager import build_plugin_manager

N = 4


def columns(path: Path) -> dict[str, dict[str, list]]:
    """entity path -> column name -> values (all chunks of the first recording)."""
    out: dict[str, dict[str, list]] = {}
    for chunk in RrdReader(path).stream():
        batch = chunk.to_record_batch()
        cols = out.setdefault(chunk.entity_path, {})
        for name in batch.schema.names:
            cols.setdefault(name, []).extend(batch.column(name).to_pylist())
    return out


@pytest.fixture(scope="module")
def rrd(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list]:
    folder = tmp_path_factory.mktemp("rerun")
    ctx = context(folder, pm=build_plugin_manager())
    records = drive(RerunViewer(RerunParams(name="rerun"), ctx), ctx, N)
    return folder / "run.rrd", records


def test_rrd_holds_frames_overlays_cloud_path_and_metrics(rrd: tuple[Path, list]) -> None:
    path, records = rrd
    data = columns(path)
    for entity in (
        "/camera/color",
        "/camera/depth",
        "/camera/color/target",
        "/camera/color/dough",
        "/camera/color/stroke",
        "/world/cloud",
        "/world/target",
        "/world/stroke",
        "/world/pin_path",
        "/world/camera",
        "/metrics/iou",
        "/metrics/max_height_mm",
    ):
        assert entity in data, entity
    assert len(data["/camera/color"]["Image:buffer"]) == N
    iou = [v[0] for v in data["/metrics/iou"]["Scalars:scalars"]]
    assert np.allclose(iou, [r.metrics.iou for r in records])
    height = [v[0] for v in data["/metrics/max_height_mm"]["Scalars:scalars"]]
    assert np.allclose(height, [r.metrics.max_height * 1e3 for r in records])
    assert data["/metrics/iou"]["iteration"] == list(range(N))
    seconds = [t.total_seconds() for t in data["/metrics/iou"]["time"]]
    assert np.allclose(seconds, [r.time_s for r in records])
    assert [len(p) for p in data["/world/pin_path"]["LineStrips3D:strips"]] == list(range(1, N))
    clouds = data["/world/cloud"]["Points3D:positions"]
    assert len(clouds) == N and all(len(c) == 80 for c in clouds)


def test_only_logical_timelines(rrd: tuple[Path, list]) -> None:
    data = columns(rrd[0])
    names = {n for cols in data.values() for n in cols}
    assert "iteration" in names and "time" in names
    assert "log_time" not in names and "log_tick" not in names


def test_rerun_needs_a_sink(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="file=NAME.rrd or spawn=true"):
        RerunViewer(RerunParams(name="rerun", file=""), context(tmp_path))
