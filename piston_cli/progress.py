"""A one-line progress bar on stderr: simulated time on a log scale, rate, ETA.

Long runs cover many decades of time (t = 1 ... 1e7 and beyond), so progress is measured as
log(1 + t) / log(1 + t_end): equal steps per decade, the way a user reads such a run. The bar is
drawn only when stderr is a terminal and the run is not --quiet; it redraws at most 5 times per
second so it costs nothing next to the engine.
"""

from __future__ import annotations

import math
import sys
import time


def _fmt_seconds(s: float) -> str:
    if not math.isfinite(s) or s < 0:
        return "--:--"
    s = int(s + 0.5)
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return f"{h}:{m:02d}:{sec:02d}" if h else f"{m:02d}:{sec:02d}"


class _LineBar:
    """A bar redrawn in place on one line of ``stream``; the newline comes at :meth:`close`."""

    width = 24

    def _bar(self, frac: float) -> str:
        filled = int(round(frac * self.width))
        return "#" * filled + "-" * (self.width - filled)

    def _draw(self, line: str) -> None:
        self.stream.write(line)
        self.stream.flush()
        self._drawn = True

    def close(self) -> None:
        if self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False


class ProgressBar(_LineBar):
    """Callable progress sink for :class:`~piston_cli.runtime.RunControl`."""

    def __init__(self, t_end: float, label: str = "", stream=None, min_interval: float = 0.2):
        self.t_end = t_end
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.min_interval = min_interval
        self.start = time.monotonic()
        # the first report is always drawn: time.monotonic() counts from an arbitrary point
        # (the boot, on Linux), so a start value of 0 throttled it on a machine up for less
        # than min_interval
        self._last = -math.inf
        self._drawn = False

    def fraction(self, t: float) -> float:
        return min(1.0, math.log1p(max(t, 0.0)) / math.log1p(self.t_end))

    def __call__(self, t: float, info: dict) -> None:
        now = time.monotonic()
        if now - self._last < self.min_interval and t < self.t_end:
            return
        self._last = now
        frac = self.fraction(t)
        elapsed = now - self.start
        eta = elapsed * (1.0 - frac) / frac if frac > 1e-9 else math.inf
        bar = self._bar(frac)
        extra = ""
        if "collisions_per_second" in info:
            extra = f"  {info['collisions_per_second'] / 1e6:5.2f} M coll/s  {info.get('collisions', 0):,} coll"
        elif "nfev" in info:
            extra = f"  {info['nfev']} rhs evals"
        line = (
            f"\r{self.label}[{bar}] t = {t:10.4g} / {self.t_end:.3g}{extra}  "
            f"elapsed {_fmt_seconds(elapsed)}  ETA {_fmt_seconds(eta)} "
        )
        self._draw(line)


class CountBar(_LineBar):
    """A one-line bar over a count of items (frames of a movie or an export): done / total, rate,
    ETA; redrawn at most every ``min_interval`` seconds, and at the end."""

    def __init__(self, total: int, label: str = "", unit: str = "frames", stream=None,
                 min_interval: float = 0.2):
        self.total = max(int(total), 1)
        self.label, self.unit = label, unit
        self.stream = stream if stream is not None else sys.stderr
        self.min_interval = min_interval
        self.start = time.monotonic()
        self._last = -math.inf
        self._drawn = False

    def __call__(self, done: int, total: int | None = None) -> None:
        if total is not None:
            self.total = max(int(total), 1)
        now = time.monotonic()
        if now - self._last < self.min_interval and done < self.total:
            return
        self._last = now
        frac = min(1.0, done / self.total)
        elapsed = now - self.start
        eta = elapsed * (1.0 - frac) / frac if frac > 0 else math.inf
        rate = done / elapsed if elapsed > 0 else 0.0
        self._draw(f"\r{self.label}[{self._bar(frac)}] {done} / {self.total} {self.unit}  {rate:5.1f}/s  "
                   f"elapsed {_fmt_seconds(elapsed)}  ETA {_fmt_seconds(eta)} ")
