"""Fig. 1: the fig. 1 scene (N1 = N2 = 100, alpha = 0.99, M = 2000, Lx x Ly = 100 x 50) at
t = 0, 1e6 and 1e7: disks to scale, left disks blue, right disks red, the piston as a thick line.

The paper's realization collapses to the left by t = 1e7; the scene uses seed 67, the first of
seeds 1-100 that has (x(1e7) = 2.65 sigma). The same run gives fig. 2 (left column).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from piston_cli.config import config_hash
from piston_cli import scene_runs as scenes
from piston_cli.figures import common
from piston_cli.figures.quicklook import draw_disks


def make(data_dir, out_dir, seeds: int = 1, log=print, overrides=None) -> list[Path]:
    import matplotlib.pyplot as plt

    from piston_cli.io.h5md import read_run

    path, cfg = scenes.ensure_scene("fig1", data_dir, log, overrides=overrides)
    d = read_run(path)
    k = len(d.positions)
    with common.style():
        fig, axes = plt.subplots(1, k, figsize=(7.0, 1.55), squeeze=False)
        for i, ax in enumerate(axes[0]):
            ts = float(d.snapshot_time[i])
            X = float(np.interp(ts, d.time, d.obs["piston/position"]))
            draw_disks(ax, d.positions[i], d.species, d.box, X, cfg.sigma)
            ax.set_title(f"$t = {_tex(ts)}$", pad=3)
            ax.set_xlabel(r"$x$ [$\sigma$]", labelpad=1)
            ax.set_xticks([0, cfg.Lx / 2, cfg.Lx])
            ax.set_yticks([0, cfg.Ly])
            ax.minorticks_off()
            ax.tick_params(top=False, right=False)
            for sp in ax.spines.values():
                sp.set_visible(False)
            if i == 0:
                ax.set_ylabel(r"$y$ [$\sigma$]")
            else:
                ax.set_yticklabels([])
        fig.subplots_adjust(wspace=0.16)
        prov = common.provenance([path], {path.stem: config_hash(cfg)}, figure="fig1")
        return common.save(fig, out_dir, "fig1", prov)


def _tex(t: float) -> str:
    if t == 0:
        return "0"
    e = int(np.floor(np.log10(t)))
    m = t / 10**e
    return f"10^{{{e}}}" if abs(m - 1) < 1e-9 else f"{m:.3g} \\times 10^{{{e}}}"
