"""The deferred cell crossings of a tick, run together outside the event queue (run_tick), with
their pipeline of prefetches.
"""

from __future__ import annotations

from numba import njit

from piston_cli.md.buckets import BD, BK, BN, K_NONE, NB, bucket_try
from piston_cli.md.cells import crossing_time_inv, first_crossing, move_cell_sel
from piston_cli.md.disks import advance, disk_state
from piston_cli.md.intrinsics import prefetch, ux
from piston_cli.md.jit import NO_NRT, specialised
from piston_cli.md.layout import (CC, CELL, CP, CT, ECNT, EPART, ETYPE, EV_CELL, EV_DISK, INF,
                                  I_KCUR, I_KNEXT, I_NDEFER, ND, NG, P_DX, P_DY, P_SIGMA, P_TAU,
                                  Q_FIXED, Q_N, Q_NY, SIDE, S_T, S_TBUCKET)
from piston_cli.md.piston import piston_check, zone_column
from piston_cli.md.queue import queue_lower, queue_update
from piston_cli.md.scans import scan_strip_sel


#: the queue update as a function of its own (queue.py's is inlined, for the disks' events):
#: called from the deferred crossings (run_tick), which need it only now and then (inlined
#: there, it would triple run_tick's compile time), and for the piston's event in the event loop
queue_update_call = specialised(queue_update.py_func, "queue_update_call")


@njit(cache=True, inline="always", error_model="numpy")
def _prefetch_rows(i, D, G, bl):
    """Request disk i's float, int and bucket-link rows."""
    prefetch(D, i * ND)
    prefetch(G, i * NG)
    prefetch(bl, i * NB)


@njit(cache=True, inline="always", error_model="numpy")
def _crossing_strip(i, G, bl, head, Q):
    """Where disk i's deferred crossing reads cell heads: its side s, its old cell c (the unlink
    walks that list), the middle cell c3 of the strip newly adjacent beyond its new cell and the
    step between the strip's cells (1 along a column, ny along a row), and the last head index.
    For the prefetches only (an index at the grid's edge may name a cell of no use)."""
    s = G[ux(i * NG + SIDE)]
    ny = Q[ux(Q_NY + s)]
    c = G[ux(i * NG + CELL)]
    dirn = bl[ux(i * NB + BD)]
    step = (1 - 2 * (dirn & 1)) * (ny if dirn < 2 else 1)
    return s, c, c + 2 * step, 1 if dirn < 2 else ny, head.shape[1] - 1


@njit(cache=True, inline="always", error_model="numpy")
def _prefetch_crossing(i, G, bl, head, Q):
    """Request the cell-head lines that disk i's deferred crossing will read: its old cell's and
    the strip's (a column's three heads are contiguous: both ends; a row's are ny apart)."""
    s, c, c3, off, last = _crossing_strip(i, G, bl, head, Q)
    hs = head[ux(s)]
    prefetch(hs, c)
    prefetch(hs, min(max(c3 - off, 0), last))
    prefetch(hs, min(max(c3 + off, 0), last))
    if off != 1:
        prefetch(hs, min(max(c3, 0), last))


@njit(cache=True, inline="always", error_model="numpy")
def _prefetch_crossing_disks(i, D, G, bl, head, Q):
    """Request the rows of the first disks of the strip's cells of disk i's crossing (their
    heads requested before, _prefetch_crossing)."""
    s, c, c3, off, last = _crossing_strip(i, G, bl, head, Q)
    for k in range(-1, 2):
        prefetch(D, max(head[ux(s), ux(min(max(c3 + k * off, 0), last))], 0) * ND)


@njit(**NO_NRT)
def run_tick(md):
    """Run the deferred crossings of the next non-empty tick (I_KNEXT, at time S_TBUCKET) and
    find the next non-empty tick. Called by the event loop when no event comes before the tick;
    a function of its own (one call per tick, ~1e3 crossings in the dilute benchmark), so that
    the crossings' loop is compiled and register-allocated apart from the event loop."""
    D, DI, G, GF = md.disk_rows, md.disk_rows_i64, md.int_rows, md.int_rows_f64
    et, head, bl, bh = md.event_time, md.cell_head, md.bucket_link, md.bucket_head
    hh, hb, bt = md.queue_heap, md.queue_record, md.queue_block_time
    P, Q, S, I = md.params_float, md.params_int, md.state_float, md.state_int
    k = I[I_KNEXT]
    if k == K_NONE:  # no tick pending (the loop never calls then: S_TBUCKET is inf)
        return
    tp = S[S_TBUCKET]
    S[S_T] = tp
    mask = bh.shape[0] - 1
    i = bh[ux(k & mask)]
    bh[ux(k & mask)] = -1
    I[I_KCUR] = k + 1
    I[I_KNEXT] = K_NONE
    S[S_TBUCKET] = INF
    # A three-stage pipeline of requests over the bucket's list, whose disks lie anywhere in the
    # box (at large N every row is a miss): while one disk crosses, the rows and bucket links of
    # the disk three ahead, the cell heads of the one two ahead (its rows requested one disk
    # ago) and the first disks of the next one's strip (its heads requested one disk ago) are on
    # their way. Reading the list ahead is safe: crossing disk i changes no bucket link of the
    # disks still ahead in this list. It goes to a later tick's bucket (possibly this ring slot
    # again, tick k + B, which now starts empty: this list was detached above), and the only
    # other link it writes is the back link of that bucket's first disk, never one of the disks
    # still ahead.
    nxt = bl[ux(i * NB + BN)] if i >= 0 else -1
    nxt2 = bl[ux(nxt * NB + BN)] if nxt >= 0 else -1
    if nxt2 >= 0:
        _prefetch_rows(nxt2, D, G, bl)
    if nxt >= 0:
        _prefetch_rows(nxt, D, G, bl)
        _prefetch_crossing(nxt, G, bl, head, Q)
    if i >= 0:
        _prefetch_crossing(i, G, bl, head, Q)
    while i >= 0:
        nxt3 = bl[ux(nxt2 * NB + BN)] if nxt2 >= 0 else -1
        if nxt3 >= 0:
            _prefetch_rows(nxt3, D, G, bl)
        if nxt2 >= 0:
            _prefetch_crossing(nxt2, G, bl, head, Q)
        if nxt >= 0:
            _prefetch_crossing_disks(nxt, D, G, bl, head, Q)
        # ---- disk i's deferred crossing at the tick time tp (it is past its cell's edge and
        #      within the tolerance; unlinked from its bucket above): move it to its new cell,
        #      scan the newly adjacent cells, and change its event (and the queue) only if that
        #      found an earlier collision or if its next crossing cannot be deferred too. Written
        #      here, not as an inlined helper: numba's inliner deep-copies a helper's IR, which
        #      would add a second or two to run_tick's compile.
        advance(i, tp, D)
        dirn = bl[ux(i * NB + BD)]
        bl[ux(i * NB + BK)] = -1
        move_cell_sel(i, dirn, DI, G, head, Q, I)
        I[I_NDEFER] += 1
        # The cached candidate is not checked for staleness (unlike predict's partial scan): if its
        # partner changed, the disk's event (no later than the cached time: a crossing is never the
        # event of a disk in a bucket) turns out stale when it comes and re-predicts it from
        # scratch; every other pair of its old neighbourhood collides no earlier than the cached
        # time, or is in the event of the other disk, which re-predicted since. So the strip is
        # scanned against the cached time either way, and the partner's row is not read here.
        #   The strip is scanned against the disk's event too, when that comes first (a wall):
        # a candidate later than the event needs no record, since the event, or any other one
        # of the disk before it, re-predicts the disk from scratch. (The disk is in a bucket, so
        # its event is not a crossing, the one event that keeps the cache; a crossing made an
        # event below comes before the old event, and its partial prediction finds the old wall
        # or cached collision again.) Fewer candidates reach the square root and fewer caches
        # are rewritten. The trajectories are those of exact arithmetic, not always in the last
        # bits: an exact crossing may find an older cache stale and scan in full.
        side, nx, ny, wx, wy, x, y, u, w, cx, cy = disk_state(i, D, G, P, Q)
        sigma = P[P_SIGMA]
        te0 = et[ux(i)]
        bound = min(GF[ux(i * NG + CT)] - tp if G[ux(i * NG + CP)] >= 0 else INF, te0 - tp)
        best, bj2, bc = scan_strip_sel(i, dirn, cx, cy, nx, ny, side, tp, x, y, u, w, sigma * sigma,
                                    bound, -1, 0, D, DI, head)
        changed = False
        if bj2 >= 0:
            GF[ux(i * NG + CT)] = tp + best
            G[ux(i * NG + CP)] = bj2
            G[ux(i * NG + CC)] = bc
            if tp + best < te0:
                et[ux(i)] = tp + best
                G[ux(i * NG + ETYPE)] = EV_DISK
                G[ux(i * NG + EPART)] = bj2
                G[ux(i * NG + ECNT)] = bc
                changed = True
        # the next crossing, against the disk's event (a collision or a wall: never a crossing)
        # (times by reciprocals: a crossing time off by a rounding error changes nothing here)
        iu = 1.0 / u
        iw = 1.0 / w
        tcx = crossing_time_inv(cx, nx, wx, x, u, iu)
        tcy = crossing_time_inv(cy, ny, wy, y, w, iw)
        tc, dirc = first_crossing(tcx, tcy, et[ux(i)] - tp, u > 0.0, w > 0.0)
        tl = min(tcx + P[ux(P_DX + side)] * abs(iu), tcy + P[ux(P_DY + side)] * abs(iw))
        if tc < INF and not bucket_try(i, tp, tc, dirc, tl, bl, bh, P, S, I):
            et[ux(i)] = tp + tc
            G[ux(i * NG + ETYPE)] = EV_CELL
            G[ux(i * NG + EPART)] = dirc
            changed = True
        # the event changes for about one crossing in eight, almost always to an earlier time:
        # the queue's inlined decrease serves that case, its whole update (a call) the rest
        # (a crossing time rounded past the old event)
        if changed:
            if et[ux(i)] <= te0:
                queue_lower(i, et, hh, hb, bt)
            else:
                queue_update_call(i, et, hh, hb, bt)
        # the moving piston learns of a disk that entered its zone; the zone test is done here, so
        # that the call is made only for the few disks in the zone's columns
        if Q[Q_FIXED] == 0 and zone_column(cx, side, I):
            if piston_check(i, tp, md):
                queue_update_call(Q[Q_N], et, hh, hb, bt)
        i = nxt
        nxt = nxt2
        nxt2 = nxt3
    # the first non-empty tick from here: a crossing run now may have filled a later one (and
    # set I_KNEXT to it), but one filled before may come first
    for kk in range(I[I_KCUR], min(I[I_KCUR] + bh.shape[0], I[I_KNEXT])):
        if bh[ux(kk & mask)] >= 0:
            I[I_KNEXT] = kk
            S[S_TBUCKET] = kk * P[P_TAU]
            break
