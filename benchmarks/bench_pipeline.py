"""Benchmarks of the whole tool, as a user meets it: prints its figures (record them in
docs/performance.md with date and machine).

- the ODE model of the fig. 1 and fig. 5 scenes (both closures): wall time and rhs evaluations;
- `granpiston plot --figure all` from an empty data directory (target: under 2 minutes);
- a sweep of 200 realizations of the alpha = 0.85 scene on the local pool (runs per second);
- the numba cache: a second process must load every kernel from the cache (no compilation);
- the H5MD writer: the cost of appending a block of 10,000 samples of every MD observable.

Usage: .venv/bin/python benchmarks/bench_pipeline.py [--workers N]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GRANPISTON = [sys.executable, "-m", "piston_cli"]


def timed(cmd, **kw) -> float:
    t = time.perf_counter()
    subprocess.run(cmd, check=True, cwd=ROOT, stdout=subprocess.DEVNULL, **kw)
    return time.perf_counter() - t


def bench_ode(tmp: Path) -> None:
    from piston_cli.config import load_config
    from piston_cli.runner import run

    print("ODE model (one run, in-process, wall):")
    for name, extra in (("fig1", ["v0=0.02236"]), ("fig5", [])):
        for closure in ("ideal", "enskog"):
            cfg = load_config(ROOT / "piston_cli" / "scenes" / f"{name}.toml", ["model=\"ode\"", f"ode.closure=\"{closure}\"", *extra])
            best = min(_wall(lambda: run(cfg, tmp / f"{name}-{closure}.h5", overwrite=True, quiet=True)) for _ in range(3))
            print(f"  {name:5s} {closure:7s} {best * 1e3:8.1f} ms (best of 3, includes writing the file)")


def _wall(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def bench_figures(tmp: Path) -> None:
    data, out = tmp / "data", tmp / "figures"
    w = timed([*GRANPISTON, "plot", "--figure", "all", "--data", str(data), "-o", str(out)], stderr=subprocess.DEVNULL)
    print(f"plot --figure all from an empty data directory: {w:.1f} s wall (target < 120 s)")
    w = timed([*GRANPISTON, "plot", "--figure", "all", "--data", str(data), "-o", str(out)], stderr=subprocess.DEVNULL)
    print(f"plot --figure all again (every run reused):     {w:.1f} s wall")


def bench_sweep(tmp: Path, workers: int) -> None:
    d = tmp / "sweep"
    w = timed([*GRANPISTON, "sweep", "fig2b", "--seeds", "200", "-o", str(d), "--workers", str(workers)],
              stderr=subprocess.DEVNULL)
    print(f"sweep of 200 alpha = 0.85 realizations, {workers} local workers: {w:.1f} s wall ({200 / w:.0f} runs/s, incl. start-up)")
    w = timed([*GRANPISTON, "sweep", "fig2b", "--seeds", "200", "-o", str(d), "--workers", str(workers)],
              stderr=subprocess.DEVNULL)
    print(f"the same sweep again (nothing to run):          {w:.1f} s wall")


def bench_cache(tmp: Path) -> None:
    code = (
        "from piston_cli.config import load_config; from piston_cli.runner import run;"
        "from piston_cli.md import kernel as K;"
        f"cfg = load_config({str(ROOT / 'piston_cli' / 'scenes' / 'fig1.toml')!r}, ['t_end=100.0', 'record.snapshots=[]']);"
        f"run(cfg, __import__('pathlib').Path({str(tmp / 'cache.h5')!r}), overwrite=True, quiet=True);"
        "disp = [v for v in vars(K).values() if hasattr(v, 'stats') and hasattr(v, 'signatures')];"
        "print(sum(len(d.stats.cache_hits) for d in disp), sum(len(d.stats.cache_misses) for d in disp))"
    )
    t = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, cwd=ROOT).stdout.split()
    w = time.perf_counter() - t
    print(f"numba cache, a fresh process running a short MD: {w:.1f} s wall, kernel signatures loaded from cache: {out[0]}, compiled: {out[1]}")


def bench_h5md_append(tmp: Path) -> None:
    """Median cost of one append of 10,000 samples (all MD observables) to an open writer."""
    import numpy as np

    from piston_cli import __version__
    from piston_cli.io.h5md import H5MDWriter
    from piston_cli.observables import MD as obs

    m = 10_000
    rng = np.random.default_rng(0)
    costs = []
    with H5MDWriter(tmp / "append.h5", observables=obs, config_toml='model = "md"\n', seed=1,
                    version=__version__, flush_seconds=1e9) as w:
        for k in range(12):
            t = 0.25 * np.arange(k * m, (k + 1) * m) + 1e-3
            vals = {n: (np.arange(m, dtype=np.int64) if np.dtype(d).kind == "i" else rng.normal(size=m))
                    for n, d in obs.items()}
            t0 = time.perf_counter()
            w.append(t, vals)
            costs.append(time.perf_counter() - t0)
    print(f"h5md append: 10,000 samples per block, median {1e3 * np.median(costs):.2f} ms "
          f"(min {1e3 * min(costs):.2f}, max {1e3 * max(costs):.2f}) over {len(costs)} blocks")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        bench_cache(tmp)
        bench_h5md_append(tmp)
        bench_ode(tmp)
        bench_figures(tmp)
        bench_sweep(tmp, args.workers)


if __name__ == "__main__":
    main()
