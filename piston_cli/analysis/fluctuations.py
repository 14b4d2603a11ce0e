"""Collapse statistics and the piston temperature of ensembles (sweep directories): MD against a
stochastic model, with the deterministic ODE as a reference (docs/reproduction.md, "Thermal
fluctuations"; the figure is piston_cli/figures/fluctuations.py).

Per ensemble (the completed runs of one sweep directory, one parameter point):

- the collapse time of every run: the first time a chamber is shorter than the scene's
  ``stop.wall_distance`` (the criterion the runs stop on; fig2b: 3 sigma), or, for a scene
  without one, reaches the area fraction 0.5 (analysis/collapse.py); its median and quartiles
  over the runs that collapse (analysis.collapse.quartiles);
- P(left), the fraction of the collapsed runs that collapsed on the left, with its 95 % Wilson
  score interval (analysis.collapse.wilson_interval, the one `stats` uses; a test checks it
  against scipy.stats.binomtest);
- the piston temperature M <V^2> / <T_gas>(t), T_gas = (N1 T1 + N2 T2) / (N1 + N2), both means
  over the runs still going at t (their sample at or before t): the ratio of the piston's
  kinetic temperature to the gas's (docs/theory.md section 7; 1 at equilibrium).

The ODE reference: the scene with model = "ode" started from the thermal kick v0 = sqrt(T_gas/M)
(the symmetric scene does not move from v0 = 0), collapse time by the same criterion, for each
closure. Units: k_B = 1, lengths in sigma, times in sigma sqrt(m / k_B T0).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from piston_cli.errors import OutputError

TIMES = (1e2, 1e3, 1e4)  # the times the piston temperature is reported at
#: the grid of the piston-temperature curve, and the fewest runs still going for a point of it
GRID = np.logspace(0.0, 6.0, 121)
MIN_RUNS = 10


@dataclass(frozen=True)
class Ensemble:
    """The statistics of one sweep directory's completed runs."""

    dir: str
    model: str
    runs: int  # completed runs
    collapse_times: np.ndarray  # of the runs that collapsed
    sides: tuple[str, ...]  # their sides ("left" | "right"), in the same order
    grid: np.ndarray  # times of the piston-temperature curve
    piston_temperature: np.ndarray  # M <V^2> / <T_gas> on grid (nan where < MIN_RUNS runs go on)
    going: np.ndarray  # runs still going at each grid time
    config_toml: str  # the first run's configuration (its seed aside, the ensemble's)

    @property
    def left(self) -> int:
        return sum(1 for s in self.sides if s == "left")

    @property
    def collapsed(self) -> int:
        return len(self.sides)


def criterion(cfg) -> dict:
    """The collapse criterion of a scene: its stop distance from a wall, else the area fraction 0.5."""
    if cfg.stop.wall_distance is not None:
        return dict(wall_distance=float(cfg.stop.wall_distance))
    return dict(eta_collapse=0.5)


def load(sweep_dir: str | Path, grid: np.ndarray = GRID) -> Ensemble:
    """Read the completed runs of ``sweep_dir`` (its index.json) into an :class:`Ensemble`."""
    from piston_cli.analysis.collapse import first_collapse
    from piston_cli.config import from_dict
    from piston_cli.io.h5md import read_run
    from piston_cli.io.sweep_index import read_index

    d = Path(sweep_dir)
    if not d.is_dir():
        raise OutputError(f"{d}: no such sweep directory")
    doc = read_index(d)
    entries = [e for e in doc.get("runs", []) if e.get("status") == "completed"]
    if not entries:
        raise OutputError(f"{d}: no completed runs")
    points = {repr(sorted(e.get("params", {}).items())) for e in entries}
    if len(points) > 1:
        raise OutputError(f"{d}: a sweep of {len(points)} parameter points; give a sweep of one point")
    grid = np.asarray(grid, float)
    num, den, going = np.zeros_like(grid), np.zeros_like(grid), np.zeros(grid.shape, int)
    times, sides = [], []
    first_toml, model = "", ""
    for e in entries:
        run = read_run(d / e["file"], particles=False)
        cfg = from_dict(tomllib.loads(run.config_toml))
        if not first_toml:
            first_toml, model, crit = run.config_toml, cfg.model, criterion(cfg)
        t, x, v = run.time, run.obs["piston/position"], run.obs["piston/velocity"]
        c = first_collapse(t, x, cfg.Lx, cfg.N1, cfg.N2, cfg.Ly, cfg.sigma, **crit)
        if c.side is not None:
            times.append(c.time)
            sides.append(c.side)
        Tg = (cfg.N1 * run.obs["left/temperature"] + cfg.N2 * run.obs["right/temperature"]) / (cfg.N1 + cfg.N2)
        on = grid <= t[-1]
        i = np.searchsorted(t, grid[on], side="right") - 1
        num[on] += cfg.M * v[i] ** 2
        den[on] += Tg[i]
        going[on] += 1
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(going >= MIN_RUNS, num / den, np.nan)
    return Ensemble(str(d), model, len(entries), np.array(times, float), tuple(sides), grid, ratio, going,
                    first_toml)


def at(ens: Ensemble, t: float) -> float | None:
    """The piston temperature at time t (the grid point at or before t), None without enough runs."""
    i = int(np.searchsorted(ens.grid, t * (1 + 1e-12), side="right") - 1)
    if i < 0 or not np.isfinite(ens.piston_temperature[i]):
        return None
    return float(ens.piston_temperature[i])


def summary(ens: Ensemble, times: Sequence[float] = TIMES) -> dict:
    """The numbers of the figure for one ensemble."""
    from piston_cli.analysis.collapse import quartiles, wilson_interval

    lo, hi = wilson_interval(ens.left, ens.collapsed)
    return dict(
        dir=ens.dir, model=ens.model, runs=ens.runs, collapsed=ens.collapsed, left=ens.left,
        P_left=(ens.left / ens.collapsed) if ens.collapsed else None, P_left_ci95=[lo, hi],
        collapse_time=quartiles(ens.collapse_times.tolist()),
        piston_temperature={f"{t:g}": at(ens, t) for t in times},
    )


def ode_collapse_time(config_toml: str, closure: str) -> float | None:
    """The collapse time of the ODE of the ensemble's scene from the thermal kick v0 = sqrt(T_gas/M)."""
    from piston_cli import ode
    from piston_cli.analysis.collapse import first_collapse
    from piston_cli.config import from_dict
    from piston_cli.md.sink import MemoryWriter
    from piston_cli.sampling import sample_times

    cfg = from_dict(tomllib.loads(config_toml))
    T = (cfg.N1 * cfg.T1 + cfg.N2 * cfg.T2) / (cfg.N1 + cfg.N2)
    cfg = cfg.replace(model="ode", seed=0, v0=math.sqrt(T / cfg.M), ode=dataclasses.replace(cfg.ode, closure=closure))
    w = MemoryWriter()
    res = ode.run_ode(cfg, sample_times(cfg.record, cfg.t_end), w)
    c = first_collapse(w.time, w["piston/position"], cfg.Lx, cfg.N1, cfg.N2, cfg.Ly, cfg.sigma, **criterion(cfg))
    if c.time is None and res.stop_reason == "wall_distance":  # the ODE stops at the event itself,
        return float(res.t_final)  # between two samples, and does not sample it
    return c.time


def compare(dirs: Sequence[str | Path]) -> tuple[list[Ensemble], dict]:
    """The ensembles of ``dirs`` (the first is the reference, e.g. the MD) and the numbers."""
    ens = [load(d) for d in dirs]
    odes = {c: ode_collapse_time(ens[0].config_toml, c) for c in ("ideal", "enskog")}
    return ens, dict(ensembles=[summary(e) for e in ens], ode_collapse_time=odes,
                     criterion=criterion(_cfg(ens[0])))


def _cfg(ens: Ensemble):
    from piston_cli.config import from_dict

    return from_dict(tomllib.loads(ens.config_toml))


def format_table(d: dict) -> str:
    def g(v):
        return "-" if v is None else f"{v:.3g}"

    crit = d["criterion"]
    what = (f"a chamber shorter than {crit['wall_distance']:g} sigma" if "wall_distance" in crit
            else f"a chamber at area fraction {crit['eta_collapse']:g}")
    lines = [f"collapse: {what}",
             "model     runs  collapsed  P(left) [95% Wilson]   collapse t median [q1, q3]    "
             "M<V^2>/T_gas at " + ", ".join(d["ensembles"][0]["piston_temperature"])]
    for e in d["ensembles"]:
        q = e["collapse_time"]
        lo, hi = e["P_left_ci95"]
        lines.append(f"{e['model']:9s} {e['runs']:4d}  {e['collapsed']:9d}  {g(e['P_left'])} [{g(lo)}, {g(hi)}]"
                     f"      {g(q['median'])} [{g(q['q1'])}, {g(q['q3'])}]"
                     f"       " + " / ".join(g(v) for v in e["piston_temperature"].values()))
    lines.append("ODE from the thermal kick v0 = sqrt(T/M): collapse at t = "
                 + ", ".join(f"{g(v)} ({c})" for c, v in d["ode_collapse_time"].items()))
    return "\n".join(lines)
