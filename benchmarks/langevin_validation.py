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
    if not a.no_eq:
        print("### alpha = 1, fig. 1 box: equilibrium of the piston\n")
        print(equilibrium_table(a.md_eq, a.eq_seeds, a.eq_t_end))


if __name__ == "__main__":
    main()
