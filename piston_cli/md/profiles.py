"""Hydrodynamic profiles: number density, temperature and mean x-velocity in bins along x of
each chamber, on the observables' sample grid (``record.profiles = B``, MD only).

Bins. Chamber i is cut into B bins of equal width along the accessible length of its centres
(docs/theory.md P1): [sigma/2, X - sigma/2] on the left, [X + sigma/2, Lx - sigma/2] on the
right, so that a homogeneous gas bins to a flat density (bins over [0, X] would lose half a
diameter at each end). The bins move with the piston: the file stores their edges in the
chamber's own coordinate xi in [0, 1] (``observables/profiles/<side>/edges``), with
x = sigma/2 + xi (X - sigma) on the left and x = X + sigma/2 + xi (Lx - X - sigma) on the right,
X the piston position of the same sample.

Per bin b with N_b disks (k_B = 1, units of docs/theory.md):

- ``density``: n_b = N_b / (w Ly), the number of centres per unit area of the bin's strip
  (w = l_i / B, l_i the accessible length); sum_b n_b w Ly = N_i.
- ``velocity``: u_b = <v_x>, the mean x-velocity: the flow of a description along x only (the
  walls at y = 0 and Ly leave such a description no y-flow, so none is subtracted below).
- ``temperature``: T_b = <m ((v_x - u_b)^2 + v_y^2)> / 2, the kinetic temperature in the frame
  of the bin's flow. The chamber temperature of P2 includes the flow's energy, so
  T_i = (1/N_i) sum_b N_b (T_b + m u_b^2 / 2) (:func:`chamber_temperature`).

An empty bin has density 0 and NaN temperature and velocity. A sample costs O(N): two passes
of a small jitted kernel over the disks (numpy's bincounts cost ~20 calls per sample, more than
the binning itself at the paper's N = 200); with profiles off nothing here runs.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

SIDES = ("left", "right")
FIELDS = ("density", "temperature", "velocity")
#: the file's coordinate of the bin edges (attribute ``coordinate`` of each edges dataset)
COORDINATE = {
    "left": "xi = (x - sigma/2) / (X - sigma): 0 at the wall x = 0, 1 at the piston",
    "right": "xi = (x - X - sigma/2) / (Lx - X - sigma): 0 at the piston, 1 at the wall x = Lx",
}


def names(side: str) -> list[str]:
    return [f"profiles/{side}/{f}" for f in FIELDS]


def observables(bins: int) -> dict:
    """The profile observables (H5MD paths below /observables) with their row dtype [bins]."""
    return {n: (np.float64, (bins,)) for side in SIDES for n in names(side)}


def edges(bins: int) -> np.ndarray:
    """Bin edges in the chamber's coordinate xi (both chambers), float64 [bins + 1]."""
    return np.linspace(0.0, 1.0, bins + 1)


def fixed_datasets(bins: int) -> dict:
    """The time-independent datasets beside the profiles: path -> (data, attributes)."""
    return {f"profiles/{side}/edges": (edges(bins), {"coordinate": COORDINATE[side]})
            for side in SIDES}


def accessible(side: int, X: float, Lx: float, sigma: float) -> tuple[float, float]:
    """The interval [lo, hi] of x that the centres of chamber ``side`` (0 left, 1 right) reach."""
    h = 0.5 * sigma
    return (h, X - h) if side == 0 else (X + h, Lx - h)


@njit(cache=True, error_model="numpy")
def _bin_kernel(x, vx, vy, side, lo, scale, m, count, u, T):
    """Counts, mean x-velocity and temperature [sides, bins] of disks in chambers ``side``
    whose centres start at lo[s], bins of 1 / scale[s]: two passes over the disks (the mean
    first, then the spread about it). Empty bins get NaN."""
    sides, bins = count.shape
    count[:] = 0.0
    u[:] = 0.0
    T[:] = 0.0
    k = np.empty(x.shape[0], np.int64)
    for i in range(x.shape[0]):
        s = side[i]
        b = int(math.floor((x[i] - lo[s]) * scale[s]))
        b = min(max(b, 0), bins - 1)  # a centre on the far edge (or round-off past it)
        k[i] = b
        count[s, b] += 1.0
        u[s, b] += vx[i]
    for s in range(sides):
        for b in range(bins):
            u[s, b] = u[s, b] / count[s, b] if count[s, b] > 0.0 else math.nan
    for i in range(x.shape[0]):
        du = vx[i] - u[side[i], k[i]]
        T[side[i], k[i]] += du * du + vy[i] * vy[i]
    for s in range(sides):
        for b in range(bins):
            T[s, b] = 0.5 * m * T[s, b] / count[s, b] if count[s, b] > 0.0 else math.nan


def _bin(x, vx, vy, side, lo, length, bins: int, m: float, Ly: float):
    """The profiles [sides, bins] of disks in chambers ``side`` (0, 1, ...) whose centres span
    [lo[s], lo[s] + length[s]]: density, temperature and mean x-velocity (module docstring)."""
    lo = np.ascontiguousarray(lo, np.float64)
    scale = bins / np.maximum(np.asarray(length, np.float64), 1e-300)
    count, u, T = (np.empty((len(lo), bins)) for _ in range(3))
    _bin_kernel(np.ascontiguousarray(x, np.float64), np.ascontiguousarray(vx, np.float64),
                np.ascontiguousarray(vy, np.float64), np.ascontiguousarray(side, np.int64), lo,
                scale, float(m), count, u, T)
    return count * (scale / Ly)[:, None], T, u


def bin_chamber(x, vx, vy, lo: float, hi: float, bins: int, m: float, Ly: float):
    """Density, temperature and mean x-velocity [bins] of the disks at x (velocities vx, vy) of
    one chamber whose centres span [lo, hi]; see the module docstring for the definitions."""
    side = np.zeros(len(x), np.int64)
    d, T, u = _bin(x, vx, vy, side, np.array([lo]), np.array([hi - lo]), bins, m, Ly)
    return d[0], T[0], u[0]


def bin_state(x, vx, vy, side, X: float, cfg, bins: int) -> dict[str, np.ndarray]:
    """The profiles of both chambers of one state: {observable path: [bins]}."""
    lo, hi = np.array([accessible(s, X, cfg.Lx, cfg.sigma) for s in (0, 1)]).T
    fields = _bin(x, vx, vy, np.asarray(side, np.int64), lo, hi - lo, bins, cfg.m, cfg.Ly)
    return {f"profiles/{name}/{f}": v[s] for s, name in enumerate(SIDES) for f, v in zip(FIELDS, fields)}


def counts(density, X, cfg, side: int) -> np.ndarray:
    """Disks per bin, N_b = n_b w Ly, from recorded densities [..., bins] and piston positions."""
    density = np.asarray(density, float)
    bins = density.shape[-1]
    lo, hi = accessible(side, np.asarray(X, float), cfg.Lx, cfg.sigma)
    w = (hi - lo) / bins
    return density * (np.asarray(w)[..., None] * cfg.Ly)


def chamber_temperature(density, temperature, velocity, X, cfg, side: int):
    """T_i = (1/N_i) sum_b N_b (T_b + m u_b^2 / 2): the chamber temperature of docs/theory.md P2
    from its profiles (equal to the recorded left/right temperature to round-off)."""
    n = counts(density, X, cfg, side)
    e = np.where(n > 0, np.nan_to_num(temperature) + 0.5 * cfg.m * np.nan_to_num(velocity) ** 2, 0.0)
    return np.sum(n * e, axis=-1) / np.sum(n, axis=-1)


class ProfileRecorder:
    """The fast engine's profiles (engine.py): the stops they need, and their rows until the
    samples they belong to are written.

    The event loop returns at the snapshot times only (ST_SNAPSHOT); with profiles on it gets
    the union of the snapshot and sample times as ``stops``, so it returns at every sample
    time too, just before the sample there (no event between): the engine bins the state then
    (:meth:`record`). ``is_frame[k]`` says whether stop k is also a snapshot. The rows wait in
    a queue until the engine drains the samples at those times (:meth:`take`)."""

    def __init__(self, cfg, times, snaps):
        self.cfg = cfg
        self.bins = int(cfg.record.profiles)
        times = np.asarray(times, np.float64)
        snaps = np.asarray(snaps, np.float64)
        self.stops = np.ascontiguousarray(np.union1d(times, snaps))
        self.is_frame = np.isin(self.stops, snaps)
        self._frames_before = np.concatenate([[0], np.cumsum(self.is_frame)])
        self.is_sample = np.isin(self.stops, times)
        self._times: list[float] = []
        self._rows: list[dict] = []
        self._side = None

    def frames(self, n_stops: int) -> int:
        """Snapshot frames among the first ``n_stops`` stops."""
        return int(self._frames_before[n_stops])

    def record(self, eng, t: float) -> None:
        """The profiles of the engine's state at time t (no event between the last one and t)."""
        if self._side is None:
            from piston_cli.md.state import species

            self._side = species(self.cfg)  # writer order, as eng.positions
        pos, vel = eng.positions(t)
        X = float(eng.piston(t)[0])
        self._times.append(float(t))
        self._rows.append(bin_state(pos[:, 0], vel[:, 0], vel[:, 1], self._side, X, self.cfg, self.bins))

    def take(self, times) -> dict[str, np.ndarray]:
        """The rows of the samples at ``times`` (the next ones in the queue), removed from it."""
        n = len(times)
        if n > len(self._rows) or not np.array_equal(np.asarray(self._times[:n]), np.asarray(times)):
            raise AssertionError("profiles: the queued profile times differ from the sample times")
        rows, self._rows, self._times = self._rows[:n], self._rows[n:], self._times[n:]
        return {k: np.stack([r[k] for r in rows]) for k in observables(self.bins)}
