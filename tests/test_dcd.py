"""Density-aware Chamfer distance: values, analytic gradient, SGD deformation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from dough_framework.dcd import dcd, deform_by_sgd
from dough_framework.errors import DoughError
from dough_framework.geometry import circle_polygon, fill_polygon


def _disc(radius: float = 1.0, spacing: float = 0.1) -> np.ndarray:
    xy = fill_polygon(circle_polygon([0.0, 0.0], radius), spacing)
    return np.column_stack([xy, np.zeros(len(xy))])


def _nn_margin(a: np.ndarray, b: np.ndarray) -> float:
    """Smallest gap between the first and second neighbour distance, both ways."""
    margins = []
    for x, y in ((a, b), (b, a)):
        d, _ = cKDTree(y).query(x, k=2)
        margins.append(float(np.min(d[:, 1] - d[:, 0])))
    return min(margins)


def test_identical_sets_have_zero_loss_and_gradient() -> None:
    t = _disc()
    r = dcd(t, t, alpha=1000.0)
    assert r.loss == pytest.approx(0.0, abs=1e-12)
    assert np.abs(r.grad).max() == pytest.approx(0.0, abs=1e-12)


def test_loss_is_in_unit_interval() -> None:
    rng = np.random.default_rng(0)
    t = _disc()
    for n in (10, 200, 2000):
        c = rng.normal(0.0, 0.5, size=(n, 3))
        loss = dcd(c, t, alpha=10.0).loss
        assert 0.0 <= loss <= 1.0
    # far apart: no point sees the other set, loss -> 1
    assert dcd(t + [100.0, 0.0, 0.0], t).loss == pytest.approx(1.0)


def test_analytic_gradient_matches_central_differences() -> None:
    rng = np.random.default_rng(1)
    t = rng.uniform(-1.0, 1.0, size=(60, 3))
    c = rng.uniform(-1.0, 1.0, size=(40, 3))
    alpha, scale, h = 3.0, 1.7, 1e-6
    assert _nn_margin(c, t) > 100 * h  # no neighbour switches inside the stencil
    grad = dcd(c, t, alpha=alpha, scale=scale).grad
    numeric = np.zeros_like(c)
    for i in range(len(c)):
        for j in range(3):
            cp, cm = c.copy(), c.copy()
            cp[i, j] += h
            cm[i, j] -= h
            lp = dcd(cp, t, alpha=alpha, scale=scale).loss
            lm = dcd(cm, t, alpha=alpha, scale=scale).loss
            numeric[i, j] = (lp - lm) / (2 * h)
    assert np.abs(grad).max() > 1e-3  # the check is not vacuous
    np.testing.assert_allclose(grad, numeric, rtol=1e-5, atol=1e-9)


def test_scale_is_a_change_of_units() -> None:
    rng = np.random.default_rng(2)
    t, c = rng.uniform(-1, 1, (50, 3)), rng.uniform(-1, 1, (30, 3))
    base = dcd(c, t, alpha=5.0)
    metres = dcd(0.05 * c, 0.05 * t, alpha=5.0, scale=0.05)
    assert metres.loss == pytest.approx(base.loss)
    np.testing.assert_allclose(metres.grad, base.grad / 0.05)


def test_prebuilt_tree_gives_the_same_result() -> None:
    rng = np.random.default_rng(3)
    t, c = rng.uniform(-1, 1, (50, 2)), rng.uniform(-1, 1, (30, 2))
    a, b = dcd(c, t, alpha=5.0), dcd(c, t, alpha=5.0, target_tree=cKDTree(t))
    assert a.loss == b.loss
    np.testing.assert_array_equal(a.grad, b.grad)


def test_sgd_deforms_source_toward_target() -> None:
    target = _disc(radius=1.0, spacing=0.1)
    source = 0.6 * target + [0.2, -0.1, 0.05]
    points, losses = deform_by_sgd(source, target, steps=100, lr=0.1, alpha=100.0)
    assert losses.shape == (101,)
    assert points.shape == source.shape
    assert losses[-1] < 0.9 * losses[0]
    tree = cKDTree(target)
    assert tree.query(points)[0].mean() < 0.5 * tree.query(source)[0].mean()
    # mostly downhill: small rises from neighbour switches are allowed
    assert np.mean(np.diff(losses) <= 1e-9) > 0.8
    assert deform_by_sgd(source, target, steps=3, lr=0.1, alpha=100.0)[1] == pytest.approx(
        losses[:4]
    )


def test_bad_inputs_raise() -> None:
    t = _disc()
    with pytest.raises(DoughError):
        dcd(np.empty((0, 3)), t)
    with pytest.raises(DoughError):
        dcd(t[:, :2], t)
    with pytest.raises(DoughError):
        dcd(t, t, alpha=-1.0)
    with pytest.raises(DoughError):
        deform_by_sgd(t, t, steps=1, lr=0.0)
