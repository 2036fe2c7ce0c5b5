"""``dough run`` exit codes: 0 for a run that ended normally, a documented code per
failure (sensor, perception, veto, actuator, roll), 8 for a sweep with a failed job."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from dough_framework import cli
from dough_framework.app import EXIT_CODES, SWEEP_FAILED, exit_code

ROOT = Path(__file__).resolve().parents[1]
#: A small, fast run on the simulated rig.
SMALL = ["+resolution=qvga", "observers=[progress]"]


def test_every_failure_has_its_own_code_and_normal_ends_exit_0() -> None:
    codes = {exit_code(f"{prefix}: something went wrong") for prefix in EXIT_CODES}
    assert len(codes) == len(EXIT_CODES) and 0 not in codes and 2 not in codes
    assert SWEEP_FAILED not in codes and 130 not in codes
    for normal in ("time limit", "target IoU reached", "max rolls", "fragmented: 3 pieces"):
        assert exit_code(normal) == 0
    assert exit_code("no plan: the dough covers the target") == 0


def test_the_docs_list_every_code() -> None:
    docs = (ROOT / "docs" / "ARCHITECTURE.md").read_text()
    for prefix, code in EXIT_CODES.items():
        assert f"| {code} | `{prefix}:" in docs, prefix
    assert f"| {SWEEP_FAILED} |" in docs


@pytest.mark.parametrize(
    ("overrides", "prefix"),
    [
        (["perception.seg_min_chroma=200"], "perception failed"),  # nothing is dough
        (["workspace.z_min=0.2"], "vetoed"),  # every stroke is below the box
    ],
)
def test_a_run_that_fails_exits_with_its_code(
    overrides: list[str], prefix: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    try:
        code = cli.main(["run", *SMALL, *overrides, f"hydra.run.dir={tmp_path}"])
    except SystemExit as exc:
        code = int(exc.code or 0)
    err = [line for line in capsys.readouterr().err.splitlines() if "warning:" not in line]
    assert code == EXIT_CODES[prefix]
    assert err == [err[0]] and err[0].startswith(f"dough run: {prefix}: ")
    assert err[0].endswith(f"(exit code {code})")


@pytest.mark.slow
def test_a_sweep_with_a_failed_job_exits_8_and_names_it(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "dough_framework.cli",
            "run",
            "-m",
            *SMALL,
            "max_rolls=0",
            "perception.seg_min_chroma=12,200",
            f"hydra.sweep.dir={sweep}",
            "hydra.sweep.subdir=${hydra.job.override_dirname}",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == SWEEP_FAILED, proc.stderr[-3000:]
    (line,) = [ln for ln in proc.stderr.splitlines() if ln.startswith("dough run: ")]
    assert "1 run(s) of the sweep failed" in line and "seg_min_chroma=200" in line
    assert "seg_min_chroma=12," not in line
    assert "2/2 finished, 1 failed" in proc.stderr  # the progress line agrees
    assert "Traceback" not in proc.stderr
