"""The piston's drift in an ensemble of MD runs against the ODE (the asymmetric piston of
configs/asymmetric_piston.toml, docs/reproduction.md).

Run: python -m piston_cli.analysis.drift SWEEP_DIR [-o FIG.png]
(SWEEP_DIR from ``granpiston sweep configs/asymmetric_piston.toml --seeds K -o SWEEP_DIR``).
It prints the ensemble's mean X(t) - Lx/2 with its standard error on a grid of times next to
the ODE's (ideal and enskog closures, from the sweep's configuration), and the time at which the
runs stop at the wall distance. Positions in sigma, times in sigma sqrt(m / k_B T).
"""

from __future__ import annotations

import argparse
import dataclasses
import glob
import tomllib
from pathlib import Path

import numpy as np

GRID = (30.0, 100.0, 200.0, 300.0, 500.0, 700.0, 1000.0, 1200.0, 1500.0, 1800.0)


def ensemble_positions(runs, grid) -> np.ndarray:
    """X of each run (rows) at the grid's times; a run that stopped earlier keeps its last X."""
    X = np.empty((len(runs), len(grid)))
    for k, (t, x) in enumerate(runs):
        X[k] = np.where(np.asarray(grid) <= t[-1], np.interp(grid, t, x), x[-1])
    return X


def ode_path(cfg, closure: str):
    """(t, X) of the ODE of cfg's scene with the given closure."""
    from piston_cli import ode
    from piston_cli.md.sink import MemoryWriter
    from piston_cli.sampling import sample_times

    cfg = cfg.replace(model="ode", ode=dataclasses.replace(cfg.ode, closure=closure))
    w = MemoryWriter()
    ode.run_ode(cfg, sample_times(cfg.record, cfg.t_end), w)
    return w.time, w["piston/position"]


def main(argv=None) -> None:
    from piston_cli import config
    from piston_cli.io.h5md import read_run

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sweep_dir")
    ap.add_argument("-o", "--output", help="figure file (.png or .pdf)")
    args = ap.parse_args(argv)
    files = sorted(glob.glob(str(Path(args.sweep_dir) / "*.h5")))
    data = [read_run(f) for f in files]
    runs = [(r.time, r.obs["piston/position"]) for r in data]
    cfg = config.from_dict(tomllib.loads(data[0].attrs["config"])).replace(seed=0)
    grid = np.array(GRID)
    X = ensemble_positions(runs, grid)
    mean, err = X.mean(0), X.std(0, ddof=1) / np.sqrt(len(X))
    paths = {c: ode_path(cfg, c) for c in ("ideal", "enskog")}
    stops = np.array([t[-1] for t, _ in runs])
    print(f"{len(runs)} MD runs; stop at t = {stops.mean():.0f} +- {stops.std(ddof=1) / np.sqrt(len(stops)):.0f}"
          f" (ODE: ideal {paths['ideal'][0][-1]:.0f}, enskog {paths['enskog'][0][-1]:.0f})")
    print("     t   MD X - Lx/2     ideal  enskog")
    for i, t in enumerate(grid):
        o = {c: np.interp(t, *p) - cfg.Lx / 2 for c, p in paths.items()}
        print(f"{t:6.0f}  {mean[i] - cfg.Lx / 2:6.2f} +- {err[i]:.2f}  {o['ideal']:6.2f}  {o['enskog']:6.2f}")
    if args.output:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 3.6))
        for t, x in runs:
            ax.plot(t, x, color="0.8", lw=0.6)
        ax.errorbar(grid, mean, yerr=2 * err, fmt="o", color="k", ms=3,
                    label=f"MD, mean of {len(runs)} runs (±2 s.e.; grey: each run)")
        for c, ls, col in (("ideal", "--", "C0"), ("enskog", "-", "C3")):
            ax.plot(*paths[c], ls, color=col, label=f"ODE, {c} closure")
        ax.set_xlim(0, 1.2 * stops.max())
        ax.set_xlabel("t")
        ax.set_ylabel("piston position X (σ)")
        ax.set_title(f"alpha = {cfg.alpha:g}, alpha_p = [{cfg.alpha_p[0]:g}, {cfg.alpha_p[1]:g}], "
                     f"N1 = {cfg.N1}, N2 = {cfg.N2}, M = {cfg.M:g}, {cfg.Lx:g} × {cfg.Ly:g}", fontsize=9)
        ax.legend(fontsize=8, loc="upper left")
        fig.tight_layout()
        fig.savefig(args.output, dpi=120)


if __name__ == "__main__":
    main()
