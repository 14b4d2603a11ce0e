"""The hydrodynamic profiles of runs (``record.profiles``): reading them, their ensemble mean per
parameter point of a sweep (written as a run file that ``granpiston plot --profiles`` reads),
and the measures of how far a chamber is from homogeneous.

Definitions of the recorded fields: piston_cli/md/profiles.py. Ensemble means are taken at each
time of the common sample grid over the runs that reached it: the density as a plain mean, the
temperature and the flow velocity weighted by the number of disks in the bin (the ensemble's
kinetic temperature of the bin, not a mean of ratios). The bins are in each chamber's own
coordinate xi, so runs whose piston sits at different X are averaged bin by bin.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from piston_cli.errors import GranpistonError
from piston_cli.md import profiles as P


@dataclass
class Profiles:
    """The profiles of one run file (or of an ensemble mean, ``runs`` > 1)."""

    path: Path
    cfg: object  # RunConfig
    time: np.ndarray
    X: np.ndarray
    T: dict  # side -> recorded chamber temperature [n]
    density: dict  # side -> [n, B]
    temperature: dict
    velocity: dict
    runs: np.ndarray | None = None  # per sample, runs in the ensemble mean
    attrs: dict = field(default_factory=dict)

    @property
    def bins(self) -> int:
        return self.density["left"].shape[1]

    def x_edges(self, side: str, X) -> np.ndarray:
        """Absolute bin edges [..., B + 1] of a chamber for piston positions X."""
        s = P.SIDES.index(side)
        lo, hi = P.accessible(s, np.asarray(X, float), self.cfg.Lx, self.cfg.sigma)
        xi = P.edges(self.bins)
        return np.asarray(lo)[..., None] + xi * np.asarray(hi - lo)[..., None]

    def counts(self, side: str) -> np.ndarray:
        return P.counts(self.density[side], self.X, self.cfg, P.SIDES.index(side))


def read_profiles(path) -> Profiles:
    """The profiles of a run file; a GranpistonError if it has none."""
    from piston_cli.config import from_dict
    from piston_cli.io.h5md import read_run

    d = read_run(path, particles=False)
    if "profiles/left/density" not in d.obs:
        raise GranpistonError(f"{path}: holds no profiles (run the MD with [record] profiles = B)")
    cfg = from_dict(tomllib.loads(d.config_toml))
    get = lambda q: {s: d.obs[f"profiles/{s}/{q}"] for s in P.SIDES}
    return Profiles(path=Path(path), cfg=cfg, time=d.time, X=d.obs["piston/position"],
                    T={s: d.obs[f"{s}/temperature"] for s in P.SIDES}, density=get("density"),
                    temperature=get("temperature"), velocity=get("velocity"),
                    runs=d.obs.get("ensemble/runs"), attrs=d.attrs)


def ensemble_mean(runs: list[Profiles], grid) -> dict[str, np.ndarray]:
    """The ensemble mean of runs of one configuration (but the seed) at the times ``grid``
    reached by at least one run: {observable path: [n, ...]} with "time" and "ensemble/runs"."""
    grid = np.asarray(grid, float)
    B = runs[0].bins
    n = len(grid)
    have = np.zeros(n)
    sums = {k: np.zeros(n) for k in ("X", "left", "right")}
    dens = {s: np.zeros((n, B)) for s in P.SIDES}
    nb = {s: np.zeros((n, B)) for s in P.SIDES}
    nT = {s: np.zeros((n, B)) for s in P.SIDES}
    nu = {s: np.zeros((n, B)) for s in P.SIDES}
    for r in runs:
        if r.bins != B:
            raise GranpistonError(f"{r.path}: {r.bins} bins, the other runs {B}")
        idx = np.searchsorted(grid, r.time)
        ok = (idx < n) & (grid[np.minimum(idx, n - 1)] == r.time)  # a stop's extra sample is off the grid
        i = idx[ok]
        have[i] += 1
        sums["X"][i] += r.X[ok]
        for s in P.SIDES:
            sums[s][i] += r.T[s][ok]
            c = r.counts(s)[ok]
            dens[s][i] += r.density[s][ok]
            nb[s][i] += c
            nT[s][i] += c * np.nan_to_num(r.temperature[s][ok])
            nu[s][i] += c * np.nan_to_num(r.velocity[s][ok])
    keep = have > 0
    h = have[keep]
    out = {"time": grid[keep], "ensemble/runs": have[keep].astype(np.int64),
           "piston/position": sums["X"][keep] / h}
    with np.errstate(invalid="ignore", divide="ignore"):
        for s in P.SIDES:
            out[f"{s}/temperature"] = sums[s][keep] / h
            out[f"profiles/{s}/density"] = dens[s][keep] / h[:, None]
            out[f"profiles/{s}/temperature"] = nT[s][keep] / nb[s][keep]
            out[f"profiles/{s}/velocity"] = nu[s][keep] / nb[s][keep]
    return out


#: what an ensemble-mean file holds (below /observables); the profiles are added per B
MEAN_OBSERVABLES = {"piston/position": np.float64, "left/temperature": np.float64,
                    "right/temperature": np.float64, "ensemble/runs": np.int64}


def write_mean(path, mean: dict, cfg, files: list[str]) -> Path:
    """An ensemble mean as a granpiston H5MD run file (the layout of a run's profiles)."""
    from piston_cli import __version__
    from piston_cli.config import to_toml
    from piston_cli.io.h5md import H5MDWriter

    B = mean["profiles/left/density"].shape[1]
    spec = {**MEAN_OBSERVABLES, **P.observables(B)}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.exists():
        path.unlink()
    with H5MDWriter(path, observables=spec, config_toml=to_toml(cfg), seed=cfg.seed,
                    version=__version__, fixed=P.fixed_datasets(B),
                    expected_samples=len(mean["time"])) as w:
        w.append(mean["time"], {k: mean[k] for k in spec})
        w.set_attrs(model="md", ensemble_runs=len(files), ensemble_files=np.array(files),
                    ensemble_note="mean over the runs at each sample time: density plain, temperature "
                                  "and velocity weighted by the disks in the bin; config is the first run's")
        w.close("completed", "ensemble_mean")
    return path


# ---------------------------------------------------------------- homogeneity measures
def compressed_side(X, Lx) -> np.ndarray:
    """Per sample, the chamber (0 left, 1 right) that is the shorter one."""
    return (np.asarray(X) > 0.5 * Lx).astype(int)


def contrasts(p: Profiles, side: str) -> dict[str, np.ndarray]:
    """Per sample of a chamber: the density ratio max/min over its bins, and the temperature of
    the bin at the piston face over that of the bin at the far wall."""
    d, T = p.density[side], p.temperature[side]
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.max(d, axis=1) / np.min(d, axis=1)
        face, wall = (T[:, -1], T[:, 0]) if side == "left" else (T[:, 0], T[:, -1])
        return {"density_ratio": ratio, "T_face_over_wall": face / wall,
                "n_face_over_mean": (d[:, -1] if side == "left" else d[:, 0]) / np.mean(d, axis=1)}
