"""``dough perceive IMAGE``: run perception on one capture and print what it sees.

Target (centre, radius, metric size), dough (area, fragments), IoU (pixels and metric
grid) and, with ``--depth`` or ``--points``, heights. A frame with the target and no
dough reports the target and "no dough" (``"dough": null`` in ``--json``), exit code 0;
with depth, flat saturated regions (a print) are not dough. Errors are one line on
stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from dough_framework.commands.key_values import key_values
from dough_framework.errors import DoughError, PerceptionError
from dough_framework.geometry import polygon_centroid, polygon_signed_area
from dough_framework.perception.metrics import height_at
from dough_framework.perception.params import PerceptionParams
from dough_framework.perception.points_file import read_points
from dough_framework.types import Frame, Metrics, Observation, Target
from dough_framework.validation import typed_params

INCH = 0.0254


def add_parser(sub: Any) -> None:
    parser = sub.add_parser(
        "perceive",
        help="detect target and dough in one image; IoU, areas, heights (with depth)",
        description=__doc__,
    )
    parser.add_argument("image", metavar="IMAGE", help="colour image (PNG/JPEG, BGR as stored)")
    parser.add_argument("--depth", metavar="PNG", help="aligned 16-bit depth image (z16 units)")
    parser.add_argument(
        "--points", metavar="NPY", help="N x 3 cloud in the camera frame (original rig's .npy)"
    )
    parser.add_argument(
        "--rig",
        default=None,
        help="rig calibration (default: original with --points, else pinhole)",
    )
    parser.add_argument("--target", default="circle", help="target shape plugin (default circle)")
    parser.add_argument(
        "-p",
        "--target-param",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="target parameter, e.g. -p diameter_in=4.5 (repeatable)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the command; 0 on success, 2 (one line on stderr) on bad input."""
    try:
        report = perceive(args)
    except DoughError as exc:
        print(f"dough perceive: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(report))
    else:
        print(_text(report))
    return 0


def perceive(args: argparse.Namespace) -> dict[str, Any]:
    """Everything the command reports, as plain data."""
    from dough_framework.perception.pipeline import NoDough, Perception  # open3d: 0.7 s
    from dough_framework.plugin_manager import build_plugin_manager

    frame = _frame(args)
    pm = build_plugin_manager()
    ctx = pm.context({}, 0, Path("."))
    rig_name = args.rig or ("original" if args.points else "pinhole")
    rig = pm.registry("rigs").create(rig_name, ctx, {})
    targets = pm.registry("targets")
    given = key_values(args.target_param, "-p")
    params = typed_params(targets.get(args.target).config, given, "-p ")
    values = {f.name: getattr(params, f.name) for f in dataclasses.fields(params)}
    find_target = targets.create(args.target, ctx, {**values, "name": args.target})
    try:
        target: Target = find_target(frame, rig)
        perception = Perception(rig, PerceptionParams())
        try:
            obs = perception.observe(frame, need_cloud=False)
        except NoDough as exc:
            return _report(args, rig_name, target, None, None, str(exc))
        return _report(args, rig_name, target, obs, perception.evaluate(obs, target))
    except cv2.error as exc:  # OpenCV refusing a parameter or an image
        message = str(exc).strip().splitlines()[-1]
        raise PerceptionError(f"OpenCV refused the input: {message}") from None


def _frame(args: argparse.Namespace) -> Frame:
    color = _read_image(args.image, cv2.IMREAD_COLOR, "IMAGE")
    depth = None
    if args.depth:
        depth = _read_image(args.depth, cv2.IMREAD_UNCHANGED, "--depth")
        if depth.ndim != 2 or depth.dtype != np.uint16:
            raise PerceptionError(
                f"--depth {args.depth} must be a single-channel 16-bit PNG (z16), "
                f"got {depth.dtype} with shape {depth.shape}"
            )
    points = None
    if args.points:
        path = Path(args.points)
        if not path.is_file():
            raise PerceptionError(f"--points {path}: no such file")
        try:
            points = read_points(path)
        except ValueError as exc:
            raise PerceptionError(f"--points {path} {exc}") from None
    return Frame(index=0, stamp=0.0, color=color, depth=depth, points_camera=points)


def _read_image(name: str, flags: int, what: str) -> np.ndarray:
    path = Path(name)
    if not path.is_file():
        raise PerceptionError(f"{what} {path}: no such file")
    image = cv2.imread(str(path), flags)
    if image is None:
        raise PerceptionError(f"{what} {path} is not an image OpenCV can read")
    return image


def _finite(x: float) -> float | None:
    return None if math.isnan(x) else float(x)


def _report(
    args: argparse.Namespace,
    rig: str,
    target: Target,
    obs: Observation | None,
    m: Metrics | None,
    no_dough: str | None = None,
) -> dict[str, Any]:
    """The report; ``obs`` and ``m`` are None for a frame without dough (``no_dough``
    says why)."""
    area_t = abs(polygon_signed_area(target.outline))
    report: dict[str, Any] = {
        "image": args.image,
        "rig": rig,
        "target": {
            "name": target.name,
            "center_px": target.params.get("center_px"),
            "radius_px": target.params.get("radius_px"),
            "center_m": [float(v) for v in target.center],
            "diameter_m": 2 * math.sqrt(area_t / math.pi),
            "area_m2": area_t,
        },
        "dough": None,
        "iou": None,
        "heights": None,
    }
    if obs is None or m is None:
        report["no_dough"] = no_dough
        return report
    report["dough"] = {
        "area_px": int(np.count_nonzero(obs.mask)),
        "area_m2": m.dough_area_m2,
        "n_fragments": obs.n_fragments,
        "fragment_areas_m2": obs.fragment_areas_m2,
    }
    report["iou"] = {"pixel": _finite(m.iou_px), "metric": m.iou}  # default iou_mode: metric
    if len(obs.cloud):
        centroid = polygon_centroid(obs.outline)
        report["heights"] = {
            "max_height_m": m.max_height,
            "height_at_centroid_m": height_at(obs.cloud, centroid),
            "centroid_m": [float(v) for v in centroid],
            "chamfer_m": m.chamfer,
            "n_points": len(obs.cloud),
        }
    else:
        report["note"] = (
            "heights need depth: pass --depth PNG or --points NPY (without depth a flat, "
            "saturated print counts as dough)"
        )
    return report


def _text(r: dict[str, Any]) -> str:
    t, d, iou, h = r["target"], r["dough"], r["iou"], r["heights"]
    lines = [f"image     {r['image']}  (rig {r['rig']})"]
    where = f"centre {_num(t['center_px'])} px" if t["center_px"] is not None else ""
    if t["radius_px"] is not None:
        where += f", radius {t['radius_px']:.1f} px"
    lines.append(
        f"target    {t['name']}: {where + ', ' if where else ''}centre "
        f"({t['center_m'][0]:.4f}, {t['center_m'][1]:.4f}) m, diameter "
        f"{t['diameter_m'] * 1000:.1f} mm ({t['diameter_m'] / INCH:.2f} in)"
    )
    if d is None:
        lines.append(f"dough     none: {r['no_dough']}")
        return "\n".join(lines)
    frags = ", ".join(f"{a * 1e6:.0f}" for a in d["fragment_areas_m2"])
    lines.append(
        f"dough     {d['area_px']} px, {d['area_m2'] * 1e6:.0f} mm^2 (largest); "
        f"{d['n_fragments']} fragment(s): {frags} mm^2"
    )
    pixel = "n/a" if iou["pixel"] is None else f"{iou['pixel']:.3f}"
    lines.append(f"IoU       pixel {pixel}, metric {iou['metric']:.3f}")
    if h is None:
        lines.append(f"heights   {r['note']}")
    else:
        lines.append(
            f"heights   max {h['max_height_m'] * 1000:.1f} mm, at dough centroid "
            f"{h['height_at_centroid_m'] * 1000:.1f} mm; Chamfer to target disc "
            f"{h['chamfer_m'] * 1000:.1f} mm ({h['n_points']} points)"
        )
    return "\n".join(lines)


def _num(values: Any) -> str:
    return "(" + ", ".join(f"{float(v):.1f}" for v in values) + ")"
