"""The recording grid: the sample times of the observables (both models share it).

Sample times are t = 0, the linear grid k * dt (record.dt) and the log grid
t_min * 10**(j / per_decade) (record.per_decade), merged, sorted, de-duplicated and cut at t_end,
with t_end itself always the last sample. The particle snapshots (MD) are taken at the times of
record.snapshots and, with record.snapshots_per_decade, at t = 0, t_end and the log grid
t_min * 10**(j / snapshots_per_decade) (:func:`snapshot_times`).
"""

from __future__ import annotations

import numpy as np

from piston_cli.config import RecordConfig


def log_grid(t_min: float, t_end: float, per_decade: int) -> np.ndarray:
    """t_min * 10**(j / per_decade) for j = 0, 1, ... up to t_end (t_min < t_end)."""
    decades = np.log10(t_end / t_min)
    n = int(np.floor(decades * per_decade + 1e-9))
    return t_min * 10.0 ** (np.arange(0, n + 1) / per_decade)


def snapshot_times(record: RecordConfig, t_end: float) -> np.ndarray:
    """Sorted, unique float64 snapshot times in [0, t_end]: record.snapshots, and with
    record.snapshots_per_decade also 0, t_end and the log grid from record.t_min.

    Without snapshots_per_decade this is exactly record.snapshots (already sorted and unique by
    the validation), so the default schedule of the MD is unchanged. When snapshots_per_decade is
    a divisor of per_decade, every log snapshot time is also a sample time (j / n is the same
    correctly rounded float for equal fractions), so the samples hold X and T at each frame."""
    snaps = np.asarray(record.snapshots, dtype=np.float64)
    spd = record.snapshots_per_decade
    if spd is None:
        return snaps
    parts = [snaps, np.array([0.0, t_end])]
    if record.t_min < t_end:
        parts.append(log_grid(record.t_min, t_end, spd))
    t = np.unique(np.concatenate(parts))
    t = t[(t >= 0.0) & (t <= t_end)]
    # one frame for times closer than round-off (t_end on the last log point)
    keep = np.concatenate([[True], np.diff(t) > 1e-12 * np.maximum(t[1:], 1.0)])
    return t[keep]


def sample_times(record: RecordConfig, t_end: float, t_start: float = 0.0) -> np.ndarray:
    """Sorted, unique float64 sample times in [t_start, t_end], from t_start to t_end.

    A run that starts later (an ODE started from an MD state at t_start) keeps the grid of a run
    from 0, so that both can be compared sample by sample, with t_start as its first sample."""
    parts = [np.array([0.0, t_end])]
    if record.dt is not None:
        n = int(np.floor(t_end / record.dt + 1e-9))
        parts.append(record.dt * np.arange(1, n + 1, dtype=np.float64))
    if record.per_decade is not None and record.t_min < t_end:
        parts.append(log_grid(record.t_min, t_end, record.per_decade))
    t = np.concatenate(parts)
    t = t[(t > t_start) & (t <= t_end)]
    t = np.concatenate([[t_start], t])
    t = np.unique(t)
    # Merge samples closer than round-off (a log point landing on a linear one).
    keep = np.concatenate([[True], np.diff(t) > 1e-12 * np.maximum(t[1:], 1.0)])
    t = t[keep]
    t[-1] = t_end
    return t
