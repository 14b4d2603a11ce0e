"""The collapse statistics of an MD ensemble against a model's (``granpiston compare --figure
fluctuations MD_DIR MODEL_DIR ...``; numbers from piston_cli/analysis/fluctuations.py).

(a) the distribution of the collapse times (histograms in log t, normalised per ensemble;
medians and quartiles marked), with the ODE's collapse from the thermal kick as vertical lines
(ideal and enskog closures); (b) P(left) of each ensemble with its 95 % Wilson interval, 1/2
dotted; (c) the piston temperature M <V^2> / <T_gas> against t (1: equipartition).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from piston_cli.figures import common

_STYLE = [dict(color="k", lw=1.2), dict(color="C3", lw=1.1), dict(color="C0", lw=1.0), dict(color="C2", lw=1.0)]
_ODE = {"ideal": dict(color="C0", ls=":"), "enskog": dict(color="C1", ls="-.")}


def _label(e) -> str:
    return f"{'MD' if e.model == 'md' else e.model} ({e.runs} runs)"


def make(dirs, out: str | Path) -> tuple[Path, dict]:
    """Draw the figure of the sweeps ``dirs`` (the first the reference) into ``out`` (.png or .pdf)."""
    import matplotlib.pyplot as plt

    from piston_cli.analysis import fluctuations as fl
    from piston_cli.config import toml_hash

    ens, numbers = fl.compare(dirs)
    out = Path(out)
    with common.style():
        fig, (ax_t, ax_p, ax_T) = plt.subplots(1, 3, figsize=(8.4, 2.8), gridspec_kw=dict(width_ratios=[2.2, 0.9, 2.0]))
        tc = np.concatenate([e.collapse_times for e in ens] + [np.array([v for v in numbers["ode_collapse_time"].values() if v])])
        tc = tc[tc > 0]
        bins = np.logspace(np.log10(tc.min()) - 0.05, np.log10(tc.max()) + 0.05, 31) if tc.size else np.logspace(0, 6, 31)
        for k, (e, s) in enumerate(zip(ens, numbers["ensembles"])):
            kw = _STYLE[k % len(_STYLE)]
            if e.collapse_times.size:
                w = np.full(e.collapse_times.size, 1.0 / e.collapse_times.size)
                ax_t.hist(e.collapse_times, bins=bins, weights=w, histtype="step", label=_label(e), **kw)
                q = s["collapse_time"]
                y = 0.95 - 0.06 * k
                ax_t.plot([q["q1"], q["q3"]], [y, y], transform=ax_t.get_xaxis_transform(), color=kw["color"], lw=2.5,
                          solid_capstyle="butt")
                ax_t.plot([q["median"]], [y], "o", transform=ax_t.get_xaxis_transform(), color=kw["color"], ms=4,
                          mfc="white")
            lo, hi = s["P_left_ci95"]
            if s["P_left"] is not None:
                ax_p.errorbar([k], [s["P_left"]], yerr=[[s["P_left"] - lo], [hi - s["P_left"]]], fmt="o",
                              color=kw["color"], ms=4, capsize=3)
            ok = np.isfinite(e.piston_temperature)
            ax_T.plot(e.grid[ok], e.piston_temperature[ok], label=_label(e), **kw)
        for c, t in numbers["ode_collapse_time"].items():
            if t is not None:
                ax_t.axvline(t, label=f"ODE, {c} closure", lw=1.0, **_ODE[c])
        crit = numbers["criterion"]
        top = max((p.get_path().vertices[:, 1].max() for p in ax_t.patches), default=1.0)
        ax_t.set_ylim(0, top * (1.25 + 0.06 * len(ens)))  # room for the quartile bars above
        ax_t.set_xscale("log")
        ax_t.set_xlabel(r"collapse time $t_c$ [$\sigma\sqrt{m/k_BT_0}$]")
        ax_t.set_ylabel("fraction of the collapsed runs")
        what = ("a chamber < %g σ" % crit["wall_distance"] if "wall_distance" in crit
                else "area fraction %g" % crit["eta_collapse"])
        ax_t.set_title(f"collapse: {what}; o median, bar quartiles", fontsize=7)
        ax_t.legend(loc="center right", fontsize=6)
        ax_p.axhline(0.5, color="0.5", ls=":", lw=0.8)
        ax_p.set_xticks(range(len(ens)), ["MD" if e.model == "md" else e.model for e in ens], fontsize=7)
        ax_p.set_xlim(-0.6, len(ens) - 0.4)
        ax_p.set_ylim(0.0, 1.0)
        ax_p.set_ylabel("P(left | collapse), 95 % CI")
        ax_T.axhline(1.0, color="0.5", ls=":", lw=0.8)
        ax_T.set_xscale("log")
        ax_T.set_yscale("log")
        ax_T.set_xlabel(r"time $t$")
        ax_T.set_ylabel(r"$M\langle V^2\rangle / T_{gas}$")
        ax_T.legend(loc="upper left", fontsize=6)
        fig.tight_layout()
        cfgs = {f"{Path(e.dir).name}-{e.model}": toml_hash(e.config_toml) for e in ens}
        prov = common.provenance([Path(e.dir) / "index.json" for e in ens], cfgs, figure="fluctuations")
        fmt = common.figure_format(out, ("pdf", "png"), "compare --figure fluctuations")
        written = common.save(fig, out.parent, out.stem, prov, formats=(fmt,), path=out)
    return written[0], numbers
