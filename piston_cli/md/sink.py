"""An in-memory stand-in for the H5MD writer (tests, benchmarks, interactive use).

It has the part of :class:`piston_cli.io.h5md.H5MDWriter`'s interface that :func:`run_md` uses:
``append``, ``append_snapshot``, ``set_attrs``, ``truncate``, ``flush``, ``n_samples``,
``n_frames``.
"""

from __future__ import annotations

import numpy as np


class MemoryWriter:
    def __init__(self, keep: bool = True):
        self.keep = keep
        self.times: list[np.ndarray] = []
        self.values: dict[str, list[np.ndarray]] = {}
        self.frames: list[tuple[float, np.ndarray, np.ndarray | None]] = []
        self.attrs: dict = {}
        self._n = 0

    @property
    def n_samples(self) -> int:
        return self._n

    @property
    def n_frames(self) -> int:
        return len(self.frames)

    def append(self, times, values) -> None:
        t = np.asarray(times, dtype=np.float64).copy()
        self._n += t.shape[0]
        if not self.keep:
            return
        self.times.append(t)
        for k, v in values.items():
            self.values.setdefault(k, []).append(np.asarray(v).copy())

    def append_snapshot(self, time, position, velocity=None) -> None:
        self.frames.append((float(time), np.array(position), None if velocity is None else np.array(velocity)))

    def set_attrs(self, **kw) -> None:
        self.attrs.update({k: v for k, v in kw.items() if v is not None})

    def truncate(self, n_samples: int, n_frames: int) -> None:
        t = self.time
        vals = {k: self[k] for k in self.values}
        self.times = [t[:n_samples]]
        self.values = {k: [v[:n_samples]] for k, v in vals.items()}
        self._n = n_samples
        self.frames = self.frames[:n_frames]

    def flush(self) -> None:
        pass

    @property
    def time(self) -> np.ndarray:
        return np.concatenate(self.times) if self.times else np.zeros(0)

    def __getitem__(self, name: str) -> np.ndarray:
        return np.concatenate(self.values[name]) if name in self.values else np.zeros(0)


def run_in_memory(cfg, checkpoint_dir=None, control=None, resume=False, writer=None):
    """Run the MD of ``cfg`` into a :class:`MemoryWriter`; returns (MdResult, writer)."""
    import tempfile
    from pathlib import Path

    from piston_cli.md.engine import run_md
    from piston_cli.runtime import RunControl
    from piston_cli.sampling import sample_times

    writer = writer if writer is not None else MemoryWriter()
    control = control if control is not None else RunControl()
    if checkpoint_dir is None:
        with tempfile.TemporaryDirectory() as d:
            res = run_md(cfg, sample_times(cfg.record, cfg.t_end), writer, control,
                         Path(d) / "run.ckpt.npz", resume=resume)
    else:
        res = run_md(cfg, sample_times(cfg.record, cfg.t_end), writer, control,
                     Path(checkpoint_dir) / "run.ckpt.npz", resume=resume)
    return res, writer
