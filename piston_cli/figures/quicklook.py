"""Quick look at one run: piston position and both chamber temperatures versus time, and the
last particle snapshot when the run has one. Log time axis when the samples are log-spaced."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

from piston_cli.errors import GranpistonError
from piston_cli.figures import common


def draw_disks(ax, positions, species, box, X=None, sigma=1.0, colors=("#1f77b4", "#d62728")):
    """Disks to scale (diameter sigma in data units), the box and the piston line at X."""
    from matplotlib.collections import EllipseCollection

    Lx, Ly = box
    cols = np.where(np.asarray(species) == 0, colors[0], colors[1])
    n = len(positions)
    ec = EllipseCollection(np.full(n, sigma), np.full(n, sigma), np.zeros(n), units="xy",
                           offsets=positions, offset_transform=ax.transData,
                           facecolors=cols, edgecolors="none")
    ax.add_collection(ec)
    ax.plot([0, Lx, Lx, 0, 0], [0, 0, Ly, Ly, 0], color="k", lw=0.8)
    if X is not None:
        ax.plot([X, X], [0, Ly], color="k", lw=2.0, solid_capstyle="butt")
    ax.set_xlim(-1, Lx + 1)
    ax.set_ylim(-1, Ly + 1)
    ax.set_aspect("equal")


def plot_run(path, out=None) -> list[Path]:
    """Write a quick-look figure of RUN.h5 to ``out`` (format from the suffix; default RUN.png).

    Returns the list of files written (the PDF or PNG asked for)."""
    import matplotlib.pyplot as plt

    from piston_cli.io.h5md import read_run

    path = Path(path)
    out = Path(out) if out is not None else path.with_suffix(".png")
    fmt = common.figure_format(out, ("pdf", "png"), "the quick look")
    d = read_run(path)
    if len(d.time) == 0:
        raise GranpistonError(f"{path}: holds no samples yet (status {d.attrs.get('status', '?')}); "
                              "nothing to plot")
    cfg = tomllib.loads(d.config_toml) if d.config_toml else {}
    t = d.time
    x = d.obs.get("piston/position")
    T1, T2 = d.obs.get("left/temperature"), d.obs.get("right/temperature")
    logt = common.log_time_axis(t)
    snaps = d.positions is not None and len(d.positions) > 0
    with common.style():
        ncol = 2 if snaps else 1
        fig, axes = plt.subplots(2, ncol, figsize=(3.4 * ncol, 4.2), squeeze=False)
        sel = t > 0 if logt else np.ones_like(t, bool)
        ax = axes[0, 0]
        ax.plot(t[sel], x[sel], color="k")
        ax.axhline(float(cfg.get("Lx", 0)) / 2, color="0.7", lw=0.6, ls=":")
        ax.set_ylabel(r"piston position $x$ [$\sigma$]")
        ax.set_ylim(0, cfg.get("Lx", None))
        ax2 = axes[1, 0]
        if T1 is not None and np.any(T1[sel] > 0):
            ax2.plot(t[sel], T1[sel], label="$T_1$ (left)")
        if T2 is not None and np.any(T2[sel] > 0):
            ax2.plot(t[sel], T2[sel], label="$T_2$ (right)")
        ax2.set_ylabel(r"temperature [$T_0$]")
        if logt:
            ax2.set_yscale("log")
        ax2.legend()
        for a in (ax, ax2):
            if logt:
                a.set_xscale("log")
        ax2.set_xlabel(r"time $t$ [$\sigma\sqrt{m/k_BT_0}$]")
        ax.set_title(f"{path.name}: {d.attrs.get('model', '')}, {d.attrs.get('status', '')} "
                     f"({d.attrs.get('stop_reason', '')})", fontsize=8)
        if snaps:
            axes[1, 1].axis("off")
            k = len(d.positions) - 1
            ts = float(d.snapshot_time[k])
            X = float(np.interp(ts, t, x)) if x is not None and len(t) else None
            a = axes[0, 1]
            draw_disks(a, d.positions[k], d.species, d.box or (cfg["Lx"], cfg["Ly"]), X,
                       float(cfg.get("sigma", 1.0)))
            a.set_title(f"snapshot t = {ts:.3g}")
            a.set_xlabel(r"$x$ [$\sigma$]")
            a.set_ylabel(r"$y$ [$\sigma$]")
        fig.tight_layout()
        prov = common.provenance([path], {}, figure=f"quicklook {path.name}")
        from piston_cli.config import config_hash, from_dict

        try:
            prov["config_hashes"] = {path.stem: config_hash(from_dict(cfg))}
        except Exception:  # a run written by another version: the sha256 still identifies it
            pass
        out.parent.mkdir(parents=True, exist_ok=True)
        stem_dir, stem = out.parent, out.stem
        # only the format asked for: the other file of that name, if any, is not ours to replace
        return common.save(fig, stem_dir, stem, prov, formats=(fmt,), path=out)
