"""The shared progress display: a bar redrawn in place on a terminal, plain lines
otherwise; count, rate and time left from the steps done so far."""

from __future__ import annotations

import io
import re
import subprocess
import sys
from pathlib import Path

from dough_framework.experiments.sweep_progress import JobState, SweepState, read_sweep
from dough_framework.progress import Progress, duration, time_left_s


class _Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_plain_lines_count_rate_and_time_left() -> None:
    out, clock = io.StringIO(), _Clock()
    with Progress(4, "fit", "evaluations", stream=out, tty=False, clock=clock) as bar:
        for _ in range(3):
            clock.now += 10.0
            bar.update(note="one evaluation")
    lines = out.getvalue().splitlines()
    assert len(lines) == 3 and "\r" not in out.getvalue()
    assert lines[0].startswith("fit: 1/4 evaluations, 10 s/evaluation, 10 s elapsed")
    # 3 done in 30 s: 10 s each, one left
    assert lines[2] == (
        "fit: 3/4 evaluations, 10 s/evaluation, 30 s elapsed, about 10 s left: one evaluation"
    )


def test_plain_lines_of_quick_steps_are_few() -> None:
    out, clock = io.StringIO(), _Clock()
    with Progress(30, "report: reading", "runs", stream=out, tty=False, clock=clock) as bar:
        for _ in range(30):
            clock.now += 0.01
            bar.update()
    lines = out.getvalue().splitlines()
    assert [line.split(",")[0] for line in lines] == [
        "report: reading: 1/30 runs",
        "report: reading: 30/30 runs",
    ]


def test_terminal_bar_redraws_in_place_and_keeps_notes() -> None:
    out, clock = io.StringIO(), _Clock()
    with Progress(2, "tactile", "materials", stream=out, tty=True, clock=clock) as bar:
        clock.now += 1.0
        bar.update(note="play_doh: 5 presses")
        clock.now += 1.0
        bar.update()
    text = out.getvalue()
    draws = re.findall(r"\r\x1b\[K(\[[#-]+\] [^\r\n]*)", text)
    assert draws[0].startswith("[" + "#" * 10 + "-" * 10 + "] tactile: 1/2 materials")
    assert draws[-1].startswith("[" + "#" * 20 + "] tactile: 2/2 materials")
    assert "play_doh: 5 presses\n" in text  # the note stays on its own line
    assert text.endswith("\n")  # closing ends the bar line


def test_unknown_total_and_durations() -> None:
    out, clock = io.StringIO(), _Clock()
    bar = Progress(None, "report: reading", "runs", stream=out, tty=False, clock=clock)
    clock.now += 0.5
    bar.update()
    assert (
        out.getvalue().strip()
        == "report: reading: 1/? runs, 2 runs/s, 0 s elapsed, time left unknown"
    )
    assert time_left_s(0, 10, 5.0) is None and time_left_s(5, 10, 5.0) == 5.0
    assert [duration(s) for s in (7, 65, 7380)] == ["7 s", "1 min 05 s", "2 h 03 min"]


def test_calibrate_help_names_what_it_does_and_the_defaults() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "dough_framework.cli", "calibrate", "-h"],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=Path(__file__).resolve().parents[1],
    )
    assert proc.returncode == 0, proc.stderr
    text = " ".join(proc.stdout.split())
    assert "Nelder-Mead" in text and "progress bar" in text
    assert "simulations per material (default: 30)" in text
    assert "(default: None)" not in text


def test_sweep_line_counts_jobs_and_extrapolates_the_rate() -> None:
    sweep = Path("outputs/experiments/A/2024-05-14_21-16-43")
    jobs = [
        JobState(Path("a"), "done", ended=1010.0),
        JobState(Path("b"), "failed", error="boom", ended=1020.0),
        JobState(Path("c"), "running"),
    ]
    state = SweepState(sweep, total=27, started=1000.0, jobs=jobs)
    # 2 finished in 30 s: 15 s a run, 25 runs left
    assert state.line(now=1030.0) == (
        "sweep A/2024-05-14_21-16-43: 2/27 finished, 1 failed, 1 running, 24 waiting, "
        "15 s/run, 30 s elapsed, about 6 min 15 s left"
    )
    assert state.line(now=1030.0, compact=True) == (
        "sweep A/2024-05-14_21-16-43: 2/27, 1 failed, 1 running, 15 s/run, about 6 min 15 s left"
    )
    assert not state.over()
    done = SweepState(sweep, total=2, started=1000.0, jobs=jobs[:2])
    assert done.over() and "2/2 finished" in done.line(now=5000.0)
    assert "20 s elapsed, about 0 s left" in done.line(now=5000.0)  # ends at the last job


def test_a_job_whose_status_cannot_be_read_counts_failed_with_the_reason(tmp_path: Path) -> None:
    """The status is written when a job ends; a cut or foreign one is not a running job."""
    for name, status in (
        ("0", b"{cut"),
        ("1", b"\x00\xff"),
        ("2", b"[1]"),
        ("3", b'{"wall_s": 2}'),
    ):
        job = tmp_path / name
        (job / ".hydra").mkdir(parents=True)
        (job / "job_status.json").write_bytes(status)
    (tmp_path / "4" / ".hydra").mkdir(parents=True)  # no status yet: running
    state = read_sweep(tmp_path)
    by_name = {job.path.name: job for job in state.jobs}
    assert [by_name[n].state for n in "01234"] == ["failed"] * 3 + ["done", "running"]
    assert "unreadable (JSONDecodeError)" in str(by_name["0"].error)
    assert "unreadable (UnicodeDecodeError)" in str(by_name["1"].error)
    assert "holds no status object" in str(by_name["2"].error)
