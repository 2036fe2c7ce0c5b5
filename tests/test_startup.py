"""Startup: the command line imports the heavy dependencies only where they are used."""

from __future__ import annotations

import subprocess
import sys

from dough_framework.cli import COMMANDS

#: Dependencies that cost a large part of a second each to import.
HEAVY = frozenset({"open3d", "matplotlib", "rerun", "numba"})


def imports_of(*args: str, packages: bool = True) -> tuple[str, set[str]]:
    """stdout of ``python -X importtime -m dough_framework.cli ARGS`` and the top-level
    packages it imported (``packages=False``: every module's full name)."""
    proc = subprocess.run(
        [sys.executable, "-X", "importtime", "-m", "dough_framework.cli", *args],
        capture_output=True,
        text=True,
        check=True,
    )
    names = {
        line.rsplit("|", 1)[1].strip()
        for line in proc.stderr.splitlines()
        if line.startswith("import time:") and line.count("|") == 2
    }
    return proc.stdout, {name.split(".")[0] for name in names} if packages else names


def test_version_imports_no_heavy_dependency() -> None:
    out, names = imports_of("--version")
    assert out.startswith("dough_framework ")
    assert "dough_framework" in names  # the import log was read
    assert not names & HEAVY, sorted(names & HEAVY)
    assert "hydra" not in names


def test_loading_plugins_defers_the_viewer_the_plots_and_scipys_trees() -> None:
    out, names = imports_of("plugins", "--json", packages=False)
    assert '"rerun"' in out and '"dcd"' in out  # the viewer and the DCD start point are there
    # imported when a run uses them (scipy.spatial: the DCD start point, the lookahead)
    deferred = {"rerun", "matplotlib", "pyrealsense2", "scipy.spatial", "scipy.special"}
    assert not names & deferred, sorted(names & deferred)


def test_help_lists_every_subcommand_and_imports_no_heavy_dependency() -> None:
    out, names = imports_of("--help")
    for name in ("run", *COMMANDS):
        assert name.replace("_", "-") in out
    assert not names & HEAVY, sorted(names & HEAVY)


def test_a_subcommand_with_a_dash_is_found() -> None:
    out, names = imports_of("sweep-status", "--help")
    assert "sweep-status" in out
    assert not names & HEAVY, sorted(names & HEAVY)
