"""What the hydrodynamic profiles (record.profiles) cost: file bytes and wall time per sample.

1. The fig. 1 scene (200 disks, 683,286 events, to t = 1e7) at per_decade = 100 (702 samples)
   and 1000 (7002 samples), profiles off / B = 10 / B = 100, the same seed, runs interleaved
   (``--repeats`` rounds) through runner.run into H5MD files: wall per run and file size; the
   cost per sample is the difference of the fastest runs to those without profiles over the
   samples.
2. One sample's binning alone (ProfileRecorder.record on an engine's state) at N = 200, 1e4,
   1e5 disks: the O(N) part.

    PYTHONPATH=. nice -n 19 python benchmarks/profiles_cost.py [--repeats 5] [--out DIR]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from piston_cli.config import load_config
from piston_cli.scenes import resolve


def run_once(cfg, out):
    from piston_cli.runner import run

    t0 = time.perf_counter()
    run(cfg, out, quiet=True, overwrite=True)
    return time.perf_counter() - t0, out.stat().st_size


def scene_costs(repeats: int, out_dir: Path):
    rows = []
    for pd in (100, 1000):
        cfgs = {B: load_config(resolve("fig1"), [f"record.per_decade={pd}", "record.snapshots=[]",
                                                  f"record.profiles={B}"]) for B in (0, 10, 100)}
        walls = {B: [] for B in cfgs}
        size = {}
        for _ in range(repeats):
            for B, cfg in cfgs.items():
                w, s = run_once(cfg, out_dir / f"pd{pd}_B{B}.h5")
                walls[B].append(w)
                size[B] = s
        from piston_cli.sampling import sample_times

        n = len(sample_times(cfgs[0].record, cfgs[0].t_end))
        for B in cfgs:
            w = np.array(walls[B])
            # the fastest of the repeats: the least disturbed by other jobs on a shared machine
            extra_t = (w.min() - np.min(walls[0])) / n if B else 0.0
            extra_b = (size[B] - size[0]) / n if B else 0.0
            rows.append((pd, n, B, np.median(w), w.min(), w.max(), size[B] / 1024, extra_b, extra_t * 1e6))
    return rows


def binning_cost(N: int, bins: int = 10, calls: int = 50) -> float:
    from piston_cli.config import from_dict
    from piston_cli.md.engine import Engine
    from piston_cli.md.profiles import ProfileRecorder
    from piston_cli.md.state import initial_state

    L = np.sqrt(N / 0.04 / 2)  # the fig. 1 density, n = 0.04, a 2:1 box
    cfg = from_dict(dict(N1=N // 2, N2=N // 2, alpha=0.99, M=2000.0, Lx=2 * L, Ly=L, T1=1.0,
                         T2=1.0, t_end=10.0, record={"profiles": bins, "dt": 1.0}))
    eng = Engine(cfg)
    eng.load_state(initial_state(cfg))
    rec = ProfileRecorder(cfg, np.array([0.0, 10.0]), np.zeros(0))
    rec.record(eng, 0.0)
    t0 = time.perf_counter()
    for _ in range(calls):
        rec.record(eng, 0.0)
    return (time.perf_counter() - t0) / calls


def cost_table(rows) -> str:
    lines = ["| per_decade | samples | profiles B | wall/run [s] med [min, max] | file [KiB] | + bytes/sample | "
             "+ time/sample [us] (fastest runs) |", "|---|---|---|---|---|---|---|"]
    for pd, n, B, med, lo, hi, kib, eb, et in rows:
        extra = f"{eb:.0f} | {et:.0f}" if B else "- | -"
        lines.append(f"| {pd} | {n} | {B or 'off'} | {med:.3g} [{lo:.3g}, {hi:.3g}] | {kib:.0f} | {extra} |")
    return "\n".join(lines)


def binning_table(sizes=(200, 10_000, 100_000)) -> str:
    lines = ["| N | one sample's binning (B = 10) [us] | per disk [ns] |", "|---|---|---|"]
    for N in sizes:
        c = binning_cost(N, calls=200 if N <= 10_000 else 20)
        lines.append(f"| {N} | {c * 1e6:.0f} | {c / N * 1e9:.0f} |")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = a.out or Path(tmp)
        out.mkdir(parents=True, exist_ok=True)
        rows = scene_costs(a.repeats, out)
    print(cost_table(rows))
    print()
    print(binning_table())


if __name__ == "__main__":
    main()
