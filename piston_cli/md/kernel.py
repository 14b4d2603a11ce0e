"""The jitted event loop of the MD (exact event-driven hard disks + piston).

Design (after Smallenburg's EDMD; measurements in docs/performance.md):

* State is plain arrays. Per disk, one 64-byte row of floats (position, velocity, local time,
  cell-list link, time of last collision, collision counter) and one of ints (side, cached best
  collision time, cell, cached partner and its counter, and the event's type, partner and
  partner counter: ``EI`` is the same array as ``G``, which has N + 1 rows, row N the piston's
  event). The kernels take the rows flat: disk i's float row is ``D[i * ND : i * ND + ND]``, its
  int row ``G[i * NG : i * NG + NG]``; the link (an int among the floats) is read through the
  int64 view ``DI`` of D, the cached time (a float among the ints) through the float64 view
  ``GF`` of G. Positions are stored at the disk's local time ``D[i * ND + TL]`` and advanced
  lazily.
* One event per particle (index N is the piston), in a two-level queue keyed on the event time
  ``et`` (queue.py: blocks of consecutive particles, an 8-ary heap over the blocks' minima; above
  queue.SUPER_N particles a third level, superblocks of 32 blocks, between them): a
  particle's event is updated in place, there are no stale queue entries. An event
  with a partner stores the partner's collision counter; if the counter changed by the time the
  event is reached the event is stale and the particle is simply re-predicted.
* Cell lists, one grid per chamber sized to that chamber's density (re-chosen at every sync
  point, when the disks are also renumbered in cell order for memory locality), singly linked,
  x-major cells so a column of cells is a contiguous index range, with cell-crossing events.
  Each disk caches its best disk-disk candidate, so a cell crossing scans only the newly
  adjacent cells (unless that candidate went stale).
* Deferred crossings: where the cells are at least 1.5 sigma wide, a disk may be a tolerance
  outside its cell, so crossings run at fixed ticks, many at once, outside the event queue
  (``run_tick``, section "deferred crossings").
* The moving piston owns one event: the earliest of its contacts with the disks in its "zone"
  (the cell columns it can reach while it stays within ``P_ZONE`` of the zone centre), its
  leaving the zone, and its reaching a wall. Disk events never involve the moving piston. When V
  changes only the zone is re-scanned, not all N disks. A fixed piston (M = inf) is a wall in
  the disks' own predictions and has no event. The piston's code (its event, its re-prediction,
  the check of a disk in its zone) is called from the loop, not inlined (``_piston_event``): a
  piston event is rare, and its inlined copies were a third of the loop's compile.
* Times are relative to a base time (``S_TBASE``, absolute) that is moved at sync points, so
  precision follows the local time scale over 1e12 time units.
* ``run_block`` runs events until a block boundary (sample buffer full, snapshot due, sync due,
  event budget used, stop condition) and returns a status code; it never allocates. Every event
  first does its own update, then one common tail re-predicts; each helper has a single call
  site there, so inlining them keeps the compiled loop (and the compile time) small.
* ``error_model="numpy"``: a float division by zero gives inf (the contact-time formulas rely on
  IEEE semantics) instead of a Python exception check on every division; ``_nrt=False`` (NO_NRT)
  for the kernels that do not allocate: no reference counting in the loop.
* Software prefetch (intrinsics.py) of the likely next event's rows; above LOOKAHEAD_N disks
  (Q_LOOKAHEAD) a three-stage pipeline of requests over the next three events instead; the
  deferred crossings of a tick (run_tick) run under a three-stage pipeline of their own over the
  tick's list of disks.
* A full scan (all 9 cells) walks the lists into a buffer on the stack, each cell's first disk
  without a branch (``_buf_cell``), and then times the candidates four at a time (simd.py: AVX2
  lanes, the scalar rule's formulas, no branches); the strip scans of crossings stay scalar
  (``_scan_cell``).
* Every array index that is a variable is written ``A[ux(k)]`` (intrinsics.py): an unsigned
  index, which numba does not wrap around (the wrap-around of a signed index adds three
  instructions to each access: 6-7 % of the dense loop). Such an index must be >= 0, which the
  loop's indices are by construction (-1 sentinels are tested before any access).

Units: lengths in sigma, masses in m, k_B = 1.
"""

from __future__ import annotations

import math
import types

import numpy as np
from numba import njit

from piston_cli.md.intrinsics import prefetch, stack_i64, ux
from piston_cli.md.queue import (queue_build, queue_fourth, queue_lower, queue_next_two,
                                 queue_prefetch_block, queue_prefetch_record,
                                 queue_prefetch_rescan, queue_runner_up, queue_top, queue_update)
from piston_cli.md.rules import disk_disk, disk_disk_loss, disk_piston, gap_time, pair_time_below
from piston_cli.md.simd import ROW_LAYOUT, pair_times4

INF = math.inf

#: Options of the kernels that never allocate. ``_nrt=False`` compiles them without numba's
#: reference-counting runtime, whose atomic incref/decref pairs on the inlined helpers' arrays the
#: refcount pruner cannot remove (numba issue #2350) and which would dominate the loop's profile.
#: A kernel that tried to allocate no longer compiles, which the event loop must never do anyway.
NO_NRT = dict(cache=True, error_model="numpy", _nrt=False)


def _specialised(pyfunc, name, **constants):
    """A numba-compiled copy of pyfunc in which the module globals ``constants`` have other
    values: numba freezes globals at compile time, so the copy is a separate function with its
    own constants (and its own cache files, named after ``name``), compiled only when called.
    Without constants: a called (not inlined) copy of an inlined helper, with cache files that
    do not clash with the helper's.

    The alternatives cost more: a run-time flag slows the small-N loop by a few per cent, one
    inlined body behind two thin wrappers doubles the cold compile, and ``numba.literally`` on
    the flag does not finish compiling."""
    g = dict(pyfunc.__globals__)
    g.update(constants)
    f = types.FunctionType(pyfunc.__code__, g, name, pyfunc.__defaults__, pyfunc.__closure__)
    f.__qualname__ = name
    f.__module__ = pyfunc.__module__
    f.__doc__ = pyfunc.__doc__
    return njit(**NO_NRT)(f)


#: numba's cache checks only the timestamp of the file that defines a cached function, not of
#: the modules inlined into it, so a change to one of those would load a stale compiled loop.
#: Their hashes are recorded here, so that changing them changes this file too;
#: tests/test_md_queue.py fails until this table is updated.
INLINED_SOURCES = {
    "intrinsics.py": "b4b5b8f1601f2a94",
    "queue.py": "9a217b9bd2f0325d",
    "rules.py": "08cb092bc890a2a2",
    "simd.py": "c5f56417319a632f",
}

# ---- per-disk float columns D[i, :] (one 64-byte line: what a neighbour scan reads is here,
#      including the cell-list link LNK and the collision counter CNT, integers stored as
#      floats, exact below 2**53: the scan's best candidate and an event's partner are checked
#      against their counters without touching their int rows)
RX, RY, VX, VY, TL, LNK, TLAST, CNT = 0, 1, 2, 3, 4, 5, 6, 7
ND = 8
assert ROW_LAYOUT == (RX, RY, VX, VY, TL, ND)  # the vector scan (simd.py) reads rows this way
# ---- per-disk int columns G[i, :]; column CT is a float (the cached best collision time),
#      read and written through GF, a float64 view of the same memory (engine: G.view())
SIDE, CT, CELL, CP, CC = 0, 1, 2, 4, 5
NG = 8
# ---- event columns EI[k, :] (k = 0..N, N is the piston); the time is et[k]. They are the spare
#      columns of G: the engine passes one (N + 1) x NG array as both G and EI, so an event
#      touches one int row (64 bytes, one cache line) per disk instead of two.
ETYPE, EPART, ECNT = 3, 6, 7
NE = NG
# ---- event types
EV_NONE = 0
EV_DISK = 1  # disk-disk, partner EPART
EV_WALLX = 2
EV_WALLY = 3
EV_FPISTON = 4  # disk hits the fixed piston
EV_CELL = 5  # cell crossing, EPART = direction 0:+x 1:-x 2:+y 3:-y
EV_PDISK = 6  # (piston event) moving piston hits disk EPART
EV_PWALL = 7  # (piston event) piston hits a box wall
EV_ZONE = 8  # (piston event) piston leaves its zone

# ---- float parameters P (cell sizes per side s: P[P_WX + s], P[P_WY + s])
P_SIGMA, P_M, P_MP, P_ALPHA, P_TC, P_LX, P_LY, P_ACC = 0, 1, 2, 3, 4, 5, 6, 7
P_ZONE, P_STALL_REL, P_WALL_DIST, P_TRATIO, P_F2 = 8, 9, 10, 11, 12
P_WX, P_WY = 13, 15  # 13, 14 and 15, 16
P_STALL_DT = 17  # a window of stall_events events shorter than this is a stall (rate explosion)
P_DX, P_DY = 18, 20  # 18, 19 and 20, 21: crossing tolerance of side s per axis (0: exact crossings)
P_TAU = 22  # tick of the deferred crossings (0: none deferred)
P_TAUINV = 23  # 1 / P_TAU
P_INVNY = 24  # 24, 25: 1 / Q[Q_NY + s], for a cell's column without an integer division
NP = 26
# ---- int parameters Q (cell counts per side s: Q[Q_NX + s], Q[Q_NY + s])
Q_N, Q_N1, Q_N2, Q_FIXED, Q_STALL_EVENTS, Q_SYNC_EVENTS, Q_MAX_EVENTS = range(7)
Q_NX, Q_NY = 7, 9  # 7, 8 and 9, 10
Q_LOOKAHEAD = 11  # 1: the look-ahead pipeline of prefetches (large N, see LOOKAHEAD_N)
NQ = 12
# ---- float state S
S_T, S_TBASE, S_X, S_V, S_TP, S_XZ, S_KE1, S_KE2, S_EDISS, S_IMP1, S_IMP2 = range(11)
S_TPREV, S_STALL_T0, S_TSTOP = 11, 12, 13
S_TBUCKET = 14  # time of the next non-empty tick of deferred crossings (inf: none)
NS = 16
# ---- int state I
I_EVENTS, I_COLL, I_TC, I_PCOLL, I_WCOLL, I_ISAMPLE, I_ISNAP, I_NBUF = range(8)
I_STALL_N0, I_SYNC_N0, I_PCNT, I_HAVE_PREV = 8, 9, 10, 11
I_ZC0, I_ZC1 = 12, 14  # zone columns of side s: [I[I_ZC0 + s], I[I_ZC1 + s]]
I_NCROSS, I_NSTALE, I_NZONE = 16, 17, 18  # diagnostics: cell crossings, stale events, zone scans
I_KCUR, I_KNEXT = 19, 20  # deferred crossings: the first tick not yet run, the first non-empty one
I_NDEFER = 21  # diagnostics: cell crossings run at a tick (included in I_NCROSS)
NI = 24

# ---- sample buffer columns (float) and (int)
O_X, O_V, O_T1, O_T2, O_F1, O_F2, O_KE, O_EP, O_ED = range(9)
NO = 9
OI_EVENTS, OI_COLL, OI_TC = 0, 1, 2
NOI = 3

# ---- run_block status codes
ST_BUDGET, ST_BUFFER, ST_SNAPSHOT, ST_SYNC, ST_END = 0, 1, 2, 3, 4
ST_WALL_DISTANCE, ST_TEMPERATURE_RATIO, ST_MAX_EVENTS, ST_STALL = 5, 6, 7, 8

#: above this many disks the engine sets Q[Q_LOOKAHEAD]: the loop's pipeline of prefetches
#: pays where the rows no longer fit in the L2 cache; below, its own instructions cost more than
#: the misses it hides.
LOOKAHEAD_N = 20_000
#: the temperature-ratio stop is checked every this many events (and at every sample)
TRATIO_CHECK_EVENTS = 1024


# ============================================================================ cells
# Each chamber (side s) has its own grid over the whole box, sized to that chamber's density:
# nx = Q[Q_NX + s], ny = Q[Q_NY + s] cells of P[P_WX + s] x P[P_WY + s], x-major (c = cx*ny + cy,
# so a column is a contiguous range), singly linked lists head[s, c] -> D[i, LNK] -> ... (-1
# ends; a cell holds ~1 disk, so removal walks to the predecessor). A scan only meets disks of
# its own side.
@njit(cache=True, inline="always", error_model="numpy")
def _cell_index(x, y, s, P, Q):
    nx = Q[Q_NX + s]
    ny = Q[Q_NY + s]
    cx = int(math.floor(x / P[P_WX + s]))
    cy = int(math.floor(y / P[P_WY + s]))
    cx = min(max(cx, 0), nx - 1)
    cy = min(max(cy, 0), ny - 1)
    return cx * ny + cy


@njit(cache=True, inline="always", error_model="numpy")
def _cell_insert(i, c, DI, G, head):
    s = G[ux(i * NG + SIDE)]
    DI[ux(i * ND + LNK)] = head[ux(s), ux(c)]
    head[ux(s), ux(c)] = i
    G[ux(i * NG + CELL)] = c


@njit(cache=True, inline="always", error_model="numpy")
def _cell_remove(i, DI, G, head):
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


# ============================================================================ predictions
@njit(cache=True, inline="always", error_model="numpy")
def _advance(i, t, D):
    dt = t - D[ux(i * ND + TL)]
    D[ux(i * ND + RX)] += D[ux(i * ND + VX)] * dt
    D[ux(i * ND + RY)] += D[ux(i * ND + VY)] * dt
    D[ux(i * ND + TL)] = t


@njit(cache=True, inline="always", error_model="numpy")
def _scan_cell(i, j, t, x, y, u, w, sigma2, best, bj, D, DI):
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
def _scan_buf(buf, n, i, t, x, y, u, w, sigma2, best, bj, D):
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
def _buf_cell(buf, n, j, i, t, x, y, u, w, sigma2, best, bj, D, DI):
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
                best, bj = _scan_buf(buf, n, i, t, x, y, u, w, sigma2, best, bj, D)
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
    """_scan_cell that also returns the counter bc of the best candidate (kept if none of the
    list beats best)."""
    b2, j2 = _scan_cell(i, j, t, x, y, u, w, sigma2, best, -1, D, DI)
    if j2 >= 0:
        return b2, j2, int(D[ux(j2 * ND + CNT)])
    return best, bj, bc


@njit(cache=True, inline="always", error_model="numpy")
def _scan_strip(i, scan, cx, cy, nx, ny, side, t, x, y, u, w, sigma2, best, bj, bc, D, DI, head):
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
def _scan_strip_sel(i, scan, cx, cy, nx, ny, side, t, x, y, u, w, sigma2, best, bj, bc, D, DI, head):
    """_scan_strip with the three cells from arithmetic and selects, not branches on the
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


@njit(cache=True, inline="always", error_model="numpy")
def _column(c, side, P):
    """c // ny for a cell c >= 0 of side s's grid, by a multiply: (c + 1/2) / ny lies at least
    1 / (2 ny) from an integer, which the product's rounding error (below nx 2**-52) cannot
    reach, so the truncation is exact. (An integer division is ~15 cycles on the crossings'
    critical path: the cell's column decides which heads they read.)"""
    return int((c + 0.5) * P[ux(P_INVNY + side)])


@njit(cache=True, inline="always", error_model="numpy")
def _disk_state(i, D, G, P, Q):
    """Disk i's side, its grid (nx, ny cells of wx x wy), position, velocity and cell (column,
    row): what a prediction starts from."""
    side = G[ux(i * NG + SIDE)]
    ny = Q[ux(Q_NY + side)]
    c = G[ux(i * NG + CELL)]
    cx = _column(c, side, P)
    return (side, Q[ux(Q_NX + side)], ny, P[ux(P_WX + side)], P[ux(P_WY + side)],
            D[ux(i * ND + RX)], D[ux(i * ND + RY)], D[ux(i * ND + VX)], D[ux(i * ND + VY)], cx,
            c - cx * ny)


@njit(cache=True, inline="always", error_model="numpy")
def _first_crossing(tcx, tcy, tb, up, vp):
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
def _crossing_time(k, n, width, pos, vel):
    """Time until a disk at pos, moving at vel along one axis of its grid, leaves cell k of n
    cells of this width (inf at the grid's edge, which is a wall, or if vel = 0). Selects, no
    branches on the sign of vel (a coin flip for the branch predictor)."""
    up = vel > 0.0
    tt = ((k + 1 if up else k) * width - pos) / vel
    ok = (k < n - 1) if up else (k > 0)
    return tt if (ok and vel != 0.0) else INF


# ============================================================================ deferred crossings
# A cell crossing changes no velocity: it only moves the disk to its new cell list (so that disks
# moving near it find it) and scans the newly adjacent cells (so that it finds them). Where the
# cells are wider than sigma that need not happen at the exact crossing time: if every disk is at
# most P_DX (P_DY) outside its cell along x (y), with 2 P_DX < wx - sigma, two disks in cells that
# are not adjacent are still more than sigma apart, so no collision can be missed. A crossing is
# therefore run at the first tick k * P_TAU after it (ticks are fixed times, so the trajectory is
# a function of the state at the last sync point, not of where blocks end) provided the disk is
# still inside that tolerance then; all crossings of one tick are run together, outside the event
# queue (a ring of bucket lists, one per tick), so they cost neither a queue update nor, unless
# the scan of the new cells finds an earlier collision, a change of the disk's event. A crossing
# that does not qualify (a fast disk, one too far ahead) is an exact event as before.
# bl[i * NB + ...]: the disk's bucket links (next, prev), its tick (-1: in no bucket) and the
# direction of its crossing; bh[k & (B - 1)]: the first disk of tick k's bucket (B a power of 2).
BN, BP, BK, BD = 0, 1, 2, 3
NB = 4
#: I[I_KNEXT] when no bucket holds a disk
K_NONE = 1 << 62


@njit(cache=True, inline="always", error_model="numpy")
def _crossing_time_inv(k, n, width, pos, vel, ivel):
    """_crossing_time with a multiply by ivel = 1 / vel instead of the division."""
    up = vel > 0.0
    tt = ((k + 1 if up else k) * width - pos) * ivel
    ok = (k < n - 1) if up else (k > 0)
    return tt if (ok and vel != 0.0) else INF


@njit(cache=True, inline="always", error_model="numpy")
def _bucket_unlink(i, bl, bh):
    n = bl[ux(i * NB + BN)]
    p = bl[ux(i * NB + BP)]
    if p >= 0:
        bl[ux(p * NB + BN)] = n
    else:
        bh[ux(bl[ux(i * NB + BK)] & (bh.shape[0] - 1))] = n
    if n >= 0:
        bl[ux(n * NB + BP)] = p
    bl[ux(i * NB + BK)] = -1


@njit(cache=True, inline="always", error_model="numpy")
def _bucket_try(i, t, tc, dirc, tl, bl, bh, P, S, I):
    """Defer disk i's crossing (in direction dirc, tc after t) to the first tick at or after it,
    if that tick comes before tl (from t), when the disk leaves its cell's tolerance, and lies
    within the ring. Returns whether it did. (The tick is found with a multiply by 1 / tau: a
    tick a rounding error before the crossing is as good, the tolerance holds on both sides.)"""
    # the ring starts at the first tick not yet run; ticks before now that hold no disk are
    # past too (without this, a ring that ran empty would stay behind and refuse every disk)
    # (every float is bounded before it becomes an integer: a disk almost at rest has a crossing
    # time far beyond any int64 tick, and the ring's end is checked on the float)
    kc = max(I[I_KCUR], int(math.floor(min(t * P[P_TAUINV], float(I[I_KNEXT])))))
    I[I_KCUR] = kc
    xk = (t + tc) * P[P_TAUINV]
    if not xk < kc + bh.shape[0] - 1:
        return False
    k = max(int(math.ceil(xk)), kc)
    tk = k * P[P_TAU]
    if not tk <= t + tl:
        return False
    slot = k & (bh.shape[0] - 1)
    f = bh[ux(slot)]
    bl[ux(i * NB + BN)] = f
    bl[ux(i * NB + BP)] = -1
    if f >= 0:
        bl[ux(f * NB + BP)] = i
    bh[ux(slot)] = i
    bl[ux(i * NB + BK)] = k
    bl[ux(i * NB + BD)] = dirc
    if k < I[I_KNEXT]:
        I[I_KNEXT] = k
        S[S_TBUCKET] = tk
    return True


@njit(**NO_NRT)
def _defer_schedule(i, t, tc, dirc, tcx, tcy, u, w, side, bl, bh, P, S, I):
    """predict's part on a side with deferred crossings: void disk i's deferred crossing, and
    defer its new one (tc after t, in direction dirc; inf: none comes first) if it qualifies.
    Returns whether it did. Called, not inlined, to keep the event loop's compile time down (the
    call costs less than the seconds of compile an inlined copy adds)."""
    if bl[ux(i * NB + BK)] >= 0:
        _bucket_unlink(i, bl, bh)
    if tc < INF:
        # before the disk is more than the tolerance outside its cell on either axis
        tl = min(tcx + P[ux(P_DX + side)] / abs(u), tcy + P[ux(P_DY + side)] / abs(w))
        return _bucket_try(i, t, tc, dirc, tl, bl, bh, P, S, I)
    return False


@njit(cache=True, inline="always", error_model="numpy")
def predict(i, t, scan, buf, D, DI, G, GF, et, EI, head, bl, bh, P, Q, S, I):
    """New event of disk i, which is at time t (D[i * ND + TL] == t).

    scan = -1: full prediction (all 9 neighbour cells); scan = 0..3: the disk just crossed into
    its cell in direction scan, only the newly adjacent cells are scanned and the cached best
    collision (GF[i * NG + CT], G[i * NG + CP], G[i * NG + CC]) is kept.

    buf: the full scan's buffer (SCAN_BUF_SIZE). If its BUF_CELL and BUF_SIDE name disk i's cell,
    it still holds that cell's 9 lists as the last full scan collected them, and the walk is
    skipped: the caller sets BUF_CELL = -1 whenever a cell list may have changed since (the
    event loop: before each event's predictions; a prediction changes no list). The same
    candidates in the same order, so the same result.
    """
    sigma = P[P_SIGMA]
    h = 0.5 * sigma
    sigma2 = sigma * sigma
    side, nx, ny, wx, wy, x, y, u, w, cx, cy = _disk_state(i, D, G, P, Q)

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
                    n, best, bj = _buf_cell(buf, n, head[ux(side), ux(ix * ny + iy)], i, t, x, y,
                                            u, w, sigma2, best, bj, D, DI)
            buf[BUF_N] = n
        best, bj = _scan_buf(buf, n, i, t, x, y, u, w, sigma2, best, bj, D)
        bt = t + best
        bc = int(D[ux(bj * ND + CNT)]) if bj >= 0 else 0
    else:
        bj = G[ux(i * NG + CP)]
        bc = G[ux(i * NG + CC)]
        best = GF[ux(i * NG + CT)] - t if bj >= 0 else INF
        best, bj, bc = _scan_strip(i, scan, cx, cy, nx, ny, side, t, x, y, u, w, sigma2, best,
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
    tcx = _crossing_time(cx, nx, wx, x, u)
    tcy = _crossing_time(cy, ny, wy, y, w)
    tc, dirc = _first_crossing(tcx, tcy, tbest, up, vp)
    if P[ux(P_DX + side)] > 0.0:
        # deferred crossings on this side: the old one is void, the new one may go to a tick
        # before the disk is more than the tolerance outside its cell on either axis
        if _defer_schedule(i, t, tc, dirc, tcx, tcy, u, w, side, bl, bh, P, S, I):
            tc = INF
    if tc < INF:
        tbest = tc
        typ = EV_CELL
        part = dirc

    if typ == EV_DISK:
        et[ux(i)] = bt
        EI[ux(i * NG + EPART)] = bj
        EI[ux(i * NG + ECNT)] = bc
    else:
        et[ux(i)] = t + tbest if typ != EV_NONE else INF
        EI[ux(i * NG + EPART)] = part
    EI[ux(i * NG + ETYPE)] = typ


# ============================================================================ piston
@njit(cache=True, inline="always", error_model="numpy")
def _piston_at(t, S, P):
    """Piston position and velocity at time t (it moves on a parabola under the reservoir)."""
    tau = t - S[S_TP]
    a = P[P_ACC]
    return S[S_X] + S[S_V] * tau + 0.5 * a * tau * tau, S[S_V] + a * tau


@njit(cache=True, inline="always", error_model="numpy")
def _advance_piston(t, S, P):
    X, V = _piston_at(t, S, P)
    S[S_X] = X
    S[S_V] = V
    S[S_TP] = t


@njit(cache=True, inline="always", error_model="numpy")
def _contact_time(i, t, X, V, D, G, P):
    """Time from t until disk i touches the piston (at X, V at time t); inf if never."""
    h = 0.5 * P[P_SIGMA]
    xi = D[ux(i * ND + RX)] + D[ux(i * ND + VX)] * (t - D[ux(i * ND + TL)])
    # left disk: gap X - xi - h; right disk: xi - X - h, the same with the signs flipped (exact:
    # b - a == -(a - b) in IEEE arithmetic), so one inlined copy of gap_time serves both sides
    sg = 1.0 if G[ux(i * NG + SIDE)] == 0 else -1.0
    return gap_time(sg * (X - xi) - h, sg * (V - D[ux(i * ND + VX)]), sg * P[P_ACC])


@njit(**NO_NRT)
def _set_zone(S, P, Q, I):
    """Zone columns of each side's grid: those a disk can touch the piston from while the piston
    stays within P_ZONE of the zone centre S_XZ."""
    eps = 1e-9 * P[P_SIGMA]
    for s in range(2):
        # a disk may be up to P_DX outside its cell (deferred crossings)
        reach = P[P_ZONE] + 0.5 * P[P_SIGMA] + eps + P[P_DX + s]
        nx = Q[Q_NX + s]
        c0 = int(math.floor((S[S_XZ] - reach) / P[P_WX + s]))
        c1 = int(math.floor((S[S_XZ] + reach) / P[P_WX + s]))
        I[I_ZC0 + s] = min(max(c0, 0), nx - 1)
        I[I_ZC1 + s] = min(max(c1, 0), nx - 1)


@njit(**NO_NRT)
def piston_full(t, D, DI, G, et, EI, head, P, Q, S, I):
    """Re-predict the piston's event from scratch (its zone, walls and zone disks) at time t;
    the caller restores the queue (queue_update of particle N). Called, not inlined (see
    _piston_event)."""
    N = Q[Q_N]
    if Q[Q_FIXED] != 0:
        et[N] = INF
        EI[N * NG + ETYPE] = EV_NONE
        return
    I[I_NZONE] += 1
    X, V = _piston_at(t, S, P)
    a = P[P_ACC]
    d = P[P_ZONE]
    best = INF
    typ = EV_ZONE
    part = -1
    # the zone's right and left edges, then the left and right walls: gaps X_edge - X (sign +1)
    # or X - X_edge (sign -1), one inlined copy of gap_time for the four (see _contact_time)
    for k in range(4):
        edge = S[S_XZ] + d if k == 0 else (S[S_XZ] - d if k == 1 else (0.0 if k == 2 else P[P_LX]))
        sg = 1.0 if (k == 0 or k == 3) else -1.0
        tt = gap_time(sg * (edge - X), -sg * V, -sg * a)
        if tt < best:
            best = tt
            typ = EV_ZONE if k < 2 else EV_PWALL
    for s in range(2):
        ny = Q[ux(Q_NY + s)]
        for c in range(I[ux(I_ZC0 + s)] * ny, (I[ux(I_ZC1 + s)] + 1) * ny):
            i = head[ux(s), ux(c)]
            while i >= 0:
                tt = _contact_time(i, t, X, V, D, G, P)
                if tt < best:
                    best = tt
                    typ = EV_PDISK
                    part = i
                i = DI[ux(i * ND + LNK)]
    et[N] = t + best
    EI[N * NG + ETYPE] = typ
    EI[N * NG + EPART] = part
    EI[N * NG + ECNT] = int(D[ux(part * ND + CNT)]) if part >= 0 else 0


@njit(cache=True, inline="always", error_model="numpy")
def _zone_column(cx, s, I):
    """Whether column cx of side s's grid is one of the zone's (where a disk may reach the
    piston)."""
    return cx >= I[ux(I_ZC0 + s)] and cx <= I[ux(I_ZC1 + s)]


@njit(cache=True, inline="always", error_model="numpy")
def _in_zone(i, G, P, I):
    """Whether disk i's cell is in its side's zone columns."""
    s = G[ux(i * NG + SIDE)]
    return _zone_column(_column(G[ux(i * NG + CELL)], s, P), s, I)


@njit(**NO_NRT)
def _piston_check(i, t, D, G, et, EI, P, Q, S, I):
    """After disk i changed (at time t): make it the piston's event if it hits first (the
    caller restores the queue for particle N). Returns True if the piston's event changed.
    Called, not inlined (see _piston_event), and only for a disk in the zone: its callers test
    that first (_in_zone, or run_tick with the disk's column at hand), so that a disk outside it
    costs no call."""
    X, V = _piston_at(t, S, P)
    tt = t + _contact_time(i, t, X, V, D, G, P)
    N = Q[Q_N]
    if tt < et[N]:
        et[N] = tt
        EI[N * NG + ETYPE] = EV_PDISK
        EI[N * NG + EPART] = i
        EI[N * NG + ECNT] = int(D[ux(i * ND + CNT)])
        return True
    return False


# ============================================================================ rebuild / sync
@njit(cache=True, error_model="numpy")
def sort_by_cell(D, G, perm, P, Q):
    """Renumber the disks in cell order (side, then x-major cell) so that the disks a neighbour
    scan visits are close in memory. A stable counting sort, run at sync points only (so the
    numbering is a function of the synchronised state); perm[k] is the original index (the
    writer's order) of the disk now at k. Allocates (outside the event loop)."""
    N = Q[Q_N]
    n0 = Q[Q_NX] * Q[Q_NY]
    n1 = Q[Q_NX + 1] * Q[Q_NY + 1]
    start = np.zeros(n0 + n1 + 1, np.int64)
    key = np.empty(N, np.int64)
    for i in range(N):
        s = G[i * NG + SIDE]
        k = _cell_index(D[i * ND + RX], D[i * ND + RY], s, P, Q) + (n0 if s == 1 else 0)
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


@njit(**NO_NRT)
def rebuild(D, DI, G, GF, et, EI, head, hh, hb, bt, bl, bh, P, Q, S, I):
    """Rebuild cells, energies and all events from the disks' positions (all at S_T)."""
    N = Q[Q_N]
    m = P[P_M]
    t = S[S_T]
    for s in range(2):
        head[s, : Q[Q_NX + s] * Q[Q_NY + s]] = -1
    # no deferred crossing survives a sync; ticks count from the new time base
    bh[:] = -1
    for i in range(N):
        bl[i * NB + BK] = -1
    I[I_KCUR] = 0
    I[I_KNEXT] = K_NONE
    S[S_TBUCKET] = INF
    ke1 = 0.0
    ke2 = 0.0
    for i in range(N):
        D[i * ND + CNT] = 0.0
        _cell_insert(i, _cell_index(D[i * ND + RX], D[i * ND + RY], G[i * NG + SIDE], P, Q), DI, G, head)
        e = 0.5 * m * (D[i * ND + VX] * D[i * ND + VX] + D[i * ND + VY] * D[i * ND + VY])
        if G[i * NG + SIDE] == 0:
            ke1 += e
        else:
            ke2 += e
    S[S_KE1] = ke1
    S[S_KE2] = ke2
    I[I_PCNT] = 0
    # the disks are in cell order (renumbered before): most share the last one's buffer
    buf = stack_i64(40)  # SCAN_BUF_SIZE
    buf[BUF_CELL] = -1
    for i in range(N):
        _predict_call(i, t, -1, buf, D, DI, G, GF, et, EI, head, bl, bh, P, Q, S, I)
    S[S_XZ] = _piston_at(t, S, P)[0]
    _set_zone(S, P, Q, I)
    piston_full(t, D, DI, G, et, EI, head, P, Q, S, I)
    queue_build(et, hh, hb, bt)


@njit(**NO_NRT)
def advance_all(D, P, Q, S):
    """Move every disk and the piston to the current time S_T and move the time base there."""
    N = Q[Q_N]
    t = S[S_T]
    for i in range(N):
        _advance(i, t, D)
        D[i * ND + TL] = 0.0
        D[i * ND + TLAST] -= t
    _advance_piston(t, S, P)
    S[S_TP] = 0.0
    S[S_TBASE] += t
    S[S_T] = 0.0


# ============================================================================ samples
@njit(**NO_NRT)
def record_sample(t_abs, outt, out, outi, P, Q, S, I):
    """Append the observables at absolute time t_abs (>= every processed event) to the buffer."""
    k = I[I_NBUF]
    X, V = _piston_at(t_abs - S[S_TBASE], S, P)
    outt[k] = t_abs
    out[k, O_X] = X
    out[k, O_V] = V
    out[k, O_T1] = S[S_KE1] / Q[Q_N1] if Q[Q_N1] > 0 else 0.0
    out[k, O_T2] = S[S_KE2] / Q[Q_N2] if Q[Q_N2] > 0 else 0.0
    f1 = 0.0
    f2 = 0.0
    if I[I_HAVE_PREV] != 0:
        dt = t_abs - S[S_TPREV]
        if dt > 0.0:
            f1 = S[S_IMP1] / dt
            f2 = S[S_IMP2] / dt
    out[k, O_F1] = f1
    out[k, O_F2] = f2 + P[P_F2]
    out[k, O_KE] = S[S_KE1] + S[S_KE2]
    out[k, O_EP] = 0.0 if Q[Q_FIXED] != 0 else 0.5 * P[P_MP] * V * V
    out[k, O_ED] = S[S_EDISS]
    outi[k, OI_EVENTS] = I[I_EVENTS]
    outi[k, OI_COLL] = I[I_COLL]
    outi[k, OI_TC] = I[I_TC]
    S[S_IMP1] = 0.0
    S[S_IMP2] = 0.0
    S[S_TPREV] = t_abs
    I[I_HAVE_PREV] = 1
    I[I_NBUF] = k + 1


@njit(**NO_NRT)
def _stop_check(S, P, Q, I):
    """Wall-distance and temperature-ratio stop conditions on the current state (called, not
    inlined: at most once per sample, per piston event or per TRATIO_CHECK_EVENTS events)."""
    if P[P_WALL_DIST] > 0.0:
        X = _piston_at(S[S_T], S, P)[0]
        if X < P[P_WALL_DIST] or P[P_LX] - X < P[P_WALL_DIST]:
            return ST_WALL_DISTANCE
    if P[P_TRATIO] > 0.0 and Q[Q_N1] > 0 and Q[Q_N2] > 0:
        t1 = S[S_KE1] / Q[Q_N1]
        t2 = S[S_KE2] / Q[Q_N2]
        hi = max(t1, t2)
        if hi > 0.0 and min(t1, t2) < P[P_TRATIO] * hi:
            return ST_TEMPERATURE_RATIO
    return -1


# ============================================================================ events
@njit(cache=True, inline="always", error_model="numpy")
def _ke(i, D, m):
    u = D[ux(i * ND + VX)]
    w = D[ux(i * ND + VY)]
    return 0.5 * m * (u * u + w * w)


@njit(cache=True, inline="always", error_model="numpy")
def _add_ke(i, de, G, S):
    if G[ux(i * NG + SIDE)] == 0:
        S[S_KE1] += de
    else:
        S[S_KE2] += de


@njit(cache=True, inline="always", error_model="numpy")
def _collide_disks(i, j, t, D, G, P, Q, S, I):
    """Disk-disk collision of i and j, both at time t (TC model: elastic if either collided less
    than tc ago)."""
    m = P[P_M]
    dx = D[ux(i * ND + RX)] - D[ux(j * ND + RX)]
    dy = D[ux(i * ND + RY)] - D[ux(j * ND + RY)]
    r = math.sqrt(dx * dx + dy * dy)
    nx = dx / r
    ny = dy / r
    tc = P[P_TC]
    elastic = (t - D[ux(i * ND + TLAST)] < tc) or (t - D[ux(j * ND + TLAST)] < tc)
    alpha = 1.0 if elastic else P[P_ALPHA]
    ei = _ke(i, D, m)
    ej = _ke(j, D, m)
    a, b, c, d, gn = disk_disk(D[ux(i * ND + VX)], D[ux(i * ND + VY)], D[ux(j * ND + VX)],
                               D[ux(j * ND + VY)], nx, ny, alpha)
    D[ux(i * ND + VX)] = a
    D[ux(i * ND + VY)] = b
    D[ux(j * ND + VX)] = c
    D[ux(j * ND + VY)] = d
    _add_ke(i, _ke(i, D, m) - ei, G, S)
    _add_ke(j, _ke(j, D, m) - ej, G, S)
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
def _hit_piston(i, t, D, G, P, Q, S, I):
    """Disk i hits the moving piston at time t (piston advanced to t)."""
    m = P[P_M]
    u = D[ux(i * ND + VX)]
    e0 = _ke(i, D, m)
    u2, V2 = disk_piston(u, S[S_V], m, P[P_MP])
    D[ux(i * ND + VX)] = u2
    S[S_V] = V2
    _add_ke(i, _ke(i, D, m) - e0, G, S)
    if G[ux(i * NG + SIDE)] == 0:
        S[S_IMP1] += m * (u - u2)
    else:
        S[S_IMP2] -= m * (u - u2)
    I[I_PCOLL] += 1
    D[ux(i * ND + CNT)] += 1.0
    I[I_PCNT] += 1
    D[ux(i * ND + TLAST)] = t


@njit(**NO_NRT)
def _piston_event(te, D, G, EI, P, Q, S, I):
    """The moving piston's own event at te (a disk, a wall or its zone's edge); returns the disk
    it hit, to re-predict, or -1. The caller re-predicts the piston (piston_full).

    The piston's code is called from the event loop, not inlined: numba re-runs its front end
    on every inlined copy (numba issue #8989), and inlined, the piston's helpers would make up
    a third of the loop's compile, while a piston event is at most one in a few events (fig. 1)
    and none with a fixed piston (the speed benchmarks)."""
    N = Q[Q_N]
    typ = EI[N * NG + ETYPE]
    if typ == EV_PDISK:
        i = EI[N * NG + EPART]
        if D[ux(i * ND + CNT)] == EI[N * NG + ECNT]:
            _advance_piston(te, S, P)
            _advance(i, te, D)
            _hit_piston(i, te, D, G, P, Q, S, I)
            return i
        return -1
    _advance_piston(te, S, P)
    if typ == EV_PWALL:
        S[S_V] = -S[S_V]
        I[I_PCNT] += 1
        # keep the piston inside the box against round-off
        S[S_X] = min(max(S[S_X], 0.0), P[P_LX])
    elif typ == EV_ZONE:
        S[S_XZ] = S[S_X]
        _set_zone(S, P, Q, I)
    return -1


@njit(cache=True, inline="always", error_model="numpy")
def _hit_wall(i, typ, t, D, G, P, I):
    """Disk i hits a box wall or the fixed piston at time t."""
    if typ == EV_WALLX:
        D[ux(i * ND + VX)] = -D[ux(i * ND + VX)]
        I[I_WCOLL] += 1
    elif typ == EV_WALLY:
        D[ux(i * ND + VY)] = -D[ux(i * ND + VY)]
        I[I_WCOLL] += 1
    D[ux(i * ND + CNT)] += 1.0
    D[ux(i * ND + TLAST)] = t


@njit(cache=True, inline="always", error_model="numpy")
def _cross_cell(i, DI, G, EI, head, Q, I):
    """Disk i crosses into the neighbouring cell in direction EI[i * NG + EPART]; returns it."""
    dirn = EI[ux(i * NG + EPART)]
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
    _cell_remove(i, DI, G, head)
    _cell_insert(i, c2, DI, G, head)


@njit(cache=True, inline="always", error_model="numpy")
def _move_cell_sel(i, dirn, DI, G, head, Q, I):
    """_move_cell without a branch on the direction (the deferred crossings' version, see
    _scan_strip_sel)."""
    I[I_NCROSS] += 1
    c = G[ux(i * NG + CELL)]
    ny = Q[ux(Q_NY + G[ux(i * NG + SIDE)])]
    c2 = c + (1 - 2 * (dirn & 1)) * (ny if dirn < 2 else 1)
    _cell_remove(i, DI, G, head)
    _cell_insert(i, c2, DI, G, head)


#: the queue update as a function of its own (queue.py's is inlined, for the disks' events):
#: called from the deferred crossings (run_tick), which need it only now and then (inlined
#: there, it would triple run_tick's compile time), and for the piston's event in the event loop
_queue_update_call = _specialised(queue_update.py_func, "_queue_update_call")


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
def run_tick(D, DI, G, GF, et, EI, head, hh, hb, bt, bl, bh, P, Q, S, I):
    """Run the deferred crossings of the next non-empty tick (I_KNEXT, at time S_TBUCKET) and
    find the next non-empty tick. Called by the event loop when no event comes before the tick;
    a function of its own (one call per tick, ~1e3 crossings in the dilute benchmark), so that
    the crossings' loop is compiled and register-allocated apart from the event loop."""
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
        _advance(i, tp, D)
        dirn = bl[ux(i * NB + BD)]
        bl[ux(i * NB + BK)] = -1
        _move_cell_sel(i, dirn, DI, G, head, Q, I)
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
        side, nx, ny, wx, wy, x, y, u, w, cx, cy = _disk_state(i, D, G, P, Q)
        sigma = P[P_SIGMA]
        te0 = et[ux(i)]
        bound = min(GF[ux(i * NG + CT)] - tp if G[ux(i * NG + CP)] >= 0 else INF, te0 - tp)
        best, bj2, bc = _scan_strip_sel(i, dirn, cx, cy, nx, ny, side, tp, x, y, u, w, sigma * sigma,
                                    bound, -1, 0, D, DI, head)
        changed = False
        if bj2 >= 0:
            GF[ux(i * NG + CT)] = tp + best
            G[ux(i * NG + CP)] = bj2
            G[ux(i * NG + CC)] = bc
            if tp + best < te0:
                et[ux(i)] = tp + best
                EI[ux(i * NG + ETYPE)] = EV_DISK
                EI[ux(i * NG + EPART)] = bj2
                EI[ux(i * NG + ECNT)] = bc
                changed = True
        # the next crossing, against the disk's event (a collision or a wall: never a crossing)
        # (times by reciprocals: a crossing time off by a rounding error changes nothing here)
        iu = 1.0 / u
        iw = 1.0 / w
        tcx = _crossing_time_inv(cx, nx, wx, x, u, iu)
        tcy = _crossing_time_inv(cy, ny, wy, y, w, iw)
        tc, dirc = _first_crossing(tcx, tcy, et[ux(i)] - tp, u > 0.0, w > 0.0)
        tl = min(tcx + P[ux(P_DX + side)] * abs(iu), tcy + P[ux(P_DY + side)] * abs(iw))
        if tc < INF and not _bucket_try(i, tp, tc, dirc, tl, bl, bh, P, S, I):
            et[ux(i)] = tp + tc
            EI[ux(i * NG + ETYPE)] = EV_CELL
            EI[ux(i * NG + EPART)] = dirc
            changed = True
        # the event changes for about one crossing in eight, almost always to an earlier time:
        # the queue's inlined decrease serves that case, its whole update (a call) the rest
        # (a crossing time rounded past the old event)
        if changed:
            if et[ux(i)] <= te0:
                queue_lower(i, et, hh, hb, bt)
            else:
                _queue_update_call(i, et, hh, hb, bt)
        # the moving piston learns of a disk that entered its zone; the zone test is done here, so
        # that the call is made only for the few disks in the zone's columns
        if Q[Q_FIXED] == 0 and _zone_column(cx, side, I):
            if _piston_check(i, tp, D, G, et, EI, P, Q, S, I):
                _queue_update_call(Q[Q_N], et, hh, hb, bt)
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


# ============================================================================ look-ahead
@njit(cache=True, inline="always", error_model="numpy")
def _event_cell(i, G, EI, Q):
    """The cell whose 3 x 3 neighbourhood disk i's next event will scan: its own cell, or for a
    cell crossing the cell it crosses into (whose strip of new cells the partial scan reads; the
    old cell, whose list the move walks, is in that neighbourhood too)."""
    c = G[ux(i * NG + CELL)]
    if EI[ux(i * NG + ETYPE)] == EV_CELL:
        d = EI[ux(i * NG + EPART)]
        ny = Q[ux(Q_NY + G[ux(i * NG + SIDE)])]
        c += (ny if d == 0 else -ny) if d < 2 else (1 if d == 2 else -1)
    return c


@njit(cache=True, inline="always", error_model="numpy")
def _prefetch_heads(i, c, w, G, head, Q):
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
def _prefetch_next_event(nt, N, D, G, EI, et, hh, hb, bt, head, Q):
    """The look-ahead's last stage for the event of particle nt: the first disks of the cells it
    will read and of its partner's cells, its partner's queue block (not for an event known to
    be stale; queue_prefetch_rescan) and its own queue block (with its superblock's block
    minima). The partner's cell heads came with nt's, one stage earlier (_prefetch_heads with
    w = 2: the partner was found in a scan of nt's 3 x 3 cells; should either have crossed a
    cell since, a head read here may miss, which costs time only)."""
    if nt < N:
        _prefetch_first_disks(nt, _event_cell(nt, G, EI, Q), D, G, head, Q)
        if EI[ux(nt * NG + ETYPE)] == EV_DISK:
            pj = EI[ux(nt * NG + EPART)]
            if D[ux(pj * ND + CNT)] == EI[ux(nt * NG + ECNT)]:
                _prefetch_first_disks(pj, G[ux(pj * NG + CELL)], D, G, head, Q)
                queue_prefetch_rescan(pj, et, hh, hb)
        queue_prefetch_block(nt, et, hh, bt)


# ============================================================================ the block loop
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
#: its copy run_block_lookahead (see _specialised)
LOOKAHEAD = False


def _run_block(D, DI, G, GF, et, EI, head, hh, hb, bt, bl, bh, P, Q, S, I, times, snaps, outt, out,
               outi, budget):
    """Run events until a block boundary; return a status code (ST_*).

    times: absolute sample times (all of them; the next is times[I_ISAMPLE]); snaps: absolute
    snapshot times (next snaps[I_ISNAP]); outt/out/outi: the sample buffer (I_NBUF rows used);
    budget: at most this many events in this call.

    Each event is processed in two steps: its own update (collision, reflection, cell change)
    names at most two disks to re-predict and whether the piston's event must be recomputed;
    then one common tail re-predicts them (one call site per helper keeps the inlined loop
    small).

    run_block_lookahead, the same loop with LOOKAHEAD = True (the engine's choice above
    LOOKAHEAD_N disks, Q_LOOKAHEAD), adds a three-stage pipeline of prefetches over the next
    three events; with the flag a compile-time constant, the small-N loop carries none of it.
    """
    N = Q[Q_N]
    ntimes = times.shape[0]
    nsnap = snaps.shape[0]
    nbufmax = outt.shape[0]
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
                    record_sample(times[ux(I[I_ISAMPLE])], outt, out, outi, P, Q, S, I)
                    I[I_ISAMPLE] += 1
                    if I[I_ISAMPLE] >= ntimes:
                        return ST_END
                    st = _stop_check(S, P, Q, I)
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
                run_tick(D, DI, G, GF, et, EI, head, hh, hb, bt, bl, bh, P, Q, S, I)
                continue

        # ---- one event: its own update (first request the rows of the likely next event's
        #      particle; with the look-ahead they were requested two events ago, see the tail)
        if not lookahead:
            nxt = queue_runner_up(hh, hb)
            prefetch(D, max(min(nxt, N - 1), 0) * ND)  # nxt = N is the piston: no D row
            prefetch(G, nxt * NG)
        S[S_T] = te
        p1 = -1  # disks to re-predict
        p2 = -1
        scan1 = -1  # cell-crossing direction of p1 (partial scan) or -1
        rescan_piston = False
        piston_moved = False  # the piston's event time changed: restore the queue for it
        if top == N:
            rescan_piston = True
            p1 = _piston_event(te, D, G, EI, P, Q, S, I)
        else:
            i = top
            typ = EI[ux(i * NG + ETYPE)]
            _advance(i, te, D)
            p1 = i
            if typ == EV_DISK:
                j = EI[ux(i * NG + EPART)]
                if D[ux(j * ND + CNT)] != EI[ux(i * NG + ECNT)]:
                    I[I_NSTALE] += 1
                else:
                    _advance(j, te, D)
                    _collide_disks(i, j, te, D, G, P, Q, S, I)
                    p2 = j
            elif typ == EV_CELL:
                scan1 = _cross_cell(i, DI, G, EI, head, Q, I)
            elif typ == EV_FPISTON:
                u = D[ux(i * ND + VX)]
                D[ux(i * ND + VX)] = -u
                if G[ux(i * NG + SIDE)] == 0:
                    S[S_IMP1] += 2.0 * P[P_M] * u
                else:
                    S[S_IMP2] -= 2.0 * P[P_M] * u
                I[I_PCOLL] += 1
                D[ux(i * ND + CNT)] += 1.0
                D[ux(i * ND + TLAST)] = te
            else:
                _hit_wall(i, typ, te, D, G, P, I)

        # ---- common tail: re-predict the disks named above, then restore the queue for them,
        #      then the piston (look-ahead: the partner's 9 first disks were requested with the
        #      event's own, one event ago). Both predictions come before both queue updates: the
        #      same results (a prediction reads no queue), and the second scan's loads do not wait
        #      behind the first update's heap walk.
        buf[BUF_CELL] = -1  # the event may have moved a disk: the second prediction may reuse
        for k in range(2):  # the first one's neighbours, no earlier ones
            idx = p1 if k == 0 else p2
            if idx < 0:
                continue
            predict(idx, te, scan1 if k == 0 else -1, buf, D, DI, G, GF, et, EI, head, bl, bh, P,
                    Q, S, I)
        # look-ahead: the last stage of the pipeline (below) for the next event as guessed at the
        # end of the last one, issued before the queue updates, whose heap walks at N = 1e6 miss
        # the caches: its requests then overlap with them. Not when the guess is one of this
        # event's disks (a mirror image, which the collision voids: rare, the guesses skip
        # them); the stage runs after the updates if the queue names another event.
        if lookahead and guess >= 0 and guess != p1 and guess != p2:
            _prefetch_next_event(guess, N, D, G, EI, et, hh, hb, bt, head, Q)
        for k in range(2):
            idx = p1 if k == 0 else p2
            if idx < 0:
                continue
            queue_update(idx, et, hh, hb, bt)
            if not fixed and not rescan_piston and _in_zone(idx, G, P, I):
                if _piston_check(idx, te, D, G, et, EI, P, Q, S, I):
                    piston_moved = True
        if rescan_piston:
            piston_full(te, D, DI, G, et, EI, head, P, Q, S, I)
            piston_moved = True
        if piston_moved and not fixed:
            _queue_update_call(N, et, hh, hb, bt)
        # look-ahead (large N, where every row comes from DRAM): a three-stage pipeline over the
        # next three events, so that each request has a whole event's time (~0.8 us) to arrive
        # before its data are needed: the rows of the third event's particle; the partner's rows
        # and the cell heads of the second (whose rows were requested one event ago; for a
        # collision the 5 x 5 cells around its own, which hold the partner's 3 x 3 too); the
        # first disk of each of the next event's 9 cells and of its partner's 9 (their heads
        # were requested one event ago) and the queue blocks (_prefetch_next_event: for the
        # second event, at the next event's tail before its queue updates, see there; here only
        # if that guess was not the event that came). The next three events are the queue's
        # three earliest blocks (queue_next_two; a void mirror image skipped, see below), and
        # the queue changes little at the top from one event to the next, so the guesses are
        # mostly right; a wrong one costs a wasted request, never a different result. The cells
        # are those the event will read (_event_cell: for a crossing, around the cell it crosses
        # into, which its strip scan and cell move read; around its old cell the new strip would
        # be missed).
        if lookahead:
            nt = queue_top(hh, hb)[0]
            r1, r2 = queue_next_two(hh, hb)
            # A collision's mirror image, the partner's own event (the same collision, at the
            # same time), never comes: the collision re-predicts the partner. Where it is among
            # the guesses, the events after it move up one stage and the fourth block fills the
            # last, so that every stage serves an event that comes (a mirror is among the guesses
            # in about one event of sixteen). A stale event's partner is skipped too: a wasted guess.
            if nt < N and EI[ux(nt * NG + ETYPE)] == EV_DISK and EI[ux(nt * NG + EPART)] == r1:
                r1 = r2
                r2 = queue_fourth(hh, hb)
            elif r1 < N and EI[ux(r1 * NG + ETYPE)] == EV_DISK and EI[ux(r1 * NG + EPART)] == r2:
                r2 = queue_fourth(hh, hb)
            prefetch(D, max(min(r2, N - 1), 0) * ND)  # r2 = N is the piston: no D row
            prefetch(G, r2 * NG)
            if r1 < N:
                w = 1
                if EI[ux(r1 * NG + ETYPE)] == EV_DISK:
                    pj = EI[ux(r1 * NG + EPART)]
                    prefetch(D, pj * ND)
                    prefetch(G, pj * NG)
                    queue_prefetch_record(pj, hh, hb)  # read by the next stage
                    # the 5 x 5 cells around r1's: its partner's 3 x 3 among them, so that the
                    # next stage can request the partner's first disks, an event before its
                    # scan instead of at the start of the collision's tail
                    w = 2
                _prefetch_heads(r1, _event_cell(r1, G, EI, Q), w, G, head, Q)
            if nt != guess or nt == p1 or nt == p2:
                _prefetch_next_event(nt, N, D, G, EI, et, hh, hb, bt, head, Q)
            guess = r1  # the next event's last stage comes before its queue updates
        I[I_EVENTS] += 1
        n_done += 1

        # ---- stops that can happen at any event
        if rescan_piston and P[P_WALL_DIST] > 0.0:
            st = _stop_check(S, P, Q, I)
            if st >= 0:
                S[S_TSTOP] = tbase + te
                return st
        if P[P_TRATIO] > 0.0 and (I[I_EVENTS] & (TRATIO_CHECK_EVENTS - 1)) == 0:
            st = _stop_check(S, P, Q, I)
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


#: predict as a function of its own for rebuild (N calls per sync, the call costs nothing
#: there): inlined, it would be a second copy of the whole prediction to compile. Copies
#: under names of their own (_specialised) get cache files of their own.
_predict_call = _specialised(predict.py_func, "_predict_call")
run_block = _specialised(_run_block, "run_block")
run_block_lookahead = _specialised(_run_block, "run_block_lookahead", LOOKAHEAD=True)


@njit(**NO_NRT)
def positions_at(t_abs, D, S, Q, outx, outy, outvx, outvy):
    """Positions (and velocities) of all disks at absolute time t_abs (no state change)."""
    t = t_abs - S[S_TBASE]
    for i in range(Q[Q_N]):
        dt = t - D[i * ND + TL]
        outx[i] = D[i * ND + RX] + D[i * ND + VX] * dt
        outy[i] = D[i * ND + RY] + D[i * ND + VY] * dt
        outvx[i] = D[i * ND + VX]
        outvy[i] = D[i * ND + VY]
