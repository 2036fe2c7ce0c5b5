"""The report observer: IoU / max-height plot and annotated planned-roll frames."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from dough_framework.plugins.observers.report import Report, ReportParams
from record_samples import context, drive, target

from dough_framework.errors import ConfigError
from dough_framework.overlay import STROKE_BGR, TARGET_BGR, run_rig, to_px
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
    assert names == [f"iter_{i:03d}.png" for i in range(N)]
    rig = run_rig(ctx)
    from record_samples import frame

    rng = np.random.default_rng(0)
    f0 = frame(0, rng)
    for rec in records:
        img = cv2.imread(str(tmp_path / "planned" / f"iter_{rec.iteration:03d}.png"))
        assert img is not None and img.shape == f0.color.shape
        assert rec.plan is not None
        s = np.round(to_px(rig, np.array([rec.plan.start[:2]]), f0)[0]).astype(int)
        assert tuple(img[s[1], s[0]]) == STROKE_BGR  # S is marked
        outline = np.round(to_px(rig, target().outline, f0)).astype(int)
        on_outline = [tuple(img[v, u]) == TARGET_BGR for u, v in outline if 30 < v < img.shape[0]]
        assert np.mean(on_outline) > 0.3  # the target outline is drawn


def test_report_refuses_paths_outside_the_run_folder(
    tmp_path: Path, pm: DoughPluginManager
) -> None:
    with pytest.raises(ConfigError, match="plain name"):
        Report(ReportParams(name="report", plot="../x.png"), context(tmp_path, pm=pm))


def test_report_can_skip_frames(tmp_path: Path, pm: DoughPluginManager) -> None:
    ctx = context(tmp_path, pm=pm)
    drive(Report(ReportParams(name="report", frames=""), ctx), ctx, 2)
    assert (tmp_path / "report.png").is_file() and not (tmp_path / "planned").exists()
