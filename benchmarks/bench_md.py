"""MD engine speed benchmarks (docs/performance.md): collisions per second of wall time.

Run: .venv/bin/python benchmarks/bench_md.py [name ...] [--repeat R]
Names: dense, dilute, cooling, fig1, fig1collapse, large (default: all but large).
Every number is the best of R repeats (the machine may be shared); the numba cache is warmed
first, and each timing covers run_md only (initial placement excluded).
"""

from __future__ import annotations

import argparse
import math
import resource
import sys
import time

import numpy as np

from piston_cli.config import from_dict
from piston_cli.md.engine import prepare
from piston_cli.md.sink import MemoryWriter, run_in_memory
from piston_cli.md import engine
from piston_cli.runtime import RunControl
from piston_cli.sampling import sample_times


def box_for(N, eta, aspect=2.0):
    """Lx, Ly of a box of aspect Lx/Ly holding N disks at area fraction eta."""
    area = N * math.pi / 4 / eta
    Ly = math.sqrt(area / aspect)
    return aspect * Ly, Ly


def scene(N, eta, alpha, t_end, **kw):
    Lx, Ly = box_for(N, eta)
    d = dict(N1=N // 2, N2=N - N // 2, alpha=alpha, M="inf", Lx=Lx, Ly=Ly, T1=1.0, T2=1.0,
             t_end=t_end, record={"per_decade": 10, "t_min": 1e-3})
    d.update(kw)
    return from_dict(d)


class Rate:
    """Progress callback recording (wall time, collisions) to time segments of a run."""

    def __init__(self):
        self.points = []

    def __call__(self, t, info):
        self.points.append((time.perf_counter(), t, info["collisions"]))


def timed(cfg, control=None):
    st = prepare(cfg)
    w = MemoryWriter(keep=True)
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        c0 = time.process_time()
        res = engine.run_md(cfg, sample_times(cfg.record, cfg.t_end), w,
                            control or RunControl(), Path(d) / "c.npz", prepared=st)
        el = time.perf_counter() - t0
        cpu = time.process_time() - c0
    LAST_CPU[0] = cpu
    return res, w, el


#: CPU seconds of the last timed() call (the machine may be shared: wall time can be inflated)
LAST_CPU = [0.0]


def bench_rate(name, cfg, repeat):
    best = None
    best_cpu = None
    for _ in range(repeat):
        res, w, el = timed(cfg)
        rate = res.collisions / el
        best = rate if best is None else max(best, rate)
        rc = res.collisions / LAST_CPU[0]
        best_cpu = rc if best_cpu is None else max(best_cpu, rc)
    print(f"{name:8s} N={cfg.N1 + cfg.N2} coll={res.collisions} events={res.events} "
          f"wall={el:.2f}s  {best / 1e6:.2f} M coll/s wall, {best_cpu / 1e6:.2f} M coll/s CPU "
          f"({res.events / el / 1e6:.2f} M events/s wall)")
    return best, res


def engine_for(cfg):
    """An engine with the initial state of cfg loaded and its cells and events built."""
    eng = engine.Engine(cfg)
    eng.load_state(prepare(cfg))
    eng.rebuild()
    return eng


def step(eng, times, snaps, budget):
    """One run_block call without a writer (the sample buffer is dropped); a sync point is
    handled as the engine does. Returns the block's status."""
    st = eng.run_block(times, snaps, budget)
    eng.I[engine.K.I_NBUF] = 0
    if st == engine.K.ST_SYNC:
        eng.advance_all()
        eng.rebuild()
    return st


def bench_cooling(repeat, N=10_000, eta=0.5, alpha=0.9, decades=4):
    """Free cooling (fixed wall, both chambers) from T = 1 down by ``decades`` decades: the rate
    overall and in the first and the last decade of T (CPU time per block of events)."""
    cfg = scene(N, eta, alpha, 1e9)
    best = None
    for _ in range(repeat):
        eng = engine_for(cfg)
        times = np.array([0.0, cfg.t_end])
        snaps = np.zeros(0)
        marks = [(time.process_time(), 0, 1.0)]  # (cpu, collisions, T)
        while True:
            step(eng, times, snaps, 200_000)
            T = 0.5 * (eng.temperatures()[0] + eng.temperatures()[1])
            marks.append((time.process_time(), int(eng.I[engine.K.I_COLL]), T))
            if T < 10.0**-decades:
                break
        cpu = np.array([m[0] for m in marks])
        coll = np.array([m[1] for m in marks])
        T = np.array([m[2] for m in marks])

        def rate(lo, hi):  # blocks whose T lies in [lo, hi]
            k = np.nonzero((T <= hi) & (T >= lo))[0]
            k0, k1 = max(k[0] - 1, 0), k[-1]
            return (coll[k1] - coll[k0]) / (cpu[k1] - cpu[k0])

        first = rate(0.1, 1.0)
        last = rate(T[-1], 10.0 ** -(decades - 1))
        tot = coll[-1] / (cpu[-1] - cpu[0])
        if best is None or tot > best[0]:
            best = (tot, first, last, T[-1], coll[-1], eng.t_now)
    tot, first, last, Tend, ncoll, t = best
    print(f"cooling  N={N} eta={eta} alpha={alpha} T: 1 -> {Tend:.2g} (t = {t:.3g}, {ncoll} collisions)"
          f"  overall {tot / 1e6:.2f} M coll/s CPU, first decade {first / 1e6:.2f}, last decade"
          f" {last / 1e6:.2f} (slowdown {100 * (1 - last / first):.1f}%)")
    return best


def bench_fig1(repeat, x0=50.0):
    cfg = from_dict(dict(N1=100, N2=100, alpha=0.99, M=2000.0, Lx=100.0, Ly=50.0, T1=1.0, T2=1.0,
                         t_end=1e7, seed=1, x0=x0, record={"per_decade": 50}))
    out = []
    cpu = []
    for _ in range(repeat):
        res, w, el = timed(cfg)
        out.append(el)
        cpu.append(LAST_CPU[0])
    print(f"fig1     x0={x0:g} t_end=1e7 seed=1: wall {min(out):.2f}s CPU {min(cpu):.2f}s (best of {repeat}), X_f={res.X:.2f}, "
          f"events={res.events}, collisions={res.collisions}, tc={res.tc_collisions}, stop={res.stop_reason}")
    return min(out)


def steady_rate(cfg, repeat=1):
    """Collisions per CPU second of the event loop alone: the engine is set up (arrays, initial
    placement, first rebuild) outside the timing; the loop's sync points (advance, renumbering,
    rebuild every engine.sync_interval events) are inside. This is the cost per collision of a
    long run, where the O(N) setup is paid once. Returns (rate, collisions, setup CPU s)."""
    best = (0.0, 0, 0.0)
    for _ in range(repeat):
        c0 = time.process_time()
        eng = engine_for(cfg)
        c1 = time.process_time()
        times = np.array([0.0, cfg.t_end])
        snaps = np.zeros(0)
        coll0 = int(eng.I[engine.K.I_COLL])
        while step(eng, times, snaps, 1_000_000) in (engine.K.ST_BUDGET, engine.K.ST_BUFFER,
                                                     engine.K.ST_SYNC):
            pass
        c2 = time.process_time()
        coll = int(eng.I[engine.K.I_COLL]) - coll0
        if coll / (c2 - c1) > best[0]:
            best = (coll / (c2 - c1), coll, c1 - c0)
        del eng
    return best


def run_events(eng, times, n):
    """Run engine eng for n events (a sync point handled as the engine does); returns (CPU s,
    collisions)."""
    c0 = time.process_time()
    coll0 = int(eng.I[engine.K.I_COLL])
    left = n
    while left > 0:
        ev0 = int(eng.I[engine.K.I_EVENTS])
        st = step(eng, times, np.zeros(0), left)
        left -= int(eng.I[engine.K.I_EVENTS]) - ev0
        if st not in (engine.K.ST_BUDGET, engine.K.ST_BUFFER, engine.K.ST_SYNC):
            raise RuntimeError(f"the benchmark scene ended early (status {st})")
    return time.process_time() - c0, int(eng.I[engine.K.I_COLL]) - coll0


def paired_ratio(N_big, N_small, eta, big_events, big_slice=1_000_000, small_slice=2_000_000):
    """Cost per collision at N_big over that at N_small, both event loops run in alternating
    slices in one process (~0.6 s each), the CPU time of each summed: both see the same mix of
    the machine's phases, which last from seconds to minutes on the project's hosts. The N_big
    run covers big_events events, so that its syncs (every engine.sync_interval events) come at
    their share. Returns (ratio, rate small, rate big, ratio of the fastest slices) in
    collisions per CPU second; the last is the ratio under each side's best conditions, also
    symmetric."""
    t_far = 1e9  # both runs end by their event counts, not by time
    small = engine_for(scene(N_small, eta, 1.0, t_far))
    big = engine_for(scene(N_big, eta, 1.0, t_far))
    times = np.array([0.0, t_far])
    cpu = [0.0, 0.0]
    coll = [0, 0]
    best = [0.0, 0.0]
    while int(big.I[engine.K.I_EVENTS]) < big_events:
        for k, (eng, n) in enumerate(((small, small_slice), (big, big_slice))):
            c, m = run_events(eng, times, n)
            cpu[k] += c
            coll[k] += m
            best[k] = max(best[k], m / c)
    rs, rb = coll[0] / cpu[0], coll[1] / cpu[1]
    return rs / rb, rs, rb, best[0] / best[1]


def bench_large(repeat, N=1_000_000, eta=0.5, t_end=2.0, rounds=3):
    """N = 1e6: memory and cost per collision against N = 1e4 at the same density.

    The whole run (bench_rate: setup and first rebuild included) gives the peak memory. The
    cost ratio is that of the event loops' steady state (setup excluded, syncs included): in
    each of ``rounds`` rounds an N = 1e4 and an N = 1e6 engine run in alternating slices of
    ~0.6 s (paired_ratio), the N = 1e6 one for 3.4e7 events (t ~ 7: two syncs, at their share
    of a long run). The hosts have slow phases of seconds to minutes, and their CPU and memory
    phases are independent, so separate runs minutes apart give very different ratios; pairing
    the slices gives both sides the same phases, and a best-of-N on one side only would bias
    the ratio. The median of the rounds is printed with their range, and per round also the
    ratio of the two sides' fastest slices."""
    cfg = scene(N, eta, 1.0, t_end)
    rate, res = bench_rate("large", cfg, repeat)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"large    peak RSS {rss:.0f} MB")
    ratios = []
    for k in range(rounds):
        print(f"large    round {k + 1}: probe {probe():.2f} M coll/s")
        ratio, small, big, fastest = paired_ratio(N, 10_000, eta, 34_000_000)
        ratios.append(ratio)
        print(f"large    round {k + 1}: steady state (event loops in alternating slices, syncs "
              f"included) N=1e4 {small / 1e6:.3f} M coll/s, N=1e6 {big / 1e6:.3f} M coll/s: "
              f"cost per collision {ratio:.2f}x that at N=1e4 (fastest slices' {fastest:.2f}x)")
    print(f"large    cost per collision at N=1e6: median {float(np.median(ratios)):.2f}x that at "
          f"N=1e4 (rounds {min(ratios):.2f}-{max(ratios):.2f}x)")
    return rate, rss


def warm_cpu(seconds=3.0):
    """Keep the CPU busy for a while before anything is timed (see main)."""
    t0 = time.process_time()
    x = 0
    while time.process_time() - t0 < seconds:
        x += 1
    return x


def probe() -> float:
    """The machine's current speed for this code: M coll/s of a small dense gas whose rows fit in
    L2 (N = 2000, ~0.2 s). Printed around every benchmark: the project's hosts have slow phases
    of seconds to minutes, and a figure is comparable with another only at a similar probe."""
    return steady_rate(scene(2000, 0.5, 1.0, 20.0))[0] / 1e6


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("names", nargs="*", default=["dense", "dilute", "cooling", "fig1", "fig1collapse"])
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args(argv)
    # warm the numba cache, then the CPU (a process's first seconds of work are often slower
    # on the project's VMs)
    run_in_memory(scene(200, 0.3, 0.9, 1.0))
    warm_cpu()
    for name in a.names:
        print(f"probe    {probe():.2f} M coll/s (N = 2000 dense, rows in L2)")
        if name in ("dense", "dilute"):
            cfg = scene(10_000, 0.5, 1.0, 30.0) if name == "dense" else scene(10_000, 0.03, 1.0, 600.0)
            bench_rate(name, cfg, a.repeat)
            rate, coll, _ = steady_rate(cfg, a.repeat)
            print(f"{name:8s} steady state (event loop incl. syncs, setup excluded): {rate / 1e6:.2f} M coll/s CPU")
        elif name == "cooling":
            bench_cooling(a.repeat)
        elif name == "fig1":
            bench_fig1(a.repeat)
        elif name == "fig1collapse":
            bench_fig1(a.repeat, x0=40.0)
        elif name == "large":
            bench_large(1)
        else:
            sys.exit(f"unknown benchmark {name}")
    print(f"probe    {probe():.2f} M coll/s (N = 2000 dense, rows in L2)")


if __name__ == "__main__":
    main()
