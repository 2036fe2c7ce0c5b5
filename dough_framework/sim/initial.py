"""The moulded dough at the start of a run: a cylinder with rounded top edge and noise.

The paper moulds a 5.6 cm x 1.6 cm cylinder; the real logs start at 16-23 mm max
height and IoU 0.30-0.32 against T4.0 (radius 50.8 mm), i.e. a blob of about 28 mm
radius lying roughly centred on the target. The nominal shape here is 27.3 mm in
radius; its height is the material's ``moulded_height_m`` unless ``height_m`` is set
(exp01's doughs were moulded to different heights: 18.8 / 19.6 / 21.3 mm max at the
start for Play-Doh / plasticine / kinetic sand; the paper's 16.8 mm cylinder, 39 cm^3,
reads IoU 0.31 and 17.9 mm through the simulated camera and perception, the grid's
walls (at most 80 deg) adding a skirt). Each
run draws its own radius, height, edge rounding, centre offset and a few low-order
wobbles of the rim and the top from the world's generator, so N = 3 runs differ.
A re-moulded dough also sits tilted (``tilt_sigma_m``, drawn from a stream of its own
so that turning it on changes no other draw; docs/SIMULATOR.md, "Run-to-run spread").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dough_framework.errors import ConfigError
from dough_framework.perception.rig import target_center
from dough_framework.sim.heightfield import HeightField
from dough_framework.sim.relax import relax
from dough_framework.validation import bounded, check_params

#: Sub-samples per cell side when rasterising the outline (anti-aliased volume).
_SUPERSAMPLE = 4


@dataclass
class InitialShape:
    """Nominal moulded cylinder (centred at ``center_m``, base xy) and the spread
    (1 sigma) of its seeded variations."""

    radius_m: float = 0.0273
    #: None: the material's ``moulded_height_m`` (each preset's from exp01's first rows).
    height_m: float | None = bounded(None, gt=0.0)
    edge_radius_m: float = 0.004
    center_m: list[float] = field(default_factory=target_center)
    radius_sigma_m: float = 0.0003
    height_sigma_m: float = 0.0006
    edge_sigma_m: float = 0.001
    offset_sigma_m: float = 0.0015
    wobble_m: float = 0.0006  # rim wobble amplitude (modes 2-4) and top tilt/dome
    #: 1-sigma (per axis) of how much higher the top is at the rim than at the centre
    #: on one side: the re-moulded dough pressed down unevenly by hand (measured on
    #: exp01's Centroid-2D starts, docs/SIMULATOR.md, "Run-to-run spread").
    tilt_sigma_m: float = 0.0009

    def __post_init__(self) -> None:
        check_params(self, "sensor.dough.")
        if not self.tilt_sigma_m >= 0.0:
            raise ConfigError(f"sensor.dough.tilt_sigma_m must be >= 0 m, got {self.tilt_sigma_m}")


def _profile(r: np.ndarray, radius: float, height: float, edge: float) -> np.ndarray:
    """Thickness of a cylinder whose top edge is a quarter circle of radius ``edge``."""
    inner = radius - edge
    out = np.where(r <= inner, height, 0.0)
    rim = (r > inner) & (r < radius)
    out[rim] = height - edge + np.sqrt(np.maximum(edge**2 - (r[rim] - inner) ** 2, 0.0))
    return out


def _cells_within(centre: float, reach: float, cell: float, n: int) -> tuple[int, int]:
    """The cells ``[first, last)`` of a row of ``n`` (centres at ``k * cell``) that
    reach within ``reach`` of ``centre``, with a cell's margin."""
    first = int(np.floor((centre - reach) / cell)) - 1
    last = int(np.ceil((centre + reach) / cell)) + 2
    return min(max(first, 0), n), min(max(last, 0), n)


def moulded_cylinder(
    grid_size_m: float,
    cell: float,
    center: tuple[float, float],
    shape: InitialShape,
    rng: np.random.Generator,
    wall_angle_deg: float = 80.0,
    tilt_rng: np.random.Generator | None = None,
) -> HeightField:
    """A square height field of side ``grid_size_m`` centred on ``center`` holding one
    seeded moulded cylinder whose walls are relaxed to ``wall_angle_deg``; its tilt
    comes from ``tilt_rng`` (a child of ``rng`` when not given)."""
    n = int(round(grid_size_m / cell))
    if n < 20 or cell <= 0:
        raise ConfigError(
            f"grid of {grid_size_m} m at {cell} m cells is too small; use >= 20 cells"
        )
    origin = (center[0] - (n - 1) * cell / 2, center[1] - (n - 1) * cell / 2)
    radius = shape.radius_m + shape.radius_sigma_m * rng.standard_normal()
    if shape.height_m is None:
        raise ConfigError("sensor.dough.height_m is not set; give a height in metres")
    height = shape.height_m + shape.height_sigma_m * rng.standard_normal()
    edge = float(
        np.clip(
            shape.edge_radius_m + shape.edge_sigma_m * rng.standard_normal(),
            0.5 * cell,
            0.8 * min(radius, height),
        )
    )
    if len(shape.center_m) != 2:
        raise ConfigError(f"dough center_m must be [x, y] in metres, got {shape.center_m}")
    cx, cy = (float(c) + shape.offset_sigma_m * rng.standard_normal() for c in shape.center_m)
    modes = rng.standard_normal((3, 2)) * shape.wobble_m
    tilt = rng.standard_normal(3) * shape.wobble_m  # x tilt, y tilt, dome (m at the rim)
    if shape.tilt_sigma_m > 0.0:
        tilt[:2] += (tilt_rng or rng.spawn(1)[0]).normal(0.0, shape.tilt_sigma_m, 2)

    # the rim reaches at most this far from the centre: the cells beyond it stay bare,
    # so only the box around it is sampled (7 % of the default 240 mm grid)
    reach = radius + float(np.hypot(modes[:, 0], modes[:, 1]).sum())
    i0, i1 = _cells_within(cy - origin[1], reach, cell, n)
    j0, j1 = _cells_within(cx - origin[0], reach, cell, n)
    sub = (np.arange(n * _SUPERSAMPLE) + 0.5) / _SUPERSAMPLE - 0.5
    xs = origin[0] + sub[j0 * _SUPERSAMPLE : j1 * _SUPERSAMPLE] * cell - cx
    ys = origin[1] + sub[i0 * _SUPERSAMPLE : i1 * _SUPERSAMPLE] * cell - cy
    xx, yy = np.meshgrid(xs, ys)
    r = np.hypot(xx, yy)
    phi = np.arctan2(yy, xx)
    rim = radius + sum(
        modes[k, 0] * np.cos((k + 2) * phi) + modes[k, 1] * np.sin((k + 2) * phi) for k in range(3)
    )
    top = height + (tilt[0] * xx + tilt[1] * yy) / radius + tilt[2] * (1 - (r / radius) ** 2)
    fine = _profile(r * radius / rim, radius, height, edge) * (np.maximum(top, 0.0) / height)
    h = np.zeros((n, n))
    h[i0:i1, j0:j1] = fine.reshape(i1 - i0, _SUPERSAMPLE, j1 - j0, _SUPERSAMPLE).mean(axis=(1, 3))
    relax(h, cell, wall_angle_deg, max_sweeps=200, tol=1e-7)
    return HeightField(h, cell, origin)
