"""The simulated rig as the kernel sees it: frames, strokes, clock, plugins, seeds."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dough_framework.errors import ConfigError
from dough_framework.kernel import run_episode
from dough_framework.perception.targets import CircleTargetParams, design_outline
from dough_framework.plugin_manager import DoughPluginManager, build_plugin_manager
from dough_framework.sim.materials import MaterialParams, load_material
from dough_framework.sim.world import ArmParams, SceneParams, SimWorld
from dough_framework.types import Stroke

CENTRE = (0.172, 0.006)


@pytest.fixture(scope="module")
def pm() -> DoughPluginManager:
    return build_plugin_manager()


def world(seed: int = 0, material: str = "play_doh") -> SimWorld:
    outline = design_outline(CircleTargetParams())
    rngs = np.random.default_rng(np.random.SeedSequence([seed, 1]))
    cams = np.random.default_rng(np.random.SeedSequence([seed, 2]))
    return SimWorld(load_material(material), outline, rngs, cams)


def roll(start: tuple[float, float], end: tuple[float, float], z: float = 0.053) -> Stroke:
    yaw = float(np.arctan2(end[1] - start[1], end[0] - start[0]))
    return Stroke("roll", (*start, z), (*end, z), yaw)


def test_capture_gives_a_realsense_like_frame() -> None:
    w = world()
    frame = w.capture()
    assert frame.color.shape == (480, 640, 3) and frame.color.dtype == np.uint8
    assert frame.depth is not None and frame.depth.dtype == np.uint16
    assert frame.intrinsics is not None and frame.camera_to_base is not None
    assert frame.index == 0 and frame.stamp == 0.0 and frame.tactile_n is None
    plate = np.median(frame.depth[frame.depth > 0])
    assert 590 <= plate <= 610  # the plate about 0.60 m below the camera
    assert w.capture().index == 1


def test_a_stroke_advances_the_clock_and_reports_the_press() -> None:
    w = world()
    before = w.field.h.copy() if hasattr(w, "field") else None
    assert before is None  # built lazily
    result = w.execute(roll(CENTRE, (CENTRE[0] + 0.04, CENTRE[1])))
    assert result.ok, result.reason
    assert 6.0 < result.duration_s < 8.0
    assert w.now() == pytest.approx(result.duration_s)
    assert result.press_force_n is not None and result.press_force_n > 0.0
    assert result.pin_bottom_z is not None and 0.0 <= result.pin_bottom_z < 0.02
    frame = w.capture()
    assert frame.stamp == pytest.approx(w.now())
    assert frame.tactile_n == result.press_force_n


def test_an_unreachable_stroke_fails_and_leaves_the_dough() -> None:
    w = world()
    w.capture()
    h0 = w.field.h.copy()
    result = w.execute(roll((0.62, 0.0), (0.66, 0.0)))
    assert not result.ok and result.reason
    assert np.array_equal(w.field.h, h0)
    assert w.now() == 0.0


def test_same_seed_gives_identical_frames_and_different_seeds_do_not() -> None:
    frames = []
    for seed in (4, 4, 5):
        w = world(seed)
        w.capture()
        w.execute(roll(CENTRE, (CENTRE[0] + 0.03, CENTRE[1] + 0.02)))
        frames.append(w.capture())
    depths = [f.depth for f in frames]
    assert depths[0] is not None and depths[1] is not None and depths[2] is not None
    assert np.array_equal(frames[0].color, frames[1].color)
    assert np.array_equal(depths[0], depths[1])
    assert not np.array_equal(depths[0], depths[2])


def test_params_must_be_attached_before_the_world_runs() -> None:
    w = world()
    w.attach_scene(SceneParams(grid_size_m=0.2))
    w.attach_arm(ArmParams(force_cap_n=10.0))
    w.capture()
    assert w.field.shape == (200, 200)
    assert w.physics.arm.force_cap_n == 10.0
    with pytest.raises(ConfigError, match="already running"):
        w.attach_arm(ArmParams())


def test_the_sim_plugins_share_one_world(pm: DoughPluginManager, tmp_path: Path) -> None:
    config: dict[str, Any] = {
        "material": {"name": "plasticine", "flow_stress_pa": 9000.0},
        "target": {"name": "circle", "diameter_in": 4.5},
    }
    ctx = pm.context(config, 3, tmp_path)
    sensor = pm.registry("sensors").create(
        "sim", ctx, {"grid_size_m": 0.22, "camera": {"enable_noise": False}, "dough": {}}
    )
    actuator = pm.registry("actuators").create("sim", ctx, {"timing": {"overhead_s": 1.0}})
    assert sensor.world is actuator.world
    w = sensor.world
    frame = sensor.capture()
    assert w.material.name == "plasticine" and w.material.flow_stress_pa == 9000.0
    assert w.field.shape == (220, 220) and frame.color.shape == (480, 640, 3)
    result = actuator.execute(roll(CENTRE, (CENTRE[0], CENTRE[1] + 0.04)))
    assert result.ok and actuator.now() == pytest.approx(result.duration_s)
    assert w.timing.overhead_s == 1.0
    sensor.close()
    actuator.close()


def test_bad_sim_params_raise_config_errors(pm: DoughPluginManager, tmp_path: Path) -> None:
    ctx = pm.context({}, 0, tmp_path)
    with pytest.raises(ConfigError, match="camera"):
        pm.registry("sensors").create("sim", ctx, {"camera": {"focal": 3}})
    ctx2 = pm.context({}, 0, tmp_path)
    with pytest.raises(ConfigError, match="sensor.grid_cell_m"):  # before anything is built
        pm.registry("sensors").create("sim", ctx2, {"grid_cell_m": 0.01})


def _episode(pm: DoughPluginManager, tmp_path: Path, seed: int, rolls: int) -> list[Any]:
    from dough_framework.app import compose_config

    cfg = compose_config(["observers=[]", f"seed={seed}", f"max_rolls={rolls}"], pm)
    result = run_episode(cfg, tmp_path / f"run{seed}-{len(list(tmp_path.iterdir()))}", pm)
    return [r.metrics for r in result.records]


def test_same_seed_gives_the_same_run_and_seeds_differ(
    pm: DoughPluginManager, tmp_path: Path
) -> None:
    a = _episode(pm, tmp_path, 7, 3)
    b = _episode(pm, tmp_path, 7, 3)
    c = _episode(pm, tmp_path, 8, 3)
    assert [m.iou for m in a] == [m.iou for m in b]
    assert [m.max_height for m in a] == [m.max_height for m in b]
    assert a[0].iou != c[0].iou


def test_the_moulded_start_looks_like_the_real_logs(pm: DoughPluginManager, tmp_path: Path) -> None:
    """Initial IoU 0.30-0.32 against T4.0 and 16-23 mm max height, as in exp01."""
    for seed in (0, 1, 2):
        m = _episode(pm, tmp_path, seed, 0)[0]
        assert 0.28 <= m.iou <= 0.34
        assert 0.015 <= m.max_height <= 0.023


def test_positioning_errors_move_where_the_pin_lands_and_nothing_else() -> None:
    """With a calibration error the dough is rolled where the commanded stroke plus the
    run's offset is; the frames before the stroke, the offset for a seed and the
    error-free default all stay as they were."""
    stroke = roll(CENTRE, (CENTRE[0] + 0.04, CENTRE[1]))
    off = world(3)
    off.attach_arm(ArmParams(calibration_error_m=0.003))
    ideal = world(3)
    first = off.capture(), ideal.capture()
    np.testing.assert_array_equal(first[0].color, first[1].color)
    offset = off.calibration_offset_m
    assert 0.0 < float(np.hypot(*offset)) < 0.015
    again = world(3)
    again.attach_arm(ArmParams(calibration_error_m=0.003))
    again.capture()
    np.testing.assert_array_equal(again.calibration_offset_m, offset)
    assert off.execute(stroke).ok
    dx, dy = (float(v) for v in offset)
    shifted = roll((CENTRE[0] + dx, CENTRE[1] + dy), (CENTRE[0] + 0.04 + dx, CENTRE[1] + dy))
    assert ideal.execute(shifted).ok
    np.testing.assert_array_equal(off.field.h, ideal.field.h)
    unshifted = world(3)
    assert unshifted.execute(stroke).ok
    assert not np.array_equal(off.field.h, unshifted.field.h)


def test_repeatability_jitters_every_stroke_from_its_own_stream() -> None:
    stroke = roll(CENTRE, (CENTRE[0] + 0.04, CENTRE[1]))
    fields = []
    for rep in (0.0, 0.001, 0.001):
        w = world(5)
        w.attach_arm(ArmParams(repeatability_m=rep))
        assert w.execute(stroke).ok and w.execute(stroke).ok
        fields.append(w.field.h.copy())
    assert not np.array_equal(fields[0], fields[1])
    np.testing.assert_array_equal(fields[1], fields[2])


@pytest.mark.parametrize("name", ["calibration_error_m", "repeatability_m"])
def test_a_negative_positioning_error_is_refused(name: str) -> None:
    with pytest.raises(ConfigError, match=name):  # when the params are built
        ArmParams(**{name: -0.001})


def _volume_cm3(w: SimWorld) -> float:
    w.capture()
    return w.field.volume() * 1e6


@pytest.mark.parametrize("material", ["play_doh", "plasticine", "kinetic_sand"])
def test_each_material_is_moulded_as_tall_as_its_preset_says(material: str) -> None:
    """The moulded cylinder takes the material's ``moulded_height_m`` (exp01's doughs
    were moulded to different heights); ``sensor.dough.height_m`` overrides it."""
    moulded = load_material(material).moulded_height_m
    paper = MaterialParams().moulded_height_m  # the paper's 1.6 cm cylinder
    default, given = world(material=material), world(material=material)
    given.attach_scene(SceneParams(dough=replace(SceneParams().dough, height_m=paper)))
    ratio = _volume_cm3(default) / _volume_cm3(given)
    # the same draws, one cylinder taller: the volume grows about as the height does
    assert ratio == pytest.approx(moulded / paper, rel=0.05)
    if moulded != paper:
        assert ratio != pytest.approx(1.0, abs=1e-6)
