"""A disk's row: free flight to a time, its state for a prediction, its kinetic energy, and the
events between disks and with the box's walls (the collision rules are rules.py's).
"""

from __future__ import annotations

import math

from numba import njit

from piston_cli.md.cells import cell_column
from piston_cli.md.intrinsics import ux
from piston_cli.md.layout import (CELL, CNT, EV_WALLX, EV_WALLY, I_COLL, I_TC, I_WCOLL, ND, NG,
                                  P_ALPHA, P_M, P_TC, P_WX, P_WY, Q_NX, Q_NY, RX, RY, SIDE, S_EDISS,
                                  S_KE1, S_KE2, TL, TLAST, VX, VY)
from piston_cli.md.rules import disk_disk, disk_disk_loss


@njit(cache=True, inline="always", error_model="numpy")
def advance(i, t, D):
    dt = t - D[ux(i * ND + TL)]
    D[ux(i * ND + RX)] += D[ux(i * ND + VX)] * dt
    D[ux(i * ND + RY)] += D[ux(i * ND + VY)] * dt
    D[ux(i * ND + TL)] = t


@njit(cache=True, inline="always", error_model="numpy")
def disk_state(i, D, G, P, Q):
    """Disk i's side, its grid (nx, ny cells of wx x wy), position, velocity and cell (column,
    row): what a prediction starts from."""
    side = G[ux(i * NG + SIDE)]
    ny = Q[ux(Q_NY + side)]
    c = G[ux(i * NG + CELL)]
    cx = cell_column(c, side, P)
    return (side, Q[ux(Q_NX + side)], ny, P[ux(P_WX + side)], P[ux(P_WY + side)],
            D[ux(i * ND + RX)], D[ux(i * ND + RY)], D[ux(i * ND + VX)], D[ux(i * ND + VY)], cx,
            c - cx * ny)


@njit(cache=True, inline="always", error_model="numpy")
def kinetic_energy(i, D, m):
    u = D[ux(i * ND + VX)]
    w = D[ux(i * ND + VY)]
    return 0.5 * m * (u * u + w * w)


@njit(cache=True, inline="always", error_model="numpy")
def add_kinetic_energy(i, de, G, S):
    if G[ux(i * NG + SIDE)] == 0:
        S[S_KE1] += de
    else:
        S[S_KE2] += de


@njit(cache=True, inline="always", error_model="numpy")
def collide_disks(i, j, t, md):
    """Disk-disk collision of i and j, both at time t (TC model: elastic if either collided less
    than tc ago)."""
    D, G, P, S, I = md.disk_rows, md.int_rows, md.params_float, md.state_float, md.state_int
    m = P[P_M]
    dx = D[ux(i * ND + RX)] - D[ux(j * ND + RX)]
    dy = D[ux(i * ND + RY)] - D[ux(j * ND + RY)]
    r = math.sqrt(dx * dx + dy * dy)
    nx = dx / r
    ny = dy / r
    tc = P[P_TC]
    elastic = (t - D[ux(i * ND + TLAST)] < tc) or (t - D[ux(j * ND + TLAST)] < tc)
    alpha = 1.0 if elastic else P[P_ALPHA]
    ei = kinetic_energy(i, D, m)
    ej = kinetic_energy(j, D, m)
    a, b, c, d, gn = disk_disk(D[ux(i * ND + VX)], D[ux(i * ND + VY)], D[ux(j * ND + VX)],
                               D[ux(j * ND + VY)], nx, ny, alpha)
    D[ux(i * ND + VX)] = a
    D[ux(i * ND + VY)] = b
    D[ux(j * ND + VX)] = c
    D[ux(j * ND + VY)] = d
    add_kinetic_energy(i, kinetic_energy(i, D, m) - ei, G, S)
    add_kinetic_energy(j, kinetic_energy(j, D, m) - ej, G, S)
    if elastic:
        if P[P_ALPHA] < 1.0:
            I[I_TC] += 1
    else:
        S[S_EDISS] += disk_disk_loss(gn, alpha, m)
    I[I_COLL] += 1
    D[ux(i * ND + CNT)] += 1.0
    D[ux(j * ND + CNT)] += 1.0
    D[ux(i * ND + TLAST)] = t
    D[ux(j * ND + TLAST)] = t


@njit(cache=True, inline="always", error_model="numpy")
def hit_wall(i, typ, t, md):
    """Disk i hits a box wall (EV_WALLX, EV_WALLY) at time t."""
    D, I = md.disk_rows, md.state_int
    if typ == EV_WALLX:
        D[ux(i * ND + VX)] = -D[ux(i * ND + VX)]
        I[I_WCOLL] += 1
    elif typ == EV_WALLY:
        D[ux(i * ND + VY)] = -D[ux(i * ND + VY)]
        I[I_WCOLL] += 1
    D[ux(i * ND + CNT)] += 1.0
    D[ux(i * ND + TLAST)] = t
