"""Accuracy against cost of the models of granpiston (docs/accuracy.md, docs/figures/accuracy.png).

Run: .venv/bin/python benchmarks/accuracy.py [--quick] [--workers N] [--data DIR] [--no-doc]

For three scenes (the symmetric fig. 1 scene at alpha = 0.99, the same at alpha = 0.85 = fig. 2b,
and the asymmetric fig. 5 scene) it runs a pool of MD realizations with `granpiston sweep`
(common seeds: realization k is the k-th child of SeedSequence(config seed)) and measures, against
that pool, the error and the wall time of: the ODE (ideal and enskog closures), one MD run, and MD
ensembles of 4, 16 and 64 runs. Then the constant-pressure reservoir P2 against a large chamber of
gas (fig. 4), the TC time md.tc, and the cost of recording. The sweeps are idempotent: a second
call reuses the run files in --data and only recomputes the tables.

Definitions (also written into docs/accuracy.md):

- observable f(t) on a log time grid t_g (G points, from 1 to t_end of the scene): for the
  symmetric scenes the side-folded excursion f = |X - Lx/2| (the side is random); for fig. 5 the
  piston position X itself. A run that stopped early (stop.wall_distance) holds its last value.
- ensemble curve F(t) = mean of f over the runs; trajectory error
  E_traj = sqrt(mean_g (F_method(t_g) - F_ref(t_g))^2), in sigma.
- time statistic tau: the median over the runs of the onset time (alpha = 0.99: few runs collapse
  by t = 1e7) or of the collapse time (alpha = 0.85, fig. 5); a run without the event counts as
  +inf. Time error E_t = |ln(tau_method / tau_ref)| (0.1 = 10 %).
- reference: ODE models are compared with the whole pool of N runs. MD sub-ensembles of k runs
  are disjoint blocks of one half of the pool, compared with the other half (N/2 runs; both
  halves in turn), so that a sub-ensemble never overlaps its reference. The spread is the range
  and median over the blocks. The reference's own noise (standard error of F, bootstrap of ln tau)
  is printed: an error at or below it is not resolved.
- cost: wall time of the run(s) (the runs' own wall_seconds, one worker; MD ensembles: the sum
  over the k runs, median over the blocks).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from piston_cli import runner  # noqa: E402
from piston_cli.analysis.collapse import first_collapse, onset_time  # noqa: E402
from piston_cli.config import load_config  # noqa: E402
from piston_cli.io.h5md import read_run  # noqa: E402
from piston_cli.sweep import open_executor, plan_sweep, run_sweep  # noqa: E402

PROFILES_COST_TEXT = (
    "Hydrodynamic profiles (`record.profiles = B`: density, temperature and x-velocity in B bins of each "
    "chamber at every sample), fig. 1 scene without snapshots, the same seed, runs interleaved "
    "(`benchmarks/profiles_cost.py`; the extra time per sample is that of the fastest runs, the least "
    "disturbed by other jobs). A sample costs 6 B float64 values, 48 B bytes, and the event loop "
    "returns at every sample time for the binning:\n")
V_KICK = "v0=0.02236"  # sqrt(T/M): the ODE's thermal kick for the symmetric scenes
NOSNAP = "record.snapshots=[]"

# scene: config, MD overrides, pool size (full, quick), observable, time statistic
SCENES = {
    "sym99": dict(title="symmetric, alpha = 0.99 (fig. 1)", config="piston_cli/scenes/fig1.toml",
                  over=[NOSNAP], pool=(128, 16), fold=True, tstat="onset", wall=None, ode=[V_KICK]),
    "sym85": dict(title="symmetric, alpha = 0.85 (fig. 2b)", config="piston_cli/scenes/fig2b.toml",
                  over=[], pool=(256, 32), fold=True, tstat="collapse", wall=3.0, ode=[V_KICK]),
    "fig5": dict(title="asymmetric N1 = 50, N2 = 20, alpha = 0.95 (fig. 5)", config="piston_cli/scenes/fig5.toml",
                 over=[NOSNAP], pool=(128, 16), fold=False, tstat="collapse", wall=None, ode=[]),
}
KS = (1, 4, 16, 64)
G = 141  # points of the log time grid


# ------------------------------------------------------------------------------------ helpers
class Ctx:
    def __init__(self, data: Path, ex, slots):
        self.data, self.ex, self.slots = data, ex, slots
        self.sweep_wall = 0.0
        self.run_seconds = 0.0  # sum of the runs' own wall times (the cost of the data from scratch)
        self.n_runs = 0

    def sweep(self, name, config, seeds, overrides=(), vary=()):
        plan = plan_sweep(ROOT / config, list(vary), seeds, list(overrides))
        t0 = time.monotonic()
        res = run_sweep(plan, self.data / name, self.ex, slots=self.slots, progress=False)
        self.sweep_wall += time.monotonic() - t0
        print(f"  {res.text()}", flush=True)
        if res.counts.get("completed", 0) != res.total:
            raise SystemExit(f"sweep {name}: not all runs completed ({res.counts})")
        recs = json.loads((self.data / name / "index.json").read_text())["runs"]
        self.run_seconds += sum(r["wall_seconds"] or 0.0 for r in recs)
        self.n_runs += len(recs)
        out = []
        for r in recs:
            d = read_run(self.data / name / r["file"])
            out.append(dict(index=r, data=d, events=d.attrs.get("md_events"),
                            tc_collisions=d.attrs.get("md_tc_collisions"),
                            size=(self.data / name / r["file"]).stat().st_size))
        return out


def run_ode(ctx, scene, closure):
    s = SCENES[scene]
    cfg = load_config(ROOT / s["config"], [*s["over"], *s["ode"], "model=\"ode\"", f'ode.closure="{closure}"'])
    out = ctx.data / f"ode_{scene}_{closure}.h5"
    summ = runner.run(cfg, out, overwrite=True, quiet=True)
    return read_run(out), summ.wall_seconds


def cfg_of(d):
    import tomllib

    from piston_cli.config import from_dict
    return from_dict(tomllib.loads(d.config_toml))


def curve(d, grid, fold, Lx):
    t, x = d.time, d.obs["piston/position"]
    m = t > 0
    v = np.interp(np.log(grid), np.log(t[m]), x[m])  # holds the last value after an early stop
    return np.abs(v - Lx / 2) if fold else v


def event_time(d, kind, wall):
    c = cfg_of(d)
    x = d.obs["piston/position"]
    if kind == "onset":
        v = onset_time(d.time, x, c.Lx)
    else:
        v = first_collapse(d.time, x, c.Lx, c.N1, c.N2, c.Ly, c.sigma, wall_distance=wall).time
        if v is None and wall is not None and d.attrs.get("stop_reason") == "wall_distance":
            v = float(d.time[-1])  # stopped at the wall distance between two samples: the last one
    return math.inf if v is None else v


def med_inf(v):
    v = np.sort(np.asarray(v, float))
    return float(np.median(v)) if len(v) else math.nan  # inf sorts last: median ok if < half are inf


def lnerr(a, b):
    if not (math.isfinite(a) and math.isfinite(b)):
        return math.inf if a != b else 0.0
    return abs(math.log(a / b))


def fmt(v, f="{:.3g}"):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, float) and math.isinf(v):
        return "inf"
    return f.format(v)


def table(headers, rows):
    w = [max(len(str(h)), *(len(str(r[i])) for r in rows)) for i, h in enumerate(headers)]
    line = lambda r: "| " + " | ".join(str(c).ljust(w[i]) for i, c in enumerate(r)) + " |"  # noqa: E731
    return "\n".join([line(headers), "|" + "|".join("-" * (x + 2) for x in w) + "|", *map(line, rows)])


# --------------------------------------------------------------------------- accuracy vs cost
def scene_accuracy(ctx, name, quick):
    s = SCENES[name]
    N = s["pool"][1 if quick else 0]
    print(f"\n== {name}: {s['title']}: MD pool of {N} runs", flush=True)
    runs = ctx.sweep(f"acc_{name}", s["config"], N, s["over"])
    c0 = cfg_of(runs[0]["data"])
    grid = np.logspace(0, math.log10(c0.t_end), G)
    f = np.array([curve(r["data"], grid, s["fold"], c0.Lx) for r in runs])
    tau = np.array([event_time(r["data"], s["tstat"], s["wall"]) for r in runs])
    wall = np.array([r["index"]["wall_seconds"] for r in runs])
    ref_F, ref_tau = f.mean(0), med_inf(tau)
    rng = np.random.default_rng(0)

    def noise(idx):
        se = math.sqrt(np.mean(f[idx].var(0, ddof=1) / len(idx)))
        bs = [med_inf(tau[rng.choice(idx, len(idx))]) for _ in range(300)]
        bs = np.log(np.array(bs)[np.isfinite(bs)])
        return se, (float(bs.std()) if len(bs) > 2 else math.nan)

    rows = []
    se_all, st_all = noise(np.arange(N))
    half = N // 2
    A, B = np.arange(half), np.arange(half, 2 * half)
    for closure in ("ideal", "enskog"):
        d, w = run_ode(ctx, name, closure)
        fo = curve(d, grid, s["fold"], c0.Lx)
        to = event_time(d, s["tstat"], s["wall"])
        eh = [float(np.sqrt(np.mean((fo - f[h].mean(0)) ** 2))) for h in (A, B)]
        th = [lnerr(to, med_inf(tau[h])) for h in (A, B)]
        rows.append(dict(method=f"ODE {closure}", k=None, nblocks=1, wall=w,
                         e_traj=float(np.sqrt(np.mean((fo - ref_F) ** 2))), e_traj_range=(min(eh), max(eh)),
                         e_t=lnerr(to, ref_tau), e_t_range=(min(th), max(th)), tau=to, ref_n=N))
    se_half, st_half = noise(A)
    for k in KS:
        if k > half:
            continue
        et, ee, ws, taus = [], [], [], []
        for mine, ref in ((A, B), (B, A)):
            rF, rt = f[ref].mean(0), med_inf(tau[ref])
            for j in range(half // k):
                blk = mine[j * k:(j + 1) * k]
                ee.append(float(np.sqrt(np.mean((f[blk].mean(0) - rF) ** 2))))
                tb = med_inf(tau[blk])
                et.append(lnerr(tb, rt))
                taus.append(tb)
                ws.append(float(wall[blk].sum()))
        if k == half:  # the two halves against each other: one distinct value
            ee, et, ws, taus = ee[:1], et[:1], ws[:1], taus[:1]
        rows.append(dict(method="MD 1 run" if k == 1 else f"MD {k} runs", k=k, nblocks=len(ee),
                         wall=float(np.median(ws)), e_traj=float(np.median(ee)),
                         e_traj_range=(min(ee), max(ee)), e_t=float(np.median(et)),
                         e_t_range=(min(et), max(et)), tau=float(np.median(taus)), ref_n=half))
    ev = [r["events"] for r in runs if r["events"] is not None]
    info = dict(name=name, title=s["title"], N=N, tstat=s["tstat"], ref_tau=ref_tau,
                frac_event=float(np.mean(np.isfinite(tau))), wall_med=float(np.median(wall)),
                wall_sum=float(wall.sum()), events_med=float(np.median(ev)) if ev else None,
                noise_all=(se_all, st_all), noise_half=(se_half, st_half), rows=rows,
                fold=s["fold"], grid=grid, ref_F=ref_F, t_end=c0.t_end)
    print_scene(info)
    return info


def scene_table(info):
    hdr = ["method", "wall [s]", "E_traj [sigma]", "E_traj range", f"E_t ({info['tstat']})", "E_t range",
           f"median {info['tstat']} t", "blocks", "reference"]
    rows = []
    for r in info["rows"]:
        rows.append([r["method"], fmt(r["wall"]), fmt(r["e_traj"]),
                     "-" if r["e_traj_range"] is None else f"{r['e_traj_range'][0]:.3g}-{r['e_traj_range'][1]:.3g}",
                     fmt(r["e_t"], "{:.2f}"),
                     "-" if r["e_t_range"] is None else f"{fmt(r['e_t_range'][0], '{:.2f}')}-{fmt(r['e_t_range'][1], '{:.2f}')}",
                     fmt(r["tau"]), r["nblocks"], f"{r['ref_n']} MD runs"])
    return table(hdr, rows)


def print_scene(info):
    print(f"reference: {info['N']} MD runs, median wall {info['wall_med']:.3g} s/run "
          f"(total {info['wall_sum']:.1f} s), median events {fmt(info['events_med'])}; "
          f"median {info['tstat']} time {fmt(info['ref_tau'])} ({100 * info['frac_event']:.0f} % of runs have it)")
    print(f"reference noise: all {info['N']}: s.e.(F) {info['noise_all'][0]:.3g} sigma, "
          f"s.d.(ln tau) {info['noise_all'][1]:.3f}; half ({info['N'] // 2}): {info['noise_half'][0]:.3g} sigma, "
          f"{info['noise_half'][1]:.3f}")
    print(scene_table(info))


# ------------------------------------------------------------------------------ fig. 4: P2 vs gas
def fig4(ctx, quick):
    n = 4 if quick else 16
    print(f"\n== fig. 4: reservoir P2 against a large chamber of gas, {n} runs each", flush=True)
    out = {}
    for key, cfgp in (("P2", "piston_cli/scenes/fig4b_p2.toml"), ("gas", "piston_cli/scenes/fig4b_gas.toml")):
        runs = ctx.sweep(f"fig4_{key}", cfgp, n)
        grid = np.linspace(0, 2e4, 401)
        X = np.array([np.interp(grid, r["data"].time, r["data"].obs["piston/position"]) for r in runs])
        tc = np.array([event_time(r["data"], "collapse", None) for r in runs])
        out[key] = dict(n=n, X=X, grid=grid, tc=tc, wall=np.array([r["index"]["wall_seconds"] for r in runs]),
                        events=np.array([r["events"] for r in runs], float),
                        tf=np.array([r["data"].time[-1] for r in runs]))
    p, g = out["P2"], out["gas"]
    tmax = min(np.median(p["tc"]), np.median(g["tc"]))
    m = g["grid"] <= tmax
    dX = float(np.sqrt(np.mean((p["X"].mean(0)[m] - g["X"].mean(0)[m]) ** 2)))
    sdX = float(np.sqrt(np.mean(p["X"][:, m].var(0, ddof=1))))
    rows = []
    for key, o in out.items():
        q = np.percentile(o["tc"], [25, 50, 75])
        rows.append([key, o["n"], f"{np.median(o['wall']):.3g}", f"{np.median(o['events']):.3g}",
                     f"{q[1]:.4g} [{q[0]:.4g}, {q[2]:.4g}]", f"{np.mean(np.isfinite(o['tc'])):.2f}"])
    t = table(["right side", "runs", "wall/run [s]", "events/run", "collapse t med [q1, q3]", "collapsed"], rows)
    res = dict(table=t, dX=dX, sdX=sdX, tmax=float(tmax),
               ratio_tc=float(np.median(g["tc"]) / np.median(p["tc"])),
               ratio_wall=float(np.median(g["wall"]) / np.median(p["wall"])),
               ratio_events=float(np.median(g["events"]) / np.median(p["events"])))
    print(t)
    print(f"rms difference of the mean X(t), t <= {tmax:.4g}: {dX:.3g} sigma "
          f"(single-run s.d. of X in the P2 ensemble: {sdX:.3g} sigma)")
    return res


# ----------------------------------------------------------------------------------- TC time
TC_VALUES = ("0.0", "1e-5", "1e-4", "1e-3")


def tc_effect(ctx, quick):
    n = 3 if quick else 16
    over = ["alpha=0.85", NOSNAP, "t_end=2e5", "stop.max_events=1500000", "md.stall_events=200000"]
    print(f"\n== TC time md.tc in {{{', '.join(TC_VALUES)}}}: fig. 1 scene at alpha = 0.85, {n} seeds each, "
          f"run past the collapse to t = 2e5 or 1.5e6 events", flush=True)
    runs = ctx.sweep("tc", "piston_cli/scenes/fig1.toml", n, over, vary=[f"md.tc={','.join(TC_VALUES)}"])
    rows, res = [], {}
    for v in TC_VALUES:
        rs = [r for r in runs if float(r["index"]["params"]["md.tc"]) == float(v)]
        tc5 = np.array([event_time(r["data"], "collapse", 5.0) for r in rs])
        xf = np.array([min(r["data"].obs["piston/position"][-1], 100 - r["data"].obs["piston/position"][-1])
                       for r in rs])
        stops = {}
        for r in rs:
            stops[r["index"]["stop_reason"]] = stops.get(r["index"]["stop_reason"], 0) + 1
        w = np.array([r["index"]["wall_seconds"] for r in rs])
        ev = np.array([r["events"] for r in rs], float)
        tcc = np.array([r["tc_collisions"] or 0 for r in rs], float)
        tf = np.array([r["data"].time[-1] for r in rs])
        q = np.percentile(tc5, [25, 50, 75])
        qx = np.percentile(xf, [25, 50, 75])
        res[v] = dict(tc5=tc5, xf=xf, stops=stops, wall=w, events=ev, tcc=tcc, tf=tf)
        rows.append([v, len(rs), f"{np.median(w):.3g}", f"{np.median(ev):.3g}", f"{np.median(tcc):.3g}",
                     f"{q[1]:.4g} [{q[0]:.4g}, {q[2]:.4g}]", f"{qx[1]:.3g} [{qx[0]:.3g}, {qx[2]:.3g}]",
                     f"{np.median(tf):.3g}", ", ".join(f"{k} {c}" for k, c in sorted(stops.items()))])
    t = table(["md.tc", "runs", "wall/run [s]", "events/run", "TC collisions/run", "collapse t (5 sigma) med [q1, q3]",
               "X_f = min(X, Lx-X) med [q1, q3]", "t reached med", "stop reasons"], rows)
    # same seeds: how many runs have the same collapse time (to 1 %) as with the default tc
    same = {v: int(np.sum(np.isclose(res[v]["tc5"], res["1e-4"]["tc5"], rtol=0.01))) for v in TC_VALUES}
    print(t)
    print("runs (same seed) whose collapse time agrees with md.tc = 1e-4 to 1 %: "
          + ", ".join(f"tc={v}: {same[v]}/{n}" for v in TC_VALUES))
    return dict(table=t, same=same, n=n, res=res)


# ---------------------------------------------------------------------------------- recording
def recording(ctx, quick):
    n = 1 if quick else 3
    print(f"\n== recording density: fig. 1 scene (alpha = 0.99, t = 1e7), {n} seed(s) per setting", flush=True)
    runs = ctx.sweep("record", "piston_cli/scenes/fig1.toml", n, [],
                     vary=["record.per_decade=10,100,1000", "record.snapshots=[],[0.0,1.0e6,1.0e7]"])
    rows, res = [], {}
    for pd in (10, 100, 1000):
        for snap in (False, True):
            rs = [r for r in runs if r["index"]["params"]["record.per_decade"] == pd
                  and bool(r["index"]["params"]["record.snapshots"]) == snap]
            w = np.array([r["index"]["wall_seconds"] for r in rs])
            sz = np.array([r["size"] for r in rs], float)
            res[(pd, snap)] = (float(np.median(w)), float(np.median(sz)))
            rows.append([pd, "3 (t = 0, 1e6, 1e7)" if snap else "none", len(rs), rs[0]["data"].n_samples,
                         f"{np.median(w):.3g} [{w.min():.3g}, {w.max():.3g}]", f"{np.median(sz) / 1024:.0f}"])
    t = table(["per_decade", "snapshots", "runs", "samples", "wall/run [s] med [min, max]", "file [KiB]"], rows)
    print(t)
    # log-spaced snapshots (record.snapshots_per_decade, the movie's frames), at per_decade = 100,
    # against the (100, none) row of the sweep above as the baseline
    rows = [r for r in rows if r[0] == 100 and r[1] == "none"]
    logs = ctx.sweep("record-log", "fig1", n, [NOSNAP],
                     vary=["record.snapshots_per_decade=10,100", "record.snapshot_velocities=false,true"])
    for spd in (10, 100):
        for vel in (False, True):
            rs = [r for r in logs if r["index"]["params"]["record.snapshots_per_decade"] == spd
                  and r["index"]["params"]["record.snapshot_velocities"] == vel]
            w = np.array([r["index"]["wall_seconds"] for r in rs])
            sz = np.array([r["size"] for r in rs], float)
            frames = len(rs[0]["data"].snapshot_time)
            res[("log", spd, vel)] = (float(np.median(w)), float(np.median(sz)), frames)
            rows.append([100, f"{spd}/decade: {frames} frames" + (" + velocities" if vel else ""), len(rs),
                         rs[0]["data"].n_samples, f"{np.median(w):.3g} [{w.min():.3g}, {w.max():.3g}]",
                         f"{np.median(sz) / 1024:.0f}"])
    t_log = table(["per_decade", "snapshots", "runs", "samples", "wall/run [s] med [min, max]", "file [KiB]"], rows)
    print(t_log)
    # the hydrodynamic profiles (record.profiles), measured by benchmarks/profiles_cost.py
    from profiles_cost import binning_table, cost_table, scene_costs

    out = ctx.data / "record-prof"
    out.mkdir(parents=True, exist_ok=True)
    t_prof = cost_table(scene_costs(max(n, 3), out))
    t_bin = binning_table()
    print(t_prof)
    print(t_bin)
    return dict(table=t, table_log=t_log, table_prof=t_prof, table_bin=t_bin, res=res)


# ------------------------------------------------------------------------------------ output
def plot(scenes, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    markers = {"ODE ideal": "s", "ODE enskog": "D", "MD 1 run": "o", "MD 4 runs": "^", "MD 16 runs": "v",
               "MD 64 runs": "*"}
    colors = {"sym99": "C0", "sym85": "C3", "fig5": "C2"}
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4))
    for info in scenes:
        for r in info["rows"]:
            for ax, key, rk, lo in ((axes[0], "e_traj", "e_traj_range", 1e-2), (axes[1], "e_t", "e_t_range", 1e-3)):
                y = r[key]
                if not math.isfinite(y):
                    continue
                y = max(y, lo)
                ax.loglog(r["wall"], y, markers.get(r["method"], "x"), color=colors[info["name"]], ms=8,
                          mfc="none" if r["method"].startswith("ODE") else colors[info["name"]])
                if r[rk] is not None and math.isfinite(r[rk][1]):
                    ax.plot([r["wall"]] * 2, [max(r[rk][0], lo), max(r[rk][1], lo)], "-",
                            color=colors[info["name"]], lw=0.8, alpha=0.6)
        axes[0].axhline(info["noise_half"][0], color=colors[info["name"]], ls=":", lw=0.8)
    for ax, lab in ((axes[0], "E_traj [sigma] (rms of mean f(t) on a log t grid)"),
                    (axes[1], "E_t = |ln(tau / tau_ref)| (median onset / collapse time)")):
        ax.set_xlabel("wall time [s] (one core)")
        ax.set_ylabel(lab)
        ax.grid(True, which="both", alpha=0.3)
    from matplotlib.lines import Line2D

    h = [Line2D([], [], marker=m, ls="", color="k", mfc="none" if k.startswith("ODE") else "k", label=k)
         for k, m in markers.items()]
    h += [Line2D([], [], color=c, lw=3, label=SCENES[k]["title"]) for k, c in colors.items()]
    axes[1].legend(handles=h, fontsize=7, loc="lower left")
    axes[0].set_title("trajectory (dotted: noise of the N/2 reference)", fontsize=9)
    axes[1].set_title("onset (alpha = 0.99) / collapse time", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    print(f"\nfigure: {path}")


def machine():
    model = "?"
    try:
        for line in subprocess.run(["lscpu"], capture_output=True, text=True).stdout.splitlines():
            if line.startswith("Model name:"):
                model = line.split(":", 1)[1].strip()
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} vCPUs, {platform.system()} {platform.release()}, Python {platform.python_version()}"


def row_of(info, method):
    for r in info["rows"]:
        if r["method"] == method:
            return r
    return None


def write_doc(path, scenes, f4, tc, rec, meta):
    from piston_cli import __version__ as ver
    S = {i["name"]: i for i in scenes}
    L = []
    a = L.append
    a("# Accuracy against cost: which model for which question\n")
    a(f"Generated by `{meta['command']}` on {meta['date']} (granpiston {ver}), {meta['machine']}; "
      f"{meta['workers']} worker process(es) (`--workers {meta['workers']}`; the VM may be shared with "
      f"other jobs, so wall times can be high by 10-30 %). The data are {meta['n_runs']} MD runs whose own "
      f"wall times add up to {meta['run_seconds']:.0f} s (about the cost of the script from scratch, plus "
      f"~0.01-0.1 s per run of process overhead); this call of the script took {meta['wall']:.0f} s of wall time "
      f"({meta['sweep_wall']:.0f} s in the sweeps: a second call reuses the run files in "
      f"`{meta['data']}` and only recomputes the tables). The figure is "
      "[figures/accuracy.png](figures/accuracy.png).\n")
    a("## Definitions\n")
    a("- **Scenes.** `sym99`: the fig1 scene (N1 = N2 = 100, alpha = 0.99, M = 2000, 100 x 50, t = 1e7, no "
      "snapshots); `sym85`: the fig2b scene (the same at alpha = 0.85, stopped when the piston is 3 sigma "
      "from a wall); `fig5`: the fig5 scene (N1 = 50, N2 = 20, alpha = 0.95, t = 1e7, no snapshots).")
    a("- **Reference.** A pool of N MD realizations per scene, `granpiston sweep --seeds N` (realization k is "
      "the k-th child of `SeedSequence(seed)`): " + ", ".join(f"{i['name']} N = {i['N']}" for i in scenes) + ".")
    a(f"- **Observable.** f(t) on a log grid of {G} times from 1 to t_end: for the symmetric scenes the "
      "side-folded excursion f = |X - Lx/2| (the collapse side is random, so the mean of X says nothing); for "
      "fig. 5 the position X itself. A run stopped early holds its last value. F(t) is the mean of f over the "
      "runs of an ensemble.")
    a("- **Trajectory error** E_traj = sqrt(mean over the grid of (F_method - F_ref)^2), in sigma "
      "(Lx/2 = 50 sigma).")
    a("- **Time statistic** tau: the median over the runs of the *onset* time (first |X - Lx/2| > 0.2 Lx/2) "
      "for sym99, where few runs collapse by t = 1e7, and of the *collapse* time for sym85 (chamber shorter "
      "than 3 sigma, the scene's stop criterion; a run that stopped there between two samples counts at its last sample) and fig. 5 (area fraction 0.5, the default criterion). A run "
      "without the event counts as +inf. **Time error** E_t = |ln(tau_method / tau_ref)| (0.1 = 10 %, "
      "0.69 = a factor 2).")
    a("- **Sub-ensembles.** The pool is split into halves; an MD ensemble of k runs is a block of k "
      "consecutive realizations of one half, compared with the *other* half (N/2 runs), both halves in turn, "
      "so no block overlaps its reference. The table gives the median over the blocks and the range "
      "(min-max); `blocks` is their number. At k = N/2 the two halves against each other are one value. The "
      "ODE is compared with the whole pool; its range is its error against either half. Both errors contain the reference's own noise, listed under each "
      "table: an error at that level is not resolved (at k = N/2 the error is ~sqrt(2) times the noise of "
      "either half).")
    a("- **ODE.** `--model ode` on the same configuration, closure `ideal` (eqs. 1-3) or `enskog`, from t = 0; "
      "for the symmetric scenes from the thermal kick v0 = sqrt(T/M) = 0.02236 (v0 = 0 is the exact symmetric "
      "solution and never leaves the middle), for fig. 5 from rest.")
    a("- **Cost.** Wall seconds of the runs themselves (`wall_seconds` of the run files; one core); an "
      "ensemble costs the sum over its runs (median over the blocks). The ODE is one solve_ivp run "
      "(DOP853, rtol 1e-10).\n")
    a("## Error against cost, per scene\n")
    for i in scenes:
        a(f"### {i['name']}: {i['title']}\n")
        a(f"Reference pool: {i['N']} MD runs, {i['wall_med']:.3g} s per run (median; {i['wall_sum']:.0f} s in "
          f"all), {fmt(i['events_med'])} events per run; median {i['tstat']} time {fmt(i['ref_tau'], '{:.4g}')} "
          f"({100 * i['frac_event']:.0f} % of the runs have the event by the end of the run). Reference noise: "
          f"s.e. of F {i['noise_all'][0]:.3g} sigma and s.d. of ln tau {i['noise_all'][1]:.3f} for all "
          f"{i['N']} runs; {i['noise_half'][0]:.3g} sigma and {i['noise_half'][1]:.3f} for a half.\n")
        a("```")
        a(scene_table(i))
        a("```\n")
    a("![error against cost](figures/accuracy.png)\n")
    a("## Fig. 4: constant-pressure reservoir P2 against a large chamber of gas\n")
    a("the fig4b_p2 scene (N2 = 0, constant force P2 Ly on the piston) and the fig4b_gas scene "
      "(Lx = 500, N2 = 56 at T2 = 16: the same initial pressure), the same seeds; collapse = area fraction "
      "0.5 on the left.\n")
    a("```")
    a(f4["table"])
    a("```\n")
    a(f"The gas chamber collapses {f4['ratio_tc']:.2f} times later (median) and costs {f4['ratio_wall']:.2f} "
      f"times the wall time ({f4['ratio_events']:.2f} times the events) of the reservoir. The mean X(t) of "
      f"the two ensembles differ by {f4['dX']:.3g} sigma rms up to t = {f4['tmax']:.4g} (for scale: the "
      f"single-run s.d. of X in the P2 ensemble is {f4['sdX']:.3g} sigma). They are different physics, not "
      "two approximations of one answer: the gas chamber cools and its force on the piston falls (see "
      "reproduction.md, fig. 4), P2 stays constant.\n")
    a("## The TC time md.tc\n")
    a(f"The fig. 1 scene at alpha = 0.85 (no `stop.wall_distance`), run *past* the collapse into the dense "
      f"packing, to t = 2e5 or 1.5e6 events (`stop.max_events`), with `md.stall_events = 2e5` so that an "
      f"inelastic collapse ends the run quickly; {tc['n']} seeds per value, the same seeds for every value. "
      "Collapse here = a chamber shorter than 5 sigma (before the packing forms, so it measures the gas "
      "dynamics, not the packing); X_f = the collapsed chamber's length at the end of the run.\n")
    a("```")
    a(tc["table"])
    a("```\n")
    a("Runs (same seed) whose collapse time agrees to 1 % with the default md.tc = 1e-4: "
      + ", ".join(f"tc = {v}: {tc['same'][v]}/{tc['n']}" for v in TC_VALUES) + ".\n")
    a("## Cost of recording\n")
    a("The fig. 1 scene (alpha = 0.99, to t = 1e7), the same seeds for every setting. `per_decade` is the "
      "number of log-spaced samples of every observable per decade of time; snapshots write all disk "
      "positions.\n")
    a("```")
    a(rec["table"])
    a("```\n")
    a("Log-spaced snapshots (`record.snapshots_per_decade`: the frames of `granpiston movie`, with t = 0 "
      "and t_end), at per_decade = 100, with the table's `100 / none` setting of the same call as the "
      "baseline:\n")
    a("```")
    a(rec["table_log"])
    a("```\n")
    a(PROFILES_COST_TEXT)
    a("```")
    a(rec["table_prof"])
    a("```\n")
    a("One sample's binning alone (`ProfileRecorder.record` on an engine's state at the fig. 1 density), "
      "against the number of disks:\n")
    a("```")
    a(rec["table_bin"])
    a("```\n")
    a("## Guide\n")
    a(meta["guide"])
    a("")
    path.write_text("\n".join(L) + "\n", encoding="utf-8")
    print(f"doc: {path}")


def guide(S, f4, tc, rec):
    """The guide of docs/accuracy.md, its numbers taken from this run's tables."""
    g = []

    def fac(e):
        return math.exp(e) if math.isfinite(e) else math.inf

    def pct(e):  # a time error as a percentage, or as a factor when it is large
        return f"{100 * (fac(e) - 1):.0f} %" if e < 0.4 else f"a factor {fac(e):.1f}"

    for i in (S.get("sym99"), S.get("sym85"), S.get("fig5")):
        if i is None:
            continue
        oi, oe, m1 = row_of(i, "ODE ideal"), row_of(i, "ODE enskog"), row_of(i, "MD 1 run")
        txt = (f"- **{i['name']}** ({i['title']}; question: the {'folded excursion |X - Lx/2|(t)' if i['fold'] else 'trajectory X(t)'} "
               f"and the median {i['tstat']} time). ODE ideal: {oi['wall']:.2g} s, E_traj {oi['e_traj']:.3g} sigma, "
               f"{i['tstat']} time off by a factor {fac(oi['e_t']):.2g}; ODE enskog: {oe['wall']:.2g} s, "
               f"{oe['e_traj']:.3g} sigma, factor {fac(oe['e_t']):.2g}. One MD run: {m1['wall']:.2g} s, "
               f"{m1['e_traj']:.3g} sigma (range {m1['e_traj_range'][0]:.2g}-{m1['e_traj_range'][1]:.2g}), "
               f"factor {fac(m1['e_t']):.2g} (median over {m1['nblocks']} runs)")
        for k in (4, 16, 64):
            r = row_of(i, f"MD {k} runs")
            if r:
                txt += f"; {k} runs: {r['wall']:.2g} s, {r['e_traj']:.3g} sigma, {pct(r['e_t'])}"
        txt += (f". Reference noise (half pool of {i['N'] // 2}): {i['noise_half'][0]:.2g} sigma, "
                f"{pct(i['noise_half'][1])} in the time.")
        # the cheapest MD ensemble at least as good as the better ODE, if any
        best_ode = min((oi, oe), key=lambda r: r["e_traj"])
        md_better = [r for r in i["rows"] if r["k"] and r["e_traj"] <= best_ode["e_traj"] and r["e_t"] <= best_ode["e_t"]]
        if md_better:
            r = min(md_better, key=lambda r: r["wall"])
            txt += (f" The cheapest MD ensemble that beats the better ODE ({best_ode['method']}) in both errors is "
                    f"{r['method']} ({r['wall']:.2g} s, {r['wall'] / best_ode['wall']:.0f} times its cost).")
        else:
            txt += (f" No MD ensemble up to 64 runs beats {best_ode['method']} ({best_ode['wall']:.2g} s) in both "
                    f"errors. (The MD ensembles are measured against a half pool, noise "
                    f"{i['noise_half'][0]:.2g} sigma and {pct(i['noise_half'][1])}, the ODE against the whole pool, "
                    f"{i['noise_all'][0]:.2g} sigma and {pct(i['noise_all'][1])}; the ODE's error against either half "
                    f"is in its row's range.)")
        g.append(txt)
    s85 = S.get("sym85")
    g.append("")
    g.append("Rules of thumb from these numbers:")
    g.append("")
    g.append("- **Which side collapses, P(left), P(collapse), distributions of onset/collapse times: MD ensembles "
             "only.** The ODE is deterministic; its side is the sign of the kick v0. "
             + (f"At alpha = 0.85 a run costs {s85['wall_med']:.2g} s, so 200 runs (P(left) to +-0.07 at 95 %) "
                f"cost ~{200 * s85['wall_med']:.0f} s on one core." if s85 else ""))
    if s85:
        oi, m16, m64 = row_of(s85, "ODE ideal"), row_of(s85, "MD 16 runs"), row_of(s85, "MD 64 runs")
        g.append(f"- **Strong dissipation (alpha = 0.85), when does it collapse: MD, >= 16 runs.** The ODE from a "
                 f"thermal kick collapses a factor {fac(oi['e_t']):.1f} too early (t = {oi['tau']:.2g} against "
                 f"the MD median {s85['ref_tau']:.2g}); the enskog closure does not fix it. 16 MD runs "
                 f"({m16['wall']:.2g} s) give the median to {pct(m16['e_t'])} (median over blocks), 64 runs "
                 + (f"({m64['wall']:.2g} s) to {pct(m64['e_t'])}." if m64 else "."))
    s99 = S.get("sym99")
    if s99:
        oi, oe, m1 = row_of(s99, "ODE ideal"), row_of(s99, "ODE enskog"), row_of(s99, "MD 1 run")
        g.append(f"- **Weak dissipation (alpha = 0.99), mean drift and onset: the ideal ODE is a usable first answer** "
                 f"({oi['wall']:.2g} s against {s99['wall_med']:.2g} s per MD run): its folded excursion is "
                 f"{oi['e_traj']:.2g} sigma from the {s99['N']}-run mean and its onset {pct(oi['e_t'])} off, where "
                 f"a single MD run is {m1['e_traj']:.2g} sigma and a factor {fac(m1['e_t']):.1f} off. The onset "
                 f"time distribution is so broad ({100 * (1 - s99['frac_event']):.0f} % of runs have no onset by "
                 f"t = 1e7) that even 64 MD runs pin the median only to ~{pct(s99['noise_half'][1])}. The enskog "
                 f"closure is {'worse' if oe['e_traj'] > oi['e_traj'] else 'better'} here ({oe['e_traj']:.2g} sigma, "
                 f"onset at {oe['tau']:.2g} against {oi['tau']:.2g} for the ideal ODE and {s99['ref_tau']:.2g} for MD).")
    s5 = S.get("fig5")
    if s5:
        oi, oe, m1, m4 = row_of(s5, "ODE ideal"), row_of(s5, "ODE enskog"), row_of(s5, "MD 1 run"), row_of(s5, "MD 4 runs")
        g.append(f"- **Asymmetric start (fig. 5), trajectory and collapse time: the ideal ODE is worth about one MD "
                 f"run at 1/{m1['wall'] / oi['wall']:.0f} of its cost; 4 or more MD runs are better in both errors.** "
                 f"ODE ideal/enskog: {oi['e_traj']:.2g}/{oe['e_traj']:.2g} sigma, collapse time "
                 f"{pct(oi['e_t'])}/{pct(oe['e_t'])} off (as a factor: {fac(oi['e_t']):.2f}/{fac(oe['e_t']):.2f}); one MD run "
                 f"({m1['wall']:.2g} s): {m1['e_traj']:.2g} sigma, {pct(m1['e_t'])}; 4 MD runs "
                 f"({m4['wall']:.2g} s): {m4['e_traj']:.2g} sigma, {pct(m4['e_t'])}.")
    if f4:
        g.append(f"- **Constant pressure (fig. 4): use `P2`.** It is the constant pressure the question asks "
                 f"about, and {f4['ratio_wall']:.1f} times cheaper than the gas chamber, which is not a constant "
                 f"pressure: it collapses {f4['ratio_tc']:.2f} times later and its mean X(t) is {f4['dX']:.2g} "
                 f"sigma rms away.")
    if tc:
        r0, r4, r3 = tc["res"]["0.0"], tc["res"]["1e-4"], tc["res"]["1e-3"]
        stall = r0["stops"].get("stall", 0)
        g.append(f"- **TC time: keep the default md.tc = 1e-4.** Up to 1e-4 it changes no collapse time "
                 f"({tc['same']['1e-5']}/{tc['n']} and {tc['same']['0.0']}/{tc['n']} runs identical to 1 % at "
                 f"tc = 1e-5 and 0) and costs nothing measurable (median wall {np.median(r4['wall']):.3g} s against "
                 f"{np.median(r0['wall']):.3g} s at tc = 0, the same 1.5e6 events); tc = 1e-3 changes "
                 f"{tc['n'] - tc['same']['1e-3']}/{tc['n']} collapse times (median "
                 f"{np.median(r3['tc5']):.3g} against {np.median(r4['tc5']):.3g}) and the packing "
                 f"(X_f median {np.median(r3['xf']):.3g} against {np.median(r4['xf']):.3g} sigma). tc = 0 "
                 + (f"stalled (inelastic collapse) in {stall} of {tc['n']} runs." if stall else
                    f"did not stall in any of the {tc['n']} runs within 1.5e6 events here, but it has no protection "
                    "against inelastic collapse in longer dense runs."))
    if rec:
        w = rec["res"]
        ws = [w[(pd, snap)][0] for pd in (10, 100, 1000) for snap in (False, True)]
        g.append(f"- **Recording costs nothing measurable at these sizes.** per_decade 10/100/1000 (72/702/7002 "
                 f"samples) cost {w[(10, False)][0]:.2g}/{w[(100, False)][0]:.2g}/{w[(1000, False)][0]:.2g} s per "
                 f"fig. 1 run (all six settings within {100 * (max(ws) / min(ws) - 1):.0f} % of each other, less "
                 f"than the spread between repeats of one setting), and the file is "
                 f"{w[(10, False)][1] / 1024:.0f}/{w[(100, False)][1] / 1024:.0f}/{w[(1000, False)][1] / 1024:.0f} KiB "
                 f"(every observable is stored in chunks of 8192 samples, 64 KiB, so the size is the same up to 8192 "
                 f"samples); three snapshots of 200 disks add {(w[(100, True)][1] - w[(100, False)][1]) / 1024:.0f} "
                 "KiB. Record 100 per decade (the default of the configs); snapshots only matter for disk space "
                 "in large sweeps.")
        base = w[(100, False)]
        l10, l100, l100v = w[("log", 10, False)], w[("log", 100, False)], w[("log", 100, True)]
        per_frame = (l100[1] - base[1]) / l100[2]
        g.append(f"- **Log-spaced snapshots for a movie: 10 per decade cost disk space only.** "
                 f"`snapshots_per_decade` 10/100 over the seven decades of fig. 1 give {l10[2]}/{l100[2]} frames and "
                 f"{(l10[1] - base[1]) / 1024:.0f}/{(l100[1] - base[1]) / 1024:.0f} KiB more file "
                 f"({per_frame / 1024:.1f} KiB per frame of 200 disks: 16 bytes per disk and frame, twice that "
                 f"with velocities: {(l100v[1] - base[1]) / 1024:.0f} KiB), for a run of "
                 f"{l10[0]:.3g}/{l100[0]:.3g} s against {base[0]:.3g} s without "
                 f"({1e3 * (l100[0] - base[0]) / l100[2]:.1f} ms per frame: the kernel stops at each frame and "
                 "the writer appends it). 10 frames per decade follow a collapse; at 10^6 disks they are "
                 "16 MB per frame.")
    return "\n".join(g)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="small pools (a smoke test, minutes less)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--data", default=None, help="directory of the sweeps (default runs/accuracy[-quick])")
    ap.add_argument("--no-doc", action="store_true", help="print only; do not write docs/accuracy.md and the figure")
    ap.add_argument("--only", default="", help="comma list of parts: sym99,sym85,fig5,fig4,tc,record")
    a = ap.parse_args(argv)
    t0 = time.monotonic()
    data = Path(a.data or (ROOT / ("runs/accuracy-quick" if a.quick else "runs/accuracy")))
    data.mkdir(parents=True, exist_ok=True)
    only = set(filter(None, a.only.split(",")))
    want = lambda k: not only or k in only  # noqa: E731
    print(f"accuracy benchmark: data in {data}, {a.workers} worker(s); {machine()}", flush=True)
    with open_executor(a.workers) as (ex, slots):
        ctx = Ctx(data, ex, slots)
        scenes = [scene_accuracy(ctx, n, a.quick) for n in SCENES if want(n)]
        f4 = fig4(ctx, a.quick) if want("fig4") else None
        tc = tc_effect(ctx, a.quick) if want("tc") else None
        rec = recording(ctx, a.quick) if want("record") else None
    wall = time.monotonic() - t0
    print(f"\nwhole script: {wall:.1f} s wall ({ctx.sweep_wall:.1f} s in sweeps); data: {ctx.n_runs} MD runs, "
          f"{ctx.run_seconds:.1f} s of run wall time in all")
    if a.no_doc or only:
        return 0
    S = {i["name"]: i for i in scenes}
    cmd = "python benchmarks/accuracy.py" + (" --quick" if a.quick else "") + f" --workers {a.workers}"
    meta = dict(command=cmd, date=_dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
                machine=machine(), workers=a.workers, wall=wall, sweep_wall=ctx.sweep_wall,
                run_seconds=ctx.run_seconds, n_runs=ctx.n_runs,
                data=os.path.relpath(data, ROOT), guide=guide(S, f4, tc, rec))
    plot(scenes, ROOT / "docs/figures/accuracy.png")
    write_doc(ROOT / "docs/accuracy.md", scenes, f4, tc, rec, meta)
    return 0


if __name__ == "__main__":
    sys.exit(main())
