"""Turn the original rig's captures into a recording.

The captures folder holds ``targets/*.png`` (printed target circles, no dough) and
``dough-colors/<name>.png`` with ``pc-<name>.npy`` (one dough blob and its filtered
cloud, N x 3 metres in the camera depth-optical frame). Every capture becomes one
frame (targets first, then dough, each sorted by name) with its file name as the
frame's source; the stored config selects the ``original`` rig, whose affine pixel map
and hand-eye transform interpret these frames (the transform is also written on
``/tf``, so that viewers place the clouds). Clouds are read with
``allow_pickle=False``: nothing in the captures is executed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np

from dough_framework.errors import RecordingError
from dough_framework.perception.points_file import read_points
from dough_framework.plugin_manager import DoughPluginManager, build_plugin_manager
from dough_framework.recording.writer import RecordingWriter
from dough_framework.types import FloatArray, Frame

#: Sub-folders of a captures folder.
TARGETS = "targets"
DOUGH = "dough-colors"


def _cloud(path: Path) -> FloatArray:
    try:
        return read_points(path)
    except ValueError as exc:
        raise RecordingError(f"{path} {exc}") from None


def _image(path: Path) -> np.ndarray:
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if image is None:
        raise RecordingError(f"{path}: not an image OpenCV can read")
    return image


def capture_frames(folder: Path) -> list[tuple[str, Frame]]:
    """The captures of ``folder`` as frames, with their paths relative to it."""
    targets = sorted((folder / TARGETS).glob("*.png"))
    dough = sorted((folder / DOUGH).glob("*.png"))
    if not targets and not dough:
        raise RecordingError(
            f"{folder}: no captures ({TARGETS}/*.png or {DOUGH}/*.png); give the original "
            "rig's captures folder"
        )
    frames = []
    for i, path in enumerate([*targets, *dough]):
        points = None
        if path.parent.name == DOUGH:  # each dough capture has its filtered cloud
            cloud_path = path.with_name(f"pc-{path.stem}.npy")
            if not cloud_path.is_file():
                raise RecordingError(f"{cloud_path}: missing cloud of {path.name}")
            points = _cloud(cloud_path)
        frame = Frame(index=i, stamp=float(i), color=_image(path), points_camera=points)
        frames.append((str(path.relative_to(folder)), frame))
    return frames


def import_config(pm: DoughPluginManager) -> dict[str, Any]:
    """The config stored with imported captures: the default run on the original rig
    (sensor and actuator are replay: the frames come from the recording)."""
    from dough_framework.app import compose_config

    return compose_config(["rig=original", "sensor=replay", "actuator=replay"], pm)


def import_original(
    folder: str | Path, out: str | Path, pm: DoughPluginManager | None = None
) -> Path:
    """Write the captures of ``folder`` into the recording ``out``; returns its path."""
    folder, out = Path(folder), Path(out)
    if not folder.is_dir():
        raise RecordingError(f"{folder}: no such captures folder")
    frames = capture_frames(folder)
    pm = pm or build_plugin_manager()
    config = import_config(pm)
    out.parent.mkdir(parents=True, exist_ok=True)
    seed = int(config.get("seed", 0))
    rig = pm.registry("rigs").create(
        config["rig"]["name"], pm.context(config, seed, out.parent), config["rig"]
    )
    writer = RecordingWriter(out)
    writer.write_run(seed, config, pm.plugin_versions())
    for source, frame in frames:
        # the rig's hand-eye transform on /tf, so viewers place /camera/points
        writer.write_frame(frame, source=source, rig_to_base=rig.camera(frame).to_base)
        writer.end_chunk()
    writer.close("imported", 0)
    return out
