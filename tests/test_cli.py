"""The `dough` command line as a user runs it (subprocesses, real config)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

DOUGH = [sys.executable, "-m", "dough_framework.cli"]


def _dough(
    *args: str, cwd: Path, env: dict[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*DOUGH, *args], cwd=cwd, capture_output=True, text=True, timeout=300, env=env
    )


def test_plugins_lists_every_kind(tmp_path: Path) -> None:
    proc = _dough("plugins", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    for kind, name in [
        ("start_point", "dcd"),
        ("end_point", "current"),
        ("shrink", "side"),
        ("sensor", "sim"),
        ("actuator", "sim"),
        ("target", "circle"),
        ("rig", "original"),
        ("observers", "progress"),
    ]:
        assert any(line.split()[:2] == [kind, name] for line in proc.stdout.splitlines()), (
            kind,
            name,
        )
    assert "warning" not in proc.stderr


def test_unknown_option_prints_the_available_ones(tmp_path: Path) -> None:
    proc = _dough("run", "start_point=highestpoint", cwd=tmp_path)
    assert proc.returncode != 0
    assert "Available options in 'start_point'" in proc.stderr
    assert "highest_point" in proc.stderr and "Traceback" not in proc.stderr


def test_the_material_schema_is_refused_with_the_presets_named(tmp_path: Path) -> None:
    proc = _dough("run", "material=base", f"hydra.run.dir={tmp_path / 'run'}", cwd=tmp_path)
    assert proc.returncode == 2
    assert "material=base is the schema" in proc.stderr and "Traceback" not in proc.stderr
    assert "kinetic_sand, plasticine, play_doh" in proc.stderr
    assert not (tmp_path / "run" / "log.csv").exists()


def test_an_unknown_observer_is_refused_with_the_available_ones(tmp_path: Path) -> None:
    for override in ("observers=[progress,recordr]", "+observers=recordr"):
        proc = _dough("run", override, cwd=tmp_path)
        assert proc.returncode == 2, override
        assert "unknown observer 'recordr'" in proc.stderr, override
        assert "recorder" in proc.stderr and "Traceback" not in proc.stderr


def test_wrong_param_type_names_the_key(tmp_path: Path) -> None:
    proc = _dough("run", "t_max=soon", cwd=tmp_path)
    assert proc.returncode != 0
    assert "t_max" in proc.stderr and "Traceback" not in proc.stderr


def test_short_run_prints_one_line_per_iteration(tmp_path: Path) -> None:
    proc = _dough(
        "run",
        "max_rolls=2",
        "observers=[progress]",
        f"hydra.run.dir={tmp_path / 'run'}",
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    lines = [line for line in proc.stdout.splitlines() if line.startswith("iter")]
    assert len(lines) == 3 and "IoU" in lines[0] and "STOP: max rolls" in lines[-1]


def test_a_spread_fit_on_one_seed_is_refused_with_the_fix(tmp_path: Path) -> None:
    """The spread is matched to standard deviations over runs: one seed has none, so
    the search would see no spread at all and end at 0."""
    logs = tmp_path / "logs"
    logs.mkdir()
    proc = _dough(
        "calibrate", "--logs", str(logs), "--fields", "spread", "--seeds", "3", cwd=tmp_path
    )
    assert proc.returncode != 0 and "Traceback" not in proc.stderr
    assert "--fields spread" in proc.stderr and "--seeds 0,1,2,3,4,5" in proc.stderr


def test_perceive_rejects_a_non_image_in_one_line(tmp_path: Path) -> None:
    bogus = tmp_path / "notes.png"
    bogus.write_text("this is not an image")
    proc = _dough("perceive", str(bogus), cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "notes.png" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_help_lists_subcommands(tmp_path: Path) -> None:
    proc = _dough("--help", cwd=tmp_path, env={**os.environ})
    assert proc.returncode == 0
    for sub in ("run", "plugins", "perceive", "replay", "report", "calibrate", "tactile"):
        assert sub in proc.stdout


def test_an_output_path_that_cannot_be_made_is_one_line(tmp_path: Path) -> None:
    """A file where an output folder's parent should be: the path and the reason, no
    traceback (any command: the CLI answers every OSError so)."""
    blocker = tmp_path / "taken"
    blocker.write_text("a file, not a folder")
    recording = Path(__file__).resolve().parents[1] / "recordings"
    fixture = sorted(recording.glob("*.mcap"))[0]
    proc = _dough("replay", str(fixture), "--output", str(blocker / "replay"), cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert f"{blocker / 'replay'}: Not a directory; check the path" in proc.stderr


def test_a_run_folder_that_cannot_be_made_is_one_line(tmp_path: Path) -> None:
    """Hydra would make it inside the run and print its traceback: the folder is made
    before anything runs, and a run or a sweep under a file stops with one line."""
    blocker = tmp_path / "taken"
    blocker.write_text("a file, not a folder")
    run, sweep = blocker / "run", blocker / "sweep"
    for args, key, folder in (
        (["max_rolls=0", f"hydra.run.dir={run}"], "hydra.run.dir", run),
        (["-m", "max_rolls=0", "seed=0,1", f"hydra.sweep.dir={sweep}"], "hydra.sweep.dir", sweep),
    ):
        proc = _dough("run", *args, cwd=tmp_path)
        assert proc.returncode == 2, proc.stderr
        errors = [line for line in proc.stderr.splitlines() if "error" in line]
        reason = "Not a directory; give a folder that can be made"
        assert errors == [f"dough run: error: {key}={folder}: {reason}"]
        assert "Traceback" not in proc.stderr
    assert blocker.read_text() == "a file, not a folder"


def test_a_file_of_the_run_that_cannot_be_written_is_one_line(tmp_path: Path) -> None:
    """A folder where the run's CSV log goes: the path and the reason, exit code 2."""
    run = tmp_path / "run"
    (run / "log.csv").mkdir(parents=True)
    proc = _dough("run", "+resolution=qvga", "max_rolls=1", f"hydra.run.dir={run}", cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    errors = [line for line in proc.stderr.splitlines() if "error" in line]
    assert errors == [
        f"dough run: error: {run / 'log.csv'}: Is a directory; check the path and its permissions"
    ]
