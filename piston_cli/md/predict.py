"""A disk's next event: its earliest collision with a disk, a wall or the fixed piston, or its
next cell crossing (exact, or deferred to a tick).
"""

from __future__ import annotations

from numba import njit

from piston_cli.md.buckets import defer_schedule
from piston_cli.md.cells import crossing_time, first_crossing
from piston_cli.md.disks import disk_state
from piston_cli.md.intrinsics import ux
from piston_cli.md.jit import specialised
from piston_cli.md.layout import (CC, CELL, CNT, CP, CT, ECNT, EPART, ETYPE, EV_CELL, EV_DISK,
                                  EV_FPISTON, EV_NONE, EV_WALLX, EV_WALLY, INF, ND, NG, P_DX, P_LX,
                                  P_LY, P_SIGMA, Q_FIXED, S_X)
from piston_cli.md.scans import BUF_CELL, BUF_N, BUF_SIDE, buf_cell, scan_buf, scan_strip


@njit(cache=True, inline="always", error_model="numpy")
def predict(i, t, scan, buf, md):
    """New event of disk i, which is at time t (D[i * ND + TL] == t): its event time et[i] and
    the event columns of its int row (ETYPE, EPART, ECNT), and its cached best collision.

    scan = -1: full prediction (all 9 neighbour cells); scan = 0..3: the disk just crossed into
    its cell in direction scan, only the newly adjacent cells are scanned and the cached best
    collision (GF[i * NG + CT], G[i * NG + CP], G[i * NG + CC]) is kept.

    buf: the full scan's buffer (SCAN_BUF_SIZE). If its BUF_CELL and BUF_SIDE name disk i's cell,
    it still holds that cell's 9 lists as the last full scan collected them, and the walk is
    skipped: the caller sets BUF_CELL = -1 whenever a cell list may have changed since (the
    event loop: before each event's predictions; a prediction changes no list). The same
    candidates in the same order, so the same result.
    """
    D, DI, G, GF = md.disk_rows, md.disk_rows_i64, md.int_rows, md.int_rows_f64
    et, head, bl, bh = md.event_time, md.cell_head, md.bucket_link, md.bucket_head
    P, Q, S, I = md.params_float, md.params_int, md.state_float, md.state_int
    sigma = P[P_SIGMA]
    h = 0.5 * sigma
    sigma2 = sigma * sigma
    side, nx, ny, wx, wy, x, y, u, w, cx, cy = disk_state(i, D, G, P, Q)

    # ---- disk-disk candidates
    if scan >= 0:
        # the cached best candidate stands for the whole old neighbourhood only while its partner
        # is unchanged; otherwise the runner-up candidates are unknown: scan everything
        bj = G[ux(i * NG + CP)]
        if bj < 0 or D[ux(bj * ND + CNT)] != G[ux(i * NG + CC)]:
            if not (bj < 0 and GF[ux(i * NG + CT)] == INF):
                scan = -1
    if scan < 0:
        best = INF
        bj = -1
        # (no request of the cells' first disks before the walk: with the walk apart from the
        # timing, it costs more than it hides)
        c = G[ux(i * NG + CELL)]
        if buf[BUF_CELL] == c and buf[BUF_SIDE] == side:
            # the other disk of a collision in the same cell (dilute: 2 in 3 collisions)
            n = buf[BUF_N]
        else:
            buf[BUF_CELL] = c
            buf[BUF_SIDE] = side
            n = 0
            for ix in range(max(cx - 1, 0), min(cx + 2, nx)):
                for iy in range(max(cy - 1, 0), min(cy + 2, ny)):
                    n, best, bj = buf_cell(buf, n, head[ux(side), ux(ix * ny + iy)], i, t, x, y,
                                            u, w, sigma2, best, bj, D, DI)
            buf[BUF_N] = n
        best, bj = scan_buf(buf, n, i, t, x, y, u, w, sigma2, best, bj, D)
        bt = t + best
        bc = int(D[ux(bj * ND + CNT)]) if bj >= 0 else 0
    else:
        bj = G[ux(i * NG + CP)]
        bc = G[ux(i * NG + CC)]
        best = GF[ux(i * NG + CT)] - t if bj >= 0 else INF
        best, bj, bc = scan_strip(i, scan, cx, cy, nx, ny, side, t, x, y, u, w, sigma2, best,
                                   bj, bc, D, DI, head)
        bt = t + best
    if bj >= 0:
        GF[ux(i * NG + CT)] = bt
        G[ux(i * NG + CP)] = bj
        G[ux(i * NG + CC)] = bc
    else:
        GF[ux(i * NG + CT)] = INF
        G[ux(i * NG + CP)] = -1
        bt = INF
    tbest = bt - t
    typ = EV_DISK if bj >= 0 else EV_NONE
    part = bj

    # ---- walls (and the fixed piston) and cell crossings. Written with selects instead of
    #      branches on the signs of u and w and on the side: those are coin flips for the branch
    #      predictor (the same formulas as branches, so the same bits).
    fixed = Q[Q_FIXED] != 0
    X = S[S_X]
    # the side's x range for the disk's centre and the event type at each end
    xlo = h if side == 0 else (X + h if fixed else -INF)
    xhi = (X - h if fixed else INF) if side == 0 else P[P_LX] - h
    tylo = EV_WALLX if side == 0 else EV_FPISTON
    tyhi = EV_FPISTON if side == 0 else EV_WALLX
    up = u > 0.0
    tt = ((xhi if up else xlo) - x) / u
    tt = tt if u != 0.0 else INF
    if tt < tbest:
        tbest = max(tt, 0.0)
        typ = tyhi if up else tylo
    vp = w > 0.0
    tt = ((P[P_LY] - h if vp else h) - y) / w
    tt = tt if w != 0.0 else INF
    if tt < tbest:
        tbest = max(tt, 0.0)
        typ = EV_WALLY
    # ---- cell crossings
    tcx = crossing_time(cx, nx, wx, x, u)
    tcy = crossing_time(cy, ny, wy, y, w)
    tc, dirc = first_crossing(tcx, tcy, tbest, up, vp)
    if P[ux(P_DX + side)] > 0.0:
        # deferred crossings on this side: the old one is void, the new one may go to a tick
        # before the disk is more than the tolerance outside its cell on either axis
        if defer_schedule(i, t, tc, dirc, tcx, tcy, u, w, side, bl, bh, P, S, I):
            tc = INF
    if tc < INF:
        tbest = tc
        typ = EV_CELL
        part = dirc

    if typ == EV_DISK:
        et[ux(i)] = bt
        G[ux(i * NG + EPART)] = bj
        G[ux(i * NG + ECNT)] = bc
    else:
        et[ux(i)] = t + tbest if typ != EV_NONE else INF
        G[ux(i * NG + EPART)] = part
    G[ux(i * NG + ETYPE)] = typ


#: predict as a function of its own for rebuild (N calls per sync, the call costs nothing
#: there): inlined, it would be a second copy of the whole prediction to compile. Copies
#: under names of their own (specialised) get cache files of their own.
predict_call = specialised(predict.py_func, "predict_call")
