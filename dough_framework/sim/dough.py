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
   glides off the dough's edge instead of diving to the plate. The rig rolls every
   stroke in the same time, so a short stroke is slow: with ``rate_exponent`` n > 0 the
   rolling stress scales with ``(v / reference_speed_m_s)^n`` and the sinking limit is
   a rate, ``sink_slope * reference_speed_m_s`` per second. From the pin's second
   touching stroke on, every stress is ``compaction_factor`` times higher (a loose
   material compacted by the first pass; 1 in the presets).
2. Displace: every cell above the underside loses its penetration.
3. Re-deposit: a ``bow_wave`` fraction of each lane's removed volume (lanes run along
   the motion), and all of what the rear half removed, is put on the lane's cells just
   ahead of the contact line; the rest goes to the nearest cell that is free (not in
   contact and, while rolling, neither under the rear half nor beyond the pin's ends:
   one exact Euclidean distance transform with indices), with exact scatter-adds.
   Each deposit is smeared evenly over the free cells (plate or dough) of the 7 x 7
   box around it: the plastic zone is wider than one cell.
   Material deposited inside the pin's volume (above its underside) at the press at S
   and the last sub-step is pushed on to the nearest cells with room (in between, the
   next sub-step displaces it anyway): the dough cannot occupy the pin.
   While rolling, a ``back_flow`` fraction of each cell's removed volume leaves
   backward instead (the exit side of a free-rolling pin extrudes against the
   motion): per lane it pushes the rolled strip back, and after the sweep it
   thickens the lane's dough within ``back_reach_m`` behind the strip's rearmost
   touched cell evenly (cells of at least 1 mm; the window reaches a pin radius plus
   that behind S for it).
   Pushing along the axis (Side-Shrink), the leading end face meets the dough
   edge-on: the cells its rim sweeps push back horizontally (no part in the vertical
   balance), everything they lose goes ahead of the face (a cohesive dough's whole
   column: the part below the face is dragged along), and nothing lands under the pin.
   On a plate with a ``plate_friction``, once bulldozing would cost more than the
   friction on the body's weight the sweep stops and the body slides ahead of the face
   for the rest of the push instead (:mod:`dough_framework.sim.slide`).
4. Relax: every fourth sub-step, one sweep of slope relaxation
   (:mod:`dough_framework.sim.relax`) of the material moved so far, contact frozen. A
   granular material relaxes everywhere around the contact: the sand the pin disturbs
   fails and avalanches, while a dough's untouched walls hold by its yield stress.

After the sweep: elastic spring-back of the rolled strip (volume taken back from the
cells that gained), then for crumbly materials tearing of layers that were already
thinner than ``crack_thickness_m`` where the pin passed over them again (the cracks
stay open through the settling) and material sticking to the pin once it is coated
(after its first pass; dropped near E, or, where a layer under the pin's path thinner
than ``split_thickness_m`` is all that joins two large parts, the sand splits there
instead), and a final relaxation of the moved material
(the untouched moulded walls keep their shape; a granular material settles at once,
:func:`~dough_framework.sim.relax.settle`). All
work happens in the bounding box of the pin's path. Every operation moves volume
between cells, so the total is conserved to round-off. The sub-step loop is compiled
(:mod:`dough_framework.sim.sweep`); this module sets up the stroke and does the rest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dough_framework.errors import ConfigError
from dough_framework.sim.heightfield import HeightField
from dough_framework.sim.materials import MaterialParams
from dough_framework.sim.pin import Pin
from dough_framework.sim.press import ArmSpring
from dough_framework.sim.relax import relax, settle
from dough_framework.sim.slide import slide_ahead, slide_resistance
from dough_framework.sim.sweep import PAD, nearest_free, spread_into, sweep
from dough_framework.types import BoolArray, FloatArray

#: Final relaxation: sweeps and tolerance (m) after each stroke.
_FINAL_SWEEPS = 400
_FINAL_TOL = 1e-6
#: A split separates parts of at least this share of the material's volume (the real
#: sand split into large parts; a smaller clump comes off as a sticking drop).
SPLIT_MIN_PART = 0.1
#: Half the width (m) of the crack a split opens.
SPLIT_HALF_WIDTH_M = 0.003


@dataclass(frozen=True)
class RollPhysics:
    """What one stroke did: the press at S (force N, pin-bottom height m), the largest
    force during the sweep, the volume (m^3) displaced from under the pin in total and
    how far (m) a push along the axis slid the dough on the plate."""

    press_force_n: float
    pin_bottom_z: float
    max_force_n: float
    displaced_m3: float
    slid_m: float = 0.0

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
        speed_m_s: float | None = None,
        first_pass: bool = False,
    ) -> RollPhysics:
        """Sweep the pin from ``start`` to ``end`` (base-frame xy) with the end effector
        commanded at ``z_ee`` (going linearly to ``z_ee_end`` at E when given); modifies
        ``field`` in place. ``rng`` draws the sticking events of sticky materials
        (required when ``stick_probability > 0``); ``speed_m_s`` is the roll speed
        (default: the material's reference speed). ``first_pass``: whether the pin
        has not yet touched this material in the run (the sim world passes True until
        its first stroke that touched it). Such a pass meets the loose material (no
        ``compaction_factor``), and nothing sticks: a sticky granular material
        (kinetic sand: grains in a silicone binder) clings to itself, not to clean
        steel, so the clean pin's first pass only coats it."""
        cell, pin, mat = field.cell, self.pin, self.material
        z_cmd0 = z_ee - self.arm.contact_ee_z
        z_cmd1 = z_cmd0 if z_ee_end is None else z_ee_end - self.arm.contact_ee_z
        sx, sy = start
        dx, dy = end[0] - sx, end[1] - sy
        length = math.hypot(dx, dy)
        ux, uy = (dx / length, dy / length) if length > 1e-12 else (1.0, 0.0)
        ax, ay = (ux, uy) if pin_along_motion else (-uy, ux)
        rx, ry = ay, -ax
        hx = pin.radius * abs(rx) + 0.5 * pin.length * abs(ax)
        hy = pin.radius * abs(ry) + 0.5 * pin.length * abs(ay)
        ny, nx = field.shape
        # the window: the pin's path, and behind S the dough that the backward flow pushes
        back = (
            pin.radius + mat.back_reach_m if mat.back_flow > 0.0 and not pin_along_motion else 0.0
        )
        xs_path = (sx - back * ux, sx, end[0])
        ys_path = (sy - back * uy, sy, end[1])
        c0 = max(int(math.floor((min(xs_path) - hx - field.origin[0]) / cell)) - PAD, 0)
        c1 = min(int(math.ceil((max(xs_path) + hx - field.origin[0]) / cell)) + PAD + 1, nx)
        r0 = max(int(math.floor((min(ys_path) - hy - field.origin[1]) / cell)) - PAD, 0)
        r1 = min(int(math.ceil((max(ys_path) + hy - field.origin[1]) / cell)) + PAD + 1, ny)
        if c1 - c0 < 3 or r1 - r0 < 3:
            return RollPhysics(0.0, max(z_cmd0, 0.0), 0.0, 0.0)
        win = field.h[r0:r1, c0:c1]
        before = win.copy()
        xs = field.origin[0] + np.arange(c0, c1) * cell - sx
        ys = field.origin[1] + np.arange(r0, r1) * cell - sy
        xx, yy = np.meshgrid(xs, ys)
        s_r0 = xx * rx + yy * ry
        s_a0 = xx * ax + yy * ay
        lanes = np.rint((yy * ux - xx * uy) / cell).astype(np.intp)
        lanes -= lanes.min()
        touched = np.zeros(win.shape, dtype=bool)
        n_sub = max(1, math.ceil(length / (0.5 * cell)))
        speed = mat.reference_speed_m_s if speed_m_s is None else max(speed_m_s, 1e-6)
        pace = speed / mat.reference_speed_m_s
        # a viscous dough flows away from under the pin at a rate (per second); a
        # rate-independent material (rate_exponent 0) sinks per unit of travel
        sink = mat.sink_slope / pace if mat.rate_exponent > 0.0 else mat.sink_slope
        slide_force = math.inf
        if pin_along_motion:  # what holds the dough the end face meets in its path
            in_path = (np.abs(s_r0) <= pin.radius) & (s_a0 >= -0.5 * pin.length)
            in_path &= s_a0 <= length + 0.5 * pin.length
            slide_force = slide_resistance(field, in_path, (r0, c0), mat)
        press_force, press_z, max_force, displaced, plowed = sweep(
            win,
            before,
            touched,
            s_r0,
            s_a0,
            xx * ux + yy * uy,
            lanes,
            int(lanes.max()) + 1,
            pin.across(s_r0) if pin_along_motion else pin.along(s_a0),
            pin_along_motion,
            (
                pin.radius,
                0.5 * pin.length,
                pin.end_radius,
                cell,
                float(xs[0]),
                float(ys[0]),
                ux,
                uy,
                ux * rx + uy * ry,
                ux * ax + uy * ay,
                hx,
                hy,
            ),
            (n_sub, length / n_sub, z_cmd0, z_cmd1),
            (
                mat.flow_stress_pa * (1.0 if first_pass else mat.compaction_factor),
                mat.rolling_stress_factor * pace**mat.rate_exponent,
                sink,
                mat.bow_wave,
                math.tan(math.radians(mat.relax_angle_deg)),
                mat.cohesion_m,
                mat.granular,
                mat.back_flow,
                mat.back_reach_m,
            ),
            (self.arm.stiffness_n_per_m, self.arm.force_cap_n),
            slide_force,
        )
        if displaced > 0.0 and mat.spring_back > 0.0:
            self._spring_back(win, before, touched)
        slid = 0.0
        if plowed < length:  # the face stopped plowing: the body slides the rest
            face = s_a0 - plowed >= 0.5 * pin.length - pin.end_radius - cell
            ahead = face & (s_a0 - plowed <= 0.5 * pin.length + 2 * cell)
            ahead &= np.abs(s_r0) <= pin.radius
            rest = length - plowed
            slid = slide_ahead(field, ahead, (r0, c0), (rest * ux, rest * uy))
        if displaced == 0.0 and slid == 0.0:
            return RollPhysics(press_force, press_z, 0.0, 0.0)
        torn = np.zeros(win.shape, dtype=bool)  # a crack stays open through the settling
        if mat.crack_thickness_m > 0.0:
            torn = self._crack(win, before, touched)
        if mat.stick_probability > 0.0 and mat.stick_fraction > 0.0:
            if rng is None:
                raise ConfigError("a sticky material needs rng to draw its sticking events")
            if rng.random() < mat.stick_probability and not first_pass:
                crack = np.zeros(win.shape, dtype=bool)
                if mat.split_thickness_m > 0.0 and not pin_along_motion:
                    path = (s_r0 >= 0.0) & (s_r0 <= length) & (np.abs(s_a0) <= 0.5 * pin.length)
                    crack = self._split(field, (r0, c0), win, path)
                    torn |= crack
                if not crack.any():
                    self._stick(field, win, before, touched, end, (ax, ay), rng)
        moved = _dilate8(_dilate8(touched | (win != before)))
        (settle if mat.granular else relax)(
            win,
            cell,
            mat.relax_angle_deg,
            mat.cohesion_m,
            frozen=~moved | torn,
            max_sweeps=_FINAL_SWEEPS,
            tol=_FINAL_TOL,
        )
        return RollPhysics(press_force, press_z, max_force, displaced, slid)

    # ------------------------------------------------------------------ pieces
    def _spring_back(self, win: FloatArray, before: FloatArray, touched: BoolArray) -> None:
        """The rolled strip recovers a fraction of its lost thickness, taken back from
        the cells that gained material in this stroke."""
        lost = np.where(touched, np.maximum(before - win, 0.0), 0.0) * self.material.spring_back
        gained = np.maximum(win - before, 0.0)
        total = float(gained.sum())
        if total > 0.0:
            win += lost - gained * (float(lost.sum()) / total)
            np.maximum(win, 0.0, out=win)

    def _crack(self, win: FloatArray, before: FloatArray, touched: BoolArray) -> BoolArray:
        """Where the pin passed over a layer that was already thinner than the crack
        thickness and left it so, the layer tears (sheared against the plate it cannot
        flow away); sand the pass squeezed out of a thicker layer or spread onto the
        bare plate holds. The torn layer pulls back to the crack's edges: onto the
        nearest untorn sand, spread over its ``SPREAD`` x ``SPREAD`` untorn
        neighbours (not piled onto one cell). Returns the torn cells (left bare)."""
        crack = self.material.crack_thickness_m
        torn = touched & (before > 0.0) & (before < crack) & (win > 0.0) & (win < crack)
        edges = (win > 0.0) & ~torn
        if not torn.any() or not edges.any():
            return np.zeros(win.shape, dtype=bool)
        to_row, to_col = nearest_free(~edges)
        add = np.zeros_like(win)
        np.add.at(add, (to_row[torn], to_col[torn]), win[torn])
        win[torn] = 0.0
        spread_into(win, add, edges)
        return torn

    def _split(
        self, field: HeightField, corner: tuple[int, int], win: FloatArray, path: BoolArray
    ) -> BoolArray:
        """The coated pin pulls the sand it sticks to as it rolls and lifts off, and a
        weakly cohesive sand fails in tension where it is thin: where the material
        under the pin's ``path`` that is thinner than ``split_thickness_m`` is all that
        joins two large parts (each at least :data:`SPLIT_MIN_PART` of the volume,
        8-connected over the whole plate), the sand cracks along the line where the
        nearest part changes. The crack (the thin cells within
        :data:`SPLIT_HALF_WIDTH_M` of that line) is left bare; its material crumbles
        back onto the part it came from, evenly over that part's cells in the window.
        Returns the crack (none when the thin layer joins no two large parts)."""
        from scipy import ndimage  # 0.1 s to import: only for a material that splits

        none = np.zeros(win.shape, dtype=bool)
        (r0, c0), (nr, nc) = corner, win.shape
        thin = path & (win > 0.0) & (win < self.material.split_thickness_m)
        if not thin.any():
            return none
        solid = field.h > 0.0
        solid[r0 : r0 + nr, c0 : c0 + nc] &= ~thin
        labels, n = ndimage.label(solid, structure=np.ones((3, 3), dtype=bool))
        volumes = np.asarray(ndimage.sum(field.h, labels, np.arange(1, n + 1)))
        parts = labels[r0 : r0 + nr, c0 : c0 + nc]
        if np.sum(volumes >= SPLIT_MIN_PART * float(field.h.sum())) < 2 or not parts.any():
            return none
        to_row, to_col = nearest_free(parts == 0)
        owner = parts[to_row, to_col]
        line = np.zeros(win.shape, dtype=bool)
        line[:-1, :] |= owner[:-1, :] != owner[1:, :]
        line[:, :-1] |= owner[:, :-1] != owner[:, 1:]
        reach = SPLIT_HALF_WIDTH_M / field.cell
        crack = thin & (ndimage.distance_transform_edt(~line) <= reach)
        gained = np.bincount(owner[crack], weights=win[crack], minlength=n + 1)
        area = np.bincount(parts.ravel(), minlength=n + 1).astype(np.float64)
        win[crack] = 0.0
        win += np.where(parts > 0, (gained / np.maximum(area, 1.0))[parts], 0.0)
        return crack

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
