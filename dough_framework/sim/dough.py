"""One stroke of the rolling pin over the height field (press, displace, re-deposit, relax).

The pin is a cylinder of radius R and length L with rounded ends. Its axis lies across
the motion (rolling, Forward-Shrink) or along it (Side-Shrink). At a point ``(s_r,
s_a)`` from the pin centre (``s_r`` across the axis, ``s_a`` along it) the underside is
``z_b + R - sqrt(R^2 - s_r^2)``, lifted by a quarter circle over the last ``end_radius``
of each end. A stroke sweeps the pin from S to E in sub-steps of at most half a cell;
per sub-step:

1. Press: the pin-bottom height ``z_b`` is where the compliant arm and the dough's
   resistance balance (:mod:`dough_framework.sim.press`). At S (the slow descent and
   wait) the balance uses ``flow_stress_pa``; while rolling the dough resists
   ``rolling_stress_factor`` times more (a viscoplastic dough is stiffer at the roll's
   strain rate) and the pin can sink at most ``sink_slope`` per unit of travel (the
   dough flows away at a finite rate), so it rides up over thick dough at once but
   glides off the dough's edge instead of diving to the plate.
2. Displace: every cell above the underside loses its penetration.
3. Re-deposit: a ``bow_wave`` fraction of each lane's removed volume (lanes run along
   the motion), and all of what the rear half removed, is put on the lane's cells just
   ahead of the contact line; the rest goes to the nearest cell that is free (not in
   contact and, while rolling, neither under the rear half nor beyond the pin's ends:
   one Euclidean distance transform with indices), with exact scatter-adds. Each
   sub-step's deposit is smeared over 7 x 7 cells of free plate and dough
   (a conservative masked box filter): the plastic zone is wider than one cell.
4. Relax: every fourth sub-step, one sweep of slope relaxation
   (:mod:`dough_framework.sim.relax`) of the material moved so far, contact frozen.

After the sweep: elastic spring-back of the rolled strip (volume taken back from the
cells that gained), then for crumbly materials tearing of moved layers thinner than
``crack_thickness_m`` and material sticking to the pin (dropped near E), and a final
relaxation of the moved material (the untouched moulded walls keep their shape; a
granular material settles at once, :func:`~dough_framework.sim.relax.settle`). All
work happens in the bounding box of the pin's path. Every operation moves volume
between cells, so the total is conserved to round-off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt
from scipy.ndimage import distance_transform_edt

from dough_framework.errors import ConfigError
from dough_framework.sim.heightfield import HeightField
from dough_framework.sim.materials import MaterialParams
from dough_framework.sim.press import ArmSpring, balance
from dough_framework.sim.relax import relax, settle
from dough_framework.types import BoolArray, FloatArray

IntArray = npt.NDArray[np.intp]

#: Pad (cells) around the pin's footprint so that free cells always surround the contact.
_PAD = 3
#: Margin (cells) around the contact's bounding box for re-deposition.
_MARGIN = 6
#: Relax (one sweep, contact frozen) every this many sub-steps.
_RELAX_EVERY = 4
#: Width (cells) of the box over which each sub-step's deposits are smeared.
_SPREAD = 7
#: Final relaxation: sweeps and tolerance (m) after each stroke.
_FINAL_SWEEPS = 400
_FINAL_TOL = 1e-6


@dataclass(frozen=True)
class Pin:
    """The rolling pin (the original rig: steel, R = 17 mm, L = 61 mm)."""

    radius: float = 0.017
    length: float = 0.061
    end_radius: float = 0.004

    def underside(self, s_r: FloatArray, s_a: FloatArray) -> FloatArray:
        """Height of the underside above the pin bottom; ``inf`` outside the footprint."""
        return self.across(s_r) + self.along(s_a)

    def across(self, s_r: FloatArray) -> FloatArray:
        """The circular cross-section's rise at ``s_r`` across the axis (inf beyond R)."""
        r = self.radius
        rest = r * r - s_r * s_r
        g = r - np.sqrt(np.maximum(rest, 0.0))
        g[rest <= 0.0] = np.inf
        return g

    def along(self, s_a: FloatArray) -> FloatArray:
        """The rounded ends' rise at ``s_a`` along the axis (inf beyond the ends)."""
        half, end = 0.5 * self.length, self.end_radius
        over = np.maximum(np.abs(s_a) - (half - end), 0.0)
        rest = end * end - over * over
        g = end - np.sqrt(np.maximum(rest, 0.0))
        g[rest <= 0.0] = np.inf
        return g


@dataclass(frozen=True)
class RollPhysics:
    """What one stroke did: the press at S (force N, pin-bottom height m), the largest
    force during the sweep and the volume (m^3) displaced from under the pin in total."""

    press_force_n: float
    pin_bottom_z: float
    max_force_n: float
    displaced_m3: float

    @property
    def touched(self) -> bool:
        return self.displaced_m3 > 0.0


def _dilate8(mask: BoolArray) -> BoolArray:
    out = mask.copy()
    out[1:, :] |= mask[:-1, :]
    out[:-1, :] |= mask[1:, :]
    grown = out.copy()
    out[:, 1:] |= grown[:, :-1]
    out[:, :-1] |= grown[:, 1:]
    return out


def _scatter(h: FloatArray, flat_index: IntArray, amount: FloatArray) -> None:
    """``h.flat[flat_index] += amount`` with repeated indices summed exactly."""
    h += np.bincount(flat_index, weights=amount, minlength=h.size).reshape(h.shape)


def _spread(amount: FloatArray, free: BoolArray) -> FloatArray:
    """Smear deposits over ``_SPREAD`` x ``_SPREAD`` neighbourhoods of free cells only,
    conserving their sum exactly: ``free * K(amount / K(free))`` for a symmetric box
    kernel K (sum_i free_i (K q)_i = sum_j q_j (K free)_j = sum_j amount_j wherever
    K free > 0)."""
    weight = _box(free.astype(np.float64))
    reach = weight > 0.0
    q = np.divide(amount, weight, out=np.zeros_like(amount), where=reach)
    # (amounts with no free cell within reach stay where they are)
    return np.where(free, _box(q), 0.0) + np.where(reach, 0.0, amount)


def _box(values: FloatArray) -> FloatArray:
    """Mean over ``_SPREAD`` x ``_SPREAD`` boxes, zero outside the array."""
    out = cv2.boxFilter(
        values, -1, (_SPREAD, _SPREAD), normalize=True, borderType=cv2.BORDER_CONSTANT
    )
    return np.asarray(out, dtype=np.float64)


class DoughPhysics:
    """The height-field model of one material under one pin and arm."""

    def __init__(
        self,
        material: MaterialParams,
        pin: Pin | None = None,
        arm: ArmSpring | None = None,
    ) -> None:
        self.material = material
        self.pin = pin or Pin()
        self.arm = arm or ArmSpring()

    # ------------------------------------------------------------------ one stroke
    def roll(
        self,
        field: HeightField,
        start: tuple[float, float],
        end: tuple[float, float],
        z_ee: float,
        pin_along_motion: bool = False,
        rng: np.random.Generator | None = None,
        z_ee_end: float | None = None,
    ) -> RollPhysics:
        """Sweep the pin from ``start`` to ``end`` (base-frame xy) with the end effector
        commanded at ``z_ee`` (going linearly to ``z_ee_end`` at E when given); modifies
        ``field`` in place. ``rng`` draws the sticking events of sticky materials
        (required when ``stick_probability > 0``)."""
        cell, pin, mat = field.cell, self.pin, self.material
        z_cmd0 = z_ee - self.arm.contact_ee_z
        z_cmd1 = z_cmd0 if z_ee_end is None else z_ee_end - self.arm.contact_ee_z
        z_cmd = z_cmd0
        sx, sy = start
        dx, dy = end[0] - sx, end[1] - sy
        length = math.hypot(dx, dy)
        ux, uy = (dx / length, dy / length) if length > 1e-12 else (1.0, 0.0)
        ax, ay = (ux, uy) if pin_along_motion else (-uy, ux)
        rx, ry = ay, -ax
        hx = pin.radius * abs(rx) + 0.5 * pin.length * abs(ax)
        hy = pin.radius * abs(ry) + 0.5 * pin.length * abs(ay)
        ny, nx = field.shape
        c0 = max(int(math.floor((min(sx, end[0]) - hx - field.origin[0]) / cell)) - _PAD, 0)
        c1 = min(int(math.ceil((max(sx, end[0]) + hx - field.origin[0]) / cell)) + _PAD + 1, nx)
        r0 = max(int(math.floor((min(sy, end[1]) - hy - field.origin[1]) / cell)) - _PAD, 0)
        r1 = min(int(math.ceil((max(sy, end[1]) + hy - field.origin[1]) / cell)) + _PAD + 1, ny)
        idle = RollPhysics(0.0, max(z_cmd, 0.0), 0.0, 0.0)
        if c1 - c0 < 3 or r1 - r0 < 3:
            return idle
        win = field.h[r0:r1, c0:c1]
        before = win.copy()
        xs = field.origin[0] + np.arange(c0, c1) * cell - sx
        ys = field.origin[1] + np.arange(r0, r1) * cell - sy
        xx, yy = np.meshgrid(xs, ys)
        s_r0 = xx * rx + yy * ry
        s_a0 = xx * ax + yy * ay
        s_u0 = xx * ux + yy * uy
        lanes = np.rint((yy * ux - xx * uy) / cell).astype(np.intp)
        lanes -= lanes.min()
        n_lanes = int(lanes.max()) + 1
        ur, ua = ux * rx + uy * ry, ux * ax + uy * ay
        along_motion = pin_along_motion
        fixed = pin.across(s_r0) if along_motion else pin.along(s_a0)
        touched = np.zeros(win.shape, dtype=bool)
        n_sub = max(1, math.ceil(length / (0.5 * cell)))
        step = length / n_sub
        z_prev = 0.0
        cell_area = cell * cell
        press_force = max_force = displaced = 0.0
        press_z = max(z_cmd, 0.0)
        for k in range(n_sub + 1):
            t = step * k
            z_cmd = z_cmd0 + (z_cmd1 - z_cmd0) * k / n_sub
            ci, cj = (t * uy - ys[0]) / cell, (t * ux - xs[0]) / cell  # pin centre (cells)
            i0 = max(int(ci - hy / cell) - _PAD, 0)
            i1 = min(int(ci + hy / cell) + _PAD + 2, win.shape[0])
            j0 = max(int(cj - hx / cell) - _PAD, 0)
            j1 = min(int(cj + hx / cell) + _PAD + 2, win.shape[1])
            if i1 - i0 < 3 or j1 - j0 < 3:
                continue
            hs = win[i0:i1, j0:j1]
            floor = 0.0 if k == 0 else z_prev - mat.sink_slope * step
            if float(hs.max()) <= max(z_cmd, floor, 0.0):  # nothing reaches the pin
                z_prev = max(z_cmd, floor, 0.0)
                continue
            # The pin moves across its axis (rolling) or along it (Side-Shrink): one of
            # the two separable parts of the underside is fixed for the whole stroke.
            if along_motion:
                g = fixed[i0:i1, j0:j1] + pin.along(s_a0[i0:i1, j0:j1] - t * ua)
            else:
                g = fixed[i0:i1, j0:j1] + pin.across(s_r0[i0:i1, j0:j1] - t * ur)
            stress = mat.flow_stress_pa * (1.0 if k == 0 else mat.rolling_stress_factor)
            bal = balance(hs - g, z_cmd, self.arm, stress, cell_area, pin.radius, floor)
            z_prev = bal.z
            if k == 0:
                press_force, press_z = bal.force_n, bal.z
            contact = hs > bal.z + g
            rows, cols = np.flatnonzero(contact.any(axis=1)), np.flatnonzero(contact.any(axis=0))
            if rows.size == 0:
                continue
            # Work on the contact's bounding box plus a margin that always holds free cells.
            a0, a1 = max(rows[0] - _MARGIN, 0), min(rows[-1] + _MARGIN + 1, hs.shape[0])
            b0, b1 = max(cols[0] - _MARGIN, 0), min(cols[-1] + _MARGIN + 1, hs.shape[1])
            hc, cc, gc = hs[a0:a1, b0:b1], contact[a0:a1, b0:b1], g[a0:a1, b0:b1]
            if cc.all():
                continue
            max_force = max(max_force, bal.force_n)
            e = np.where(cc, hc - (bal.z + gc), 0.0)
            hc -= e
            displaced += float(e.sum()) * cell_area
            box = (slice(i0 + a0, i0 + a1), slice(j0 + b0, j0 + b1))
            s_u = s_u0[box] - t
            if k > 0:  # rolling: the strip behind and the plate beyond the pin's ends
                beyond = np.abs(s_a0[box] - t * ua) >= 0.5 * pin.length
                rear = ((s_u < 0.0) & np.isfinite(gc)) | beyond
            else:
                rear = np.zeros_like(cc)
            self._deposit(hc, e, cc, rear, s_u, lanes[box], n_lanes)
            if k % _RELAX_EVERY == 0:  # the material the pin moved settles; the rest stays
                still = cc | (hc == before[box])
                relax(hc, cell, mat.relax_angle_deg, mat.cohesion_m, frozen=still)
            touched[box] |= cc
        if displaced == 0.0:
            return RollPhysics(float(press_force), press_z, 0.0, 0.0)
        if mat.spring_back > 0.0:
            self._spring_back(win, before, touched)
        if mat.crack_thickness_m > 0.0:
            self._crack(win, touched | (win != before))
        if mat.stick_probability > 0.0 and mat.stick_fraction > 0.0:
            if rng is None:
                raise ConfigError("a sticky material needs rng to draw its sticking events")
            if rng.random() < mat.stick_probability:
                self._stick(field, win, before, touched, end, (ax, ay), rng)
        moved = _dilate8(_dilate8(touched | (win != before)))
        (settle if mat.granular else relax)(
            win,
            cell,
            mat.relax_angle_deg,
            mat.cohesion_m,
            frozen=~moved,
            max_sweeps=_FINAL_SWEEPS,
            tol=_FINAL_TOL,
        )
        return RollPhysics(float(press_force), press_z, float(max_force), displaced)

    # ------------------------------------------------------------------ pieces
    def _deposit(
        self,
        hs: FloatArray,
        e: FloatArray,
        contact: BoolArray,
        rear: BoolArray,
        s_u: FloatArray,
        lanes: IntArray,
        n_lanes: int,
    ) -> None:
        """Put the removed volume ``e`` back.

        Each lane's bow wave (a ``bow_wave`` fraction of what the front half of the pin
        removed, and everything the rear half removed: the strip behind has just been
        rolled flat) is spread over the lane's cells just ahead of the contact line; the
        rest goes onto the nearest cell that is not ``rear`` (while rolling: under the
        rear half of the pin or beyond its ends, so that rolling is plane strain and no
        ridge grows along the pin's ends) nor in contact. Lanes without a free cell
        ahead send their bow wave there too.
        """
        c_lanes = lanes[contact]
        c_rear = rear[contact]
        bow = np.where(c_rear, 1.0, self.material.bow_wave)
        removed = e[contact]
        blocked = contact | rear
        front = _dilate8(contact) & ~blocked & (s_u > 0.0)
        front_lanes = lanes[front]
        lane_cells = np.bincount(front_lanes, minlength=n_lanes)
        has_front = (lane_cells > 0)[c_lanes]
        ahead = np.where(has_front, removed * bow, 0.0)
        lane_volume = np.bincount(c_lanes, weights=ahead, minlength=n_lanes)
        share = np.divide(lane_volume, lane_cells, out=np.zeros(n_lanes), where=lane_cells > 0)
        add = np.zeros_like(hs)
        add[front] = share[front_lanes]
        target = distance_transform_edt(blocked, return_distances=False, return_indices=True)
        width = hs.shape[1]
        _scatter(add, target[0][contact] * width + target[1][contact], removed - ahead)
        hs += _spread(add, ~blocked)

    def _spring_back(self, win: FloatArray, before: FloatArray, touched: BoolArray) -> None:
        """The rolled strip recovers a fraction of its lost thickness, taken back from
        the cells that gained material in this stroke."""
        lost = np.where(touched, np.maximum(before - win, 0.0), 0.0) * self.material.spring_back
        gained = np.maximum(win - before, 0.0)
        total = float(gained.sum())
        if total > 0.0:
            win += lost - gained * (float(lost.sum()) / total)
            np.maximum(win, 0.0, out=win)

    def _crack(self, win: FloatArray, moved: BoolArray) -> None:
        """Where the pass left the material it moved thinner than the crack thickness,
        the layer tears: it pulls back onto the rim of the nearest thick enough material
        (spread over its ``_SPREAD`` x ``_SPREAD`` thick neighbours, not piled onto one
        cell)."""
        thick = win >= self.material.crack_thickness_m
        torn = moved & (win > 0.0) & ~thick
        if not torn.any() or not thick.any():
            return
        target = distance_transform_edt(~thick, return_distances=False, return_indices=True)
        add = np.zeros_like(win)
        _scatter(add, target[0][torn] * win.shape[1] + target[1][torn], win[torn])
        win[torn] = 0.0
        win += _spread(add, thick)

    def _stick(
        self,
        field: HeightField,
        win: FloatArray,
        before: FloatArray,
        touched: BoolArray,
        end: tuple[float, float],
        axis: tuple[float, float],
        rng: np.random.Generator,
    ) -> None:
        """Part of the rolled strip sticks to the pin and falls off near E as a cone."""
        mat = self.material
        strip = win[touched]
        volume = min(
            mat.stick_fraction * float(np.maximum(before - win, 0.0).sum()),
            0.5 * float(strip.sum()),
        )
        if volume <= 0.0:
            return
        win[touched] = strip - strip * (volume / float(strip.sum()))
        along = (rng.random() - 0.5) * self.pin.length
        cx, cy = end[0] + along * axis[0], end[1] + along * axis[1]
        tan = math.tan(math.radians(mat.relax_angle_deg))
        radius = max((3.0 * volume * field.cell**2 / (math.pi * tan)) ** (1 / 3), 2 * field.cell)
        xx, yy = field.xy()
        cone = np.maximum(radius - np.hypot(xx - cx, yy - cy), 0.0)
        if cone.sum() <= 0.0:  # fell off the grid: put it back where it came from
            win[touched] += strip * (volume / float(strip.sum()))
            return
        field.h += cone * (volume / float(cone.sum()))
