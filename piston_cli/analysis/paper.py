"""The paper's comparisons as numbers (`granpiston compare --figure 3|5`).

fig. 3: Gamma fitted from the oscillation maxima of the fig. 1 scene, over several realizations,
against the analytic Gamma (the paper: 5.9e-3 fitted, 6.2e-3 analytic, "3 to 9 %" apart).
fig. 5: the asymmetric scene, MD against the ODE (both closures): first motion, its maximum
excursion, the reversal time (back through x0) and the collapse side and time.
Runs come from the data directory (reused when their configuration hash matches).
"""

from __future__ import annotations

import math

import numpy as np


def _stats(values):
    v = np.asarray([x for x in values if x is not None], float)
    if not v.size:
        return dict(n=0, mean=None, std=None, sem=None)
    std = float(v.std(ddof=1)) if v.size > 1 else None
    return dict(n=int(v.size), mean=float(v.mean()), std=std, sem=None if std is None else std / math.sqrt(v.size))


def figure3(data_dir, seeds: int = 8, log=print, overrides=None) -> dict:
    from piston_cli.analysis.compare import run_info
    from piston_cli.scene_runs import ensure_scene
    from piston_cli.io.h5md import read_run

    rows = []
    Gamma_th = None
    for seed in range(1, seeds + 1):
        path, cfg = ensure_scene("fig3", data_dir, log, extra=[f"seed={seed}"], overrides=overrides,
                                  tag=f"fig3-seed{seed}")
        info = run_info(read_run(path), str(path))
        Gamma_th = info.Gamma_theory
        rel = None if info.Gamma_fit is None else info.Gamma_fit / Gamma_th - 1.0
        rows.append(dict(seed=seed, file=str(path), Gamma_fit=info.Gamma_fit, relative_difference=rel))
    s = _stats(r["Gamma_fit"] for r in rows)
    rels = [abs(r["relative_difference"]) for r in rows if r["relative_difference"] is not None]
    return dict(
        figure=3, Gamma_theory=Gamma_th, Gamma_fit=s, realizations=rows,
        abs_relative_difference=dict(min=min(rels) if rels else None, median=float(np.median(rels)) if rels else None,
                                     max=max(rels) if rels else None),
        paper=dict(Gamma_theory=6.2e-3, Gamma_fit=5.9e-3, relative_difference="3 to 9 %"),
    )


def figure5(data_dir, seeds: int = 1, log=print, overrides=None) -> dict:
    from piston_cli.analysis.collapse import first_collapse, reversal
    from piston_cli.scene_runs import ensure_scene
    from piston_cli.io.h5md import read_run

    out = []
    runs = [("md", "fig5", [f"seed={s}"], f"fig5-seed{s}") for s in range(1, seeds + 1)]
    runs += [("ode/ideal", "fig5_ode_ideal", [], None), ("ode/enskog", "fig5_ode_enskog", [], None)]
    for label, scene, extra, tag in runs:
        path, cfg = ensure_scene(scene, data_dir, log, extra=extra, overrides=overrides, tag=tag)
        r = read_run(path)
        x = r.obs["piston/position"]
        rv = reversal(r.time, x, cfg.x0) or {}
        col = first_collapse(r.time, x, cfg.Lx, cfg.N1, cfg.N2, cfg.Ly, cfg.sigma)
        out.append(dict(run=label, seed=cfg.seed if cfg.model == "md" else None, file=str(path),
                        first_motion=rv.get("direction"), max_excursion=rv.get("max_excursion"),
                        time_of_max=rv.get("time_of_max"), reversal_time=rv.get("return_time"),
                        collapse_side=col.side, collapse_time=col.time))
    return dict(figure=5, runs=out,
                paper="first motion to the right (towards low pressure), reversal, collapse of the left (dense) chamber")


def format_figure(d: dict) -> str:
    f = lambda v: "-" if v is None else (f"{v:.4g}" if isinstance(v, float) else str(v))
    if d["figure"] == 3:
        g = d["Gamma_fit"]
        lines = [f"fig. 3: Gamma from the oscillation maxima of the fig. 1 scene ({g['n']} realizations)",
                 f"  analytic Gamma        {f(d['Gamma_theory'])}   (paper 6.2e-3)",
                 f"  fitted Gamma          {f(g['mean'])} +- {f(g['sem'])} (std {f(g['std'])})   (paper 5.9e-3)",
                 f"  |fit/analytic - 1|    median {f(d['abs_relative_difference']['median'])}, "
                 f"range {f(d['abs_relative_difference']['min'])} - {f(d['abs_relative_difference']['max'])}   (paper: 3-9 %)"]
        for r in d["realizations"]:
            lines.append(f"    seed {r['seed']:>3}: Gamma = {f(r['Gamma_fit'])}  ({f(r['relative_difference'])})")
        return "\n".join(lines)
    lines = ["fig. 5: asymmetric scene N1 = 50, N2 = 20 (P1 > P2 at t = 0)",
             f"  {'run':<11} {'first motion':>12} {'max excursion':>13} {'at t':>9} {'back at x0':>10} {'collapse':>8} {'t_collapse':>10}"]
    for r in d["runs"]:
        lines.append(f"  {r['run']:<11} {f(r['first_motion']):>12} {f(r['max_excursion']):>13} {f(r['time_of_max']):>9} "
                     f"{f(r['reversal_time']):>10} {f(r['collapse_side']):>8} {f(r['collapse_time']):>10}")
    lines.append(f"  paper: {d['paper']}")
    return "\n".join(lines)
