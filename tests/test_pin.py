"""The rolling pin's rises: the array methods are the scalar functions the sweep calls."""

from __future__ import annotations

import numpy as np

from dough_framework.sim.pin import Pin, across_rise, along_rise


def test_pin_arrays_are_the_scalar_rises_of_the_compiled_sweep() -> None:
    pin = Pin(radius=0.017, length=0.061, end_radius=0.004)
    s = np.random.default_rng(0).uniform(-0.04, 0.04, (40, 60))[:, ::3]  # a strided view
    s[0, :4] = (0.017, -0.017, 0.0305, 0.0265)  # the edges of the footprint and the ends
    across, along = pin.across(s), pin.along(s)
    assert across.shape == along.shape == s.shape
    for (i, j), v in np.ndenumerate(s):
        assert across[i, j] == across_rise(v, 0.017)
        assert along[i, j] == along_rise(v, 0.0305, 0.004)
    inside = np.abs(s) < 0.017
    assert np.isinf(across[~inside]).all()
    np.testing.assert_allclose(across[inside], 0.017 - np.sqrt(0.017**2 - s[inside] ** 2))
    flat = np.abs(s) <= 0.0265
    assert (along[flat] == 0.0).all() and (along[~flat & (np.abs(s) < 0.0305)] > 0.0).all()
    assert np.isinf(along[np.abs(s) >= 0.0305]).all()
    assert (pin.underside(s, s[::-1]) == across + along[::-1]).all()
