"""The event loop: run events until a block boundary (samples, snapshots, sync, budgets, stops).

``run_block`` repeats the textbook step: pop the next event (queue_top), dispatch it (its own
update), re-predict the particles it changed (predict, then the queue). The block boundaries are
checked before it, the stops that can come at any event after it; the look-ahead's prefetches
(large N, lookahead.py) sit between the steps. The steps are written inline, not as inlined
helpers: numba re-runs its front end on every inlined copy, and as helpers they made the cold
compile a third longer.
"""

from __future__ import annotations

from numba import njit

from piston_cli.md.cells import cross_cell
from piston_cli.md.crossings import queue_update_call, run_tick
from piston_cli.md.disks import advance, collide_disks, hit_wall
from piston_cli.md.intrinsics import stack_i64, ux
from piston_cli.md.jit import specialised
from piston_cli.md.layout import (CNT, ECNT, EPART, ETYPE, EV_CELL, EV_DISK, EV_FPISTON, INF,
                                  I_EVENTS, I_ISAMPLE, I_ISNAP, I_NBUF, I_NSTALE, I_STALL_N0,
                                  I_SYNC_N0, ND, NG, P_STALL_DT, P_STALL_REL, P_TRATIO, P_WALL_DIST,
                                  Q_FIXED, Q_MAX_EVENTS, Q_N, Q_STALL_EVENTS, Q_SYNC_EVENTS,
                                  ST_BUDGET, ST_BUFFER, ST_END, ST_MAX_EVENTS, ST_SNAPSHOT,
                                  ST_STALL, ST_SYNC, S_STALL_T0, S_T, S_TBASE, S_TBUCKET, S_TSTOP,
                                  TRATIO_CHECK_EVENTS)
from piston_cli.md.lookahead import pipeline_early, pipeline_tail, prefetch_runner_up
from piston_cli.md.piston import hit_fixed_piston, in_zone, piston_check, piston_event, piston_full
from piston_cli.md.predict import predict
from piston_cli.md.queue import queue_top, queue_update
from piston_cli.md.samples import record_sample, stop_check
from piston_cli.md.scans import BUF_CELL


@njit(cache=True, inline="always", error_model="numpy")
def _time_limit(times, snaps, tbase, I):
    """The earliest time (from tbase) at which the loop head records a sample or returns for a
    snapshot, -inf when every sample is done (the loop then ends)."""
    if I[I_ISAMPLE] >= times.shape[0]:
        return -INF
    tl = times[ux(I[I_ISAMPLE])] - tbase
    if I[I_ISNAP] < snaps.shape[0]:
        tl = min(tl, snaps[ux(I[I_ISNAP])] - tbase)
    return tl


#: compile-time constant of run_block (numba freezes module globals): False in run_block, True in
#: its copy run_block_lookahead (see specialised)
LOOKAHEAD = False


def _run_block(md, times, snaps, budget):
    """Run events until a block boundary; return a status code (ST_*).

    md: the run's arrays (layout.MdArrays); times: absolute sample times (all of them; the next
    is times[I_ISAMPLE]); snaps: absolute snapshot times (next snaps[I_ISNAP]); budget: at most
    this many events in this call. Samples go to md's sample buffer (I_NBUF rows used).

    Each event is processed in two steps: its own update (collision, reflection, cell change)
    names at most two disks to re-predict and whether the piston's event must be recomputed;
    then one common tail re-predicts them (one call site per helper keeps the inlined loop
    small).

    run_block_lookahead, the same loop with LOOKAHEAD = True (the engine's choice above
    LOOKAHEAD_N disks, Q_LOOKAHEAD), adds a three-stage pipeline of prefetches over the next
    three events; with the flag a compile-time constant, the small-N loop carries none of it.
    """
    D, G, et = md.disk_rows, md.int_rows, md.event_time
    hh, hb, bt = md.queue_heap, md.queue_record, md.queue_block_time
    P, Q, S, I = md.params_float, md.params_int, md.state_float, md.state_int
    N = Q[Q_N]
    ntimes = times.shape[0]
    nsnap = snaps.shape[0]
    nbufmax = md.sample_time.shape[0]
    max_events = Q[Q_MAX_EVENTS]
    sync_events = Q[Q_SYNC_EVENTS]
    stall_events = Q[Q_STALL_EVENTS]
    fixed = Q[Q_FIXED] != 0
    lookahead = LOOKAHEAD
    buf = stack_i64(40)  # the full scans' buffer (SCAN_BUF_SIZE), see predict
    n_done = 0
    guess = -1  # look-ahead: the event after this one, as guessed at the end of the last one
    tbase = S[S_TBASE]  # moved only at sync points, outside this call
    # the loop head's checks (samples, snapshots, sync, event budgets, ticks) run only when one
    # of them can fire: when the next event reaches tlim (the next sample or snapshot time) or
    # the next tick, or the events of this call reach nlim (sync, max_events, budget). The same
    # checks in the same order as on every event, so the same results; one compare of each
    # kind per event instead of ten loads and compares.
    tlim = _time_limit(times, snaps, tbase, I)
    nlim = budget
    nlim = min(nlim, sync_events - (I[I_EVENTS] - I[I_SYNC_N0]))
    if max_events >= 0:
        nlim = min(nlim, max_events - I[I_EVENTS])
    while True:
        # ---- pop the next event (the queue keeps it until its particle is re-predicted)
        top, te = queue_top(hh, hb)
        if te >= tlim or n_done >= nlim or te >= S[S_TBUCKET]:
            if I[I_ISNAP] < nsnap:
                tsn = snaps[ux(I[I_ISNAP])] - tbase
                if tsn <= te and (I[I_ISAMPLE] >= ntimes or tsn <= times[ux(I[I_ISAMPLE])] - tbase):
                    return ST_SNAPSHOT
            if I[I_ISAMPLE] < ntimes:
                ts = times[ux(I[I_ISAMPLE])] - tbase
                if ts <= te:
                    if I[I_NBUF] >= nbufmax:
                        return ST_BUFFER
                    record_sample(times[ux(I[I_ISAMPLE])], md)
                    I[I_ISAMPLE] += 1
                    if I[I_ISAMPLE] >= ntimes:
                        return ST_END
                    st = stop_check(md)
                    if st >= 0:
                        S[S_TSTOP] = tbase + S[S_T]
                        return st
                    tlim = _time_limit(times, snaps, tbase, I)
                    continue
            else:
                return ST_END
            if I[I_EVENTS] - I[I_SYNC_N0] >= sync_events:
                return ST_SYNC
            if max_events >= 0 and I[I_EVENTS] >= max_events:
                S[S_TSTOP] = tbase + S[S_T]
                return ST_MAX_EVENTS
            if n_done >= budget:
                return ST_BUDGET
            # ---- deferred cell crossings due before the next event: run the tick's whole bucket
            if te >= S[S_TBUCKET]:
                run_tick(md)
                continue

        # ---- dispatch it: its own update (first request the rows of the likely next event's
        #      particle; with the look-ahead they were requested two events ago, see the tail)
        if not lookahead:
            prefetch_runner_up(N, md)
        S[S_T] = te
        p1 = -1  # disks to re-predict
        p2 = -1
        scan1 = -1  # cell-crossing direction of p1 (partial scan) or -1
        rescan_piston = False
        piston_moved = False  # the piston's event time changed: restore the queue for it
        if top == N:
            rescan_piston = True
            p1 = piston_event(te, md)
        else:
            i = top
            typ = G[ux(i * NG + ETYPE)]
            advance(i, te, D)
            p1 = i
            if typ == EV_DISK:
                j = G[ux(i * NG + EPART)]
                if D[ux(j * ND + CNT)] != G[ux(i * NG + ECNT)]:
                    I[I_NSTALE] += 1
                else:
                    advance(j, te, D)
                    collide_disks(i, j, te, md)
                    p2 = j
            elif typ == EV_CELL:
                scan1 = cross_cell(i, md)
            elif typ == EV_FPISTON:
                hit_fixed_piston(i, te, md)
            else:
                hit_wall(i, typ, te, md)

        # ---- re-predict: the disks named above, then restore the queue for them,
        #      then the piston (look-ahead: the partner's 9 first disks were requested with the
        #      event's own, one event ago). Both predictions come before both queue updates: the
        #      same results (a prediction reads no queue), and the second scan's loads do not wait
        #      behind the first update's heap walk.
        buf[BUF_CELL] = -1  # the event may have moved a disk: the second prediction may reuse
        for k in range(2):  # the first one's neighbours, no earlier ones
            idx = p1 if k == 0 else p2
            if idx < 0:
                continue
            predict(idx, te, scan1 if k == 0 else -1, buf, md)
        if lookahead:  # the guessed next event's last stage, overlapping the queue updates
            pipeline_early(guess, p1, p2, N, md)
        for k in range(2):
            idx = p1 if k == 0 else p2
            if idx < 0:
                continue
            queue_update(idx, et, hh, hb, bt)
            if not fixed and not rescan_piston and in_zone(idx, G, P, I):
                if piston_check(idx, te, md):
                    piston_moved = True
        if rescan_piston:
            piston_full(te, md)
            piston_moved = True
        if piston_moved and not fixed:
            queue_update_call(N, et, hh, hb, bt)
        if lookahead:
            guess = pipeline_tail(guess, p1, p2, N, md)
        I[I_EVENTS] += 1
        n_done += 1

        # ---- stops that can happen at any event
        if rescan_piston and P[P_WALL_DIST] > 0.0:
            st = stop_check(md)
            if st >= 0:
                S[S_TSTOP] = tbase + te
                return st
        if P[P_TRATIO] > 0.0 and (I[I_EVENTS] & (TRATIO_CHECK_EVENTS - 1)) == 0:
            st = stop_check(md)
            if st >= 0:
                S[S_TSTOP] = tbase + te
                return st
        if I[I_EVENTS] - I[I_STALL_N0] >= stall_events:
            tnow = tbase + te
            if tnow - S[S_STALL_T0] <= max(P[P_STALL_REL] * max(1.0, abs(tnow)), P[P_STALL_DT]):
                S[S_TSTOP] = tnow
                return ST_STALL
            I[I_STALL_N0] = I[I_EVENTS]
            S[S_STALL_T0] = tnow
run_block = specialised(_run_block, "run_block")
run_block_lookahead = specialised(_run_block, "run_block_lookahead", LOOKAHEAD=True)
