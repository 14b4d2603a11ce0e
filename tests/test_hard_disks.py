"""The 2D hard-disk fluid's formulas (piston_cli/hard_disks.py)."""

from __future__ import annotations

import math

import pytest

from piston_cli import hard_disks as hd


@pytest.mark.parametrize("eta", [0.0, 0.05, 0.3, 0.6, 0.85])
def test_henderson_z_obeys_the_virial_theorem_for_disks(eta):
    """In 2D the pressure of hard disks is Z = 1 + (pi/2) n sigma^2 g(sigma) = 1 + 2 eta g: Henderson's
    Z and g are consistent with it to round-off."""
    assert hd.compressibility(eta) == pytest.approx(1.0 + 2.0 * eta * hd.contact_value(eta), rel=1e-14)


def test_dilute_limits_and_close_packing():
    assert hd.contact_value(0.0) == 1.0 and hd.compressibility(0.0) == 1.0
    # second virial coefficient of disks: Z = 1 + 2 eta + O(eta^2)
    eta = 1e-6
    assert (hd.compressibility(eta) - 1.0) / eta == pytest.approx(2.0, rel=1e-5)
    assert hd.ETA_CLOSE_PACKING == pytest.approx(0.906899682, rel=1e-9)


def test_collision_frequency_dilute_gas():
    """Dilute limit g -> 1: nu = n (2 sigma) <|v_rel|> per disk, with <|v_rel|> = sqrt(pi T / m)
    the mean relative speed of two 2D Maxwellian disks and 2 sigma the collision cross-section."""
    n, T = 1e-4, 2.0
    assert hd.collision_frequency(n, T) == pytest.approx(2 * n * math.sqrt(math.pi * T), rel=1e-3)
    assert hd.area_fraction(4 / math.pi) == pytest.approx(1.0)
