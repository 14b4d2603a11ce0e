"""Run control shared by the engines and the runner: stop requests and progress reports.

The runner installs SIGINT/SIGTERM handlers that call :meth:`RunControl.request_stop`; engines
poll :attr:`RunControl.stop_requested` at their block boundaries (at least a few times per
second of wall time) and end cleanly, leaving a flushed output and, for the MD, a checkpoint.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable


@dataclass
class RunControl:
    """Mutable run state seen by the engine: a stop flag and a progress callback."""

    progress: Callable[[float, dict], None] | None = None  # (simulated time, info) -> None
    checkpoint_every: float = 60.0  # wall seconds between MD checkpoints
    stop_requested: bool = False
    stop_signal: str | None = None
    started: float = field(default_factory=time.monotonic)

    def request_stop(self, signal_name: str = "SIGINT") -> None:
        self.stop_requested = True
        self.stop_signal = signal_name

    def report(self, t: float, **info) -> None:
        if self.progress is not None:
            self.progress(t, info)
