"""Fig. 4: collapse against a constant pressure.

Left (macroscopic model, eqs. 2-3 with chamber 2 replaced by a constant force F = P2 Ly):
scenes/fig4a.toml starts from eq. 9's initial data (theory.collapse_initial_data), and the ODE
(solid) lies on the exact parabola of eq. 9 (theory.collapse_solution, dashed) up to the collapse at
t_c; scenes/fig4a_mismatch.toml starts at rest (v0 = 0) and oscillates about it with a frequency
that diverges at the collapse, omega = sqrt(2/Gamma_1 - 4)/(t_c - t) ~ x^(-1/2) (inset: the last
stretch before the collapse).
Right (MD): the fig. 1 left chamber against a large right chamber of gas (scenes/fig4b_gas.toml)
and against the P2 reservoir at the same initial pressure (scenes/fig4b_p2.toml, N2 = 0): the
collapse comes in finite time, with oscillations of increasing frequency; both runs stop at the
end of the collapse (``[stop] wall_distance``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from piston_cli import theory as th
from piston_cli.config import config_hash
from piston_cli import scene_runs as scenes
from piston_cli.figures import common

TIME_LABEL = r"time $t$ [$\sigma\sqrt{m/k_BT_0}$]"


def make(data_dir, out_dir, seeds: int = 1, log=print, overrides=None) -> list[Path]:
    import matplotlib.pyplot as plt

    from piston_cli.io.h5md import read_run

    names = ["fig4a", "fig4a_mismatch", "fig4b_gas", "fig4b_p2"]
    got = {n: scenes.ensure_scene(n, data_dir, log, overrides=overrides) for n in names}
    data = {n: read_run(p) for n, (p, _) in got.items()}
    ca = got["fig4a"][1]
    with common.style():
        fig, (axl, axr) = plt.subplots(1, 2, figsize=(7.0, 2.9), gridspec_kw=dict(wspace=0.25))
        # ---- left: ODE and eq. 9
        F = ca.P2 * ca.Ly
        g1 = th.gamma_i(ca.N1, ca.alpha, ca.Ly, ca.sigma, ca.m)
        G1 = th.Gamma(ca.M, g1, ca.N1)
        da, dm = data["fig4a"], data["fig4a_mismatch"]
        axl.plot(da.time, da.obs["piston/position"], color="k", lw=1.4, label="ODE, eq. (9) initial data")
        tc = None
        if th.collapse_valid(G1):
            tc = th.collapse_tc(ca.N1, g1, ca.M, ca.T1, F)
            tt = np.linspace(0.0, tc, 2000)
            xp, _, _ = th.collapse_solution(tt, ca.N1, g1, ca.M, ca.T1, F)
            axl.plot(tt, xp, color="C1", lw=1.0, ls="--", label="eq. (9), exact parabola")
            axl.axvline(tc, color="0.6", lw=0.6, ls=":")
            axl.text(tc, 2.0, r"$t_c$ ", fontsize=8, ha="right", va="bottom")
            log(f"fig4: Gamma_1 = {G1:.4g}, eq. 9 t_c = {tc:.5g}, ODE collapse at "
                f"{da.attrs.get('collapse_time', float('nan')):.5g}; mismatched run collapses at "
                f"{dm.attrs.get('collapse_time', float('nan')):.5g}")
        axl.plot(dm.time, dm.obs["piston/position"], color="C0", lw=0.9, ls=(0, (1.5, 1)),
                 label=f"ODE, $v(0) = {dm.obs['piston/velocity'][0]:g}$ (mismatched)")
        axl.set_xlabel(TIME_LABEL)
        axl.set_ylabel(r"piston position $x$ [$\sigma$]")
        x0 = max(da.obs["piston/position"].max(), dm.obs["piston/position"].max())
        axl.set_ylim(0, 1.12 * x0)
        axl.set_xlim(0, 1.05 * max(da.time[-1], dm.time[-1]))
        axl.legend(loc="lower left", fontsize=6.5)
        axl.set_title(rf"(a) constant pressure, model: $\Gamma_1 = {G1:.3g}$", fontsize=8.5)
        # inset: the approach to the collapse, oscillations of growing frequency
        tend = float(dm.time[-1])
        ins = axl.inset_axes([0.58, 0.55, 0.39, 0.33])
        w = dm.time >= 0.8 * tend
        ins.plot(dm.time[w], dm.obs["piston/position"][w], color="C0", lw=0.7)
        wa = da.time >= 0.8 * tend
        ins.plot(da.time[wa], da.obs["piston/position"][wa], color="k", lw=1.0)
        ins.tick_params(labelsize=6, which="both", pad=1.5)
        ins.set_title("near the collapse", fontsize=6, pad=2)
        # ---- right: MD
        dg, dp = data["fig4b_gas"], data["fig4b_p2"]
        cg, cp = got["fig4b_gas"][1], got["fig4b_p2"][1]
        axr.plot(dg.time, dg.obs["piston/position"], color="C3", lw=1.0,
                 label=rf"gas: $L_x = {cg.Lx:g}$, $N_2 = {cg.N2}$, $T_2(0) = {cg.T2:g}$")
        axr.plot(dp.time, dp.obs["piston/position"], color="k", lw=1.0,
                 label=rf"reservoir: $P_2 = {cp.P2:g}$")
        axr.set_xlabel(TIME_LABEL)
        axr.set_ylabel(r"piston position $x$ [$\sigma$]")
        xm = max(dg.obs["piston/position"].max(), dp.obs["piston/position"].max())
        axr.set_ylim(0, 1.3 * xm)
        axr.set_xlim(0, 1.05 * max(dg.time[-1], dp.time[-1]))
        axr.legend(loc="upper right", fontsize=6.5)
        axr.set_title(rf"(b) MD, $N_1 = {cp.N1}$, $\alpha = {cp.alpha:g}$", fontsize=8.5)
        F2 = dg.obs.get("right/force")
        if F2 is not None and len(F2) > 10:
            log(f"fig4: gas chamber force on the piston: {np.mean(F2[:50]):.3g} (start) -> "
                f"{np.mean(F2[-50:]):.3g} (end), stop at t = {dg.time[-1]:.4g}; reservoir run stops at t = {dp.time[-1]:.4g}")
        paths = [p for p, _ in got.values()]
        prov = common.provenance(paths, {p.stem: config_hash(c) for p, c in got.values()}, figure="fig4")
        return common.save(fig, out_dir, "fig4", prov)
