"""Closed-form results of the macroscopic theory (Brito, Renne & Van den Broeck, EPL 70, 29 (2005)).

Every function is pure (no state, no I/O). Equation numbers refer to the paper; "theory.md N"
refers to section N of docs/theory.md, which corrects the paper where it is wrong (its section 5).

Units: k_B = 1. Lengths in sigma, masses in m, temperatures in units of k_B T (energy), time in
sigma * sqrt(m / k_B T) for the unit temperature of the run. Parameters ``sigma`` and ``m`` are
the disk diameter and mass in those units (1 by default).

Conventions used below:

* ``gamma_i = A (1 - alpha^2) N_i / Ly`` with ``A = sqrt(pi) sigma sqrt(k_B/m)`` (eq. 2).
* ``Gamma = M gamma^2 / (16 N k_B)`` (after eq. 6); ``t0 = Lx / (gamma sqrt(T0))``;
  ``s = 1 + t / t0`` (dimensionless time of eq. 6).
* ``xi = x - Lx/2`` is the piston displacement from the middle; ``theta_1 = T1 - T(t)`` with
  ``T(t)`` the symmetric cooling solution, and ``theta_2 = -theta_1`` in the linear theory.
* Derivatives written ``xi'(1)``, ``xi''(1)`` are with respect to s, at s = 1 (t = 0).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from piston_cli import hard_disks
from piston_cli.kinetics import piston_face_loss_rate  # noqa: F401 (re-exported; docs/theory.md 10)

# scipy.optimize (brentq) is imported in the two root finders that use it: ~0.3 s of import that
# the closed forms (gamma, Gamma, t0, eq. 9) do not need.

__all__ = [
    "A_const",
    "gamma_i",
    "Gamma",
    "Gamma_from_params",
    "t0",
    "symmetric_temperature",
    "piston_face_loss_rate",
    "piston_cooling_temperature",
    "cubic_residual",
    "cubic_roots",
    "complex_pair_threshold",
    "small_Gamma_roots",
    "linear_initial_data",
    "linear_coefficients",
    "closed_form_coefficients",
    "linear_solution",
    "linear_velocity",
    "linear_theta",
    "eq8_xi",
    "oscillation_period_ln_s",
    "gamma_from_spacing",
    "collapse_valid",
    "collapse_tc",
    "collapse_initial_data",
    "collapse_solution",
    "collapse_frequency",
    "inertial_beta",
    "linear_validity",
    "summary",
    "format_summary",
]

# --------------------------------------------------------------------------------------------
# Constants and rates (eqs. 1-2, 6)


def A_const(sigma: float = 1.0, m: float = 1.0) -> float:
    """Haff-law constant A = sqrt(pi) sigma sqrt(k_B / m) (paper, text before eq. 1; defined in
    hard_disks.haff_constant).

    Units: sigma (length) * sqrt(k_B/m); with k_B = 1, A has units length / sqrt(mass).
    """
    return hard_disks.haff_constant(sigma, m)


def gamma_i(N: float, alpha: float, Ly: float, sigma: float = 1.0, m: float = 1.0) -> float:
    """Cooling constant gamma_i = A (1 - alpha^2) N_i / Ly of chamber i (eq. 2).

    Enters d(x_i T_i)/dt = -gamma_i T_i^(3/2). Units: length / (time sqrt(energy)), i.e.
    [gamma sqrt(T)] = length / time. Zero for N_i = 0 or alpha = 1 (no dissipation).
    """
    return A_const(sigma, m) * (1.0 - alpha * alpha) * N / Ly


def Gamma(M: float, gamma: float, N: float) -> float:
    """Dimensionless piston parameter Gamma = M gamma^2 / (16 N k_B) (paper, after eq. 6).

    M in units of m, gamma from :func:`gamma_i`, N the number of disks of the chamber (per side
    in the symmetric case). gamma = 0 (alpha = 1) gives Gamma = 0 for any M. M = inf gives inf.
    Raises ValueError for N <= 0 (no gas: Gamma undefined).
    """
    if not N > 0:
        raise ValueError(f"Gamma: N = {N}: needs at least one disk (Gamma = M gamma^2 / (16 N) is undefined)")
    if gamma == 0.0:
        return 0.0
    return M * gamma * gamma / (16.0 * N)


def Gamma_from_params(N: float, alpha: float, M: float, Lx: float, Ly: float,
                      sigma: float = 1.0, m: float = 1.0) -> float:
    """Gamma from the physical parameters: M gamma^2/(16 N) with gamma = A (1 - alpha^2) N / Ly.

    Equals the paper's second form pi (1 - alpha^2)^2 n Lx M sigma^2 / (32 Ly m) with
    n = 2N/(Lx Ly) (after eq. 6); Lx cancels. N is the number of disks per chamber.
    Dimensionless.
    """
    return Gamma(M, gamma_i(N, alpha, Ly, sigma, m), N)


def t0(Lx: float, gamma: float, T0: float) -> float:
    """Cooling time t0 = Lx / (gamma sqrt(T0)) (eq. 8; s = 1 + t/t0). inf when gamma = 0.

    Units: time (sigma sqrt(m / k_B T) for unit T).
    """
    if gamma == 0.0:
        return math.inf
    return Lx / (gamma * math.sqrt(T0))


def symmetric_temperature(t, T0: float, gamma: float, Lx: float):
    """Exact symmetric cooling T(t) = T0 (1 + gamma sqrt(T0) t / Lx)^(-2) (text before eq. 4).

    Piston at rest at Lx/2, both chambers at T(t); an exact solution of eqs. 2-3 for N1 = N2.
    Units: energy (k_B = 1). Accepts scalars or arrays for t.
    """
    t = np.asarray(t, dtype=float)
    out = T0 * (1.0 + gamma * math.sqrt(T0) * t / Lx) ** -2
    return float(out) if out.ndim == 0 else out


# --------------------------------------------------------------------------------------------
# An inelastic piston (docs/theory.md, "An inelastic piston")


def piston_cooling_temperature(t, T0: float, alpha_p: float, X: float, m: float = 1.0):
    """Elastic ideal gas in a chamber of length X cooled only by an inelastic fixed face.

    N dT/dt = -piston_face_loss_rate(alpha_p, N / (X Ly), T, Ly, m) is dT/dt = -c T^(3/2) with
    c = (1 - alpha_p) sqrt(2 / (pi m)) / X, so T(t) = T0 (1 + c sqrt(T0) t / 2)^(-2) (a Haff
    law whose rate falls as 1/X). Units: energy. Accepts scalars or arrays for t.
    """
    c = (1.0 - alpha_p) * math.sqrt(2.0 / (math.pi * m)) / X
    out = T0 * (1.0 + 0.5 * c * math.sqrt(T0) * np.asarray(t, dtype=float)) ** -2
    return float(out) if out.ndim == 0 else out


# --------------------------------------------------------------------------------------------
# The characteristic cubic 2 Gamma mu^3 + 2 (1 - Gamma) mu - 1 = 0 (eq. 7)


def _check_Gamma(G: float, name: str = "Gamma") -> float:
    G = float(G)
    if not (G > 0.0 and math.isfinite(G)):
        raise ValueError(f"{name} = {G}: must be positive and finite for the linear theory (eq. 7)")
    return G


def cubic_residual(mu, Gamma: float):
    """p(mu) = 2 Gamma mu^3 + 2 (1 - Gamma) mu - 1 (indicial polynomial of eq. 7)."""
    mu = np.asarray(mu)
    return 2.0 * Gamma * mu**3 + 2.0 * (1.0 - Gamma) * mu - 1.0


def cubic_roots(Gamma: float) -> tuple[complex, complex, complex]:
    """Exact roots (mu1, mu2, mu3) of 2 Gamma mu^3 + 2 (1 - Gamma) mu - 1 = 0 (eq. 7).

    mu1 is the unique positive real root (it lies in (0, 1) for every Gamma > 0, since p(0) = -1
    and p(1) = 1): found by a bracketed solver and Newton-polished, so there is no cancellation as
    Gamma -> 0 where the cubic degenerates to 2 mu - 1 = 0. The other two follow by deflation with
    Vieta (no mu^2 term): mu2 + mu3 = -mu1, mu2 mu3 = 1/(2 Gamma mu1), so Re mu2 = -mu1/2 exactly.

    For 0 < Gamma < :func:`complex_pair_threshold` (2.646868...), mu3 = conj(mu2) with
    Im mu2 > 0. Beyond, all three are real and mu1 > 0 > mu2 > mu3 (mu2 the one closer to 0).
    Returned as numpy complex128 values; robust for Gamma in [1e-8, 1e6] and beyond.
    Dimensionless.
    """
    G = _check_Gamma(Gamma)

    def p(mu):
        return 2.0 * G * mu**3 + 2.0 * (1.0 - G) * mu - 1.0

    from scipy.optimize import brentq

    mu1 = brentq(p, 0.0, 1.0, xtol=1e-300, rtol=1e-15, maxiter=500)
    for _ in range(2):  # Newton polish (p' > 0 at the positive root)
        dp = 6.0 * G * mu1 * mu1 + 2.0 * (1.0 - G)
        if dp <= 0.0:
            break
        step = p(mu1) / dp
        mu1 -= step
        if abs(step) <= 1e-17 * mu1:
            break
    prod = 1.0 / (2.0 * G * mu1)  # mu2 * mu3
    half = -0.5 * mu1  # Re of the pair / half their sum
    disc = half * half - prod
    if disc < 0.0:
        im = math.sqrt(prod - half * half)
        mu2 = complex(half, im)
        mu3 = complex(half, -im)
    else:
        big = half - math.sqrt(disc)  # larger in magnitude (both negative): no cancellation
        small = prod / big
        mu2, mu3 = complex(small, 0.0), complex(big, 0.0)
    return np.complex128(mu1), np.complex128(mu2), np.complex128(mu3)


def complex_pair_threshold() -> float:
    """Critical Gamma_c = 2.646868... below which eq. 7 has a complex pair (theory.md 3).

    The discriminant of a mu^3 + c mu + d (a = 2 Gamma, c = 2(1 - Gamma), d = -1) is
    Delta = -4 a c^3 - 27 a^2 d^2 = -4 Gamma [16 (1 - Gamma)^3 + 27 Gamma]; Delta < 0 (complex
    pair) iff 16 (Gamma - 1)^3 < 27 Gamma. With y = Gamma - 1 the boundary is the depressed cubic
    y^3 - (27/16) y - 27/16 = 0, whose single real root is (Cardano)
    y = (3/4) [cbrt(2 + sqrt 3) + cbrt(2 - sqrt 3)]. The paper's "0 < Gamma < 1" is incomplete.
    Dimensionless.
    """
    p = q = -27.0 / 16.0
    r = math.sqrt(q * q / 4.0 + p**3 / 27.0)
    return 1.0 + np.cbrt(-q / 2.0 + r) + np.cbrt(-q / 2.0 - r)


def small_Gamma_roots(Gamma: float) -> tuple[complex, complex, complex]:
    """Small-Gamma expansion of the roots, with the corrected imaginary part (theory.md 3).

    mu1 ~ (1/2)(1 + 3 Gamma/4), mu2 = conj(mu3) ~ -(1/4)(1 + 3 Gamma/4) + i Gamma^(-1/2)(1 - 13 Gamma/32).
    The paper prints 13/16 (typo): Im^2 = 1/(2 Gamma mu1) - mu1^2/4 = Gamma^-1 (1 - 13 Gamma/16 + ...),
    whose square root has 13/32. Relative errors are O(Gamma^2). Dimensionless.
    """
    G = _check_Gamma(Gamma)
    mu1 = 0.5 * (1.0 + 0.75 * G)
    mu2 = complex(-0.25 * (1.0 + 0.75 * G), (1.0 - 13.0 * G / 32.0) / math.sqrt(G))
    return np.complex128(mu1), np.complex128(mu2), np.complex128(mu2.conjugate())


# --------------------------------------------------------------------------------------------
# Exact linear solution (eqs. 4-7, theory.md 3)


def linear_initial_data(xi0: float, v0: float, Gamma: float, t0: float,
                        theta10: float = 0.0, Lx: float | None = None,
                        T0: float | None = None) -> tuple[float, float, float]:
    """Initial data (xi(1), xi'(1), xi''(1)) in s of eq. 7 consistent with eqs. 4-5.

    From the piston equation (eq. 4, second line) at t = 0, written in s:
    2 Gamma xi''(1) = Lx theta_1(0) / (2 T0) - xi(1), so
        xi(1) = xi0,  xi'(1) = t0 v0,  xi''(1) = -xi0/(2 Gamma) + Lx theta10 / (4 Gamma T0).
    With theta10 = 0 (the paper's theta_i(0) = 0) this is theory.md 3: xi''(1) = -xi0/(2 Gamma),
    and the paper's xi''(1) = 0 holds only for xi0 = 0. A nonzero theta10 = T1(0) - T(0)
    (= T(0) - T2(0), antisymmetric) needs Lx and T0 (the reference temperature at t = 0).
    xi0 in sigma, v0 in sigma per time unit, t0 in time units; returns lengths.
    """
    G = _check_Gamma(Gamma)
    d2 = -xi0 / (2.0 * G)
    if theta10 != 0.0:
        if Lx is None or T0 is None:
            raise ValueError("linear_initial_data: theta10 != 0 needs Lx and T0")
        d2 += Lx * theta10 / (4.0 * G * T0)
    return float(xi0), float(t0 * v0), float(d2)


def linear_coefficients(Gamma: float, xi1: float, dxi1: float, d2xi1: float):
    """Roots mu_k and coefficients a_k of xi(s) = sum_k a_k s^mu_k for given xi(1), xi'(1), xi''(1).

    Solves the 3x3 (Vandermonde-like) system sum a_k = xi1, sum a_k mu_k = dxi1,
    sum a_k mu_k (mu_k - 1) = d2xi1 (eq. 7 general solution). Ill-conditioned only at
    Gamma = Gamma_c where mu2 = mu3 (use :func:`linear_solution`, which handles that case).
    Returns (mu, a), two complex arrays of length 3; a has units of length.
    """
    mu = np.array(cubic_roots(Gamma), dtype=complex)
    V = np.vstack([np.ones(3), mu, mu * (mu - 1.0)])
    a = np.linalg.solve(V, np.array([xi1, dxi1, d2xi1], dtype=complex))
    return mu, a


def closed_form_coefficients(Gamma: float, w: float):
    """theory.md 3 closed form a_k = Gamma w (1 + mu_k) / (3 Gamma mu_k^2 + 1 - Gamma).

    For xi(1) = 0, xi'(1) = w (= t0 v), xi''(1) = 0. Returns (mu, a) like :func:`linear_coefficients`.
    """
    mu = np.array(cubic_roots(Gamma), dtype=complex)
    return mu, Gamma * w * (1.0 + mu) / (3.0 * Gamma * mu**2 + 1.0 - Gamma)


def _phi1(z):
    """(exp(z) - 1)/z for complex z, accurate at small |z|."""
    z = np.asarray(z, dtype=complex)
    out = np.empty_like(z)
    small = np.abs(z) < 1e-2
    zs = z[small]
    out[small] = 1.0 + zs / 2.0 * (1.0 + zs / 3.0 * (1.0 + zs / 4.0 * (1.0 + zs / 5.0)))
    zl = z[~small]
    out[~small] = np.expm1(zl) / zl
    return out


def _basis(s, mu):
    """Newton basis f1 = s^mu1, f2 = s^mu2, f3 = (s^mu3 - s^mu2)/(mu3 - mu2), and s f', s^2 f''.

    f3 tends to s^mu2 ln s when mu3 -> mu2 (Gamma -> Gamma_c), so the solution stays
    well-conditioned there. Returns three arrays of shape (3,) + s.shape.
    """
    mu1, mu2, mu3 = mu
    L = np.log(s).astype(complex)
    p1 = np.exp(mu1 * L)
    p2 = np.exp(mu2 * L)
    d = mu3 - mu2
    D = p2 * L * _phi1(d * L)
    f = np.stack([p1, p2, D])
    sf = np.stack([mu1 * p1, mu2 * p2, p2 + mu3 * D])
    s2f = np.stack([mu1 * (mu1 - 1.0) * p1, mu2 * (mu2 - 1.0) * p2,
                    mu3 * (mu3 - 1.0) * D + (mu2 + mu3 - 1.0) * p2])
    return f, sf, s2f


def _newton_coefficients(mu, xi1, dxi1, d2xi1):
    mu1, mu2, mu3 = mu
    # rows: value, s-derivative, second s-derivative at s = 1 of (f1, f2, f3)
    B = np.array([[1.0, 1.0, 0.0],
                  [mu1, mu2, 1.0],
                  [mu1 * (mu1 - 1.0), mu2 * (mu2 - 1.0), mu2 + mu3 - 1.0]], dtype=complex)
    return np.linalg.solve(B, np.array([xi1, dxi1, d2xi1], dtype=complex))


def _real(z, scale, what: str):
    """Real part of z, checking that the imaginary part cancels to rounding (relative 1e-8)."""
    im = np.abs(np.imag(z))
    tol = 1e-8 * np.maximum(scale, np.finfo(float).tiny)
    if np.any(im > tol):
        raise RuntimeError(f"{what}: imaginary part {np.max(im):.3g} does not cancel (scale {np.max(scale):.3g})")
    return np.real(z)


def _linear_eval(t, Gamma, t0_, xi0, v0, a0, theta10=0.0, Lx=None, T0=None):
    G = _check_Gamma(Gamma)
    if not (t0_ > 0.0 and math.isfinite(t0_)):
        raise ValueError(f"t0 = {t0_}: must be positive and finite (gamma = 0 has no linear dynamics)")
    t = np.asarray(t, dtype=float)
    s = 1.0 + t / t0_
    if np.any(s <= 0.0):
        raise ValueError("linear solution: needs t > -t0 (s = 1 + t/t0 > 0)")
    x1, dx1, d2x1 = linear_initial_data(xi0, v0, G, t0_, theta10, Lx, T0)
    if a0 is not None:
        d2x1 = float(a0) * t0_ * t0_
    mu = cubic_roots(G)
    c = _newton_coefficients(mu, x1, dx1, d2x1)
    f, sf, s2f = _basis(s, mu)
    return s, c, f, sf, s2f


def _scalar(x):
    return float(x) if np.ndim(x) == 0 else x


def linear_solution(t, Gamma: float, t0: float, xi0: float = 0.0, v0: float = 0.0,
                    a0: float | None = None):
    """Exact solution xi(t) = sum_k a_k s^mu_k of eq. 7, s = 1 + t/t0 (theory.md 3).

    Initial data at t = 0: xi(0) = xi0 (sigma), dxi/dt(0) = v0 (sigma/time), and
    d^2xi/dt^2(0) = a0; a0 = None (default) uses the value consistent with theta_i(0) = 0,
    a0 = -xi0/(2 Gamma t0^2) (theory.md 3; equals the paper's zero acceleration when xi0 = 0).
    Any other a0 corresponds to an initial antisymmetric temperature perturbation
    (see :func:`linear_initial_data`). To start from an MD state at time t_s, pass
    xi0 = x(t_s) - Lx/2, v0 = V(t_s), t0 computed with T0 = T(t_s), and t - t_s as time; the
    roots do not change (the reference state is self-similar).

    Evaluated in a Newton basis of the roots, so it stays accurate at Gamma = Gamma_c where
    mu2 = mu3; the imaginary part cancels (checked: RuntimeError otherwise). Returns a float or an
    array like t, in sigma.
    """
    s, c, f, sf, s2f = _linear_eval(t, Gamma, t0, xi0, v0, a0)
    terms = c[:, None] * f.reshape(3, -1)
    z = terms.sum(axis=0)
    out = _real(z, np.abs(terms).sum(axis=0), "linear_solution").reshape(s.shape)
    return _scalar(out)


def linear_velocity(t, Gamma: float, t0: float, xi0: float = 0.0, v0: float = 0.0,
                    a0: float | None = None):
    """Piston velocity dxi/dt = (1/t0) dxi/ds of :func:`linear_solution` (same arguments).

    Units: sigma per time unit.
    """
    s, c, f, sf, s2f = _linear_eval(t, Gamma, t0, xi0, v0, a0)
    terms = c[:, None] * sf.reshape(3, -1)
    z = terms.sum(axis=0) / (s.reshape(-1) * t0)
    out = _real(z, np.abs(terms).sum(axis=0) / (s.reshape(-1) * t0), "linear_velocity").reshape(s.shape)
    return _scalar(out)


def linear_theta(t, Gamma: float, t0: float, Lx: float, T0: float, xi0: float = 0.0,
                 v0: float = 0.0, a0: float | None = None):
    """Temperature perturbation theta_1(t) = -theta_2(t) of the linear theory (eq. 5, corrected).

    Eq. 5 with the xi(0) != 0 term of theory.md 3,
        theta_1 = -(2/Lx) T xi + 2 xi(0) T^(3/2) / (Lx sqrt T0) + (6 gamma / Lx^2) T^(3/2) int_0^t xi,
    is, along solutions of eq. 7, identical to the piston equation (eq. 4) solved for theta_1:
        theta_1 = (2 T0 / Lx) [xi / s^2 + 2 Gamma d^2xi/ds^2],
    which is what is evaluated (no quadrature). T0 is the reference temperature at t = 0. With the
    default a0 = None, theta_1(0) = 0. Units: energy (k_B = 1). T1 = T(t) + theta_1, T2 = T(t) - theta_1.
    """
    s, c, f, sf, s2f = _linear_eval(t, Gamma, t0, xi0, v0, a0)
    G = float(Gamma)
    sr = s.reshape(-1)
    terms = c[:, None] * (f.reshape(3, -1) / sr**2 + 2.0 * G * s2f.reshape(3, -1) / sr**2)
    z = (2.0 * T0 / Lx) * terms.sum(axis=0)
    out = _real(z, (2.0 * T0 / Lx) * np.abs(terms).sum(axis=0), "linear_theta").reshape(s.shape)
    return _scalar(out)


def eq8_xi(t, Gamma: float, t0: float, v: float, alpha: float, M: float, T0: float,
           Lx: float, Ly: float, sigma: float = 1.0, m: float = 1.0):
    """The paper's small-Gamma approximation, eq. 8 (for xi(0) = 0, v(0) = v, zero acceleration).

    xi ~ (3/32) A (1 - alpha^2) M v Lx / (k_B sqrt(T0) Ly)
         [ s^(1/2) - 2/(3 sqrt Gamma) s^(-1/4) cos(phi + ln(s)/sqrt Gamma) ],
    s = 1 + t/t0, tan(phi) = 2/(3 sqrt Gamma), 0 < phi < pi/2. Approximate (exponents and
    frequency to leading order in Gamma): use :func:`linear_solution` as the reference and this
    only to reproduce the paper's plots. Units: sigma.
    """
    G = _check_Gamma(Gamma)
    t = np.asarray(t, dtype=float)
    s = 1.0 + t / t0
    pref = 3.0 / 32.0 * A_const(sigma, m) * (1.0 - alpha**2) * M * v * Lx / (math.sqrt(T0) * Ly)
    phi = math.atan(2.0 / (3.0 * math.sqrt(G)))
    out = pref * (np.sqrt(s) - 2.0 / (3.0 * math.sqrt(G)) * s**-0.25
                  * np.cos(phi + np.log(s) / math.sqrt(G)))
    return _scalar(out)


def oscillation_period_ln_s(Gamma: float) -> float:
    """Spacing of successive maxima of xi versus ln s at late times: 2 pi / Im mu2 (theory.md 3).

    math.inf when Gamma >= Gamma_c (no complex pair: no oscillation). Dimensionless.
    """
    im = float(np.imag(cubic_roots(Gamma)[1]))
    return 2.0 * math.pi / im if im > 0.0 else math.inf


def gamma_from_spacing(delta_ln_s: float) -> float:
    """Invert a measured spacing of maxima in ln s for Gamma with the exact cubic (theory.md 3).

    Solves 2 pi / Im mu2(Gamma) = delta by brentq on (0, Gamma_c); Im mu2 decreases monotonically
    from inf (Gamma -> 0) to 0 (Gamma_c), so every delta > 0 has exactly one solution. The naive
    Gamma = (delta / 2 pi)^2 is biased high by ~13 Gamma/16 (0.5% at the fig. 1 Gamma).
    Dimensionless.
    """
    delta = float(delta_ln_s)
    if not (delta > 0.0 and math.isfinite(delta)):
        raise ValueError(f"delta_ln_s = {delta}: must be positive and finite")
    target = 2.0 * math.pi / delta
    gc = complex_pair_threshold()

    def f(G):
        return float(np.imag(cubic_roots(G)[1])) - target

    hi = gc
    lo = min((delta / (2.0 * math.pi)) ** 2, 0.5 * gc)
    while f(lo) <= 0.0:
        lo *= 0.25
        if lo < 1e-300:
            raise ValueError(f"delta_ln_s = {delta}: no Gamma found")
    if f(hi) >= 0.0:  # Im mu2(Gamma_c) is ~1e-8 from rounding: step just past the threshold
        hi = gc * (1.0 + 1e-9)
    from scipy.optimize import brentq

    return brentq(f, lo, hi, xtol=1e-300, rtol=1e-15, maxiter=500)


# --------------------------------------------------------------------------------------------
# Collapse under a constant force (eq. 9, theory.md 4)


def collapse_valid(Gamma_1: float) -> bool:
    """Whether eq. 9's parabolic collapse exists: Gamma_1 = M gamma_1^2 / (16 N1 k_B) < 1/2.

    (t_c > 0 requires 8 N1 k_B > M gamma_1^2.) Dimensionless.
    """
    return bool(0.0 <= Gamma_1 < 0.5)


def _collapse_check(N1, gamma1, M, T10, F):
    if not N1 > 0:
        raise ValueError(f"eq. 9: N1 = {N1}: needs gas in the collapsing chamber")
    if not F > 0:
        raise ValueError(f"eq. 9: F = {F}: the constant force on the piston must be positive")
    if not T10 > 0:
        raise ValueError(f"eq. 9: T1(0) = {T10}: must be positive")
    if gamma1 < 0:
        raise ValueError(f"eq. 9: gamma1 = {gamma1}: must be non-negative")
    G1 = 0.0 if gamma1 == 0.0 else M * gamma1 * gamma1 / (16.0 * N1)
    if not collapse_valid(G1):
        raise ValueError(
            f"eq. 9 does not apply: Gamma_1 = M gamma1^2/(16 N1) = {G1:.6g} >= 1/2, so t_c <= 0; "
            f"the collapse is inertial, x ~ (t_c - t)^beta with beta = inertial_beta(Gamma_1)"
        )
    return G1


def collapse_tc(N1: float, gamma1: float, M: float, T10: float, F: float) -> float:
    """Collapse time t_c = (8 N1 k_B - M gamma1^2) sqrt(T1(0)) / (2 gamma1 F) (eq. 9).

    F is the constant force on the piston (P2 Ly). inf for gamma1 = 0 (elastic gas: no collapse).
    Raises ValueError when Gamma_1 >= 1/2 (theory.md 4). Units: time.
    """
    _collapse_check(N1, gamma1, M, T10, F)
    if gamma1 == 0.0:
        return math.inf
    return (8.0 * N1 - M * gamma1 * gamma1) * math.sqrt(T10) / (2.0 * gamma1 * F)


def collapse_initial_data(N1: float, gamma1: float, M: float, T10: float, F: float) -> tuple[float, float]:
    """The only initial (x(0), v(0)) from which eq. 9 is the solution (theory.md 4).

    x(0) = (1 - 2 Gamma_1) N1 k_B T1(0) / F (= gamma1 t_c sqrt(T1(0)) / 4),
    v(0) = -gamma1 sqrt(T1(0)) / 2. Units: sigma, sigma per time. ValueError if Gamma_1 >= 1/2.
    """
    G1 = _collapse_check(N1, gamma1, M, T10, F)
    return (1.0 - 2.0 * G1) * N1 * T10 / F, -0.5 * gamma1 * math.sqrt(T10)


def collapse_solution(t, N1: float, gamma1: float, M: float, T10: float, F: float):
    """Eq. 9: T1 = T1(0)(1 - t/t_c)^2, x = gamma1 t_c T1 / (4 sqrt T1(0)), v = dx/dt.

    Exact solution of eqs. 2-3 with the right-hand force replaced by a constant F (> 0), valid for
    Gamma_1 < 1/2 (else ValueError) and the initial data of :func:`collapse_initial_data`.
    Returns (x, v, T1) like t; times after t_c give nan (the solution ends at the wall at t_c).
    Units: sigma, sigma per time, energy.
    """
    _collapse_check(N1, gamma1, M, T10, F)
    t = np.asarray(t, dtype=float)
    sqT = math.sqrt(T10)
    gtc = (8.0 * N1 - M * gamma1 * gamma1) * sqT / (2.0 * F)  # gamma1 * t_c, finite at gamma1 = 0
    if gamma1 == 0.0:
        x = np.full_like(t, gtc * sqT / 4.0)
        v = np.zeros_like(t)
        T1 = np.full_like(t, T10)
    else:
        tc = gtc / gamma1
        tau = 1.0 - t / tc
        T1 = T10 * tau * tau
        x = gtc * T1 / (4.0 * sqT)
        v = -0.5 * gamma1 * sqT * tau
        after = t > tc
        if np.any(after):
            x, v, T1 = (np.where(after, np.nan, a) for a in (x, v, T1))
    return _scalar(x), _scalar(v), _scalar(T1)


def collapse_frequency(t, tc: float, Gamma_1: float):
    """Angular frequency of small oscillations about eq. 9: omega = sqrt(2/Gamma_1 - 4)/(t_c - t).

    Linearising eqs. 2-3 about the parabola, perturbations go as (t_c - t)^lambda with
    (lambda + 1)(4 - lambda^2 - 2/Gamma_1) = 0, i.e. lambda = +-i sqrt(2/Gamma_1 - 4): a phase
    sqrt(2/Gamma_1 - 4) ln(t_c - t), omega ~ x^(-1/2) (theory.md 4). Units: 1/time.
    """
    if not 0.0 < Gamma_1 < 0.5:
        raise ValueError(f"collapse_frequency: Gamma_1 = {Gamma_1}: oscillations need 0 < Gamma_1 < 1/2")
    t = np.asarray(t, dtype=float)
    return _scalar(math.sqrt(2.0 / Gamma_1 - 4.0) / (tc - t))


def inertial_beta(Gamma_1: float) -> float:
    """Exponent beta of the inertial collapse x ~ (t_c - t)^beta for Gamma_1 >= 1/2 (theory.md 4).

    Power laws x = c tau^beta, T1 = k tau^(2(beta-1)) (tau = t_c - t) solve eqs. 2-3 with the
    constant force negligible (it is, for beta < 2) iff c (3 beta - 2) = gamma1 sqrt(k) and
    M c^2 beta (beta - 1) = N1 k, i.e. beta (beta - 1)/(3 beta - 2)^2 = r = 1/(16 Gamma_1).
    The quadratic (1 - 9r) beta^2 - (1 - 12r) beta - 4r = 0 has discriminant 1 - 8r; x -> 0, T1 -> 0
    and c, k > 0 need beta > 1, and the physical root is
        beta = (1 - 12r + sqrt(1 - 8r)) / (2 (1 - 9r)) = 8r / (sqrt(1 - 8r) - (1 - 12r)) in (1, 2]
    (the two forms are used where each is free of cancellation). The other root is negative for
    Gamma_1 > 9/16 and larger than 2 for 1/2 < Gamma_1 < 9/16; beta > 2 is inconsistent, because
    then M x'' ~ tau^(beta - 2) -> 0 and the neglected constant force would dominate. beta = 2 at Gamma_1 = 1/2 (it joins the parabola), beta -> 1 as
    Gamma_1 -> inf; beta = 1.071 at Gamma_1 = 1.2096. Dimensionless.
    """
    G1 = float(Gamma_1)
    if not (G1 >= 0.5 and math.isfinite(G1)):
        raise ValueError(
            f"inertial_beta: Gamma_1 = {G1}: the inertial collapse needs 1/2 <= Gamma_1 < inf "
            f"(for Gamma_1 < 1/2 use eq. 9, collapse_tc)"
        )
    r = 1.0 / (16.0 * G1)
    sq = math.sqrt(max(1.0 - 8.0 * r, 0.0))
    if r < 0.1:  # away from r = 1/9, where 1 - 9r vanishes; no cancellation as r -> 0
        return (sq + 1.0 - 12.0 * r) / (2.0 * (1.0 - 9.0 * r))
    return 8.0 * r / (sq - (1.0 - 12.0 * r))  # same root, rationalised; fine for 0.1 <= r <= 1/8


def linear_validity(xi, Lx: float):
    """Linear-regime indicator |xi| / (Lx/2) (theory.md 3): the linear theory needs it << 1.

    Replaces the paper's underivable "v t << 100 sigma vbar / v". Dimensionless.
    """
    return _scalar(np.abs(np.asarray(xi, dtype=float)) / (0.5 * Lx))


# --------------------------------------------------------------------------------------------
# Summary of a run configuration


def _num(x):
    """JSON-friendly number: None for undefined/nan, "inf"/"-inf" for infinities."""
    if x is None:
        return None
    x = float(x)
    if math.isnan(x):
        return None
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return x


def _roots_json(mu):
    return [[float(np.real(z)), float(np.imag(z))] for z in mu]


def summary(cfg: Any) -> dict:
    """Closed-form numbers for a run configuration (JSON-serialisable dict).

    Uses only the attributes N1, N2, alpha, M, Lx, Ly, T1, T2, sigma, m, x0, v0, P2, t_end of
    ``cfg`` (a :class:`piston_cli.config.RunConfig` or any namespace). Undefined values are None,
    infinite ones the string "inf". Keys:

    * gamma1, gamma2 (eq. 2); Gamma_1, Gamma_2 = M gamma_i^2/(16 N_i) (None without gas).
    * symmetric (N1 == N2 > 0, T1 == T2, no reservoir): Gamma, t0, s_end = 1 + t_end/t0, roots
      ([re, im] pairs), complex_pair (Gamma < Gamma_c), period_ln_s, xi0 = x0 - Lx/2,
      linear_validity_initial = |xi0|/(Lx/2), and the exact linear prediction xi_linear_t_end with
      its validity ratio linear_validity_t_end.
    * reservoir (P2 set): F = P2 Ly, eq9_valid (Gamma_1 < 1/2), eq9_tc, eq9_x0, eq9_v0 and
      eq9_matches_initial (whether x0, v0 equal them); or inertial_beta for Gamma_1 >= 1/2.
    """
    N1, N2 = int(cfg.N1), int(cfg.N2)
    alpha, M, Lx, Ly = float(cfg.alpha), float(cfg.M), float(cfg.Lx), float(cfg.Ly)
    T1, T2 = float(cfg.T1), float(cfg.T2)
    sigma, m = float(getattr(cfg, "sigma", 1.0)), float(getattr(cfg, "m", 1.0))
    x0 = getattr(cfg, "x0", None)
    x0 = Lx / 2.0 if x0 is None or (isinstance(x0, float) and math.isnan(x0)) else float(x0)
    v0 = float(getattr(cfg, "v0", 0.0) or 0.0)
    P2 = getattr(cfg, "P2", None)
    t_end = getattr(cfg, "t_end", None)
    fixed = math.isinf(M)

    g1 = gamma_i(N1, alpha, Ly, sigma, m)
    g2 = gamma_i(N2, alpha, Ly, sigma, m)
    G1 = Gamma(M, g1, N1) if N1 > 0 else None
    G2 = Gamma(M, g2, N2) if N2 > 0 else None
    gc = complex_pair_threshold()
    d: dict[str, Any] = {
        "N1": N1, "N2": N2, "alpha": alpha, "M": _num(M), "Lx": Lx, "Ly": Ly,
        "T1": T1, "T2": T2, "sigma": sigma, "m": m, "x0": x0, "v0": v0,
        "P2": None if P2 is None else float(P2),
        "A": A_const(sigma, m), "gamma1": g1, "gamma2": g2,
        "Gamma_1": _num(G1), "Gamma_2": _num(G2), "Gamma_c": gc,
    }
    notes: list[str] = []
    symmetric = P2 is None and N1 == N2 and N1 > 0 and T1 == T2
    d["symmetric"] = symmetric
    xi0 = x0 - Lx / 2.0
    d["xi0"] = xi0
    d["linear_validity_initial"] = float(linear_validity(xi0, Lx))
    lin_keys = ("Gamma", "t0", "s_end", "roots", "complex_pair", "period_ln_s",
                "xi_linear_t_end", "linear_validity_t_end")
    for k in lin_keys:
        d[k] = None
    if symmetric:
        G = G1
        d["Gamma"] = _num(G)
        tz = t0(Lx, g1, T1)
        d["t0"] = _num(tz)
        if t_end is not None and math.isfinite(tz):
            d["s_end"] = 1.0 + float(t_end) / tz
        if fixed:
            notes.append("fixed piston (M = inf): Gamma = inf, no linear piston dynamics")
        elif G == 0.0:
            notes.append("alpha = 1: no dissipation, gamma = 0, t0 = inf; no instability")
        else:
            mu = cubic_roots(G)
            d["roots"] = _roots_json(mu)
            d["complex_pair"] = bool(G < gc)
            d["period_ln_s"] = _num(oscillation_period_ln_s(G))
            if t_end is not None:
                xi_end = linear_solution(float(t_end), G, tz, xi0=xi0, v0=v0)
                d["xi_linear_t_end"] = xi_end
                d["linear_validity_t_end"] = float(linear_validity(xi_end, Lx))
    elif P2 is None and N1 == 0 and N2 == 0:
        notes.append("no gas in either chamber: nothing to cool, no linear theory")
    elif P2 is None:
        notes.append("asymmetric chambers: eq. 7 linear theory needs N1 == N2 and T1 == T2; "
                     "Gamma_1, Gamma_2 reported separately")
    eq9_keys = ("F", "eq9_valid", "eq9_tc", "eq9_x0", "eq9_v0", "eq9_matches_initial", "inertial_beta")
    if P2 is not None:
        for k in eq9_keys:
            d[k] = None
        F = float(P2) * Ly
        d["F"] = F
        if N1 == 0:
            notes.append("reservoir with N1 = 0: nothing resists the force, eq. 9 does not apply")
        elif fixed:
            notes.append("reservoir with M = inf: the piston cannot move, eq. 9 does not apply")
        else:
            d["eq9_valid"] = collapse_valid(G1)
            if collapse_valid(G1):
                tc = collapse_tc(N1, g1, M, T1, F)
                xc, vc = collapse_initial_data(N1, g1, M, T1, F)
                d["eq9_tc"], d["eq9_x0"], d["eq9_v0"] = _num(tc), xc, vc
                d["eq9_matches_initial"] = bool(math.isclose(x0, xc, rel_tol=1e-9, abs_tol=1e-12)
                                                and math.isclose(v0, vc, rel_tol=1e-9, abs_tol=1e-12))
                if not 0.0 < xc < Lx:
                    notes.append(f"the eq. 9 initial position x(0) = {xc:.6g} lies outside the box (0, Lx)")
                if not d["eq9_matches_initial"]:
                    notes.append("x0, v0 differ from the eq. 9 initial data: expect oscillations about the parabola")
            else:
                d["inertial_beta"] = inertial_beta(G1)
                notes.append("Gamma_1 >= 1/2: eq. 9 does not apply; inertial collapse x ~ (t_c - t)^beta")
    d["notes"] = notes
    return d


_UNITS = {
    "Lx": "sigma", "Ly": "sigma", "sigma": "sigma", "m": "m", "M": "m", "x0": "sigma",
    "v0": "sigma/time", "T1": "k_B T", "T2": "k_B T", "P2": "k_B T/sigma^2", "F": "k_B T/sigma",
    "A": "sigma sqrt(k_B/m)", "gamma1": "sigma/(time sqrt(k_B T))", "gamma2": "sigma/(time sqrt(k_B T))",
    "t0": "time", "eq9_tc": "time", "eq9_x0": "sigma", "eq9_v0": "sigma/time", "xi0": "sigma",
    "xi_linear_t_end": "sigma", "period_ln_s": "(in ln s)",
}


def _fmt_value(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, list) and v and isinstance(v[0], list):
        parts = []
        for re, im in v:
            parts.append(f"{re:.6g}" if im == 0 else f"{re:.6g}{'+' if im >= 0 else '-'}{abs(im):.6g}i")
        return ", ".join(parts)
    return str(v)


def format_summary(d: dict) -> str:
    """Human-readable, aligned ``key : value unit`` lines of a :func:`summary` dict."""
    items = [(k, v) for k, v in d.items() if k != "notes"]
    width = max((len(k) for k, _ in items), default=0)
    lines = []
    for k, v in items:
        unit = _UNITS.get(k, "")
        val = _fmt_value(v)
        lines.append(f"{k.ljust(width)} : {val}{(' ' + unit) if unit and v is not None else ''}")
    for note in d.get("notes", []):
        lines.append(f"note: {note}")
    return "\n".join(lines)
