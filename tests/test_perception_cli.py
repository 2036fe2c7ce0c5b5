"""``dough perceive`` (built through its own add_parser) and the perception plugins."""

from __future__ import annotations

import argparse
import json
import math
import warnings
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from dough_framework.commands import perceive
from dough_framework.perception.synthetic import Blob, Scene, render
from dough_framework.plugin_manager import build_plugin_manager

CONF = Path(__file__).resolve().parents[1] / "conf"
#: A filled, saturated disk printed on the sheet (no height): a colour test alone takes
#: it for dough.
PRINTED_DISK = Blob((0.19, -0.02), 0.022, 0.0, (200, 60, 20))


def parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="dough")
    perceive.add_parser(parser.add_subparsers(dest="command"))
    return parser.parse_args(["perceive", *argv])


def call(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    args = parse(argv)
    with warnings.catch_warnings():  # plugins of other parts that fail to load
        warnings.simplefilter("ignore")
        rc = args.func(args)
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    d = tmp_path_factory.mktemp("perceive")
    frame = render(Scene(blobs=[Blob((0.172, 0.006), 0.028, 0.018, (40, 120, 30))]))
    printed = render(Scene(blobs=[PRINTED_DISK]))
    both = render(Scene(blobs=[PRINTED_DISK, Blob((0.15, 0.03), 0.02, 0.015, (40, 120, 30))]))
    assert frame.depth is not None and printed.depth is not None and both.depth is not None
    out: dict[str, np.ndarray] = {
        "color": frame.color,
        "depth": frame.depth,
        "small_depth": cv2.resize(frame.depth, (320, 240), interpolation=cv2.INTER_NEAREST),
        "zero_depth": np.zeros_like(frame.depth),
        "blank": render(Scene(target_radius=0.0)).color,
        "sheet": render(Scene()).color,
        "sheet_depth": render(Scene()).depth,
        "print": printed.color,
        "print_depth": printed.depth,
        "print_and_dough": both.color,
        "print_and_dough_depth": both.depth,
    }
    paths = {}
    for name, image in out.items():
        paths[name] = str(d / f"{name}.png")
        cv2.imwrite(paths[name], image)
    paths["text"] = str(d / "notes.png")
    Path(paths["text"]).write_text("not an image")
    paths["missing"] = str(d / "missing.png")
    for name, array in (
        ("string_points", np.array([["a", "b", "c"]])),
        ("record_points", np.zeros(4, dtype=[("x", "f8"), ("y", "f8"), ("z", "f8")])),
        ("flat_points", np.zeros(12)),
    ):
        paths[name] = str(d / f"{name}.npy")
        np.save(paths[name], array)
    paths["text_points"] = str(d / "notes.npy")  # not .npy: numpy takes it for a pickle
    Path(paths["text_points"]).write_text("x y z")
    paths["empty_points"] = str(d / "empty.npy")
    Path(paths["empty_points"]).write_bytes(b"")
    return paths


def test_image_only_reports_2d_results_and_asks_for_depth(
    files: dict[str, str], capsys: pytest.CaptureFixture[str]
) -> None:
    rc, out, err = call([files["color"]], capsys)
    assert rc == 0, err
    assert "radius 51" in out and "1 fragment(s)" in out
    assert "heights need depth" in out


def test_json_with_depth_has_heights(
    files: dict[str, str], capsys: pytest.CaptureFixture[str]
) -> None:
    rc, out, err = call([files["color"], "--depth", files["depth"], "--json"], capsys)
    assert rc == 0, err
    report = json.loads(out)
    assert report["rig"] == "pinhole"
    assert report["target"]["radius_px"] == pytest.approx(51.6, abs=1.5)
    assert report["dough"]["n_fragments"] == 1
    assert 0.0 < report["iou"]["pixel"] < 1.0 and 0.0 < report["iou"]["metric"] < 1.0
    assert report["heights"]["max_height_m"] == pytest.approx(0.018, abs=0.004)


def test_target_parameters_from_the_command_line(
    files: dict[str, str], capsys: pytest.CaptureFixture[str]
) -> None:
    rc, out, err = call(
        [files["color"], "--rig", "original", "-p", "detect=false", "-p", "diameter_in=4.5"],
        capsys,
    )
    assert rc == 0, err
    assert "(4.50 in)" in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["text"], "not an image"),
        (["missing"], "no such file"),
        (["blank"], "no target circle found"),
        (["color", "--depth", "small_depth"], "align depth to colour"),
        (["color", "--depth", "zero_depth"], "all zero"),
        (["color", "--depth", "text"], "not an image"),
        (["color", "--points", "missing"], "no such file"),
        (["color", "--rig", "nonesuch"], "unknown rig"),
        (["color", "-p", "diameter"], "KEY=VALUE"),
        (["color", "-p", "diameter_in=abc"], "-p diameter_in: Value 'abc'"),
        (["color", "-p", "diameter_in=[1,2]"], "-p diameter_in: "),
        (["color", "-p", "center_m=abc"], "-p center_m: "),
        (["color", "-p", "center_m=[0.1]"], "-p center_m has 1 values; it needs 2"),
        (["color", "-p", "hough_dp=-1"], "-p hough_dp = -1.0 is not allowed"),
        (["color", "-p", "detect=maybe"], "-p detect: Value 'maybe' is not a valid bool"),
        (["color", "-p", "diameter_in=nan"], "-p diameter_in = nan is not allowed"),
        (["color", "-p", "radius=3"], "-p radius: Key 'radius' not in"),
        (["color", "-p", "diameter_in=[1,"], "-p diameter_in: '[1,' is not a value"),
        (["color", "--points", "string_points"], "it must be an N x 3 array of numbers"),
        (["color", "--points", "record_points"], "it must be an N x 3 array of numbers"),
        (["color", "--points", "flat_points"], "has shape (12,); it must be N x 3"),
        (["color", "--points", "text_points"], "pickled objects, which are never loaded"),
        (["color", "--points", "empty_points"], "is empty: no numpy .npy array in it"),
    ],
)
def test_errors_are_one_line_and_exit_2(
    files: dict[str, str], capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    resolved = [files.get(a, a) for a in argv]
    rc, out, err = call(resolved, capsys)
    assert rc == 2
    assert out == ""
    assert err.count("\n") == 1 and message in err and "Traceback" not in err


@pytest.mark.parametrize("depth", [None, "sheet_depth"])
def test_target_without_dough_reports_the_target_and_no_dough(
    files: dict[str, str], capsys: pytest.CaptureFixture[str], depth: str | None
) -> None:
    extra = ["--depth", files[depth]] if depth else []
    rc, out, err = call([files["sheet"], *extra, "--json"], capsys)
    assert rc == 0, err
    report = json.loads(out)
    assert report["dough"] is None and report["iou"] is None and report["heights"] is None
    assert report["target"]["radius_px"] == pytest.approx(51.6, abs=1.5)
    assert "no dough in frame 0" in report["no_dough"]
    rc, out, err = call([files["sheet"], *extra], capsys)
    assert rc == 0 and "target    circle" in out and "dough     none: no dough" in out


def test_a_flat_printed_disk_is_not_dough_with_depth(
    files: dict[str, str], capsys: pytest.CaptureFixture[str]
) -> None:
    rc, out, err = call([files["print"], "--depth", files["print_depth"], "--json"], capsys)
    assert rc == 0, err
    report = json.loads(out)
    assert report["dough"] is None and "flat" in report["no_dough"]
    assert "min_dough_height_m" in report["no_dough"]
    # beside real dough the print is dropped and the dough alone is measured
    rc, out, err = call(
        [files["print_and_dough"], "--depth", files["print_and_dough_depth"], "--json"], capsys
    )
    assert rc == 0, err
    report = json.loads(out)
    assert report["dough"]["n_fragments"] == 1
    assert report["dough"]["area_m2"] == pytest.approx(math.pi * 0.02**2, rel=0.1)
    assert report["heights"]["max_height_m"] == pytest.approx(0.015, abs=0.003)


def test_without_depth_a_print_counts_as_dough_and_the_output_says_so(
    files: dict[str, str], capsys: pytest.CaptureFixture[str]
) -> None:
    rc, out, err = call([files["print"], "--json"], capsys)
    assert rc == 0, err
    report = json.loads(out)
    assert report["dough"]["n_fragments"] == 1
    assert "without depth a flat, saturated print counts as dough" in report["note"]


def test_plugins_are_registered_under_their_names() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pm = build_plugin_manager()
    assert {"pinhole", "original"} <= set(pm.registry("rigs").names())
    assert {"circle", "ellipse", "mask"} <= set(pm.registry("targets").names())
    params = pm.registry("targets").params("circle", {"diameter_in": 3.5})
    assert params.diameter_in == 3.5 and params.detect is True
    assert pm.registry("rigs").params("original").z_correction_m == pytest.approx(0.0054686, 1e-4)


@pytest.mark.parametrize(("preset", "inch"), [("t3_5", 3.5), ("t4_0", 4.0), ("t4_5", 4.5)])
def test_target_presets_extend_the_circle_node(preset: str, inch: float) -> None:
    node = yaml.safe_load((CONF / "target" / f"{preset}.yaml").read_text())
    assert node == {"defaults": ["circle", "_self_"], "diameter_in": inch}
