"""A real `dough run` killed mid-way (SIGKILL, SIGINT) leaves a recording whose completed
iterations read back and replay without divergence."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pytest

from dough_framework.recording.reader import RecordingWarning, read_recording
from dough_framework.workflows.replay import check_replay

SMALL = ["+resolution=qvga"]  # conf/resolution/qvga.yaml


def start_run(folder: Path) -> subprocess.Popen[bytes]:
    # far more rolls than the test waits for, so that the signal always lands mid-run
    long = ["max_rolls=1000", "t_max=100000.0"]
    overrides = ["observers=[recorder]", *long, f"hydra.run.dir={folder}", *SMALL]
    code = f"from dough_framework.app import main; main({overrides!r})"
    return subprocess.Popen([sys.executable, "-W", "ignore", "-c", code])


def wait_for_rows(folder: Path, rows: int, proc: subprocess.Popen[bytes]) -> None:
    """Until log.csv has ``rows`` iteration rows (each written when its plan is)."""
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
