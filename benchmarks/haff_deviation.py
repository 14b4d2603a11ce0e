"""Where Haff's law stops holding (issue 23, part 3; docs/theory.md section 11).

Fixed piston (M = "inf"): each run holds two independent, identical chambers of N disks at
n = 0.04 (area fraction 0.031), the fig. 1 chamber (50 x 50) and the same gas in chambers of
4x and 16x the area. For alpha in ALPHAS the ensemble mean of T_i / T_Haff over all chambers
gives the onset (first 10 % departure, bootstrap error over chambers), the collisions per disk
there, the direction, and the density inhomogeneity of the snapshot nearest the onset; beside it
the linear shear-mode criterion (L / L_c, and the closed box's k_box / k_perp).

    python benchmarks/haff_deviation.py --run DATA     # runs the missing sweeps (nice 19, 1 worker)
    python benchmarks/haff_deviation.py DATA [--figure docs/figures/haff_deviation.png]

DATA/<size>_a<alpha>/ is one sweep directory (`granpiston sweep fig1 --set ... -o ...`).
Units: k_B = 1, lengths in sigma, times in sigma sqrt(m / k_B T0), T0 = 1.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from piston_cli.analysis import haff
from piston_cli.io.h5md import read_run

ALPHAS = (0.99, 0.95, 0.9, 0.85, 0.7)
DENSITY = 0.04
CELL = 12.5            # side of the coarse-graining cells (sigma): 6.25 disks per cell on average
TAU_MAX = {0.99: 2000.0}   # collisions per disk per run (default below); alpha = 0.99: fig. 1's 1e7
TAU_DEFAULT = 600.0


@dataclass(frozen=True)
class Size:
    name: str
    N: int        # disks per chamber
    side: float   # chamber side (square chambers: Lx = 2 side, Ly = side)
    seeds: int    # runs (two chambers each)


SIZES = (Size("fig1", 100, 50.0, 16), Size("4x", 400, 100.0, 8), Size("16x", 1600, 200.0, 4))


def case_dir(data: Path, size: Size, alpha: float) -> Path:
    return data / f"{size.name}_a{alpha}"


#: Extra sweeps with velocities in the snapshots: the share of the energy in the flow.
FLOW_CASES = (("4x", 0.7, 2), ("16x", 0.7, 2))
FLOW_CELL = 25.0       # 25 disks per cell: the thermal floor of the flow share is ~1/25


def sweep_command(data: Path, size: Size, alpha: float, velocities: int = 0) -> list[str]:
    """The sweep of one (size, alpha): log-spaced samples every ~2 collisions per disk,
    snapshots every ~10, to tau_max. The kinetic energy is re-summed every 8 N events
    (md.sync_events; N disks per chamber): T falls to ~1e-67, and the running sum alone keeps
    T only down to ~1e-15 of its start."""
    t0 = haff.haff_t0(DENSITY, alpha, 1.0)
    tau_max = TAU_MAX.get(alpha, TAU_DEFAULT)
    t_end = t0 * math.expm1(tau_max * (1.0 - alpha * alpha) / 4.0)
    per_decade = max(10, round(4.6 / (1.0 - alpha * alpha)))
    snaps = max(2, round(0.92 / (1.0 - alpha * alpha)))
    sets = {"M": '"inf"', "alpha": alpha, "N1": size.N, "N2": size.N, "Lx": 2 * size.side,
            "Ly": size.side, "t_end": f"{t_end:.6e}", "record.per_decade": per_decade,
            "record.t_min": 1.0, "record.snapshots": "[]", "record.snapshots_per_decade": snaps,
            "md.sync_events": max(1000, 8 * size.N)}
    out = case_dir(data, size, alpha)
    if velocities:
        sets["record.snapshot_velocities"] = "true"
        out = out.with_name("flow_" + out.name)
    cmd = ["nice", "-n", "19", sys.executable, "-m", "piston_cli", "sweep", "fig1",
           "--seeds", str(velocities or size.seeds), "--workers", "1", "-o", str(out)]
    for k, v in sets.items():
        cmd += ["--set", f"{k}={v}"]
    return cmd


def load_case(d: Path):
    """(t, ratios [chambers, samples], tau [chambers, samples], snapshots) of a sweep directory;
    runs that stopped early are cut to the shortest one."""
    runs = []
    for f in sorted(d.glob("*.h5")):
        r = read_run(f)
        if r.attrs.get("status") == "completed":
            runs.append((f, r))
    if not runs:
        return None
    n = min(len(r.time) for _, r in runs)
    t = runs[0][1].time[:n]
    R, tau, snaps = [], [], []
    for f, r in runs:
        c = tomllib.loads(r.attrs["config"])
        N, alpha = c["N1"], c["alpha"]
        t0 = haff.haff_t0(N / (c["Lx"] / 2 * c["Ly"]), alpha, 1.0)
        for side in ("left", "right"):
            R.append(haff.haff_ratio(t, r.obs[f"{side}/temperature"][:n], 1.0, t0))
        # the chambers are independent and alike: both get the run's mean collisions per disk
        tau_run = haff.collisions_per_disk(r.obs["collisions"][:n], 2 * N)
        tau += [tau_run, tau_run]
        with h5py.File(f) as h:
            snaps.append((h["particles/disks/position/time"][:], h["particles/disks/position/value"][:],
                          h["particles/disks/species"][:], c))
    return t, np.array(R), np.array(tau), snaps


def inhomogeneity(snaps, time: float) -> tuple[float, float]:
    """Mean over chambers of the cell-occupancy variance ratio and of S(k_min) at the snapshot
    nearest `time` (in ln t)."""
    v, s = [], []
    for ts, pos, species, c in snaps:
        k = int(np.argmin(np.abs(np.log(np.maximum(ts, 1e-300)) - math.log(time))))
        side, Ly = c["Lx"] / 2, c["Ly"]
        for sp, (lo, hi) in ((0, (0.0, side)), (1, (side, 2 * side))):
            xy = pos[k][species == sp]
            cells = (round(side / CELL), round(Ly / CELL))
            v.append(haff.occupancy_variance_ratio(xy, (lo, hi), (0.0, Ly), cells))
            s.append(haff.structure_factor_kmin(xy, (lo + 0.5, hi - 0.5), (0.5, Ly - 0.5)))
    return float(np.mean(v)), float(np.mean(s))


def _tau_at(times, t, tau_mean):
    """Collisions per disk of the ensemble at the given times (interpolated in ln t)."""
    return np.interp(np.log(times), np.log(np.maximum(t, 1e-300)), tau_mean)


def analyse(data: Path):
    rows = []
    for size in SIZES:
        for alpha in ALPHAS:
            d = case_dir(data, size, alpha)
            case = load_case(d) if d.is_dir() else None
            if case is None:
                continue
            t, R, tau, snaps = case
            tau_mean = tau.mean(axis=0)
            o, boot, missing = haff.bootstrap_onset(t, R, n_boot=500)
            each = [e for e in haff.chamber_onsets(t, R) if e is not None]
            Lc = haff.shear_critical_length(DENSITY, alpha)
            kb = haff.box_shear_k(size.side, size.side) / haff.shear_mode_kperp(DENSITY, alpha)
            row = dict(size=size.name, N=size.N, alpha=alpha, runs=len(R) // 2, L=size.side,
                       L_Lc=size.side / Lc, kbox_kperp=kb, estimate=haff.onset_estimate(size.N, alpha, kb),
                       tau_end=float(tau_mean[-1]),
                       t_end=float(t[-1]), t=t, R=R, tau=tau, snaps=snaps, missing=missing,
                       n_each=len(each), chambers=len(R), onset=None, direction=0)
            if each:
                row["tau_each"] = np.percentile(_tau_at([e.time for e in each], t, tau_mean), (16, 50, 84))
            if o is not None:
                row.update(onset=o.time, direction=o.direction,
                           tau_onset=float(_tau_at([o.time], t, tau_mean)[0]),
                           t_band=np.percentile(boot, (16, 84)),
                           tau_band=np.percentile(_tau_at(boot, t, tau_mean), (16, 84)))
            row["inhom"] = inhomogeneity(snaps, o.time if o is not None else t[-1])
            row["inhom0"] = inhomogeneity(snaps, t[1])
            row["inhom_end"] = inhomogeneity(snaps, t[-1])
            row["ratio_end"] = float(R[:, -1].mean())
            row["max_dev"] = float(np.max(np.abs(R.mean(axis=0) - 1.0)))
            row["scatter"] = float(np.std(R[:, len(t) // 2:], axis=0, ddof=1).mean())
            rows.append(row)
    return rows


def flow_table(data: Path) -> None:
    """Share of the kinetic energy in the coarse-grained flow (FLOW_CELL cells), mean over the
    chambers of the velocity sweeps, against the collisions per disk."""
    for name, alpha, _ in FLOW_CASES:
        size = next(z for z in SIZES if z.name == name)
        d = case_dir(data, size, alpha)
        d = d.with_name("flow_" + d.name)
        if not d.is_dir():
            continue
        frac, taus = [], []
        for f in sorted(d.glob("*.h5")):
            r = read_run(f)
            if r.attrs.get("status") != "completed":
                continue
            with h5py.File(f) as h:
                ts = h["particles/disks/position/time"][:]
                pos = h["particles/disks/position/value"][:]
                vel = h["particles/disks/velocity/value"][:]
                sp = h["particles/disks/species"][:]
            tau = haff.collisions_per_disk(r.obs["collisions"], 2 * size.N)
            taus.append(np.interp(np.log(np.maximum(ts, 1e-300)), np.log(np.maximum(r.time, 1e-300)), tau))
            cells = (round(size.side / FLOW_CELL),) * 2
            frac.append([np.mean([haff.flow_energy_fraction(
                pos[k][sp == c], vel[k][sp == c], (c * size.side, (c + 1) * size.side), (0.0, size.side), cells)
                for c in (0, 1)]) for k in range(len(ts))])
        if not frac:
            continue
        n = min(map(len, frac))
        tau_m = np.mean([x[:n] for x in taus], axis=0)
        fr = np.mean([x[:n] for x in frac], axis=0)
        # the snapshots nearest to these collisions per disk
        ks = sorted({int(np.argmin(np.abs(tau_m - x))) for x in (0, 10, 20, 30, 50, 100, 200, 500, tau_m[-1])})
        print(f"\nflow share of the kinetic energy, alpha = {alpha}, {size.side:.0f}x{size.side:.0f} chambers "
              f"({len(frac)} runs, {cells[0]}x{cells[1]} cells; thermal floor ~{cells[0] * cells[1] / size.N:.3f}):")
        print("| collisions per disk | " + " | ".join(f"{tau_m[k]:.0f}" for k in ks) + " |")
        print("|---|" + "---|" * len(ks))
        print("| flow / total | " + " | ".join(f"{fr[k]:.3f}" for k in ks) + " |")


def print_table(rows) -> None:
    print("| alpha | chamber | N | runs | onset t [16-84 %] | collisions/disk at onset [16-84 %] "
          "| per chamber: collisions/disk at its onset [16, 50, 84 %] (else: std of T/T_Haff) | direction | var/Poisson at onset (t = 1) "
          "| S(k_min) at onset | var/Poisson, S(k_min) at end | L/L_c | k_box/k_perp | estimated onset tau | max dev. | <T/T_Haff> at end (tau) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        box = f"{r['L']:.0f}x{r['L']:.0f}"
        v, s = r["inhom"]
        v0, _ = r["inhom0"]
        if r["onset"] is None:
            on, tau_on, dr = f"> {r['t_end']:.3g}", f"> {r['tau_end']:.0f}", "none"
            at = "at end"
        else:
            lo, hi = r["t_band"]
            on = f"{r['onset']:.3g} [{lo:.3g}, {hi:.3g}]"
            lo, hi = r["tau_band"]
            tau_on = f"{r['tau_onset']:.0f} [{lo:.0f}, {hi:.0f}]"
            dr = "up" if r["direction"] > 0 else "down"
            at = ""
        if r["missing"] > 0:
            dr += f" ({100 * (1 - r['missing']):.0f} % of resamples depart)"
        if r["onset"] is not None:
            each = "{:.0f}, {:.0f}, {:.0f}".format(*r["tau_each"]) + f" ({r['n_each']}/{r['chambers']})"
        else:
            each = f"none; scatter ± {r['scatter']:.2f}"
        print(f"| {r['alpha']} | {box} | {r['N']} | {r['runs']} | {on} | {tau_on} | {each} | {dr} "
              f"| {v:.2f} ({v0:.2f}) {at} | {s:.1f} | {r['inhom_end'][0]:.1f}, {r['inhom_end'][1]:.0f} | {r['L_Lc']:.2f} "
              f"| {r['kbox_kperp']:.2f} | {r['estimate']:.0f} "
              f"| {100 * r['max_dev']:.0f} % | {r['ratio_end']:.2f} ({r['tau_end']:.0f}) |")


def figure(rows, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    unstable = [r for r in rows if r["alpha"] == 0.7 and r["onset"] is not None]
    show = max(unstable, key=lambda r: r["N"]) if unstable else None
    fig = plt.figure(figsize=(12, 7.4))
    gs = fig.add_gridspec(2, 4, height_ratios=(1, 1.1))
    colors = dict(zip(ALPHAS, ("C0", "C1", "C2", "C3", "C4")))
    styles = {"fig1": ":", "4x": "--", "16x": "-"}
    ax = fig.add_subplot(gs[1, :])
    for r in rows:
        ax.plot(r["tau"].mean(axis=0), r["R"].mean(axis=0), styles[r["size"]], color=colors[r["alpha"]],
                lw=1.3, label=f"α = {r['alpha']}, {r['L']:.0f}²")
    for lev in (0.9, 1.1):
        ax.axhline(lev, color="0.6", lw=0.6)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(1, None)
    ax.set_ylim(0.8, 6.0)
    ax.set_yticks([0.9, 1.0, 1.1, 1.5, 2, 3, 4, 5])
    ax.set_yticklabels(["0.9", "1", "1.1", "1.5", "2", "3", "4", "5"])
    ax.minorticks_off()
    ax.set_xlabel("collisions per disk τ")
    ax.set_ylabel("⟨T⟩ / T_Haff")
    ax.legend(ncol=1, fontsize=7, loc="upper left", bbox_to_anchor=(1.005, 1.0))
    ax.set_title("ensemble mean over chambers (fixed piston, n = 0.04): dotted 50², dashed 100², "
                 "solid 200² chambers; grey: ±10 %", fontsize=9)
    if show is not None:
        ts, pos, species, c = show["snaps"][0]
        side = c["Lx"] / 2
        tau_mean = show["tau"].mean(axis=0)
        tau_snap = _tau_at(np.maximum(ts, 1e-300), show["t"], tau_mean)
        on = show["tau_onset"]
        for j, target in enumerate((0.5 * on, on, min(3.0 * on, tau_snap[-1]), tau_snap[-1])):
            k = int(np.argmin(np.abs(tau_snap - target)))
            a = fig.add_subplot(gs[0, j])
            xy = pos[k][species == 0]
            a.scatter(xy[:, 0], xy[:, 1], s=0.6 if show["N"] > 1000 else 2.0, c="k", lw=0)
            v = haff.occupancy_variance_ratio(xy, (0.0, side), (0.0, c["Ly"]),
                                              (round(side / CELL), round(c["Ly"] / CELL)))
            a.set_xlim(0, side), a.set_ylim(0, c["Ly"]), a.set_aspect("equal")
            a.set_xticks([]), a.set_yticks([])
            a.set_title(f"τ = {tau_snap[k]:.0f}: var/Poisson {v:.1f}", fontsize=9)
        fig.text(0.5, 0.965, f"α = 0.7, one {side:.0f} x {c['Ly']:.0f} chamber of {show['N']} disks "
                 f"(ensemble onset at τ = {on:.0f})", ha="center", fontsize=10)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    print(f"figure: {path}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("data", type=Path)
    p.add_argument("--run", action="store_true", help="run the missing sweeps first")
    p.add_argument("--only", default=None, help="with --run: only this size (fig1, 4x, 16x)")
    p.add_argument("--figure", type=Path, default=None)
    a = p.parse_args(argv)
    if a.run:
        for size in SIZES:
            if a.only and size.name != a.only:
                continue
            for alpha in sorted(ALPHAS):
                subprocess.run(sweep_command(a.data, size, alpha), check=True)
        for name, alpha, k in FLOW_CASES:
            if not a.only or a.only == name:
                size = next(z for z in SIZES if z.name == name)
                subprocess.run(sweep_command(a.data, size, alpha, velocities=k), check=True)
    rows = analyse(a.data)
    print_table(rows)
    flow_table(a.data)
    if a.figure:
        figure(rows, a.figure)
    return 0


if __name__ == "__main__":
    sys.exit(main())
