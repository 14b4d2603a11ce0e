"""Where Haff's law stops holding: T / T_Haff, the onset of its departure, the density
inhomogeneity, and the shear-mode stability criterion of the homogeneous cooling state
(docs/theory.md section 11).

Pure functions on arrays. A chamber of N disks of number density n (nominal, N / (X Ly), as the
macroscopic models use it) at fixed walls cools by Haff's law

    dT/dt = -zeta T,   zeta = A (1 - alpha^2) n g(eta) sqrt(T)       (docs/theory.md section 2)
    T_Haff(t) = T0 / (1 + t/t0)^2,   t0 = 2 / zeta(T0),

A = hard_disks.haff_constant, g = Henderson's contact value. The Enskog collision frequency per
disk nu = hard_disks.collision_frequency obeys zeta / nu = (1 - alpha^2)/2 exactly, so in the
homogeneous cooling state the collisions per disk up to t are tau = nu(T0) t0 ln(1 + t/t0)
= 4/(1 - alpha^2) ln(1 + t/t0): tau makes different alphas comparable.

Units: k_B = 1, lengths in sigma, masses in m, times in sigma sqrt(m / k_B T) for unit T.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from piston_cli import hard_disks

__all__ = [
    "Onset",
    "haff_cooling_rate",
    "haff_t0",
    "haff_temperature",
    "haff_ratio",
    "haff_collisions_per_disk",
    "collisions_per_disk",
    "onset",
    "bootstrap_onset",
    "chamber_onsets",
    "occupancy_variance_ratio",
    "structure_factor_kmin",
    "flow_energy_fraction",
    "shear_viscosity_dilute",
    "shear_mode_kperp",
    "shear_critical_length",
    "box_shear_k",
    "shear_growth_per_collision",
    "onset_estimate",
]

#: Departure of T / T_Haff from 1 that counts as the onset (10 %).
DEFAULT_THRESHOLD = 0.1


# --------------------------------------------------------------------------------------------
# Haff's law in the project's form (docs/theory.md section 2, enskog closure's zeta_i)


def haff_cooling_rate(n: float, alpha: float, T: float, sigma: float = 1.0, m: float = 1.0) -> float:
    """zeta = A (1 - alpha^2) n g(eta) sqrt(T): dT/dt = -zeta T (docs/theory.md section 2)."""
    g = hard_disks.henderson_g(hard_disks.area_fraction(n, sigma))
    return hard_disks.haff_constant(sigma, m) * (1.0 - alpha * alpha) * n * g * math.sqrt(T)


def haff_t0(n: float, alpha: float, T0: float, sigma: float = 1.0, m: float = 1.0) -> float:
    """Haff time t0 = 2 / zeta(T0) (inf for alpha = 1): T_Haff = T0 / (1 + t/t0)^2."""
    z = haff_cooling_rate(n, alpha, T0, sigma, m)
    return math.inf if z == 0.0 else 2.0 / z


def haff_temperature(t, T0: float, t0: float):
    """T_Haff(t) = T0 / (1 + t/t0)^2, computed as T0 (t0/(t0 + t))^2 (finite to t ~ 1e300)."""
    t = np.asarray(t, float)
    return T0 * (t0 / (t0 + t)) ** 2


def haff_ratio(t, T, T0: float, t0: float):
    """T(t) / T_Haff(t) of a recorded temperature (rows of T: runs, or one run)."""
    return np.asarray(T, float) / haff_temperature(t, T0, t0)


def haff_collisions_per_disk(t, alpha: float, t0: float):
    """Collisions per disk up to t in the homogeneous cooling state: 4/(1 - alpha^2) ln(1 + t/t0)
    (= the integral of the Enskog collision frequency along T_Haff)."""
    return 4.0 / (1.0 - alpha * alpha) * np.log1p(np.asarray(t, float) / t0)


def collisions_per_disk(collisions, N: int):
    """tau = 2 C / N: each disk-disk collision counts for both its disks."""
    return 2.0 * np.asarray(collisions, float) / N


# --------------------------------------------------------------------------------------------
# Onset of the departure


@dataclass(frozen=True)
class Onset:
    time: float        # first crossing of |ratio - 1| = threshold, interpolated between samples
    index: int         # first sample beyond the threshold
    direction: int     # +1: T above Haff (ratio > 1 + threshold), -1: below


def onset(t, ratio, threshold: float = DEFAULT_THRESHOLD) -> Onset | None:
    """First time |ratio - 1| exceeds threshold (None if never). The time is interpolated
    linearly in ln t between the last sample within and the first beyond (t itself for the
    first sample, or where t = 0)."""
    t = np.asarray(t, float)
    r = np.asarray(ratio, float)
    beyond = np.flatnonzero(np.abs(r - 1.0) > threshold)
    if beyond.size == 0:
        return None
    i = int(beyond[0])
    d = 1 if r[i] > 1.0 else -1
    if i == 0 or t[i - 1] <= 0.0:
        return Onset(float(t[i]), i, d)
    level = 1.0 + d * threshold
    f = (level - r[i - 1]) / (r[i] - r[i - 1])
    lt = math.log(t[i - 1]) + min(max(f, 0.0), 1.0) * (math.log(t[i]) - math.log(t[i - 1]))
    return Onset(math.exp(lt), i, d)


def bootstrap_onset(t, ratios, threshold: float = DEFAULT_THRESHOLD, n_boot: int = 1000,
                    seed: int = 0):
    """Onset of the ensemble mean of ratios (rows: independent chambers, columns: t) and its
    bootstrap distribution (resampling the rows). Returns (onset of the mean or None, the onset
    times of the resampled means that depart, fraction of resamples whose mean never departs)."""
    R = np.atleast_2d(np.asarray(ratios, float))
    o = onset(t, R.mean(axis=0), threshold)
    rng = np.random.default_rng(seed)
    times = []
    for _ in range(n_boot):
        ob = onset(t, R[rng.integers(0, len(R), len(R))].mean(axis=0), threshold)
        if ob is not None:
            times.append(ob.time)
    return o, np.array(times), 1.0 - len(times) / n_boot


def chamber_onsets(t, ratios, threshold: float = DEFAULT_THRESHOLD) -> list[Onset | None]:
    """The onset of each chamber's own T/T_Haff (rows of ratios): their spread is the
    run-to-run scatter of the onset."""
    return [onset(t, r, threshold) for r in np.atleast_2d(np.asarray(ratios, float))]


# --------------------------------------------------------------------------------------------
# Density inhomogeneity of a snapshot


def occupancy_variance_ratio(xy, x_range, y_range, cells) -> float:
    """Variance of the disk counts over a coarse grid of cells (nx, ny) covering x_range x
    y_range, divided by the variance of N independent uniform disks, mean (1 - 1/K) for K cells.
    1: homogeneous (hard-core exclusion makes it slightly less); >> 1: clusters."""
    xy = np.asarray(xy, float)
    nx, ny = cells
    counts, _, _ = np.histogram2d(xy[:, 0], xy[:, 1], bins=(nx, ny), range=(x_range, y_range))
    K = nx * ny
    mean = counts.mean()
    return float(counts.var() / (mean * (1.0 - 1.0 / K)))


def structure_factor_kmin(xy, x_range, y_range) -> float:
    """S(k) = |sum_j exp(i k . r_j)|^2 / N at the smallest wave vectors of the region, k = 2 pi /
    (its side) along x and along y, averaged over the two. 1 for independent uniform disks."""
    xy = np.asarray(xy, float)
    s = []
    for c, (lo, hi) in ((0, x_range), (1, y_range)):
        k = 2.0 * math.pi / (hi - lo)
        s.append(abs(np.exp(1j * k * (xy[:, c] - lo)).sum()) ** 2 / len(xy))
    return float(np.mean(s))


def flow_energy_fraction(xy, v, x_range, y_range, cells) -> float:
    """Share of the kinetic energy held by the coarse-grained flow: sum over cells of
    N_c |u_c|^2 / 2 (u_c the mean velocity of the cell's disks) over sum |v|^2 / 2 (equal masses).
    About K/N for K cells of independent thermal velocities; 1 for a flow without spread."""
    xy = np.asarray(xy, float)
    v = np.asarray(v, float)
    nx, ny = cells
    ix = np.clip(((xy[:, 0] - x_range[0]) / (x_range[1] - x_range[0]) * nx).astype(int), 0, nx - 1)
    iy = np.clip(((xy[:, 1] - y_range[0]) / (y_range[1] - y_range[0]) * ny).astype(int), 0, ny - 1)
    c = ix * ny + iy
    cnt = np.bincount(c, minlength=nx * ny)
    px = np.bincount(c, v[:, 0], nx * ny)
    py = np.bincount(c, v[:, 1], nx * ny)
    full = cnt > 0
    flow = np.sum((px[full] ** 2 + py[full] ** 2) / cnt[full])
    return float(flow / np.sum(v * v))


# --------------------------------------------------------------------------------------------
# Linear stability of the homogeneous cooling state: the shear mode (docs/theory.md section 11)


def shear_viscosity_dilute(n: float, alpha: float, T: float, sigma: float = 1.0, m: float = 1.0) -> float:
    """Navier-Stokes shear viscosity of a dilute gas of inelastic hard disks (first Sonine
    approximation; Brey, Dufty, Kim & Santos, PRE 58, 4638 (1998)): eta = n T / (nu_eta - zeta/2),
    nu_eta = (3/8)(7/3 - alpha)(1 + alpha) nu_0, zeta = (1 - alpha^2) nu_0 / 2, nu_0 = n T / eta_0 =
    2 n sigma sqrt(pi T / m) (eta_0 = sqrt(m T / pi) / (2 sigma), the elastic value)."""
    nu0 = 2.0 * n * sigma * math.sqrt(math.pi * T / m)
    nu_eta = 0.375 * (7.0 / 3.0 - alpha) * (1.0 + alpha) * nu0
    zeta = 0.5 * (1.0 - alpha * alpha) * nu0
    return n * T / (nu_eta - 0.5 * zeta)


def shear_mode_kperp(n: float, alpha: float, sigma: float = 1.0) -> float:
    """Critical wave number of the shear mode, k_perp^2 = m n zeta / (2 eta) (dilute disks):
    transverse flow of wave number k < k_perp grows relative to the thermal speed. Independent of
    T (zeta and eta both scale as sqrt T) and of m."""
    T = 1.0
    zeta = 2.0 * n * sigma * math.sqrt(math.pi * T) * 0.5 * (1.0 - alpha * alpha)
    return math.sqrt(n * zeta / (2.0 * shear_viscosity_dilute(n, alpha, T, sigma)))


def shear_critical_length(n: float, alpha: float, sigma: float = 1.0) -> float:
    """L_c = 2 pi / k_perp: a periodic square box of side L > L_c has an unstable shear mode."""
    k = shear_mode_kperp(n, alpha, sigma)
    return math.inf if k == 0.0 else 2.0 * math.pi / k


def box_shear_k(Lx: float, Ly: float) -> float:
    """Wave number of the slowest shear (vortex) mode of a closed box with smooth (free-slip)
    walls: stream function sin(pi x/Lx) sin(pi y/Ly), k = pi sqrt(1/Lx^2 + 1/Ly^2). The box is
    linearly unstable when this k < k_perp."""
    return math.pi * math.sqrt(1.0 / Lx**2 + 1.0 / Ly**2)


def shear_growth_per_collision(alpha: float, k_ratio: float) -> float:
    """Growth rate per collision per disk of a shear mode's amplitude relative to the thermal
    speed, lambda = ((1 - alpha^2)/4)(1 - k_ratio^2), k_ratio = k / k_perp: (zeta/2 - eta_s k^2 /
    (m n)) divided by the collision frequency, zeta / nu = (1 - alpha^2)/2. Negative: it decays."""
    return 0.25 * (1.0 - alpha * alpha) * (1.0 - k_ratio * k_ratio)


def onset_estimate(N: int, alpha: float, k_ratio: float, share: float = 0.1) -> float:
    """Collisions per disk for the vortex's energy to grow from the thermal share of one mode,
    ~1/N, to `share` of the kinetic energy: ln(share N) / (2 lambda); inf if it does not grow."""
    lam = shear_growth_per_collision(alpha, k_ratio)
    return math.inf if lam <= 0.0 else math.log(share * N) / (2.0 * lam)
