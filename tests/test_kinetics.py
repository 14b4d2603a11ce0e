"""Kinetic coefficients of the piston (docs/theory.md §6) against quadrature of the Maxwellian flux."""

import math

import numpy as np
import pytest
from scipy import integrate

from piston_cli import kinetics as kin
from piston_cli.ode import henderson_g, henderson_Z


def _maxwell(u, T, m):
    return math.sqrt(m / (2 * math.pi * T)) * math.exp(-m * u * u / (2 * T))


def _flux(k, n, Ly, T, V, m, M):
    """n Ly int_{u > V} (u - V) f(u) [2 mu (u - V)]^k du: rate (k=0), force (1), second moment (2)."""
    mu = kin.reduced_mass(m, M)
    f = lambda u: n * Ly * (u - V) * _maxwell(u, T, m) * (2 * mu * (u - V)) ** k
    return integrate.quad(f, V, np.inf, epsabs=0, epsrel=1e-12)[0]


CASES = [(0.02, 50.0, 1.0, 0.0, 1.0, 2000.0), (0.3, 7.0, 2.5, 0.4, 1.0, 10.0),
         (0.1, 20.0, 0.01, -0.05, 2.0, math.inf), (0.05, 50.0, 1e-6, 3e-4, 1.0, 2000.0)]


@pytest.mark.parametrize("n,Ly,T,V,m,M", CASES)
def test_closed_forms_match_quadrature(n, Ly, T, V, m, M):
    assert kin.collision_rate(n, Ly, T, V, m) == pytest.approx(_flux(0, n, Ly, T, V, m, M), rel=1e-10)
    assert kin.mean_force(n, Ly, T, V, m, M) == pytest.approx(_flux(1, n, Ly, T, V, m, M), rel=1e-10)
    assert kin.impulse_second_moment(n, Ly, T, V, m, M) == pytest.approx(_flux(2, n, Ly, T, V, m, M), rel=1e-10)


def test_rate_from_the_2d_maxwellian():
    """The piston sees the x marginal of the 2D Maxwellian: a double integral gives the same rate."""
    n, Ly, T, V, m = 0.04, 50.0, 1.3, 0.2, 1.0
    f2 = lambda vy, vx: n * Ly * (vx - V) * m / (2 * math.pi * T) * math.exp(-m * (vx * vx + vy * vy) / (2 * T))
    rate = integrate.dblquad(f2, V, 12.0, -12.0, 12.0, epsabs=0, epsrel=1e-10)[0]
    assert kin.collision_rate(n, Ly, T, V, m) == pytest.approx(rate, rel=1e-8)


@pytest.mark.parametrize("n,Ly,T,V,m,M", CASES)
def test_friction_is_the_slope_of_the_mean_force(n, Ly, T, V, m, M):
    h = 1e-4 * math.sqrt(T / m)
    slope = (_flux(1, n, Ly, T, h, m, M) - _flux(1, n, Ly, T, -h, m, M)) / (2 * h)
    assert kin.friction(n, Ly, T, m, M) == pytest.approx(-slope, rel=1e-7)
    # the pressure at rest, and the leading order in m/M
    assert kin.mean_force(n, Ly, T, 0.0, m, math.inf) == pytest.approx(n * T * Ly, rel=1e-14)
    assert kin.friction(n, Ly, T, m) == pytest.approx(2 * n * Ly * math.sqrt(2 * m * T / math.pi), rel=1e-14)
    assert kin.friction_from_force(n * T * Ly, T, m) == pytest.approx(kin.friction(n, Ly, T, m), rel=1e-14)


@pytest.mark.parametrize("M", [10.0, 2000.0, math.inf])
def test_fluctuation_dissipation_at_rest(M):
    n, Ly, T, m = 0.02, 50.0, 0.7, 1.0
    g = kin.friction(n, Ly, T, m, M)
    assert kin.impulse_second_moment(n, Ly, T, 0.0, m, M) == pytest.approx(2 * kin.reduced_mass(m, M) / m * g * T, rel=1e-13)
    assert kin.noise_strength(g, T, m, M) == pytest.approx(kin.impulse_second_moment(n, Ly, T, 0.0, m, M), rel=1e-13)


@pytest.mark.parametrize("M", [3.0, 50.0, 2000.0])
def test_no_mean_heat_flow_at_equal_temperatures(M):
    """Exact for any M: a piston Maxwellian at the gas temperature gains no energy on average,
    <V A(V) + B(V) / (2M)> = 0 (each collision gives V dP + dP^2 / 2M)."""
    n, Ly, T, m = 0.02, 50.0, 0.9, 1.0
    s = math.sqrt(T / M)

    def gain(V):
        return (V * kin.mean_force(n, Ly, T, V, m, M) + kin.impulse_second_moment(n, Ly, T, V, m, M) / (2 * M))

    pdf = lambda V: math.exp(-0.5 * (V / s) ** 2) / (s * math.sqrt(2 * math.pi))
    scale = kin.friction(n, Ly, T, m, M) * T / M
    mean = integrate.quad(lambda V: gain(V) * pdf(V), -12 * s, 12 * s, epsabs=1e-13 * scale, epsrel=1e-10)[0]
    assert abs(mean) < 1e-9 * scale


def test_heat_exchange_rate_at_unequal_temperatures():
    """<V A + B/2M> over a Maxwellian piston at Tp equals (gamma/M)(T - Tp) to leading order in m/M."""
    n, Ly, T, m, M = 0.02, 50.0, 1.0, 1.0, 2000.0
    for Tp in (0.0, 0.3, 3.0):
        s = math.sqrt(Tp / M)
        if s == 0.0:
            mean = kin.impulse_second_moment(n, Ly, T, 0.0, m, M) / (2 * M)
        else:
            pdf = lambda V: math.exp(-0.5 * (V / s) ** 2) / (s * math.sqrt(2 * math.pi))
            gain = lambda V: (V * kin.mean_force(n, Ly, T, V, m, M) + kin.impulse_second_moment(n, Ly, T, V, m, M) / (2 * M)) * pdf(V)
            mean = integrate.quad(gain, -12 * s, 12 * s, epsrel=1e-11)[0]
        ref = kin.heat_to_piston(kin.friction(n, Ly, T, m), T, Tp, M)
        assert mean == pytest.approx(ref, rel=3 * math.sqrt(m / M) + 2e-3, abs=1e-6 * abs(kin.friction(n, Ly, T, m) * T / M))


def test_contact_density_is_the_wall_contact_theorem():
    """n_c = P/T = n Z and, for hard disks, Z = 1 + 2 eta g(eta) (Henderson's Z and g agree)."""
    for eta in (0.0, 0.05, 0.3, 0.6):
        assert henderson_Z(eta) == pytest.approx(1 + 2 * eta * henderson_g(eta), rel=1e-14)
        assert kin.contact_density(0.1, eta) == pytest.approx(0.1 * henderson_Z(eta), rel=1e-15)


def test_paper_scene_ratio():
    """gamma / (M omega_0) at N = 100 per side, M = 2000, 100 x 50 (physics.md 9: about 0.36)."""
    N, M, Lx, Ly, T = 100, 2000.0, 100.0, 50.0, 1.0
    n = N / (Lx / 2 * Ly)
    gamma = 2 * kin.friction(n, Ly, T)  # both sides
    # adiabatic oscillation (eq. 2 at alpha = 1: X_i T_i fixed, F_i ~ 1/X_i^2): M xi'' = -(4 N T / (Lx/2)^2) xi
    omega0 = math.sqrt(4 * N * T / (M * (Lx / 2) ** 2))
    assert gamma / (M * omega0) == pytest.approx(0.36, abs=0.01)
