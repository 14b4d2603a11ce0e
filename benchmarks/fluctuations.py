"""Collapse-time statistics against N at the fig. 2b density and Gamma: MD against the langevin
model (docs/fluctuations.md).

    python benchmarks/fluctuations.py [--md N=DIR ...] [--md-limit N=DIR ...] [--snapshots N=DIR ...]
                                      [--langevin-seeds 1000] [--sizes 100,1000,10000]

The scene is fig. 2b (alpha = 0.85, M = 2000, T = 1) with N disks per side in the box scaled at
fixed area fraction and aspect ratio, Lx = 100 s, Ly = 50 s, s = sqrt(N / 100). Two ways to keep
Gamma = M A^2 (1 - alpha^2)^2 N / (16 Ly^2) fixed (docs/theory.md eq. 7; N / Ly^2 is fixed):

* "fixed": alpha and M as in fig. 2b. Gamma and t0 are the same at every N.
* "limit": 1 - alpha^2 = 0.2775 (100 / N) and M = 2000 (N / 100)^2. Gamma is the same, t0 grows
  like N, and the chamber stays at the same size against the shear-mode length of the
  homogeneous cooling state (docs/fluctuations.md: the limit in which eqs. 1-3 hold).

Collapse: the piston 3 s sigma from a wall (a chamber at area fraction 0.52 at every N).
Units: k_B = 1, lengths in sigma, masses in m.

MD: each ``--md N=DIR`` (``--md-limit``: the second scaling) is a sweep directory made by

    granpiston sweep fig2b --set N1=N --set N2=N --set Lx=100s --set Ly=50s --set stop.wall_distance=3s \
        --set t_end=1e10 --set stop.max_events=20000000000 --set record.per_decade=20 --seeds K -o DIR

(N = 100: the fig2b scene as it is; "limit": also --set alpha=... --set M=...); the script reads
its run files. A run that did not reach the wall (t_end, max_events, interrupted or still
running) is right-censored at the time it reached. ``--snapshots N=DIR``: a sweep of the fixed
scaling recorded with record.snapshots_per_decade = 2, for the clustering index.
Langevin: ``--langevin-seeds`` realizations per N in this process (``langevin.run_langevin``,
seeds 0..K-1, no file: the runs of ``granpiston sweep ... --set model="langevin"``, which spawns
other seeds), t_end = 1e60 as a backstop, with the kinetic friction (friction_scale = 1) and
the fitted 0.3. The ODE: the deterministic model from the thermal kick v0 = sqrt(T/M)
(docs/accuracy.md).

Quartiles: Kaplan-Meier (right-censored runs count as surviving to their last time); 95 %
interval of the median by bootstrap over the runs (400 resamples); "> t" where the estimate lies
beyond the last observed collapse. Cost: median wall seconds per run (MD: ``wall_seconds`` of the
run files, under the machine's load at the time; langevin: this process, per realization).
"""

from __future__ import annotations

import argparse
import glob
import math
import os
import time

import h5py
import numpy as np

from piston_cli import config, kinetics, langevin, ode, theory
from piston_cli.sampling import sample_times

QS = (0.25, 0.5, 0.75)
WALL = 3.0


def box(N: int, scaling: str = "fixed") -> list[str]:
    """--set values of the scaled scene (module docstring); the collapse criterion scales with
    the box: 3 s sigma from a wall is a chamber at area fraction 0.52 at every N (a close-packed
    layer of N disks is 1.7 s sigma thick, so a fixed 3 sigma is never reached for N >= 400)."""
    s = math.sqrt(N / 100.0)
    out = [f"N1={N}", f"N2={N}", f"Lx={100.0 * s!r}", f"Ly={50.0 * s!r}", f"stop.wall_distance={WALL * s!r}"]
    if scaling == "limit":
        alpha, M = limit_alpha_M(N)
        out += [f"alpha={alpha!r}", f"M={M!r}"]
    return out


def limit_alpha_M(N: int) -> tuple[float, float]:
    """alpha and M of the "limit" scaling: 1 - alpha^2 = (1 - 0.85^2) 100 / N, M = 2000 (N/100)^2."""
    return math.sqrt(1.0 - (1.0 - 0.85**2) * 100.0 / N), 2000.0 * (N / 100.0) ** 2


def km_quantiles(t: np.ndarray, event: np.ndarray, qs=QS) -> list[float]:
    """Kaplan-Meier quantiles of right-censored times (event False: censored at t); inf when the
    estimated distribution function never reaches q."""
    order = np.lexsort((~event, t))  # at equal times, events before censorings
    t, event = t[order], event[order]
    at_risk = np.arange(t.size, 0, -1)
    S = np.cumprod(np.where(event, 1.0 - 1.0 / at_risk, 1.0))
    F = 1.0 - S
    out = []
    for q in qs:
        k = np.nonzero(event & (F >= q - 1e-12))[0]
        out.append(float(t[k[0]]) if k.size else math.inf)
    return out


def quartiles_ci(t, event, n_boot: int = 400, seed: int = 1) -> tuple[list[float], np.ndarray]:
    """(KM quartiles, their 95 % bootstrap intervals, shape (3, 2))."""
    t, event = np.asarray(t, float), np.asarray(event, bool)
    est = km_quantiles(t, event)
    if t.size < 2:
        return est, np.array([[math.nan, math.nan]] * 3)
    rng = np.random.default_rng(seed)
    boots = np.array([km_quantiles(t[i], event[i]) for i in rng.integers(0, t.size, (n_boot, t.size))])
    ci = np.percentile(np.minimum(boots, 1e300), [2.5, 97.5], axis=0, method="lower").T  # inf sorts last
    return est, np.where(ci >= 1e300, math.inf, ci)


def read_md(directory: str) -> dict:
    t, ev, wall, events = [], [], [], []
    for f in sorted(glob.glob(os.path.join(directory, "*.h5"))):
        try:
            with h5py.File(f, "r", locking=False) as h:
                a = h["parameters"].attrs
                tt = h["observables/piston/position/time"]
                if "md_t" not in a and tt.shape[0] == 0:
                    continue  # a run that has written no sample yet
                t_last = float(a["md_t"]) if "md_t" in a else float(tt[-1])
                done = a.get("stop_reason") == "wall_distance"
                t.append(t_last)
                ev.append(bool(done))
                if a.get("status") == "completed":
                    wall.append(float(a["wall_seconds"]))
                    events.append(int(a["md_events"]))
        except (OSError, KeyError):
            continue  # a run still being written
    return dict(t=np.array(t), event=np.array(ev, bool), wall=np.array(wall), events=np.array(events))


CELL = 16.0  # sigma: cells of ~10 disks at n = 0.04


def clustering_index(pos: np.ndarray, species: np.ndarray, X: float, Lx: float, Ly: float) -> float:
    """Mean over both chambers of var/mean of the disk counts in square cells of side ~CELL
    (whole cells only, the chamber split evenly): 1 for an ideal gas, S(0) ~ 0.9 for hard disks
    at this density, >> 1 once the gas clusters."""
    out = []
    for sp, x0, x1 in ((0, 0.0, X), (1, X, Lx)):
        nx, ny = int((x1 - x0) // CELL), int(Ly // CELL)
        if nx < 2 or ny < 2:
            continue
        p = pos[species == sp]
        h, _, _ = np.histogram2d(p[:, 0], p[:, 1], bins=(nx, ny), range=((x0, x1), (0.0, Ly)))
        out.append(h.var() / h.mean())
    return float(np.mean(out)) if out else math.nan


def read_clustering(directory: str, times=(1e1, 1e2, 1e3, 1e4)) -> dict[float, list[float]]:
    """Clustering index of every run's snapshot nearest each of ``times`` (log distance < 0.3,
    before the run's end), from sweeps recorded with snapshots_per_decade."""
    from piston_cli.io.h5md import read_run

    out: dict[float, list[float]] = {t: [] for t in times}
    for f in sorted(glob.glob(os.path.join(directory, "*.h5"))):
        try:
            r = read_run(f)
        except Exception:
            continue
        if r.positions is None or r.status != "completed":
            continue
        Lx, Ly = r.box
        for t in times:
            k = int(np.argmin(np.abs(np.log10(np.maximum(r.snapshot_time, 1e-300)) - math.log10(t))))
            if abs(math.log10(r.snapshot_time[k] / t)) > 0.3:
                continue
            X = float(np.interp(r.snapshot_time[k], r.time, r.obs["piston/position"]))
            out[t].append(clustering_index(r.positions[k], r.species, X, Lx, Ly))
    return out


class _Last:
    def append(self, t, obs):
        pass

    def set_attrs(self, **a):
        pass


CACHE: dict | None = None  # --cache: the langevin ensembles by (N, seeds, friction_scale, scaling)


def run_langevin(N: int, seeds: int, friction_scale: float = 1.0, scaling: str = "fixed") -> dict:
    key = f"{N}_{seeds}_{friction_scale:g}_{scaling}"
    if CACHE is not None and key in CACHE:
        return CACHE[key]
    out = _run_langevin(N, seeds, friction_scale, scaling)
    if CACHE is not None:
        CACHE[key] = out
    return out


def _run_langevin(N: int, seeds: int, friction_scale: float, scaling: str) -> dict:
    cfg0 = config.load_config("fig2b", ['model="langevin"', "t_end=1e60", "record.per_decade=10",
                                        f"langevin.friction_scale={friction_scale}", *box(N, scaling)])
    times = sample_times(cfg0.record, cfg0.t_end, 0.0)
    t, ev, left = [], [], 0
    w = time.monotonic()
    for seed in range(seeds):
        r = langevin.run_langevin(cfg0.replace(seed=seed), times, _Last())
        done = r.stop_reason == "wall_distance"
        t.append(r.t_final)
        ev.append(done)
        left += done and r.X < cfg0.Lx / 2
    return dict(t=np.array(t), event=np.array(ev, bool), wall=(time.monotonic() - w) / seeds, left=left)


def ode_collapse(N: int, scaling: str = "fixed") -> float:
    M = limit_alpha_M(N)[1] if scaling == "limit" else 2000.0
    cfg = config.load_config("fig2b", ['model="ode"', "t_end=1e60", f"v0={math.sqrt(1.0 / M)!r}", *box(N, scaling)])
    r = ode.run_ode(cfg, sample_times(cfg.record, cfg.t_end), _Last())
    return r.t_final if r.stop_reason == "wall_distance" else math.inf


def fmt_q(est, ci, event, t_last: float = math.inf) -> str:
    """median [q1, q3] (median's 95 % interval); a quantile beyond the last collapse is "> t_last"
    (the last time any run reached)."""
    g = lambda v: f"> {t_last:.3g}" if math.isinf(v) else f"{v:.3g}"
    if not np.any(event):
        return "-"
    parts = [g(v) for v in est]
    s = f"{parts[1]} [{parts[0]}, {parts[2]}]"
    if np.all(np.isfinite(ci)):
        s += f" (median 95 %: {ci[1, 0]:.2g}-{ci[1, 1]:.2g})"
    elif not np.all(np.isnan(ci)):
        s += f" (median 95 %: {ci[1, 0]:.2g}-{f'> {t_last:.2g}' if math.isinf(ci[1, 1]) else f'{ci[1, 1]:.2g}'})"
    return s


def scales(N: int, scaling: str = "fixed", T: float = 1.0) -> dict:
    """The dimensionless numbers of the scaled scene (docs/fluctuations.md):
    Gamma, t0 and the growth exponent mu_1 of eq. 7 (the same at every N); the kinetic friction
    of both gases over M omega_0 (T7.5; omega_0 the adiabatic oscillation, tests/test_kinetics.py);
    a chamber's sound crossing time (Lx/2)/c, c = sqrt(2 T/m) (2D ideal gas), over t0 (both
    ~ 1/sqrt(T): the ratio holds at all times of the cooling); and the chamber's side over the
    shear-mode length pi/k_c of the homogeneous cooling state, k_c^2 = zeta/(2 nu) with Haff's
    zeta and the dilute hard-disk kinematic viscosity nu = sqrt(T/(pi m))/(2 sigma n), so
    k_c = sqrt(pi (1 - alpha^2)) n sigma (an estimate: first-order transport coefficients)."""
    s = math.sqrt(N / 100.0)
    Lx, Ly = 100.0 * s, 50.0 * s
    alpha, M = limit_alpha_M(N) if scaling == "limit" else (0.85, 2000.0)
    g = theory.gamma_i(N, alpha, Ly)
    G, t_0 = theory.Gamma_from_params(N, alpha, M, Lx, Ly), theory.t0(Lx, g, T)
    n = N / (Lx / 2 * Ly)
    omega0 = math.sqrt(4 * N * T / (M * (Lx / 2) ** 2))
    fric = 2 * kinetics.friction(n, Ly, T) / (M * omega0)
    k_c = math.sqrt(math.pi * (1 - alpha**2)) * n
    return dict(alpha=alpha, M=M, Gamma=G, t0=t_0, mu1=theory.cubic_roots(G)[0].real, friction=fric,
                crossing=(Lx / 2) / math.sqrt(2 * T) / t_0, shear=(Lx / 2) / (math.pi / k_c))


def print_scales(sizes, scaling: str) -> None:
    print(f"Scaling {scaling!r}:")
    print("| N per side | Lx x Ly | alpha | M | Gamma | t0 | mu_1 | kinetic friction / (M omega_0) | sound crossing / t0 | chamber / (pi / k_c) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for N in sizes:
        d = scales(N, scaling)
        s = math.sqrt(N / 100.0)
        print(f"| {N} | {100 * s:.0f} x {50 * s:.0f} | {d['alpha']:.6g} | {d['M']:.3g} | {d['Gamma']:.4g} | "
              f"{d['t0']:.4g} | {d['mu1']:.4g} | {d['friction']:.3g} | {d['crossing']:.3g} | {d['shear']:.3g} |")
    print()


def print_table(sizes, md_dirs: dict[int, str], seeds: int, scaling: str) -> dict:
    """Print the collapse-time table of one scaling; returns {(N, label): (t, event)} and the
    ODE's times {(N, "ODE"): t} for the figure."""
    data = {}
    print(f"Scaling {scaling!r}, collapse times:")
    print("| N per side | ensemble | collapsed | t_c median [q1, q3] | q3/q1 | cost per run [s] |")
    print("|---|---|---|---|---|---|")
    for N in sizes:
        if N in md_dirs:
            d = read_md(md_dirs[N])
            est, ci = quartiles_ci(d["t"], d["event"])
            cost = (f"{np.median(d['wall']):.3g} ({np.median(d['events']):.3g} events)" if d["wall"].size
                    else "-")
            ratio = est[2] / est[0] if np.all(np.isfinite(est)) else math.nan
            t_max = d["t"].max() if d["t"].size else math.nan
            data[(N, "MD")] = (d["t"], d["event"])
            print(f"| {N} | MD, {d['t'].size} runs | {int(d['event'].sum())} (last t {t_max:.3g}) | "
                  f"{fmt_q(est, ci, d['event'], t_max)} | {ratio:.3g} | {cost} |", flush=True)
        for fs in (1.0, 0.3):
            L = run_langevin(N, seeds, fs, scaling)
            data[(N, f"langevin {fs:g}")] = (L["t"], L["event"])
            est, ci = quartiles_ci(L["t"], L["event"])
            ratio = est[2] / est[0] if np.all(np.isfinite(est)) else math.nan
            n_c = int(L["event"].sum())
            print(f"| {N} | langevin friction_scale {fs:g}, {L['t'].size} runs | {n_c} (P(left) "
                  f"{L['left'] / max(n_c, 1):.3f}) | {fmt_q(est, ci, L['event'])} | {ratio:.3g} | {L['wall']:.2g} |",
                  flush=True)
        t_ode = ode_collapse(N, scaling)
        data[(N, "ODE")] = t_ode
        print(f"| {N} | ODE, kick v0 = sqrt(T/M) | - | {t_ode:.4g} | - | - |", flush=True)
    print()
    return data


def km_curve(t, event):
    """(times, distribution function) of the Kaplan-Meier estimate, at the collapse times."""
    order = np.lexsort((~event, t))
    t, event = t[order], event[order]
    F = 1.0 - np.cumprod(np.where(event, 1.0 - 1.0 / np.arange(t.size, 0, -1), 1.0))
    return t[event], F[event]


def figure(results: dict, path: str) -> None:
    """Distribution functions of t_c / t0 per N: MD (solid), langevin (dashed: kinetic friction,
    dotted: 0.3), the ODE from the thermal kick (vertical line); one panel per scaling."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(results), figsize=(6.2 * len(results), 4.4), sharey=True)
    axes = np.atleast_1d(axes)
    colors = {100: "C0", 1000: "C1", 10000: "C2"}
    styles = {"MD": "-", "langevin 1": "--", "langevin 0.3": ":"}
    for ax, (scaling, data) in zip(axes, results.items()):
        for (N, label), v in sorted(data.items(), key=lambda kv: (kv[0][0], kv[0][1])):
            t_0 = scales(N, scaling)["t0"]
            c = colors.get(N, "k")
            if label == "ODE":
                if math.isfinite(v):
                    ax.axvline(v / t_0, color=c, lw=0.8, alpha=0.7)
                continue
            tt, F = km_curve(*v)
            if tt.size:
                n = v[0].size
                ax.step(tt / t_0, F, where="post", color=c, ls=styles[label], lw=1.6 if label == "MD" else 1.1,
                        label=f"N = {N}: {label} ({n})")
        ax.set_xscale("log")
        lo, hi = ax.get_xlim()
        if hi > 1e9:  # the kinetic-friction model at large N in the fixed scaling: say where it is
            far = [f"N = {N}: {label}, median {km_quantiles(*v)[1] / scales(N, scaling)['t0']:.1e}"
                   for (N, label), v in sorted(data.items()) if label != "ODE" and km_quantiles(*v)[1] > 1e9 * scales(N, scaling)["t0"]]
            ax.set_xlim(lo, 1e9)
            ax.text(0.02, 0.97, "off scale (t_c / t0):\n" + "\n".join(far), transform=ax.transAxes, ha="left",
                    fontsize=7, va="top")
        ax.set_xlabel("collapse time t_c / t0")
        ax.set_title(f"scaling {scaling!r} (Gamma = 1.21)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    axes[0].set_ylabel("fraction collapsed (Kaplan-Meier)")
    fig.suptitle("fig. 2b at N disks per side: MD (solid), langevin (dashed; dotted: friction_scale 0.3), ODE (lines)",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"figure: {path}")


def print_clustering(snap_dirs: dict[int, str]) -> None:
    if not snap_dirs:
        return
    print()
    print("| N per side | runs | clustering index at t = 10 / 1e2 / 1e3 / 1e4 (median [min, max] over runs) |")
    print("|---|---|---|")
    for N, d in sorted(snap_dirs.items()):
        ci = read_clustering(d)
        cell = lambda v: "-" if not v else f"{np.median(v):.2f} [{min(v):.2f}, {max(v):.2f}]"
        print(f"| {N} | {max(len(v) for v in ci.values())} | {' / '.join(cell(v) for v in ci.values())} |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--md", action="append", default=[], metavar="N=DIR", help="MD sweep of N per side, fixed scaling")
    ap.add_argument("--md-limit", action="append", default=[], metavar="N=DIR", help="... of the limit scaling")
    ap.add_argument("--snapshots", action="append", default=[], metavar="N=DIR",
                    help="MD sweep of N per side recorded with snapshots_per_decade: its clustering index")
    ap.add_argument("--langevin-seeds", type=int, default=1000)
    ap.add_argument("--sizes", default="100,1000,10000")
    ap.add_argument("--figure", metavar="PNG", help="write the distributions of t_c / t0")
    ap.add_argument("--cache", metavar="FILE", help="keep the langevin ensembles in this pickle and reuse them")
    a = ap.parse_args()
    global CACHE
    if a.cache:
        import pickle

        CACHE = pickle.load(open(a.cache, "rb")) if os.path.exists(a.cache) else {}
    dirs = lambda opts: {int(k): v for k, v in (o.split("=", 1) for o in opts)}
    sizes = [int(x) for x in a.sizes.split(",")]
    results = {}
    for scaling, md in (("fixed", dirs(a.md)), ("limit", dirs(a.md_limit))):
        print_scales(sizes, scaling)
        results[scaling] = print_table(sizes, md, a.langevin_seeds, scaling)
    if a.cache:
        with open(a.cache, "wb") as f:
            pickle.dump(CACHE, f)
    print_clustering(dirs(a.snapshots))
    if a.figure:
        figure(results, a.figure)


if __name__ == "__main__":
    main()
