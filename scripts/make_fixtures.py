"""Regenerate the replay fixtures in recordings/ from the simulated rig.

    .venv/bin/python scripts/make_fixtures.py            # all fixtures
    .venv/bin/python scripts/make_fixtures.py NAME ...   # some of them

Each fixture is one short simulated run (320 x 240 camera, a few rolls) recorded by
the ``recorder`` observer; together they cover every built-in whole-plan, start-point,
end-point and shrink policy and all three materials (tests/test_replay_fixtures.py checks that,
and that every fixture replays without divergence). Refresh them only when a change of
perception or planning is intended: see docs/RECORDINGS.md.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
import warnings
from pathlib import Path

from dough_framework.app import compose_config
from dough_framework.kernel import run_episode
from dough_framework.plugin_manager import build_plugin_manager
from dough_framework.recording.reader import read_recording

OUT = Path(__file__).resolve().parents[1] / "recordings"

#: A reduced camera (half the D435i's 640 x 480) and Hough radii scaled to it.
COMMON = [
    "seed=1",
    "max_rolls=5",
    "+resolution=qvga",
]

#: name -> overrides. Shrink fixtures start the dough off-centre on the small target
#: so that shrinking happens.
FIXTURES: dict[str, list[str]] = {
    "play_doh_highest_point_target_disabled": [
        "material=play_doh",
        "start_point=highest_point",
        "end_point=target",
        "shrink=disabled",
    ],
    "plasticine_centroid_2d_current_forward": [
        "material=plasticine",
        "start_point=centroid_2d",
        "end_point=current",
        "shrink=forward",
        "target=t3_5",
        "sensor.dough.center_m=[0.172,0.03]",
    ],
    "kinetic_sand_centroid_3d_target_side": [
        "material=kinetic_sand",
        "start_point=centroid_3d",
        "end_point=target",
        "shrink=side",
        "target=t3_5",
        "sensor.dough.center_m=[0.146,0.006]",
    ],
    "play_doh_dcd_current_disabled": [
        "material=play_doh",
        "start_point=dcd",
        "end_point=current",
        "shrink=disabled",
        "target=t4_5",
    ],
    "play_doh_highest_point_target_gated": [
        "material=play_doh",
        "start_point=highest_point",
        "end_point=target",
        "shrink=gated",
        "target=t3_5",
        "sensor.dough.center_m=[0.126,0.006]",
    ],
    "plasticine_lookahead": [
        "material=plasticine",
        "policy=lookahead",
        "max_rolls=3",
    ],
}


def make(name: str) -> Path:
    """Run fixture ``name`` and store its recording as recordings/<name>.mcap."""
    pm = build_plugin_manager()
    config = compose_config([*COMMON, *FIXTURES[name]], pm)
    config["observers"] = {"recorder": {"name": "recorder", "csv": ""}}
    with tempfile.TemporaryDirectory(prefix="dough-fixture-") as tmp:
        run_episode(config, Path(tmp), pm)
        OUT.mkdir(exist_ok=True)
        dest = OUT / f"{name}.mcap"
        shutil.copyfile(Path(tmp) / "recording.mcap", dest)
    return dest


def main(names: list[str]) -> int:
    unknown = sorted(set(names) - set(FIXTURES))
    if unknown:
        print(f"unknown fixtures {unknown}; known: {', '.join(FIXTURES)}", file=sys.stderr)
        return 2
    warnings.simplefilter("ignore")
    for name in names or list(FIXTURES):
        path = make(name)
        rec = read_recording(path)
        actions = [r.action or "-" for r in rec.records]
        last = next((r.metrics for r in reversed(rec.records) if r.metrics), None)
        iou = "n/a" if last is None else f"{last.iou:.3f}"
        print(
            f"{path.name}: {len(rec.records)} iterations, {path.stat().st_size / 1e3:.0f} kB, "
            f"final IoU {iou}, stop {rec.stop_reason!r}, actions {' '.join(actions)}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
