"""The event queue of the MD: the particle with the earliest event, under arbitrary updates.

Every particle k = 0..N (N is the piston) owns one event at time ``et[k]``. The queue is two
levels deep, three above SUPER_N particles:

* the particles are split into blocks of ``B = 2**bsh`` consecutive indices (bsh from
  :func:`block_shift`, stored in ``hh[0]``); each block keeps its earliest time ``bt[b]`` and the
  particle that has it ``hb[2 b + ARG]``;
* above SUPER_N particles the blocks are grouped in superblocks of 32 consecutive blocks
  (:func:`super_shift`), each keeping its earliest block minimum and that block, in the same
  arrays after the blocks (:func:`allocate`);
* an indexed 8-ary min-heap orders the blocks (the superblocks, when there are) by their
  minima (``hh``: (time, element) pairs interleaved in one float array, ``hb[2 e + SLOT]`` the
  slot of element e).

Why: the disks are renumbered in cell order at every sync point, so a block is a compact patch
of space and a collision touches one or two blocks; only a change of a block's minimum reaches
the heap, which is N / B long. An update of a particle that is not its block's minimum and
stays above it costs two compares; the particle that was the minimum (always the case for the
event just processed) rescans its block, B contiguous doubles. At N = 1e6 a heap over the
31,250 blocks (500 KB) does not stay cached while the disks' rows stream through the L2, so the
sift-down after every event would miss; the superblocks' heap has 977 slots and stays cached,
and the event's superblock rescan reads 4 lines requested an event early.

Slot k of the heap (root 0, children 8k+1..8k+8) has its key at hh[2 (k + HOFF)] and its
element (block or superblock) at hh[2 (k + HOFF) + 1], an int64 stored in the float array by
its bits (intrinsics.float_bits, read back with int_bits: a move, not a float -> int conversion
on the path of every heap write); with HOFF = 3 the eight children of a slot fill two adjacent
64-byte-aligned lines (the engine aligns hh). hb is one flat int64 array (block b at 2 b,
2 b + 1: a shift, where a 2-d index would multiply by a stride read from memory).
Ties are broken by position (the lower particle index in a block scan, the heap's own order
between blocks), so the order of events is a function of the state: runs are reproducible.

This module is inlined into the cached kernels of md/; the cache directory is keyed by every
source of md/ (jit_cache.py), so an edit here recompiles them.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from piston_cli.md.intrinsics import first_min16, first_min32, float_bits, int_bits, prefetch, ux

INF = math.inf

#: options of these kernels: no allocation, hence no reference counting (kernel.NO_NRT)
_OPTS = dict(cache=True, error_model="numpy", _nrt=False)

HOFF = 3
HSH = 3
HAR = 1 << HSH
SLOT, ARG = 0, 1
#: the header, hh[0:2 HOFF] (not heap slots), holds integers by their bits as the heap's blocks
#: are: the block shift, the superblock shift (0: no superblocks), the element number of
#: superblock 0 and the number of heap slots
BSH_AT, SSH_AT, SB0_AT, NH_AT = 0, 1, 2, 3
#: above this many particles the heap orders superblocks of 2**SUPER_SHIFT blocks
SUPER_N = 1 << 18
SUPER_SHIFT = 5  # the superblock rescan is intrinsics.first_min32: 32 blocks


def block_shift(n: int) -> int:
    """log2 of the block length for n particles: 16 up to 2**18 particles, 32 above.

    Small N takes the shorter rescan (the heap over N/16 blocks is in L1 anyway); large N the
    smaller heap (over the blocks of 32 it stays inside L2). Both sizes are rescanned by a
    vector tree (first_min16, first_min32)."""
    return 4 if n <= (1 << 18) else 5


def super_shift(n: int) -> int:
    """log2 of the superblock length (in blocks) for n particles: none (0) up to SUPER_N
    particles, 32 blocks above.

    Why: the event just processed always moves its block's minimum later, and a heap over the
    31,250 blocks of N = 1e6 would sift it down ~5 levels, each two lines that the rows
    streaming through the L2 have evicted. Over superblocks the heap has 977 slots (16 KB, it
    stays cached), and the superblock's 32 block minima that the event rescans are 4 contiguous
    lines, requested an event early like its block (queue_prefetch_block)."""
    return SUPER_SHIFT if n > SUPER_N else 0


def n_blocks(n: int, bsh: int) -> int:
    """Blocks of 2**bsh for n particles."""
    return (n + (1 << bsh) - 1) >> bsh


def allocate(n: int, aligned_zeros, bsh: int | None = None, ssh: int | None = None):
    """(hh, hb, bt) for a queue of n particles; ``aligned_zeros(size)`` returns a 64-byte-aligned
    float array; bsh: the block shift (default :func:`block_shift`); ssh: the superblock shift
    (default :func:`super_shift`).

    Elements 0..nb-1 of bt and hb are the blocks. With superblocks (ssh > 0) the blocks are
    padded to a whole number of superblocks (padding blocks hold no particle: time inf), and
    element sb0 + s (sb0 the padded number of blocks) is superblock s: bt its earliest time,
    hb[2 e + ARG] the block that has it, hb[2 e + SLOT] its heap slot. The heap holds blocks
    without superblocks and superblocks with them."""
    bsh = block_shift(n) if bsh is None else bsh
    ssh = super_shift(n) if ssh is None else ssh
    nb = n_blocks(n, bsh)
    if ssh not in (0, SUPER_SHIFT):
        raise ValueError(f"superblock shift {ssh}: 0 or {SUPER_SHIFT}")
    if ssh > 0:
        nbp = n_blocks(nb, ssh) << ssh
        nh = nbp >> ssh
        ne = nbp + nh
    else:
        nbp = nb
        nh = nb
        ne = nb
    hh = aligned_zeros(2 * (nh + HOFF) + 8)
    head = hh.view(np.int64)
    head[BSH_AT] = bsh
    head[SSH_AT] = ssh
    head[SB0_AT] = nbp
    head[NH_AT] = nh
    # aligned: a superblock's 32 minima are 4 whole lines
    bt = aligned_zeros(ne)
    bt[:] = np.inf
    return hh, np.zeros(2 * ne, np.int64), bt


def n_queue_blocks(hh) -> int:
    """The number of heap slots of a queue (its blocks, or superblocks when it has them)."""
    return int(hh.view(np.int64)[NH_AT])


def queue_super_shift(hh) -> int:
    """The superblock shift of a queue (0: none)."""
    return int(hh.view(np.int64)[SSH_AT])


def queue_super_base(hh) -> int:
    """The element number of superblock 0 (the padded number of blocks)."""
    return int(hh.view(np.int64)[SB0_AT])


def queue_block_shift(hh) -> int:
    """The block shift of a queue."""
    return int(hh.view(np.int64)[BSH_AT])


def slot_block(hh, k: int) -> int:
    """The block in heap slot k."""
    return int(hh.view(np.int64)[2 * (k + HOFF) + 1])


# ------------------------------------------------------------------ heap over the blocks
@njit(**_OPTS, inline="always")
def _heap_set(k, t, b, hh, hb):
    """Put (t, b) into heap slot k and record the slot of block b."""
    pk = 2 * (k + HOFF)
    hh[ux(pk)] = t
    hh[ux(pk + 1)] = float_bits(b)
    hb[ux(2 * b + SLOT)] = k


@njit(**_OPTS, inline="always")
def _sift_up(k, t, b, hh, hb):
    while k > 0:
        p = (k - 1) >> HSH
        pp = 2 * (p + HOFF)
        tp = hh[ux(pp)]
        if tp <= t:
            break
        _heap_set(k, tp, int_bits(hh[ux(pp + 1)]), hh, hb)
        k = p
    _heap_set(k, t, b, hh, hb)


@njit(**_OPTS, inline="always")
def _sift_down(k, t, b, n, hh, hb):
    while True:
        c = (k << HSH) + 1
        if c >= n:
            break
        pc = 2 * (c + HOFF)
        m = c
        tm = hh[ux(pc)]
        if c + (HAR - 1) < n:
            for q in range(1, HAR):
                tq = hh[ux(pc + 2 * q)]
                if tq < tm:
                    m = c + q
                    tm = tq
        else:
            for c2 in range(c + 1, n):
                t2 = hh[ux(2 * (c2 + HOFF))]
                if t2 < tm:
                    m = c2
                    tm = t2
        if tm >= t:
            break
        _heap_set(k, tm, int_bits(hh[ux(2 * (m + HOFF) + 1)]), hh, hb)
        k = m
    _heap_set(k, t, b, hh, hb)


@njit(**_OPTS, inline="always")
def _heap_key_changed(b, hh, hb, bt):
    """Restore the heap after bt[b] changed (either direction)."""
    k = hb[ux(2 * b + SLOT)]
    t = bt[ux(b)]
    if k > 0 and hh[ux(2 * (((k - 1) >> HSH) + HOFF))] > t:
        _sift_up(k, t, b, hh, hb)
    else:
        _sift_down(k, t, b, int_bits(hh[NH_AT]), hh, hb)


# ------------------------------------------------------------------ blocks
@njit(**_OPTS, inline="always")
def _block_scan(b, bsh, et, hb, bt):
    """Recompute the minimum of block b (of 2**bsh particles) from et."""
    lo = b << bsh
    hi = min(lo + (1 << bsh), et.shape[0])
    if hi - lo == 16:
        # a vector tree, no branches (intrinsics.first_min16; the lowest index on a tie, as the
        # loop below)
        q, m = first_min16(et, ux(lo))
        a = lo + q
    elif hi - lo == 32:
        q, m = first_min32(et, ux(lo))
        a = lo + q
    else:
        m = et[ux(lo)]
        a = lo
        for k in range(lo + 1, hi):
            if et[ux(k)] < m:
                m = et[ux(k)]
                a = k
    bt[ux(b)] = m
    hb[ux(2 * b + ARG)] = a


@njit(**_OPTS, inline="always")
def _super_scan(e, lo, hb, bt):
    """Recompute the minimum of superblock e (blocks lo .. lo + 31) from the block minima."""
    q, m = first_min32(bt, ux(lo))
    bt[ux(e)] = m
    hb[ux(2 * e + ARG)] = lo + q


@njit(**_OPTS, inline="always")
def _super_lower(e, b, t, hh, hb, bt):
    """Superblock e's minimum falls to t, block b's (t < bt[e])."""
    bt[ux(e)] = t
    hb[ux(2 * e + ARG)] = b
    _sift_up(hb[ux(2 * e + SLOT)], t, e, hh, hb)


@njit(**_OPTS, inline="always")
def _block_lowered(b, t, hh, hb, bt):
    """Block b's minimum was lowered to t (bt[b] == t): restore the levels above it."""
    ssh = int_bits(hh[SSH_AT])
    if ssh == 0:
        _sift_up(hb[ux(2 * b + SLOT)], t, b, hh, hb)
    else:
        e = int_bits(hh[SB0_AT]) + (b >> ssh)
        if t < bt[ux(e)]:
            _super_lower(e, b, t, hh, hb, bt)


@njit(**_OPTS, inline="always")
def _block_changed(b, hh, hb, bt):
    """Block b's minimum changed, in either direction: restore the levels above it."""
    ssh = int_bits(hh[SSH_AT])
    if ssh == 0:
        _heap_key_changed(b, hh, hb, bt)
    else:
        e = int_bits(hh[SB0_AT]) + (b >> ssh)
        t = bt[ux(b)]
        if t < bt[ux(e)]:
            _super_lower(e, b, t, hh, hb, bt)
        elif hb[ux(2 * e + ARG)] == b:
            # the superblock's minimum moved: rescan its 32 block minima (either direction,
            # as for a block)
            t0 = bt[ux(e)]
            _super_scan(e, (b >> ssh) << ssh, hb, bt)
            if bt[ux(e)] != t0:
                _heap_key_changed(e, hh, hb, bt)


@njit(**_OPTS, inline="always")
def queue_update(idx, et, hh, hb, bt):
    """Restore the queue after et[idx] changed (either direction)."""
    bsh = int_bits(hh[BSH_AT])
    b = idx >> bsh
    t = et[ux(idx)]
    if t < bt[ux(b)]:
        bt[ux(b)] = t
        hb[ux(2 * b + ARG)] = idx
        _block_lowered(b, t, hh, hb, bt)
    elif hb[ux(2 * b + ARG)] == idx:
        # the minimum's particle moved later: rescan. The new minimum is usually later too,
        # but can be earlier if another particle of the block changed and is not re-queued yet
        # (the loop lowers the piston's event while it re-queues a disk): either direction
        t0 = bt[ux(b)]
        _block_scan(b, bsh, et, hb, bt)
        if bt[ux(b)] != t0:
            _block_changed(b, hh, hb, bt)


@njit(**_OPTS, inline="always")
def queue_lower(idx, et, hh, hb, bt):
    """Restore the queue after et[idx] decreased (or stayed): queue_update's first branch only,
    which is all a decrease can need (if idx was its block's minimum it still is, at the lower
    time). For the deferred crossings (kernel.run_tick), whose event changes are all earlier
    events: a small inlined copy, where the whole update is a call (its block rescan and
    sift-down, inlined there, tripled run_tick's compile time)."""
    b = idx >> int_bits(hh[BSH_AT])
    t = et[ux(idx)]
    if t < bt[ux(b)]:
        bt[ux(b)] = t
        hb[ux(2 * b + ARG)] = idx
        _block_lowered(b, t, hh, hb, bt)


@njit(**_OPTS, inline="always")
def _prefetch_block_lines(b, bsh, et):
    """Request the cache lines of block b (2**bsh elements) of ``et`` (or of ``bt``: a
    superblock's block minima)."""
    lo = b << bsh
    last = et.shape[0] - 1
    for k in range(0, 1 << bsh, 8):
        prefetch(et, min(lo + k, last))


@njit(**_OPTS, inline="always")
def queue_prefetch_block(idx, et, hh, bt):
    """Request the cache lines of particle idx's block of ``et`` and of its superblock's block
    minima (the event loop knows the next event's particle one event early; at N = 1e6 their
    rescans would otherwise start with a DRAM miss)."""
    bsh = int_bits(hh[BSH_AT])
    b = idx >> bsh
    _prefetch_block_lines(b, bsh, et)
    ssh = int_bits(hh[SSH_AT])
    if ssh > 0:
        _prefetch_block_lines(b >> ssh, ssh, bt)  # the superblock's block minima


@njit(**_OPTS, inline="always")
def queue_prefetch_record(idx, hh, hb):
    """Request the line of particle idx's block record (hb), which queue_prefetch_rescan reads."""
    prefetch(hb, 2 * (idx >> int_bits(hh[BSH_AT])))


@njit(**_OPTS, inline="always")
def queue_prefetch_rescan(idx, et, hh, hb):
    """Request the cache lines of particle idx's block of ``et`` only if idx is its block's
    minimum, the one case in which its update rescans the block (for the look-ahead's partner of
    the next event: a rescan from DRAM is slow, while requesting the 4 lines for every partner
    would cost more than it hides). Reads the block record: request it one stage earlier
    (queue_prefetch_record)."""
    bsh = int_bits(hh[BSH_AT])
    b = idx >> bsh
    if hb[ux(2 * b + ARG)] == idx:
        _prefetch_block_lines(b, bsh, et)


@njit(**_OPTS, inline="always")
def queue_top(hh, hb):
    """(particle, time) of the earliest event."""
    return _element_particle(int_bits(hh[2 * HOFF + 1]), hh, hb), hh[2 * HOFF]


@njit(**_OPTS, inline="always")
def _element_particle(e, hh, hb):
    """The particle with the earliest event of heap element e (a block, or a superblock)."""
    a = hb[ux(2 * e + ARG)]
    if int_bits(hh[SSH_AT]) > 0:
        a = hb[ux(2 * a + ARG)]
    return a


@njit(**_OPTS, inline="always")
def _earliest_slot(lo, hi, m, tm, hh):
    """The earliest of heap slots lo..hi-1 and slot m (at time tm): (slot, time)."""
    for c in range(lo, hi):
        tc = hh[ux(2 * (c + HOFF))]
        if tc < tm:
            tm = tc
            m = c
    return m, tm


@njit(**_OPTS, inline="always")
def queue_runner_up(hh, hb):
    """The particle with the earliest event of the runner-up block (the root's earliest child):
    most often the event after the current one, so the loop can request its rows early.
    Returns the root block's particle when there is a single block."""
    m = _earliest_slot(1, min(HAR + 1, int_bits(hh[NH_AT])), 0, INF, hh)[0]
    return _element_particle(int_bits(hh[ux(2 * (m + HOFF) + 1)]), hh, hb)


@njit(**_OPTS, inline="always")
def _earliest_three(lo, hi, hh):
    """The three earliest of heap slots lo..hi-1, in order: (slot, time) x 3 flattened; slot 0
    at time inf where there are fewer. A tie keeps the lower slot first."""
    a1 = 0
    t1 = INF
    a2 = 0
    t2 = INF
    a3 = 0
    t3 = INF
    for c in range(lo, hi):
        tc = hh[ux(2 * (c + HOFF))]
        if tc < t1:
            a3, t3, a2, t2, a1, t1 = a2, t2, a1, t1, c, tc
        elif tc < t2:
            a3, t3, a2, t2 = a2, t2, c, tc
        elif tc < t3:
            a3, t3 = c, tc
    return a1, t1, a2, t2, a3, t3


@njit(**_OPTS, inline="always")
def queue_next_two(hh, hb):
    """Particles of the blocks with the second- and third-earliest minima: the root's earliest
    child c1, and the earlier of the root's second-earliest child and c1's earliest child (in a
    heap the third is a child of the root or of the second). At large N, where the top block
    holds only the earliest event, these are the next two events' particles. Used only to
    request rows early; returns the root's particle where a level is missing."""
    n = int_bits(hh[NH_AT])
    # the root's two earliest children: a loop of its own (_earliest_three's third would not
    # be optimised away)
    m1 = 0
    t1 = INF
    m2 = 0
    t2 = INF
    for c in range(1, min(HAR + 1, n)):
        tc = hh[ux(2 * (c + HOFF))]
        if tc < t1:
            m2, t2, m1, t1 = m1, t1, c, tc
        elif tc < t2:
            m2, t2 = c, tc
    c0 = (m1 << HSH) + 1
    m2 = _earliest_slot(c0, min(c0 + HAR, n), m2, t2, hh)[0]
    return (_element_particle(int_bits(hh[ux(2 * (m1 + HOFF) + 1)]), hh, hb),
            _element_particle(int_bits(hh[ux(2 * (m2 + HOFF) + 1)]), hh, hb))


@njit(**_OPTS, inline="always")
def queue_fourth(hh, hb):
    """The particle of the block (superblock) with the fourth-earliest minimum: the look-ahead's
    guess when one of the three earliest events is void (lookahead.py, a collision's mirror image).
    In a heap the k-th earliest is a child of the root or of one of the 2nd..(k-1)-th: here the
    root's three earliest children a1 < a2 < a3 and a1's two earliest b1 < b2 decide the third
    (a2 or b1), and the fourth is the earliest of the two left and the third's children. Used
    only to request rows early (a tie may name either of the tied elements); the root's
    particle where the heap is too small."""
    n = int_bits(hh[NH_AT])
    a1, t1, a2, t2, a3, t3 = _earliest_three(1, min(HAR + 1, n), hh)
    c0 = (a1 << HSH) + 1
    b1, u1, b2, u2 = _earliest_three(c0, min(c0 + HAR, n), hh)[:4]
    if t2 <= u1:  # the third is a2 (none if a2 is 0: the range below is then empty)
        m, tm = (a3, t3) if t3 <= u1 else (b1, u1)
        lo = (a2 << HSH) + 1 if a2 > 0 else n
    else:  # the third is b1
        m, tm = (a2, t2) if t2 <= u2 else (b2, u2)
        lo = (b1 << HSH) + 1
    m = _earliest_slot(lo, min(lo + HAR, n), m, tm, hh)[0]
    return _element_particle(int_bits(hh[ux(2 * (m + HOFF) + 1)]), hh, hb)


@njit(**_OPTS)
def queue_build(et, hh, hb, bt):
    """Build the queue from et (all particles)."""
    n = et.shape[0]
    bsh = int_bits(hh[BSH_AT])
    ssh = int_bits(hh[SSH_AT])
    nh = int_bits(hh[NH_AT])
    nb = (n + (1 << bsh) - 1) >> bsh
    for b in range(nb):
        _block_scan(b, bsh, et, hb, bt)
        if ssh == 0:
            hh[ux(2 * (b + HOFF))] = bt[ux(b)]
            hh[ux(2 * (b + HOFF) + 1)] = float_bits(b)
            hb[ux(2 * b + SLOT)] = b
    if ssh > 0:
        sb0 = int_bits(hh[SB0_AT])
        for b in range(nb, sb0):  # padding: no particle, never a minimum below inf
            bt[ux(b)] = INF
            hb[ux(2 * b + ARG)] = n - 1
        for k in range(nh):
            e = sb0 + k
            _super_scan(e, k << ssh, hb, bt)
            hh[ux(2 * (k + HOFF))] = bt[ux(e)]
            hh[ux(2 * (k + HOFF) + 1)] = float_bits(e)
            hb[ux(2 * e + SLOT)] = k
    for k in range((nh - 2) >> HSH, -1, -1):
        pk = 2 * (k + HOFF)
        _sift_down(k, hh[ux(pk)], int_bits(hh[ux(pk + 1)]), nh, hh, hb)
