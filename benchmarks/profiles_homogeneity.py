"""How far from homogeneous the compressed chamber is while the piston moves (docs/reproduction.md,
"Where the homogeneous-gas assumption fails"): ensemble measures from MD sweeps with profiles.

    granpiston sweep fig1  --seeds 8  --workers 1 --set record.profiles=10 -o DATA/fig1
    granpiston sweep fig2b --seeds 16 --workers 1 --set record.profiles=16 -o DATA/fig2b
    granpiston sweep fig5  --seeds 8  --workers 1 --set record.profiles=10 -o DATA/fig5
    PYTHONPATH=. python benchmarks/profiles_homogeneity.py DATA [-o docs/figures/profiles.png]

The chamber of each run: in the symmetric scenes (fig1, fig2b) the one that is the shorter at
the run's end (the collapsing one; its side is random); in fig5 the right one during the first
excursion (the piston first moves right, t up to its return to Lx/2) and the left one (the dense
chamber that collapses later) up to its collapse. Its bins are read from its far wall (xi = 0)
to the piston face (xi = 1). Per sample of a run:

- n_face, n_wall: the density of the bin at the piston face and at the far wall over the
  chamber's mean density N / (l Ly) (1 for a homogeneous gas; unbiased under counting noise);
- C_n = B sum_b N_b (N_b - 1) / (N (N - 1)): the pair density (the rate of collisions of a
  dilute gas, and so of its Haff cooling) over that of a homogeneous chamber (1 for
  independent uniform disks, whatever the counting noise);
- T_face / T_wall: the temperatures of the same two bins, each over the chamber's
  number-weighted T_b first;
- x-flow energy: sum_b N_b m u_b^2 / 2 over N T_i, less its counting-noise value (T/2 per
  occupied bin for independent velocities): the share of the chamber's kinetic energy in the
  bulk x-flow;
- D / D_enskog: the energy dissipated in the window (recorded, both chambers) over the enskog
  closure's Haff dissipation sum_i N_i zeta_i T_i integrated over the window from the recorded
  N_i, T_i, X (docs/theory.md 2), and D / D_ideal with g = 1 (eq. 2);
- F / F_enskog: the force on the piston from the chamber (the recorded impulse per sampling
  interval) over the enskog closure's N T Z(eta) / l from the chamber's recorded N, T and
  length (docs/theory.md 2), and F / F_ideal with N T / X (eq. 1).

Each measure is averaged over the samples of a run in a window (of time, or of the chamber's
length l), then over the runs that have samples there: mean and standard error over runs. The
density contrast max_b / min_b is that of the ensemble-mean profile in the window, with a
jackknife error over the runs.
"""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path

import numpy as np

from piston_cli import hard_disks
from piston_cli.analysis.profiles import read_profiles
from piston_cli.md import profiles as P


def runs_of(d: Path):
    doc = json.loads((d / "index.json").read_text())
    return [read_profiles(d / r["file"]) for r in doc["runs"] if r.get("status") == "completed"]


def chamber(p, side: int, sel):
    """Per-sample measures of chamber ``side`` of run p over the samples ``sel``, bins oriented
    wall -> piston."""
    name = P.SIDES[side]
    cfg = p.cfg
    N = (cfg.N1, cfg.N2)[side]
    B = p.bins
    n = p.counts(name)[sel]
    T = p.temperature[name][sel]
    u = p.velocity[name][sel]
    if side == 1:
        n, T, u = n[:, ::-1], T[:, ::-1], u[:, ::-1]
    X = p.X[sel]
    length = X if side == 0 else cfg.Lx - X  # nominal X_i
    lacc = length - cfg.sigma
    with np.errstate(invalid="ignore", divide="ignore"):
        nrel = n * B / N
        Tbar = np.nansum(n * T, axis=1) / N
        Trel = T / Tbar[:, None]
        eta = N * np.pi * cfg.sigma ** 2 / 4 / (length * cfg.Ly)
        Z = np.array([hard_disks.henderson_Z(e) for e in eta])
        Tc = p.T[name][sel]
    d = read_force(p, name)[sel]
    Ed, Pe, Pi = dissipation(p)
    with np.errstate(invalid="ignore", divide="ignore"):
        return dict(t=p.time[sel], l=length, nrel=nrel, Trel=Trel, Ed=Ed[sel], Pe=Pe[sel], Pi=Pi[sel],
                    n_face=nrel[:, -1], n_wall=nrel[:, 0],
                    C_n=B * np.sum(n * (n - 1), axis=1) / (N * (N - 1)),
                    # the x-flow's share of the kinetic energy, less its value for independent
                    # velocities (each occupied bin's mean carries T/2 of counting noise)
                    flow=(np.nansum(n * 0.5 * cfg.m * u * u, axis=1) - 0.5 * Tc * np.sum(n > 0, axis=1))
                    / (N * Tc),
                    T_face=Trel[:, -1], T_wall=Trel[:, 0],
                    F_enskog=d / (N * Tc * Z / lacc), F_ideal=d / (N * Tc / length))


def dissipation(p):
    """The dissipated energy (recorded, both chambers) and the Haff predictions of the enskog
    and ideal closures, integrated over the samples (trapezoid): D = sum_i N_i zeta_i T_i with
    zeta_i = A (1 - alpha^2) n_i g(eta_i) sqrt(T_i), n_i = N_i / (X_i Ly), g = 1 (ideal)."""
    from scipy.integrate import cumulative_trapezoid

    from piston_cli.io.h5md import read_observable

    cfg = p.cfg
    A = hard_disks.haff_constant(cfg.sigma, cfg.m) * (1 - cfg.alpha ** 2)
    rate_e = np.zeros(len(p.time))
    rate_i = np.zeros(len(p.time))
    for s, (N, L) in enumerate(((cfg.N1, p.X), (cfg.N2, cfg.Lx - p.X))):
        T = p.T[P.SIDES[s]]
        n = N / (L * cfg.Ly)
        g = np.array([hard_disks.henderson_g(hard_disks.area_fraction(v, cfg.sigma)) for v in n])
        rate_i += N * A * n * np.sqrt(T) * T
        rate_e += N * A * n * g * np.sqrt(T) * T
    Ed = read_observable(p.path, "energy/dissipated")[1]
    return Ed, cumulative_trapezoid(rate_e, p.time, initial=0), cumulative_trapezoid(rate_i, p.time, initial=0)


def read_force(p, name):
    """The recorded force of a chamber on the piston (both positive, docs/output.md)."""
    from piston_cli.io.h5md import read_observable

    return read_observable(p.path, f"{name}/force")[1]


def aggregate(per_run, key_of, windows):
    """Per window [lo, hi) of key_of(measures): mean and s.e. over runs of each run's window mean."""
    out = []
    for lo, hi in windows:
        rows = []
        for m in per_run:
            k = key_of(m)
            w = (k >= lo) & (k < hi)
            if w.sum() == 0:
                continue
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN bin (empty) stays NaN
                rows.append({q: np.nanmean(m[q][w], axis=0) for q in
                             ("n_face", "n_wall", "C_n", "T_face", "T_wall", "F_enskog", "F_ideal",
                              "flow", "nrel", "Trel")})
            d = lambda a: a[w][-1] - a[w][0]
            rows[-1]["D_enskog"] = d(m["Ed"]) / d(m["Pe"]) if w.sum() > 1 else np.nan
            rows[-1]["D_ideal"] = d(m["Ed"]) / d(m["Pi"]) if w.sum() > 1 else np.nan
        if len(rows) < 2:
            continue
        res = dict(lo=lo, hi=hi, runs=len(rows))
        for q in ("n_face", "n_wall", "C_n", "T_face", "T_wall", "F_enskog", "F_ideal", "D_enskog", "D_ideal",
                  "flow"):
            v = np.array([r[q] for r in rows], float)
            v = v[np.isfinite(v)]
            res[q] = (v.mean(), v.std(ddof=1) / np.sqrt(len(v))) if len(v) > 1 else (np.nan, np.nan)
        prof = np.array([r["nrel"] for r in rows])
        tprof = np.array([r["Trel"] for r in rows])
        res["profile"] = prof.mean(0)
        res["tprofile"] = np.nanmean(tprof, 0)
        ratio = lambda a: np.max(a) / np.min(a)
        jk = np.array([ratio(np.delete(prof, i, 0).mean(0)) for i in range(len(prof))])
        n = len(prof)
        res["contrast"] = (ratio(res["profile"]), np.sqrt((n - 1) / n * np.sum((jk - jk.mean()) ** 2)))
        res["T_fw"] = (res["T_face"][0] / res["T_wall"][0],
                       res["T_face"][0] / res["T_wall"][0] * np.hypot(res["T_face"][1] / res["T_face"][0],
                                                                      res["T_wall"][1] / res["T_wall"][0]))
        out.append(res)
    return out


def fmt(v):
    return f"{v[0]:.3f} ± {v[1]:.3f}"


def table(rows, key):
    head = [key, "runs", "contrast max/min", "n_face", "n_wall", "C_n", "T_face/T_wall",
            "F/F_enskog", "F/F_ideal", "D/D_enskog", "D/D_ideal", "x-flow energy"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        lines.append("| " + " | ".join([f"[{r['lo']:.3g}, {r['hi']:.3g})", str(r["runs"]), fmt(r["contrast"]),
                                        fmt(r["n_face"]), fmt(r["n_wall"]), fmt(r["C_n"]), fmt(r["T_fw"]),
                                        fmt(r["F_enskog"]), fmt(r["F_ideal"]), fmt(r["D_enskog"]),
                                        fmt(r["D_ideal"]), fmt(r["flow"])]) + " |")
    return "\n".join(lines)


def log_windows(lo, hi, per_decade):
    e = np.arange(np.log10(lo), np.log10(hi) + 1e-9, 1 / per_decade)
    return list(zip(10 ** e[:-1], 10 ** e[1:]))


def collapse_side(p):
    return 0 if p.X[-1] < 0.5 * p.cfg.Lx else 1


def scenes(data: Path):
    out = {}
    # fig1 and fig2b: the chamber that is the shorter one at the end
    for name, tw in (("fig1", log_windows(1, 1e7, 1)), ("fig2b", log_windows(1, 1e5, 2))):
        if not (data / name).is_dir():
            continue
        runs = runs_of(data / name)
        per = [chamber(p, collapse_side(p), p.time > 0) for p in runs]
        out[name] = dict(runs=runs, per=per, time=aggregate(per, lambda m: m["t"], tw))
        if name == "fig2b":
            lw = [(3, 5), (5, 10), (10, 20), (20, 30), (30, 40), (40, 45), (45, 50.5)]
            out[name]["length"] = aggregate(per, lambda m: m["l"], lw)
    # fig5: the first excursion (right chamber compressed) and the left chamber's collapse
    if not (data / "fig5").is_dir():
        return out
    runs = runs_of(data / "fig5")
    first, late = [], []
    for p in runs:
        k = int(np.argmax(p.X))
        back = np.nonzero((np.arange(len(p.X)) > k) & (p.X < 0.5 * p.cfg.Lx))[0]
        kr = back[0] if len(back) else len(p.X)
        i = np.arange(len(p.X))
        first.append(chamber(p, 1, (p.time > 0) & (i < kr)))
        late.append(chamber(p, 0, (p.time > 0) & (i >= kr) & (p.X > 3.0 + p.cfg.sigma)))
    out["fig5"] = dict(runs=runs, per=first, time=aggregate(first, lambda m: m["t"], log_windows(1, 1e4, 2)))
    out["fig5_left"] = dict(runs=runs, per=late,
                            length=aggregate(late, lambda m: m["l"], [(3, 5), (5, 10), (10, 20), (20, 30),
                                                                      (30, 40), (40, 50.5)]),
                            time=aggregate(late, lambda m: m["t"], log_windows(1e3, 1e6, 2)))
    return out


def figure(res, path: Path):
    import matplotlib.pyplot as plt

    from piston_cli.figures import common

    panels = [("fig1", "time", r"fig1 ($\alpha$ = 0.99): the chamber that ends shorter"),
              ("fig2b", "length", r"fig2b ($\alpha$ = 0.85): the collapsing chamber"),
              ("fig5", "time", r"fig5 ($\alpha$ = 0.95): first excursion (right chamber)"),
              ("fig5_left", "length", r"fig5: the left chamber's collapse")]
    with common.style():
        plt.rcParams["savefig.dpi"] = 100  # a doc figure: a quarter of the style's pixels
        fig, axes = plt.subplots(3, 4, figsize=(12.5, 7.6))
        cmap = plt.get_cmap("viridis")
        for j, (name, key, title) in enumerate(panels):
            rows = res[name][key]
            B = len(rows[0]["profile"])
            xi = (np.arange(B) + 0.5) / B
            for c, r in enumerate(rows):
                color = cmap(c / max(1, len(rows) - 1))
                lab = (f"t in [{r['lo']:.2g}, {r['hi']:.2g})" if key == "time"
                       else f"l in [{r['lo']:.3g}, {r['hi']:.3g})")
                axes[0, j].plot(xi, r["profile"], "o-", ms=2.5, color=color, label=lab)
                axes[1, j].plot(xi, r["tprofile"], "o-", ms=2.5, color=color)
            axes[0, j].set_title(title, fontsize=8)
            axes[0, j].axhline(1, color="0.6", lw=0.6)
            axes[1, j].axhline(1, color="0.6", lw=0.6)
            axes[0, j].legend(fontsize=5.5)
            axes[1, j].set_xlabel(r"$\xi$ (0: far wall, 1: piston face)")
            x = np.array([np.sqrt(r["lo"] * r["hi"]) if key == "time" else 0.5 * (r["lo"] + r["hi"]) for r in rows])
            for q, mk, lab in (("C_n", "o", r"$C_n$ (pair density)"), ("F_enskog", "s", r"$F/F_{enskog}$"),
                               ("D_enskog", "^", r"$D/D_{enskog}$"), ("T_fw", "v", r"$T_{face}/T_{wall}$")):
                v = np.array([r[q] for r in rows])
                axes[2, j].errorbar(x, v[:, 0], yerr=v[:, 1], fmt=mk + "-", ms=3, capsize=2, label=lab)
            axes[2, j].axhline(1, color="0.6", lw=0.6)
            axes[2, j].set_ylim(0.6, 1.4)
            if key == "time":
                axes[2, j].set_xscale("log")
                axes[2, j].set_xlabel("time t")
            else:
                axes[2, j].set_xlabel(r"chamber length $X_i$ [$\sigma$]")
                axes[2, j].invert_xaxis()
            axes[2, j].legend(fontsize=5.5)
        axes[0, 0].set_ylabel(r"density $n_b / n_i$")
        axes[1, 0].set_ylabel(r"temperature $T_b / T_i$")
        axes[2, 0].set_ylabel("ratio (1: homogeneous)")
        fig.tight_layout()
        prov = common.provenance([], {}, figure="profiles homogeneity")
        return common.save(fig, path.parent, path.stem, prov, formats=("png",), path=path)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("data", type=Path)
    ap.add_argument("-o", "--output", type=Path, default=None)
    a = ap.parse_args()
    res = scenes(a.data)
    for name, r in res.items():
        print(f"\n## {name}: {len(r['runs'])} runs")
        for key in ("time", "length"):
            if key in r:
                print(f"\nby {key}:\n")
                print(table(r[key], "t" if key == "time" else "chamber length X_i"))
    if a.output:
        print(figure(res, a.output))


if __name__ == "__main__":
    main()
