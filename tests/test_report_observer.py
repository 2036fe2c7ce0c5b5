"""The report observer: IoU / max-height plot and annotated planned-roll frames."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from dough_framework.plugins.observers.report import Report, ReportParams
from record_samples import context, drive, frame, observation, record, target

from dough_framework.errors import ConfigError
from dough_framework.overlay import run_rig, to_px
from dough_framework.plugin_manager import DoughPluginManager, build_plugin_manager

N = 4


@pytest.fixture(scope="module")
def pm() -> DoughPluginManager:
    return build_plugin_manager()


def test_report_writes_plot_and_annotated_frames(tmp_path: Path, pm: DoughPluginManager) -> None:
    ctx = context(tmp_path, pm=pm)
    records = drive(Report(ReportParams(name="report"), ctx), ctx, N)
    plot = cv2.imread(str(tmp_path / "report.png"))
    assert plot is not None and plot.shape == (600, 700, 3)
    iou_line = np.all(plot == (180, 119, 31), axis=2)  # matplotlib's C0 in BGR
    assert iou_line.sum() > 50
    names = sorted(p.name for p in (tmp_path / "planned").iterdir())
    assert names == [f"iter_{i:03d}.jpg" for i in range(N)]
    rig = run_rig(ctx)
    rng = np.random.default_rng(0)
    for rec in records:
        f = frame(rec.iteration, rng)
        observation(f, rng), record(rec.iteration, f, rng)  # keep the sample stream in step
        img = cv2.imread(str(tmp_path / "planned" / f"iter_{rec.iteration:03d}.jpg"))
        assert img is not None and img.shape == f.color.shape
        change = np.abs(img.astype(int) - f.color.astype(int)).sum(axis=2)
        outline = np.round(to_px(rig, target().outline, f)).astype(int)
        on_target = [change[v, u] for u, v in outline]
        untouched = change[-40:, :40]  # bottom-left corner: nothing is drawn there
        assert np.median(on_target) > 150
        assert np.median(untouched) < 40  # JPEG keeps the frame itself
        if rec.plan is None:  # the last iteration stops before planning
            assert rec.stop_reason is not None
            continue
        s, e = np.round(to_px(rig, np.array([rec.plan.start[:2], rec.plan.end[:2]]), f))
        on_stroke = [change[int(v), int(u)] for u, v in np.linspace(s, e, 8)]
        assert np.median(on_stroke) > 150


def test_report_refuses_paths_outside_the_run_folder(
    tmp_path: Path, pm: DoughPluginManager
) -> None:
    with pytest.raises(ConfigError, match="plain name"):
        Report(ReportParams(name="report", plot="../x.png"), context(tmp_path, pm=pm))


def test_report_can_skip_frames(tmp_path: Path, pm: DoughPluginManager) -> None:
    ctx = context(tmp_path, pm=pm)
    drive(Report(ReportParams(name="report", frames=""), ctx), ctx, 2)
    assert (tmp_path / "report.png").is_file() and not (tmp_path / "planned").exists()
