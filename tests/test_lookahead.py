"""The look-ahead policy: its state estimate against the simulated rig's true field,
its candidates, its model, determinism, and that it out-plans the paper's heuristic;
the gated shrink."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from dough_framework.app import compose_config
from dough_framework.kernel import RunResult, run_episode
from dough_framework.lookahead.candidates import CandidateParams, rolls
from dough_framework.lookahead.estimate import GridSpec, estimate_field, outline_mask
from dough_framework.lookahead.model import DoughModel, grid_iou
from dough_framework.perception.params import PerceptionParams
from dough_framework.perception.pipeline import Perception
from dough_framework.perception.rig import PinholeRig
from dough_framework.perception.targets import CircleTargetParams, design_outline
from dough_framework.planning import PressParams
from dough_framework.plugin_manager import DoughPluginManager, build_plugin_manager
from dough_framework.sim.heightfield import HeightField
from dough_framework.sim.materials import load_material
from dough_framework.sim.world import SimWorld
from dough_framework.types import Observation, Stroke, Target

T40 = CircleTargetParams(diameter_in=4.0)
PRESS = PressParams()


def _pm() -> DoughPluginManager:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return build_plugin_manager()


def _target() -> Target:
    outline = design_outline(T40)
    return Target("circle", outline, np.asarray(T40.center_m, dtype=np.float64))


def _world(seed: int = 3) -> SimWorld:
    rngs = [np.random.default_rng(np.random.SeedSequence([seed, k])) for k in (1, 2, 3)]
    return SimWorld(load_material("play_doh"), design_outline(T40), *rngs)


def _truth_on(grid: HeightField, world: SimWorld) -> HeightField:
    """The world's true field resampled (block means) onto the estimate's grid."""
    f = world.field
    k = int(round(grid.cell / f.cell))
    i0 = int(round((grid.origin[1] - f.origin[1]) / f.cell)) - (k - 1) // 2
    j0 = int(round((grid.origin[0] - f.origin[0]) / f.cell)) - (k - 1) // 2
    n = grid.shape[0]
    out = np.zeros((n * k, n * k))
    src = f.h[max(i0, 0) : i0 + n * k, max(j0, 0) : j0 + n * k]
    out[max(-i0, 0) : max(-i0, 0) + src.shape[0], max(-j0, 0) : max(-j0, 0) + src.shape[1]] = src
    return HeightField(out.reshape(n, k, n, k).mean(axis=(1, 3)), grid.cell, grid.origin)


def _errors(obs: Observation, world: SimWorld, cell: float, volume: float | None) -> Any:
    grid = GridSpec(tuple(T40.center_m), cell)  # type: ignore[arg-type]
    est = estimate_field(obs, grid, volume_m3=volume).field
    truth = _truth_on(est, world)
    region = (truth.h > 0.0005) | (est.h > 0.0)
    rms_mm = 1e3 * float(np.sqrt(np.mean((est.h - truth.h)[region] ** 2)))
    return rms_mm, 100.0 * (est.volume() / world.field.volume() - 1.0), est


@pytest.mark.parametrize(("cell", "rms_bound_mm"), [(0.001, 1.6), (0.002, 3.0)])
def test_the_estimate_is_close_to_the_true_field(cell: float, rms_bound_mm: float) -> None:
    """On the sim rig, before and after six rolls (the parked pin in view, the later
    estimate filling to the first's volume), against the true field averaged onto the
    estimate's grid. Measured (seed 3): 1 mm grid 1.20 / 0.82 mm RMS, volume -3.5 /
    +1.0 %; 2 mm grid (the planner's) 2.45 / 1.26 mm, -2.9 / +1.1 % (the moulded
    18 mm walls straddle 2 mm cells)."""
    world = _world()
    perception = Perception(PinholeRig(), PerceptionParams())
    obs = perception.observe(world.capture())
    rms0, vol0, est0 = _errors(obs, world, cell, None)
    print(f"cell {cell * 1e3:.0f} mm, start: RMS {rms0:.2f} mm, volume {vol0:+.1f} %")
    assert rms0 < rms_bound_mm and abs(vol0) < 5.0
    volume = est0.volume()
    c = np.asarray(T40.center_m)
    for k in range(6):
        a = 2 * np.pi * k / 6
        d = np.array([np.cos(a), np.sin(a)])
        s, e = c - 0.005 * d, c + 0.04 * d
        z = PRESS.z_for(0.015) - 0.002
        assert world.execute(Stroke("roll", (*s, z), (*e, z), float(a))).ok
    obs = perception.observe(world.capture())
    rms, vol, _ = _errors(obs, world, cell, volume)
    print(f"cell {cell * 1e3:.0f} mm, after 6 rolls: RMS {rms:.2f} mm, volume {vol:+.1f} %")
    assert rms < rms_bound_mm and abs(vol) < 5.0


def _observe(world: SimWorld) -> Observation:
    return Perception(PinholeRig(), PerceptionParams()).observe(world.capture())


def test_the_candidates_cover_the_safe_band() -> None:
    """At least 64 rolls, every pin height between the paper's law at the estimated
    S height and 5 mm below it, heights spanning the band, several starts."""
    obs = _observe(_world())
    target = _target()
    field = estimate_field(obs, GridSpec(tuple(T40.center_m), 0.002)).field  # type: ignore[arg-type]
    plans = rolls(field, obs.outline, target.outline, PRESS, CandidateParams())
    assert len(plans) >= 64
    offsets = []
    for plan in plans:
        law = PRESS.z_for(plan.start[2])
        assert plan.stroke.start[2] == plan.stroke.end[2]
        offsets.append(law - plan.stroke.start[2])
    assert min(offsets) >= -1e-12 and max(offsets) <= 0.005 + 1e-12
    assert max(offsets) - min(offsets) == pytest.approx(0.005)
    assert len({plan.start[:2] for plan in plans}) >= 3


def test_a_prediction_conserves_volume_and_leaves_the_estimate() -> None:
    obs = _observe(_world())
    target = _target()
    field = estimate_field(obs, GridSpec(tuple(T40.center_m), 0.002)).field  # type: ignore[arg-type]
    before = field.h.copy()
    mask = outline_mask(target.outline, field)
    model = DoughModel(load_material("play_doh"))
    for plan in rolls(field, obs.outline, target.outline, PRESS, CandidateParams())[::9]:
        pred = model.predict(field, plan.stroke, mask)
        assert pred.physics.touched
        assert pred.field.volume() == pytest.approx(field.volume(), rel=1e-9)
        assert pred.iou == pytest.approx(grid_iou(pred.field, mask))
    assert np.array_equal(field.h, before)


def _run(tmp: Path, overrides: list[str]) -> RunResult:
    pm = _pm()
    config = compose_config(["observers=[]", "t_max=60", *overrides], pm)
    return run_episode(config, tmp, pm)


def _plans(result: RunResult) -> list[Any]:
    return [None if r.plan is None else r.plan for r in result.records]


def test_the_same_seed_gives_the_same_plans(tmp_path: Path) -> None:
    runs = [
        _run(tmp_path / str(k), ["policy=lookahead", "max_rolls=2", f"seed={seed}"])
        for k, seed in enumerate((1, 1, 2))
    ]
    first, again, other = (_plans(r) for r in runs)
    assert first == again
    assert first != other
    assert all(p.predicted_iou is not None and p.estimates for p in first if p is not None)


def test_lookahead_beats_the_heuristic_on_a_short_run(tmp_path: Path) -> None:
    """Four rolls on Play-Doh at T4.0, the world's material drawn apart (30 % spread)
    and the arm's positioning errors on: the look-ahead policy ends with the higher
    IoU, and its predicted IoUs track the observed ones."""
    common = [
        "max_rolls=4",
        "seed=5",
        "material.spread=0.3",
        "actuator.calibration_error_m=0.0015",
        "actuator.repeatability_m=0.001",
    ]
    heuristic = _run(tmp_path / "h", common)
    lookahead = _run(tmp_path / "l", [*common, "policy=lookahead"])
    final = [r.records[-1].metrics for r in (heuristic, lookahead)]
    assert final[0] is not None and final[1] is not None
    assert final[1].iou > final[0].iou
    records = lookahead.records
    errors = [
        abs(a.plan.predicted_iou - b.metrics.iou)
        for a, b in zip(records, records[1:], strict=False)
        if a.plan is not None and a.plan.predicted_iou is not None and b.metrics is not None
    ]
    gains = [
        b.metrics.iou - a.metrics.iou
        for a, b in zip(records, records[1:], strict=False)
        if a.metrics is not None and b.metrics is not None
    ]
    assert len(errors) == 4
    assert float(np.mean(errors)) < float(np.mean(gains))


def _disc(center: np.ndarray, radius: float, height: float) -> Observation:
    """A flat disc of dough seen as the 4 mm voxel cloud perception gives."""
    angles = 2 * np.pi * np.arange(256) / 256
    outline = center + radius * np.column_stack([np.cos(angles), np.sin(angles)])
    g = np.arange(-radius, radius + 1e-9, 0.004)
    xx, yy = np.meshgrid(g, g)
    keep = np.hypot(xx, yy) < radius - 0.002
    cloud = np.column_stack(
        [center[0] + xx[keep], center[1] + yy[keep], np.full(int(keep.sum()), height)]
    )
    return Observation(
        0, 0.0, np.zeros((2, 2), bool), np.zeros((2, 2), np.int32), 1, outline, cloud
    )


def _gated(material: dict[str, Any]) -> Any:
    pm = _pm()
    config = {
        "start_point": {"name": "highest_point"},
        "end_point": {"name": "target"},
        "material": material,
    }
    ctx = pm.context(config, 0, Path("."), devices=False)
    return ctx.create("shrink", {"name": "gated"})


@pytest.fixture(scope="module")
def gated() -> Any:
    return _gated({"name": "play_doh"})


def test_gated_never_shrinks_without_dough_outside(gated: Any) -> None:
    target = _target()
    centre = np.asarray(T40.center_m)
    for seed in range(3):
        assert gated(_observe(_world(seed)), target, PRESS.z_for) is None
    for radius, height in ((0.030, 0.010), (0.045, 0.005), (0.0495, 0.004)):
        assert gated(_disc(centre, radius, height), target, PRESS.z_for) is None


def test_gated_pushes_a_spill_back_when_the_push_gains_more(gated: Any) -> None:
    """A thin disc filling T4.0 but 8 mm off centre: rolling it on spreads it further
    outside, the side push brings the spill back (the gate opens)."""
    target = _target()
    spill = _disc(np.asarray(T40.center_m) + [0.008, 0.0], 0.049, 0.004)
    plan = gated(spill, target, PRESS.z_for)
    assert plan is not None and plan.stroke.kind == "shrink_side"


def test_gated_without_a_roll_pushes_only_for_a_predicted_gain() -> None:
    """A disc that covers T4.0 and reaches 5 mm past it all round: the policies plan no
    roll, so the push must beat the IoU the dough has now. Held by the plate, the push
    plows the spill back (a gain: the gate opens); on a slippery plate the model slides
    the whole disc past the far side (a loss: no push, the run stops as without shrink)."""
    target = _target()
    covering = _disc(np.asarray(T40.center_m), 0.056, 0.006)
    held = _gated({"name": "play_doh"})(covering, target, PRESS.z_for)
    assert held is not None and held.stroke.kind == "shrink_side"
    slippery = _gated({"name": "play_doh", "plate_friction": 0.5})
    assert slippery(covering, target, PRESS.z_for) is None


def _h_run(tmp: Path, policy: str, shrink: str, seed: int, iou: list[float]) -> Any:
    from dough_framework.experiments.conditions import Condition
    from dough_framework.report.runs import RunData

    folder = tmp / f"{policy}_{shrink}_{seed}"
    (folder / ".hydra").mkdir(parents=True)
    (folder / ".hydra" / "hydra.yaml").write_text(
        f"hydra:\n  runtime:\n    choices:\n      policy: {policy}\n      shrink: {shrink}\n"
    )
    n = len(iou)
    if policy == "lookahead":  # predictions 0.01 above the next frame's IoU
        rows = [f"{k},{iou[k]},{iou[k + 1] + 0.01 if k + 1 < n else ''},1,1,1" for k in range(n)]
        (folder / "lookahead.csv").write_text(
            "frame,iou,predicted_iou,flow_stress_pa,candidates,evaluated\n" + "\n".join(rows)
        )
    return RunData(
        path=folder,
        source="sim",
        condition=Condition("play_doh", "highest_point", "target", shrink, "t4_0"),
        seed=seed,
        sweep="H",
        t_max=300.0,
        time_s=np.linspace(0.0, 300.0, n),
        iou=np.asarray(iou),
        max_height_m=np.full(n, 0.01),
        iteration=np.arange(n),
    )


def test_the_report_compares_policies(tmp_path: Path) -> None:
    from dough_framework.report.policies import policy_section

    slow = [0.3, 0.4, 0.5, 0.6]
    fast = [0.3, 0.55, 0.7, 0.8]
    runs = [
        _h_run(tmp_path, "heuristic", "disabled", 0, slow),
        _h_run(tmp_path, "heuristic", "gated", 0, slow),
        _h_run(tmp_path, "lookahead", "disabled", 0, fast),
    ]
    figures: list[Path] = []
    md, data = policy_section(runs, tmp_path, figures)
    by = {row["policy"]: row for row in data}
    assert set(by) == {"heuristic", "heuristic + gated", "lookahead"}
    assert by["lookahead"]["reach_rolls"] == 2.0  # 0.7 >= the heuristic's 0.6 at roll 2
    assert by["lookahead"]["reach_share"] == pytest.approx(2.0 / 3.0)
    assert by["lookahead"]["prediction_mae"] == pytest.approx(0.01)
    assert by["lookahead"]["final"][0] == pytest.approx(0.8)
    assert figures and figures[0].is_file()
    assert any("| lookahead |" in line for line in md)
