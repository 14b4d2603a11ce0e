"""Collapse and onset detection on a recorded trajectory, the same rule for MD and ODE runs.

A chamber counts as collapsed the first time its nominal area fraction
eta = N pi sigma^2 / (4 X_i Ly) reaches ``eta_collapse`` (default 0.5: a dense liquid; the
final packing of the fig. 1 scene sits at eta ~ 0.6-0.8, docs/theory.md section P4). With a
distance instead (``wall_distance``), the first passage of X_i below it. The onset of the
instability is the first time |X - Lx/2| exceeds ``onset_fraction`` of Lx/2.
Lengths in sigma; times in the run's units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Iterable

import numpy as np

DEFAULT_ETA_COLLAPSE = 0.5
DEFAULT_ONSET_FRACTION = 0.2


@dataclass(frozen=True)
class Collapse:
    side: str | None  # "left", "right" or None (no collapse in the recorded time)
    time: float | None  # first sample time at which the criterion holds
    threshold_left: float  # X below which the left chamber counts as collapsed
    threshold_right: float  # Lx - X below which the right one does


def collapse_thresholds(N1, N2, Ly, sigma=1.0, eta_collapse=DEFAULT_ETA_COLLAPSE, wall_distance=None):
    """Chamber lengths below which each side counts as collapsed."""
    if wall_distance is not None:
        return float(wall_distance), float(wall_distance)
    k = math.pi * sigma**2 / (4.0 * Ly * eta_collapse)
    # an empty chamber collapses only when the piston reaches the wall
    return (k * N1 if N1 > 0 else 0.0), (k * N2 if N2 > 0 else 0.0)


def first_collapse(t, x, Lx, N1, N2, Ly, sigma=1.0, eta_collapse=DEFAULT_ETA_COLLAPSE, wall_distance=None) -> Collapse:
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    lo, hi = collapse_thresholds(N1, N2, Ly, sigma, eta_collapse, wall_distance)
    left = np.flatnonzero(x <= lo)
    right = np.flatnonzero(Lx - x <= hi)
    il = left[0] if left.size else None
    ir = right[0] if right.size else None
    if il is None and ir is None:
        return Collapse(None, None, lo, hi)
    if ir is None or (il is not None and il <= ir):
        return Collapse("left", float(t[il]), lo, hi)
    return Collapse("right", float(t[ir]), lo, hi)


def onset_time(t, x, Lx, fraction=DEFAULT_ONSET_FRACTION) -> float | None:
    """First time |X - Lx/2| exceeds ``fraction`` * Lx/2 (None if never)."""
    i = np.flatnonzero(np.abs(np.asarray(x, float) - Lx / 2.0) > fraction * Lx / 2.0)
    return float(np.asarray(t, float)[i[0]]) if i.size else None


def reversal(t, x, x0):
    """First excursion and reversal of an asymmetric start (fig. 5): the extreme displacement
    from x0 in the first direction of motion, its time, and the time the piston comes back
    through x0 (None if it does not)."""
    t = np.asarray(t, float)
    d = np.asarray(x, float) - x0
    moving = np.flatnonzero(np.abs(d) > 1e-9 * max(1.0, abs(x0)))
    if not moving.size:
        return None
    sign = np.sign(d[moving[0]])
    back = np.flatnonzero((sign * d <= 0) & (np.arange(len(d)) > moving[0]))
    end = back[0] if back.size else len(d)
    k = int(np.argmax(sign * d[:end]))
    return dict(
        direction="right" if sign > 0 else "left",
        max_excursion=float(sign * d[k]),
        time_of_max=float(t[k]),
        return_time=float(t[back[0]]) if back.size else None,
    )


def quartiles(values: Iterable[float | None]) -> dict[str, Any]:
    """n, median, q1, q3 of the values that are not None/nan (linear interpolation)."""
    v = np.array([x for x in values if x is not None and not (isinstance(x, float) and math.isnan(x))], float)
    if v.size == 0:
        return dict(n=0, median=None, q1=None, q3=None)
    q1, med, q3 = np.percentile(v, [25, 50, 75])
    return dict(n=int(v.size), median=float(med), q1=float(q1), q3=float(q3))


Z95 = 1.959963984540054  # the two-sided 95 % normal quantile


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k/n (nan, nan for n = 0)."""
    if n <= 0:
        return (math.nan, math.nan)
    p = k / n
    z2 = z * z
    denom = 1.0 + z2 / n
    center = (p + z2 / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    lo = 0.0 if k == 0 else max(0.0, center - half)  # exact ends for 0 and n successes
    hi = 1.0 if k == n else min(1.0, center + half)
    return (lo, hi)
