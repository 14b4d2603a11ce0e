"""The recording grid: the sample times of the observables (both models share it).

Sample times are t = 0, the linear grid k * dt (record.dt) and the log grid
t_min * 10**(j / per_decade) (record.per_decade), merged, sorted, de-duplicated and cut at t_end,
with t_end itself always the last sample.
"""

from __future__ import annotations

import numpy as np

from piston_cli.config import RecordConfig


def sample_times(record: RecordConfig, t_end: float, t_start: float = 0.0) -> np.ndarray:
    """Sorted, unique float64 sample times in [t_start, t_end], from t_start to t_end.

    A run that starts later (an ODE started from an MD state at t_start) keeps the grid of a run
    from 0, so that both can be compared sample by sample, with t_start as its first sample."""
    parts = [np.array([0.0, t_end])]
    if record.dt is not None:
        n = int(np.floor(t_end / record.dt + 1e-9))
        parts.append(record.dt * np.arange(1, n + 1, dtype=np.float64))
    if record.per_decade is not None and record.t_min < t_end:
        decades = np.log10(t_end / record.t_min)
        n = int(np.floor(decades * record.per_decade + 1e-9))
        parts.append(record.t_min * 10.0 ** (np.arange(0, n + 1) / record.per_decade))
    t = np.concatenate(parts)
    t = t[(t > t_start) & (t <= t_end)]
    t = np.concatenate([[t_start], t])
    t = np.unique(t)
    # Merge samples closer than round-off (a log point landing on a linear one).
    keep = np.concatenate([[True], np.diff(t) > 1e-12 * np.maximum(t[1:], 1.0)])
    t = t[keep]
    t[-1] = t_end
    return t
