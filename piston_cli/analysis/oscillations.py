"""Gamma from the piston's oscillations (paper, fig. 3 left; docs/theory.md section 3).

In the linear regime xi(s) = a1 s^mu1 + 2 Re(a2 s^mu2), s = 1 + t/t0, so in u = ln s the
oscillating part is C exp(-mu1 u / 2) cos(omega u + phi) with omega = Im mu2(Gamma). Maxima of a
damped cosine are exactly 2 pi / omega apart, but the growing term a1 s^mu1 shifts them; so the
extraction alternates: (1) fit the three-term linear solution at the current Gamma by linear
least squares and subtract its growing part, (2) locate the maxima of what remains (parabolic
interpolation on the samples), (3) invert the mean spacing with the exact cubic
(:func:`piston_cli.theory.gamma_from_spacing`), until Gamma stops changing. On MD data the
series is first smoothed over a fraction of a period (Savitzky-Golay) because single-collision
noise makes spurious maxima.

Units: lengths in sigma, time in the run's units; u = ln s is dimensionless.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GammaFit:
    Gamma: float  # fitted Gamma (exact cubic)
    Gamma_naive: float  # the same spacing inverted with omega = 1/sqrt(Gamma) (biased)
    spacing: float  # mean spacing of successive maxima in ln s
    spacing_std: float  # standard deviation of the spacings
    maxima_u: np.ndarray  # ln s at the maxima used
    iterations: int


def _local_maxima(u: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Interior local maxima of samples y(u), refined by a parabola through three points."""
    i = np.where((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:]))[0] + 1
    out = []
    for k in i:
        u0, u1, u2 = u[k - 1 : k + 2]
        y0, y1, y2 = y[k - 1 : k + 2]
        den = (u0 - u1) * (u0 - u2) * (u1 - u2)
        a = (u2 * (y1 - y0) + u1 * (y0 - y2) + u0 * (y2 - y1)) / den
        b = (u2 * u2 * (y0 - y1) + u1 * u1 * (y2 - y0) + u0 * u0 * (y1 - y2)) / den
        out.append(-b / (2 * a) if a < 0 else u1)
    return np.asarray(out), y[i]


def _merge_close(um: np.ndarray, ym: np.ndarray, min_gap: float) -> np.ndarray:
    """Keep the highest of maxima closer than min_gap (noise splits one crest into several)."""
    kept_u, kept_y = [], []
    for uu, yy in zip(um, ym):
        if kept_u and uu - kept_u[-1] < min_gap:
            if yy > kept_y[-1]:
                kept_u[-1], kept_y[-1] = uu, yy
        else:
            kept_u.append(uu)
            kept_y.append(yy)
    return np.asarray(kept_u)


def _smooth(u: np.ndarray, y: np.ndarray, width_u: float) -> tuple[np.ndarray, np.ndarray]:
    """Resample on a uniform u grid and smooth with a Savitzky-Golay window of ``width_u``."""
    from scipy.signal import savgol_filter

    n = max(len(u), 64)
    ug = np.linspace(u[0], u[-1], n)
    yg = np.interp(ug, u, y)
    du = ug[1] - ug[0]
    win = int(width_u / du) | 1
    if win >= 5:
        yg = savgol_filter(yg, min(win, n - 1 - (n % 2 == 0)), 3)
    return ug, yg


def _fft_period(u: np.ndarray, y: np.ndarray) -> float:
    """Dominant period in u of a series (after removing a cubic trend): a noise-proof first guess."""
    ug = np.linspace(u[0], u[-1], 4096)
    yg = np.interp(ug, u, y)
    yg = yg - np.polyval(np.polyfit(ug, yg, 3), ug)
    spec = np.abs(np.fft.rfft(yg * np.hanning(len(yg))))
    freq = np.fft.rfftfreq(len(yg), ug[1] - ug[0])
    # at least four periods in the window: slower "oscillations" are what is left of the drift
    ok = freq >= 4.0 / (ug[-1] - ug[0])
    k = int(np.flatnonzero(ok)[np.argmax(spec[ok])])
    return 1.0 / freq[k]


def _trend(u: np.ndarray, xi: np.ndarray, Gamma: float) -> np.ndarray:
    """The growing part a1 s^mu1 of the least-squares linear solution at this Gamma."""
    from piston_cli.theory import cubic_roots

    mu1, mu2, _ = cubic_roots(Gamma)
    mu1 = float(np.real(mu1))
    s = np.exp(u)
    basis = np.column_stack(
        [s**mu1, np.real(s ** complex(mu2)), np.imag(s ** complex(mu2))]
    )
    coef, *_ = np.linalg.lstsq(basis, xi, rcond=None)
    return coef[0] * basis[:, 0]


def extract_Gamma(
    t: np.ndarray,
    x: np.ndarray,
    Lx: float,
    t0: float,
    *,
    t_from: float | None = None,
    t_to: float | None = None,
    smooth_periods: float = 0.0,
    max_iter: int = 30,
) -> GammaFit:
    """Fit Gamma from the spacing of successive maxima of the piston position in ln s.

    t, x: piston trajectory; Lx: box length (xi = x - Lx/2); t0 = Lx / (gamma sqrt(T0)).
    t_from, t_to: the window of the fit (default: all of it). smooth_periods > 0 smooths the
    series over that fraction of the current period estimate (use ~0.2 on MD data).
    """
    from piston_cli.theory import gamma_from_spacing

    t = np.asarray(t, float)
    x = np.asarray(x, float)
    sel = np.isfinite(x) & (t > 0)
    if t_from is not None:
        sel &= t >= t_from
    if t_to is not None:
        sel &= t <= t_to
    u = np.log1p(t[sel] / t0)
    xi = x[sel] - Lx / 2.0
    if len(u) < 16:
        raise ValueError("too few samples in the fit window to locate oscillation maxima")

    trend = np.zeros_like(xi)
    Gamma = None
    if smooth_periods > 0:  # noisy data: a first period estimate that noise cannot fool
        period0 = _fft_period(u, xi)
        Gamma = gamma_from_spacing(period0)
        trend = _trend(u, xi, Gamma)
    for it in range(1, max_iter + 1):
        y = xi - trend
        if smooth_periods > 0 and Gamma is not None:
            period = 2 * np.pi * np.sqrt(Gamma)
            ug, yg = _smooth(u, y, smooth_periods * period)
        else:
            ug, yg = u, y
        um, ym = _local_maxima(ug, yg)
        if smooth_periods > 0:
            um = _merge_close(um, ym, 0.6 * period0)  # fixed gap: no drift to half periods
        if len(um) < 2:
            raise ValueError("fewer than two oscillation maxima in the fit window")
        d = np.diff(um)
        spacing = float(np.mean(d))
        new = gamma_from_spacing(spacing)
        converged = Gamma is not None and abs(new - Gamma) <= 1e-12 * new
        Gamma = new
        if converged:
            break
        trend = _trend(u, xi, Gamma)
    return GammaFit(
        Gamma=float(Gamma),
        Gamma_naive=float((spacing / (2 * np.pi)) ** 2),
        spacing=spacing,
        spacing_std=float(np.std(d)),
        maxima_u=um,
        iterations=it,
    )


# The fit window on a recorded run (fig. 3, compare, compare --figure 3): from T_FROM (about 2 t0
# for the fig. 1 scene: after the initial random phase) to the first time the running mean of
# |xi| exceeds LINEAR_FRACTION * Lx/2 (the linear regime |xi| << Lx/2, docs/theory.md section 3).
T_FROM = 3e3
LINEAR_FRACTION = 0.2


def linear_window_end(t, x, Lx, frac=LINEAR_FRACTION, t_min=1e3):
    """First time after t_min at which the running mean of |x - Lx/2| exceeds frac * Lx/2."""
    from scipy.ndimage import uniform_filter1d

    t = np.asarray(t, float)
    xs = uniform_filter1d(np.asarray(x, float), 25, mode="nearest")
    bad = np.where((np.abs(xs - Lx / 2) > frac * Lx / 2) & (t > t_min))[0]
    return float(t[bad[0]]) if len(bad) else float(t[-1])


def fit_run(t, x, Lx, t0, noisy=True):
    """(GammaFit or None, t_from, t_to, message) for a recorded trajectory (MD: noisy=True)."""
    t = np.asarray(t, float)
    t_from = min(T_FROM, 0.3 * t[-1])
    t_to = linear_window_end(t, x, Lx)
    try:
        fit = extract_Gamma(t, x, Lx, t0, t_from=t_from, t_to=t_to, smooth_periods=0.25 if noisy else 0.0)
        return fit, t_from, t_to, ""
    except (ValueError, RuntimeError) as exc:
        return None, t_from, t_to, str(exc)
