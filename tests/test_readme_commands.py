"""Every command of the README's "Using it" block runs, in a quick variant (a 320x240
camera, one roll, a one- or two-run sweep), so the block cannot go stale: a command
added to the block without a quick variant here fails the test. The commands run in
order, in one process (as `dough` would run them, through ``cli.main``) in an empty
folder, so the README's paths (``outputs/runs/demo``, ``outputs/experiments/A/<time>``)
are the ones the earlier commands wrote. Commands that need ../shared are left out when
it is absent."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

from reference_data import CAPTURES, EXP01, SHARED

ROOT = Path(__file__).resolve().parents[1]
QUICK = ["+resolution=qvga", "max_rolls=1"]
COLORS = CAPTURES / "dough-colors"
#: README command -> the arguments after `dough` of its quick variant.
VARIANTS: dict[str, list[str]] = {
    "dough run": ["run", *QUICK, "hydra.run.dir=outputs/runs/demo"],
    "dough run start_point=centroid_2d end_point=current shrink=side target=t3_5": [
        "run",
        "start_point=centroid_2d",
        "end_point=current",
        "shrink=side",
        "target=t3_5",
        *QUICK,
    ],
    "dough run material=kinetic_sand seed=3 t_max=120": [
        "run",
        "material=kinetic_sand",
        "seed=3",
        "t_max=120",
        *QUICK,
    ],
    "dough run start_point=highest_point start_point.neighbours=1": [
        "run",
        "start_point=highest_point",
        "start_point.neighbours=1",
        *QUICK,
    ],
    "dough run policy=lookahead": ["run", "policy=lookahead", *QUICK],
    "dough run +resolution=qvga max_rolls=5": ["run", *QUICK],
    "dough run +observers=rerun": ["run", "+observers=rerun", *QUICK, "hydra.run.dir=rerun"],
    "dough run --help": ["run", "--help"],
    'eval "$(dough run -sc install=bash)"': ["run", "-sc", "install=bash"],
    "dough run experiment=A": [
        "run",
        "experiment=A",
        "material=play_doh",
        "start_point=highest_point",
        "seed=0",
        *QUICK,
        "hydra.launcher.n_jobs=1",
    ],
    "dough run -m material=play_doh,plasticine seed=0,1,2": [
        "run",
        "-m",
        "material=play_doh,plasticine",
        "seed=0",
        *QUICK,
        "hydra.launcher.n_jobs=1",
    ],
    "dough sweep-status outputs/experiments/A/<time>": ["sweep-status", "<A>"],
    "dough plugins": ["plugins"],
    "dough perceive frame.png --points cloud.npy --rig original --json -p detect=false": [
        "perceive",
        str(COLORS / "green1.png"),
        "--points",
        str(COLORS / "pc-green1.npy"),
        "--rig",
        "original",
        "--json",
        "-p",
        "detect=false",
    ],
    "dough replay outputs/runs/demo/recording.mcap --check": [
        "replay",
        "outputs/runs/demo/recording.mcap",
        "--check",
    ],
    "dough report outputs/experiments/A/<time> "
    "../shared/reference/robotic-dough-shaping/logs/exp01": [
        "report",
        "<A>",
        str(EXP01),
        "--out",
        "outputs/report",
    ],
    "dough calibrate": [
        "calibrate",
        "--materials",
        "kinetic_sand",
        "--evaluate",
        "--report-seeds",
        "0",
        "--dry-run",
    ],
    "dough tactile": ["tactile", "--materials", "play_doh", "--presses", "1", "--out", "tactile"],
}
#: Commands that read ../shared (left out when it is absent; the report then reads the
#: sweep alone).
NEEDS_SHARED = {"dough perceive", "dough calibrate"}
#: Runs the commands one after another in one process, each one's output captured.
RUNNER = """
import contextlib, glob, io, json, sys
from dough_framework.cli import main
results = []
for args in json.loads(sys.stdin.read()):
    swept = sorted(glob.glob("outputs/experiments/A/*"))
    args = [swept[-1] if a == "<A>" and swept else a for a in args]
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
        try:
            code = main(args)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
    results.append({"args": args, "code": code, "output": out.getvalue()})
print(json.dumps(results))
"""


def readme_commands() -> list[str]:
    """The commands of the README's "Using it" block, without their comments."""
    text = (ROOT / "README.md").read_text()
    block = re.search(r"## Using it\n\n```bash\n(.*?)```", text, re.S)
    assert block, "README.md has no 'Using it' bash block"
    lines = [line.split("  #")[0].strip() for line in block.group(1).splitlines()]
    return [line for line in lines if line and not line.startswith("source ")]


def test_every_command_of_the_readme_runs(tmp_path: Path) -> None:
    commands = readme_commands()
    missing = [c for c in commands if c not in VARIANTS]
    assert not missing, f"README commands without a quick variant here: {missing}"
    shared = SHARED.is_dir() and EXP01.is_dir() and COLORS.is_dir()
    runs = []
    for command in commands:
        if not shared and any(command.startswith(c) for c in NEEDS_SHARED):
            continue
        args = VARIANTS[command]
        runs.append([a for a in args if shared or a != str(EXP01)])
    proc = subprocess.run(
        [sys.executable, "-c", RUNNER],
        input=json.dumps(runs),
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    results = json.loads(proc.stdout.strip().splitlines()[-1])
    failed = [f"dough {' '.join(r['args'])}: {r['output'][-800:]}" for r in results if r["code"]]
    assert not failed, "\n\n".join(failed)
    output = {" ".join(r["args"][:2]): r["output"] for r in results}
    by_command = {r["args"][0]: r["output"] for r in results}
    assert "start_point:" in output["run --help"] and "powered by Hydra" not in output["run --help"]
    assert "complete -o nospace -o default -F hydra_bash_completion dough" in output["run -sc"]
    assert "1/1 finished, 0 failed" in by_command["sweep-status"]  # experiment A, one job
    assert (tmp_path / "outputs/runs/demo/recording.mcap").is_file()
    assert (tmp_path / "rerun" / "run.rrd").stat().st_size > 0  # +observers=rerun added it
    assert (tmp_path / "rerun" / "log.csv").is_file()  # and kept the recorder
    assert "no divergence" in output["replay outputs/runs/demo/recording.mcap"]
    assert (tmp_path / "outputs/report/report.md").is_file()
    assert (tmp_path / "tactile/tactile.json").is_file()
    if shared:
        perceived = json.loads(by_command["perceive"])
        assert perceived["dough"]["n_fragments"] == 1
