"""Fig. 2: piston position and chamber temperatures versus time.

Left column: the fig. 1 run (alpha = 0.99, the same file as fig. 1) with the three instants of
fig. 1 as black dots; inset: the early random motion of the piston, t <= 1e4 on linear axes
(where the t = 0 dot can be drawn). Right column: alpha = 0.85 (fig2b scene), the run ending at
the collapse (``[stop] wall_distance`` of the fig2b scene). There Gamma = 1.21: the complex
roots still exist (Gamma < Gamma_c = 2.65) but Im mu2 = 0.77 gives a period of 8 in ln s, longer
than the whole run, so no oscillation is visible, as in the paper.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from piston_cli.config import config_hash
from piston_cli import scene_runs as scenes
from piston_cli.figures import common

TIME_LABEL = r"time $t$ [$\sigma\sqrt{m/k_BT_0}$]"


def _column(ax_x, ax_T, d, cfg, title, marks=()):
    t, x = d.time, d.obs["piston/position"]
    T1, T2 = d.obs["left/temperature"], d.obs["right/temperature"]
    sel = t > 0
    ax_x.plot(t[sel], x[sel], color="k", lw=1.0)
    ax_x.axhline(cfg.Lx / 2, color="0.6", lw=0.6, ls=":")
    ax_x.set_xscale("log")
    ax_x.set_ylim(0, cfg.Lx)
    ax_x.set_ylabel(r"piston position $x$ [$\sigma$]")
    ax_x.set_title(title)
    ax_T.plot(t[sel], T1[sel], label=r"$T_1$ (left)")
    ax_T.plot(t[sel], T2[sel], label=r"$T_2$ (right)", ls="--")
    ax_T.set_xscale("log")
    ax_T.set_yscale("log")
    ax_T.set_ylabel(r"temperature $T_i$ [$T_0$]")
    ax_T.set_xlabel(TIME_LABEL)
    ax_T.legend(loc="lower left")
    for tm in marks:
        if tm <= 0:
            continue
        ax_x.plot([tm], [np.interp(tm, t, x)], "o", color="k", ms=4, zorder=5)
        for T in (T1, T2):
            ax_T.plot([tm], [np.interp(tm, t, T)], "o", color="k", ms=3.5, zorder=5)
    ax_x.set_xlim(1, t[-1] * 1.5)
    ax_T.set_xlim(1, t[-1] * 1.5)
    ax_T.sharex(ax_x)
    ax_x.tick_params(labelbottom=False)


def make(data_dir, out_dir, seeds: int = 1, log=print, overrides=None) -> list[Path]:
    import matplotlib.pyplot as plt

    from piston_cli.io.h5md import read_run

    pa, ca = scenes.ensure_scene("fig1", data_dir, log, overrides=overrides)
    pb, cb = scenes.ensure_scene("fig2b", data_dir, log, overrides=overrides)
    da, db = read_run(pa), read_run(pb)
    marks = [float(s) for s in (da.snapshot_time if da.snapshot_time is not None else [])]
    with common.style():
        fig, axes = plt.subplots(2, 2, figsize=(7.0, 4.6), sharex="col",
                                 gridspec_kw=dict(height_ratios=[1, 1], hspace=0.08, wspace=0.28))
        _column(axes[0, 0], axes[1, 0], da, ca, rf"(a) $\alpha = {ca.alpha:g}$", marks)
        _column(axes[0, 1], axes[1, 1], db, cb, rf"(b) $\alpha = {cb.alpha:g}$")
        axes[0, 1].text(0.03, 0.05, "run ends at the collapse\n" + rf"($x$ within {cb.stop.wall_distance or 0:g}$\sigma$ of a wall), $t = {db.time[-1]:.3g}$",
                        transform=axes[0, 1].transAxes, fontsize=7)
        # inset: the early random motion on linear axes
        t, x = da.time, da.obs["piston/position"]
        t_in = min(1e4, t[-1])
        ins = axes[0, 0].inset_axes([0.22, 0.17, 0.40, 0.25])
        m = t <= t_in
        ins.plot(t[m] / 1e3, x[m], color="k", lw=0.7)
        ins.set_xlim(0, t_in / 1e3)
        dev = max(np.max(np.abs(x[m] - ca.Lx / 2)), 0.5)
        ins.set_ylim(ca.Lx / 2 - 1.3 * dev, ca.Lx / 2 + 2.1 * dev)
        ins.yaxis.set_major_formatter("{x:g}")
        for tm in marks:
            if tm <= t_in:
                ins.plot([tm / 1e3], [np.interp(tm, t, x)], "o", color="k", ms=3.5, clip_on=False, zorder=5)
        ins.tick_params(labelsize=6, which="both", direction="in", pad=1.5)
        ins.set_xlabel(r"$t / 10^3$ (linear axes)", fontsize=6, labelpad=0)
        ins.text(0.97, 0.93, "early random motion", transform=ins.transAxes, ha="right", va="top", fontsize=5.5)
        ins.patch.set_alpha(0.9)
        prov = common.provenance([pa, pb], {pa.stem: config_hash(ca), pb.stem: config_hash(cb)},
                                 figure="fig2")
        return common.save(fig, out_dir, "fig2", prov)
