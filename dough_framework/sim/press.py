"""Force-limited pressing: where the pin settles between a compliant arm and the dough.

The arm is a spring with a force cap. The controller commands the end-effector height
``z_ee``; ``z_ee = contact_ee_z`` (0.06 m on the original rig) puts the pin bottom on
the plate, so the commanded pin-bottom height is ``z_cmd = z_ee - contact_ee_z`` (below
zero when the original law ``z_ee = 0.06 - 0.4 h_S`` commands the pin into the plate).
With the pin bottom at ``z >= z_cmd`` the arm pushes down with

    F_arm(z) = min(k (z - z_cmd), F_cap).

The dough resists with its flow pressure on the projected contact area ``A(z)`` (the
cells whose thickness exceeds the pin's underside), raised by the friction hill of a
squeezed layer (plane-strain forging: mean pressure sigma (1 + l / (2 h)) for a contact
length ``l`` on a layer of thickness ``h``):

    F_dough(z) = sigma_f A(z) (1 + sqrt(2 R (d_max - z)) / (2 max(z, h_min)))

where ``d_max - z`` is the deepest penetration and ``sqrt(2 R d)`` the chord of the pin
at that depth. ``F_arm - F_dough`` grows with ``z``, so the balance is found by
bisection; the plate (z = 0) stops the pin when even there the arm is stronger. The
balanced force is what the simulated tactile sensor reads.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from dough_framework.robot.arm import PRESS_FORCE_CAP_N
from dough_framework.types import FloatArray

#: Thinnest layer (m) used in the friction-hill factor (keeps it finite on the plate).
MIN_GAP_M = 0.5e-3


@dataclass(frozen=True)
class ArmSpring:
    """The arm's vertical compliance as seen by the pin."""

    stiffness_n_per_m: float = 400.0
    force_cap_n: float = PRESS_FORCE_CAP_N
    contact_ee_z: float = 0.06


@dataclass(frozen=True)
class Balance:
    """Where the pin settled: pin-bottom height above the plate and the force (N)."""

    z: float
    force_n: float


@njit(cache=True)
def dough_force(
    depth: FloatArray, z: float, cell_area: float, flow_stress: float, radius: float
) -> float:
    """Resisting force (N) with the pin bottom at ``z``.

    ``depth`` holds ``h - g`` of every cell under the pin (thickness minus the
    underside's offset above the pin bottom; any order): a cell is in contact when its
    value exceeds ``z``.
    """
    n = 0
    deepest = -np.inf
    for d in depth:
        n += d > z
        deepest = max(deepest, d)
    return _resist(n, deepest, z, cell_area, flow_stress, radius)


@njit(cache=True)
def _resist(
    n: int, deepest: float, z: float, cell_area: float, flow_stress: float, radius: float
) -> float:
    """The dough's force with ``n`` cells in contact and the deepest at ``deepest``."""
    if n == 0:
        return 0.0
    chord = math.sqrt(2.0 * radius * max(deepest - z, 0.0))
    return flow_stress * cell_area * n * (1.0 + chord / (2.0 * max(z, MIN_GAP_M)))


@njit(cache=True)
def _arm_force(z: float, z_cmd: float, stiffness: float, cap: float) -> float:
    return min(stiffness * max(z - z_cmd, 0.0), cap)


@njit(cache=True)
def balance_above(
    cand: FloatArray,
    lo: float,
    z_cmd: float,
    stiffness: float,
    cap: float,
    flow_stress: float,
    cell_area: float,
    radius: float,
    tol: float,
) -> tuple[float, float]:
    """:func:`balance` given only the depths above ``lo = max(z_cmd, z_floor, 0)`` (any
    order; ``cand`` is overwritten), with the arm as its stiffness and cap; returns
    ``(z, force)`` (compiled, for the pin's sweep)."""
    if cand.size == 0:  # nothing reaches the commanded height
        return lo, (_arm_force(lo, z_cmd, stiffness, cap) if lo > z_cmd else 0.0)
    f_lo = dough_force(cand, lo, cell_area, flow_stress, radius)
    if _arm_force(lo, z_cmd, stiffness, cap) >= f_lo:  # the arm wins down to lo
        return lo, _arm_force(lo, z_cmd, stiffness, cap)
    # Bisection on the contact count. Only the depths in (lo, hi] are still undecided:
    # those above hi are in contact at every z left, those at or below lo at none.
    deepest = cand.max()
    hi = deepest
    work = cand
    n_work, n_above = work.size, 0
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        n_mid = 0
        for m in range(n_work):
            n_mid += work[m] > mid
        if _arm_force(mid, z_cmd, stiffness, cap) >= _resist(
            n_above + n_mid, deepest, mid, cell_area, flow_stress, radius
        ):
            hi = mid
            n_above += n_mid
        else:
            lo = mid
        kept = 0
        for m in range(n_work):
            if lo < work[m] <= hi:
                work[kept] = work[m]
                kept += 1
        n_work = kept
    return hi, _arm_force(hi, z_cmd, stiffness, cap)


def balance(
    depth: FloatArray,
    z_cmd: float,
    arm: ArmSpring,
    flow_stress: float,
    cell_area: float,
    radius: float,
    z_floor: float = 0.0,
    tol: float = 1e-5,
) -> Balance:
    """Solve ``F_arm(z) = F_dough(z)`` for the pin-bottom height
    ``z >= max(z_cmd, z_floor, 0)`` (``z_floor``: how far the pin can have sunk yet).

    ``depth`` is ``h - g`` for the cells under the pin (any order, any shape).
    """
    flat = np.ascontiguousarray(depth, dtype=np.float64).ravel()
    lo = max(z_cmd, z_floor, 0.0)
    z, force = balance_above(
        flat[flat > lo],
        lo,
        z_cmd,
        arm.stiffness_n_per_m,
        arm.force_cap_n,
        flow_stress,
        cell_area,
        radius,
        tol,
    )
    return Balance(float(z), float(force))
