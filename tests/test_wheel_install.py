"""The wheel ships conf/ and plugins/: install it non-editable into a fresh venv and run
`dough plugins` and a short `dough run` from outside the source tree, with the example
third-party plugin installed and selected by name.

To stay fast, the fresh venv borrows the already-installed third-party dependencies
(numpy, open3d, ...) through a path entry; dough_framework itself and the example plugin
are installed there from their wheels, without the editable finder.
"""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow


def _sh(*args: str | Path, cwd: Path, env: dict[str, str] | None = None) -> str:
    proc = subprocess.run(
        [str(a) for a in args], cwd=cwd, env=env, capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, f"{args} failed:\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout + proc.stderr


@pytest.fixture(scope="module")
def fresh_venv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("wheel")
    pip = [sys.executable, "-m", "pip"]
    for project in (ROOT, ROOT / "examples" / "dough-example-plugin"):
        _sh(
            *pip,
            "wheel",
            "-q",
            "--no-deps",
            "--no-build-isolation",
            "-w",
            tmp / "dist",
            project,
            cwd=tmp,
        )
    venv = tmp / "venv"
    _sh(sys.executable, "-m", "venv", "--without-pip", venv, cwd=tmp)
    py = venv / "bin" / "python"
    site = _sh(py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])", cwd=tmp)
    (Path(site.strip()) / "borrowed_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    wheels = sorted((tmp / "dist").glob("*.whl"))
    _sh(*pip, "--python", py, "install", "-q", "--no-deps", *wheels, cwd=tmp)
    return venv


def test_installed_package_is_not_the_source_tree(fresh_venv: Path, tmp_path: Path) -> None:
    out = _sh(
        fresh_venv / "bin" / "python",
        "-c",
        "import dough_framework.conf as c, dough_framework.plugins as p;"
        "print(c.__file__); print(p.__file__)",
        cwd=tmp_path,
    )
    assert str(ROOT) not in out and str(fresh_venv) in out


def test_dough_plugins_lists_builtin_and_example(fresh_venv: Path, tmp_path: Path) -> None:
    out = _sh(fresh_venv / "bin" / "dough", "plugins", cwd=tmp_path)
    assert "highest_point" in out and "dough-framework" in out
    assert "jittered_highest" in out and "dough-example-plugin" in out
    env = {**os.environ, "DOUGH_PLUGINS": ""}
    limited = _sh(fresh_venv / "bin" / "dough", "plugins", cwd=tmp_path, env=env)
    assert "highest_point" in limited and "jittered_highest" not in limited


def test_short_run_with_the_example_start_point(fresh_venv: Path, tmp_path: Path) -> None:
    out = _sh(
        fresh_venv / "bin" / "dough",
        "run",
        "start_point=jittered_highest",
        "material=plasticine",  # YAML presets come from the installed package
        "target=t3_5",
        "max_rolls=2",
        f"hydra.run.dir={tmp_path / 'run'}",
        cwd=tmp_path,
    )
    assert "iter   2" in out and "STOP: max rolls" in out
