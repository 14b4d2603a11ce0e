"""Cost of one realization of the fig. 2b scene: MD against model = "langevin", against N.

    python benchmarks/langevin_cost.py [--md-seeds 3] [--model-seeds 20] [--sizes 100,1000,10000]

N disks per side at the fig. 2b density and aspect ratio (Lx = 100 s, Ly = 50 s, s = sqrt(N/100);
alpha = 0.85, M = 2000, so Gamma = 1.21 at every N), stopped 3 s sigma from a wall (a chamber at
area fraction 0.52 at every N: the close-packed layer of N disks is 1.7 s sigma thick, so a fixed
3 sigma is never reached for N >= 400; t_end = 1e10 backstop). Each run goes through ``runner.run`` into an H5MD file, as ``granpiston run`` does.
Columns: median over seeds of the simulation's own seconds (MD: the engine's run_md; langevin:
run_langevin, the integration with its streaming into the file; "kernel": the numba
integration alone) and of the whole run (set-up and file creation included), the median
collapse time, and the ratio of the simulation costs. Warm numba caches: one untimed run first.
"""

from __future__ import annotations

import argparse
import math
import tempfile
from pathlib import Path

import numpy as np

from piston_cli import config, runner
from piston_cli.io.h5md import read_run

BASE = dict(alpha=0.85, M=2000.0, T1=1.0, T2=1.0, t_end=1e10, record=dict(per_decade=100, t_min=1.0))


def scene(N: int, model: str, seed: int) -> config.RunConfig:
    s = math.sqrt(N / 100.0)
    return config.from_dict(dict(BASE, model=model, N1=N, N2=N, Lx=100.0 * s, Ly=50.0 * s, seed=seed,
                                 stop=dict(wall_distance=3.0 * s, max_events=20_000_000_000)))


def measure(N: int, model: str, seeds: int, tmp: Path) -> dict:
    sim, wall, tc, integ = [], [], [], []
    runner.run(scene(N, model, 10_000), tmp / "warm.h5", overwrite=True, quiet=True)
    for seed in range(seeds):
        r = runner.run(scene(N, model, seed), tmp / f"{model}_{N}_{seed}.h5", overwrite=True, quiet=True)
        sim.append(r.sim_seconds if r.sim_seconds is not None else r.wall_seconds)
        wall.append(r.wall_seconds)
        tc.append(r.t_final)
        if model == "langevin":
            integ.append(float(read_run(r.out).attrs["integration_seconds"]))
    return dict(sim=float(np.median(sim)), wall=float(np.median(wall)), t=float(np.median(tc)),
                integ=float(np.median(integ)) if integ else math.nan)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--md-seeds", type=int, default=3)
    ap.add_argument("--model-seeds", type=int, default=20)
    ap.add_argument("--sizes", default="100,1000,10000")
    a = ap.parse_args()
    print("| N per side | MD sim [s] | MD run [s] | MD t_stop | langevin kernel [s] | langevin sim [s] | langevin run [s] | langevin t_stop | MD / langevin (sim) | MD / langevin (run) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for N in (int(x) for x in a.sizes.split(",")):
            md = measure(N, "md", a.md_seeds, tmp)
            lg = measure(N, "langevin", a.model_seeds, tmp)
            print(f"| {N} | {md['sim']:.3g} | {md['wall']:.3g} | {md['t']:.3g} | {lg['integ']:.2g} | {lg['sim']:.3g} | "
                  f"{lg['wall']:.3g} | {lg['t']:.3g} | {md['sim'] / lg['sim']:.0f} | {md['wall'] / lg['wall']:.1f} |", flush=True)


if __name__ == "__main__":
    main()
