"""Neighbour scans: a disk's earliest collision with the disks of a list of cells, scalar or four
at a time (simd.py), over its 3 x 3 cells or the strip newly adjacent after a crossing.
"""

from __future__ import annotations

from numba import njit

from piston_cli.md.intrinsics import ux
from piston_cli.md.layout import CNT, LNK, ND, RX, RY, TL, VX, VY
from piston_cli.md.rules import pair_time_below
from piston_cli.md.simd import pair_times4


@njit(cache=True, inline="always", error_model="numpy")
def scan_cell(i, j, t, x, y, u, w, sigma2, best, bj, D, DI):
    """Best collision of disk i (at (x, y) at time t) with the list of disks starting at j."""
    while j >= 0:
        # no test j != i: disk i itself (at its own time t) has dx = dy = 0, hence b = 0, and
        # pair_time_below never accepts b = 0; the test would cost a mispredicted branch per scan
        dtj = t - D[ux(j * ND + TL)]
        dx = x - (D[ux(j * ND + RX)] + D[ux(j * ND + VX)] * dtj)
        dy = y - (D[ux(j * ND + RY)] + D[ux(j * ND + VY)] * dtj)
        tt = pair_time_below(dx, dy, u - D[ux(j * ND + VX)], w - D[ux(j * ND + VY)], sigma2, best)
        if tt < best:
            best = tt
            bj = j
        j = DI[ux(j * ND + LNK)]
    return best, bj


#: candidates a full scan collects before it times them four at a time (pair_times4). Its
#: buffer (stack_i64(SCAN_BUF_SIZE) in the caller of predict, which passes it in) holds
#: SCAN_BUF + 4 (the padding of the last group), then what the last full scan collected: its
#: cell (BUF_CELL; -1: nothing reusable), side (BUF_SIDE) and count (BUF_N). stack_i64 needs a
#: literal, so the callers write 40: keep them equal to SCAN_BUF_SIZE
SCAN_BUF = 32
BUF_CELL, BUF_SIDE, BUF_N = SCAN_BUF + 4, SCAN_BUF + 5, SCAN_BUF + 6
SCAN_BUF_SIZE = 40
assert SCAN_BUF % 4 == 0 and BUF_N < SCAN_BUF_SIZE


@njit(cache=True, inline="always", error_model="numpy")
def scan_buf(buf, n, i, t, x, y, u, w, sigma2, best, bj, D):
    """Best collision of disk i (at (x, y) at time t) with the n disks of buf, four at a time
    (the last group padded with i itself, which never collides with itself)."""
    for q in range(n, n + 4):
        buf[ux(q)] = i
    for q in range(0, n, 4):
        tt, lane = pair_times4(D, buf, q, x, y, u, w, t, sigma2, best)
        if tt < best:
            best = tt
            bj = buf[ux(q + lane)]
    return best, bj


@njit(cache=True, inline="always", error_model="numpy")
def buf_cell(buf, n, j, i, t, x, y, u, w, sigma2, best, bj, D, DI):
    """Append the list of disks starting at j to buf (n used), timing the buffer against disk i
    whenever it fills up. Returns (n, best, bj). The first disk goes in without a branch on
    whether the cell is empty (a coin flip for the branch predictor: two thirds of a dilute
    gas's cells are empty): the branch is taken only for a second disk or a full buffer. (An
    empty cell reads disk 0's link, harmlessly: predict runs only for a disk, so there is one.)"""
    buf[ux(n)] = j
    n += 1 if j >= 0 else 0
    k = DI[ux(max(j, 0) * ND + LNK)]
    if (j >= 0 and k >= 0) or n == SCAN_BUF:  # (then j >= 0: n grew)
        # the rest of the list, with the one call site of the vector timing here (every call
        # site is a copy inlined into the loop: compile time)
        while True:
            if n == SCAN_BUF:
                best, bj = scan_buf(buf, n, i, t, x, y, u, w, sigma2, best, bj, D)
                n = 0
                buf[BUF_CELL] = -1  # the buffer no longer holds the whole neighbourhood
            if k < 0:
                break
            buf[ux(n)] = k
            n += 1
            k = DI[ux(k * ND + LNK)]
    return n, best, bj


@njit(cache=True, inline="always", error_model="numpy")
def _scan_cell_counted(i, j, t, x, y, u, w, sigma2, best, bj, bc, D, DI):
    """scan_cell that also returns the counter bc of the best candidate (kept if none of the
    list beats best)."""
    b2, j2 = scan_cell(i, j, t, x, y, u, w, sigma2, best, -1, D, DI)
    if j2 >= 0:
        return b2, j2, int(D[ux(j2 * ND + CNT)])
    return best, bj, bc


@njit(cache=True, inline="always", error_model="numpy")
def scan_strip(i, scan, cx, cy, nx, ny, side, t, x, y, u, w, sigma2, best, bj, bc, D, DI, head):
    """Scan the strip of cells newly adjacent to disk i's cell (cx, cy) after it crossed into it
    in direction scan (one column for a crossing along x, one row along y) against the best
    candidate so far (best, from t; partner bj with counter bc)."""
    if scan < 2:
        ix0 = cx + 1 if scan == 0 else cx - 1
        ix1 = ix0 + 1
        iy0 = cy - 1
        iy1 = cy + 2
    else:
        ix0 = cx - 1
        ix1 = cx + 2
        iy0 = cy + 1 if scan == 2 else cy - 1
        iy1 = iy0 + 1
    for ix in range(max(ix0, 0), min(ix1, nx)):
        for iy in range(max(iy0, 0), min(iy1, ny)):
            best, bj, bc = _scan_cell_counted(i, head[ux(side), ux(ix * ny + iy)], t, x, y, u, w,
                                              sigma2, best, bj, bc, D, DI)
    return best, bj, bc


@njit(cache=True, inline="always", error_model="numpy")
def scan_strip_sel(i, scan, cx, cy, nx, ny, side, t, x, y, u, w, sigma2, best, bj, bc, D, DI, head):
    """scan_strip with the three cells from arithmetic and selects, not branches on the
    direction (a coin flip for the branch predictor); the same cells in the same order. For the
    deferred crossings only: in the event loop's partial prediction at large N the branchy
    version overlaps the rows' cache misses better."""
    xm = scan < 2
    sgn = 1 - 2 * (scan & 1)
    ix0 = cx + sgn if xm else cx - 1
    iy0 = cy - 1 if xm else cy + sgn
    dxk = 0 if xm else 1
    dyk = 1 if xm else 0
    for k in range(3):
        ix = ix0 + k * dxk
        iy = iy0 + k * dyk
        if ix >= 0 and ix < nx and iy >= 0 and iy < ny:
            best, bj, bc = _scan_cell_counted(i, head[ux(side), ux(ix * ny + iy)], t, x, y, u, w,
                                              sigma2, best, bj, bc, D, DI)
    return best, bj, bc
