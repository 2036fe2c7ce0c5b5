"""The pin's sweep from S to E, compiled with numba: press, displace, re-deposit, relax.

:func:`sweep` runs every sub-step of one stroke (the model is described in
:mod:`dough_framework.sim.dough`) on a window of the height field. Per sub-step it
finds the pin-bottom height where arm and dough balance
(:func:`~dough_framework.sim.press.balance_above`), removes the penetration, puts the
removed volume back (:func:`_deposit`: the lane's bow wave ahead of the contact line,
the rest on the nearest free cell (:func:`nearest_free`), smeared by
:func:`spread_into`; a rolling pin's backward flow, per lane, into the dough within its
reach behind S after the sweep, :func:`_deposit_behind`) and every
``RELAX_EVERY`` sub-steps relaxes the moved material
(:func:`~dough_framework.sim.relax.relax_sweeps`). Each sub-step is a few hundred
microseconds of numpy calls in plain Python; compiled, the whole stroke costs about
that. The first call in a fresh environment compiles (a few seconds, cached on disk
by numba afterwards).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from numba import njit

from dough_framework.sim.pin import across_rise, along_rise
from dough_framework.sim.press import balance_above
from dough_framework.sim.relax import relax_sweeps
from dough_framework.types import BoolArray, FloatArray

IntArray = npt.NDArray[np.intp]

#: Pad (cells) around the pin's footprint so that free cells always surround the contact.
PAD = 3
#: Margin (cells) around the contact's bounding box for re-deposition.
MARGIN = 6
#: Relax (one sweep, contact frozen) every this many sub-steps.
RELAX_EVERY = 4
#: Width (cells, odd) of the box over which each sub-step's deposits are smeared.
SPREAD = 7
#: Thickness (m) from which a cell behind the rolled strip counts as dough that the
#: backward flow can thicken.
DOUGH_M = 1e-3
#: Tolerance (m) of the press balance.
PRESS_TOL = 1e-5
#: Passes that push deposits which ended up inside the pin's volume further out, and the
#: overlap (m) left alone.
EXCLUDE_PASSES = 4
EXCLUDE_TOL = 1e-6


@njit(cache=True, nogil=True)
def spread_into(out: FloatArray, amount: FloatArray, free: BoolArray) -> None:
    """Add ``amount`` to ``out``, each cell's amount smeared evenly over the ``free``
    cells of the ``SPREAD`` x ``SPREAD`` box around it (so the sum is conserved; an
    amount with no free cell within reach stays on its cell). Deposits are sparse, so
    the loop runs over the nonzero amounts; the free cells of a box are counted from
    an integral image."""
    ny, nx = amount.shape
    r = SPREAD // 2
    n_free_to = np.zeros((ny + 1, nx + 1), dtype=np.intp)  # free cells in [0, i) x [0, j)
    for i in range(ny):
        row = 0
        for j in range(nx):
            row += free[i, j]
            n_free_to[i + 1, j + 1] = n_free_to[i, j + 1] + row
    for i in range(ny):
        for j in range(nx):
            if amount[i, j] == 0.0:
                continue
            a0, a1, b0, b1 = max(i - r, 0), min(i + r + 1, ny), max(j - r, 0), min(j + r + 1, nx)
            n_free = n_free_to[a1, b1] - n_free_to[a0, b1] - n_free_to[a1, b0] + n_free_to[a0, b0]
            if n_free == 0:
                out[i, j] += amount[i, j]
                continue
            share = amount[i, j] / n_free
            for a in range(a0, a1):
                for b in range(b0, b1):
                    if free[a, b]:
                        out[a, b] += share


@njit(cache=True, nogil=True)
def nearest_free(blocked: BoolArray) -> tuple[IntArray, IntArray]:
    """Row and column of the nearest (Euclidean) cell that is not ``blocked``, for every
    cell (a free cell is its own nearest; with no free cell at all, every cell is).

    Exact separable transform: per column the nearest free row, then per row the lower
    envelope of the parabolas ``(j - j')^2 + d_col(j')^2`` (Felzenszwalb-Huttenlocher).
    Ties go to the smaller row, then the smaller column.
    """
    ny, nx = blocked.shape
    return _nearest_free_in(blocked, np.zeros(ny, dtype=np.intp), np.full(ny, nx, dtype=np.intp))


@njit(cache=True, nogil=True)
def _nearest_free_of(blocked: BoolArray, wanted: BoolArray) -> tuple[IntArray, IntArray]:
    """:func:`nearest_free` at the ``wanted`` cells (the other cells' values are
    undefined)."""
    ny, nx = blocked.shape
    q0 = np.full(ny, nx, dtype=np.intp)
    q1 = np.zeros(ny, dtype=np.intp)
    for i in range(ny):
        for j in range(nx):
            if wanted[i, j]:
                q0[i] = min(q0[i], j)
                q1[i] = j + 1
    return _nearest_free_in(blocked, q0, q1)


@njit(cache=True, nogil=True)
def _nearest_free_in(blocked: BoolArray, q0: IntArray, q1: IntArray) -> tuple[IntArray, IntArray]:
    """:func:`nearest_free` in columns ``q0[i]:q1[i]`` of each row ``i`` (elsewhere
    undefined; a row with an empty range needs no envelope)."""
    ny, nx = blocked.shape
    big = np.inf
    col_row = np.full((ny, nx), -1, dtype=np.intp)
    col_d2 = np.full((ny, nx), big)
    for j in range(nx):
        last = -1
        for i in range(ny):  # nearest free row at or above
            if not blocked[i, j]:
                last = i
            col_row[i, j] = last
        nxt = -1
        for i in range(ny - 1, -1, -1):  # nearest free row at or below, if closer
            if not blocked[i, j]:
                nxt = i
            up = col_row[i, j]
            if nxt >= 0 and (up < 0 or nxt - i < i - up):
                col_row[i, j] = nxt
            if col_row[i, j] >= 0:
                col_d2[i, j] = float((i - col_row[i, j]) ** 2)
    rows = np.empty((ny, nx), dtype=np.intp)
    cols = np.empty((ny, nx), dtype=np.intp)
    v = np.empty(nx, dtype=np.intp)
    z = np.empty(nx + 1)
    for i in range(ny):
        if q0[i] >= q1[i]:
            continue
        f = col_d2[i]
        k = -1
        for q in range(nx):
            if f[q] == big:
                continue
            if k < 0:
                k = 0
                v[0] = q
                z[0] = -big
                z[1] = big
                continue
            s = ((f[q] + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0 * (q - v[k]))
            while s <= z[k]:
                k -= 1
                s = ((f[q] + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0 * (q - v[k]))
            k += 1
            v[k] = q
            z[k] = s
            z[k + 1] = big
        if k < 0:  # no free cell in this row's reach at all: nowhere to go
            for q in range(q0[i], q1[i]):
                rows[i, q] = i
                cols[i, q] = q
            continue
        kk = 0
        for q in range(q0[i], q1[i]):
            while z[kk + 1] < q:
                kk += 1
            rows[i, q] = col_row[i, v[kk]]
            cols[i, q] = v[kk]
    return rows, cols


@njit(cache=True)
def _deposit(
    hs: FloatArray,
    e: FloatArray,
    contact: BoolArray,
    keep_out: BoolArray,
    pushed: BoolArray,
    s_u: FloatArray,
    lanes: IntArray,
    n_lanes: int,
    bow_wave: float,
) -> None:
    """Put the removed volume ``e`` back (the rule is described in
    :meth:`dough_framework.sim.dough.DoughPhysics.roll`): per lane (lanes run along the
    motion) the bow wave (all of a ``pushed`` cell's volume) goes onto the lane's free
    cells just ahead of the contact line, the rest onto the nearest free cell;
    everything is then smeared over free cells. Nothing lands on contact or
    ``keep_out`` cells."""
    ny, nx = hs.shape
    blocked = contact | keep_out
    if blocked.all():  # no free cell beside the pin in this box: any non-contact cell
        blocked = contact
    # the front: free cells ahead with a contact cell among their 8 neighbours
    front = np.zeros((ny, nx), dtype=np.bool_)
    lane_cells = np.zeros(n_lanes, dtype=np.intp)
    band = np.zeros(nx + 2, dtype=np.bool_)  # band[j + 1]: contact in column j, rows i +- 1
    for i in range(ny):
        a0, a1 = max(i - 1, 0), min(i + 1, ny - 1)
        for j in range(nx):
            band[j + 1] = contact[a0, j] or contact[i, j] or contact[a1, j]
        for j in range(nx):
            if (band[j] or band[j + 1] or band[j + 2]) and not blocked[i, j] and s_u[i, j] > 0.0:
                front[i, j] = True
                lane_cells[lanes[i, j]] += 1
    to_row, to_col = _nearest_free_of(blocked, contact)
    add = np.zeros((ny, nx))
    lane_volume = np.zeros(n_lanes)
    for i in range(ny):
        for j in range(nx):
            if contact[i, j]:
                ahead = 0.0
                if lane_cells[lanes[i, j]] > 0:
                    ahead = e[i, j] * (1.0 if pushed[i, j] else bow_wave)
                    lane_volume[lanes[i, j]] += ahead
                add[to_row[i, j], to_col[i, j]] += e[i, j] - ahead
    for i in range(ny):
        for j in range(nx):
            if front[i, j]:
                add[i, j] += lane_volume[lanes[i, j]] / lane_cells[lanes[i, j]]
    spread_into(hs, add, ~blocked)


@njit(cache=True)
def _deposit_behind(
    win: FloatArray,
    touched: BoolArray,
    s_u0: FloatArray,
    lanes: IntArray,
    lane_back: FloatArray,
    reach: float,
) -> None:
    """Put each lane's backward-extruded volume ``lane_back`` into the dough behind
    the rolled strip: the strip shoves it back and the cohesive dough thickens evenly
    over the extrusion length ``reach`` (m), every untouched cell of the lane within
    ``reach`` behind the strip's rearmost touched cell that holds at least ``DOUGH_M``
    (dough, not the bare plate or a smear) by the same amount. A lane with no dough
    there keeps the volume on its rearmost touched cell."""
    ny, nx = win.shape
    n_lanes = lane_back.size
    rear = np.full(n_lanes, np.inf)
    rear_i = np.full(n_lanes, -1, dtype=np.intp)
    rear_j = np.full(n_lanes, -1, dtype=np.intp)
    for i in range(ny):
        for j in range(nx):
            lane = lanes[i, j]
            if touched[i, j] and s_u0[i, j] < rear[lane]:
                rear[lane] = s_u0[i, j]
                rear_i[lane], rear_j[lane] = i, j
    behind = np.zeros((ny, nx), dtype=np.bool_)
    count = np.zeros(n_lanes)
    for i in range(ny):
        for j in range(nx):
            lane = lanes[i, j]
            near = rear[lane] - reach <= s_u0[i, j] < rear[lane]
            if not touched[i, j] and near and win[i, j] >= DOUGH_M:
                behind[i, j] = True
                count[lane] += 1.0
    for i in range(ny):
        for j in range(nx):
            if behind[i, j]:
                win[i, j] += lane_back[lanes[i, j]] / count[lanes[i, j]]
    for lane in range(n_lanes):
        if lane_back[lane] > 0.0 and count[lane] == 0.0 and rear_i[lane] >= 0:
            win[rear_i[lane], rear_j[lane]] += lane_back[lane]


@njit(cache=True)
def _exclude_pin(
    hc: FloatArray, gc: FloatArray, z: float, contact: BoolArray, keep_out: BoolArray
) -> None:
    """Material that a deposit left inside the pin's volume (above its underside at
    pin-bottom height ``z``) is pushed on to the nearest cell with room (not in contact,
    not ``keep_out``, not under the pin without a gap), smeared over such cells; a few
    passes, for what the smearing puts where it does not fit."""
    by, bx = hc.shape
    for _ in range(EXCLUDE_PASSES):
        inside = np.zeros((by, bx))
        blocked = contact | keep_out
        moved = False
        for i in range(by):
            for j in range(bx):
                if contact[i, j]:
                    continue
                room = z + gc[i, j] - hc[i, j]  # inf beyond the pin's footprint
                if room < -EXCLUDE_TOL:
                    inside[i, j] = -room
                    hc[i, j] += room
                    blocked[i, j] = True
                    moved = True
                elif room <= EXCLUDE_TOL:
                    blocked[i, j] = True
        if not moved:
            return
        if blocked.all():  # nowhere with room in this box: any non-contact cell
            blocked = contact.copy()
        to_row, to_col = _nearest_free_of(blocked, inside > 0.0)
        add = np.zeros((by, bx))
        for i in range(by):
            for j in range(bx):
                if inside[i, j] > 0.0:
                    add[to_row[i, j], to_col[i, j]] += inside[i, j]
        spread_into(hc, add, ~blocked)


@njit(cache=True)
def _any_above(a: FloatArray, lo: float) -> bool:
    """Whether a cell of ``a`` exceeds ``lo`` (stops at the first)."""
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            if a[i, j] > lo:
                return True
    return False


@njit(cache=True, nogil=True)
def sweep(
    win: FloatArray,
    before: FloatArray,
    touched: BoolArray,
    s_r0: FloatArray,
    s_a0: FloatArray,
    s_u0: FloatArray,
    lanes: IntArray,
    n_lanes: int,
    fixed: FloatArray,
    along_motion: bool,
    geometry: tuple[
        float, float, float, float, float, float, float, float, float, float, float, float
    ],
    path: tuple[int, float, float, float],
    material: tuple[float, float, float, float, float, float, bool, float, float],
    arm: tuple[float, float],
    slide_force: float,
) -> tuple[float, float, float, float, float]:
    """Sweep the pin over ``win`` (modified in place; ``before`` is its copy at the start
    and ``touched`` collects the cells the pin touched).

    ``s_r0, s_a0, s_u0``: each cell's offset from S across the pin axis, along it and
    along the motion; ``lanes``: each cell's lane (0..n_lanes-1); ``fixed``: the part of
    the underside that the motion does not change (the rounded ends while rolling, the
    cross-section while pushing along the axis). ``geometry``: pin radius, half length
    and end radius, grid cell, the window's first cell centre relative to S (x, y), the
    motion direction (ux, uy), the pin centre's rates across / along its axis per unit
    of travel (ur, ua) and the footprint's half extents in x and y (hx, hy). ``path``:
    sub-steps, their length, commanded pin-bottom height at S and at E. ``material``:
    flow stress, rolling stress factor, sink slope, bow wave, tan(relax angle),
    cohesion, granular, backward flow and its reach (m). ``arm``: stiffness, force cap.
    ``slide_force``: pushing along the axis, the force (N) that slides the body on the
    plate: once plowing the column ahead of the end face needs more (the rolling stress
    times the frontal area, i.e. the column's volume per unit of travel), the sweep
    stops there and the caller slides the body the rest of the way (inf: never).

    Returns the press force and pin-bottom height at S, the largest force during the
    sweep, the displaced volume (m^3) and the travel (m) at which the face stopped
    plowing (the stroke's length when it never did).
    """
    radius, half_length, end_radius, cell, x0, y0, ux, uy, ur, ua, hx, hy = geometry
    n_sub, step, z_cmd0, z_cmd1 = path
    (
        flow_stress,
        rolling_factor,
        sink_slope,
        bow_wave,
        tan,
        cohesion,
        granular,
        back_flow,
        back_reach,
    ) = material
    stiffness, cap = arm
    ny, nx = win.shape
    cell_area = cell * cell
    press_force = max_force = displaced = 0.0
    press_z = max(z_cmd0, 0.0)
    z_prev = 0.0
    lane_back = np.zeros(n_lanes)  # volume extruded backward under the pin, per lane
    per_cell = max(int(np.ceil(cell / step - 1e-9)), 1) if step > 0.0 else 1
    columns = np.zeros(per_cell)  # the end face's bulldozed columns of the last sub-steps
    column_at = np.full(per_cell, -per_cell, dtype=np.intp)
    for k in range(n_sub + 1):
        t = step * k
        z_cmd = z_cmd0 + (z_cmd1 - z_cmd0) * k / n_sub
        ci, cj = (t * uy - y0) / cell, (t * ux - x0) / cell  # pin centre (cells)
        i0 = max(int(ci - hy / cell) - PAD, 0)
        i1 = min(int(ci + hy / cell) + PAD + 2, ny)
        j0 = max(int(cj - hx / cell) - PAD, 0)
        j1 = min(int(cj + hx / cell) + PAD + 2, nx)
        if i1 - i0 < 3 or j1 - j0 < 3:
            continue
        hs = win[i0:i1, j0:j1]
        floor = 0.0 if k == 0 else z_prev - sink_slope * step
        lo = max(z_cmd, floor, 0.0)
        if not _any_above(hs, lo):  # nothing reaches the pin
            z_prev = lo
            continue
        my, mx = hs.shape
        g = np.empty((my, mx))
        # pushing along the axis (k > 0), the leading end face meets the dough edge-on:
        # the cells it sweeps (its rounded rim and one sub-step) push back horizontally,
        # so they take no part in the vertical balance and are bulldozed ahead, a
        # cohesive dough's whole column (the part below the face is dragged along), a
        # granular one's only what the pin's volume takes
        face = np.zeros((my, mx), dtype=np.bool_)
        face_from = half_length - end_radius - step
        above = np.empty(my * mx)  # the depths h - g above lo, for the balance
        n_above = 0
        for i in range(my):
            for j in range(mx):
                fixed_ij = fixed[i0 + i, j0 + j]
                if along_motion:
                    q = s_a0[i0 + i, j0 + j] - t * ua
                    g[i, j] = fixed_ij + along_rise(q, half_length, end_radius)
                    face[i, j] = k > 0 and step > 0.0 and q > face_from and np.isfinite(g[i, j])
                else:
                    g[i, j] = fixed_ij + across_rise(s_r0[i0 + i, j0 + j] - t * ur, radius)
                depth = hs[i, j] - g[i, j]
                if depth > lo and not face[i, j]:
                    above[n_above] = depth
                    n_above += 1
        stress = flow_stress * (1.0 if k == 0 else rolling_factor)
        z, force = balance_above(
            above[:n_above], lo, z_cmd, stiffness, cap, stress, cell_area, radius, PRESS_TOL
        )
        z_prev = z
        if k == 0:
            press_force, press_z = force, z
        contact = np.empty((my, mx), dtype=np.bool_)
        a0, a1, b0, b1 = my, -1, mx, -1
        for i in range(my):
            for j in range(mx):
                contact[i, j] = hs[i, j] > z + g[i, j]
                if contact[i, j]:
                    a0, a1 = min(a0, i), max(a1, i)
                    b0, b1 = min(b0, j), max(b1, j)
        if a1 < 0:
            continue
        # work on the contact's bounding box plus a margin that always holds free cells
        a0, a1 = max(a0 - MARGIN, 0), min(a1 + MARGIN + 1, my)
        b0, b1 = max(b0 - MARGIN, 0), min(b1 + MARGIN + 1, mx)
        cc = contact[a0:a1, b0:b1]
        if cc.all():
            continue
        max_force = max(max_force, force)
        hc, gc = hs[a0:a1, b0:b1], g[a0:a1, b0:b1]
        wi, wj = i0 + a0, j0 + b0  # the box's first cell in the window
        by, bx = hc.shape
        if along_motion and k > 0 and step > 0.0 and not granular:
            column = 0.0  # what the face would bulldoze in this sub-step
            for i in range(by):
                for j in range(bx):
                    if cc[i, j] and face[a0 + i, b0 + j]:
                        column += hc[i, j]
            # per unit of travel over the last cell of it (a new row of cells enters
            # the face every cell / step sub-steps)
            columns[k % per_cell], column_at[k % per_cell] = column, k
            recent = 0.0
            for q in range(per_cell):
                if column_at[q] > k - per_cell:
                    recent += columns[q]
            if stress * recent * cell_area / (per_cell * step) > slide_force:
                return press_force, press_z, max_force, displaced, t - step
        e = np.zeros((by, bx))
        s_u = np.empty((by, bx))
        keep_out = np.zeros((by, bx), dtype=np.bool_)
        pushed = np.zeros((by, bx), dtype=np.bool_)
        for i in range(by):
            for j in range(bx):
                if cc[i, j]:
                    e[i, j] = hc[i, j] - (z + gc[i, j])
                    if face[a0 + i, b0 + j] and not granular:
                        e[i, j] = hc[i, j]  # a cohesive column goes with its top
                    hc[i, j] -= e[i, j]
                    displaced += e[i, j] * cell_area
                    if k > 0 and not along_motion and back_flow > 0.0:
                        lane_back[lanes[wi + i, wj + j]] += back_flow * e[i, j]
                        e[i, j] *= 1.0 - back_flow
                s_u[i, j] = s_u0[wi + i, wj + j] - t
                if k == 0:
                    continue
                under = np.isfinite(gc[i, j])
                # the strip behind the contact goes ahead; while rolling nothing lands
                # there or beyond the pin's ends, while pushing nothing under the pin
                pushed[i, j] = (s_u[i, j] < 0.0 and under) or face[a0 + i, b0 + j]
                if along_motion:
                    keep_out[i, j] = under
                else:
                    beyond = abs(s_a0[wi + i, wj + j] - t * ua) >= half_length
                    keep_out[i, j] = (s_u[i, j] < 0.0 and under) or beyond
        _deposit(
            hc, e, cc, keep_out, pushed, s_u, lanes[wi : wi + by, wj : wj + bx], n_lanes, bow_wave
        )
        if k == 0 or k == n_sub:  # in between, the next sub-step displaces it anyway
            _exclude_pin(hc, gc, z, cc, keep_out)
        # the material the pin moved settles (granular: all it disturbed); the rest stays
        if k % RELAX_EVERY == 0:
            still = cc
            if not granular:
                still = cc.copy()
                for i in range(by):
                    for j in range(bx):
                        still[i, j] |= hc[i, j] == before[wi + i, wj + j]
            relax_sweeps(hc, cell, tan, cohesion, still, 1, 0.0)
        for i in range(by):
            for j in range(bx):
                touched[wi + i, wj + j] |= cc[i, j]
    if lane_back.any():
        _deposit_behind(win, touched, s_u0, lanes, lane_back, back_reach)
    return press_force, press_z, max_force, displaced, step * n_sub
