"""The FSR conversion chain: ADC -> voltage -> resistance -> force (datasheet fit)."""

from __future__ import annotations

import math

import pytest

from dough_framework.hardware.fsr import (
    GRAVITY,
    Divider,
    adc_to_newtons,
    adc_to_voltage,
    full_scale_newtons,
    is_saturated,
    reading_newtons,
    resistance_to_grams,
    resistance_to_newtons,
    saturation_adc,
    voltage_to_resistance,
)

PAPER = Divider(r_ref_ohm=3000.0, v_cc=5.0)


def test_known_resistances_give_the_datasheet_forces() -> None:
    # high-resistance branch: F[g] = G / 6.42857e-7
    assert resistance_to_grams(10_000.0) == pytest.approx(1e-4 / 6.42857e-7, rel=1e-12)
    assert resistance_to_grams(1000.0) == pytest.approx(1555.556, rel=1e-5)
    # low-resistance branch (R <= 600 Ohm): F[g] = (G - 0.00075) / 3.2639e-7
    assert resistance_to_grams(500.0) == pytest.approx((0.002 - 0.00075) / 3.2639e-7, rel=1e-12)
    assert resistance_to_grams(600.0) == pytest.approx(2808.501, rel=1e-5)
    assert resistance_to_newtons(1000.0) == pytest.approx(1.555556 * GRAVITY, rel=1e-5)


def test_open_and_shorted_fsr_limits() -> None:
    assert resistance_to_grams(math.inf) == 0.0
    assert resistance_to_grams(0.0) == math.inf
    assert voltage_to_resistance(0.0, PAPER) == math.inf
    assert voltage_to_resistance(5.0, PAPER) == 0.0
    assert adc_to_newtons(0, PAPER) == 0.0
    assert is_saturated(1023, PAPER) and not is_saturated(1022, PAPER)


def test_divider_inverts_the_circuit_equation() -> None:
    for r_fsr in (250.0, 600.0, 3000.0, 47_000.0):
        v_out = PAPER.r_ref_ohm / (PAPER.r_ref_ohm + r_fsr) * PAPER.v_cc
        assert voltage_to_resistance(v_out, PAPER) == pytest.approx(r_fsr, rel=1e-12)
    assert voltage_to_resistance(2.5, PAPER) == pytest.approx(3000.0)


def test_adc_scale_and_reference() -> None:
    assert adc_to_voltage(1023, PAPER) == pytest.approx(5.0)
    assert adc_to_voltage(0, PAPER) == 0.0
    aref = Divider(r_ref_ohm=3000.0, v_cc=5.0, adc_ref_v=3.3)
    assert adc_to_voltage(1023, aref) == pytest.approx(3.3)
    # With the ADC referenced to V_CC the supply cancels out of the force.
    assert adc_to_newtons(700, Divider(v_cc=3.3)) == pytest.approx(adc_to_newtons(700, PAPER))


def test_force_grows_with_the_count() -> None:
    forces = [adc_to_newtons(adc, PAPER) for adc in range(1, 1023)]
    assert all(b >= a for a, b in zip(forces, forces[1:], strict=False))
    assert forces[0] > 0.0
    # a larger reference resistor reads the same force at a higher count
    big = Divider(r_ref_ohm=10_000.0)
    assert adc_to_newtons(600, big) < adc_to_newtons(600, PAPER)


def test_a_saturated_count_gives_a_finite_lower_bound_and_a_flag() -> None:
    assert adc_to_newtons(1023, PAPER) == math.inf  # the conversion itself has the limit
    force, saturated = reading_newtons(1023, PAPER)
    assert saturated and math.isfinite(force) and force == full_scale_newtons(PAPER)
    assert force == adc_to_newtons(1022, PAPER)  # the largest force the divider resolves
    below, flagged = reading_newtons(1022, PAPER)
    assert not flagged and below == force
    assert reading_newtons(0, PAPER) == (0.0, False)


def test_an_adc_reference_above_the_supply_saturates_below_full_scale() -> None:
    low_supply = Divider(r_ref_ohm=3000.0, v_cc=3.3, adc_ref_v=5.0)
    first = saturation_adc(low_supply)
    assert adc_to_voltage(first, low_supply) >= 3.3 > adc_to_voltage(first - 1, low_supply)
    assert is_saturated(first, low_supply) and not is_saturated(first - 1, low_supply)
    assert math.isfinite(full_scale_newtons(low_supply))
    for adc in range(first, 1024):
        force, saturated = reading_newtons(adc, low_supply)
        assert saturated and math.isfinite(force)
    assert saturation_adc(PAPER) == 1023
