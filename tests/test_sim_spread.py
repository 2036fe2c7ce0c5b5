"""Run-to-run variation of the simulated rig: the material's ``spread`` and the tilt
of the re-moulded dough, both drawn from the run's seed."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from dough_framework.errors import ConfigError
from dough_framework.perception.rig import target_center
from dough_framework.sim.initial import InitialShape, moulded_cylinder
from dough_framework.sim.materials import MaterialParams, load_material, material_names

HEIGHT = MaterialParams().moulded_height_m  # the paper's 1.6 cm cylinder


def _rng(seed: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, 12]))


@pytest.mark.parametrize("name", material_names())
def test_spread_zero_gives_the_preset_exactly(name: str) -> None:
    preset = dataclasses.replace(load_material(name), spread=0.0)
    assert preset.drawn(_rng(0)) == preset


@pytest.mark.parametrize("name", material_names())
def test_every_preset_varies_from_run_to_run(name: str) -> None:
    assert 0.0 < load_material(name).spread <= 0.6  # the calibration's bounds


@pytest.mark.parametrize("name", material_names())
def test_same_seed_same_material_and_seeds_differ(name: str) -> None:
    preset = dataclasses.replace(load_material(name), spread=0.3)
    runs = [preset.drawn(_rng(seed)) for seed in (0, 0, 1, 2)]
    assert runs[0] == runs[1]
    stresses = {m.flow_stress_pa for m in runs[1:]}
    assert len(stresses) == 3
    for m in runs:  # only the stress, the rate exponent and the crack thickness vary
        assert (
            dataclasses.replace(
                m,
                flow_stress_pa=preset.flow_stress_pa,
                rate_exponent=preset.rate_exponent,
                crack_thickness_m=preset.crack_thickness_m,
            )
            == preset
        )
        assert 0.0 <= m.rate_exponent <= 1.0
        assert (m.crack_thickness_m > 0.0) == (preset.crack_thickness_m > 0.0)


def test_the_crack_thickness_varies_apart_and_leaves_the_other_draws_as_they_were() -> None:
    """The sand's crack factor is drawn after the stress and the rate: the same seed
    gives the same stress whether the material cracks or not, and the crack thickness
    has the asked relative sigma, independent of the stress."""
    sand = dataclasses.replace(load_material("kinetic_sand"), spread=0.3, rate_exponent=0.3)
    whole = dataclasses.replace(sand, crack_thickness_m=0.0)
    assert whole.drawn(_rng(3)).flow_stress_pa == sand.drawn(_rng(3)).flow_stress_pa
    rng = _rng(7)
    draws = [sand.drawn(rng) for _ in range(4000)]
    crack = np.array([m.crack_thickness_m for m in draws]) / sand.crack_thickness_m
    stress = np.array([m.flow_stress_pa for m in draws])
    assert abs(crack.mean() - 1.0) < 3 * 0.3 / math.sqrt(len(crack))
    assert crack.std() / crack.mean() == pytest.approx(0.3, rel=0.1)
    assert abs(np.corrcoef(stress, crack)[0, 1]) < 0.1


def test_the_drawn_stress_has_mean_one_and_the_asked_relative_sigma() -> None:
    preset = dataclasses.replace(load_material("play_doh"), spread=0.3)
    rng = _rng(5)
    draws = [preset.drawn(rng) for _ in range(4000)]
    stress = np.array([m.flow_stress_pa for m in draws]) / preset.flow_stress_pa
    rate = np.array([m.rate_exponent for m in draws]) / preset.rate_exponent
    assert abs(stress.mean() - 1.0) < 3 * 0.3 / math.sqrt(len(stress))
    assert stress.std() / stress.mean() == pytest.approx(0.3, rel=0.1)
    assert rate.std() / rate.mean() == pytest.approx(0.3, rel=0.1)
    assert abs(np.corrcoef(stress, rate)[0, 1]) < 0.1  # drawn independently


@pytest.mark.parametrize("bad", [-0.1, math.nan, math.inf])
def test_a_bad_spread_is_refused_naming_the_key(bad: float) -> None:
    with pytest.raises(ConfigError, match="spread"):
        MaterialParams.from_mapping({"name": "play_doh", "spread": bad})


def _start(shape: InitialShape, seed: int, tilt_seed: int) -> np.ndarray:
    centre = tuple(target_center())
    field = moulded_cylinder(0.1, 0.001, centre, shape, _rng(seed), 80.0, _rng(tilt_seed + 100))
    return field.h


def test_no_tilt_leaves_the_start_bit_identical_whatever_the_tilt_stream() -> None:
    shape = InitialShape(height_m=HEIGHT, tilt_sigma_m=0.0)
    assert np.array_equal(_start(shape, 0, 0), _start(shape, 0, 1))
    field = moulded_cylinder(0.1, 0.001, tuple(target_center()), shape, _rng(0))
    assert np.array_equal(field.h, _start(shape, 0, 0))


def test_the_tilt_comes_from_its_own_stream_and_tilts_the_top() -> None:
    flat = _start(InitialShape(height_m=HEIGHT, tilt_sigma_m=0.0), 0, 0)
    tilted = [_start(InitialShape(height_m=HEIGHT, tilt_sigma_m=0.003), 0, k) for k in (0, 0, 1)]
    assert np.array_equal(tilted[0], tilted[1])
    assert not np.array_equal(tilted[0], tilted[2])
    # the same moulded blob (same main stream), only the top tilted: same footprint,
    # volume within the tilt's rounding at the rim, a height range that grows
    assert np.array_equal(flat > 1e-4, tilted[0] > 1e-4) or (
        np.mean((flat > 1e-4) != (tilted[0] > 1e-4)) < 0.01
    )
    assert tilted[0].sum() == pytest.approx(flat.sum(), rel=0.05)
    inner = flat > 0.9 * flat.max()
    spread_flat = np.ptp(flat[inner])
    assert min(np.ptp(t[inner]) for t in tilted) > spread_flat


def test_a_negative_tilt_is_refused() -> None:
    with pytest.raises(ConfigError, match="tilt_sigma_m"):
        InitialShape(tilt_sigma_m=-0.001)
