"""Cell lists (one grid per chamber) and a disk's cell crossings: the cells' geometry, insertion
and removal, the move to a neighbouring cell, the crossing times, and the renumbering of the
disks in cell order at a sync point.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from piston_cli.md.intrinsics import ux
from piston_cli.md.layout import (CELL, EPART, INF, I_NCROSS, LNK, ND, NG, P_INVNY, P_WX, P_WY, Q_N,
                                  Q_NX, Q_NY, RX, RY, SIDE)


# Each chamber (side s) has its own grid over the whole box, sized to that chamber's density:
# nx = Q[Q_NX + s], ny = Q[Q_NY + s] cells of P[P_WX + s] x P[P_WY + s], x-major (c = cx*ny + cy,
# so a column is a contiguous range), singly linked lists head[s, c] -> D[i, LNK] -> ... (-1
# ends; a cell holds ~1 disk, so removal walks to the predecessor). A scan only meets disks of
# its own side.
@njit(cache=True, inline="always", error_model="numpy")
def cell_index(x, y, s, P, Q):
    nx = Q[Q_NX + s]
    ny = Q[Q_NY + s]
    cx = int(math.floor(x / P[P_WX + s]))
    cy = int(math.floor(y / P[P_WY + s]))
    cx = min(max(cx, 0), nx - 1)
    cy = min(max(cy, 0), ny - 1)
    return cx * ny + cy


@njit(cache=True, inline="always", error_model="numpy")
def cell_insert(i, c, DI, G, head):
    s = G[ux(i * NG + SIDE)]
    DI[ux(i * ND + LNK)] = head[ux(s), ux(c)]
    head[ux(s), ux(c)] = i
    G[ux(i * NG + CELL)] = c


@njit(cache=True, inline="always", error_model="numpy")
def cell_remove(i, DI, G, head):
    # singly linked: walk the (short, ~1 disk) list to i's predecessor
    s = G[ux(i * NG + SIDE)]
    c = G[ux(i * NG + CELL)]
    j = head[ux(s), ux(c)]
    n = DI[ux(i * ND + LNK)]
    if j == i:
        head[ux(s), ux(c)] = n
        return
    while j >= 0:
        k = DI[ux(j * ND + LNK)]
        if k == i:
            DI[ux(j * ND + LNK)] = n
            return
        j = k


@njit(cache=True, inline="always", error_model="numpy")
def cell_column(c, side, P):
    """c // ny for a cell c >= 0 of side s's grid, by a multiply: (c + 1/2) / ny lies at least
    1 / (2 ny) from an integer, which the product's rounding error (below nx 2**-52) cannot
    reach, so the truncation is exact. (An integer division is ~15 cycles on the crossings'
    critical path: the cell's column decides which heads they read.)"""
    return int((c + 0.5) * P[ux(P_INVNY + side)])


@njit(cache=True, inline="always", error_model="numpy")
def first_crossing(tcx, tcy, tb, up, vp):
    """The disk's first cell crossing if it comes before tb, given the crossing times along x and
    y and the signs of the velocity: (time, clamped to >= 0, direction 0..3), else (inf, 0).
    The same comparisons as two events in a row would make (x first on a tie)."""
    tc = INF
    dirc = 0
    if tcx < tb:
        tc = max(tcx, 0.0)
        tb = tc
        dirc = 0 if up else 1
    if tcy < tb:
        tc = max(tcy, 0.0)
        dirc = 2 if vp else 3
    return tc, dirc


@njit(cache=True, inline="always", error_model="numpy")
def crossing_time(k, n, width, pos, vel):
    """Time until a disk at pos, moving at vel along one axis of its grid, leaves cell k of n
    cells of this width (inf at the grid's edge, which is a wall, or if vel = 0). Selects, no
    branches on the sign of vel (a coin flip for the branch predictor)."""
    up = vel > 0.0
    tt = ((k + 1 if up else k) * width - pos) / vel
    ok = (k < n - 1) if up else (k > 0)
    return tt if (ok and vel != 0.0) else INF


@njit(cache=True, inline="always", error_model="numpy")
def crossing_time_inv(k, n, width, pos, vel, ivel):
    """crossing_time with a multiply by ivel = 1 / vel instead of the division."""
    up = vel > 0.0
    tt = ((k + 1 if up else k) * width - pos) * ivel
    ok = (k < n - 1) if up else (k > 0)
    return tt if (ok and vel != 0.0) else INF


@njit(cache=True, error_model="numpy")
def sort_by_cell(md, perm):
    """Renumber the disks in cell order (side, then x-major cell) so that the disks a neighbour
    scan visits are close in memory. A stable counting sort, run at sync points only (so the
    numbering is a function of the synchronised state); perm[k] is the original index (the
    writer's order) of the disk now at k. Allocates (outside the event loop)."""
    D, G, P, Q = md.disk_rows, md.int_rows, md.params_float, md.params_int
    N = Q[Q_N]
    n0 = Q[Q_NX] * Q[Q_NY]
    n1 = Q[Q_NX + 1] * Q[Q_NY + 1]
    start = np.zeros(n0 + n1 + 1, np.int64)
    key = np.empty(N, np.int64)
    for i in range(N):
        s = G[i * NG + SIDE]
        k = cell_index(D[i * ND + RX], D[i * ND + RY], s, P, Q) + (n0 if s == 1 else 0)
        key[i] = k
        start[k + 1] += 1
    for k in range(n0 + n1):
        start[k + 1] += start[k]
    order = np.empty(N, np.int64)
    for i in range(N):
        k = key[i]
        order[start[k]] = i
        start[k] += 1
    D2 = D.copy()
    side = np.empty(N, np.int64)
    for i in range(N):
        side[i] = G[i * NG + SIDE]
    perm2 = perm.copy()
    for k in range(N):
        i = order[k]
        for c in range(ND):
            D[k * ND + c] = D2[i * ND + c]
        G[k * NG + SIDE] = side[i]
        perm[k] = perm2[i]


@njit(cache=True, inline="always", error_model="numpy")
def cross_cell(i, md):
    """Disk i crosses into the neighbouring cell in direction G[i * NG + EPART] (its event's);
    returns it."""
    DI, G, head, Q, I = md.disk_rows_i64, md.int_rows, md.cell_head, md.params_int, md.state_int
    dirn = G[ux(i * NG + EPART)]
    _move_cell(i, dirn, DI, G, head, Q, I)
    return dirn


@njit(cache=True, inline="always", error_model="numpy")
def _move_cell(i, dirn, DI, G, head, Q, I):
    """Move disk i to the neighbouring cell in direction dirn (0: +x, 1: -x, 2: +y, 3: -y)."""
    I[I_NCROSS] += 1
    c = G[ux(i * NG + CELL)]
    ny = Q[ux(Q_NY + G[ux(i * NG + SIDE)])]
    if dirn == 0:
        c2 = c + ny
    elif dirn == 1:
        c2 = c - ny
    elif dirn == 2:
        c2 = c + 1
    else:
        c2 = c - 1
    cell_remove(i, DI, G, head)
    cell_insert(i, c2, DI, G, head)


@njit(cache=True, inline="always", error_model="numpy")
def move_cell_sel(i, dirn, DI, G, head, Q, I):
    """_move_cell without a branch on the direction (the deferred crossings' version, see
    scan_strip_sel)."""
    I[I_NCROSS] += 1
    c = G[ux(i * NG + CELL)]
    ny = Q[ux(Q_NY + G[ux(i * NG + SIDE)])]
    c2 = c + (1 - 2 * (dirn & 1)) * (ny if dirn < 2 else 1)
    cell_remove(i, DI, G, head)
    cell_insert(i, c2, DI, G, head)
