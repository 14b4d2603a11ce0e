"""MD state arrays and the initial placement (docs/theory.md section P1).

The state of the event-driven engine is a handful of flat numpy arrays (disk positions,
velocities, side, time of the last collision) plus the piston (X, V). :func:`initial_state`
builds it from a :class:`~piston_cli.config.RunConfig`, reproducibly from ``cfg.seed``:

* Positions: uniform and non-overlapping in each chamber, centres in
  [x_lo + sigma/2, x_hi - sigma/2] x [sigma/2, Ly - sigma/2]. Up to an area fraction of
  ``RSA_MAX_ETA`` by random sequential addition (exactly uniform among non-overlapping
  configurations built one disk at a time); above it (RSA jams near 0.547) on a randomly filled,
  randomly jittered hexagonal lattice, which works up to ``config.MAX_INITIAL_AREA_FRACTION``
  (0.75) and beyond; the lattice spacing is the largest one that holds the disks, and the jitter
  of each disk is bounded by half the spare spacing, so no two disks overlap.
* Velocities: Maxwellian (normal components), the chamber's centre-of-mass velocity removed
  (N_i >= 2; decision: the gas starts without bulk flow, so the piston sees no systematic push
  from the draw), then rescaled so that the chamber's kinetic energy is exactly N_i T_i (k_B = 1,
  2 degrees of freedom per disk), to round-off.

Units: lengths in sigma, masses in m, k_B = 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from piston_cli.config import RunConfig
from piston_cli.errors import ConfigError

#: random sequential addition up to this area fraction (of the centres' accessible region)
RSA_MAX_ETA = 0.40
#: candidates drawn per RSA batch (per disk still to place, at least this many)
_RSA_BATCH = 4096
#: give up RSA after this many candidates per disk and fall back to the lattice
_RSA_MAX_TRIES_PER_DISK = 2000


@dataclass
class MdState:
    """Disks and piston at one instant (absolute time ``t``)."""

    t: float
    x: np.ndarray  # float64 [N]
    y: np.ndarray  # float64 [N]
    vx: np.ndarray  # float64 [N]
    vy: np.ndarray  # float64 [N]
    side: np.ndarray  # int64 [N]: 0 left chamber, 1 right chamber
    t_last: np.ndarray  # float64 [N]: absolute time of each disk's last collision (-inf: none)
    X: float
    V: float

    @property
    def N(self) -> int:
        return int(self.x.shape[0])

    def copy(self) -> "MdState":
        return MdState(self.t, self.x.copy(), self.y.copy(), self.vx.copy(), self.vy.copy(),
                       self.side.copy(), self.t_last.copy(), self.X, self.V)


def species(cfg: RunConfig) -> np.ndarray:
    """Species array for the writer: 0 for the N1 left disks, then 1 for the N2 right disks."""
    return np.concatenate([np.zeros(cfg.N1, np.int32), np.ones(cfg.N2, np.int32)])


# ---------------------------------------------------------------------------------- placement
@njit(cache=True)
def _rsa_batch(cand, px, py, n_placed, n_target, grid, gw, gnx, gny, x0, y0, sigma2):
    """Random sequential addition of candidate points ``cand`` [K, 2] into a grid of cell size
    gw <= sigma/sqrt(2) (at most one centre per cell). Returns the new number placed."""
    for k in range(cand.shape[0]):
        if n_placed >= n_target:
            break
        cx = cand[k, 0]
        cy = cand[k, 1]
        ix = min(int((cx - x0) / gw), gnx - 1)
        iy = min(int((cy - y0) / gw), gny - 1)
        ok = True
        for jx in range(max(ix - 2, 0), min(ix + 3, gnx)):
            for jy in range(max(iy - 2, 0), min(iy + 3, gny)):
                p = grid[jx, jy]
                if p >= 0:
                    dx = px[p] - cx
                    dy = py[p] - cy
                    if dx * dx + dy * dy < sigma2:
                        ok = False
                        break
            if not ok:
                break
        if ok:
            px[n_placed] = cx
            py[n_placed] = cy
            grid[ix, iy] = n_placed
            n_placed += 1
    return n_placed


def _rsa(rng, n, xlo, xhi, ylo, yhi, sigma):
    """RSA in the centre region [xlo, xhi] x [ylo, yhi]; returns (x, y) or None if it jams."""
    gw = sigma / math.sqrt(2.0) * (1.0 - 1e-12)
    gnx = max(1, int(math.ceil((xhi - xlo) / gw)))
    gny = max(1, int(math.ceil((yhi - ylo) / gw)))
    grid = -np.ones((gnx, gny), np.int64)
    px = np.empty(n)
    py = np.empty(n)
    placed = 0
    tries = 0
    while placed < n:
        k = max(_RSA_BATCH, 2 * (n - placed))
        u = rng.random((k, 2))
        cand = np.empty((k, 2))
        cand[:, 0] = xlo + (xhi - xlo) * u[:, 0]
        cand[:, 1] = ylo + (yhi - ylo) * u[:, 1]
        placed = _rsa_batch(cand, px, py, placed, n, grid, gw, gnx, gny, xlo, ylo, sigma * sigma)
        tries += k
        if tries > _RSA_MAX_TRIES_PER_DISK * n:
            return None
    return px, py


def _hex_sites(a, w, h):
    """Number of hexagonal-lattice sites of spacing ``a`` in a w x h rectangle (rows along x)."""
    if w < 0 or h < 0:
        return 0, 0, 0, 0
    ncol = int(math.floor(w / a + 1e-12)) + 1
    nrow = int(math.floor(h / (a * math.sqrt(3.0) / 2.0) + 1e-12)) + 1
    # odd rows are shifted by a/2: they hold ncol sites only if there is room for the shift
    ncol_odd = int(math.floor((w - a / 2.0) / a + 1e-12)) + 1 if w >= a / 2.0 else 0
    return ncol, ncol_odd, nrow, ncol * ((nrow + 1) // 2) + ncol_odd * (nrow // 2)


def _square_sites(a, w, h):
    if w < 0 or h < 0:
        return 0, 0, 0
    ncol = int(math.floor(w / a + 1e-12)) + 1
    nrow = int(math.floor(h / a + 1e-12)) + 1
    return ncol, nrow, ncol * nrow


def _lattice_count(kind, a, w, h):
    if kind == "square":
        return _square_sites(a, w, h)[2]
    return _hex_sites(a, w, h)[3]


def _lattice(rng, n, xlo, xhi, ylo, yhi, sigma, name):
    """Randomly filled, jittered lattice: hexagonal, transposed hexagonal or square, whichever
    holds the n disks with the largest spacing (the square one wins in small boxes)."""
    w, h = xhi - xlo, yhi - ylo
    best = None
    for kind, transpose in (("hex", False), ("hex", True), ("square", False)):
        ww, hh = (h, w) if transpose else (w, h)

        def count(a, ww=ww, hh=hh, kind=kind):
            # the lattice must fit in the region shrunk by the jitter (a - sigma)/2 on every side
            j = (a - sigma) / 2.0
            return _lattice_count(kind, a, ww - 2 * j, hh - 2 * j)

        if count(sigma) < n:
            continue
        lo, hi = sigma, sigma * 4.0 + max(ww, hh)
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            if count(mid) >= n:
                lo = mid
            else:
                hi = mid
        if best is None or lo > best[0]:
            best = (lo, kind, transpose)
    if best is None:
        raise ConfigError(
            f"{name} = {n}: the disks do not fit in the chamber even on a close-packed lattice"
        )
    a, kind, transpose = best
    ww, hh = (h, w) if transpose else (w, h)
    j = (a - sigma) / 2.0
    sx, sy = [], []
    if kind == "square":
        ncol, nrow, nsites = _square_sites(a, ww - 2 * j, hh - 2 * j)
        for r in range(nrow):
            for c in range(ncol):
                sx.append(min(j + c * a, ww - j))
                sy.append(min(j + r * a, hh - j))
    else:
        ncol, ncol_odd, nrow, nsites = _hex_sites(a, ww - 2 * j, hh - 2 * j)
        for r in range(nrow):
            off = a / 2.0 if r % 2 else 0.0
            for c in range(ncol_odd if r % 2 else ncol):
                sx.append(min(j + off + c * a, ww - j))
                sy.append(min(j + r * a * math.sqrt(3.0) / 2.0, hh - j))
    sx = np.asarray(sx)
    sy = np.asarray(sy)
    assert sx.shape[0] == nsites >= n
    pick = rng.permutation(sx.shape[0])[:n]
    sx, sy = sx[pick], sy[pick]
    # jitter uniformly in a disk of radius j (keeps every pair at least sigma apart)
    rad = j * np.sqrt(rng.random(n)) * (1.0 - 1e-9)
    ang = 2.0 * np.pi * rng.random(n)
    sx = sx + rad * np.cos(ang)
    sy = sy + rad * np.sin(ang)
    if transpose:
        sx, sy = sy, sx
    return xlo + sx, ylo + sy


def place_chamber(rng, n, x_lo, x_hi, Ly, sigma, name="N"):
    """Non-overlapping centres of ``n`` disks in the chamber [x_lo, x_hi] x [0, Ly]."""
    if n == 0:
        return np.empty(0), np.empty(0)
    half = sigma / 2.0
    xlo, xhi, ylo, yhi = x_lo + half, x_hi - half, half, Ly - half
    if xhi < xlo or yhi < ylo:
        raise ConfigError(f"{name} = {n}: the chamber is narrower than one disk diameter")
    eta = n * math.pi * sigma**2 / 4.0 / max((xhi - xlo + sigma) * (yhi - ylo + sigma), 1e-300)
    if n == 1:
        u = rng.random(2)
        return np.array([xlo + (xhi - xlo) * u[0]]), np.array([ylo + (yhi - ylo) * u[1]])
    if eta <= RSA_MAX_ETA:
        out = _rsa(rng, n, xlo, xhi, ylo, yhi, sigma)
        if out is not None:
            return out
    return _lattice(rng, n, xlo, xhi, ylo, yhi, sigma, name)


def maxwell(rng, n, T, m):
    """Maxwellian velocities with zero total momentum (n >= 2) and kinetic energy exactly n T."""
    if n == 0:
        return np.empty(0), np.empty(0)
    v = rng.standard_normal((n, 2)) * math.sqrt(T / m)
    if n >= 2:
        v -= v.mean(axis=0)
    ke = 0.5 * m * float(np.sum(v * v))
    if ke <= 0.0:
        v[:, 0] = math.sqrt(2.0 * T / m)
        ke = 0.5 * m * float(np.sum(v * v))
    v *= math.sqrt(n * T / ke)
    return v[:, 0].copy(), v[:, 1].copy()


def initial_state(cfg: RunConfig) -> MdState:
    """The initial state of an MD run, reproducible from ``cfg.seed``.

    Raises ConfigError (before any output exists) when the disks cannot be placed.
    """
    ss = np.random.SeedSequence(cfg.seed)
    s_pos1, s_pos2, s_vel1, s_vel2 = ss.spawn(4)
    X = float(cfg.x0)
    x1, y1 = place_chamber(np.random.default_rng(s_pos1), cfg.N1, 0.0, X, cfg.Ly, cfg.sigma, "N1")
    x2, y2 = place_chamber(np.random.default_rng(s_pos2), cfg.N2, X, cfg.Lx, cfg.Ly, cfg.sigma, "N2")
    u1, w1 = maxwell(np.random.default_rng(s_vel1), cfg.N1, cfg.T1, cfg.m)
    u2, w2 = maxwell(np.random.default_rng(s_vel2), cfg.N2, cfg.T2, cfg.m)
    N = cfg.N1 + cfg.N2
    return MdState(
        t=0.0,
        x=np.ascontiguousarray(np.concatenate([x1, x2])),
        y=np.ascontiguousarray(np.concatenate([y1, y2])),
        vx=np.ascontiguousarray(np.concatenate([u1, u2])),
        vy=np.ascontiguousarray(np.concatenate([w1, w2])),
        side=species(cfg).astype(np.int64),
        t_last=np.full(N, -np.inf),
        X=X,
        V=0.0 if cfg.fixed_piston else float(cfg.v0),
    )
