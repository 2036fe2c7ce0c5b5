"""`dough report` over the real exp01 logs and over folders with foreign or cut files."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from reference_data import EXP01

from dough_framework.recording.csv_log import LogWriter
from dough_framework.report.build import build_report
from dough_framework.report.runs import ReportError, target_from_radius
from dough_framework.report.stats import mean_std
from dough_framework.types import IterationRecord, Metrics

#: Final IoU, mean +- population std over 3 runs, from the reference README.
README_TABLE = {
    ("play_doh", "centroid_2d"): (0.607, 0.062),
    ("play_doh", "centroid_3d"): (0.603, 0.090),
    ("play_doh", "highest_point"): (0.676, 0.094),
    ("plasticine", "centroid_2d"): (0.465, 0.043),
    ("plasticine", "centroid_3d"): (0.451, 0.050),
    ("plasticine", "highest_point"): (0.620, 0.122),
    ("kinetic_sand", "centroid_2d"): (0.369, 0.121),
    ("kinetic_sand", "centroid_3d"): (0.506, 0.129),
    ("kinetic_sand", "highest_point"): (0.339, 0.077),
}


def _exp01() -> Path:
    if not EXP01.is_dir():
        pytest.skip(f"reference logs not found at {EXP01}")
    return EXP01


def _build(roots: list[Path], out: Path) -> dict:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return build_report(roots, out).data


def test_real_exp01_reproduces_the_reference_table(tmp_path: Path) -> None:
    data = _build([_exp01()], tmp_path / "rep")
    groups = {
        (g["condition"]["material"], g["condition"]["start_point"]): g
        for g in data["experiments"]["A"]["groups"]
        if g["source"] == "real" and not g["variant"]
    }
    assert set(groups) == set(README_TABLE)
    for key, (mean, std) in README_TABLE.items():
        g = groups[key]
        assert g["runs"] == 3, key
        assert g["condition"]["target"] == "t4_0"  # 3.9 and 4.1 inch detections are T4.0
        assert round(g["final_iou_mean"], 3) == mean, key
        assert round(g["final_iou_std"], 3) == std, key
        early = g["stopped_early"]
        assert early == (3 if key[0] == "kinetic_sand" else 0), key
    # the README: initial IoU 0.30-0.32; Highest-Point ends near 10 mm on Play-Doh
    assert all(0.28 <= g["initial_iou_mean"] <= 0.32 for g in groups.values())
    assert 8.0 < groups[("play_doh", "highest_point")]["final_max_height_mm_mean"] < 12.0
    # the two special cases the authors left out are read but kept apart
    special = [g for g in data["groups"] if g["variant"] == "special-cases"]
    assert sum(g["runs"] for g in special) == 2
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "0.676 ± 0.094" in md
    for name in ("A_iou.png", "A_height.png", "B_iou.png", "overview.png"):
        assert (tmp_path / "rep" / name).stat().st_size > 1000
    assert json.loads((tmp_path / "rep" / "report.json").read_text()) == data


def test_real_exp01_findings(tmp_path: Path) -> None:
    data = _build([_exp01()], tmp_path / "rep")
    verdicts = {f["claim"].split(" (")[0]: f["holds"] for f in data["findings"]}
    assert verdicts["Highest-Point beats the 2-D/3-D centroids"] is True
    assert verdicts["Play-Doh is easier than plasticine"] is True
    assert verdicts["Kinetic sand is unstable"] is True
    assert all(f["experiment"] in ("A", "B", "E") for f in data["findings"])


def _write_log(path: Path, n: int, seed: int | None, iou0: float = 0.3) -> None:
    params = {
        "material": "plasticine",
        "start_method": "centroid-3d",
        "end_method": "current",
        "enable_shrink": True,
        "side_shrink": True,
        "termination_condition": "time",
        "termination_value": 60.0,
        "target_shape": {"type": "circle", "params": {"center": [320, 240], "radius": 57}},
    }
    if seed is not None:
        params["seed"] = seed
    writer = LogWriter(path, params)
    for i in range(n):
        m = Metrics(iou0 + 0.01 * i, iou0 + 0.01 * i, 0.018 - 0.0002 * i, 0.01, 0.003, 1)
        writer.write(IterationRecord(i, 6.9 * i, m, 0.015, None))
    writer.close()


def test_foreign_and_truncated_files_are_named_and_skipped(tmp_path: Path) -> None:
    logs = tmp_path / "logs"
    logs.mkdir()
    _write_log(logs / "good.csv", 10, None)
    _write_log(logs / "full.csv", 5, None, iou0=0.4)  # ends at 27.6 s of 60
    cut = (logs / "full.csv").read_bytes()
    (logs / "cut.csv").write_bytes(cut[: cut.rfind(b",", 0, len(cut) - 30)])  # mid-row
    (logs / "foreign.csv").write_text("a,b,c\n1,2,3\n")
    (logs / "notes.txt").write_text("not a log\n")
    (logs / "empty.csv").write_bytes(b"")
    with pytest.warns(UserWarning) as caught:
        data = build_report([logs], tmp_path / "rep").data
    skipped = {Path(s["path"]).name: s["reason"] for s in data["skipped"]}
    assert set(skipped) == {"cut.csv", "foreign.csv", "notes.txt", "empty.csv"}
    assert "row" in skipped["cut.csv"]
    assert all(any(name in str(w.message) for w in caught) for name in skipped)
    assert {Path(r["path"]).name for r in data["runs"]} == {"good.csv", "full.csv"}
    (group,) = data["groups"]
    assert group["condition"] == {
        "material": "plasticine",
        "start_point": "centroid_3d",
        "end_point": "current",
        "shrink": "side",
        "target": "t4_5",  # radius 57 px: 4.49 inch
    }
    assert group["final_iou_mean"] == pytest.approx((0.39 + 0.44) / 2)
    assert group["final_iou_std"] == pytest.approx(0.025)
    assert group["stopped_early"] == 1
    assert group["stop_reasons"] == {"before t_max (reason not logged)": 1}
    assert (group["rolls_min"], group["rolls_max"]) == (4, 9)
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "## Skipped files" in md and "notes.txt" in md


def test_nothing_readable_is_an_error(tmp_path: Path) -> None:
    (tmp_path / "x.txt").write_text("hello")
    with pytest.raises(ReportError, match="no runs found"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        build_report([tmp_path], tmp_path / "rep")
    with pytest.raises(ReportError, match="no such file or folder"):
        build_report([tmp_path / "missing"], tmp_path / "rep")


def test_population_std_and_target_names() -> None:
    assert mean_std([1.0, 2.0, 3.0, math.nan]) == pytest.approx((2.0, float(np.std([1, 2, 3]))))
    assert all(math.isnan(v) for v in mean_std([]))
    assert [target_from_radius(r) for r in (44.5, 50, 52, 57.5)] == ["t3_5", "t4_0", "t4_0", "t4_5"]
    assert target_from_radius(80) == "d6.3in"
