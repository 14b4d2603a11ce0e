"""Fig. 5: the asymmetric start N1 = 50, N2 = 20, T1 = T2 = 1 (P1(0) > P2(0)), alpha = 0.95.

MD (solid, scenes/fig5.toml) against the macroscopic model from the same initial state (the same
file with model = "ode"; dotted: closure "ideal" = eqs. 1-3; dash-dotted: closure "enskog", the
finite-density corrections the paper says improve the agreement). The piston first moves right,
towards the low-pressure chamber, reverses (marked: the maximum excursion, analysis.collapse.reversal) and then collapses the dense,
high-pressure left chamber. Log time axis.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from piston_cli.config import config_hash
from piston_cli import scene_runs as scenes
from piston_cli.figures import common


def make(data_dir, out_dir, seeds: int = 1, log=print, overrides=None) -> list[Path]:
    import matplotlib.pyplot as plt

    from piston_cli.analysis.collapse import first_collapse, reversal
    from piston_cli.io.h5md import read_run

    runs = [("fig5", "MD", dict(color="k", lw=1.1)),
            ("fig5_ode_ideal", "model, ideal (eqs. 1-3)", dict(color="C0", lw=1.3, ls=":")),
            ("fig5_ode_enskog", "model, enskog closure", dict(color="C1", lw=1.0, ls="-."))]
    got = {n: scenes.ensure_scene(n, data_dir, log, overrides=overrides) for n, *_ in runs}
    cfg = got["fig5"][1]
    with common.style():
        fig, ax = plt.subplots(figsize=(3.6, 2.7))
        for name, label, kw in runs:
            d = read_run(got[name][0])
            t, x = d.time, d.obs["piston/position"]
            sel = t > 0
            ax.plot(t[sel], x[sel], label=label, **kw)
            rv = reversal(t, x, cfg.x0)
            tcol = first_collapse(t, x, cfg.Lx, cfg.N1, cfg.N2, cfg.Ly, cfg.sigma).time
            if rv is None:  # the piston never left x0 (a very short scene)
                log(f"fig5: {name}: the piston did not move")
                continue
            tr, xr = rv["time_of_max"], cfg.x0 + (1 if rv["direction"] == "right" else -1) * rv["max_excursion"]
            ax.plot([tr], [xr], "o", color=kw["color"], ms=3.5, mfc="white", zorder=5)
            log(f"fig5: {name}: reversal at t = {tr:.4g} (x = {xr:.4g}); collapse "
                + (f"at t = {tcol:.4g}" if tcol is not None else "not reached") + f"; final x = {x[-1]:.4g}")
        ax.axhline(cfg.Lx / 2, color="0.6", lw=0.6, ls=":")
        ax.set_xscale("log")
        ax.set_xlim(1, None)
        ax.set_ylim(0, cfg.Lx)
        ax.set_xlabel(r"time $t$ [$\sigma\sqrt{m/k_BT_0}$]")
        ax.set_ylabel(r"piston position $x$ [$\sigma$]")
        ax.legend(loc="upper left", fontsize=6.5)
        ax.set_title(rf"$N_1 = {cfg.N1}$, $N_2 = {cfg.N2}$, $\alpha = {cfg.alpha:g}$, $M = {cfg.M:g}$",
                     fontsize=8)
        ax.text(0.97, 0.04, "o: reversal", transform=ax.transAxes, ha="right", fontsize=6.5)
        prov = common.provenance([p for p, _ in got.values()],
                                 {p.stem: config_hash(c) for p, c in got.values()}, figure="fig5")
        return common.save(fig, out_dir, "fig5", prov)
