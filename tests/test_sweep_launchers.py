"""Sweeps on every launcher: a plugin from DOUGH_PLUGIN_DIR in parallel workers (loky,
Ray), job folders brought back from Ray workers that write elsewhere, an unreachable
Ray cluster refused at once, and each job's console lines kept in its folder."""

from __future__ import annotations

import importlib.util
import io
import json
import os
import socket
import subprocess
import sys
import tarfile
from pathlib import Path

import pytest

from dough_framework.experiments.ray_launcher import address_problem, pack, unpack
from dough_framework.experiments.sweep_progress import read_sweep

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["+resolution=qvga", "max_rolls=1"]
PLUGIN = '''
import dataclasses
from dataclasses import dataclass

from dough_framework import hookimpl
from dough_framework.registry import Params


@dataclass
class ShiftedParams(Params):
    offset_m: float = 0.0


def make_shifted(params, ctx):
    """the highest point, moved along x by offset_m"""
    inner = ctx.create("start_points", {"name": "highest_point"})

    def choose(observation, target):
        choice = inner(observation, target)
        if choice is None:
            return None
        x, y, z = choice.point
        return dataclasses.replace(choice, point=(x + params.offset_m, y, z))

    return choose


@hookimpl
def dough_register_start_points(register):
    register("shifted", make_shifted, config=ShiftedParams)
'''
needs_ray = pytest.mark.skipif(
    importlib.util.find_spec("hydra_plugins.hydra_ray_launcher") is None
    or importlib.util.find_spec("ray") is None,
    reason="hydra-ray-launcher not installed (pip install 'dough-framework[ray]')",
)


def _plugin_dir(tmp_path: Path) -> Path:
    folder = tmp_path / "plugins"
    folder.mkdir()
    (folder / "shifted.py").write_text(PLUGIN)
    return folder


def _dough(
    *args: str, cwd: Path, env: dict[str, str] | None = None, timeout: float = 240
) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "dough_framework.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
        env={**os.environ, **(env or {})},
    )


def _jobs_complete(sweep: Path, n: int) -> list[Path]:
    state = read_sweep(sweep)
    assert (state.total, state.count("done"), state.count("failed")) == (n, n, 0)
    for job in state.jobs:
        assert (job.path / "recording.mcap").stat().st_size > 0, job.path
        assert (job.path / "log.csv").read_text().count("\n") >= 2, job.path
    return [job.path for job in state.jobs]


def test_what_a_local_plugin_registers_unpickles_in_a_fresh_process(tmp_path: Path) -> None:
    """A worker inherits DOUGH_PLUGIN_DIR and imports the same file under the same name,
    before (and without) building a plugin manager."""
    import pickle

    from dough_framework.plugin_manager import build_plugin_manager

    folder = _plugin_dir(tmp_path)
    entry = build_plugin_manager(plugin_dir=folder).registry("start_points").get("shifted")
    assert entry.config.__module__ == "dough_framework.local_plugins.shifted"
    data = pickle.dumps((entry.config, entry.factory, entry.config(name="shifted", offset_m=0.01)))
    load = "import pickle, sys; c, f, p = pickle.loads(sys.stdin.buffer.read()); print(p.offset_m)"
    proc = subprocess.run(
        [sys.executable, "-c", load],
        input=data,
        capture_output=True,
        timeout=60,
        env={**os.environ, "DOUGH_PLUGIN_DIR": str(folder)},
    )
    assert proc.returncode == 0 and proc.stdout.strip() == b"0.01", proc.stderr[-2000:]


@pytest.mark.slow
def test_local_plugin_in_a_sweep_with_two_loky_workers(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    proc = _dough(
        "run",
        "-m",
        *SMALL,
        "start_point=shifted",
        "start_point.offset_m=0,0.005",
        "hydra.launcher.n_jobs=2",
        f"hydra.sweep.dir={sweep}",
        cwd=tmp_path,
        env={"DOUGH_PLUGIN_DIR": str(_plugin_dir(tmp_path))},
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    jobs = _jobs_complete(sweep, 2)
    for job in jobs:  # the console lines of each run are in its folder, not interleaved
        console = (job / "console.log").read_text()
        assert "iter   0" in console and "run ended: max rolls" in console
        assert (job / "dough.log").is_file()  # the job's name
        assert "start_point=shifted" in (job / ".hydra" / "overrides.yaml").read_text()
    assert "iter   0" not in proc.stdout
    assert proc.stderr.count("2/2 finished") == 1  # the final status, once


def test_unreachable_ray_cluster_fails_at_once_with_one_line(tmp_path: Path) -> None:
    """Ray itself retries an unreachable address for minutes; the check refuses it
    before Ray starts (the subprocess timeout catches a hang; the time is the
    command's start-up, 3-12 s here depending on the load)."""
    if importlib.util.find_spec("hydra_plugins.hydra_ray_launcher") is None:
        pytest.skip("hydra-ray-launcher not installed")
    with socket.socket() as sock:  # a port nothing listens on
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    proc = _dough(
        "run",
        "-m",
        "seed=0,1",
        "hydra/launcher=ray_cluster",
        f"hydra.sweep.dir={tmp_path / 'sweep'}",
        cwd=tmp_path,
        env={"RAY_ADDRESS": f"127.0.0.1:{port}"},
        timeout=45,
    )
    assert proc.returncode == 2, proc.stderr[-3000:]
    errors = [line for line in proc.stderr.splitlines() if "error" in line.lower()]
    assert errors == [
        f"dough run: error: no Ray cluster answers at 127.0.0.1:{port} (Connection refused); "
        "start one (`ray start --head` on the head node) or point RAY_ADDRESS at its HEAD:6379"
    ]
    assert "Traceback" not in proc.stderr and not (tmp_path / "sweep" / "0").exists()


@pytest.mark.slow
@needs_ray
def test_ray_sweep_brings_every_job_folder_back_and_loads_local_plugins(
    tmp_path: Path,
) -> None:
    """Four jobs on a local Ray instance of 2 worker processes whose working directory
    is a copy elsewhere (as on a node without the driver's file system): the relative
    sweep folder fills on the workers' side, and every job comes back to the driver's."""
    driver, elsewhere = tmp_path / "driver", tmp_path / "worker_files"
    driver.mkdir()
    elsewhere.mkdir()
    proc = _dough(
        "run",
        "-m",
        *SMALL,
        "observers=[recorder]",
        "start_point=shifted",
        "seed=0,1,2,3",
        "hydra/launcher=ray_local",
        "+hydra.launcher.ray.init.num_cpus=2",
        f"+hydra.launcher.ray.init.runtime_env={{working_dir:{elsewhere}}}",
        "hydra.sweep.dir=outputs/sweep",
        cwd=driver,
        env={"DOUGH_PLUGIN_DIR": str(_plugin_dir(tmp_path)), "RAY_DEDUP_LOGS": "0"},
        timeout=200,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    jobs = _jobs_complete(driver / "outputs" / "sweep", 4)
    assert sorted(j.name for j in jobs) == ["0", "1", "2", "3"]
    log = proc.stdout + proc.stderr  # Hydra logs to stdout
    assert log.count("copied job folder") == 4  # none was on the driver's side
    assert "4/4 finished, 0 failed" in proc.stderr


def test_address_check_and_job_folder_archives(tmp_path: Path) -> None:
    assert address_problem(None) is None and address_problem("auto") is None
    assert "not HOST:PORT" in (address_problem("head") or "")
    job = tmp_path / "job"
    (job / ".hydra").mkdir(parents=True)
    (job / "log.csv").write_text("t,iou\n0,0.3\n")
    (job / ".hydra" / "config.yaml").write_text("seed: 0\n")
    archive = pack(job)
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        names = sorted(m.name for m in tar.getmembers())
    assert "./log.csv" in names and "./.hydra/config.yaml" in names
    assert unpack(archive, job) is False  # already there (a shared file system)
    copy = tmp_path / "driver" / "sweep" / "0"
    assert unpack(archive, copy) is True
    assert (copy / "log.csv").read_text() == "t,iou\n0,0.3\n"
    assert (copy / ".hydra" / "config.yaml").read_text() == "seed: 0\n"
    assert unpack(archive, copy) is False


#: Runs `dough` command lines in one process, each with its COMP_LINE, output captured.
COMPLETE = """
import contextlib, io, json, os, sys
from dough_framework.cli import main
results = []
for line, args in json.loads(sys.stdin.read()):
    os.environ["COMP_LINE"] = line
    with contextlib.redirect_stdout(io.StringIO()) as out:
        code = main(args)
    results.append([code, out.getvalue()])
print(json.dumps(results))
"""


def test_shell_completion_of_dough_run() -> None:
    """What the installed helper calls (`dough -sc query=bash`) and the issue's form
    (`dough run -sc query=bash`); the installed bash function itself:
    test_installed_bash_completion_completes."""
    queries = [
        ("dough run start_p", ["-sc", "query=bash"]),
        ("dough run start_p", ["run", "-sc", "query=bash"]),
        ("dough run material=", ["-sc", "query=fish"]),
        ("dough rep", ["-sc", "query=bash"]),
        ("", ["run", "-sc", "install=fish"]),
    ]
    proc = subprocess.run(
        [sys.executable, "-c", COMPLETE],
        input=json.dumps(queries),
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    results = json.loads(proc.stdout.strip().splitlines()[-1])
    assert [code for code, _ in results] == [0] * len(queries)
    top, run, materials, names, fish = (out for _, out in results)
    assert top.split() == run.split() == ["start_point.", "start_point="]
    assert materials.splitlines() == [  # the material/base schema is not an option
        "material=kinetic_sand",
        "material=plasticine",
        "material=play_doh",
    ]
    assert names.split() == ["replay", "report"]
    assert "complete -c dough -x -a '(hydra_fish_completion)'" in fish


@pytest.mark.skipif(not Path("/bin/bash").exists(), reason="no bash")
def test_installed_bash_completion_completes(tmp_path: Path) -> None:
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    dough = bin_dir / "dough"
    dough.write_text(f'#!/bin/sh\nexec "{sys.executable}" -m dough_framework.cli "$@"\n')
    dough.chmod(0o755)
    script = (
        'eval "$(dough run -sc install=bash)"; COMP_LINE="dough run end_point=c"; '
        "COMP_POINT=${#COMP_LINE}; COMP_CWORD=2; hydra_bash_completion; "
        'echo "${COMPREPLY[@]}"'
    )
    proc = subprocess.run(
        ["/bin/bash", "-c", script],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
        env={**os.environ, "PATH": f"{bin_dir}:{os.environ['PATH']}"},
    )
    assert proc.stdout.split() == ["end_point=current"], proc.stderr[-2000:]


def test_run_help_is_the_apps_own() -> None:
    proc = _dough("run", "--help", cwd=ROOT, timeout=60)
    assert proc.returncode == 0, proc.stderr[-2000:]
    text = proc.stdout
    assert "powered by Hydra" not in text and text.startswith("dough run: ")
    # every group, its options with their registry descriptions, the default marked
    assert "start_point:\n" in text and "end_point:\n" in text and "observers:\n" in text
    assert "  * highest_point    highest point of the dough cloud" in text
    assert "experiment: (a paper experiment as a sweep)" in text
    assert "+observers=rerun" in text and "--cfg,-c" in text
    material = text.split("material:\n")[1].split("experiment:")[0]
    assert "play_doh" in material and "base" not in material  # the schema is hidden


def test_flags_after_overrides(tmp_path: Path) -> None:
    """`dough run seed=7 --cfg job` (Hydra's parser wants the overrides in one run)."""
    proc = _dough("run", "seed=7", "--cfg", "job", "t_max=12", cwd=tmp_path, timeout=60)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "seed: 7" in proc.stdout and "t_max: 12" in proc.stdout
