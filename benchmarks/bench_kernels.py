"""What one event is made of: the cost of the event loop's parts, each timed alone.

Run: .venv/bin/python benchmarks/bench_kernels.py [--N 10000]

A gas (area fractions 0.5 and 0.03, N disks, fixed wall) is run for a while and synchronised;
then each part of an event is called 2 million times on that state for disks in random order
(as the event loop meets them) and its mean cost printed in ns:

* full predict: a disk's new event from the 9 cells around it (the prediction after a collision
  or a stale event; its candidates timed four at a time, simd.py), and for comparison two
  parts of the scalar scan (kernel.scan_cell): walking the 9 cell lists only, and walking +
  pair times one candidate at a time;
* partial predict: the prediction after a cell crossing (3 new cells, cached best kept);
* queue cycle: take the earliest event, give it a later time, restore the queue (every event
  pays one of these), with and without looking up the runner-up block;
* cell move: unlink a disk from its cell list and link it again (a crossing pays one).

The event loop itself (bench_md.py) inlines all of these into one function, where they overlap
a little; the sum of the parts per collision still accounts for most of its cost (see
docs/performance.md). Nothing here changes the state's physics (predictions rewrite the events
they would rewrite anyway).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from numba import njit

from bench_md import engine_for, scene, step, warm_cpu
from piston_cli.md import kernel as K
from piston_cli.md.intrinsics import stack_i64
from piston_cli.md.engine import _aligned_zeros
from piston_cli.md import queue as Qm

CALLS = 2_000_000
#: the kernels timed here inline the engine's (predict, the queue) from outside md/, whose keyed
#: cache (md/jit_cache.py) would not cover them: they compile in seconds and are not cached.
OPTS = dict(K.NO_NRT, cache=False)


@njit(**OPTS)
def _full(order, md):
    D = md.disk_rows
    buf = stack_i64(40)  # K.SCAN_BUF_SIZE
    for i in order:
        buf[K.BUF_CELL] = -1  # each call a prediction of its own, as after a crossing
        K.predict(i, D[i * K.ND + K.TL], -1, buf, md)


@njit(**OPTS)
def _partial(order, md):
    D = md.disk_rows
    buf = stack_i64(40)  # K.SCAN_BUF_SIZE
    for i in order:
        buf[K.BUF_CELL] = -1  # each call a prediction of its own, as after a crossing
        K.predict(i, D[i * K.ND + K.TL], i & 3, buf, md)


@njit(cache=False, inline="always")
def _cell_of(i, G, Q):
    """Disk i's side, its grid's nx and ny, and its cell's column and row."""
    side = G[i * K.NG + K.SIDE]
    ny = Q[K.Q_NY + side]
    c = G[i * K.NG + K.CELL]
    cx = c // ny
    return side, Q[K.Q_NX + side], ny, cx, c - cx * ny


@njit(**OPTS)
def _walk(order, md):
    """The 9 cell lists of a full prediction, walked without evaluating the pairs."""
    DI, G, head, Q = md.disk_rows_i64, md.int_rows, md.cell_head, md.params_int
    acc = 0
    for i in order:
        side, nx, ny, cx, cy = _cell_of(i, G, Q)
        for ix in range(max(cx - 1, 0), min(cx + 2, nx)):
            for iy in range(max(cy - 1, 0), min(cy + 2, ny)):
                j = head[side, ix * ny + iy]
                while j >= 0:
                    acc += j
                    j = DI[j * K.ND + K.LNK]
    return acc


@njit(**OPTS)
def _scan(order, md):
    """The 9 cell lists walked with the pair times (no walls, crossings or writes)."""
    D, DI, G, head = md.disk_rows, md.disk_rows_i64, md.int_rows, md.cell_head
    P, Q = md.params_float, md.params_int
    acc = 0
    sigma2 = P[K.P_SIGMA] * P[K.P_SIGMA]
    for i in order:
        t = D[i * K.ND + K.TL]
        side, nx, ny, cx, cy = _cell_of(i, G, Q)
        best = np.inf
        bj = -1
        for ix in range(max(cx - 1, 0), min(cx + 2, nx)):
            for iy in range(max(cy - 1, 0), min(cy + 2, ny)):
                best, bj = K.scan_cell(i, head[side, ix * ny + iy], t, D[i * K.ND + K.RX],
                                        D[i * K.ND + K.RY], D[i * K.ND + K.VX],
                                        D[i * K.ND + K.VY], sigma2, best, bj, D, DI)
        acc += bj
    return acc


@njit(**OPTS)
def _cell_move(order, DI, G, head):
    for i in order:
        c = G[i * K.NG + K.CELL]
        K.cell_remove(i, DI, G, head)
        K.cell_insert(i, c, DI, G, head)


@njit(**OPTS)
def _queue_cycle(n, et, hh, hb, bt, inc, runner_up):
    acc = 0
    for k in range(n):
        top, te = Qm.queue_top(hh, hb)
        if runner_up:
            acc += Qm.queue_runner_up(hh, hb)
        et[top] = te + inc[k & 1023]
        Qm.queue_update(top, et, hh, hb, bt)
    return acc


def _best_ns(f, args, calls, repeat=3):
    f(*((a[:10] if i == 0 and isinstance(a, np.ndarray) else a) for i, a in enumerate(args)))
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        f(*args)
        best = min(best, time.perf_counter() - t0)
    return best / calls * 1e9


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--N", type=int, default=10_000)
    a = ap.parse_args(argv)
    warm_cpu()
    N = a.N
    rng = np.random.default_rng(1)
    order = rng.integers(0, N, CALLS)
    for eta, t_run in ((0.5, 5.0), (0.03, 60.0)):
        cfg = scene(N, eta, 1.0, t_run)
        eng = engine_for(cfg)
        times = np.array([0.0, cfg.t_end])
        while step(eng, times, np.zeros(0), 1_000_000) in (K.ST_BUDGET, K.ST_BUFFER, K.ST_SYNC):
            pass
        eng.advance_all()
        eng.rebuild()  # a sync point: renumbered in cell order, as after every sync
        e = eng
        args = (order, e.md)
        occ = N / (2 * e.Q[K.Q_NX] * e.Q[K.Q_NY])
        print(f"area fraction {eta}, N = {N}: cells {e.P[K.P_WX]:.2f} sigma wide, "
              f"{2 * occ:.2f} disks per cell of a chamber's region")
        for name, f in (("full predict (9 cells)", _full), ("  walk the 9 lists only", _walk),
                        ("  walk + pair times", _scan), ("partial predict (3 cells)", _partial)):
            print(f"  {name:28s} {_best_ns(f, args, CALLS):6.1f} ns")
        print(f"  {'cell move (unlink + link)':28s} "
              f"{_best_ns(_cell_move, (order, e.md.disk_rows_i64, e.md.int_rows, e.head), CALLS):6.1f} ns")
    # the queue in a hold model: N + 1 events, the earliest one moved later by Exp(1)
    for n in (N, 100 * N):
        hh, hb, bt = Qm.allocate(n + 1, _aligned_zeros)  # aligned as in the engine
        et = rng.random(n + 1)
        Qm.queue_build(et, hh, hb, bt)
        inc = rng.exponential(1.0, 1024)
        for ru in (True, False):
            ns = _best_ns(_queue_cycle, (CALLS, et, hh, hb, bt, inc, ru), CALLS)
            print(f"queue cycle, {n + 1} events, {'with' if ru else 'without'} runner-up: "
                  f"{ns:6.1f} ns")


if __name__ == "__main__":
    main()
