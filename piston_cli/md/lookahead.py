"""The look-ahead's prefetches (above LOOKAHEAD_N disks): the rows, cell heads and queue blocks
of the events expected next.
"""

from __future__ import annotations

from numba import njit

from piston_cli.md.intrinsics import prefetch, ux
from piston_cli.md.layout import CELL, CNT, ECNT, EPART, ETYPE, EV_CELL, EV_DISK, ND, NG, Q_NY, SIDE
from piston_cli.md.queue import (queue_fourth, queue_next_two, queue_prefetch_block,
                                 queue_prefetch_record, queue_prefetch_rescan, queue_runner_up,
                                 queue_top)


@njit(cache=True, inline="always", error_model="numpy")
def event_cell(i, G, Q):
    """The cell whose 3 x 3 neighbourhood disk i's next event will scan: its own cell, or for a
    cell crossing the cell it crosses into (whose strip of new cells the partial scan reads; the
    old cell, whose list the move walks, is in that neighbourhood too)."""
    c = G[ux(i * NG + CELL)]
    if G[ux(i * NG + ETYPE)] == EV_CELL:
        d = G[ux(i * NG + EPART)]
        ny = Q[ux(Q_NY + G[ux(i * NG + SIDE)])]
        c += (ny if d == 0 else -ny) if d < 2 else (1 if d == 2 else -1)
    return c


@njit(cache=True, inline="always", error_model="numpy")
def prefetch_heads(i, c, w, G, head, Q):
    """Request the cell-head lines of the (2 w + 1) x (2 w + 1) cells around cell c of disk i's
    side: both ends of each column's 2 w + 1 heads (int32; the 12 bytes for w = 1 straddle two
    lines in 2 of 16 alignments, hence both ends). w = 2 covers the neighbourhood of a partner
    in any adjacent cell too (see the look-ahead's second stage)."""
    s = G[ux(i * NG + SIDE)]
    ny = Q[ux(Q_NY + s)]
    last = head.shape[1] - 1
    for dc in range(-w, w + 1):
        prefetch(head[ux(s)], min(max(c + dc * ny - w, 0), last))
        prefetch(head[ux(s)], min(max(c + dc * ny + w, 0), last))


@njit(cache=True, inline="always", error_model="numpy")
def _prefetch_first_disks(i, c, D, G, head, Q):
    """Request the row of the first disk of each of the 9 cells around cell c of disk i's side
    (reads their heads)."""
    s = G[ux(i * NG + SIDE)]
    ny = Q[ux(Q_NY + s)]
    last = head.shape[1] - 1
    for dc in range(-1, 2):
        for dy in range(-1, 2):
            k = min(max(c + dc * ny + dy, 0), last)
            prefetch(D, max(head[ux(s), ux(k)], 0) * ND)


@njit(cache=True, inline="always", error_model="numpy")
def prefetch_next_event(nt, N, md):
    """The look-ahead's last stage for the event of particle nt: the first disks of the cells it
    will read and of its partner's cells, its partner's queue block (not for an event known to
    be stale; queue_prefetch_rescan) and its own queue block (with its superblock's block
    minima). The partner's cell heads came with nt's, one stage earlier (prefetch_heads with
    w = 2: the partner was found in a scan of nt's 3 x 3 cells; should either have crossed a
    cell since, a head read here may miss, which costs time only)."""
    D, G, et, head, Q = md.disk_rows, md.int_rows, md.event_time, md.cell_head, md.params_int
    hh, hb, bt = md.queue_heap, md.queue_record, md.queue_block_time
    if nt < N:
        _prefetch_first_disks(nt, event_cell(nt, G, Q), D, G, head, Q)
        if G[ux(nt * NG + ETYPE)] == EV_DISK:
            pj = G[ux(nt * NG + EPART)]
            if D[ux(pj * ND + CNT)] == G[ux(nt * NG + ECNT)]:
                _prefetch_first_disks(pj, G[ux(pj * NG + CELL)], D, G, head, Q)
                queue_prefetch_rescan(pj, et, hh, hb)
        queue_prefetch_block(nt, et, hh, bt)


@njit(cache=True, inline="always", error_model="numpy")
def prefetch_runner_up(N, md):
    """Without the look-ahead: request the rows of the particle whose event is likely next (the
    queue's runner-up), at the start of an event."""
    D, G, hh, hb = md.disk_rows, md.int_rows, md.queue_heap, md.queue_record
    nxt = queue_runner_up(hh, hb)
    prefetch(D, max(min(nxt, N - 1), 0) * ND)  # nxt = N is the piston: no D row
    prefetch(G, nxt * NG)


@njit(cache=True, inline="always", error_model="numpy")
def pipeline_early(guess, p1, p2, N, md):
    """The last stage for the next event as guessed at the end of the last one, issued before
    this event's queue updates so that its requests overlap their heap walks. Not when the
    guess is one of this event's disks p1, p2 (a mirror image, which the collision voids):
    pipeline_tail then runs the stage for the event the queue names."""
    if guess >= 0 and guess != p1 and guess != p2:
        prefetch_next_event(guess, N, md)


@njit(cache=True, inline="always", error_model="numpy")
def pipeline_tail(guess, p1, p2, N, md):
    """The look-ahead at the end of an event (large N, where every row comes from DRAM): a
    three-stage pipeline over the next three events, so that each request has a whole event's
    time to arrive. The third event's rows; the second's partner's rows and cell heads (for a
    collision the 5 x 5 cells around its own, which hold the partner's 3 x 3); the next event's
    first disks and queue blocks (prefetch_next_event, unless pipeline_early ran it for the
    right guess). The next three events are the queue's three earliest blocks, a collision's
    mirror image (the partner's own event for the same collision, which never comes) skipped;
    a wrong guess costs a wasted request, never a different result. Returns the next guess."""
    D, G, head, Q, hh, hb = (md.disk_rows, md.int_rows, md.cell_head, md.params_int,
                             md.queue_heap, md.queue_record)
    nt = queue_top(hh, hb)[0]
    r1, r2 = queue_next_two(hh, hb)
    if nt < N and G[ux(nt * NG + ETYPE)] == EV_DISK and G[ux(nt * NG + EPART)] == r1:
        r1 = r2
        r2 = queue_fourth(hh, hb)
    elif r1 < N and G[ux(r1 * NG + ETYPE)] == EV_DISK and G[ux(r1 * NG + EPART)] == r2:
        r2 = queue_fourth(hh, hb)
    prefetch(D, max(min(r2, N - 1), 0) * ND)  # r2 = N is the piston: no D row
    prefetch(G, r2 * NG)
    if r1 < N:
        w = 1
        if G[ux(r1 * NG + ETYPE)] == EV_DISK:
            pj = G[ux(r1 * NG + EPART)]
            prefetch(D, pj * ND)
            prefetch(G, pj * NG)
            queue_prefetch_record(pj, hh, hb)  # read by the next stage
            w = 2  # the 5 x 5 cells: the partner's first disks can be requested an event early
        prefetch_heads(r1, event_cell(r1, G, Q), w, G, head, Q)
    if nt != guess or nt == p1 or nt == p2:
        prefetch_next_event(nt, N, md)
    return r1
