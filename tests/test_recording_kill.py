"""A real `dough run` killed mid-way (SIGKILL, SIGINT) leaves a recording whose completed
iterations read back and replay without divergence, and a CSV log that agrees with it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from dough_framework.errors import RecordingError
from dough_framework.recording.csv_log import LogError, read_log
from dough_framework.recording.reader import RecordingWarning, read_recording
from dough_framework.workflows.replay import check_replay

SMALL = ["+resolution=qvga"]  # conf/resolution/qvga.yaml


def start_run(folder: Path) -> subprocess.Popen[bytes]:
    # far more rolls than the test waits for, so that the signal always lands mid-run
    long = ["max_rolls=1000", "t_max=100000.0"]
    overrides = ["observers=[recorder]", *long, f"hydra.run.dir={folder}", *SMALL]
    # a shell starts background jobs with SIGINT ignored, and Python keeps it so: give the
    # run the terminal's default, so that the test also holds under `cmd &` or nohup
    code = (
        "import signal; signal.signal(signal.SIGINT, signal.default_int_handler); "
        f"from dough_framework.app import main; main({overrides!r})"
    )
    return subprocess.Popen([sys.executable, "-W", "ignore", "-c", code])


def wait_for_rows(folder: Path, rows: int, proc: subprocess.Popen[bytes]) -> None:
    """Until log.csv has ``rows`` iteration rows (each written when the recording holds
    its iteration)."""
    deadline = time.monotonic() + 120
    log = folder / "log.csv"
    while time.monotonic() < deadline:
        if log.is_file() and len(log.read_text().splitlines()) >= 2 + rows:
            return
        if proc.poll() is not None:
            pytest.fail(f"the run ended early with exit code {proc.returncode}")
        time.sleep(0.05)
    proc.kill()
    pytest.fail("the run did not reach the iterations to interrupt")


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT], ids=["SIGKILL", "SIGINT"])
def test_interrupted_run_keeps_completed_iterations(tmp_path: Path, sig: signal.Signals) -> None:
    proc = start_run(tmp_path)
    wait_for_rows(tmp_path, 4, proc)
    os.kill(proc.pid, sig)
    proc.wait(timeout=60)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rec = read_recording(tmp_path / "recording.mcap")
    assert len(rec.records) >= 3 and len(rec.frames) >= len(rec.records)
    assert [r.iteration for r in rec.records] == list(range(len(rec.records)))
    if sig == signal.SIGKILL:
        assert not rec.complete and any("truncated" in str(w.message) for w in caught)
    else:
        assert rec.complete and rec.stop_reason == "interrupted"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RecordingWarning)
        report = check_replay(tmp_path / "recording.mcap")
    assert not report.divergences, "\n".join(map(str, report.divergences))


KILLS = 8  # runs killed at seeded random moments


def csv_rows(folder: Path) -> list[tuple[float, ...]]:
    """(iteration, time, pixel IoU, max height) of every row of log.csv (none when the
    run died before writing it)."""
    try:
        log = read_log(folder / "log.csv")
    except LogError:
        return []
    return list(zip(log.iteration, log.time_s, log.iou, log.max_height_m, strict=True))


def recorded_rows(folder: Path) -> list[tuple[float, ...]]:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RecordingWarning)
            rec = read_recording(folder / "recording.mcap", frames=False, observations=False)
    except RecordingError:  # killed before the run header was written
        return []
    return [
        (r.iteration, r.time_s, r.metrics.iou_px, r.metrics.max_height)
        for r in rec.records
        if r.metrics is not None
    ]


@pytest.mark.slow
def test_sigkill_at_random_moments_leaves_log_and_recording_in_agreement(
    tmp_path: Path,
) -> None:
    """The CSV row of an iteration is written once the recording holds it, so after a
    kill the log has exactly the recording's iterations, or one fewer when the kill
    fell between the two writes (microseconds; at most once in the whole test)."""
    rng = np.random.default_rng(16)
    behind = 0
    kept = []
    for k in range(KILLS):
        folder = tmp_path / f"kill{k}"
        proc = start_run(folder)
        wait_for_rows(folder, int(rng.integers(0, 4)), proc)
        if k % 2:  # anywhere in an iteration (~0.1 s)
            time.sleep(float(rng.uniform(0.0, 0.3)))
        else:  # the moment a row reaches the log: the sharpest test of the order
            log = folder / "log.csv"
            size = log.stat().st_size
            while log.stat().st_size == size and proc.poll() is None:
                time.sleep(0.0002)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=60)
        logged, recorded = csv_rows(folder), recorded_rows(folder)
        assert recorded[: len(logged)] == logged, f"kill {k}: the log has what was not recorded"
        assert len(recorded) - len(logged) in (0, 1), f"kill {k}"
        behind += len(recorded) - len(logged)
        kept.append(len(recorded))
    assert behind <= 1 and max(kept) >= 1
