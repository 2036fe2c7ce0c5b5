"""The height-field dough physics: conservation, contact, pressing, relaxation."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
import pytest
from scipy.ndimage import binary_dilation, distance_transform_edt

from dough_framework.errors import ConfigError
from dough_framework.sim.dough import (
    SPLIT_HALF_WIDTH_M,
    SPLIT_MIN_PART,
    DoughPhysics,
    RollPhysics,
)
from dough_framework.sim.heightfield import HeightField
from dough_framework.sim.initial import InitialShape, moulded_cylinder
from dough_framework.sim.materials import MaterialParams, load_material, material_names
from dough_framework.sim.pin import Pin
from dough_framework.sim.press import ArmSpring, balance, dough_force
from dough_framework.sim.relax import max_excess, relax, settle
from dough_framework.sim.sweep import nearest_free, spread_into
from dough_framework.types import FloatArray

CENTRE = (0.172, 0.006)
MATERIALS = ("play_doh", "plasticine", "kinetic_sand")
#: The paper's 1.6 cm cylinder (the presets mould theirs as exp01 measured).
HEIGHT = MaterialParams().moulded_height_m


def dough(seed: int = 0, cell: float = 0.001) -> HeightField:
    return moulded_cylinder(
        0.22, cell, CENTRE, InitialShape(height_m=HEIGHT), np.random.default_rng(seed)
    )


Stroke = tuple[tuple[float, float], tuple[float, float], float, bool]


def random_strokes(rng: np.random.Generator, n: int) -> list[Stroke]:
    """Strokes from near the dough centre outward (some pressing hard, some sideways)."""
    out = []
    for _ in range(n):
        s = (CENTRE[0] + rng.uniform(-0.03, 0.03), CENTRE[1] + rng.uniform(-0.03, 0.03))
        a = rng.uniform(0, 2 * math.pi)
        length = rng.uniform(0.0, 0.06)
        e = (s[0] + length * math.cos(a), s[1] + length * math.sin(a))
        out.append((s, e, 0.06 - rng.uniform(0.0, 0.012), bool(rng.random() < 0.2)))
    return out


def roll_all(material: MaterialParams, field: HeightField, seed: int, n: int) -> list[float]:
    physics = DoughPhysics(material)
    rng = np.random.default_rng(seed)
    volumes = []
    for s, e, z, side in random_strokes(np.random.default_rng(seed + 100), n):
        physics.roll(field, s, e, z, pin_along_motion=side, rng=rng)
        assert np.all(np.isfinite(field.h)), "NaN or inf in the height field"
        assert field.h.min() >= 0.0, "negative thickness"
        volumes.append(field.volume())
    return volumes


@pytest.mark.parametrize("name", MATERIALS)
def test_volume_is_conserved_and_thickness_stays_valid(name: str) -> None:
    field = dough(seed=1)
    v0 = field.volume()
    volumes = roll_all(load_material(name), field, seed=3, n=12)
    worst = max(abs(v / v0 - 1.0) for v in volumes)
    assert worst < 1e-9
    assert not np.allclose(field.h, dough(seed=1).h), "the strokes did nothing"


def test_coarse_grid_random_strokes_never_break_the_field() -> None:
    field = dough(seed=2, cell=0.002)
    v0 = field.volume()
    volumes = roll_all(load_material("play_doh"), field, seed=5, n=25)
    assert abs(volumes[-1] / v0 - 1.0) < 1e-9


def test_a_stroke_that_misses_the_dough_changes_nothing() -> None:
    field = dough()
    before = field.h.copy()
    physics = DoughPhysics(load_material("play_doh"))
    result = physics.roll(field, (0.09, -0.08), (0.12, -0.09), 0.06 - 0.01)
    assert np.array_equal(field.h, before)
    assert result.displaced_m3 == 0.0 and not result.touched


def test_a_stroke_off_the_grid_changes_nothing() -> None:
    field = dough()
    before = field.h.copy()
    DoughPhysics(load_material("play_doh")).roll(field, (0.6, 0.4), (0.7, 0.4), 0.05)
    assert np.array_equal(field.h, before)


def test_repeated_central_rolls_lower_play_doh() -> None:
    field = dough()
    h0 = float(field.h.max())
    physics = DoughPhysics(load_material("play_doh"))
    for k in range(8):
        a = k * 2 * math.pi / 8
        end = (CENTRE[0] + 0.05 * math.cos(a), CENTRE[1] + 0.05 * math.sin(a))
        physics.roll(field, CENTRE, end, 0.06 - 0.4 * float(field.h.max()))
    assert float(field.h.max()) < h0 - 0.001
    assert np.count_nonzero(field.h > 0.001) > np.count_nonzero(dough().h > 0.001)


def test_a_stiffer_material_is_pressed_less() -> None:
    soft = dataclasses.replace(load_material("play_doh"), flow_stress_pa=5e3)
    hard = dataclasses.replace(soft, flow_stress_pa=50e3)
    lows = []
    for material in (soft, hard):
        field = dough()
        result = DoughPhysics(material).roll(field, CENTRE, (CENTRE[0] + 0.04, CENTRE[1]), 0.053)
        lows.append(result.pin_bottom_z)
        assert result.press_force_n > 0
    assert lows[0] < lows[1]


@pytest.mark.parametrize("exponent", [0.0, 0.3])
def test_only_a_rate_dependent_dough_is_rolled_thinner_by_a_slow_roll(exponent: float) -> None:
    """Every roll takes the same time on the rig, so a short roll is slow: a paste with
    flow index n > 0 resists less and lets the pin sink further; n = 0 ignores speed."""
    material = dataclasses.replace(load_material("play_doh"), rate_exponent=exponent)
    strips = []
    for speed in (0.04, 0.01):
        field = dough()
        DoughPhysics(material).roll(
            field, CENTRE, (CENTRE[0] + 0.03, CENTRE[1]), 0.05, speed_m_s=speed
        )
        xx, yy = field.xy()
        path = (xx > CENTRE[0] + 0.005) & (xx < CENTRE[0] + 0.02) & (abs(yy - CENTRE[1]) < 0.01)
        strips.append(float(field.h[path].mean()))
    fast, slow = strips
    if exponent == 0.0:
        assert slow == fast
    else:
        assert slow < fast - 0.0002  # at least 0.2 mm thinner


@pytest.mark.parametrize("name", ["play_doh", "plasticine"])
def test_a_press_leaves_no_dough_inside_the_pin(name: str) -> None:
    """What the press at S pushes aside lands where there is room, not above the pin's
    underside (within what spring-back and the final relaxation move afterwards). On a
    flat-topped cylinder: a tilted top (the re-moulded default) can leave up to ~1.7 mm
    inside the pin's low side (docs/SIMULATOR.md, known misfits)."""
    level = InitialShape(height_m=HEIGHT, tilt_sigma_m=0.0)
    field = moulded_cylinder(0.22, 0.001, CENTRE, level, np.random.default_rng(0))
    result = DoughPhysics(load_material(name)).roll(field, CENTRE, CENTRE, 0.05)
    xx, yy = field.xy()
    underside = result.pin_bottom_z + Pin().underside(xx - CENTRE[0], yy - CENTRE[1])
    inside = field.h - underside
    assert result.touched
    assert inside[np.isfinite(inside)].max() < 0.0003


def spilled_disc() -> tuple[HeightField, FloatArray, float]:
    """A 6 mm layer filling a 44.5 mm circle (T3.5) but for a lobe 25 mm wide that
    reaches 8 mm past it along +x; returns the field, each cell's distance from the
    circle's centre and how far the lobe reaches past the outline."""
    n, cell = 200, 0.001
    xx, yy = np.meshgrid(np.arange(n) * cell, np.arange(n) * cell)
    r = np.hypot(xx - 0.1, yy - 0.1)
    lobe = np.hypot(xx - 0.14, yy - 0.1) < 0.0125
    field = HeightField(np.where((r < 0.042) | lobe, 0.006, 0.0), cell, (0.0, 0.0))
    return field, r, float(r[field.h > 0].max()) - 0.0445


def outside_area_cm2(field: HeightField, r: FloatArray) -> float:
    """Plate area (cm^2) outside the circle covered thicker than the camera's opaque
    layer (0.5 mm)."""
    return float(np.count_nonzero((field.h > 0.0005) & (r > 0.0445))) * field.cell**2 * 1e4


def push_back(
    field: HeightField, reach: float, side: bool, name: str, friction: float | None = None
) -> RollPhysics:
    """A shrink push on the plate as the shrink plugins plan it: the pushing surface
    from the lobe's tip to 4 mm inside the outline, the pin centre behind it.
    ``friction`` is the plate's (None: the plate holds the dough, as in the presets)."""
    offset = 0.0295 if side else 0.010
    tip = 0.1 + 0.0445 + reach
    start = (tip + offset, 0.1)
    end = (tip - (reach + 0.004) + offset, 0.1)
    material = dataclasses.replace(load_material(name), plate_friction=friction)
    physics = DoughPhysics(material)
    return physics.roll(field, start, end, 0.06, side, rng=np.random.default_rng(0))


@pytest.mark.parametrize("name", ["play_doh", "plasticine"])
def test_a_side_push_bulldozes_a_spill_the_plate_holds_back(name: str) -> None:
    """The end face meets the dough edge-on: it does not ride up, it pushes the lobe
    (the whole layer, dragged along below the face) back inside, when the plate holds
    the rest of the dough in place."""
    field, r, reach = spilled_disc()
    before, volume = outside_area_cm2(field, r), field.volume()
    result = push_back(field, reach, side=True, name=name)
    assert result.displaced_m3 > 3e-6  # about the lobe outside and the strip it crossed
    assert result.slid_m == 0.0
    assert outside_area_cm2(field, r) < 0.25 * before
    assert field.volume() == pytest.approx(volume, rel=1e-9)


def far_edge(field: HeightField) -> float:
    """The x of the dough's edge on the side away from the lobe (the -x side)."""
    xx, yy = field.xy()
    return float(xx[(field.h > 0.0005) & (np.abs(yy - 0.1) < 0.002)].min())


@pytest.mark.parametrize("name", ["play_doh", "plasticine"])
def test_a_side_push_slides_the_dough_its_weight_cannot_hold(name: str) -> None:
    """On a plate of friction 0.5 the 6 mm disc is held with well under a newton,
    less than bulldozing the lobe takes: the face plows the thin start of the
    lobe, then the whole body slides ahead of it for the rest of the push, so the far
    side moves out by as much and the lobe keeps most of its area outside."""
    field, r, reach = spilled_disc()
    before, volume, edge = outside_area_cm2(field, r), field.volume(), far_edge(field)
    result = push_back(field, reach, side=True, name=name, friction=0.5)
    push = reach + 0.004
    assert 0.5 * push < result.slid_m <= push + 0.001
    assert far_edge(field) == pytest.approx(edge - result.slid_m, abs=0.0011)
    assert outside_area_cm2(field, r) > 0.5 * before
    assert field.volume() == pytest.approx(volume, rel=1e-12)
    assert field.h.min() >= 0.0


@pytest.mark.parametrize("name", ["play_doh", "plasticine"])
def test_more_plate_friction_plows_longer_before_the_dough_slides(name: str) -> None:
    """The slide starts where the column ahead of the face costs more than friction
    times weight: the higher the friction, the more the face plows first and the less
    is left to slide, down to none once friction holds the dough (the same field as
    a plate that always holds it, the presets' None)."""
    slid, plowed, fields = [], [], []
    for friction in (0.0, 2.0, 10.0, 20.0, 1e3, None):
        field, _, reach = spilled_disc()
        result = push_back(field, reach, side=True, name=name, friction=friction)
        slid.append(result.slid_m)
        plowed.append(result.displaced_m3)
        fields.append(field.h)
    assert slid == sorted(slid, reverse=True) and slid[0] > slid[2] and slid[-2] == 0.0
    assert plowed == sorted(plowed) and plowed[0] < plowed[-1]
    assert np.array_equal(fields[-2], fields[-1])


def test_rolls_forward_pushes_and_sand_never_slide() -> None:
    """Only a cohesive dough pushed along the axis slides: a roll presses the dough
    onto the plate, the round side rides over it, and sand fails ahead of the face;
    for those, a frictionless plate gives the same field bit for bit."""
    for name, side, z in (
        ("play_doh", False, 0.054),
        ("play_doh", False, 0.06),
        ("kinetic_sand", True, 0.06),
    ):
        fields = []
        for friction in (0.0, None):
            material = dataclasses.replace(load_material(name), plate_friction=friction)
            field = dough()
            physics = DoughPhysics(material)
            end = (CENTRE[0] + 0.04, CENTRE[1])
            result = physics.roll(field, CENTRE, end, z, side, rng=np.random.default_rng(1))
            assert result.slid_m == 0.0 and result.displaced_m3 > 0.0
            fields.append(field.h)
        assert np.array_equal(fields[0], fields[1]), name


@pytest.mark.parametrize("name", MATERIALS)
def test_a_forward_push_rides_over_what_a_side_push_moves(name: str) -> None:
    """The pin's round side is a ramp: pushed on the plate it rolls up onto the dough
    and moves far less than the flat end face bulldozes where the plate holds the
    dough (the paper's Forward- vs Side-Shrink)."""
    moved = {}
    for side in (False, True):
        field, r, reach = spilled_disc()
        result = push_back(field, reach, side=side, name=name)
        moved[side] = result.displaced_m3
        assert np.all(np.isfinite(field.h)) and field.h.min() >= 0.0
    assert moved[True] > 3.0 * moved[False]


def roll_out(
    back_flow: float, side: bool = False, reach: float = 0.06
) -> tuple[HeightField, HeightField]:
    """The moulded dough before and after one roll from its centre 40 mm along +x."""
    material = dataclasses.replace(
        load_material("play_doh"), back_flow=back_flow, back_reach_m=reach, spread=0.0
    )
    field = dough()
    before = field.copy()
    end = (CENTRE[0] + 0.04, CENTRE[1])
    DoughPhysics(material).roll(field, CENTRE, end, 0.053, pin_along_motion=side)
    return before, field


def test_backward_flow_thickens_the_dough_behind_s_and_keeps_the_volume() -> None:
    """The rolled strip pushes back: what leaves backward goes into the dough behind S
    (in the pin's lane, beyond its footprint at S), not onto the bare plate (there only
    the final relaxation's creep off the thickened edge, onto the plate cells touching
    the dough and less than the edge gained), and the stroke puts that much less
    ahead."""
    before, plain = roll_out(0.0)
    _, pushed = roll_out(0.3)
    xx, yy = before.xy()
    lane = np.abs(yy - CENTRE[1]) < 0.5 * Pin().length
    behind = lane & (xx < CENTRE[0] - 0.02)
    gained = float((pushed.h - plain.h)[behind].sum())
    assert gained > 0.05 * float(np.abs(plain.h - before.h).sum())
    assert np.array_equal(plain.h[behind], before.h[behind])  # no back flow: untouched
    bare = behind & (before.h == 0.0)
    rim = bare & binary_dilation(before.h > 0.0, structure=np.ones((3, 3), dtype=bool))
    assert (bare & ~rim).any() and float(pushed.h[bare & ~rim].max()) < 1e-9
    edge_gain = float((pushed.h - plain.h)[behind & (before.h > 0.0)].max())
    assert float(pushed.h[rim].max()) < edge_gain
    assert abs(pushed.volume() / before.volume() - 1.0) < 1e-9
    ahead = xx > CENTRE[0] + 0.02
    assert float(pushed.h[ahead].sum()) < float(plain.h[ahead].sum())


@pytest.mark.parametrize("reach", [0.005, 0.01])
def test_backward_flow_piles_within_its_reach_behind_the_rolled_strip(reach: float) -> None:
    """What leaves backward lands on the dough within ``back_reach_m`` behind the rear
    of the strip the pin rolled (not spread over the whole dough behind S), never on
    the bare plate, and the volume is kept."""
    before, plain = roll_out(0.0)
    _, pushed = roll_out(0.3, reach=reach)
    xx, yy = before.xy()
    lane = np.abs(yy - CENTRE[1]) < 0.5 * Pin().length
    rear = float(xx[lane & (plain.h < before.h - 1e-4)].min())  # the strip's rear edge
    gain = pushed.h - plain.h
    pile = lane & (xx < rear) & (gain > 1e-4)  # elsewhere only the final relaxation's creep
    assert pile.any()
    assert float(xx[pile].min()) >= rear - reach - 0.002
    assert float(before.h[pile].min()) > 0.0
    further = lane & (xx < rear - reach - 0.004)
    assert (before.h[further] > 1e-3).any()  # there is dough further back, left alone
    assert float(np.abs(gain[further]).max()) < 1e-4
    assert abs(pushed.volume() / before.volume() - 1.0) < 1e-9


def test_backward_flow_leaves_a_push_along_the_axis_alone() -> None:
    _, plain = roll_out(0.0, side=True)
    _, pushed = roll_out(0.3, side=True)
    assert np.array_equal(plain.h, pushed.h)


def test_spring_back_returns_part_of_the_lost_thickness() -> None:
    base = dataclasses.replace(load_material("play_doh"), spring_back=0.0)
    springy = dataclasses.replace(base, spring_back=0.2)
    losses = []
    for material in (base, springy):
        field = dough()
        before = field.h.copy()
        DoughPhysics(material).roll(field, CENTRE, (CENTRE[0] + 0.02, CENTRE[1]), 0.05)
        losses.append(float(np.maximum(before - field.h, 0.0).sum()))
    assert losses[0] > 0.0
    assert losses[1] == pytest.approx(0.8 * losses[0], rel=0.05)


# ------------------------------------------------------------------ press model
def test_press_balance_is_where_arm_and_dough_forces_meet() -> None:
    arm = ArmSpring(stiffness_n_per_m=400.0, force_cap_n=40.0)
    s_r, s_a = np.meshgrid(np.arange(-20, 21) * 1e-3, np.arange(-35, 36) * 1e-3)
    depth = 0.016 - Pin().underside(s_r, s_a)  # a flat 16 mm layer under the pin
    result = balance(depth, -0.006, arm, 20e3, 1e-6, 0.017)
    assert 0.0 < result.z < 0.016
    resisted = dough_force(depth.ravel(), result.z, 1e-6, 20e3, 0.017)
    assert result.force_n == pytest.approx(resisted, rel=0.05)
    assert result.force_n <= arm.force_cap_n


def test_press_rests_on_the_plate_or_the_command_when_nothing_resists() -> None:
    arm = ArmSpring()
    empty = np.full((10, 10), -np.inf)
    assert balance(empty, -0.005, arm, 1e4, 1e-6, 0.017).z == 0.0
    assert balance(empty, 0.004, arm, 1e4, 1e-6, 0.017).force_n == 0.0
    assert balance(empty, 0.004, arm, 1e4, 1e-6, 0.017).z == pytest.approx(0.004)


def test_pin_underside_is_the_cylinder_with_rounded_ends() -> None:
    pin = Pin()
    s_r = np.array([0.0, 0.01, 0.0, 0.0, 0.02])
    s_a = np.array([0.0, 0.0, 0.0305 - 0.001, 0.02, 0.0])
    g = pin.underside(s_r, s_a)
    assert g[0] == 0.0
    assert g[1] == pytest.approx(0.017 - math.sqrt(0.017**2 - 0.01**2))
    assert g[2] > 0.0 and g[3] == 0.0
    assert math.isinf(g[4])


# ------------------------------------------------------------------ compiled pieces
@pytest.mark.parametrize("seed", range(4))
def test_nearest_free_is_the_exact_euclidean_nearest(seed: int) -> None:
    """Against scipy's exact distance transform (ties may pick another cell at the
    same distance)."""
    rng = np.random.default_rng(seed)
    blocked = rng.random((37, 53)) < (0.6, 0.9, 0.99, 0.999)[seed]
    blocked[10:30, 5:45] = True  # a contact patch: cells far from any free cell
    rows, cols = nearest_free(blocked)
    assert not blocked[rows, cols].any()
    ii, jj = np.indices(blocked.shape)
    found = np.hypot(ii - rows, jj - cols)
    np.testing.assert_allclose(found, distance_transform_edt(blocked), atol=1e-12)


def test_spread_conserves_the_amount_and_lands_only_on_free_cells() -> None:
    rng = np.random.default_rng(5)
    amount = np.where(rng.random((30, 40)) < 0.05, rng.random((30, 40)), 0.0)
    free = rng.random((30, 40)) < 0.5
    free[:8, :8] = False
    amount[:8, :8] = 0.0
    amount[3, 3] = 1.0  # no free cell within reach: stays on its cell
    out = np.zeros_like(amount)
    spread_into(out, amount, free)
    assert out.sum() == pytest.approx(amount.sum(), rel=1e-12)
    assert out[3, 3] == 1.0
    others = np.ones_like(free)
    others[3, 3] = False
    assert np.all(out[~free & others] == 0.0)
    assert out.min() >= 0.0


# ------------------------------------------------------------------ relaxation
@pytest.mark.parametrize("solver", [relax, settle])
def test_kinetic_sand_relaxes_to_its_repose_angle(solver: Callable[..., int]) -> None:
    sand = load_material("kinetic_sand")
    assert 35.0 <= sand.relax_angle_deg <= 45.0
    field = dough()
    v0 = field.volume()
    steep = max_excess(field.h, field.cell, sand.relax_angle_deg, sand.cohesion_m)
    assert steep > 0.001  # the moulded walls are far steeper than the repose angle
    sweeps = solver(
        field.h, field.cell, sand.relax_angle_deg, sand.cohesion_m, max_sweeps=5000, tol=1e-8
    )
    assert sweeps < 5000
    assert max_excess(field.h, field.cell, sand.relax_angle_deg, sand.cohesion_m) <= 1e-7
    assert abs(field.volume() / v0 - 1.0) < 1e-9
    # max slope between 8-neighbours <= tan(angle) + cohesion / distance (+ eps)
    tan = math.tan(math.radians(sand.relax_angle_deg))
    h = field.h
    slope = np.abs(np.diff(h, axis=1)).max() / field.cell
    assert slope <= tan + sand.cohesion_m / field.cell + 1e-4


@pytest.mark.parametrize("solver", [relax, settle])
def test_frozen_cells_do_not_move(solver: Callable[..., int]) -> None:
    h = np.zeros((9, 9))
    h[4, 4] = 0.01
    frozen = np.zeros_like(h, dtype=bool)
    frozen[4, 4] = True
    solver(h, 0.001, 40.0, frozen=frozen, max_sweeps=50)
    assert h[4, 4] == 0.01 and h.sum() == 0.01


def test_settle_reaches_the_relaxed_state_in_far_fewer_sweeps_than_jacobi() -> None:
    """Both solvers leave a pile the same shape (within half a millimetre) and volume."""
    jacobi, fast = dough(), dough()
    n_jacobi = relax(jacobi.h, jacobi.cell, 40.0, 0.0005, max_sweeps=5000, tol=1e-6)
    n_fast = settle(fast.h, fast.cell, 40.0, 0.0005, max_sweeps=5000, tol=1e-6)
    assert n_fast * 5 < n_jacobi
    assert np.abs(fast.h - jacobi.h).max() < 0.0008
    assert fast.volume() == pytest.approx(jacobi.volume(), rel=1e-12)
    assert fast.h.min() >= 0.0


def _core_and_ring(sand: MaterialParams) -> tuple[HeightField, FloatArray]:
    """A thick core (twice the crack thickness, r < 10 mm) in a thin ring (half of it,
    r < 25 mm)."""
    field = HeightField(np.zeros((80, 80)), 0.001, (CENTRE[0] - 0.04, CENTRE[1] - 0.04))
    xx, yy = field.xy()
    r = np.hypot(xx - CENTRE[0], yy - CENTRE[1])
    crack = sand.crack_thickness_m
    field.h[:] = np.where(r < 0.01, 2 * crack, np.where(r < 0.025, 0.5 * crack, 0.0))
    return field, r


def test_a_thin_layer_passed_over_again_tears_back_to_the_crack_edges_without_spikes() -> None:
    """A thin layer the pin passes over tears: its volume goes onto the rim of the
    untorn sand next to it, spread out, and nothing is left where it tore."""
    sand = load_material("kinetic_sand")
    field, r = _core_and_ring(sand)
    v0 = field.h.sum()
    torn = DoughPhysics(sand)._crack(field.h, field.h.copy(), r < 0.025)
    assert field.h.sum() == pytest.approx(v0, rel=1e-12)
    assert np.all(field.h[r >= 0.01] == 0.0) and np.array_equal(torn, (r >= 0.01) & (r < 0.025))
    # about 100 torn cells per rim cell: piled onto the nearest untorn cell one rim cell
    # would gain 100 layers; spread over the rim, 15
    assert (field.h - 2 * sand.crack_thickness_m).max() < 25 * 0.5 * sand.crack_thickness_m


def test_sand_squeezed_out_of_a_thick_pile_or_freshly_spread_does_not_tear() -> None:
    """Only a layer that was already thin tears: the pin thinning a thick pile to below
    the crack thickness (it extrudes under pressure) and sand it spread onto the bare
    plate leave the layer whole."""
    sand = load_material("kinetic_sand")
    field, r = _core_and_ring(sand)
    before = np.where(r < 0.025, 3 * sand.crack_thickness_m, 0.0)  # the pass thinned it
    after = field.h.copy()
    torn = DoughPhysics(sand)._crack(field.h, before, r < 0.025)
    assert not torn.any() and np.array_equal(field.h, after)
    bare = np.zeros_like(before)  # the pass spread it onto the bare plate
    torn = DoughPhysics(sand)._crack(field.h, bare, r < 0.025)
    assert not torn.any() and np.array_equal(field.h, after)
    untouched = DoughPhysics(sand)._crack(field.h, field.h.copy(), np.zeros(r.shape, bool))
    assert not untouched.any() and np.array_equal(field.h, after)


def test_a_thick_pile_survives_its_first_roll_and_a_rerolled_thin_strip_tears() -> None:
    """The moulded sand rolled once stays one piece whatever its thin track (the real
    sand never broke up on its first roll, 0 of 9 runs); rolled again along its thin
    track it tears there (bare cells where sand was), and the volume is conserved."""
    from scipy.ndimage import label

    sand = dataclasses.replace(  # a soft roll that reaches the thin track, no sticking
        load_material("kinetic_sand"),
        stick_probability=0.0,
        crack_thickness_m=0.006,
        rolling_stress_factor=1.0,
    )
    physics = DoughPhysics(sand)
    field = dough()
    v0 = field.volume()
    end = (CENTRE[0] + 0.05, CENTRE[1])
    physics.roll(field, CENTRE, end, 0.06 - 0.2 * float(field.h.max()))
    assert label(field.h > 0.0)[1] == 1
    thin = (field.h > 0.0) & (field.h < sand.crack_thickness_m)
    had = field.h > 0.0
    physics.roll(field, (CENTRE[0] + 0.01, CENTRE[1]), end, 0.055)
    assert np.any(had & thin & (field.h == 0.0))
    assert field.volume() == pytest.approx(v0, rel=1e-9)


# ------------------------------------------------------------------ sand
def test_kinetic_sand_breaks_into_pieces_under_repeated_rolls() -> None:
    from scipy.ndimage import label

    sand = dataclasses.replace(load_material("kinetic_sand"), stick_probability=1.0)
    field = dough()
    physics = DoughPhysics(sand)
    rng = np.random.default_rng(0)
    for k in range(6):
        a = k * 2.4
        end = (CENTRE[0] + 0.05 * math.cos(a), CENTRE[1] + 0.05 * math.sin(a))
        physics.roll(field, CENTRE, end, 0.06 - 0.4 * float(field.h.max()), rng=rng)
    pieces, n = label(field.h > 0.0005)
    sizes = np.bincount(pieces.ravel())[1:] * field.cell**2
    assert np.count_nonzero(sizes >= 1e-4) >= 2


def test_a_clean_pin_takes_no_sand_and_a_coated_one_drops_a_cone_near_e() -> None:
    """Kinetic sand clings to itself, not to clean steel: with sticking certain, the
    clean pin's (first) pass drops nothing (the same as a sand that never sticks); a
    coated pin's pass drops a cone beyond E (with no split: where the sand parts instead,
    no cone drops, tested below). All conserve the volume."""
    sure = dataclasses.replace(
        load_material("kinetic_sand"), stick_probability=1.0, split_thickness_m=0.0
    )
    never = dataclasses.replace(sure, stick_probability=0.0)
    end = (CENTRE[0] + 0.045, CENTRE[1])
    runs = {}
    for label, material, coated in (
        ("clean", sure, False),
        ("clean, never sticks", never, False),
        ("never", never, True),
        ("coated", sure, True),
    ):
        field = dough()
        v0 = field.volume()
        DoughPhysics(material).roll(
            field, CENTRE, end, 0.05, rng=np.random.default_rng(3), first_pass=not coated
        )
        assert field.volume() == pytest.approx(v0, rel=1e-9)
        runs[label] = field.h
    assert np.array_equal(runs["clean"], runs["clean, never sticks"])
    xx, _ = dough().xy()
    beyond = xx > end[0]
    assert runs["coated"][beyond].sum() > runs["never"][beyond].sum()


@pytest.mark.parametrize("name", MATERIALS)
def test_a_compacting_material_gives_way_to_the_first_pass_only(name: str) -> None:
    """``compaction_factor``: the pin's first pass meets the loose material, every later
    one the compacted material, stiffer by that factor: on the same dough the first
    pass displaces more. Without compaction both passes are the same."""
    never_sticks = dataclasses.replace(load_material(name), stick_probability=0.0)
    end = (CENTRE[0] + 0.04, CENTRE[1])
    for factor in (1.0, 4.0):
        material = dataclasses.replace(never_sticks, compaction_factor=factor)
        moved = {}
        for first in (True, False):
            field = dough()
            result = DoughPhysics(material).roll(field, CENTRE, end, 0.05, first_pass=first)
            moved[first] = result.displaced_m3
        if factor == 1.0:
            assert moved[True] == moved[False]
        else:
            assert moved[True] > 1.2 * moved[False]


def _splitting_sand() -> MaterialParams:
    """Kinetic sand that splits along layers thinner than 12 mm (its preset does not:
    docs/SIMULATOR.md, "Kinetic sand")."""
    return dataclasses.replace(load_material("kinetic_sand"), split_thickness_m=0.012)


def _two_piles(strip_m: float) -> HeightField:
    """Two piles of 15 mm (radius 15 mm, centres 50 mm apart along x) joined by a
    strip ``strip_m`` thick and 20 mm wide."""
    field = HeightField(np.zeros((60, 100)), 0.001, (CENTRE[0] - 0.05, CENTRE[1] - 0.03))
    xx, yy = field.xy()
    piles = np.minimum(
        np.hypot(xx - CENTRE[0] + 0.025, yy - CENTRE[1]),
        np.hypot(xx - CENTRE[0] - 0.025, yy - CENTRE[1]),
    )
    strip = (np.abs(xx - CENTRE[0]) < 0.025) & (np.abs(yy - CENTRE[1]) < 0.01)
    field.h[:] = np.where(piles < 0.015, 0.015, np.where(strip, strip_m, 0.0))
    return field


def _large_parts(field: HeightField) -> int:
    from scipy.ndimage import label
    from scipy.ndimage import sum as part_sums

    labels, n = label(field.h > 0.0, structure=np.ones((3, 3), dtype=bool))
    volumes = np.asarray(part_sums(field.h, labels, np.arange(1, n + 1)))
    return int(np.sum(volumes >= SPLIT_MIN_PART * field.h.sum()))


def test_a_thin_strip_joining_two_piles_cracks_across_and_conserves_the_volume() -> None:
    """Two piles joined only by a strip thinner than the split thickness under the
    pin's path come apart: a crack of bare cells at least 2 x SPLIT_HALF_WIDTH_M wide
    across the strip, its sand spread back onto the piles (no ridge), volume exact."""
    sand = _splitting_sand()
    field = _two_piles(0.3 * sand.split_thickness_m)
    v0, top = field.h.sum(), field.h.max()
    assert _large_parts(field) == 1
    crack = DoughPhysics(sand)._split(field, (0, 0), field.h, np.ones(field.shape, bool))
    assert crack.any() and np.all(field.h[crack] == 0.0)
    assert _large_parts(field) == 2
    assert field.h.sum() == pytest.approx(v0, rel=1e-12)
    assert field.h.max() - top < 0.001
    xx, _ = field.xy()
    across = crack[field.shape[0] // 2]  # the crack's width along the strip
    assert across.sum() * field.cell >= 2 * SPLIT_HALF_WIDTH_M - field.cell
    assert np.all(np.abs(xx[field.shape[0] // 2][across] - CENTRE[0]) < 0.01)


def test_a_thick_strip_a_pile_or_a_strip_beside_the_path_does_not_split() -> None:
    """Nothing splits where the link is thicker than the split thickness, where the
    pin's path does not cover the thin link, or in one moulded pile."""
    sand = _splitting_sand()
    everywhere = np.ones((60, 100), dtype=bool)
    cases = {
        "thick strip": (_two_piles(1.5 * sand.split_thickness_m), everywhere),
        "path elsewhere": (_two_piles(0.3 * sand.split_thickness_m), ~everywhere),
    }
    pile = dough()
    cases["moulded pile"] = (pile, np.ones(pile.shape, dtype=bool))
    for name, (field, path) in cases.items():
        before = field.h.copy()
        crack = DoughPhysics(sand)._split(field, (0, 0), field.h, path)
        assert not crack.any(), name
        assert np.array_equal(field.h, before), name


def test_a_coated_pin_splits_sand_along_its_thin_track_deterministically() -> None:
    """Pressed hard across the moulded sand, the pin leaves a thin track between two
    ridges; with sticking certain, the coated pin's next pass along it splits the sand
    into two large parts instead of dropping a clump, the same for the same seed,
    with the volume conserved."""
    sand = dataclasses.replace(_splitting_sand(), stick_probability=1.0, split_thickness_m=0.016)
    results = []
    for _ in range(2):
        field = dough()
        v0 = field.volume()
        physics, rng = DoughPhysics(sand), np.random.default_rng(5)
        end = (CENTRE[0] + 0.05, CENTRE[1])
        physics.roll(field, CENTRE, end, 0.05, rng=rng, first_pass=True)
        assert _large_parts(field) == 1
        physics.roll(field, CENTRE, end, 0.05, rng=rng, first_pass=False)
        assert field.volume() == pytest.approx(v0, rel=1e-9)
        results.append(field.h.copy())
    assert _large_parts(field) == 2
    assert np.array_equal(results[0], results[1])


def test_a_negative_split_thickness_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="split_thickness_m"):
        MaterialParams(split_thickness_m=-0.001)


def test_a_sticky_material_needs_a_generator() -> None:
    field = dough()
    with pytest.raises(ConfigError, match="rng"):
        DoughPhysics(load_material("kinetic_sand")).roll(field, CENTRE, (0.2, 0.006), 0.05)


# ------------------------------------------------------------------ materials
def test_every_preset_loads_and_extends_the_base_schema() -> None:
    assert set(MATERIALS) <= set(material_names())
    for name in MATERIALS:
        material = load_material(name)
        assert material.name == name
        assert len(material.color_bgr) == 3


def test_bad_material_values_raise_config_errors() -> None:
    with pytest.raises(ConfigError, match="flow_stress_pa"):
        MaterialParams(flow_stress_pa=-1.0)
    with pytest.raises(ConfigError, match="back_flow"):
        MaterialParams(back_flow=1.0)
    with pytest.raises(ConfigError, match="back_reach_m"):
        MaterialParams(back_reach_m=0.0)
    with pytest.raises(ConfigError, match="no parameter"):
        MaterialParams.from_mapping({"name": "x", "viscosity": 3.0})
    with pytest.raises(ConfigError, match="unknown material"):
        load_material("custard")
