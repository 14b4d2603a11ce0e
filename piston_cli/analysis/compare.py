"""Deviations between runs (MD vs ODE of one scene, closures, seeds): pure functions.

All metrics are taken on a common log-spaced time grid over the time range every run covers
(t > 0), with linear interpolation of the recorded samples: the dynamics is self-similar in
ln t, so a log grid weighs each decade equally. Positions in sigma; temperatures as relative
differences T_b / T_a - 1 (they fall by many decades). Collapse by the same rule for every
run (:mod:`piston_cli.analysis.collapse`).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass

import numpy as np

from piston_cli.analysis.collapse import first_collapse

N_GRID = 400


@dataclass(frozen=True)
class RunInfo:
    name: str
    model: str
    closure: str | None
    status: str
    t_last: float
    collapse_side: str | None
    collapse_time: float | None
    Gamma_fit: float | None
    Gamma_theory: float | None


@dataclass(frozen=True)
class Deviation:
    name: str
    t_from: float
    t_to: float
    x_max: float  # max |x_b - x_a| (sigma)
    x_rms: float  # RMS of x_b - x_a
    T1_rel_max: float | None
    T1_rel_rms: float | None
    T2_rel_max: float | None
    T2_rel_rms: float | None
    same_collapse_side: bool | None
    collapse_time_ratio: float | None  # t_c(b) / t_c(a)
    scene_differs: tuple[str, ...] = ()  # scene parameters that differ from the reference's


def common_grid(runs, n=N_GRID):
    lo = max(float(np.min(r.time[r.time > 0])) for r in runs)
    hi = min(float(r.time[-1]) for r in runs)
    if not hi > lo:
        raise ValueError("the runs share no common time range")
    return np.geomspace(lo, hi, n)


def _interp(r, key, g):
    return np.interp(g, r.time, r.obs[key])


def _scene(r):
    return tomllib.loads(r.config_toml)


def _rel(a, b):
    ok = (np.abs(a) > 0) & np.isfinite(a) & np.isfinite(b)
    if not ok.any():
        return None, None
    d = b[ok] / a[ok] - 1.0
    return float(np.max(np.abs(d))), float(np.sqrt(np.mean(d * d)))


def run_info(r, name: str, eta_collapse=0.5, wall_distance=None) -> RunInfo:
    from piston_cli import theory as th

    c = _scene(r)
    col = first_collapse(r.time, r.obs["piston/position"], c["Lx"], c["N1"], c["N2"], c["Ly"],
                         c.get("sigma", 1.0), eta_collapse, wall_distance)
    Gamma_fit = Gamma_th = None
    M = math.inf if c["M"] == "inf" else c["M"]
    if c["N1"] == c["N2"] and c["N1"] > 0 and c["alpha"] < 1 and math.isfinite(M) and c["T1"] == c["T2"]:
        g = th.gamma_i(c["N1"], c["alpha"], c["Ly"], c.get("sigma", 1.0), c.get("m", 1.0))
        Gamma_th = th.Gamma(M, g, c["N1"])
        if Gamma_th < th.complex_pair_threshold():
            from piston_cli.analysis.oscillations import fit_run

            t0 = th.t0(c["Lx"], g, c["T1"])
            fit, *_ = fit_run(r.time, r.obs["piston/position"], c["Lx"], t0, noisy=r.attrs.get("model") == "md")
            Gamma_fit = None if fit is None else fit.Gamma
    return RunInfo(
        name=name, model=str(r.attrs.get("model", "?")), closure=(c.get("ode", {}).get("closure") if c.get("model") == "ode" else None),
        status=str(r.attrs.get("status", "?")), t_last=float(r.time[-1]),
        collapse_side=col.side, collapse_time=col.time, Gamma_fit=Gamma_fit, Gamma_theory=Gamma_th,
    )


#: the parameters of a scene (a model's or a seed's choice is not a different scene), and those
#: of its initial state, which an ODE started from a run (--from/--at) takes from that run
SCENE_KEYS = ("N1", "N2", "alpha", "M", "Lx", "Ly", "sigma", "m", "P2")
START_KEYS = ("T1", "T2", "x0", "v0")


def scene_difference(a, b) -> tuple[str, ...]:
    """The scene parameters in which runs a and b differ: a comparison across different scenes
    measures the scenes' difference, not the models'. (The initial state counts unless one run
    started from a recorded run's state.)"""
    ca, cb = _scene(a), _scene(b)
    handoff = any("from_run" in r.attrs for r in (a, b))
    keys = SCENE_KEYS if handoff else SCENE_KEYS + START_KEYS
    return tuple(k for k in keys if ca.get(k) != cb.get(k))


def deviation(a, b, name: str, info_a: RunInfo, info_b: RunInfo, grid=None) -> Deviation:
    g = common_grid([a, b]) if grid is None else grid
    dx = _interp(b, "piston/position", g) - _interp(a, "piston/position", g)
    t1 = _rel(_interp(a, "left/temperature", g), _interp(b, "left/temperature", g))
    t2 = _rel(_interp(a, "right/temperature", g), _interp(b, "right/temperature", g))
    same = None
    ratio = None
    if info_a.collapse_side is not None or info_b.collapse_side is not None:
        same = info_a.collapse_side == info_b.collapse_side
        if same and info_a.collapse_time and info_b.collapse_time:
            ratio = info_b.collapse_time / info_a.collapse_time
    return Deviation(name=name, t_from=float(g[0]), t_to=float(g[-1]), x_max=float(np.max(np.abs(dx))),
                     x_rms=float(np.sqrt(np.mean(dx * dx))), T1_rel_max=t1[0], T1_rel_rms=t1[1],
                     T2_rel_max=t2[0], T2_rel_rms=t2[1], same_collapse_side=same, collapse_time_ratio=ratio,
                     scene_differs=scene_difference(a, b))


def compare_runs(runs, names, eta_collapse=0.5, wall_distance=None) -> dict:
    """Infos of every run and deviations of runs[1:] from runs[0] (JSON-ready dict)."""
    infos = [run_info(r, n, eta_collapse, wall_distance) for r, n in zip(runs, names)]
    devs = [deviation(runs[0], r, n, infos[0], inf) for r, n, inf in zip(runs[1:], names[1:], infos[1:])]
    return {"reference": names[0], "runs": [asdict(i) for i in infos], "deviations": [asdict(d) for d in devs]}


def _f(v, fmt="{:.4g}"):
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return fmt.format(v)


def format_table(result: dict) -> str:
    lines = ["runs:"]
    hdr = f"  {'run':<28} {'model':<11} {'status':<11} {'t_last':>10} {'collapse':>8} {'t_collapse':>11} {'Gamma fit':>10} {'Gamma th.':>10}"
    lines.append(hdr)
    for i in result["runs"]:
        model = i["model"] + (f"/{i['closure']}" if i["closure"] else "")
        lines.append(
            f"  {i['name'][-28:]:<28} {model:<11} {i['status']:<11} {_f(i['t_last']):>10} {_f(i['collapse_side'], '{}'):>8} "
            f"{_f(i['collapse_time']):>11} {_f(i['Gamma_fit']):>10} {_f(i['Gamma_theory']):>10}"
        )
    if result["deviations"]:
        lines.append(f"deviations from {result['reference']} (common range, log grid):")
        lines.append(f"  {'run':<28} {'t range':>21} {'max|dX|':>9} {'rms dX':>9} {'T1 rel rms':>10} {'T2 rel rms':>10} {'same side':>9} {'tc ratio':>9}")
        for d in result["deviations"]:
            rng = f"{d['t_from']:.3g}-{d['t_to']:.3g}"
            lines.append(
                f"  {d['name'][-28:]:<28} {rng:>21} {_f(d['x_max']):>9} {_f(d['x_rms']):>9} {_f(d['T1_rel_rms']):>10} "
                f"{_f(d['T2_rel_rms']):>10} {_f(d['same_collapse_side']):>9} {_f(d['collapse_time_ratio']):>9}"
            )
        for d in result["deviations"]:
            if d["scene_differs"]:
                lines.append(f"note: {d['name']} is another scene than {result['reference']} "
                             f"({', '.join(d['scene_differs'])} differ)")
    return "\n".join(lines)
