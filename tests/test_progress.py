"""The progress bar: log-time fraction, rate, throttling, and the newline at the end."""

import io
import math

from piston_cli import progress
from piston_cli.progress import ProgressBar


def test_fraction_is_log_time():
    bar = ProgressBar(1e6, stream=io.StringIO())
    assert bar.fraction(0.0) == 0.0 and bar.fraction(1e6) == 1.0
    assert math.isclose(bar.fraction(1e3), math.log1p(1e3) / math.log1p(1e6))


def test_draws_rate_and_throttles(monkeypatch):
    # a clock that starts near 0, as time.monotonic() does on a machine booted minutes ago (a
    # first report was throttled there)
    monkeypatch.setattr(progress.time, "monotonic", lambda: 5.0)
    out = io.StringIO()
    bar = ProgressBar(1e6, label="md ", stream=out, min_interval=3600.0)
    bar(1e3, {"collisions_per_second": 2.5e6, "collisions": 12345})
    bar(2e3, {"collisions_per_second": 2.5e6, "collisions": 23456})  # throttled
    bar(1e6, {"collisions_per_second": 2.5e6, "collisions": 34567})  # the end is always drawn
    bar.close()
    text = out.getvalue()
    assert text.count("\r") == 2 and "2.50 M coll/s" in text and "34,567 coll" in text
    assert text.endswith("\n")
