"""Fig. 3: the linear theory against MD for the fig. 1 parameter set (fig3 scene: scenes/fig1.toml
with its own seed 1, no snapshots; ``seeds = K`` runs seeds 1..K).

Left: x versus ln t. Gamma is fitted from the spacing of the late maxima in ln s
(:func:`piston_cli.analysis.oscillations.extract_Gamma`, Savitzky-Golay smoothing over a quarter
period) over the window t_from = 3e3 (~2 t0, after the initial random phase) to the first time the
smoothed |xi| exceeds Lx/10 (the linear regime |xi| << Lx/2, docs/theory.md section 3), and printed
beside the analytic Gamma = M gamma^2 / (16 N). With K seeds the mean and standard deviation over
the K realizations are quoted (single runs scatter by ~10%); the fitted maxima of the shown run are
marked.

Right: MD against the linear theory started from the MD state at t* = 1e5 (~70 t0, marked):
the reference state is self-similar, so starting at t* is the same as starting at t = 0 with
T0 -> Tbar(t*) = (T1 + T2)/2 of the MD at t*, t0 -> t0* = Lx / (gamma sqrt(Tbar(t*))) and
t -> t - t*; i.e. s* = 1 + (t - t*)/t0*, which equals s/s(t*) with the MD's own Haff law. The
initial data are the MD samples at t*: xi* = x(t*) - Lx/2, v* = V(t*), and
  * "exact, full MD state": the third datum from the MD temperature asymmetry
    theta* = (T1 - T2)/2 at t*, xi''(s*=1) = -xi*/(2 Gamma) + Lx theta*/(4 Gamma Tbar)
    (theory.linear_initial_data with theta10, passed to linear_solution as a0 = xi''/t0*^2);
  * "exact, theta* = 0": linear_solution(..., a0=None), the paper's theta_i = 0 at the start;
  * "eq. 8": the paper's small-Gamma formula for the velocity kick v*, plus the exact response to
    xi* (eq. 8 assumes xi = 0 at the start).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from piston_cli import theory as th
from piston_cli.config import config_hash
from piston_cli import scene_runs as scenes
from piston_cli.figures import common

T_STAR = 1e5  # ~70 t0: the seed-1 piston is still within 2 sigma of the middle; its drift has begun


def fit_run(d, cfg):
    """(GammaFit or None, t_from, t_to, message) for one run: the shared fit of analysis."""
    from piston_cli.analysis.oscillations import fit_run as fit

    g = th.gamma_i(cfg.N1, cfg.alpha, cfg.Ly, cfg.sigma, cfg.m)
    return fit(d.time, d.obs["piston/position"], cfg.Lx, th.t0(cfg.Lx, g, cfg.T1))


def linear_from_state(d, cfg, t_star):
    """Exact linear solutions and eq. 8 from the MD state at (the sample nearest) t_star."""
    t, x, v = d.time, d.obs["piston/position"], d.obs["piston/velocity"]
    T1, T2 = d.obs["left/temperature"], d.obs["right/temperature"]
    i = int(np.argmin(np.abs(t - t_star)))
    ts = float(t[i])
    g = th.gamma_i(cfg.N1, cfg.alpha, cfg.Ly, cfg.sigma, cfg.m)
    G = th.Gamma(cfg.M, g, cfg.N1)
    Tbar = 0.5 * (T1[i] + T2[i])
    t0s = th.t0(cfg.Lx, g, Tbar)
    xi0, v0 = float(x[i] - cfg.Lx / 2), float(v[i])
    theta = 0.5 * float(T1[i] - T2[i])
    _, _, d2 = th.linear_initial_data(xi0, v0, G, t0s, theta10=theta, Lx=cfg.Lx, T0=Tbar)
    tt = np.geomspace(ts, t[-1], 2000)
    tau = tt - ts
    full = th.linear_solution(tau, G, t0s, xi0=xi0, v0=v0, a0=d2 / t0s**2)
    zero = th.linear_solution(tau, G, t0s, xi0=xi0, v0=v0, a0=None)
    eq8 = (th.eq8_xi(tau, G, t0s, v0, cfg.alpha, cfg.M, Tbar, cfg.Lx, cfg.Ly, cfg.sigma, cfg.m)
           + th.linear_solution(tau, G, t0s, xi0=xi0, v0=0.0, a0=None))
    return dict(i=i, t_star=ts, x_star=float(x[i]), tt=tt, full=full, zero=zero, eq8=eq8,
                Gamma=G, t0s=t0s, xi0=xi0, v0=v0, theta=theta)


def make(data_dir, out_dir, seeds: int = 1, log=print, overrides=None) -> list[Path]:
    import matplotlib.pyplot as plt

    from piston_cli.io.h5md import read_run

    runs = []
    for k in range(max(1, int(seeds))):
        p, c = scenes.ensure_scene("fig3", data_dir, log, extra=[f"seed={k + 1}"], overrides=overrides)
        runs.append((p, c))
    p0, cfg = runs[0]
    d = read_run(p0)
    fits = []
    for p, c in runs:
        f, t_from, t_to, msg = fit_run(read_run(p) if p != p0 else d, c)
        fits.append((f, t_from, t_to, msg))
        log(f"fig3: seed {c.seed}: " + (f"Gamma = {f.Gamma:.4g} from {len(f.maxima_u)} maxima, "
                                        f"t in [{t_from:.3g}, {t_to:.3g}]" if f else f"no fit ({msg})"))
    g = th.gamma_i(cfg.N1, cfg.alpha, cfg.Ly, cfg.sigma, cfg.m)
    G_an = th.Gamma(cfg.M, g, cfg.N1)
    t0 = th.t0(cfg.Lx, g, cfg.T1)
    ok = [f.Gamma for f, *_ in fits if f is not None]
    if ok:
        spread = f"sd {np.std(ok, ddof=1):.2g} over {len(ok)} runs" if len(ok) > 1 else "1 run"
        log(f"fig3: fitted Gamma = {np.mean(ok):.4g} ({spread}); analytic {G_an:.4g}")
    t, x = d.time, d.obs["piston/position"]
    with common.style():
        fig, (axl, axr) = plt.subplots(1, 2, figsize=(7.0, 2.9), gridspec_kw=dict(wspace=0.25))
        sel = t >= 1.0
        axl.plot(np.log(t[sel]), x[sel], color="k", lw=0.8, label=f"MD (seed {cfg.seed})")
        f0, tf0, tt0, msg0 = fits[0]
        if f0 is not None:
            tm = t0 * np.expm1(f0.maxima_u)
            axl.plot(np.log(tm), np.interp(tm, t, x), "v", color="C1", ms=3.5, label="fitted maxima")
            axl.axvspan(np.log(tf0), np.log(tt0), color="0.92", zorder=0, label="fit window")
        good = [f.Gamma for f, *_ in fits if f is not None]
        if len(good) > 1:
            fit_txt = (rf"MD: $\Gamma = ({np.mean(good) * 1e3:.2f} \pm {np.std(good, ddof=1) * 1e3:.2f})"
                       rf"\times 10^{{-3}}$" + f"\n(mean, sd of {len(good)} runs)")
        elif good:
            fit_txt = rf"MD: $\Gamma = {good[0] * 1e3:.2f}\times 10^{{-3}}$"
        else:
            fit_txt = "MD: no fit (" + msg0[:40] + ")"
        axl.text(0.03, 0.05, fit_txt + "\n" + rf"theory: $\Gamma = M\gamma^2/16N = {G_an * 1e3:.2f}\times 10^{{-3}}$",
                 transform=axl.transAxes, fontsize=7.5, va="bottom")
        axl.set_xlabel(r"$\ln t$")
        axl.set_ylabel(r"piston position $x$ [$\sigma$]")
        axl.legend(loc="upper right")
        axl.set_title("(a) oscillations in $\\ln t$")
        lo, hi = np.min(x[sel]), np.max(x[sel])
        axl.set_ylim(lo - 0.25 * (hi - lo), hi + 0.35 * (hi - lo))

        axr.plot(t[sel], x[sel], color="k", lw=0.8, label="MD")
        t_star = min(T_STAR, 0.1 * t[-1])
        try:
            L = linear_from_state(d, cfg, t_star)
        except (ValueError, RuntimeError) as exc:
            L = None
            log(f"fig3: no linear comparison ({exc})")
        if L is not None:
            off = cfg.Lx / 2
            axr.plot(L["tt"], off + L["full"], color="C1", lw=1.2, label=r"linear, exact (MD $x, v, \vartheta$ at $t^*$)")
            axr.plot(L["tt"], off + L["zero"], color="C0", lw=1.0, ls="--", label=r"linear, exact, $\vartheta(t^*) = 0$")
            axr.plot(L["tt"], off + L["eq8"], color="C2", lw=1.0, ls=":", label=r"eq. (8), $\vartheta(t^*) = 0$ (on the dashed line)")
            axr.plot([L["t_star"]], [L["x_star"]], "o", color="k", ms=4.5, zorder=6)
            axr.annotate("$t^*$", (L["t_star"], L["x_star"]), xytext=(-12, 6), textcoords="offset points", fontsize=8)
            log(f"fig3: t* = {L['t_star']:.4g}, xi* = {L['xi0']:.3g}, v* = {L['v0']:.3g}, theta* = {L['theta']:.3g}, t0* = {L['t0s']:.4g}")
        axr.set_xscale("log")
        axr.set_xlim(max(1.0, 0.3 * t_star), t[-1] * 1.3)
        m = t >= 0.3 * t_star
        lo, hi = np.min(x[m]), np.max(x[m])
        if L is not None:
            lo = min(lo, np.min(cfg.Lx / 2 + L["full"]))
            hi = max(hi, np.max(cfg.Lx / 2 + L["full"]))
        pad = max(0.1 * (hi - lo), 1.0)
        axr.set_ylim(max(0.0, lo - 3 * pad), min(cfg.Lx, hi + pad))
        axr.axhline(cfg.Lx / 2, color="0.6", lw=0.6, ls=":")
        axr.set_xlabel(r"time $t$ [$\sigma\sqrt{m/k_BT_0}$]")
        axr.set_ylabel(r"piston position $x$ [$\sigma$]")
        axr.legend(loc="lower left", fontsize=6.5)
        axr.set_title("(b) MD vs linear theory from $t^*$")
        paths = [p for p, _ in runs]
        prov = common.provenance(paths, {p.stem: config_hash(c) for p, c in runs}, figure="fig3")
        return common.save(fig, out_dir, "fig3", prov)
