"""The overlay figure of `granpiston compare`: piston position and temperatures of several runs."""

from __future__ import annotations

from pathlib import Path


def overlay(runs, names, out: str | Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True, constrained_layout=True)
    for r, n in zip(runs, names):
        t = r.time
        sel = t > 0
        (line,) = ax1.semilogx(t[sel], r.obs["piston/position"][sel], label=n)
        c = line.get_color()
        ax2.loglog(t[sel], r.obs["left/temperature"][sel], color=c, ls="-")
        ax2.loglog(t[sel], r.obs["right/temperature"][sel], color=c, ls="--")
    ax1.set_ylabel(r"piston position $X$ [$\sigma$]")
    ax2.set_ylabel(r"$T_1$ (solid), $T_2$ (dashed)")
    ax2.set_xlabel("time $t$")
    ax1.legend(fontsize="small")
    fig.savefig(out)
    plt.close(fig)
    return out
