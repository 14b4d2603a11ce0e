"""The worker side of a sweep: the task run for each run (run, resume, or only analyse its file)
and the once-per-process numba warm-up. Executed in local pool processes or on dask workers."""

from __future__ import annotations

import os
import signal
import tempfile
import time
import tomllib
from pathlib import Path
from typing import Any, Sequence

from piston_cli.config import from_dict
from piston_cli.errors import GranpistonError, OutputError
from piston_cli.sweep.index import STOP_NAME, try_lock, unlock

_WARM: dict[str, Any] = {}


def _dispatchers():
    from numba.core.registry import CPUDispatcher

    import piston_cli.md.engine as engine
    import piston_cli.md.invariants as invariants
    import piston_cli.md.kernel as kernel

    return [getattr(m, n) for m in (kernel, invariants, engine) for n in dir(m)
            if isinstance(getattr(m, n), CPUDispatcher)]


def _numba_state() -> tuple[int, int]:
    """(specialisations loaded or compiled, cache misses = real compilations) in this process."""
    ds = _WARM.get("dispatchers")
    if ds is None:
        return 0, 0
    return (sum(len(d.overloads) for d in ds),
            sum(sum(d.stats.cache_misses.values()) for d in ds))


def warm_worker(models: Sequence[str] = ("md",)) -> dict:
    """Prepare this process, once per model, for the runs of a sweep: the MD engine is imported
    and a tiny MD scene run, so that the numba kernels are loaded from the on-disk cache (or
    compiled into it) before the first real run; the other models import the ODE engine and
    the file writers, and for "langevin" a few steps of a tiny scene load its numba kernel (the
    ODE uses no numba). Idempotent."""
    done = _WARM.setdefault("models", set())
    t0 = time.monotonic()
    for model in models:
        if model in done:
            continue
        if model == "md":
            _warm_md()
        else:
            import piston_cli.io.h5md  # noqa: F401
            import piston_cli.io.h5md_image  # noqa: F401
            import piston_cli.ode  # noqa: F401
            import piston_cli.runner  # noqa: F401
            if model == "langevin":
                _warm_langevin()
        done.add(model)
    _WARM["seconds"] = _WARM.get("seconds", 0.0) + time.monotonic() - t0
    loaded, misses = _numba_state()
    return dict(pid=os.getpid(), warm_seconds=_WARM["seconds"], numba_loaded=loaded, numba_compiled=misses)


def _warm_md() -> None:
    # pool workers usually fill the cores already: no second process to compile the event loop
    # (md/precompile.py) beside each of them
    os.environ.setdefault("GRANPISTON_PRECOMPILE", "0")
    from piston_cli import runner

    cfg = from_dict(dict(model="md", N1=4, N2=4, alpha=0.9, M=10.0, Lx=12.0, Ly=6.0, T1=1.0, T2=1.0,
                         t_end=5.0, seed=1, record={"per_decade": 2}))
    _WARM["dispatchers"] = _dispatchers()
    from piston_cli.md.precompile import gc_paused

    # on a cold cache this compiles every kernel here: with the cyclic garbage collector paused,
    # as a run's own compiles are (numba's front end ~25 % faster)
    with gc_paused(), tempfile.TemporaryDirectory(prefix="granpiston-warm-") as tmp:
        runner.run(cfg, Path(tmp) / "warm.h5", quiet=True, checkpoint_every=1e9, flush_seconds=1e9)


def _warm_langevin() -> None:
    """Load the langevin kernel (numba, from the on-disk cache) with a few steps of a tiny scene."""
    import numpy as np

    from piston_cli import langevin

    class Discard:  # not md.sink.MemoryWriter: importing piston_cli.md costs ~0.4 s
        def append(self, times, values):
            pass

        def set_attrs(self, **attrs):
            pass

    cfg = from_dict(dict(model="langevin", N1=4, N2=4, alpha=0.9, M=10.0, Lx=12.0, Ly=6.0, T1=1.0, T2=1.0,
                         t_end=10.0, seed=1))
    langevin.run_langevin(cfg, np.array([0.0, 1.0, 10.0]), Discard())


def pool_initializer(models: Sequence[str] = ("md",)) -> None:
    """Local pool workers: own process group (a terminal Ctrl-C reaches only the parent, which
    forwards exactly one SIGINT to each worker), SIGINT ignored while idle (the runner installs
    its own handler for the duration of a run), then the warm-up for the sweep's models."""
    try:
        os.setpgrp()
    except OSError:
        pass
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        warm_worker(models)
    except Exception:  # a failed warm-up shows again, with its message, in the first run
        pass


def file_status(path: Path) -> tuple[str, str]:
    """(status, stored config TOML) of a run file; ("", "") if missing, ("damaged", "") if
    unreadable."""
    if not path.exists():
        return "", ""
    from piston_cli.errors import OutputError
    from piston_cli.io.h5md import read_header

    try:
        h = read_header(path)
    except OutputError:
        return "damaged", ""
    return h.status, h.config


def analyse_file(path: Path, *, eta_collapse: float = 0.5, wall_distance: float | None = None,
                 onset_fraction: float = 0.2, cfg=None) -> dict:
    """Collapse side and time, onset time, final X, wall time, stop reason of one run file.
    ``cfg``: its configuration when the caller has it (the file's is not parsed again)."""
    from piston_cli.io.h5md import read_observable

    # only the piston's series and three attributes: read_run would read every attribute and
    # series, several times the cost of this whole analysis
    keys = ("wall_seconds", "stop_reason") + (("config",) if cfg is None else ())
    t, x, attrs = read_observable(path, "piston/position", keys)
    if cfg is None:
        try:
            cfg = from_dict(tomllib.loads(attrs["config"] or ""))
        except (tomllib.TOMLDecodeError, GranpistonError) as exc:
            raise OutputError(f"{path}: cannot analyse the run ({type(exc).__name__}: {exc})") from None
    return analyse_series(t, x, cfg, attrs["wall_seconds"], attrs["stop_reason"], eta_collapse=eta_collapse,
                          wall_distance=wall_distance, onset_fraction=onset_fraction)


def analyse_series(t, x, cfg, wall, stop_reason, *, eta_collapse: float = 0.5, wall_distance: float | None = None,
                   onset_fraction: float = 0.2) -> dict:
    """:func:`analyse_file` of a run's piston series ``(t, x)`` and its wall seconds and stop reason."""
    from piston_cli.analysis.collapse import first_collapse, onset_time

    c = first_collapse(t, x, cfg.Lx, cfg.N1, cfg.N2, cfg.Ly, cfg.sigma,
                       eta_collapse=eta_collapse, wall_distance=wall_distance)
    return dict(
        collapse_side=c.side,
        collapse_time=c.time,
        onset_time=onset_time(t, x, cfg.Lx, onset_fraction),
        X_final=float(x[-1]) if len(x) else None,
        t_final=float(t[-1]) if len(t) else None,
        wall_seconds=float(wall) if wall is not None else None,
        stop_reason=stop_reason,
    )


def run_one(config_toml: str, out: str, checkpoint_every: float = 60.0, flush_seconds: float = 30.0,
            cfg=None) -> dict:
    """Run (or resume, or just analyse) one run of a sweep. Executed in a worker; never raises
    for a run's own failure: the record says ``failed`` with the error message. ``cfg``: the
    configuration ``config_toml`` is the TOML of, when the caller has it (not parsed again)."""
    t0 = time.monotonic()
    out_p = Path(out)
    rec: dict[str, Any] = dict(file=out_p.name, pid=os.getpid(), host=_hostname())
    if cfg is None:
        try:  # parsed once here (~1 ms a time); a bad configuration fails the run below
            cfg = from_dict(tomllib.loads(config_toml))
        except Exception as exc:  # noqa: BLE001
            cfg = exc
    try:  # a no-op once the pool's initializer (or an earlier task on a dask worker) warmed it
        warm = warm_worker((getattr(cfg, "model", "md"),))
        rec["warm_seconds"] = warm["warm_seconds"]
    except Exception as exc:  # pragma: no cover - the real run below reports the cause
        rec["warm_error"] = f"{type(exc).__name__}: {exc}"
    if (out_p.parent / STOP_NAME).exists():  # the sweep was interrupted before this run started
        rec.update(status="interrupted" if out_p.exists() else "pending", error=None)
        return rec
    lock = try_lock(out_p.with_name(out_p.name + ".lock"))
    if lock is None:
        rec.update(status="running", error="another process is running this file")
        return rec
    try:
        _test_kill_hook(out_p)
        return _run_locked(cfg, config_toml, out_p, rec, checkpoint_every, flush_seconds, t0)
    finally:
        unlock(lock)


def _run_locked(cfg, config_toml, out_p, rec, checkpoint_every, flush_seconds, t0) -> dict:
    from piston_cli import runner
    from piston_cli.errors import RunInterrupted

    phases = rec.setdefault("phase_seconds", {})  # for benchmarks/bench_sweep.py; not in the index
    tick = time.monotonic()
    phases["before"] = tick - t0
    try:
        if isinstance(cfg, Exception):
            raise cfg
        status, stored = file_status(out_p)
        ckpt = runner.checkpoint_path(out_p)
        if status == "completed" and stored == config_toml:
            rec["ran"] = "no"
        else:
            resume = (status in ("running", "interrupted") and stored == config_toml
                      and cfg.model == "md" and ckpt.exists())
            rec["ran"] = "resumed" if resume else "started"
            n0 = _numba_state()
            phases["check"] = time.monotonic() - tick
            tick = time.monotonic()
            try:
                summary = runner.run(cfg, out_p, overwrite=not resume, resume=resume, quiet=True,
                                     checkpoint_every=checkpoint_every, flush_seconds=flush_seconds,
                                     config_toml=config_toml)
            except RunInterrupted as exc:
                rec.update(status="interrupted", error=str(exc))
                return rec
            n1 = _numba_state()
            rec["numba_new"] = n1[0] - n0[0]  # specialisations loaded/compiled during this run
            rec["numba_compiled"] = n1[1] - n0[1]
            phases["run"] = time.monotonic() - tick
            tick = time.monotonic()
        if rec["ran"] != "no" and summary.piston is not None:  # written in one piece: no read-back
            t, x, wall = summary.piston
            rec.update(analyse_series(t, x, cfg, wall, summary.stop_reason))
        else:
            rec.update(analyse_file(out_p, cfg=cfg))
        phases["analyse"] = time.monotonic() - tick
        rec["status"] = "completed"
    except Exception as exc:  # noqa: BLE001 - recorded, the sweep goes on
        msg = str(exc) if isinstance(exc, GranpistonError) else f"{type(exc).__name__}: {exc}"
        rec.update(status="failed", error=msg)
    rec["task_seconds"] = time.monotonic() - t0
    return rec


def run_batch(items: Sequence[tuple], checkpoint_every: float = 60.0, flush_seconds: float = 30.0,
              task=run_one) -> list[dict]:
    """Run several runs of a sweep, ``(config_toml, out, cfg)`` each, one after the other in this
    worker (``task(config_toml, out, checkpoint_every, flush_seconds)`` each, :func:`run_one`
    with the parsed ``cfg`` by default); their records, in order. For runs of a few ms each a task
    per run would cost more in process hops and bookkeeping than the runs. Once the sweep is
    stopped (its stop file), the runs not started yet come back pending (run_one)."""
    if task is run_one:
        return [run_one(toml, out, checkpoint_every, flush_seconds, cfg) for toml, out, cfg in items]
    return [task(toml, out, checkpoint_every, flush_seconds) for toml, out, _ in items]


TEST_KILL_ENV = "GRANPISTON_TEST_KILL_RUN"


def _test_kill_hook(out_p: Path) -> None:
    """Tests only: ``GRANPISTON_TEST_KILL_RUN=<run file name>[:always]`` makes the worker that
    runs that file SIGKILL itself once its lock is held: the first time only (a ``<file>.killed``
    marker remembers it), or on every attempt with ``:always``."""
    spec = os.environ.get(TEST_KILL_ENV)
    if not spec:
        return
    name, _, mode = spec.partition(":")
    marker = out_p.with_name(out_p.name + ".killed")
    if out_p.name != name or (mode != "always" and marker.exists()):
        return
    marker.touch()
    os.kill(os.getpid(), signal.SIGKILL)


def _hostname() -> str:
    try:
        return os.uname().nodename
    except AttributeError:  # pragma: no cover
        return ""
