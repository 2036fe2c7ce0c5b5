"""The paper's start-point, end-point and shrink policies on synthetic observations."""

from __future__ import annotations

import dataclasses
import importlib
import math
from typing import Any

import numpy as np
import pytest
from omegaconf import OmegaConf
from reference_data import CAPTURES as REFERENCE_CAPTURES
from scipy.spatial import ConvexHull

from dough_framework.context import RunContext
from dough_framework.dcd import dcd
from dough_framework.errors import ConfigError
from dough_framework.geometry import (
    circle_polygon,
    distance_to_outline,
    equivalent_radius,
    fill_polygon,
    points_in_polygon,
    polygon_centroid,
    signed_distance,
)
from dough_framework.plugin_manager import DoughPluginManager
from dough_framework.types import Observation, Plan, StartChoice, Target

MODULES = (
    "dough_framework.plugins.start_points.centroid_2d",
    "dough_framework.plugins.start_points.centroid_3d",
    "dough_framework.plugins.start_points.highest_point",
    "dough_framework.plugins.start_points.dcd",
    "dough_framework.plugins.end_points.rays",
    "dough_framework.plugins.shrink.push",
)
CENTER = np.array([0.172, 0.006])  # the original rig's target centre, base frame
R_T40 = 0.0508  # T4.0
SPACING = 0.004  # the real clouds' voxel grid


def press(h: float) -> float:
    """The original pin-height law."""
    return 0.06 - 0.4 * h


@pytest.fixture(scope="module")
def pm() -> DoughPluginManager:
    pm = DoughPluginManager()
    for module in MODULES:
        pm.add_plugin(importlib.import_module(module), module, ("dough-framework", "test"))
    return pm


@pytest.fixture(scope="module")
def ctx(pm: DoughPluginManager, tmp_path_factory: pytest.TempPathFactory) -> RunContext:
    return pm.context({}, 0, tmp_path_factory.mktemp("run"))


def make(ctx: RunContext, kind: str, name: str, **values: Any) -> Any:
    return ctx.create(kind, {**values, "name": name})


def circle_target(radius: float = R_T40, center: np.ndarray = CENTER) -> Target:
    return Target(name="circle", outline=circle_polygon(center, radius, 256), center=center.copy())


def dome(center: np.ndarray, a: float, b: float, h0: float, n_outline: int = 300) -> Observation:
    """An elliptical blob: paraboloid heights ``h0 (1 - rho^2)`` on a 4 mm grid."""
    angles = 2 * np.pi * np.arange(n_outline) / n_outline
    outline = center + np.column_stack([a * np.cos(angles), b * np.sin(angles)])
    g = np.arange(-max(a, b), max(a, b) + 1e-12, SPACING)
    xx, yy = np.meshgrid(g, g)
    rho2 = (xx / a) ** 2 + (yy / b) ** 2
    keep = rho2 < 1.0
    cloud = np.column_stack([center[0] + xx[keep], center[1] + yy[keep], h0 * (1 - rho2[keep])])
    return with_cloud(outline, cloud)


def with_cloud(outline: np.ndarray, cloud: np.ndarray) -> Observation:
    return Observation(
        frame_index=0,
        stamp=0.0,
        mask=np.zeros((2, 2), dtype=bool),
        labels=np.zeros((2, 2), dtype=np.int32),
        n_fragments=1,
        outline=outline,
        cloud=cloud,
    )


# ------------------------------------------------------------------ registration


def test_every_policy_registers_a_hydra_friendly_config(pm: DoughPluginManager) -> None:
    expected = {
        "start_points": ["centroid_2d", "centroid_3d", "dcd", "highest_point"],
        "end_points": ["current", "target"],
        "shrink": ["disabled", "forward", "side"],
    }
    for kind, names in expected.items():
        registry = pm.registry(kind)
        assert registry.names() == names
        for entry in registry.entries():
            fields = dataclasses.fields(entry.config)
            assert fields[0].name == "name"
            assert entry.config().name == entry.name
            assert OmegaConf.structured(entry.config).name == entry.name
            assert entry.description


@pytest.mark.parametrize(
    ("kind", "name", "values"),
    [
        ("start_points", "centroid_2d", {"k": 0}),
        ("start_points", "centroid_3d", {"weighting": "voxel"}),
        ("start_points", "highest_point", {"neighbours": 0}),
        ("start_points", "dcd", {"alpha": 0.0}),
        ("start_points", "dcd", {"scale_m": -1.0}),
        ("end_points", "target", {"n_rays": 0}),
        ("shrink", "side", {"tolerance_m": -0.001}),
    ],
)
def test_bad_params_raise_config_errors(
    ctx: RunContext, kind: str, name: str, values: dict[str, Any]
) -> None:
    with pytest.raises(ConfigError):
        make(ctx, kind, name, **values)


# ------------------------------------------------------------------ start points


@pytest.mark.parametrize("name", ["centroid_2d", "centroid_3d", "highest_point", "dcd"])
def test_start_points_need_a_cloud(ctx: RunContext, name: str) -> None:
    obs = dome(CENTER, 0.03, 0.02, 0.015)
    empty = with_cloud(obs.outline, np.empty((0, 3)))
    assert make(ctx, "start_points", name)(empty, circle_target()) is None


def test_centroid_2d_needs_an_outline(ctx: RunContext) -> None:
    obs = dome(CENTER, 0.03, 0.02, 0.015)
    no_outline = with_cloud(np.empty((0, 2)), obs.cloud)
    assert make(ctx, "start_points", "centroid_2d")(no_outline, circle_target()) is None


def test_highest_point_is_the_dome_top(ctx: RunContext) -> None:
    c = CENTER + [0.01, -0.005]
    s = make(ctx, "start_points", "highest_point")(dome(c, 0.03, 0.02, 0.018), circle_target())
    assert isinstance(s, StartChoice) and s.direction is None
    assert np.hypot(s.point[0] - c[0], s.point[1] - c[1]) <= SPACING
    assert s.point[2] == pytest.approx(0.018, abs=0.002)


def test_highest_point_filters_a_spike(ctx: RunContext) -> None:
    c = CENTER.copy()
    obs = dome(c, 0.03, 0.03, 0.015)
    spike = np.array([[c[0] + 0.02, c[1], 0.05]])
    noisy = with_cloud(obs.outline, np.vstack([obs.cloud, spike]))
    robust = make(ctx, "start_points", "highest_point")(noisy, circle_target())
    raw = make(ctx, "start_points", "highest_point", neighbours=1)(noisy, circle_target())
    assert raw.point == pytest.approx((c[0] + 0.02, c[1], 0.05))
    assert np.hypot(robust.point[0] - c[0], robust.point[1] - c[1]) <= SPACING
    assert robust.point[2] < 0.016


def test_highest_point_is_the_centre_of_a_plateau(ctx: RunContext) -> None:
    obs = dome(CENTER, 0.03, 0.03, 0.015)
    flat = obs.cloud.copy()
    flat[:, 2] = np.minimum(flat[:, 2], 0.010)  # a flat top of radius ~17 mm
    s = make(ctx, "start_points", "highest_point")(with_cloud(obs.outline, flat), circle_target())
    assert np.hypot(s.point[0] - CENTER[0], s.point[1] - CENTER[1]) <= SPACING


def test_centroid_2d_of_a_symmetric_blob_is_its_centre(ctx: RunContext) -> None:
    c = CENTER + [0.012, 0.004]
    obs = dome(c, 0.035, 0.02, 0.016)
    s = make(ctx, "start_points", "centroid_2d")(obs, circle_target())
    assert s.point[:2] == pytest.approx(tuple(c), abs=1e-9)
    nearest = np.argsort(np.hypot(*(obs.cloud[:, :2] - c).T))[:3]
    assert s.point[2] == pytest.approx(float(obs.cloud[nearest, 2].mean()))
    one = make(ctx, "start_points", "centroid_2d", k=1)(obs, circle_target())
    assert one.point[2] == pytest.approx(float(obs.cloud[nearest[0], 2]))


def test_centroid_2d_of_an_off_centre_l_shape(ctx: RunContext) -> None:
    # an L of two unit squares side by side plus one on top (area 3, centroid (5/6, 5/6))
    ell = 0.01 * np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]], float) + CENTER
    cloud = np.column_stack([ell, np.full(6, 0.01)])
    s = make(ctx, "start_points", "centroid_2d")(with_cloud(ell, cloud), circle_target())
    assert s.point[:2] == pytest.approx(tuple(CENTER + 0.01 * 5 / 6), abs=1e-12)


def test_centroid_3d_column_weighting_is_the_solid_centre(ctx: RunContext) -> None:
    c = CENTER + [-0.01, 0.003]
    obs = dome(c, 0.03, 0.03, 0.018)
    target = circle_target()
    column = make(ctx, "start_points", "centroid_3d", weighting="column")(obs, target)
    point = make(ctx, "start_points", "centroid_3d", weighting="point")(obs, target)
    for s in (column, point):
        assert s.point[:2] == pytest.approx(tuple(c), abs=1e-9)
    # paraboloid: the solid's centre of mass is at h0 / 3, the mean surface height h0 / 2
    assert column.point[2] == pytest.approx(0.018 / 3, rel=0.05)
    assert point.point[2] == pytest.approx(0.018 / 2, rel=0.05)


def test_centroid_3d_columns_ignore_side_wall_points(ctx: RunContext) -> None:
    obs = dome(CENTER, 0.03, 0.03, 0.018)
    east = obs.cloud[obs.cloud[:, 0] > CENTER[0] + 0.01]
    wall = east.copy()
    wall[:, 2] *= 0.5  # extra points below the surface in the same columns
    walled = with_cloud(obs.outline, np.vstack([obs.cloud, wall]))
    target = circle_target()
    base = make(ctx, "start_points", "centroid_3d", weighting="column")(obs, target)
    column = make(ctx, "start_points", "centroid_3d", weighting="column")(walled, target)
    point = make(ctx, "start_points", "centroid_3d", weighting="point")(walled, target)
    assert column.point == pytest.approx(base.point, abs=1e-9)
    assert point.point[0] > CENTER[0] + 0.002  # the plain mean is dragged east


def test_centroid_3d_follows_the_thick_side(ctx: RunContext) -> None:
    obs = dome(CENTER, 0.03, 0.03, 0.018)
    ramp = obs.cloud.copy()
    ramp[:, 2] = 0.002 + 0.3 * (ramp[:, 0] - ramp[:, 0].min())  # thicker toward +x
    target = circle_target()
    column = make(ctx, "start_points", "centroid_3d", weighting="column")(
        with_cloud(obs.outline, ramp), target
    )
    point = make(ctx, "start_points", "centroid_3d", weighting="point")(
        with_cloud(obs.outline, ramp), target
    )
    assert column.point[0] > point.point[0] + 0.005
    assert point.point[0] == pytest.approx(CENTER[0], abs=1e-9)


def test_dcd_start_is_the_steepest_cloud_point(ctx: RunContext) -> None:
    obs = dome(CENTER + [0.015, 0.0], 0.03, 0.025, 0.016)
    target = circle_target()
    s = make(ctx, "start_points", "dcd", spacing_m=SPACING)(obs, target)
    i = int(np.flatnonzero(np.all(obs.cloud == np.asarray(s.point), axis=1))[0])
    lattice = fill_polygon(target.outline, SPACING)
    disc = np.column_stack([lattice, np.zeros(len(lattice))])
    grad = dcd(obs.cloud, disc, 1000.0, scale=equivalent_radius(target.outline)).grad[:, :2]
    mags = np.hypot(grad[:, 0], grad[:, 1])
    assert i == int(np.argmax(mags))
    assert s.direction == pytest.approx(tuple(-grad[i] / mags[i]))
    assert math.hypot(*s.direction) == pytest.approx(1.0)


def test_dcd_rolls_toward_the_uncovered_target(ctx: RunContext) -> None:
    target = circle_target()
    lattice = fill_polygon(target.outline, SPACING)
    east = lattice[lattice[:, 0] > CENTER[0] + 0.01]  # a thin sheet on the east part
    obs = with_cloud(target.outline, np.column_stack([east, np.full(len(east), 0.001)]))
    s = make(ctx, "start_points", "dcd", spacing_m=SPACING)(obs, target)
    assert s.direction == pytest.approx((-1.0, 0.0), abs=1e-6)
    assert s.point[0] == pytest.approx(east[:, 0].min())  # on the sheet's west edge


# ------------------------------------------------------------------ end points


def _offset_dough() -> tuple[Observation, StartChoice, float]:
    offset = 0.02
    obs = dome(CENTER + [offset, 0.0], 0.025, 0.025, 0.015)
    return obs, StartChoice(point=(CENTER[0] + offset, CENTER[1], 0.015)), offset


def test_end_target_lies_on_the_target_toward_the_largest_gap(ctx: RunContext) -> None:
    obs, start, offset = _offset_dough()
    target = circle_target()
    e = np.asarray(make(ctx, "end_points", "target")(obs, target, start))
    assert distance_to_outline(e, target.outline)[0] < 1e-9
    d = e - start.point[:2]
    assert math.atan2(d[1], d[0]) == pytest.approx(math.pi)  # toward -x
    assert np.linalg.norm(d) == pytest.approx(R_T40 + offset, rel=1e-4)


def test_end_current_lies_on_the_dough_outline(ctx: RunContext) -> None:
    obs, start, _ = _offset_dough()
    e = np.asarray(make(ctx, "end_points", "current")(obs, circle_target(), start))
    assert distance_to_outline(e, obs.outline)[0] < 1e-9
    assert e - start.point[:2] == pytest.approx([-0.025, 0.0], abs=1e-4)


def test_end_point_uses_the_start_policys_direction(ctx: RunContext) -> None:
    obs, start, offset = _offset_dough()
    north = StartChoice(point=start.point, direction=(0.0, 2.0))
    target = circle_target()
    for name in ("target", "current"):
        e = np.asarray(make(ctx, "end_points", name)(obs, target, north))
        assert e[0] == pytest.approx(start.point[0], abs=1e-12)
        assert e[1] > start.point[1]
    e = make(ctx, "end_points", "target")(obs, target, north)
    assert e[1] - CENTER[1] == pytest.approx(math.sqrt(R_T40**2 - offset**2), rel=1e-4)


def test_no_end_point_when_the_dough_covers_the_target(ctx: RunContext) -> None:
    obs = dome(CENTER, 0.06, 0.06, 0.004)
    start = StartChoice(point=(CENTER[0], CENTER[1], 0.004))
    for name in ("target", "current"):
        assert make(ctx, "end_points", name)(obs, circle_target(), start) is None


def test_directions_where_the_dough_is_outside_are_ignored(ctx: RunContext) -> None:
    # the dough pokes out of the target toward +x: a fixed +x direction has no gap, so
    # the end point falls back to the largest gap of all rays, which points back (-x)
    obs = dome(CENTER + [0.03, 0.0], 0.03, 0.02, 0.01)
    start = StartChoice(point=(CENTER[0] + 0.03, CENTER[1], 0.01), direction=(1.0, 0.0))
    free = StartChoice(point=start.point)
    end = make(ctx, "end_points", "target")
    e = np.asarray(end(obs, circle_target(), free))
    assert e[0] < start.point[0]
    assert np.allclose(end(obs, circle_target(), start), e)


def test_more_rays_resolve_the_direction(ctx: RunContext) -> None:
    # the largest gap lies at 100 degrees: 4 rays can only pick 90, 360 rays pick 100
    ang = math.radians(100.0)
    shift = -0.02 * np.array([math.cos(ang), math.sin(ang)])
    obs = dome(CENTER + shift, 0.02, 0.02, 0.01)
    start = StartChoice(point=(*(CENTER + shift), 0.01))
    target = circle_target()
    for n, expected in ((4, 90.0), (360, 100.0)):
        e = np.asarray(make(ctx, "end_points", "target", n_rays=n)(obs, target, start))
        d = e - start.point[:2]
        assert math.degrees(math.atan2(d[1], d[0])) == pytest.approx(expected, abs=1e-6)


# ------------------------------------------------------------------ shrink


def test_shrink_disabled_never_fires(ctx: RunContext) -> None:
    obs = dome(CENTER + [0.04, 0.0], 0.03, 0.03, 0.01)
    assert make(ctx, "shrink", "disabled")(obs, circle_target(), press) is None


@pytest.mark.parametrize("name", ["forward", "side"])
def test_shrink_fires_only_beyond_tolerance(ctx: RunContext, name: str) -> None:
    target = circle_target()
    inside = dome(CENTER + [0.01, 0.0], 0.03, 0.03, 0.01)
    within_tol = dome(CENTER + [0.023, 0.0], 0.03, 0.03, 0.01)  # 2.2 mm outside
    policy = make(ctx, "shrink", name)
    assert signed_distance(within_tol.outline, target.outline).max() == pytest.approx(
        0.0022, abs=1e-4
    )
    assert policy(inside, target, press) is None
    assert policy(within_tol, target, press) is None
    assert make(ctx, "shrink", name, tolerance_m=0.001)(within_tol, target, press) is not None


@pytest.mark.parametrize(
    ("name", "kind", "along", "offset"),
    [("forward", "shrink_forward", False, 0.010), ("side", "shrink_side", True, 0.0295)],
)
def test_shrink_pushes_the_farthest_point_back_inside(
    ctx: RunContext, name: str, kind: str, along: bool, offset: float
) -> None:
    target = circle_target()
    ang = math.radians(30.0)
    u_out = np.array([math.cos(ang), math.sin(ang)])
    obs = dome(CENTER + 0.03 * u_out, 0.03, 0.03, 0.01)  # 9.2 mm outside along 30 degrees
    plan = make(ctx, "shrink", name)(obs, target, press)
    assert isinstance(plan, Plan)
    f, e = np.asarray(plan.start[:2]), np.asarray(plan.end[:2])
    assert plan.start[2] == plan.end[2] == 0.0
    assert f == pytest.approx(CENTER + 0.06 * u_out, abs=1e-4)
    assert signed_distance(e, target.outline)[0] == pytest.approx(-0.004, abs=1e-4)
    s = plan.stroke
    assert s.kind == kind and s.pin_along_motion is along
    assert s.start[2] == s.end[2] == press(0.0)
    assert s.yaw == pytest.approx(ang - math.pi, abs=1e-3)
    assert np.asarray(s.start[:2]) == pytest.approx(f + offset * u_out, abs=1e-9)
    # the pin centre runs the pushing surface's path F -> E, offset behind it
    assert np.asarray(s.end[:2]) == pytest.approx(
        e - offset * (e - f) / np.hypot(*(e - f)), abs=1e-9
    )


# ------------------------------------------------------------------ determinism


def test_policies_are_deterministic(ctx: RunContext) -> None:
    obs = dome(CENTER + [0.02, -0.01], 0.04, 0.025, 0.017)
    spill = dome(CENTER + [0.04, 0.0], 0.03, 0.03, 0.01)
    target = circle_target()
    for name in ("centroid_2d", "centroid_3d", "highest_point", "dcd"):
        a = make(ctx, "start_points", name)(obs, target)
        b = make(ctx, "start_points", name)(obs, target)
        assert a == b
        for end in ("target", "current"):
            policy = make(ctx, "end_points", end)
            assert policy(obs, target, a) == policy(obs, target, a)
    for name in ("forward", "side"):
        assert make(ctx, "shrink", name)(spill, target, press) == make(ctx, "shrink", name)(
            spill, target, press
        )


def test_start_points_do_not_depend_on_cloud_order(ctx: RunContext) -> None:
    obs = dome(CENTER + [0.02, -0.01], 0.04, 0.025, 0.017)
    perm = np.random.default_rng(7).permutation(len(obs.cloud))
    shuffled = with_cloud(obs.outline, obs.cloud[perm])
    target = circle_target()
    for name in ("centroid_3d", "highest_point", "dcd"):
        a = make(ctx, "start_points", name)(obs, target)
        b = make(ctx, "start_points", name)(shuffled, target)
        assert a.point == pytest.approx(b.point, abs=1e-12)


def test_dcd_caches_the_target_per_outline(ctx: RunContext) -> None:
    obs = dome(CENTER + [0.015, 0.0], 0.03, 0.025, 0.016)
    policy = make(ctx, "start_points", "dcd")
    small, big = circle_target(0.0445), circle_target(0.0575)
    assert policy(obs, small) == make(ctx, "start_points", "dcd")(obs, small)
    assert policy(obs, big) == make(ctx, "start_points", "dcd")(obs, big)


def test_results_do_not_touch_the_input(ctx: RunContext) -> None:
    obs = dome(CENTER + [0.04, 0.0], 0.03, 0.03, 0.01)
    before = (obs.cloud.copy(), obs.outline.copy())
    target = circle_target()
    for name in ("centroid_2d", "centroid_3d", "highest_point", "dcd"):
        make(ctx, "start_points", name)(obs, target)
    make(ctx, "shrink", "side")(obs, target, press)
    np.testing.assert_array_equal(obs.cloud, before[0])
    np.testing.assert_array_equal(obs.outline, before[1])


# ------------------------------------------------------------------ real clouds

CAPTURES = REFERENCE_CAPTURES / "dough-colors"
#: cloud (camera depth-optical frame) -> robot base, with the rig's measured z correction
CAMERA_TO_BASE = np.array(
    [
        [0.08870469, -0.9955393, -0.03213995, 0.175572],
        [-0.99605734, -0.08862224, -0.0039837, 0.0246511],
        [0.00111761, 0.03236661, -0.99947544, 0.595534 + 0.005468627771547538],
    ]
)


def real_observation(name: str) -> Observation:
    path = CAPTURES / f"pc-{name}.npy"
    if not path.is_file():
        pytest.skip(f"reference capture {path} is not available")
    cloud = np.load(path, allow_pickle=False) @ CAMERA_TO_BASE[:, :3].T + CAMERA_TO_BASE[:, 3]
    hull = ConvexHull(cloud[:, :2])
    return with_cloud(cloud[hull.vertices, :2], cloud)


@pytest.mark.parametrize(
    "name", [f"{c}{i}" for c in ("green", "orange", "purple") for i in (1, 2, 3)]
)
def test_start_and_end_points_on_real_clouds(ctx: RunContext, name: str) -> None:
    obs = real_observation(name)
    z = obs.cloud[:, 2]
    # centre the target on the blob so every policy has room to roll
    target = circle_target(center=polygon_centroid(obs.outline))
    raw = make(ctx, "start_points", "highest_point", neighbours=1, plateau_m=0.0)(obs, target)
    assert raw.point[2] == z.max()
    robust = make(ctx, "start_points", "highest_point")(obs, target)
    assert np.percentile(z, 90) <= robust.point[2] <= z.max()
    c3 = make(ctx, "start_points", "centroid_3d", weighting="column")(obs, target)
    assert points_in_polygon(np.asarray(c3.point[:2]), obs.outline)[0]
    assert 0.0 < c3.point[2] < z.max()
    d = make(ctx, "start_points", "dcd")(obs, target)
    assert any(np.array_equal(p, d.point) for p in obs.cloud)
    assert math.hypot(*d.direction) == pytest.approx(1.0)
    for start in (robust, c3):
        for end in ("target", "current"):
            e = make(ctx, "end_points", end)(obs, target, start)
            assert e is not None
            outline = target.outline if end == "target" else obs.outline
            assert distance_to_outline(np.asarray(e), outline)[0] < 1e-9
