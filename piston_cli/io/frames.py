"""The particle snapshots of a run, one frame at a time (for the movie and the export).

A frame is the disk positions (and velocities, with record.snapshot_velocities) at its time t_k,
in sigma, box corner at the origin: 0 <= x <= Lx, 0 <= y <= Ly. The piston's position and
velocity at t_k come from the observables' samples: exact when t_k is a sample time (always for
snapshots_per_decade dividing per_decade, docs/configuration.md), else linearly interpolated.
Frames are read from the file one by one, so a run of 10^6 disks needs one frame in memory.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from piston_cli.errors import GranpistonError
from piston_cli.io.h5md import RunData, read_run

_PARTICLES = "particles/disks"


@dataclass(frozen=True)
class Frame:
    index: int
    time: float
    position: np.ndarray  # [N][2], sigma
    velocity: np.ndarray | None  # [N][2] or None
    piston_x: float
    piston_v: float


class Snapshots:
    """The frames of RUN.h5 (a context manager: the file stays open while frames are read)."""

    def __init__(self, path) -> None:
        self.path = Path(path)
        run: RunData = read_run(self.path, particles=False)
        n = 0 if run.snapshot_time is None else len(run.snapshot_time)
        if n == 0:
            what = "an ODE run has no particles" if run.attrs.get("model") == "ode" else "no particle snapshots"
            raise GranpistonError(
                f"{self.path}: {what}; record MD snapshots with [record] snapshots = [...] or "
                "snapshots_per_decade = N (docs/configuration.md)")
        cfg = tomllib.loads(run.config_toml) if run.config_toml else {}
        self.run = run
        self.n_frames = n
        self.times = np.asarray(run.snapshot_time, dtype=np.float64)
        self.species = np.asarray(run.species, dtype=np.int32)
        self.box = run.box or (float(cfg["Lx"]), float(cfg["Ly"]))
        self.sigma = float(cfg.get("sigma", 1.0))
        t = run.time
        x, v = run.obs.get("piston/position"), run.obs.get("piston/velocity")
        self.piston_x = np.interp(self.times, t, x) if x is not None and len(t) else np.full(n, np.nan)
        self.piston_v = np.interp(self.times, t, v) if v is not None and len(t) else np.full(n, np.nan)
        self._file: h5py.File | None = None

    @property
    def has_velocities(self) -> bool:
        return self._open().get(_PARTICLES + "/velocity/value") is not None

    def _open(self) -> h5py.File:
        if self._file is None:
            self._file = h5py.File(self.path, "r")
        return self._file

    def frame(self, k: int) -> Frame:
        f = self._open()
        pos = f[_PARTICLES + "/position/value"][k]
        vel_ds = f.get(_PARTICLES + "/velocity/value")
        vel = vel_ds[k] if vel_ds is not None else None
        return Frame(k, float(self.times[k]), pos, vel, float(self.piston_x[k]), float(self.piston_v[k]))

    def __iter__(self):
        for k in range(self.n_frames):
            yield self.frame(k)

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> "Snapshots":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
