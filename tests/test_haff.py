"""Haff's law, the onset of its departure, the inhomogeneity measures and the shear-mode criterion
(piston_cli.analysis.haff; docs/theory.md section 11). Synthetic data only."""

import math

import numpy as np
import pytest

from piston_cli import hard_disks, theory
from piston_cli.analysis import haff


def test_haff_ratio_is_one_on_a_haff_curve():
    n, alpha, T0 = 0.04, 0.9, 1.3
    t0 = haff.haff_t0(n, alpha, T0)
    t = np.concatenate([[0.0], np.logspace(-2, 40, 500)])
    T = T0 / (1.0 + t / t0) ** 2
    assert np.allclose(haff.haff_ratio(t, T, T0, t0), 1.0, rtol=1e-13, atol=0)
    assert haff.onset(t, haff.haff_ratio(t, T, T0, t0)) is None


def test_haff_t0_is_the_papers_t0_with_the_contact_value():
    """Ideal-gas limit: t0 of eq. 8 for one chamber of length X (Lx = 2X); the Enskog form
    divides it by g(eta)."""
    N, X, Ly, alpha, T0 = 100, 50.0, 50.0, 0.99, 1.0
    n = N / (X * Ly)
    g = hard_disks.contact_value(hard_disks.area_fraction(n))
    ideal = theory.t0(2.0 * X, theory.gamma_i(N, alpha, Ly), T0)
    assert haff.haff_t0(n, alpha, T0) == pytest.approx(ideal / g, rel=1e-14)
    assert haff.haff_t0(n, 1.0, T0) == math.inf


def test_haff_temperature_solves_the_cooling_law():
    n, alpha, T0 = 0.1, 0.8, 2.0
    t0 = haff.haff_t0(n, alpha, T0)
    t, h = 3.7 * t0, 1e-6 * t0
    T = haff.haff_temperature(t, T0, t0)
    dTdt = (haff.haff_temperature(t + h, T0, t0) - haff.haff_temperature(t - h, T0, t0)) / (2 * h)
    assert dTdt == pytest.approx(-haff.haff_cooling_rate(n, alpha, T) * T, rel=1e-8)


def test_collisions_per_disk_are_the_integral_of_the_collision_frequency():
    """tau(t) = int nu(T_Haff) dt, with zeta/nu = (1 - alpha^2)/2 from hard_disks."""
    n, alpha, T0 = 0.04, 0.7, 1.0
    t0 = haff.haff_t0(n, alpha, T0)
    nu = hard_disks.collision_frequency(n, T0)
    assert haff.haff_cooling_rate(n, alpha, T0) / nu == pytest.approx((1 - alpha**2) / 2, rel=1e-14)
    t = np.linspace(0.0, 20.0 * t0, 200001)
    f = [hard_disks.collision_frequency(n, T) for T in haff.haff_temperature(t, T0, t0)]
    integral = np.sum(np.diff(t) * (np.array(f[1:]) + np.array(f[:-1])) / 2.0)
    assert haff.haff_collisions_per_disk(t[-1], alpha, t0) == pytest.approx(integral, rel=1e-8)
    assert np.array_equal(haff.collisions_per_disk([0, 50, 100], 100), [0.0, 1.0, 2.0])


def test_onset_finds_a_planted_departure_and_its_direction():
    t = np.logspace(0, 6, 601)
    up = 1.0 + 0.2 * np.clip(np.log10(t) - 3.0, 0.0, None)  # leaves 1 at t = 1e3, 1.1 at 10^3.5
    o = haff.onset(t, up)
    assert o.direction == 1 and o.time == pytest.approx(10**3.5, rel=1e-9)
    o = haff.onset(t, 2.0 - up)
    assert o.direction == -1 and o.time == pytest.approx(10**3.5, rel=1e-9)
    assert haff.onset(t, up, threshold=2.0) is None


def test_bootstrap_onset_of_noisy_runs():
    rng = np.random.default_rng(3)
    t = np.logspace(0, 6, 301)
    clean = 1.0 + 0.2 * np.clip(np.log10(t) - 3.0, 0.0, None)
    runs = clean + rng.normal(0.0, 0.02, (16, t.size))
    o, times, missing = haff.bootstrap_onset(t, runs, n_boot=200)
    assert o.direction == 1 and abs(math.log10(o.time) - 3.5) < 0.1
    assert len(times) == 200 and missing == 0.0 and 0.0 < np.std(np.log10(times)) < 0.1
    each = haff.chamber_onsets(t, runs)
    lg = np.log10([e.time for e in each])  # one noisy chamber crosses the level within ~0.1/slope
    assert len(each) == 16 and np.all(np.abs(lg - 3.5) < 0.6) and abs(np.median(lg) - 3.5) < 0.15
    assert haff.chamber_onsets(t, np.ones((3, t.size))) == [None, None, None]


def test_occupancy_variance_ratio_uniform_lattice_and_cluster():
    box = ((0.0, 50.0), (0.0, 50.0))
    g = (np.arange(10) + 0.5) * 5.0
    lattice = np.array([(x, y) for x in g for y in g])
    assert haff.occupancy_variance_ratio(lattice, *box, (5, 5)) == 0.0
    rng = np.random.default_rng(1)
    uniform = [haff.occupancy_variance_ratio(rng.uniform(0, 50, (400, 2)), *box, (4, 4)) for _ in range(400)]
    assert np.mean(uniform) == pytest.approx(1.0, abs=0.03)
    cluster = rng.uniform(0, 12.5, (400, 2))  # all disks in one of 16 cells
    assert haff.occupancy_variance_ratio(cluster, *box, (4, 4)) == pytest.approx(400.0, rel=1e-12)  # = N


def test_structure_factor_kmin():
    rng = np.random.default_rng(2)
    box = ((0.5, 49.5), (0.5, 49.5))
    s = [haff.structure_factor_kmin(rng.uniform(0.5, 49.5, (200, 2)), *box) for _ in range(400)]
    assert np.mean(s) == pytest.approx(1.0, abs=0.1)
    band = np.column_stack([rng.uniform(0.5, 5.0, 200), rng.uniform(0.5, 49.5, 200)])
    assert haff.structure_factor_kmin(band, *box) > 40.0


def test_flow_energy_fraction():
    rng = np.random.default_rng(4)
    xy = rng.uniform(0.0, 50.0, (4000, 2))
    thermal = rng.normal(0.0, 1.0, (4000, 2))
    assert haff.flow_energy_fraction(xy, thermal, (0, 50), (0, 50), (4, 4)) == pytest.approx(16 / 4000, rel=0.3)
    vortex = np.column_stack([-(xy[:, 1] - 25.0), xy[:, 0] - 25.0]) * 0.01
    assert haff.flow_energy_fraction(xy, vortex, (0, 50), (0, 50), (25, 25)) > 0.99
    assert haff.flow_energy_fraction(xy, vortex + thermal, (0, 50), (0, 50), (4, 4)) < 0.1


def test_shear_mode_criterion_dilute_disks():
    """Elastic limit: eta -> eta_0 = sqrt(m T/pi)/(2 sigma), k_perp^2 -> pi (1 - alpha^2) n^2 sigma^2."""
    eta0 = math.sqrt(1.0 / math.pi) / 2.0
    assert haff.shear_viscosity_dilute(0.04, 1.0, 1.0) == pytest.approx(eta0, rel=1e-14)
    assert haff.shear_viscosity_dilute(0.5, 1.0, 4.0) == pytest.approx(2 * eta0, rel=1e-14)  # n-independent
    n, alpha = 0.04, 0.999
    assert haff.shear_mode_kperp(n, alpha) ** 2 == pytest.approx(math.pi * (1 - alpha**2) * n * n, rel=2e-3)
    # alpha = 0.7, n = 0.04: k_perp^2 = pi n^2 (1 - alpha^2) [(3/8)(7/3 - alpha)(1 + alpha) - (1 - alpha^2)/4]
    k2 = math.pi * n * n * 0.51 * (0.375 * (7 / 3 - 0.7) * 1.7 - 0.51 / 4)
    assert haff.shear_mode_kperp(n, 0.7) ** 2 == pytest.approx(k2, rel=1e-13)
    assert haff.shear_critical_length(n, 0.7) == pytest.approx(2 * math.pi / math.sqrt(k2), rel=1e-13)
    assert haff.shear_critical_length(n, 1.0) == math.inf
    assert haff.box_shear_k(50.0, 50.0) == pytest.approx(math.sqrt(2) * math.pi / 50.0, rel=1e-15)


def test_shear_growth_and_onset_estimate():
    """lambda = (zeta/2 - (eta_s/(m n)) k^2) / nu, from its parts."""
    n, alpha, k = 0.04, 0.7, 0.03
    zeta = haff.haff_cooling_rate(n, alpha, 1.0) / hard_disks.contact_value(hard_disks.area_fraction(n))
    nu = 2 * n * math.sqrt(math.pi)  # dilute collision frequency at T = 1
    lam = (zeta / 2 - haff.shear_viscosity_dilute(n, alpha, 1.0) / n * k * k) / nu
    kr = k / haff.shear_mode_kperp(n, alpha)
    assert haff.shear_growth_per_collision(alpha, kr) == pytest.approx(lam, rel=1e-12)
    assert haff.onset_estimate(1600, alpha, kr) == pytest.approx(math.log(160) / (2 * lam), rel=1e-12)
    assert haff.onset_estimate(1600, alpha, 1.0) == math.inf
