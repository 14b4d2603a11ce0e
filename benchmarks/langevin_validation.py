"""Validation of model = "langevin" against MD ensembles of the same scenes (issue 22, items 4-5).

Usage (the sweeps are the ordinary CLI; this script only reads them):

    granpiston sweep fig2b --seeds 256 -o runs/v/md_fig2b --workers 1
    granpiston sweep fig2b --set model="langevin" --seeds 256 -o runs/v/lg_fig2b --workers 1
    granpiston run fig1 --set alpha=1.0 --set t_end=2e6 --set "record.snapshots=[]" \\
        --set record.dt=20.0 -o runs/v/md_eq.h5
    python benchmarks/langevin_validation.py --md runs/v/md_fig2b --model runs/v/lg_fig2b \\
        [--model DIR ...] --md-eq runs/v/md_eq.h5

It prints, in markdown:
* fig. 2b: P(left | collapse) with its 95 % Wilson interval, the collapse-time median and
  quartiles (chamber shorter than 3 sigma, the scene's stop criterion) of each ensemble, their
  ratio to the MD's, and the piston temperature M <V^2> / T_gas at t = 1e2, 1e3, 1e4 (ensemble
  means over the runs still going at t; T_gas = (N1 T1 + N2 T2) / (N1 + N2));
* the cost: median wall seconds per run and per realization of the simulation itself;
* alpha = 1 (fig. 1 box): var X and M <V^2> / T of the long MD run (samples after t = 3e5, once
  heat has crossed the piston), of langevin ensembles of both closures and of T7.9.

The fig. 5 gap (docs/accuracy.md, fig5): with the fig5 sweeps (``--set "record.snapshots=[]"``,
MD and langevin variants) and the two ODE runs,

    python benchmarks/langevin_validation.py --no-eq --t-end 1e7 --traj runs/v/md_fig5 \\
        runs/v/lg_fig5 ... ode_ideal.h5 ode_enskog.h5 --decompose --evidence \\
        [--handoff 4570] [--pair-count 4570]

prints E_traj by phase and by decade (--decompose), the piston temperature, spread, extrema,
the MD's force against the closures and each MD chamber's energy budget (--evidence), the models
started from the MD's states (--handoff T) and the what-if of a Haff rate with N_i (N_i - 1)
pairs (--pair-count T).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from piston_cli import config, kinetics, langevin
from piston_cli.io.h5md import read_run
from piston_cli.stats import sweep_stats

TIMES = (1e2, 1e3, 1e4)
EQ_FROM = 3e5


def _runs(d: Path) -> list[dict]:
    doc = json.loads((d / "index.json").read_text())
    return [r for r in doc["runs"] if r.get("status") == "completed"]


def piston_temperature(d: Path) -> tuple[list[float], list[int]]:
    """M <V^2> / <T_gas> at TIMES over the runs still going (sample at or before t):
    piston_cli.analysis.fluctuations, the definition the fluctuations figure uses."""
    from piston_cli.analysis import fluctuations

    ens = fluctuations.load(d, grid=np.array(TIMES))
    return [float(v) for v in ens.piston_temperature], [int(n) for n in ens.going]


def mean_curve(files: list[Path], folded: bool, grid: np.ndarray) -> np.ndarray:
    """Mean over runs of f(t) on the grid (sample at or before t; a stopped run holds its last
    value): f = |X - Lx/2| (folded, symmetric scenes) or X."""
    acc = np.zeros_like(grid)
    for f in files:
        run = read_run(f)
        x = run.obs["piston/position"]
        Lx = config.from_dict(__import__("tomllib").loads(run.config_toml)).Lx
        v = np.abs(x - Lx / 2) if folded else x
        i = np.clip(np.searchsorted(run.time, grid, side="right") - 1, 0, len(x) - 1)
        acc += v[i]
    return acc / len(files)


def trajectory_table(md: Path, others: list[Path], folded: bool, t_end: float) -> str:
    """E_traj = rms over a log grid (141 times from 1 to t_end) of F_method - F_MD (docs/accuracy.md)."""
    grid = np.logspace(0, math.log10(t_end), 141)
    files = lambda d: [d / r["file"] for r in _runs(d)] if d.is_dir() else [d]
    ref = mean_curve(files(md), folded, grid)
    rows = []
    for d in others:
        F = mean_curve(files(d), folded, grid)
        rows.append(f"| {d.name} | {len(files(d))} | {math.sqrt(np.mean((F - ref) ** 2)):.3g} |")
    return (f"reference: {len(files(md))} MD runs of {md.name}\n\n| method | runs | E_traj [sigma] |\n|---|---|---|\n"
            + "\n".join(rows))


def _files(d: Path) -> list[Path]:
    return [d / r["file"] for r in _runs(d)] if d.is_dir() else [d]


def window_edges(md: Path, t_end: float) -> list[float]:
    """The fig. 5 trajectory's phases from the MD mean X(t): t = 1; its first maximum (the
    approach to the pressure balance ends); its last extremum (the oscillations end); a quarter of
    the MD runs collapsed (the drift ends); three quarters collapsed (the collapse ends); t_end.
    Collapse: the default criterion (sweep_stats)."""
    grid = np.logspace(0, math.log10(t_end), 701)
    F = mean_curve(_files(md), False, grid)
    ext = zigzag(F, 0.3)
    ct = sweep_stats(md)["points"][0]["collapse_time"]
    return [1.0, float(grid[ext[0]]), float(grid[ext[-1]]), float(ct["q1"]), float(ct["q3"]), t_end]


def decomposition_table(md: Path, others: list[Path], t_end: float, edges: list[float]) -> str:
    """E_traj split by time window: E_w = sqrt(sum over the window's grid points of (F - F_MD)^2 /
    141), so that the windows' E_w^2 add up to E_traj^2; with each window's own rms in brackets."""
    grid = np.logspace(0, math.log10(t_end), 141)
    ref = mean_curve(_files(md), False, grid)
    # grid points before edges[0] (runs started later, from an MD state) are in no window
    win = np.where(grid < edges[0] * (1 - 1e-12), -1, np.clip(np.searchsorted(edges, grid, side="right") - 1, 0, len(edges) - 2))
    head = ("| method | E_traj | " + " | ".join(f"{edges[k]:.3g}-{edges[k + 1]:.3g}" for k in range(len(edges) - 1))
            + " |\n|---|---|" + "---|" * (len(edges) - 1))
    rows = []
    for d in others:
        d2 = (mean_curve(_files(d), False, grid) - ref) ** 2
        cells = [f"{math.sqrt(d2[win == k].sum() / grid.size):.2f} ({math.sqrt(d2[win == k].mean()):.2f})"
                 for k in range(len(edges) - 1)]
        rows.append(f"| {d.name} | {math.sqrt(d2[win >= 0].sum() / grid.size):.2f} | " + " | ".join(cells) + " |")
    return (f"grid points per window: {[int((win == k).sum()) for k in range(len(edges) - 1)]}\n\n"
            + head + "\n" + "\n".join(rows))


def ensemble(files: list[Path], grid: np.ndarray) -> dict[str, np.ndarray]:
    """X, V, T1, T2 of each run on the grid (runs x grid; the sample at or before t; after a
    run's stop X and T_i hold their last value and V is 0)."""
    out = {k: np.empty((len(files), grid.size)) for k in ("X", "V", "T1", "T2")}
    for j, f in enumerate(files):
        run = read_run(f, particles=False)
        i = np.clip(np.searchsorted(run.time, grid, side="right") - 1, 0, run.time.size - 1)
        for k, o in (("X", "piston/position"), ("V", "piston/velocity"), ("T1", "left/temperature"),
                     ("T2", "right/temperature")):
            out[k][j] = run.obs[o][i]
        out["V"][j, grid > run.time[-1]] = 0.0
    return out


def zigzag(x: np.ndarray, delta: float) -> list[int]:
    """Indices of the alternating extrema of x whose swings exceed delta (a hysteresis of delta
    against the noise)."""
    ext, k, up = [], 0, None
    for i in range(1, x.size):
        if up is None:
            if abs(x[i] - x[0]) > delta:
                up = x[i] > x[0]
                k = i
            continue
        if (x[i] > x[k]) == up and x[i] != x[k]:
            k = i
        elif abs(x[i] - x[k]) > delta:
            ext.append(k)
            up, k = not up, i
    return ext


def evidence_tables(dirs: list[Path], t_end: float, at: list[float], n_ext: int = 6) -> str:
    """Piston temperature, spread and extrema of each ensemble (the first directory is the MD's).

    * at the times ``at``: mean X, var X, the piston's M<V^2> over the ensemble split into the
      coherent part M<V>^2 and the spread M var V, and the mean T_1, T_2;
    * the first extrema of the ensemble mean X(t) (times and values) and the ratio of successive
      swings |X_k+1 - X_k| / |X_k - X_k-1|; the same per path (median over the paths), and the
      spread of the paths' extremum times (std / mean), the dephasing."""
    grid = np.unique(np.concatenate([np.logspace(0, math.log10(t_end), 701), at]))
    ia = np.searchsorted(grid, at)
    lines = ["| ensemble | t | mean X | var X | M<V^2> | M<V>^2 | M var V | T1 | T2 |", "|---|---|---|---|---|---|---|---|---|"]
    ext_lines = ["| ensemble | extrema of mean X: t (X) | swing ratios, mean | swing ratios, paths (median) | "
                 "extremum times, std/mean over paths |", "|---|---|---|---|---|"]
    for d in dirs:
        fs = _files(d)
        M = config.from_dict(__import__("tomllib").loads(read_run(fs[0], particles=False).config_toml)).M
        e = ensemble(fs, grid)
        X, V = e["X"], e["V"]
        for t, i in zip(at, ia):
            v2, vm = M * np.mean(V[:, i] ** 2), M * np.mean(V[:, i]) ** 2
            lines.append(f"| {d.name} | {t:.3g} | {X[:, i].mean():.2f} | {X[:, i].var():.3g} | {v2:.3g} | {vm:.3g} | "
                         f"{v2 - vm:.3g} | {e['T1'][:, i].mean():.3g} | {e['T2'][:, i].mean():.3g} |")
        xm = X.mean(0)
        ke = zigzag(xm, 0.3)[:n_ext]
        sw = np.abs(np.diff(xm[ke]))
        # a path's k-th extremum: its max/min within the span of the mean's k-th extremum
        # (half-way to the neighbouring extrema), so that the paths' extrema stay aligned
        cut = [0] + [(a + b) // 2 for a, b in zip(ke[:-1], ke[1:])] + [min(2 * ke[-1] - ke[-2], grid.size)]
        up = [(xm[ke[0]] > xm[ke[1]]) != (j % 2 == 1) for j in range(len(ke))]  # the extrema alternate
        paths = np.array([[a + (np.argmax(x[a:b]) if u else np.argmin(x[a:b])) for a, b, u in zip(cut[:-1], cut[1:], up)]
                          for x in X])
        px = np.take_along_axis(X, paths, 1)
        sp = np.abs(np.diff(px, axis=1))
        med = np.median(sp[:, 1:] / sp[:, :-1], axis=0)
        tp = grid[paths]
        tstd = tp.std(0) / tp.mean(0)
        ext_lines.append(f"| {d.name} | " + ", ".join(f"{grid[k]:.3g} ({xm[k]:.1f})" for k in ke) + " | "
                         + " / ".join(f"{sw[j + 1] / sw[j]:.2f}" for j in range(sw.size - 1)) + " | "
                         + " / ".join(f"{r:.2f}" for r in med) + " | " + " / ".join(f"{s:.2f}" for s in tstd) + " |")
    return "\n".join(lines) + "\n\n" + "\n".join(ext_lines)


def eos_table(md: Path, closure_edges: list[float]) -> str:
    """The force of the left gas on the piston, MD against the closures at the same X and T_1.

    Per sampling interval of every MD run: F_MD (the recorded mean impulse rate), X and T_1 the
    means of the interval's end values. Binned in the left chamber's area fraction
    eta_1 = pi N_1 sigma^2 / (4 X Ly): sum F_MD / sum F_ideal with F_ideal = N_1 T_1 / X (eqs.
    1-3), against the enskog closure's factor Z(eta_1) X / (X - sigma) (ode.closure_enskog)."""
    from piston_cli import hard_disks
    rows, acc = [], {}
    cfg = None
    for f in _files(md):
        run = read_run(f, particles=False)
        cfg = cfg or config.from_dict(__import__("tomllib").loads(run.config_toml))
        x, T, F = run.obs["piston/position"], run.obs["left/temperature"], run.obs["left/force"]
        xm, Tm = 0.5 * (x[1:] + x[:-1]), 0.5 * (T[1:] + T[:-1])
        eta = math.pi * cfg.N1 * cfg.sigma ** 2 / (4.0 * xm * cfg.Ly)
        b = np.searchsorted(closure_edges, eta) - 1
        for k in range(len(closure_edges) - 1):
            s = b == k
            a = acc.setdefault(k, [0.0, 0.0, 0, []])
            a[0] += F[1:][s].sum()
            a[1] += (cfg.N1 * Tm[s] / xm[s]).sum()
            a[2] += int(s.sum())
            a[3].extend(xm[s].tolist())
    for k in range(len(closure_edges) - 1):
        a = acc[k]
        if a[2] == 0:
            continue
        X = float(np.median(a[3]))
        eta = math.pi * cfg.N1 * cfg.sigma ** 2 / (4.0 * X * cfg.Ly)
        ens = hard_disks.henderson_Z(eta) * X / (X - cfg.sigma)
        rows.append(f"| {closure_edges[k]:.3g}-{closure_edges[k + 1]:.3g} | {a[2]} | {X:.3g} | {a[0] / a[1]:.3f} | 1 | {ens:.3f} |")
    return ("| eta_1 | samples | median X | F_MD / F_ideal | ideal | enskog |\n|---|---|---|---|---|---|\n"
            + "\n".join(rows))


def cooling_table(dirs: list[Path], at: list[float], edges: list[float]) -> str:
    """The drift towards the collapse: pressure balance and Haff cooling, from the runs' states.

    * at the times ``at``: the ensemble means of X, of the quasi-static position of each path
      X_eq = Lx N1 T1 / (N1 T1 + N2 T2) (equal ideal forces, eqs. 1-3) and of T2 / T1;
    * for the first (MD) directory: per time window, sum dD/dt of the MD (energy/dissipated) over
      sum of the Haff rates at the MD's own state, zeta_1 E_1 + zeta_2 E_2 with
      zeta_i = A (1 - alpha^2) n_i g sqrt(T_i) (paper eq. 2; g = 1 and Henderson's g(eta_i)); and
      the MD's disk-disk collisions over the count of eq. 2's pairs, sum (N_i / 2) nu_i dt
      (hard_disks.collision_frequency, N_i^2 / 2 pairs), and over N_i (N_i - 1) / 2 pairs."""
    from piston_cli import hard_disks
    lines = ["| ensemble | t | mean X | mean X_eq | mean T2/T1 |", "|---|---|---|---|---|"]
    for d in dirs:
        fs = _files(d)
        cfg = config.from_dict(__import__("tomllib").loads(read_run(fs[0], particles=False).config_toml))
        e = ensemble(fs, np.asarray(at, float))
        E1, E2 = cfg.N1 * e["T1"], cfg.N2 * e["T2"]
        xeq = cfg.Lx * E1 / np.where(E1 + E2 > 0, E1 + E2, np.inf)
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(e["T1"] > 0, e["T2"] / e["T1"], np.nan)
        for k, t in enumerate(at):
            lines.append(f"| {d.name} | {t:.3g} | {e['X'][:, k].mean():.2f} | {xeq[:, k].mean():.2f} | {np.nanmean(r[:, k]):.3g} |")
    md = dirs[0]
    acc = np.zeros((len(edges) - 1, 6))
    for f in _files(md):
        run = read_run(f, particles=False)
        cfg = config.from_dict(__import__("tomllib").loads(run.config_toml))
        t, o = run.time, run.obs
        x, T1, T2 = _mid(o["piston/position"]), _mid(o["left/temperature"]), _mid(o["right/temperature"])
        dD = np.diff(o["energy/dissipated"])
        eta1 = math.pi * cfg.N1 / (4.0 * x * cfg.Ly)
        eta2 = math.pi * cfg.N2 / (4.0 * (cfg.Lx - x) * cfg.Ly)
        g1 = np.array([hard_disks.henderson_g(v) for v in eta1])
        g2 = np.array([hard_disks.henderson_g(v) for v in eta2])
        h1, h2 = _haff_loss_rates(cfg, x, T1, T2)
        dt = np.diff(t)
        # disk-disk collisions per unit time of each chamber: (N_i / 2) nu_i (N_i^2 / 2 pairs)
        c1 = 0.5 * cfg.N1 * np.array([hard_disks.collision_frequency(cfg.N1 / (v * cfg.Ly), T) for v, T in zip(x, T1)]) * dt
        c2 = 0.5 * cfg.N2 * np.array([hard_disks.collision_frequency(cfg.N2 / ((cfg.Lx - v) * cfg.Ly), T) for v, T in zip(x, T2)]) * dt
        w = np.searchsorted(edges, _mid(t)) - 1
        for k in range(len(edges) - 1):
            s = w == k
            acc[k] += (dD[s].sum(), ((h1 + h2) * dt)[s].sum(), ((g1 * h1 + g2 * h2) * dt)[s].sum(),
                       np.diff(o["collisions"])[s].sum(), (c1 + c2)[s].sum(),
                       (c1 * (1 - 1 / cfg.N1) + c2 * (1 - 1 / cfg.N2))[s].sum())
    rows = [f"| {edges[k]:.3g}-{edges[k + 1]:.3g} | {acc[k, 0] / acc[k, 1]:.3f} | {acc[k, 0] / acc[k, 2]:.3f} | "
            f"{acc[k, 3] / acc[k, 4]:.3f} | {acc[k, 3] / acc[k, 5]:.3f} |"
            for k in range(len(edges) - 1) if acc[k, 1] > 0]
    return ("\n".join(lines) + "\n\nMD dissipation over the Haff rate at its own state\n\n"
            "| t window | D_MD / D_Haff (g = 1) | D_MD / D_Haff (Henderson g) | collisions MD / N^2 count (Henderson g) | "
            "MD / N(N-1) count |\n|---|---|---|---|---|\n" + "\n".join(rows))


def _mid(a):
    """Midpoints of consecutive samples."""
    return 0.5 * (a[1:] + a[:-1])


def _haff_loss_rates(cfg, x, T1, T2):
    """Each chamber's Haff energy loss per unit time at its own state (paper eq. 2, g = 1):
    A (1 - alpha^2) (N_i / (X_i Ly)) sqrt(T_i) N_i T_i, X_1 = x, X_2 = Lx - x."""
    from piston_cli import hard_disks
    c = hard_disks.haff_constant() * (1.0 - cfg.alpha ** 2) / cfg.Ly
    return (c * cfg.N1 / x * np.sqrt(T1) * cfg.N1 * T1,
            c * cfg.N2 / (cfg.Lx - x) * np.sqrt(T2) * cfg.N2 * T2)


def energy_budget_table(md: Path, edges: list[float]) -> str:
    """Each MD chamber's energy balance per time window, summed over the runs:
    dE_1 = -W_1 - D_1 + Q_1 with W_1 = sum F_1 V dt the work on the piston (the interval's mean
    force times the mean of its end velocities), D_1 the Haff loss at the chamber's own state
    (paper eq. 2, g = 1) and Q_1 the rest: the heat the gas gets that the closures have no term
    for (through the piston, or a cooling that is not Haff's); the same for gas 2 (W_2 = -sum F_2 V dt)."""
    acc = np.zeros((len(edges) - 1, 6))
    for f in _files(md):
        run = read_run(f, particles=False)
        cfg = config.from_dict(__import__("tomllib").loads(run.config_toml))
        t, o = run.time, run.obs
        x, v, T1, T2 = _mid(o["piston/position"]), _mid(o["piston/velocity"]), _mid(o["left/temperature"]), _mid(o["right/temperature"])
        dt = np.diff(t)
        h1, h2 = _haff_loss_rates(cfg, x, T1, T2)
        D1, D2 = h1 * dt, h2 * dt
        W1, W2 = o["left/force"][1:] * v * dt, -o["right/force"][1:] * v * dt
        dE1, dE2 = cfg.N1 * np.diff(o["left/temperature"]), cfg.N2 * np.diff(o["right/temperature"])
        w = np.searchsorted(edges, _mid(t)) - 1
        for k in range(len(edges) - 1):
            s = w == k
            acc[k] += (dE1[s].sum(), W1[s].sum(), D1[s].sum(), dE2[s].sum(), W2[s].sum(), D2[s].sum())
    rows = []
    for k in range(len(edges) - 1):
        e1, w1, d1, e2, w2, d2 = acc[k]
        rows.append(f"| {edges[k]:.3g}-{edges[k + 1]:.3g} | {e1:.4g} | {w1:.4g} | {d1:.4g} | {e1 + w1 + d1:.3g} ({(e1 + w1 + d1) / d1:+.2f}) | "
                    f"{e2:.4g} | {w2:.4g} | {d2:.4g} | {e2 + w2 + d2:.3g} ({(e2 + w2 + d2) / d2:+.2f}) |")
    return ("| t window | dE_1 | W_1 | D_1 | Q_1 (/ D_1) | dE_2 | W_2 | D_2 | Q_2 (/ D_2) |\n|---|---|---|---|---|---|---|---|---|\n"
            + "\n".join(rows))


HANDOFF = {"langevin kinetic": dict(model="langevin"),
           "langevin friction_scale 0.3": dict(model="langevin", langevin=dict(friction_scale=0.3)),
           "ODE ideal": dict(model="ode"),
           "ODE enskog": dict(model="ode", ode=dict(closure="enskog"))}  # ~10 s a path: most of the cost


def handoff_table(md: Path, t_star: float, t_end: float, edges: list[float]) -> str:
    """E_traj by window after t_star of the models started from each MD run's state at t_star
    (x, v, T1, T2 of the sample at or before it; handoff.state_at), one path per MD run: the
    error the models make from the MD's state, without the history before t_star. The langevin
    model is autonomous: it runs from t = 0 and its clock is shifted by t_star."""
    import tomllib

    from piston_cli import handoff, ode
    from piston_cli.md.sink import MemoryWriter

    grid = np.logspace(0, math.log10(t_end), 141)
    after = grid[grid >= t_star]
    ref = mean_curve(_files(md), False, after)
    win = np.clip(np.searchsorted(edges, after, side="right") - 1, 0, len(edges) - 2)
    rows = []
    for name, over in HANDOFF.items():
        acc = np.zeros_like(after)
        files = _files(md)
        for seed, f in enumerate(files):
            run = read_run(f, particles=False)
            t0, st = handoff.state_at(run, t_star)
            d = tomllib.loads(run.config_toml)
            d.update(over, x0=st["x"], v0=st["v"], T1=st["T1"], T2=st["T2"], seed=seed)
            sink = MemoryWriter()
            if d["model"] == "ode":
                cfg = config.from_dict({**d, "t_start": t0})
                ode.run_ode(cfg, np.concatenate([[t0], after[after > t0]]), sink)
                tt = sink.time
            else:
                cfg = config.from_dict({**d, "t_end": t_end - t0})
                langevin.run_langevin(cfg, np.concatenate([[0.0], after[after > t0] - t0]), sink)
                tt = sink.time + t0
            x = sink["piston/position"]
            acc += x[np.clip(np.searchsorted(tt, after, side="right") - 1, 0, x.size - 1)]
        d2 = (acc / len(files) - ref) ** 2
        cells = [f"{math.sqrt(d2[win == k].sum() / grid.size):.2f} ({math.sqrt(d2[win == k].mean()):.2f})"
                 for k in range(len(edges) - 1)]
        rows.append(f"| {name} | {math.sqrt(d2.sum() / grid.size):.2f} | " + " | ".join(cells) + " |")
    return (f"started from the {len(_files(md))} MD states at t = {t_star:g}\n\n| method | E after t* | "
            + " | ".join(f"{edges[k]:.3g}-{edges[k + 1]:.3g}" for k in range(len(edges) - 1))
            + " |\n|---|---|" + "---|" * (len(edges) - 1) + "\n" + "\n".join(rows))


def pair_count_table(md: Path, t_end: float, edges: list[float], t_state: float, seeds: int) -> str:
    """What-if, not the model: the Haff rate of gas i with the N_i (N_i - 1) / 2 pairs of N_i disks
    instead of the N_i^2 / 2 of eq. 2 (a factor 1 - 1/N_i: 0.98 for N1 = 50, 0.95 for N2 = 20).
    The ODE gets it through its params hook, the langevin kernel through its Haff constants
    (kernel_params wrapped here only). Prints E_traj by window and T1, T2 at t_state."""
    import tomllib

    from piston_cli import ode
    from piston_cli.md.sink import MemoryWriter
    from piston_cli.sampling import sample_times

    grid = np.logspace(0, math.log10(t_end), 141)
    ref = mean_curve(_files(md), False, grid)
    e = ensemble(_files(md), np.array([t_state]))
    base = tomllib.loads(read_run(_files(md)[0], particles=False).config_toml)
    win = np.clip(np.searchsorted(edges, grid, side="right") - 1, 0, len(edges) - 2)
    rows = [f"| MD | - | - | {e['T1'].mean():.4f} | {e['T2'].mean():.4f} |"]
    kp = langevin.kernel_params
    for name, over, n in (("ODE ideal", dict(model="ode"), 1), ("langevin kinetic", dict(model="langevin"), seeds),
                          ("langevin friction_scale 0.3", dict(model="langevin", langevin=dict(friction_scale=0.3)), seeds)):
        for pairs in (False, True):
            X, T1, T2 = np.zeros_like(grid), [], []
            for seed in range(n):
                cfg = config.from_dict({**base, **over, "seed": seed})
                times = sample_times(cfg.record, cfg.t_end)
                sink = MemoryWriter()
                if cfg.model == "ode":
                    p = ode.params_from_config(cfg)
                    if pairs:
                        object.__setattr__(p, "gamma1", p.gamma1 * (1 - 1 / cfg.N1))
                        object.__setattr__(p, "gamma2", p.gamma2 * (1 - 1 / cfg.N2))
                    ode.run_ode(cfg, times, sink, params=p)
                else:
                    def wrapped(*a, **k):
                        P = kp(*a, **k)
                        if pairs:  # layout of langevin.py: _C1, _C2 = 9, 10
                            P[9], P[10] = P[9] * (1 - 1 / cfg.N1), P[10] * (1 - 1 / cfg.N2)
                        return P
                    langevin.kernel_params = wrapped
                    try:
                        langevin.run_langevin(cfg, times, sink)
                    finally:
                        langevin.kernel_params = kp
                t, x = sink.time, sink["piston/position"]
                X += x[np.clip(np.searchsorted(t, grid, side="right") - 1, 0, x.size - 1)]
                i = int(np.searchsorted(t, t_state, side="right") - 1)
                T1.append(sink["left/temperature"][i])
                T2.append(sink["right/temperature"][i])
            d2 = (X / n - ref) ** 2
            cells = [f"{math.sqrt(d2[win == k].sum() / grid.size):.2f}" for k in range(len(edges) - 1)]
            rows.append(f"| {name}{', N(N-1) pairs' if pairs else ''} | {math.sqrt(d2.mean()):.2f} | "
                        + " / ".join(cells) + f" | {np.mean(T1):.4f} | {np.mean(T2):.4f} |")
    return (f"| method | E_traj | by window {' / '.join(f'{a:.3g}-{b:.3g}' for a, b in zip(edges[:-1], edges[1:]))} | "
            f"T1 at {t_state:g} | T2 at {t_state:g} |\n|---|---|---|---|---|\n" + "\n".join(rows))


def fig2b_table(md: Path, models: list[Path]) -> str:
    rows = []
    ref = None
    for d in [md] + models:
        s = sweep_stats(d, wall_distance=3.0)["points"][0]
        ct = s["collapse_time"]
        tp, n = piston_temperature(d)
        runs = _runs(d)
        wall = float(np.median([r["wall_seconds"] for r in runs]))
        cfg = json.loads((d / "index.json").read_text()).get("overrides", [])
        if ref is None:
            ref = (ct, tp)
        ratio = [ct[k] / ref[0][k] for k in ("q1", "median", "q3")]
        rows.append(f"| {d.name} {' '.join(cfg)} | {s['completed']} | {s['collapsed_fraction']:.3f} | "
                    f"{s['left_fraction']:.3f} [{s['left_ci95'][0]:.3f}, {s['left_ci95'][1]:.3f}] | "
                    f"{ct['median']:.3g} [{ct['q1']:.3g}, {ct['q3']:.3g}] | "
                    f"{ratio[1]:.2f} [{ratio[0]:.2f}, {ratio[2]:.2f}] | "
                    + " / ".join(f"{x:.2f}" for x in tp) + f" | {wall:.3g} |")
    head = ("| ensemble | runs | collapsed | P(left) [95 %] | collapse t med [q1, q3] | / MD med [q1, q3] | "
            "M<V^2>/T_gas at 1e2 / 1e3 / 1e4 | wall/run [s] |\n|---|---|---|---|---|---|---|---|")
    return head + "\n" + "\n".join(rows)


def equilibrium_table(md_eq: Path | None, seeds: int, t_end: float) -> str:
    rows = []
    for closure in ("ideal", "enskog"):
        _, v = kinetics.equilibrium_position(100, 100, 100.0, 50.0, 1.0, closure)
        rows.append(f"| T7.9 ({closure}) | {v:.3f} | 1 | - |")
    if md_eq is not None:
        run = read_run(md_eq)
        keep = run.time >= EQ_FROM
        x = run.obs["piston/position"][keep]
        v = run.obs["piston/velocity"][keep]
        T = 0.5 * (run.obs["left/temperature"][keep] + run.obs["right/temperature"][keep])
        blocks = np.array_split(x, 8)
        err = np.std([np.var(b) for b in blocks]) / math.sqrt(8)
        rows.append(f"| MD, one run to t = {run.time[-1]:.3g} | {np.var(x):.3f} ± {err:.2f} | "
                    f"{2000.0 * np.mean(v * v) / np.mean(T):.3f} | {run.attrs.get('wall_seconds', float('nan')):.3g} |")
    for closure in ("ideal", "enskog"):
        xs, vs, Ts = [], [], []
        w0 = time.monotonic()
        for seed in range(seeds):
            cfg = config.from_dict(dict(model="langevin", N1=100, N2=100, alpha=1.0, M=2000.0, Lx=100.0, Ly=50.0,
                                        T1=1.0, T2=1.0, t_end=t_end, seed=seed,
                                        record=dict(dt=2000.0, per_decade=1), langevin=dict(closure=closure)))
            sink = _Sink()
            from piston_cli.sampling import sample_times

            t = sample_times(cfg.record, cfg.t_end, 0.0)
            langevin.run_langevin(cfg, t, sink)
            tt, o = sink.series()
            keep = tt >= EQ_FROM
            xs.append(o["piston/position"][keep])
            vs.append(o["piston/velocity"][keep])
            Ts.append(o["left/temperature"][keep])
        wall = time.monotonic() - w0
        blocks = [np.var(np.concatenate(xs[i::8])) for i in range(8)]
        x, v, T = np.concatenate(xs), np.concatenate(vs), np.concatenate(Ts)
        rows.append(f"| langevin {closure}, {seeds} paths to t = {t_end:.3g} | {np.var(x):.3f} ± "
                    f"{np.std(blocks) / math.sqrt(8):.2f} | {2000.0 * np.mean(v * v) / np.mean(T):.3f} | {wall / seeds:.3g} |")
    return ("| source | var X [sigma^2] | M<V^2>/T | wall/run [s] |\n|---|---|---|---|\n" + "\n".join(rows))


class _Sink:
    def __init__(self):
        self.t, self.o = [], {}

    def append(self, t, obs):
        self.t.append(np.asarray(t))
        for k, v in obs.items():
            self.o.setdefault(k, []).append(np.asarray(v))

    def set_attrs(self, **a):
        pass

    def series(self):
        return np.concatenate(self.t), {k: np.concatenate(v) for k, v in self.o.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--md", type=Path, help="MD sweep directory of the fig2b scene")
    ap.add_argument("--model", type=Path, action="append", default=[], help="langevin sweep directory (repeatable)")
    ap.add_argument("--md-eq", type=Path, help="long MD run at alpha = 1 in the fig. 1 box")
    ap.add_argument("--traj", nargs="+", type=Path, metavar="MD OTHER",
                    help="E_traj of sweep directories or run files against the MD sweep given first")
    ap.add_argument("--decompose", action="store_true",
                    help="with --traj: E_traj of X(t) by time window (--edges, or the phases of the MD mean)")
    ap.add_argument("--edges", type=float, nargs="+", help="window edges in time for --decompose")
    ap.add_argument("--evidence", action="store_true",
                    help="with --traj: piston temperature, spread and extrema of each ensemble, and the MD's force against the closures")
    ap.add_argument("--handoff", type=float, metavar="T",
                    help="with --traj: the models started from each MD run's state at T (E by window after T)")
    ap.add_argument("--handoff-edges", type=float, nargs="+",
                    help="window edges for --handoff [default: T and the phases of the MD mean after it]")
    ap.add_argument("--pair-count", type=float, metavar="T",
                    help="with --traj: what-if of a Haff rate with N_i (N_i - 1) pairs (T_i printed at T)")
    ap.add_argument("--pair-seeds", type=int, default=64)
    ap.add_argument("--at", type=float, nargs="+", default=[1e1, 1e2, 3e2, 1e3, 3e3, 1e4, 3e4, 1e5, 1e6])
    ap.add_argument("--folded", action="store_true", help="E_traj of |X - Lx/2| (symmetric scenes)")
    ap.add_argument("--t-end", type=float, default=1e6)
    ap.add_argument("--no-eq", action="store_true", help="skip the alpha = 1 table")
    ap.add_argument("--eq-seeds", type=int, default=64)
    ap.add_argument("--eq-t-end", type=float, default=1.5e6)
    a = ap.parse_args()
    if a.md is not None:
        print("### fig. 2b (alpha = 0.85), collapse = chamber shorter than 3 sigma\n")
        print(fig2b_table(a.md, a.model))
        print()
    if a.traj:
        print(trajectory_table(a.traj[0], a.traj[1:], a.folded, a.t_end))
        print()
        if a.decompose:
            edges = a.edges or window_edges(a.traj[0], a.t_end)
            print(decomposition_table(a.traj[0], a.traj[1:], a.t_end, edges))
            print()
            print(decomposition_table(a.traj[0], a.traj[1:], a.t_end,
                                      list(np.logspace(0, math.log10(a.t_end), int(round(math.log10(a.t_end))) + 1))))
            print()
        if a.handoff is not None:
            edges = a.handoff_edges or [a.handoff] + [e for e in window_edges(a.traj[0], a.t_end)
                                                      if e > a.handoff * 1.01]
            print(handoff_table(a.traj[0], a.handoff, a.t_end, edges))
            print()
        if a.pair_count is not None:
            print(pair_count_table(a.traj[0], a.t_end, a.edges or window_edges(a.traj[0], a.t_end), a.pair_count,
                                   a.pair_seeds))
            print()
        if a.evidence:
            print(evidence_tables(a.traj, a.t_end, a.at))
            print()
            print(eos_table(a.traj[0], [0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8]))
            print()
            print(energy_budget_table(a.traj[0], [1.0, 1e2, 3e2, 1e3, 3e3, 1e4, 3e4, 1e5, 1e7]))
            print()
            print(cooling_table(a.traj, a.at, list(np.logspace(0, math.log10(a.t_end), int(round(math.log10(a.t_end))) + 1))))
            print()
    if not a.no_eq:
        print("### alpha = 1, fig. 1 box: equilibrium of the piston\n")
        print(equilibrium_table(a.md_eq, a.eq_seeds, a.eq_t_end))


if __name__ == "__main__":
    main()
