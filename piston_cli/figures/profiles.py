"""``granpiston plot RUN.h5 --profiles``: the hydrodynamic profiles of a run (or of an ensemble
mean written by ``granpiston stats DIR --profiles OUT``).

Top: x-t maps of the density and the temperature, each relative to its chamber's mean at that
time (n_b / n_i with n_i = N_i / (l_i Ly), T_b / <T_b>_N with the number-weighted mean), so that
the inhomogeneity shows and not the cooling; the piston's path X(t) drawn on them. Bottom: the
density and temperature profiles n(x), T(x) at chosen times (the sample at or before each).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from piston_cli.errors import GranpistonError
from piston_cli.figures import common

#: the maps' colour range: a factor of this around the chamber's mean
MAP_RANGE = 3.0


def default_times(t, k: int = 4) -> np.ndarray:
    """k log-spaced times between the first positive sample and the last."""
    t = np.asarray(t, float)
    pos = t[t > 0]
    if len(pos) == 0:
        return t[-1:]
    return np.geomspace(pos[0], pos[-1], k) if pos[-1] > pos[0] else pos[-1:]


def _time_edges(t, log: bool) -> np.ndarray:
    t = np.asarray(t, float)
    if len(t) == 1:
        return np.array([t[0] * 0.9, t[0] * 1.1]) if log else np.array([t[0] - 0.5, t[0] + 0.5])
    mid = np.sqrt(t[1:] * t[:-1]) if log else 0.5 * (t[1:] + t[:-1])
    first = t[0] ** 2 / mid[0] if log else 2 * t[0] - mid[0]
    last = t[-1] ** 2 / mid[-1] if log else 2 * t[-1] - mid[-1]
    return np.concatenate([[first], mid, [last]])


def relative_fields(p, side: str):
    """n_b / n_i and T_b / <T_b>_N of a chamber, per sample [n, B]."""
    n = p.counts(side)
    N = np.sum(n, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        d_rel = n / (N / p.bins)
        Tm = np.nansum(n * p.temperature[side], axis=1, keepdims=True) / N
        return d_rel, p.temperature[side] / Tm


def plot_profiles(path, out=None, at=None) -> list[Path]:
    """Write the profiles figure of RUN.h5 to ``out`` (PNG or PDF; default RUN_profiles.png)."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    from piston_cli.analysis.profiles import read_profiles

    path = Path(path)
    out = Path(out) if out is not None else path.with_name(path.stem + "_profiles.png")
    fmt = common.figure_format(out, ("pdf", "png"), "plot --profiles")
    p = read_profiles(path)
    if len(p.time) == 0:
        raise GranpistonError(f"{path}: holds no samples yet; nothing to plot")
    cfg = p.cfg
    log = common.log_time_axis(p.time)
    sel = p.time > 0 if log else np.ones(len(p.time), bool)
    t = p.time[sel]
    te = _time_edges(t, log)
    Xe = np.interp(te, t, p.X[sel])
    times = np.asarray(default_times(p.time) if not at else at, float)
    picks = sorted({int(max(0, np.searchsorted(p.time, ti, side="right") - 1)) for ti in times})
    norm = LogNorm(1.0 / MAP_RANGE, MAP_RANGE)
    with common.style():
        fig, axes = plt.subplots(2, 2, figsize=(7.2, 5.6))
        for j, (label, q) in enumerate((("density $n_b / n_i$", 0), ("temperature $T_b / T_i$", 1))):
            ax = axes[0, j]
            for side in ("left", "right"):
                field = relative_fields(p, side)[q][sel]
                xe = p.x_edges(side, Xe)  # [n + 1, B + 1]
                T2 = np.broadcast_to(te[:, None], xe.shape)
                mesh = ax.pcolormesh(T2, xe, np.ma.masked_invalid(field), norm=norm, cmap="RdBu_r",
                                     shading="flat", rasterized=True)
            ax.plot(t, p.X[sel], color="k", lw=1.0)
            ax.set_ylim(0, cfg.Lx)
            if log:
                ax.set_xscale("log")
            ax.set_xlabel(r"time $t$ [$\sigma\sqrt{m/k_BT_0}$]")
            ax.set_ylabel(r"$x$ [$\sigma$]")
            cb = fig.colorbar(mesh, ax=ax, label=label, shrink=0.9)
            ticks = [1 / 3, 1 / 2, 1, 2, 3]
            cb.set_ticks(ticks, labels=["1/3", "1/2", "1", "2", "3"])
            cb.minorticks_off()
            for k in picks:
                ax.axvline(p.time[k], color="0.3", lw=0.5, ls=":")
        cmap = plt.get_cmap("viridis")
        for c, k in enumerate(picks):
            color = cmap(c / max(1, len(picks) - 1))
            for side in ("left", "right"):
                xe = p.x_edges(side, p.X[k])
                xc = 0.5 * (xe[1:] + xe[:-1])
                lab = f"t = {p.time[k]:.3g}" if side == "left" else None
                axes[1, 0].plot(xc, p.density[side][k], "o-", ms=2.5, color=color, label=lab)
                axes[1, 1].plot(xc, p.temperature[side][k], "o-", ms=2.5, color=color)
            for ax in axes[1]:
                ax.axvline(p.X[k], color=color, lw=0.8, ls="--")
        axes[1, 0].set_ylabel(r"density $n$ [$\sigma^{-2}$]")
        axes[1, 1].set_ylabel(r"temperature $T$ [$T_0$]")
        axes[1, 1].set_yscale("log")
        axes[1, 0].legend(fontsize=7)
        for ax in axes[1]:
            ax.set_xlim(0, cfg.Lx)
            ax.set_xlabel(r"$x$ [$\sigma$]")
        runs = p.attrs.get("ensemble_runs")
        what = f"mean of {runs} runs" if runs else f"{p.attrs.get('status', '')} ({p.attrs.get('stop_reason', '')})"
        fig.suptitle(f"{path.name}: profiles, {p.bins} bins per chamber, {what}", fontsize=8)
        fig.tight_layout()
        prov = common.provenance([path], {}, figure=f"profiles {path.name}")
        return common.save(fig, out.parent, out.stem, prov, formats=(fmt,), path=out)
