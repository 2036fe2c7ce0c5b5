"""Force-sensitive resistor (Interlink FSR 402 / SparkFun SEN-09375) conversions.

The FSR sits in a voltage divider with ``R_ref`` to ground, read on an ADC:
``V_out = R_ref / (R_ref + R_FSR) * V_CC``. Force follows the datasheet's two-slope fit
of the FSR conductance ``G = 1 / R_FSR`` (Siemens):

- ``R_FSR <= 600 Ohm``: ``F[g] = (G - 0.00075) / 3.2639e-7``
- otherwise: ``F[g] = G / 6.42857e-7``

All functions are pure. The conversions return the limits as they are (no contact:
infinite resistance, zero force; full scale: zero resistance, infinite force);
:func:`reading_newtons` is what a reading stores: a finite force and whether the count
was saturated (its force is then the full-scale force, a lower bound), so nothing
non-finite reaches a JSON writer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

GRAVITY = 9.80665  # m/s^2, grams-force -> newtons
KNEE_OHM = 600.0  # where the datasheet fit changes slope
_LOW_R_OFFSET = 0.00075  # S
_LOW_R_SLOPE = 3.2639e-7  # S per gram
_HIGH_R_SLOPE = 6.42857e-7  # S per gram


@dataclass(frozen=True)
class Divider:
    """The circuit: reference resistor, supply voltage, ADC full scale and reference."""

    r_ref_ohm: float = 3000.0
    v_cc: float = 5.0
    adc_max: int = 1023
    adc_ref_v: float | None = None  # ADC reference voltage; None = V_CC (the UNO default)

    @property
    def reference_v(self) -> float:
        return self.v_cc if self.adc_ref_v is None else self.adc_ref_v


def adc_to_voltage(adc: int, divider: Divider) -> float:
    """Divider output voltage for a raw ADC count."""
    return float(adc) / divider.adc_max * divider.reference_v


def voltage_to_resistance(v_out: float, divider: Divider) -> float:
    """FSR resistance (Ohm) from the divider output; ``inf`` at 0 V, 0 at V_CC or above."""
    if v_out <= 0.0:
        return math.inf
    if v_out >= divider.v_cc:
        return 0.0
    return divider.r_ref_ohm * (divider.v_cc - v_out) / v_out


def resistance_to_grams(r_ohm: float) -> float:
    """Force in grams-force from the FSR resistance (the datasheet's two-slope fit)."""
    if math.isinf(r_ohm):
        return 0.0
    if r_ohm <= 0.0:
        return math.inf
    g = 1.0 / r_ohm
    if r_ohm <= KNEE_OHM:
        return max((g - _LOW_R_OFFSET) / _LOW_R_SLOPE, 0.0)
    return g / _HIGH_R_SLOPE


def resistance_to_newtons(r_ohm: float) -> float:
    """Force in newtons from the FSR resistance."""
    return resistance_to_grams(r_ohm) / 1000.0 * GRAVITY


def adc_to_newtons(adc: int, divider: Divider) -> float:
    """Force in newtons for a raw ADC count (ADC -> voltage -> resistance -> force)."""
    return resistance_to_newtons(voltage_to_resistance(adc_to_voltage(adc, divider), divider))


def saturation_adc(divider: Divider) -> int:
    """The lowest count that saturates: the ADC's full scale, or the count at which the
    divider output reaches V_CC (an ADC reference above V_CC)."""
    at_vcc = math.ceil(divider.v_cc / divider.reference_v * divider.adc_max - 1e-9)
    return max(1, min(divider.adc_max, at_vcc))


def is_saturated(adc: int, divider: Divider) -> bool:
    """True when the reading sits at full scale (the force is beyond what R_ref resolves)."""
    return adc >= saturation_adc(divider)


def full_scale_newtons(divider: Divider) -> float:
    """The largest force the divider resolves: that of the count just below saturation."""
    return adc_to_newtons(saturation_adc(divider) - 1, divider)


def reading_newtons(adc: int, divider: Divider) -> tuple[float, bool]:
    """(force in newtons, saturated) of a count, always finite: a saturated count gives
    :func:`full_scale_newtons`, the least force it can mean."""
    if is_saturated(adc, divider):
        return full_scale_newtons(divider), True
    return adc_to_newtons(adc, divider), False
