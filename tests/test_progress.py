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


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_a_cold_first_run_at_a_terminal_says_why_it_waits(tmp_path, monkeypatch):
    """On a cold numba cache (faked: precompile.start reports one) a run at a terminal says once,
    before anything compiles, that the kernels are being compiled; quiet or not at a terminal,
    it says nothing."""
    from piston_cli import runner
    from piston_cli.config import from_dict
    from piston_cli.md import precompile

    monkeypatch.setattr(precompile, "start", lambda la, args, on_cold=None: on_cold and on_cold())
    cfg = from_dict(dict(model="md", N1=4, N2=4, alpha=0.9, M=10.0, Lx=12.0, Ly=6.0, T1=1.0,
                         T2=1.0, t_end=5.0, seed=1))
    notice = "compiling the kernels"
    out = _Terminal()
    runner.run(cfg, tmp_path / "a.h5", progress_stream=out)
    assert out.getvalue().count(notice) == 1
    assert out.getvalue().startswith("granpiston: first MD run")  # before the bar, one line
    for kw in (dict(progress_stream=_Terminal(), quiet=True), dict(progress_stream=io.StringIO())):
        runner.run(cfg, tmp_path / "b.h5", overwrite=True, **kw)
        assert notice not in kw["progress_stream"].getvalue()
