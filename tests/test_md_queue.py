"""The MD's event queue (piston_cli/md/queue.py) against a brute-force minimum.

The event loop relies on queue_top being the earliest event after any sequence of updates, in
either direction, including updates whose et changed while another particle of the same block
was updated first (the piston's pending event in the loop's tail).
"""

import functools

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from piston_cli.md import queue as Q


def _zeros(n):
    return np.zeros(n)


def _elements(hh):
    """The heap's elements: the blocks, or the superblocks (their numbers in bt and hb)."""
    first = Q.queue_super_base(hh) if Q.queue_super_shift(hh) else 0
    return range(first, first + Q.n_queue_blocks(hh))


def _particle(e, hh, hb):
    """The particle with the earliest event of heap element e."""
    a = hb[2 * e + Q.ARG]
    return hb[2 * a + Q.ARG] if Q.queue_super_shift(hh) else a


def _check(et, hh, hb, bt):
    idx, t = Q.queue_top(hh, hb)
    assert t == et.min()
    assert et[idx] == t
    # every block's minimum, every superblock's, and the heap order
    bsh = Q.queue_block_shift(hh)
    ssh = Q.queue_super_shift(hh)
    nb = Q.n_blocks(et.size, bsh)
    for b in range(nb):
        lo, hi = b << bsh, min((b + 1) << bsh, et.size)
        assert bt[b] == et[lo:hi].min()
        assert lo <= hb[2 * b + Q.ARG] < hi and et[hb[2 * b + Q.ARG]] == bt[b]
    if ssh:
        sb0 = Q.queue_super_base(hh)
        assert sb0 == Q.n_queue_blocks(hh) << ssh >= nb
        assert np.all(bt[nb:sb0] == np.inf)  # padding blocks
        for e in _elements(hh):
            lo = (e - sb0) << ssh
            assert bt[e] == bt[lo:lo + (1 << ssh)].min()
            assert lo <= hb[2 * e + Q.ARG] < lo + (1 << ssh) and bt[hb[2 * e + Q.ARG]] == bt[e]
    else:
        assert Q.n_queue_blocks(hh) == nb
    for e in _elements(hh):
        k = hb[2 * e + Q.SLOT]
        assert Q.slot_block(hh, k) == e and hh[2 * (k + Q.HOFF)] == bt[e]
        if k > 0:
            p = (k - 1) >> Q.HSH
            assert hh[2 * (p + Q.HOFF)] <= bt[e]


@pytest.mark.parametrize("ssh", [0, Q.SUPER_SHIFT])
@pytest.mark.parametrize("bsh", [1, 4, 5])
@pytest.mark.parametrize("n", [1, 2, 15, 16, 17, 31, 32, 33, 257, 1000, 5000])
def test_random_updates_keep_the_minimum(n, bsh, ssh):
    """With superblocks (ssh > 0) blocks of 2 give heaps of up to 79 superblocks (two levels
    below the root) and padded last superblocks."""
    rng = np.random.default_rng(n)
    et = rng.exponential(size=n)
    hh, hb, bt = Q.allocate(n, _zeros, bsh, ssh)
    Q.queue_build(et, hh, hb, bt)
    _check(et, hh, hb, bt)
    for step in range(3000):
        top, t = Q.queue_top(hh, hb)
        # the event loop: the top moves later, a random partner anywhere, sometimes to inf
        et[top] = t + rng.exponential()
        Q.queue_update(top, et, hh, hb, bt)
        j = int(rng.integers(n))
        et[j] = np.inf if rng.random() < 0.05 else t + rng.exponential()
        Q.queue_update(j, et, hh, hb, bt)
        if step % 97 == 0:
            _check(et, hh, hb, bt)
    _check(et, hh, hb, bt)


@pytest.mark.parametrize("ssh", [0, Q.SUPER_SHIFT])
@pytest.mark.parametrize("bsh", [1, 4, 5])
@pytest.mark.parametrize("n", [1, 17, 1000])
def test_lowering_an_event_equals_the_whole_update(n, bsh, ssh):
    """queue_lower (the deferred crossings' decrease-only update) leaves the queue exactly as
    queue_update would, for decreases to any time (an equal one, one below the block's minimum
    or the global one) interleaved with the loop's pop-and-reschedule."""
    rng = np.random.default_rng(n + bsh)
    et = rng.exponential(size=n)
    hh, hb, bt = Q.allocate(n, _zeros, bsh, ssh)
    Q.queue_build(et, hh, hb, bt)
    ref = [a.copy() for a in (et, hh, hb, bt)]
    for step in range(3000):
        top, t = Q.queue_top(hh, hb)
        for e, h, b, tb in ((et, hh, hb, bt), ref):
            e[top] = t + 1.0 + (step % 7)
            Q.queue_update(top, e, h, b, tb)
        j = int(rng.integers(n))
        new = et[j] if rng.random() < 0.2 else t + rng.random() * (et[j] - t)
        et[j] = ref[0][j] = new
        Q.queue_lower(j, et, hh, hb, bt)
        Q.queue_update(j, *ref)
        assert all(np.array_equal(a, r) for a, r in zip((et, hh, hb, bt), ref))
    _check(et, hh, hb, bt)


@settings(max_examples=200, deadline=None)
@given(st.sampled_from([(1, 0), (4, 0), (1, Q.SUPER_SHIFT)]),
       st.lists(st.tuples(st.integers(0, 99), st.floats(0, 3, allow_nan=False),
                          st.integers(0, 99), st.floats(0, 3, allow_nan=False)), max_size=60))
def test_two_pending_changes_in_one_block(shifts, ops):
    """Two particles change before either is updated (the loop's piston event may be lowered
    while a disk of its block is re-queued): after both updates the queue is exact. Blocks of 2
    give a heap of 50 blocks (two levels below the root), blocks of 16 one of 7; superblocks of
    32 blocks of 2, two superblocks."""
    n = 100
    et = np.linspace(1.0, 2.0, n)
    hh, hb, bt = Q.allocate(n, _zeros, *shifts)
    Q.queue_build(et, hh, hb, bt)
    for i, ti, j, tj in ops:
        et[i] = ti
        et[j] = tj
        Q.queue_update(i, et, hh, hb, bt)
        Q.queue_update(j, et, hh, hb, bt)
        _check(et, hh, hb, bt)


def _element_of(a, hh):
    """The heap element (block or superblock) that particle a belongs to."""
    b = a >> Q.queue_block_shift(hh)
    ssh = Q.queue_super_shift(hh)
    return Q.queue_super_base(hh) + (b >> ssh) if ssh else b


@pytest.mark.parametrize("bsh, ssh", [(4, 0), (1, Q.SUPER_SHIFT)])
def test_runner_up_is_the_second_block_minimum(bsh, ssh):
    rng = np.random.default_rng(5)
    n = 500
    et = rng.exponential(size=n)
    hh, hb, bt = Q.allocate(n, _zeros, bsh, ssh)
    Q.queue_build(et, hh, hb, bt)
    for step in range(200):
        top, t = Q.queue_top(hh, hb)
        e_top = _element_of(top, hh)
        others = [e for e in _elements(hh) if e != e_top]
        e2 = min(others, key=lambda e: (bt[e], hb[2 * e + Q.SLOT]))
        r = Q.queue_runner_up(hh, hb)
        e_r = _element_of(r, hh)
        assert e_r != e_top and _particle(e_r, hh, hb) == r and bt[e_r] == bt[e2]
        et[top] = t + rng.exponential()
        Q.queue_update(top, et, hh, hb, bt)


@pytest.mark.parametrize("ssh", [0, Q.SUPER_SHIFT])
@pytest.mark.parametrize("n", [16 * 1, 16 * 3, 16 * 17, 16 * 33, 16 * 160, 4000])
def test_next_two_are_the_second_and_third_block_minima(n, ssh):
    """queue_next_two (the look-ahead's guesses for the next two events) names the particles of
    the blocks with the second- and third-earliest minima, queue_fourth that of the fourth: in a
    heap the k-th is a child of the root or of the 2nd..(k-1)-th. Distinct random times, heaps
    of 1 to 250 blocks (incomplete last levels: the child ranges must stop at the heap's end),
    the queue updated as in the loop."""
    rng = np.random.default_rng(n)
    et = rng.exponential(size=n)
    # with superblocks: blocks of 2, so that the same sizes give 1 to 63 superblocks
    hh, hb, bt = Q.allocate(n, _zeros, 1 if ssh else None, ssh)
    Q.queue_build(et, hh, hb, bt)
    els = np.array(_elements(hh))
    for step in range(300):
        top, t = Q.queue_top(hh, hb)
        order = els[np.argsort(bt[els], kind="stable")]
        assert order[0] == _element_of(top, hh)
        r1, r2 = Q.queue_next_two(hh, hb)
        r3 = Q.queue_fourth(hh, hb)
        if order.size >= 4:
            assert r3 == _particle(order[3], hh, hb)
        if order.size >= 3:
            assert (r1, r2) == (_particle(order[1], hh, hb), _particle(order[2], hh, hb))
        elif order.size == 2:
            assert r1 == _particle(order[1], hh, hb)
        else:  # a single element: the root's particle
            assert r1 == r2 == r3 == top
        if order.size < 4:  # too few elements: some element's particle, never a wrong index
            assert r3 in [_particle(e, hh, hb) for e in order]
        et[top] = t + rng.exponential()
        Q.queue_update(top, et, hh, hb, bt)
        j = int(rng.integers(n))
        et[j] = t + rng.exponential()
        Q.queue_update(j, et, hh, hb, bt)


def test_rescan_that_finds_a_lower_pending_time_moves_the_block_up():
    """The block's minimum rises (its particle was re-queued later) while another particle of
    the block already got an earlier time that is not queued yet: the rescan finds that lower
    time and the block must move up the heap, not down."""
    n = 4 << 5
    et = np.arange(n, dtype=float) + 10.0  # block 0 earliest, block 3 latest (a leaf)
    hh, hb, bt = Q.allocate(n, _zeros, 5)
    Q.queue_build(et, hh, hb, bt)
    b = 3
    a = hb[2 * b + Q.ARG]
    et[a + 1] = 0.5  # pending: not yet updated
    et[a] = 1e3
    Q.queue_update(a, et, hh, hb, bt)
    Q.queue_update(a + 1, et, hh, hb, bt)
    _check(et, hh, hb, bt)
    assert Q.queue_top(hh, hb) == (a + 1, 0.5)


def test_prefetch_intrinsic_emits_llvm_prefetch_and_changes_nothing():
    from numba import njit

    from piston_cli.md.intrinsics import prefetch

    @njit(cache=False, _nrt=False)
    def gather(A, idx):
        s = 0.0
        for k in range(idx.shape[0]):
            prefetch(A, idx[k])
            s += A[idx[k]]
        return s

    rng = np.random.default_rng(1)
    A = rng.random(4096)
    idx = rng.integers(0, A.size, 300)
    assert gather(A, idx) == pytest.approx(A[idx].sum(), rel=1e-12)
    assert "@llvm.prefetch" in gather.inspect_llvm(gather.signatures[0])


def test_unsigned_index_reads_and_writes_the_same_elements_without_wrap_around():
    """A[ux(k)] is A[k] for k >= 0, for int64 and int32 indices, read and written, in 1-d and
    2-d arrays; and it does not wrap a negative index around (the reason it exists): A[ux(-1)]
    of a view into a larger buffer is the element just before the view, where A[-1] is its
    last one. (tests/test_md_bounds.py runs the event loop with numba's bounds checks.)"""
    from numba import njit

    from piston_cli.md.intrinsics import ux

    @njit(cache=False, _nrt=False)
    def plain(A, B, idx):
        s = 0.0
        for k in range(idx.shape[0]):
            A[idx[k]] += 1.0
            s += A[idx[k]] * B[1, idx[k]]
        return s

    @njit(cache=False, _nrt=False)
    def unsigned(A, B, idx):
        s = 0.0
        for k in range(idx.shape[0]):
            A[ux(idx[k])] += 1.0
            s += A[ux(idx[k])] * B[ux(1), ux(idx[k])]
        return s

    rng = np.random.default_rng(2)
    A = rng.random(1000)
    B = rng.random((2, 1000))
    for dtype in (np.int64, np.int32):
        idx = rng.integers(0, A.size, 300).astype(dtype)
        A1, A2 = A.copy(), A.copy()
        assert unsigned(A2, B, idx) == plain(A1, B, idx)
        assert np.array_equal(A1, A2) and not np.array_equal(A1, A)

    @njit(cache=False, _nrt=False)
    def at(A, k):
        return A[k], A[ux(k)]

    buf = np.arange(16.0)
    assert at(buf[8:], -1) == (15.0, 7.0)


@functools.cache
def _first_min_kernels():
    """Jitted callers of first_min16 and first_min32, compiled once for all examples."""
    from numba import njit

    from piston_cli.md.intrinsics import first_min16, first_min32

    @njit(cache=False, _nrt=False)
    def f16(A, k):
        return first_min16(A, k)

    @njit(cache=False, _nrt=False)
    def f32(A, k):
        return first_min32(A, k)

    return f16, f32


@settings(max_examples=300, deadline=None)
@given(st.sampled_from([16, 32]).flatmap(lambda n: st.lists(
           st.sampled_from([0.0, -1.5, 2.0, 3.0, 1e-300, 7.25, np.inf]), min_size=n, max_size=n)),
       st.integers(0, 8))
def test_first_min_is_the_first_minimum(values, offset):
    """first_min16(A, k) and first_min32 are (argmin, min) of A[k : k + 16] (32), the first
    position on a tie (values drawn from a few, so ties are common; inf included), at any
    offset into the array."""
    f16, f32 = _first_min_kernels()
    n = len(values)
    A = np.full(offset + n + 3, -7.0)  # smaller values outside the window must not count
    A[offset:offset + n] = values
    p, m = (f16 if n == 16 else f32)(A, offset)
    w = np.array(values)
    assert (p, m) == (int(np.argmin(w)), w.min())


def test_lookahead_prefetch_leaves_the_trajectory_unchanged():
    """The large-N loop and its prefetch pipeline (Q_LOOKAHEAD, on above kernel.LOOKAHEAD_N
    disks) forced on for a small scene with a moving piston: bit-identical state and counters
    to the run without it."""
    from md_loop import run_loop
    from piston_cli.md import kernel as K

    scene = dict(N1=120, N2=80, alpha=0.9, M=20.0, Lx=40.0, Ly=20.0, T1=1.0, T2=0.5,
                 t_end=200.0, seed=4, record={"per_decade": 5})
    out = []
    for flag in (0, 1):
        eng = run_loop(scene, flag)
        # compared bit for bit (D holds the integer link column as int64 bits: -1 is a NaN)
        out.append((eng.D.view(np.int64).copy(), eng.S.copy(), eng.I.copy()))
    assert out[0][2][K.I_COLL] > 1000 and out[0][2][K.I_PCOLL] > 10
    # the two loops really differ in their frozen constant (kernel._specialised)
    assert not K.run_block.py_func.__globals__["LOOKAHEAD"]
    assert K.run_block_lookahead.py_func.__globals__["LOOKAHEAD"]
    assert len(K.run_block_lookahead.signatures) == 1
    for a, b in zip(out[0], out[1]):
        assert np.array_equal(a, b)


@pytest.mark.parametrize("bsh", [1, 4])
def test_superblock_queue_leaves_the_trajectory_unchanged(monkeypatch, bsh):
    """The queue with superblocks (above queue.SUPER_N particles) forced on for a small scene
    with a moving piston, in both loops: the same events as the two-level queue, hence (in this
    scene) bit-identical disks and counters. Simultaneous events may come in another order (ties
    between blocks are broken by the heap's order, which is not the same in the two): that
    changes the running energy sums in S in their last bits (1e-13 relative seen in a scene of
    5,000 disks), and in other scenes it can swap two disks in a cell list (the link column of
    D; seen at 262,144 disks, positions and velocities equal)."""
    from md_loop import run_loop
    from piston_cli.md import kernel as K

    scene = dict(N1=120, N2=80, alpha=0.9, M=20.0, Lx=40.0, Ly=20.0, T1=1.0, T2=0.5,
                 t_end=200.0, seed=4, record={"per_decade": 5})

    def state(eng):
        return (eng.D.view(np.int64).copy(), eng.S.copy(), eng.I.copy())

    ref = state(run_loop(scene, 0))
    monkeypatch.setattr(Q, "SUPER_N", 0)
    monkeypatch.setattr(Q, "block_shift", lambda n: bsh)
    for flag in (0, 1):
        eng = run_loop(scene, flag)
        assert Q.queue_super_shift(eng.hh) == Q.SUPER_SHIFT
        assert Q.n_queue_blocks(eng.hh) == (4 if bsh == 1 else 1)
        D, S, I = state(eng)
        assert np.array_equal(D, ref[0]) and np.array_equal(I, ref[2])
        assert np.allclose(S, ref[1], rtol=1e-12, atol=0.0)
    assert ref[2][K.I_COLL] > 1000 and ref[2][K.I_PCOLL] > 10


def test_deferred_crossing_goes_to_the_first_tick_within_its_tolerance():
    """kernel.bucket_try: a crossing goes to the first tick at or after it, only if the disk is
    still inside its tolerance then and the tick is inside the ring; a disk almost at rest
    (crossing time far beyond any int64 tick) is refused, not wrapped into a wrong bucket."""
    from piston_cli.md import kernel as K

    N = 4
    bl = np.full(N * K.NB, -1, np.int64)
    bh = np.full(1024, -1, np.int64)
    P = np.zeros(K.NP)
    P[K.P_TAU], P[K.P_TAUINV] = 0.5, 2.0
    S = np.zeros(K.NS)
    S[K.S_TBUCKET] = np.inf
    I = np.zeros(K.NI, np.int64)
    I[K.I_KNEXT] = K.K_NONE
    assert not K.bucket_try(0, 0.0, 1e300, 0, 2e300, bl, bh, P, S, I)
    assert not K.bucket_try(0, 0.0, 600.0, 0, 1e9, bl, bh, P, S, I)  # tick 1200: past the ring
    assert np.all(bh == -1) and bl[0 * K.NB + K.BK] == -1 and S[K.S_TBUCKET] == np.inf
    # crossing at 1.2, tolerance until 2.0: tick 3 (t = 1.5)
    assert K.bucket_try(1, 0.0, 1.2, 2, 2.0, bl, bh, P, S, I)
    assert bl[1 * K.NB + K.BK] == 3 and bl[1 * K.NB + K.BD] == 2 and bh[3] == 1
    assert S[K.S_TBUCKET] == 1.5 and I[K.I_KNEXT] == 3
    # the tolerance ends before that tick: an exact event instead
    assert not K.bucket_try(2, 0.0, 1.2, 0, 1.4, bl, bh, P, S, I)
    # a later crossing joins a later bucket, the next tick stays 3; a second one in bucket 3
    # becomes its head and links to disk 1
    assert K.bucket_try(2, 0.0, 4.9, 1, 6.0, bl, bh, P, S, I)
    assert bl[2 * K.NB + K.BK] == 10 and I[K.I_KNEXT] == 3
    assert K.bucket_try(3, 0.0, 1.0, 3, 9.0, bl, bh, P, S, I)
    assert bh[2] == 3 and bl[3 * K.NB + K.BK] == 2 and I[K.I_KNEXT] == 2 and S[K.S_TBUCKET] == 1.0
