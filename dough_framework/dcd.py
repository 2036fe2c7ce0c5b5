"""Density-aware Chamfer distance (DCD; Wu et al., NeurIPS 2021) and its gradient.

For a current cloud C (n_c points) and a target cloud T (n_t points), with y^ the
nearest neighbour in the other set and squared distances (as the official code)::

    L = 1/2 [ 1/n_t sum_{t in T} (1 - (n_t/n_c) / n_T(c^) * exp(-a |t - c^|^2))
            + 1/n_c sum_{c in C} (1 - (n_c/n_t) / n_C(t^) * exp(-a |c - t^|^2)) ]

``n_T(c)`` counts the target points whose nearest neighbour is c (``n_C(t)`` likewise);
the counts are constants for the gradient (detached, as the official code) and the
set-size ratios are its ``frac`` factors. With them ``0 <= L <= 1`` and L = 0 exactly
for identical sets.

Units: ``alpha`` multiplies squared distances measured in units of ``scale`` (metres):
coordinates are divided by ``scale`` first. The paper's ``alpha = 1000`` was tuned on
unit-scale shapes, so pass a scale of the shape's size (the DCD start point uses the
target's equivalent radius); then the kernel's length is ``scale / sqrt(alpha)``
(1.6 mm for a T4.0 target).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from dough_framework.errors import DoughError
from dough_framework.types import FloatArray


class DCDError(DoughError):
    """Inputs of the density-aware Chamfer distance are unusable."""


@dataclass(frozen=True)
class DCDResult:
    """Loss and its gradient w.r.t. every current point (same units as the input)."""

    loss: float
    grad: FloatArray  # (n_c, D), dL/d(current) in 1/metre when the input is metres


def _as_cloud(points: npt.ArrayLike, what: str) -> FloatArray:
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[0] == 0 or pts.shape[1] not in (2, 3):
        raise DCDError(f"{what} must be a non-empty (N, 2) or (N, 3) array, got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise DCDError(f"{what} has non-finite coordinates; filter the cloud first")
    return pts


def dcd(
    current: npt.ArrayLike,
    target: npt.ArrayLike,
    alpha: float = 1000.0,
    scale: float = 1.0,
    target_tree: cKDTree | None = None,
) -> DCDResult:
    """DCD between ``current`` and ``target`` and its gradient w.r.t. ``current``.

    ``scale`` (metres) normalises coordinates before ``alpha`` applies; the returned
    gradient is w.r.t. the un-normalised coordinates. ``target_tree`` may pass a
    prebuilt ``cKDTree`` of ``target`` (in input units) to save rebuilding it.
    """
    c = _as_cloud(current, "current cloud")
    t = _as_cloud(target, "target cloud")
    if c.shape[1] != t.shape[1]:
        raise DCDError(f"current ({c.shape[1]}-D) and target ({t.shape[1]}-D) differ in dimension")
    if not (alpha > 0.0 and scale > 0.0):
        raise DCDError(f"alpha and scale must be > 0, got alpha={alpha}, scale={scale}")
    n_c, n_t = c.shape[0], t.shape[0]
    tree_t = target_tree if target_tree is not None else cKDTree(t)
    tree_c = cKDTree(c)
    _, nn_of_c = tree_t.query(c, k=1)  # nearest target point of each current point
    _, nn_of_t = tree_c.query(t, k=1)  # nearest current point of each target point

    inv_s2 = 1.0 / (scale * scale)
    diff_c = c - t[nn_of_c]  # (n_c, D), current minus its target neighbour
    diff_t = t - c[nn_of_t]  # (n_t, D), target minus its current neighbour
    e_c = np.exp(-alpha * inv_s2 * np.einsum("ij,ij->i", diff_c, diff_c))
    e_t = np.exp(-alpha * inv_s2 * np.einsum("ij,ij->i", diff_t, diff_t))
    w_c = (n_c / n_t) / np.bincount(nn_of_c, minlength=n_t)[nn_of_c]
    w_t = (n_t / n_c) / np.bincount(nn_of_t, minlength=n_c)[nn_of_t]
    loss = 0.5 * (np.mean(1.0 - w_t * e_t) + np.mean(1.0 - w_c * e_c))

    # d/dx [-w exp(-k |x - y|^2)] = 2 k w exp(-k |x - y|^2) (x - y), k = alpha / scale^2
    k2 = 2.0 * alpha * inv_s2
    grad = (0.5 / n_c * k2 * (w_c * e_c))[:, None] * diff_c
    # the target term pulls each current point toward the target points it is nearest to
    pull = (0.5 / n_t * k2 * (w_t * e_t))[:, None] * (-diff_t)
    for axis in range(c.shape[1]):
        grad[:, axis] += np.bincount(nn_of_t, weights=pull[:, axis], minlength=n_c)
    return DCDResult(loss=float(loss), grad=grad)


def deform_by_sgd(
    source: npt.ArrayLike,
    target: npt.ArrayLike,
    steps: int,
    lr: float,
    alpha: float = 1000.0,
    scale: float = 1.0,
) -> tuple[FloatArray, FloatArray]:
    """Move every source point by gradient descent on the DCD toward ``target``.

    Full-batch descent in normalised coordinates (input / ``scale``), so ``lr`` is
    unit-free: each step moves points by ``lr * dL/dx_normalised``. Returns the final
    points (input units) and the loss before each step plus after the last, ``steps + 1``
    values.
    """
    if steps < 0 or not lr > 0.0:
        raise DCDError(f"need steps >= 0 and lr > 0, got steps={steps}, lr={lr}")
    x = _as_cloud(source, "source cloud") / scale
    t = _as_cloud(target, "target cloud") / scale
    tree = cKDTree(t)
    losses = np.empty(steps + 1)
    for i in range(steps + 1):
        result = dcd(x, t, alpha=alpha, target_tree=tree)
        losses[i] = result.loss
        if i < steps:
            x = x - lr * result.grad
    return x * scale, losses
