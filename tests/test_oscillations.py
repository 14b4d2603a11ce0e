"""Gamma extraction from the spacing of oscillation maxima (fig. 3 left)."""

import numpy as np
import pytest

from piston_cli import theory as th
from piston_cli.analysis.oscillations import extract_Gamma

LX = 100.0


@pytest.mark.parametrize("Gamma", [6.2205e-3, 2e-3, 2e-2])
def test_recovers_Gamma_from_exact_linear_solution(Gamma):
    t0 = 1417.6
    t = t0 * np.expm1(np.linspace(0.05, np.log(1e7 / t0 + 1), 4000))
    xi = th.linear_solution(t, Gamma, t0, xi0=0.0, v0=1e-4)
    fit = extract_Gamma(t, LX / 2 + xi, LX, t0)
    assert abs(fit.Gamma / Gamma - 1) < 1e-3
    # the naive 1/sqrt(Gamma) inversion is biased by about 13 Gamma / 16
    assert abs(fit.Gamma_naive / Gamma - 1) > 0.3 * Gamma


def test_noisy_series_with_smoothing():
    Gamma, t0 = 6.2205e-3, 1417.6
    rng = np.random.default_rng(3)
    t = t0 * np.expm1(np.linspace(0.05, np.log(1e7 / t0 + 1), 6000))
    xi = th.linear_solution(t, Gamma, t0, xi0=0.0, v0=1e-4)
    noisy = xi + 0.01 * np.abs(xi).max() * rng.standard_normal(len(t))
    fit = extract_Gamma(t, LX / 2 + noisy, LX, t0, smooth_periods=0.25)
    assert abs(fit.Gamma / Gamma - 1) < 0.03


def test_too_few_maxima_is_a_clear_error():
    t = np.linspace(1, 10, 50)
    with pytest.raises(ValueError, match="maxima|samples"):
        extract_Gamma(t, 50 + 0 * t + t, LX, 1000.0)
