"""Sweeps with `dough run -m`: a failing run does not stop the others, progress is
reported, and `dough report` lists the failure; the same sweep on a local Ray instance."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from dough_framework.app import SWEEP_FAILED
from dough_framework.experiments.sweep_progress import read_sweep
from dough_framework.report.build import build_report

#: A small, fast run: half-resolution camera, one roll, only the recorder (log.csv and
#: recording).
SMALL = ["+resolution=qvga", "observers=[recorder]", "max_rolls=1"]


def _dough(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "dough_framework.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _report(folder: Path, out: Path) -> dict:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return build_report([folder], out).data


@pytest.mark.slow
def test_sweep_with_a_failing_run_finishes_and_reports_it(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    proc = _dough(
        "run",
        "-m",
        *SMALL,
        "material.bow_wave=0.2,0.3,1.5",  # 1.5 is refused inside the task: bow_wave < 1
        "hydra/launcher=local",
        "hydra/callbacks=sweep_progress",
        f"hydra.sweep.dir={sweep}",
        "hydra.sweep.subdir=${hydra.job.override_dirname}",
    )
    assert proc.returncode == SWEEP_FAILED, proc.stderr[-3000:]  # and names the failed job
    assert "1 run(s) of the sweep failed: " in proc.stderr and "bow_wave=1.5" in proc.stderr
    state = read_sweep(sweep)
    assert (state.total, state.count("done"), state.count("failed")) == (3, 2, 1)
    (failed,) = [j for j in state.jobs if j.state == "failed"]
    assert "bow_wave=1.5" in failed.path.name and "bow_wave" in (failed.error or "")
    assert "3/3 finished, 1 failed, 0 running, 0 waiting" in proc.stderr
    status = _dough("sweep-status", str(sweep))
    assert status.returncode == 0 and "3/3 finished, 1 failed" in status.stdout
    assert "failed: " in status.stdout and "bow_wave=1.5" in status.stdout

    # a foreign file beside the runs, and one run's recording cut in half
    (sweep / "notes.bin").write_bytes(b"\x00\x01 not a run")
    ok_jobs = sorted(j.path for j in state.jobs if j.state == "done")
    mcap = ok_jobs[0] / "recording.mcap"
    mcap.write_bytes(mcap.read_bytes()[: mcap.stat().st_size // 2])

    data = _report(sweep, tmp_path / "report")
    skipped = {Path(s["path"]): s["reason"] for s in data["skipped"]}
    assert set(skipped) == {sweep / "notes.bin", mcap}
    assert "truncated" in skipped[mcap]
    assert len(data["runs"]) == 2
    cut = next(r for r in data["runs"] if Path(r["path"]) == ok_jobs[0])
    assert cut["ended"].startswith("recording not closed") and cut["rolls"] == 1
    variants = sorted(r["variant"] for r in data["runs"])  # the overrides, factors aside
    assert [v.split(",")[1] for v in variants] == ["material.bow_wave=0.2", "material.bow_wave=0.3"]
    assert all(v.startswith("+resolution=qvga,") and "seed" not in v for v in variants)
    whole = next(r for r in data["runs"] if Path(r["path"]) == ok_jobs[1])
    assert whole["rolls"] == 1 and whole["ended"] == "max rolls"
    assert whole["shrink_used"] is False  # the actions were recorded
    (fail,) = data["failed"]
    assert "bow_wave=1.5" in fail["path"] and "bow_wave" in fail["error"]
    md = (tmp_path / "report" / "report.md").read_text()
    assert "## Failed runs" in md and "bow_wave" in md.split("## Failed runs")[1]


@pytest.mark.slow
def test_single_run_report_from_the_command_line(tmp_path: Path) -> None:
    run = tmp_path / "run"
    proc = _dough("run", *SMALL, f"hydra.run.dir={run}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    proc = _dough("report", str(run), "--out", str(run / "report"))
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "1 runs, 0 failed" in proc.stdout
    data = json.loads((run / "report" / "report.json").read_text())
    (r,) = data["runs"]
    assert r["condition"]["target"] == "t4_0" and r["seed"] == 0 and r["rolls"] == 1
    assert 0.0 < r["initial_iou"] <= r["max_iou"] <= 1.0
    assert (run / "report" / "overview.png").is_file()
    # reporting again over the same folder skips the report inside it
    assert _dough("report", str(run), "--out", str(run / "report")).returncode == 0


@pytest.mark.slow
@pytest.mark.skipif(
    importlib.util.find_spec("hydra_plugins.hydra_ray_launcher") is None
    or importlib.util.find_spec("ray") is None,
    reason="hydra-ray-launcher not installed (pip install 'dough-framework[ray]')",
)
def test_sweep_on_a_local_ray_instance(tmp_path: Path) -> None:
    sweep = tmp_path / "ray"
    proc = _dough(
        "run",
        "-m",
        *SMALL,
        "seed=0,1",
        "hydra/launcher=ray_local",
        "hydra/callbacks=sweep_progress",
        f"hydra.sweep.dir={sweep}",
        timeout=400,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "RayLauncher" in proc.stderr
    state = read_sweep(sweep)
    assert (state.total, state.count("done"), state.count("failed")) == (2, 2, 0)
    data = _report(sweep, tmp_path / "report")
    assert sorted(r["seed"] for r in data["runs"]) == [0, 1]
