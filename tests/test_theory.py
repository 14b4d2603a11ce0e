"""Tests of piston_cli.theory: closed forms of the paper (eqs. 2-9) and docs/theory.md sections 1-5.

Each test asserts numbers or identities (cubic residuals, Vieta relations, ODE residuals, round
trips); quoted figure values are independent checks of the formulas.
"""

import math
from types import SimpleNamespace

import json

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from piston_cli import theory as th

GC = th.complex_pair_threshold()
log_gamma = st.floats(min_value=-8.0, max_value=6.0).map(lambda e: 10.0**e)
log_gamma_pair = st.floats(min_value=-8.0, max_value=math.log10(2.6)).map(lambda e: 10.0**e)


# ----------------------------------------------------------------------------- parameters, figures
def test_fig1_parameters():
    g = th.gamma_i(100, 0.99, 50.0)
    G = th.Gamma(2000.0, g, 100)
    assert round(g, 6) == 0.070544
    assert round(G, 7) == 6.2205e-3
    assert round(th.t0(100.0, g, 1.0), 1) == 1417.6
    assert th.Gamma_from_params(100, 0.99, 2000.0, 100.0, 50.0) == pytest.approx(G, rel=1e-14)


def test_paper_second_form_of_Gamma():
    for N, alpha, M, Lx, Ly, sigma, m in [(100, 0.99, 2000, 100, 50, 1, 1), (37, 0.7, 55.5, 80, 20, 0.8, 2.5),
                                          (5, 0.999, 1e5, 30, 300, 1.3, 0.4)]:
        n = 2 * N / (Lx * Ly)
        paper = math.pi * (1 - alpha**2) ** 2 * n * Lx * M * sigma**2 / (32 * Ly * m)
        assert th.Gamma_from_params(N, alpha, M, Lx, Ly, sigma, m) == pytest.approx(paper, rel=1e-13)
    assert th.A_const(2.0, 4.0) == pytest.approx(math.sqrt(math.pi))


def test_fig2b_and_fig5_parameters():
    assert round(th.Gamma_from_params(100, 0.85, 2000.0, 100.0, 50.0), 4) == 1.2096
    G1 = th.Gamma(2000.0, th.gamma_i(50, 0.95, 50.0), 50)
    G2 = th.Gamma(2000.0, th.gamma_i(20, 0.95, 50.0), 20)
    assert round(G1, 5) == 0.07466
    assert round(G2, 5) == 0.02986


def test_degenerate_rates():
    assert th.gamma_i(0, 0.9, 10.0) == 0.0
    assert th.gamma_i(10, 1.0, 10.0) == 0.0
    assert th.Gamma(2000.0, 0.0, 10) == 0.0
    assert th.Gamma(math.inf, 0.1, 10) == math.inf
    assert th.t0(100.0, 0.0, 1.0) == math.inf
    with pytest.raises(ValueError, match="N = 0"):
        th.Gamma(2000.0, 0.1, 0)


def test_symmetric_temperature_solves_eq2():
    T0, g, Lx = 1.7, 0.07, 100.0
    t = np.linspace(0.0, 1e5, 7)
    T = th.symmetric_temperature(t, T0, g, Lx)
    # d(x T)/dt with x = Lx/2: (Lx/2) dT/dt, dT/dt = -2 T0 (g sqrt(T0)/Lx) (1 + ...)^-3 (exact derivative)
    dT = -2.0 * T0 * (g * math.sqrt(T0) / Lx) * (1.0 + g * math.sqrt(T0) * t / Lx) ** -3
    np.testing.assert_allclose(0.5 * Lx * dT, -g * T**1.5, rtol=1e-13)
    assert th.symmetric_temperature(0.0, T0, g, Lx) == T0


# ----------------------------------------------------------------------------- the cubic
def test_roots_fig1():
    mu1, mu2, mu3 = th.cubic_roots(6.2205e-3)
    assert round(mu1.real, 6) == 0.502336 and mu1.imag == 0.0
    assert round(mu2.real, 6) == -0.251168
    # docs/theory.md 3 quotes Im mu2 = 12.647046: that is for Gamma computed from the fig. 1
    # parameters (6.22051e-3); at the rounded 6.2205e-3 it is 12.647056 (dIm/dGamma ~ -1e3).
    assert round(mu2.imag, 6) == 12.647056
    Gp = th.Gamma_from_params(100, 0.99, 2000.0, 100.0, 50.0)
    assert round(th.cubic_roots(Gp)[1].imag, 6) == 12.647046
    assert mu3 == np.conj(mu2)


@settings(max_examples=300, deadline=None)
@given(log_gamma)
def test_roots_residual_and_vieta(G):
    mu = np.array(th.cubic_roots(G))
    scale = 2 * G * np.abs(mu) ** 3 + 2 * abs(1 - G) * np.abs(mu) + 1
    assert np.all(np.abs(th.cubic_residual(mu, G)) <= 1e-14 * scale)
    mu1, mu2, mu3 = mu
    assert mu1.imag == 0.0 and 0.0 < mu1.real < 1.0
    assert mu2.real == -mu1.real / 2 or mu2.imag == 0.0  # exactly, in the complex case
    assert abs(mu.sum()) <= 1e-14 * np.abs(mu).max()  # no mu^2 term
    assert (mu1 * mu2 + mu1 * mu3 + mu2 * mu3) == pytest.approx((1 - G) / G, rel=1e-12, abs=1e-12)
    assert (mu1 * mu2 * mu3).real == pytest.approx(1 / (2 * G), rel=1e-12)
    if G < GC * (1 - 1e-9):
        assert mu2.imag > 0 and mu3 == np.conj(mu2)
    elif G > GC * (1 + 1e-9):
        assert mu2.imag == 0.0 and mu3.imag == 0.0 and 0 > mu2.real > mu3.real


def test_threshold_from_discriminant():
    assert round(GC, 6) == 2.646868
    # discriminant of a mu^3 + c mu + d vanishes at Gamma_c
    disc = lambda G: -4 * (2 * G) * (2 * (1 - G)) ** 3 - 27 * (2 * G) ** 2
    assert abs(disc(GC)) <= 1e-12 * 27 * (2 * GC) ** 2
    assert disc(GC * 0.999) < 0 < disc(GC * 1.001)
    assert th.cubic_roots(GC * 0.999)[1].imag > 0
    assert th.cubic_roots(GC * 1.001)[1].imag == 0
    assert th.cubic_roots(1.5)[1].imag > 0  # the paper's "0 < Gamma < 1" is incomplete


def test_roots_extremes():
    mu1, mu2, _ = th.cubic_roots(1e-8)
    assert mu1.real == pytest.approx(0.5 * (1 + 0.75e-8), rel=1e-15)
    assert mu2.imag == pytest.approx(1e4 * (1 - 13e-8 / 32), rel=1e-14)
    mu1, mu2, mu3 = th.cubic_roots(1e6)
    assert mu1.real == pytest.approx(1.0, abs=1e-6) and mu3.real == pytest.approx(-1.0, abs=1e-5)
    assert mu2.real == pytest.approx(-1 / (2 * (1e6 - 1)), rel=1e-5)  # small root, no cancellation
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError):
            th.cubic_roots(bad)


def test_small_gamma_expansion_corrected():
    ratios, ratios16 = [], []
    for G in (1e-2, 1e-3, 1e-4, 1e-5):
        ex = th.cubic_roots(G)
        ap = th.small_Gamma_roots(G)
        err_im = abs(ap[1].imag - ex[1].imag) / ex[1].imag
        err_mu1 = abs(ap[0].real - ex[0].real) / ex[0].real
        err16 = abs((1 - 13 * G / 16) / math.sqrt(G) - ex[1].imag) / ex[1].imag
        assert err_im < 0.07 * G**2 and err_mu1 < 0.2 * G**2
        assert abs(ap[1].real - ex[1].real) < 0.2 * G**2
        ratios.append(err_im / G**2)
        ratios16.append(err16 / G)
    # corrected: error/Gamma^2 tends to a constant; paper's 13/16: error/Gamma -> 13/32 (first order)
    assert ratios[-1] == pytest.approx(ratios[-2], rel=0.02)
    assert ratios16[-1] == pytest.approx(13 / 32, rel=1e-3)


# ----------------------------------------------------------------------------- linear solution
@settings(max_examples=60, deadline=None)
@given(log_gamma_pair, st.floats(-5.0, 5.0))
def test_general_solver_reproduces_closed_form(G, w):
    mu, a = th.linear_coefficients(G, 0.0, w, 0.0)
    mu_c, a_c = th.closed_form_coefficients(G, w)
    np.testing.assert_allclose(a, a_c, rtol=1e-9, atol=1e-12 * (abs(w) + 1e-300) * max(1.0, G**-0.5))
    # and the Newton-basis evaluation agrees with sum a_k s^mu_k
    t0_ = 3.0
    t = np.array([0.0, 1.0, 30.0, 300.0])
    s = 1 + t / t0_
    direct = np.real(sum(ak * s**mk for ak, mk in zip(a_c, mu_c)))
    np.testing.assert_allclose(th.linear_solution(t, G, t0_, 0.0, w / t0_), direct,
                               rtol=1e-8, atol=1e-10 * (abs(w) + 1e-300) * np.max(s))


def _eq7_residual(G, t0_, xi0, v0, a0, s):
    """Residual of eq. 7 from the Newton basis derivatives computed independently by finite
    differences of the returned solution (5-point stencil in s, step a fraction of the local
    oscillation period s 2 pi / Im mu2)."""
    h = s * min(1e-2, 0.05 / max(th.cubic_roots(G)[1].imag, 1e-300))
    f = lambda ss: th.linear_solution((ss - 1) * t0_, G, t0_, xi0, v0, a0)
    d1 = (f(s - 2 * h) - 8 * f(s - h) + 8 * f(s + h) - f(s + 2 * h)) / (12 * h)
    d2 = (-f(s - 2 * h) + 16 * f(s - h) - 30 * f(s) + 16 * f(s + h) - f(s + 2 * h)) / (12 * h * h)
    d3 = (f(s + 2 * h) - 2 * f(s + h) + 2 * f(s - h) - f(s - 2 * h)) / (2 * h**3)
    res = 2 * G * s**3 * d3 + 6 * G * s**2 * d2 + 2 * s * d1 - f(s)
    scale = np.abs(2 * G * s**3 * d3) + np.abs(6 * G * s**2 * d2) + np.abs(2 * s * d1) + np.abs(f(s))
    return res, scale


def test_linear_solution_solves_eq7_and_initial_data():
    for G in (6.2205e-3, 0.3, GC, 5.0):
        t0_, xi0, v0, a0 = 1417.6, 1.5, 2e-3, 3e-7
        res, scale = _eq7_residual(G, t0_, xi0, v0, a0, np.array([1.5, 3.0, 10.0]))
        assert np.all(np.abs(res) < 2e-3 * scale)
        assert th.linear_solution(0.0, G, t0_, xi0, v0, a0) == pytest.approx(xi0, rel=1e-12)
        assert th.linear_velocity(0.0, G, t0_, xi0, v0, a0) == pytest.approx(v0, rel=1e-10)
        # velocity against a central difference
        t = 2000.0
        h = 1e-2
        fd = (th.linear_solution(t + h, G, t0_, xi0, v0, a0) - th.linear_solution(t - h, G, t0_, xi0, v0, a0)) / (2 * h)
        assert th.linear_velocity(t, G, t0_, xi0, v0, a0) == pytest.approx(fd, rel=1e-6)


def test_linear_solution_continuous_across_threshold():
    t = np.array([10.0, 100.0, 1e3])
    vals = [th.linear_solution(t, G, 1.0, 0.3, 1.0) for G in (GC * (1 - 1e-7), GC, GC * (1 + 1e-7))]
    np.testing.assert_allclose(vals[0], vals[1], rtol=1e-6)
    np.testing.assert_allclose(vals[2], vals[1], rtol=1e-6)


def test_consistent_initial_acceleration():
    G, t0_ = 0.05, 100.0
    d = th.linear_initial_data(2.0, 0.01, G, t0_)
    assert d == pytest.approx((2.0, 1.0, -2.0 / (2 * G)))
    # a temperature asymmetry theta_1(0) shifts xi''(1) by Lx theta10/(4 Gamma T0)
    d2 = th.linear_initial_data(2.0, 0.01, G, t0_, theta10=0.1, Lx=100.0, T0=1.0)
    assert d2[2] - d[2] == pytest.approx(100.0 * 0.1 / (4 * G))
    with pytest.raises(ValueError):
        th.linear_initial_data(2.0, 0.01, G, t0_, theta10=0.1)
    # default a0 = None is the consistent value; theta_1(0) then vanishes
    assert th.linear_theta(0.0, G, t0_, 100.0, 1.0, 2.0, 0.01) == pytest.approx(0.0, abs=1e-15)
    assert th.linear_theta(0.0, G, t0_, 100.0, 1.0, 2.0, 0.01, a0=0.0) != pytest.approx(0.0, abs=1e-6)


def test_linear_theta_matches_eq5_with_xi0_correction():
    from scipy.integrate import cumulative_trapezoid

    G, Lx, T0, g = 0.05, 100.0, 1.3, 0.07
    tz = th.t0(Lx, g, T0)
    xi0, v0 = 2.0, 0.01
    t = np.linspace(0.0, 3 * tz, 40001)
    xi = th.linear_solution(t, G, tz, xi0, v0)
    T = th.symmetric_temperature(t, T0, g, Lx)
    integral = cumulative_trapezoid(xi, t, initial=0.0)
    eq5 = -(2 / Lx) * T * xi + 2 * xi0 * T**1.5 / (Lx * math.sqrt(T0)) + 6 * g / Lx**2 * T**1.5 * integral
    theta = th.linear_theta(t, G, tz, Lx, T0, xi0, v0)
    assert np.max(np.abs(eq5 - theta)) < 1e-7 * np.max(np.abs(theta))
    # without the correction term eq. 5 is off by O(xi0 T^(3/2)/Lx)
    assert np.max(np.abs(eq5 - 2 * xi0 * T**1.5 / (Lx * math.sqrt(T0)) - theta)) > 1e-3 * np.max(np.abs(theta))


def test_linear_theta_satisfies_energy_equation():
    """Linearised eq. 2 (eq. 4, first line): d/dt[T xi + (Lx/2) theta_1] = -(3/2) gamma sqrt(T) theta_1."""
    G, Lx, T0, g = 0.2, 100.0, 1.0, 0.1
    tz = th.t0(Lx, g, T0)
    args = (G, tz, 1.0, 0.003)
    t = np.array([50.0, 500.0, 5000.0])
    h = 1e-2
    def u(tt):
        return th.symmetric_temperature(tt, T0, g, Lx) * th.linear_solution(tt, *args) + 0.5 * Lx * th.linear_theta(tt, G, tz, Lx, T0, 1.0, 0.003)
    lhs = (u(t + h) - u(t - h)) / (2 * h)
    rhs = -1.5 * g * np.sqrt(th.symmetric_temperature(t, T0, g, Lx)) * th.linear_theta(t, G, tz, Lx, T0, 1.0, 0.003)
    np.testing.assert_allclose(lhs, rhs, rtol=1e-5)


def test_linear_solution_errors():
    with pytest.raises(ValueError):
        th.linear_solution(1.0, 0.0, 10.0, 0.0, 1.0)
    with pytest.raises(ValueError):
        th.linear_solution(1.0, 0.1, math.inf, 0.0, 1.0)
    with pytest.raises(ValueError):
        th.linear_solution(-20.0, 0.1, 10.0, 0.0, 1.0)


# ----------------------------------------------------------------------------- eq. 8
def test_eq8_close_to_exact_at_fig1():
    N, alpha, M, Lx, Ly, T0, v = 100, 0.99, 2000.0, 100.0, 50.0, 1.0, 1e-3
    g = th.gamma_i(N, alpha, Ly)
    G = th.Gamma(M, g, N)
    tz = th.t0(Lx, g, T0)
    t = np.linspace(0.0, 1e7, 20001)
    ex = th.linear_solution(t, G, tz, 0.0, v)
    e8 = th.eq8_xi(t, G, tz, v, alpha, M, T0, Lx, Ly)
    err = np.max(np.abs(e8 - ex)) / np.max(np.abs(ex))
    # measured: 2.48% of max|xi| over [0, 1e7]; mostly the growth exponent 1/2 vs mu1 = 0.502336
    assert 0.015 < err < 0.03
    # at t = 1e7 the oscillation has died out (relative amplitude ~1%): the error is that of the
    # growing term, (3/2) Gamma s^(1/2) against a1 s^mu1
    mu, a = th.closed_form_coefficients(G, tz * v)
    s_end = 1 + 1e7 / tz
    expected = 1.5 * G * tz * v * s_end**0.5 / (a[0].real * s_end ** mu[0].real) - 1
    assert expected == pytest.approx(-0.0236, abs=5e-4)
    assert (e8[-1] - ex[-1]) / ex[-1] == pytest.approx(expected, abs=0.003)
    assert th.eq8_xi(0.0, G, tz, v, alpha, M, T0, Lx, Ly) == pytest.approx(0.0, abs=1e-3 * np.max(np.abs(ex)))


def test_eq8_converges_as_gamma_to_zero():
    errs = []
    for G in (3e-2, 6.2205e-3, 1e-3):
        g = th.gamma_i(100, 0.99, 50.0)
        M = 16 * 100 * G / g**2
        tz = th.t0(100.0, g, 1.0)
        s = np.logspace(0, math.log10(7000), 20001)
        t = (s - 1) * tz
        ex = th.linear_solution(t, G, tz, 0.0, 1.0)
        e8 = th.eq8_xi(t, G, tz, 1.0, 0.99, M, 1.0, 100.0, 50.0)
        errs.append(np.max(np.abs(e8 - ex)) / np.max(np.abs(ex)))
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 0.01 and errs[0] > 0.08


# ----------------------------------------------------------------------------- spacing of maxima
@settings(max_examples=100, deadline=None)
@given(st.floats(min_value=-8.0, max_value=math.log10(2.5)).map(lambda e: 10.0**e))
def test_gamma_from_spacing_round_trip(G):
    d = th.oscillation_period_ln_s(G)
    assert th.gamma_from_spacing(d) == pytest.approx(G, rel=1e-10)


def test_spacing_monotone_and_bias():
    Gs = np.logspace(-6, math.log10(GC * 0.999), 200)
    ims = np.array([th.cubic_roots(G)[1].imag for G in Gs])
    assert np.all(np.diff(ims) < 0)
    assert th.oscillation_period_ln_s(GC * 1.01) == math.inf
    G = 6.2205e-3
    d = th.oscillation_period_ln_s(G)
    naive = (d / (2 * math.pi)) ** 2
    bias = naive / G - 1
    assert 0.004 < bias < 0.006 and bias == pytest.approx(13 * G / 16, rel=0.02)
    with pytest.raises(ValueError):
        th.gamma_from_spacing(0.0)


# ----------------------------------------------------------------------------- eq. 9 collapse
COLLAPSE = dict(N1=100, gamma1=th.gamma_i(100, 0.99, 50.0), M=2000.0, T10=0.37, F=0.9)


def test_collapse_parabola_solves_eqs_2_3():
    p = COLLAPSE
    tc = th.collapse_tc(**p)
    t = np.linspace(0.0, 0.95 * tc, 11)
    x, v, T1 = th.collapse_solution(t, **p)
    # exact derivative of T1 = T10 (1 - t/tc)^2
    dT1 = -2.0 * p["T10"] * (1 - t / tc) / tc
    res_energy = v * T1 + x * dT1 + p["gamma1"] * T1**1.5
    assert np.max(np.abs(res_energy)) < 1e-12 * np.max(p["gamma1"] * T1**1.5)
    # x is quadratic and v linear in t: central differences are exact up to rounding
    h = 1e-3 * tc
    xp, vp, _ = th.collapse_solution(t[:-1] + h, **p)
    xm, vm, _ = th.collapse_solution(t[:-1] - h, **p)
    np.testing.assert_allclose((xp - xm) / (2 * h), v[:-1], rtol=1e-9)
    acc = (vp - vm) / (2 * h)
    res_piston = p["M"] * acc - (p["N1"] * T1[:-1] / x[:-1] - p["F"])
    assert np.max(np.abs(res_piston)) < 1e-9 * p["F"]
    # initial data: x(0) = (1 - 2 Gamma_1) N1 T1(0)/F = gamma1 t_c sqrt(T1(0))/4, v(0) = -gamma1 sqrt(T1(0))/2
    x0, v0 = th.collapse_initial_data(**p)
    G1 = th.Gamma(p["M"], p["gamma1"], p["N1"])
    assert x0 == pytest.approx((1 - 2 * G1) * p["N1"] * p["T10"] / p["F"], rel=1e-14)
    assert x0 == pytest.approx(p["gamma1"] * tc * math.sqrt(p["T10"]) / 4, rel=1e-13)
    assert (x[0], v[0]) == pytest.approx((x0, v0), rel=1e-14)
    assert v0 == -p["gamma1"] * math.sqrt(p["T10"]) / 2
    xa, va, Ta = th.collapse_solution(np.array([tc, 1.1 * tc]), **p)
    assert xa[0] == pytest.approx(0.0, abs=1e-12) and math.isnan(xa[1])


def test_collapse_conditions():
    g1 = th.gamma_i(100, 0.85, 50.0)  # fig. 2b: Gamma_1 = 1.2096 > 1/2
    assert not th.collapse_valid(1.2096) and th.collapse_valid(0.49) and not th.collapse_valid(0.5)
    with pytest.raises(ValueError, match="Gamma_1"):
        th.collapse_tc(100, g1, 2000.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="Gamma_1"):
        th.collapse_initial_data(100, g1, 2000.0, 1.0, 1.0)
    with pytest.raises(ValueError):
        th.collapse_solution(0.0, 100, g1, 2000.0, 1.0, 1.0)
    with pytest.raises(ValueError):
        th.collapse_tc(100, 0.07, 2000.0, 1.0, 0.0)
    # elastic gas: no collapse, equilibrium x = N1 T / F
    assert th.collapse_tc(100, 0.0, 2000.0, 1.0, 2.0) == math.inf
    x, v, T = th.collapse_solution(5.0, 100, 0.0, 2000.0, 1.0, 2.0)
    assert (x, v, T) == (50.0, 0.0, 1.0)


def test_collapse_frequency_from_linearisation():
    """Perturbations (t_c - t)^lambda about eq. 9 obey (lambda+1)(4 - lambda^2 - 2/Gamma_1) = 0.
    Check by building the linearised system numerically: with tau = t_c - t, x = c tau^2 (1 + e),
    T = k tau^2 (1 + th): d/dtau[tau^4 (e + th)] = 6 tau^3 th and
    (lambda+2)(lambda+1) e = (th - e)/Gamma_1, so det of the 2x2 system in (e, th) vanishes."""
    G1 = 0.07466
    w = math.sqrt(2 / G1 - 4)
    lam = 1j * w
    A = np.array([[lam + 4, lam + 4 - 6], [(lam + 2) * (lam + 1) + 1 / G1, -1 / G1]])
    assert abs(np.linalg.det(A)) < 1e-10 * np.abs(A).max() ** 2
    assert abs(np.linalg.det(np.array([[3.0, -3.0], [1 / G1, -1 / G1]]))) < 1e-12  # lambda = -1 (t_c shift)
    # and no other purely imaginary lambda: det(lambda) is a cubic with these three roots
    lam_other = 1j * (w * 1.01)
    B = np.array([[lam_other + 4, lam_other - 2], [(lam_other + 2) * (lam_other + 1) + 1 / G1, -1 / G1]])
    assert abs(np.linalg.det(B)) > 1e-3 * np.abs(B).max() ** 2
    assert th.collapse_frequency(90.0, 100.0, G1) == pytest.approx(w / 10.0)
    with pytest.raises(ValueError):
        th.collapse_frequency(0.0, 1.0, 0.6)


def test_inertial_beta():
    assert round(th.inertial_beta(1.2096), 3) == 1.071
    assert th.inertial_beta(0.5) == pytest.approx(2.0)
    assert th.inertial_beta(9 / 16) == pytest.approx(4 / 3)  # where the quadratic's leading coefficient vanishes
    assert th.inertial_beta(1e8) == pytest.approx(1.0, abs=1e-8)
    with pytest.raises(ValueError):
        th.inertial_beta(0.3)


@settings(max_examples=100, deadline=None)
@given(st.floats(min_value=math.log10(0.5001), max_value=6.0).map(lambda e: 10.0**e))
def test_inertial_beta_root_is_physical(G1):
    b = th.inertial_beta(G1)
    assert 1.0 < b <= 2.0
    assert b * (b - 1) / (3 * b - 2) ** 2 == pytest.approx(1 / (16 * G1), rel=1e-9)
    # the other root of (1 - 9r) b^2 - (1 - 12r) b - 4r = 0 (product -4r/(1 - 9r)) is unphysical:
    # negative for Gamma_1 > 9/16, above 2 (constant force not negligible) for 1/2 < Gamma_1 < 9/16
    r = 1 / (16 * G1)
    if abs(1 - 9 * r) > 1e-6:
        other = -4 * r / ((1 - 9 * r) * b)
        assert other * (other - 1) / (3 * other - 2) ** 2 == pytest.approx(r, rel=1e-6)
        assert other < 0 if G1 > 9 / 16 else other >= 2 - 1e-6


def test_inertial_power_law_solves_eqs_2_3_without_force():
    """x = c tau^beta, T = k tau^(2 beta - 2) with c (3 beta - 2) = gamma1 sqrt(k): residuals vanish."""
    N1, M, G1 = 100, 2000.0, 1.2096
    g1 = math.sqrt(16 * N1 * G1 / M)
    b = th.inertial_beta(G1)
    k = 0.3
    c = g1 * math.sqrt(k) / (3 * b - 2)
    tau = np.array([0.5, 2.0, 10.0])
    x, T = c * tau**b, k * tau ** (2 * b - 2)
    # d/dt = -d/dtau
    energy = -(b + 2 * b - 2) * c * k * tau ** (3 * b - 3) + g1 * T**1.5
    piston = M * c * b * (b - 1) * tau ** (b - 2) - N1 * T / x
    assert np.max(np.abs(energy)) < 1e-12 * np.max(g1 * T**1.5)
    assert np.max(np.abs(piston)) < 1e-12 * np.max(N1 * T / x)


def test_linear_validity():
    assert th.linear_validity(5.0, 100.0) == 0.1
    np.testing.assert_allclose(th.linear_validity(np.array([-50.0, 0.0]), 100.0), [1.0, 0.0])


# ----------------------------------------------------------------------------- summary
def _cfg(**kw):
    base = dict(N1=100, N2=100, alpha=0.99, M=2000.0, Lx=100.0, Ly=50.0, T1=1.0, T2=1.0,
                sigma=1.0, m=1.0, x0=50.0, v0=0.0, P2=None, t_end=1e7)
    base.update(kw)
    return SimpleNamespace(**base)


def test_summary_symmetric_fig1():
    d = th.summary(_cfg(v0=0.05))
    json.dumps(d, allow_nan=False)
    assert round(d["Gamma"], 7) == 6.2205e-3 and round(d["t0"], 1) == 1417.6
    assert d["complex_pair"] is True and d["symmetric"] is True
    assert d["roots"][0][0] == pytest.approx(0.5023362736, rel=1e-9)
    assert d["period_ln_s"] == pytest.approx(2 * math.pi / 12.647046, rel=1e-6)
    assert d["linear_validity_initial"] == 0.0
    xi_end = th.linear_solution(1e7, d["Gamma"], d["t0"], 0.0, 0.05)
    assert d["xi_linear_t_end"] == pytest.approx(xi_end, rel=1e-12)
    assert d["linear_validity_t_end"] == pytest.approx(abs(xi_end) / 50.0, rel=1e-12)
    assert d["linear_validity_t_end"] > 1  # a thermal kick v ~ 0.05 leaves the linear regime by 1e7
    text = th.format_summary(d)
    assert "Gamma" in text and "t0" in text and "time" in text
    lines = text.splitlines()
    colon = {ln.index(" : ") for ln in lines if " : " in ln}
    assert len(colon) == 1  # aligned


def test_summary_with_real_config():
    cfg = pytest.importorskip("piston_cli.config").from_dict(
        dict(N1=50, N2=20, alpha=0.95, M=2000, Lx=100.0, Ly=50.0, T1=1.0, T2=1.0, t_end=1e6))
    d = th.summary(cfg)
    json.dumps(d, allow_nan=False)
    assert d["symmetric"] is False and d["Gamma"] is None
    assert round(d["Gamma_1"], 5) == 0.07466 and round(d["Gamma_2"], 5) == 0.02986


def test_summary_degenerate_cases():
    for cfg in (_cfg(M=math.inf), _cfg(alpha=1.0), _cfg(N1=0, N2=0), _cfg(N2=0), _cfg(x0=math.nan)):
        d = th.summary(cfg)
        json.dumps(d, allow_nan=False)
        th.format_summary(d)
    d = th.summary(_cfg(alpha=1.0))
    assert d["t0"] == "inf" and d["Gamma"] == 0.0 and d["roots"] is None
    d = th.summary(_cfg(M=math.inf))
    assert d["Gamma"] == "inf" and d["roots"] is None and d["t0"] == pytest.approx(1417.56, rel=1e-5)
    d = th.summary(_cfg(N1=0, N2=0))
    assert d["Gamma_1"] is None and d["gamma1"] == 0.0


def test_summary_reservoir():
    g1 = th.gamma_i(100, 0.99, 50.0)
    F = 0.9
    x0, v0 = th.collapse_initial_data(100, g1, 2000.0, 1.0, F)
    d = th.summary(_cfg(N2=0, P2=F / 50.0, x0=x0, v0=v0))
    json.dumps(d, allow_nan=False)
    assert d["eq9_valid"] is True and d["eq9_matches_initial"] is True
    assert d["eq9_tc"] == pytest.approx(th.collapse_tc(100, g1, 2000.0, 1.0, F))
    assert d["F"] == pytest.approx(F)
    d = th.summary(_cfg(N2=0, P2=0.02, alpha=0.85))
    assert d["eq9_valid"] is False and round(d["inertial_beta"], 3) == 1.071 and d["eq9_tc"] is None
    d = th.summary(_cfg(N2=0, P2=0.02, alpha=1.0))
    assert d["eq9_tc"] == "inf"
    assert "inertial" in th.format_summary(th.summary(_cfg(N2=0, P2=0.02, alpha=0.85)))
