"""Checks of the MD invariants on recorded output (tests and diagnostics).

docs/theory.md P1-P3: no two disks of a chamber overlap, every disk lies on its own side of the
piston and inside the box, the piston lies inside the box, and kinetic + piston + dissipated energy
(+ F2 X with a pressure reservoir) stays at its initial value.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def max_overlap(pos, side, sigma):
    """Largest overlap sigma - |r_i - r_j| over same-side pairs (0 if none), brute force O(N^2)."""
    n = pos.shape[0]
    worst = 0.0
    for i in range(n):
        for j in range(i + 1, n):
            if side[i] != side[j]:
                continue
            dx = pos[i, 0] - pos[j, 0]
            dy = pos[i, 1] - pos[j, 1]
            d2 = dx * dx + dy * dy
            if d2 < sigma * sigma:
                ov = sigma - np.sqrt(d2)
                if ov > worst:
                    worst = ov
    return worst


def side_violation(pos, side, X, Lx, Ly, sigma):
    """Largest distance by which a disk centre lies outside its chamber's accessible region."""
    h = sigma / 2
    left = side == 0
    lo = np.where(left, h, X + h)
    hi = np.where(left, X - h, Lx - h)
    v = np.concatenate([
        lo - pos[:, 0], pos[:, 0] - hi, h - pos[:, 1], pos[:, 1] - (Ly - h), [0.0]
    ])
    return float(v.max())


def energy_drift(cfg, values) -> float:
    """max |E(t)/E(0) - 1| of the energy balance of a run's samples."""
    e = values["energy/kinetic"] + values["energy/piston"] + values["energy/dissipated"]
    if cfg.F2:
        e = e + cfg.F2 * values["piston/position"]
    return float(np.max(np.abs(e / e[0] - 1.0)))
