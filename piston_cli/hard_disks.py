"""The 2D hard-disk fluid: close packing and Henderson's equation of state (docs/theory.md,
"The finite-density closure"). Pure functions of the area fraction eta = n pi sigma^2 / 4.

Units: lengths in sigma, masses in m, k_B = 1.
"""

from __future__ import annotations

import math

#: Hexagonal close packing of disks, pi / (2 sqrt 3) = 0.9069.
ETA_CLOSE_PACKING = math.pi / (2.0 * math.sqrt(3.0))
#: Above this the closures' area fraction is regularised (it saturates at close packing).
ETA_SWITCH = 0.8
_ETA_SPAN = ETA_CLOSE_PACKING - ETA_SWITCH


def haff_constant(sigma: float = 1.0, m: float = 1.0) -> float:
    """Haff-law constant A = sqrt(pi) sigma sqrt(k_B / m) of 2D disks (the paper, text before
    eq. 1): the cooling rate of the paper's eq. 2 is gamma_i = A (1 - alpha^2) N_i / Ly.
    Units: length / sqrt(mass), with k_B = 1."""
    return math.sqrt(math.pi) * sigma * math.sqrt(1.0 / m)


def area_fraction(n: float, sigma: float = 1.0) -> float:
    """eta = n pi sigma^2 / 4 for a number density n (disks per sigma^2)."""
    return n * math.pi * sigma * sigma / 4.0


def contact_value(eta: float) -> float:
    """Henderson's contact value of the pair correlation, g(eta) = (1 - 7 eta/16) / (1 - eta)^2."""
    return (1.0 - 7.0 * eta / 16.0) / ((1.0 - eta) * (1.0 - eta))


def compressibility(eta: float) -> float:
    """Henderson's equation of state Z = p / (n T) = (1 + eta^2/8) / (1 - eta)^2."""
    return (1.0 + eta * eta / 8.0) / ((1.0 - eta) * (1.0 - eta))


def collision_frequency(n: float, T: float, sigma: float = 1.0, m: float = 1.0) -> float:
    """Enskog collision frequency per disk, nu = 2 n sigma g(eta) sqrt(pi T / m)."""
    return 2.0 * n * sigma * contact_value(area_fraction(n, sigma)) * math.sqrt(math.pi * T / m)


def eta_regularized(eta: float) -> float:
    """eta up to ETA_SWITCH, then a C^1 continuation that saturates at close packing (the
    macroscopic closures' area fraction, docs/theory.md section 2)."""
    if eta <= ETA_SWITCH:
        return eta
    return ETA_CLOSE_PACKING - _ETA_SPAN * math.exp(-(eta - ETA_SWITCH) / _ETA_SPAN)


def henderson_g(eta: float) -> float:
    """Henderson's contact value at the regularised area fraction (the closures' g)."""
    return contact_value(eta_regularized(eta))


def henderson_Z(eta: float) -> float:
    """Henderson's equation of state at the regularised area fraction (the closures' Z)."""
    return compressibility(eta_regularized(eta))
