"""Kinetic coefficients of a flat piston in a 2D Maxwellian gas (docs/theory.md §7).

Pure functions. Units: k_B = 1, lengths in sigma, masses in m, temperatures in energy units.
The piston (mass M, length Ly, velocity V along x) has the gas on its left; disks of mass m hit
it when their normal velocity u exceeds V. ``mu = m M / (m + M)`` is the reduced mass; one
collision transfers the impulse 2 mu (u - V) to the piston (eq. T7.1 of docs/theory.md §7). The
right-hand gas is the mirror image: use ``w = -V`` and reverse the sign of the force.

With f(u) the 1D Maxwellian of variance T/m and I_k(w) = int_w^inf (u - w)^k f(u) du:

    collision rate            R = n Ly I_1(V)                     (T7.2)
    mean force                A = 2 mu n Ly I_2(V)                (T7.3)
    second moment of impulses B = 4 mu^2 n Ly I_3(V)              (T7.4)
    friction                  gamma = -dA/dV(0) = 4 mu n Ly sqrt(T / (2 pi m))
                                    ~ 2 n Ly sqrt(2 m T / pi)  (m << M)      (T7.5)
    fluctuation-dissipation   B(0) = 2 (mu/m) gamma T ~ 2 gamma T           (T7.6)

For hard disks, n is the density at contact with the piston, n_c = n Z(eta) = n (1 + 2 eta g(eta))
(wall contact theorem, Henderson's Z and g of ode.py; T7.7).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "reduced_mass",
    "flux_moments",
    "collision_rate",
    "mean_force",
    "impulse_second_moment",
    "friction",
    "friction_from_force",
    "noise_strength",
    "contact_density",
    "heat_to_piston",
]

_SQRT_2PI = math.sqrt(2.0 * math.pi)


def reduced_mass(m: float, M: float) -> float:
    """mu = m M / (m + M); m for a fixed wall (M = inf)."""
    return m if math.isinf(M) else m * M / (m + M)


def flux_moments(w: float, T: float, m: float = 1.0) -> tuple[float, float, float, float]:
    """(I_0, I_1, I_2, I_3): I_k(w) = int_w^inf (u - w)^k f(u) du, f the Maxwellian of variance
    v^2 = T/m (docs/theory.md §7, T7.0)."""
    v = math.sqrt(T / m)
    I0 = 0.5 * math.erfc(w / (math.sqrt(2.0) * v))
    phi = math.exp(-0.5 * (w / v) ** 2) / _SQRT_2PI
    I1 = v * phi - w * I0
    I2 = (v * v + w * w) * I0 - w * v * phi
    I3 = (w * w + 2.0 * v * v) * v * phi - w * (w * w + 3.0 * v * v) * I0
    return I0, I1, I2, I3


def collision_rate(n: float, Ly: float, T: float, V: float = 0.0, m: float = 1.0) -> float:
    """Collisions per unit time of the gas on the left with a piston moving at V (T7.2)."""
    return n * Ly * flux_moments(V, T, m)[1]


def mean_force(n: float, Ly: float, T: float, V: float = 0.0, m: float = 1.0, M: float = math.inf) -> float:
    """Mean force of the left gas on the piston (pushing right), impulse per unit time (T7.3).
    n T Ly at V = 0 and M = inf; its slope at V = 0 is -gamma."""
    return 2.0 * reduced_mass(m, M) * n * Ly * flux_moments(V, T, m)[2]


def impulse_second_moment(n: float, Ly: float, T: float, V: float = 0.0, m: float = 1.0,
                          M: float = math.inf) -> float:
    """Sum of the squared impulses per unit time, B (T7.4): the noise strength of the force."""
    mu = reduced_mass(m, M)
    return 4.0 * mu * mu * n * Ly * flux_moments(V, T, m)[3]


def friction(n: float, Ly: float, T: float, m: float = 1.0, M: float = math.inf) -> float:
    """gamma = -dA/dV at V = 0 (T7.5): 4 mu n Ly sqrt(T/(2 pi m)); 2 n Ly sqrt(2 m T/pi) for M = inf."""
    return 4.0 * reduced_mass(m, M) * n * Ly * math.sqrt(T / (2.0 * math.pi * m))


def friction_from_force(F: float, T: float, m: float = 1.0) -> float:
    """Leading-order friction (T7.5) of a gas whose mean force on the piston at rest is F:
    the contact density is n_c = F / (T Ly), so gamma = 2 (F / T) sqrt(2 m T / pi).
    0 for a chamber without gas (F = 0 or T = 0)."""
    if F <= 0.0 or T <= 0.0:
        return 0.0
    return 2.0 * F * math.sqrt(2.0 * m / (math.pi * T))


def noise_strength(gamma: float, T: float, m: float = 1.0, M: float = math.inf) -> float:
    """B(0) = 2 (mu/m) gamma T (T7.6), the second moment of the impulses of a piston at rest."""
    return 2.0 * reduced_mass(m, M) / m * gamma * T


def contact_density(n: float, eta: float) -> float:
    """Density of hard disks at contact with a flat hard wall, n Z(eta) (T7.7, Henderson's Z)."""
    from piston_cli.hard_disks import henderson_Z

    return n * henderson_Z(eta)


def heat_to_piston(gamma: float, T: float, Tp: float, M: float) -> float:
    """Mean energy per unit time a gas at T gives a piston of kinetic temperature Tp (T7.8):
    (gamma / M)(T - Tp), to leading order in m/M."""
    return gamma / M * (T - Tp)


def equilibrium_position(N1: int, N2: int, Lx: float, Ly: float, sigma: float = 1.0,
                         closure: str = "enskog", n_grid: int = 20001):
    """(mean, variance) of the piston position at equal temperatures, alpha = 1 (T7.9).

    The weight of a position is the product of the two chambers' configurational integrals,
    d ln P / dx = (F_1 - F_2) / T with the closure's force: F_i = N_i T / X_i for point disks
    ("ideal": X/Lx is Beta(N1 + 1, N2 + 1)), N_i T Z(eta_i) / l_i with the disks' excluded area
    ("enskog", Henderson's Z, accessible lengths l_i = X_i - sigma)."""
    import numpy as np

    from piston_cli.hard_disks import henderson_Z

    s = sigma if closure == "enskog" else 0.0
    x = np.linspace(s, Lx - s, n_grid)[1:-1]
    k = math.pi * sigma**2 / (4.0 * Ly)

    def beta_force(N, X):
        if closure == "ideal":
            return N / X
        return N * np.array([henderson_Z(k * N / xx) for xx in X]) / (X - s)

    f = beta_force(N1, x) - beta_force(N2, Lx - x)
    lnP = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(x))])
    w = np.exp(lnP - lnP.max())
    w /= np.trapezoid(w, x)
    mean = float(np.trapezoid(w * x, x))
    return mean, float(np.trapezoid(w * (x - mean) ** 2, x))


def piston_face_loss_rate(alpha_p: float, n_contact, T, Ly: float, m: float = 1.0):
    """Energy a gas loses per unit time through a piston face of restitution alpha_p.

    (1 - alpha_p) n_c Ly sqrt(2 T^3 / (pi m)) (docs/theory.md, "An inelastic piston"): the
    disks arrive as a half-Maxwellian at the gas's temperature T, of density parameter n_h
    (flux n_h sqrt(T / (2 pi m)), momentum flux n_h T / 2), each losing on average
    (1 - alpha_p^2) T; the face's pressure (1 + alpha_p) n_h T / 2 is the gas's pressure n_c T,
    so n_h = 2 n_c / (1 + alpha_p). n_c is the density at contact: n for an ideal gas, and by
    the contact theorem P / T = n Z for a dense one. A heavy piston (M >> m) at rest: the
    reduced mass is taken as m. To first order in 1 - alpha_p it is the naive (1 - alpha_p^2)
    n_c Ly sqrt(T^3 / (2 pi m)) (a full Maxwellian at the face, which breaks the momentum
    balance there); at alpha_p = 0.5 the MD's rate is this one (docs/reproduction.md).
    Units: energy / time. 0 for alpha_p = 1.
    """
    return (1.0 - alpha_p) * n_contact * Ly * np.sqrt(2.0 * np.asarray(T) ** 3 / (math.pi * m))
