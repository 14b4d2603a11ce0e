"""Run orchestration: output-path checks, the writer's life cycle, signals, the final summary.

This is the only place that decides when an output file is touched:
1. everything that can fail on bad input (configuration, output path, MD initial placement) is
   checked before the file is created or an old one removed, so a failed start leaves any
   existing output untouched;
2. the file is created with status "running", samples stream into it as the engine goes (a
   short ode or langevin run, recomputed rather than resumed, is written in one piece when it
   ends instead: io/h5md_image.py);
3. SIGINT/SIGTERM only set a flag: the engine ends at its next block boundary, writes its
   checkpoint (MD), the file is marked "interrupted" and the run can be resumed with --resume;
4. any other failure marks the file "failed" and is reported as one line.
"""

from __future__ import annotations

import math
import os
import signal
import sys
import time
from contextlib import contextmanager
import dataclasses
from dataclasses import dataclass
from pathlib import Path

from piston_cli import __version__, observables
from piston_cli.config import RunConfig, to_toml
from piston_cli.errors import ConfigError, GranpistonError, OutputError, RunInterrupted
from piston_cli.runtime import RunControl
from piston_cli.sampling import sample_times

ODE_OBSERVABLES = observables.ODE

# Stop reasons that end a run normally (status "completed").
COMPLETED_REASONS = {"t_end", "collapse", "wall_distance", "temperature_ratio", "max_events", "stall"}


def default_output(config_path: str | Path) -> Path:
    """my/fig1.toml, or the scene name fig1 -> ./fig1.h5 (in the working directory)."""
    return Path(Path(config_path).stem + ".h5")


def checkpoint_path(out: Path) -> Path:
    return out.with_name(out.name + ".ckpt")


def check_output(out: Path, *, overwrite: bool, resume: bool) -> None:
    """Refuse an output path that cannot or must not be written; touches nothing."""
    if overwrite and resume:
        raise OutputError("--overwrite and --resume exclude each other")
    if out.is_dir():
        raise OutputError(f"{out}: is a directory; give a file name with -o")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"{out}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{out}: directory {parent} is not writable")
    if out.exists():
        if resume:
            if not os.access(out, os.R_OK | os.W_OK):
                raise OutputError(f"{out}: exists but is not readable and writable")
            return
        if not overwrite:
            raise OutputError(f"{out}: exists; pass --overwrite to replace it or --resume to continue it")
        if not os.access(out, os.W_OK):
            raise OutputError(f"{out}: exists and is not writable")
    elif resume:
        raise OutputError(f"{out}: nothing to resume (no such file); run without --resume")


@contextmanager
def _signals_to(control: RunControl):
    """SIGINT/SIGTERM request a clean stop; a second signal stops at once."""
    previous = {}

    def handler(signum, frame):
        name = signal.Signals(signum).name
        if control.stop_requested:  # second signal: the user really wants out
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return
        control.request_stop(name)

    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            previous[sig] = signal.signal(sig, handler)
        except ValueError:  # not the main thread (e.g. inside a worker): no handlers
            pass
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


@dataclass(frozen=True)
class RunSummary:
    out: Path
    model: str
    status: str
    stop_reason: str
    t_final: float
    wall_seconds: float
    X: float
    T1: float
    T2: float
    events: int | None = None
    collisions: int | None = None
    collapse_time: float | None = None
    collapse_side: str | None = None
    resumed: bool = False
    compiled: int = 0  # numba kernels compiled by this run (a cold cache), 0 when all were cached
    #: wall seconds of the simulation itself (the MD engine's run_md: no imports, placement or
    #: output set-up), over which the rate is given; None: over wall_seconds
    sim_seconds: float | None = None
    #: (time, X, file wall seconds) as written, for a file written in one piece: the sweep's
    #: analysis takes them from here instead of reading the file back
    piston: tuple | None = dataclasses.field(default=None, repr=False, compare=False)

    def text(self) -> str:
        parts = [f"{self.model.upper()} run {self.status} ({self.stop_reason}) at t = {self.t_final:.6g}"]
        if self.events is not None:
            # the counts cover the whole run; after a resume the wall time only this session
            if self.compiled or self.resumed:  # (or mostly compilation): a rate would mislead
                parts.append(f"{self.events:,} events, {self.collisions:,} collisions")
            else:
                secs = self.sim_seconds if self.sim_seconds is not None else self.wall_seconds
                rate = self.collisions / secs if secs > 0 else math.inf
                parts.append(f"{self.events:,} events, {self.collisions:,} collisions ({rate / 1e6:.2f} M/s)")
        parts.append(f"wall {self.wall_seconds:.2f} s"
                     + (" since the resume" if self.resumed else "")
                     + (" (including the one-off numba compilation; cached for the next runs)" if self.compiled else ""))
        parts.append(f"final X = {self.X:.6g}, T1 = {self.T1:.6g}, T2 = {self.T2:.6g}")
        if self.collapse_time is not None:
            parts.append(f"collapse of the {self.collapse_side} chamber at t = {self.collapse_time:.6g}")
        parts.append(f"output {self.out}")
        return "; ".join(parts) + "."


def _stored_config(out: Path) -> tuple[str, str, float]:
    """(config TOML, status, wall seconds of the sessions so far) of an existing output."""
    from piston_cli.io.h5md import read_header

    try:
        h = read_header(out)
    except OutputError as exc:
        raise OutputError(f"{out}: not a granpiston output that can be resumed ({exc})") from None
    return h.config, h.status, h.wall_seconds


def _config_difference(a: str, b: str) -> str:
    import tomllib

    da, db = tomllib.loads(a), tomllib.loads(b)
    flat = lambda d: {
        (f"{k}.{kk}" if isinstance(v, dict) else k): vv
        for k, v in d.items()
        for kk, vv in (v.items() if isinstance(v, dict) else [(None, v)])
    }
    fa, fb = flat(da), flat(db)
    keys = sorted(k for k in set(fa) | set(fb) if fa.get(k) != fb.get(k))
    return ", ".join(keys[:6]) + (" ..." if len(keys) > 6 else "")


def run(
    cfg: RunConfig,
    out: Path,
    *,
    overwrite: bool = False,
    resume: bool = False,
    quiet: bool = False,
    checkpoint_every: float = 60.0,
    flush_seconds: float = 30.0,
    progress_stream=None,
    extra_attrs: dict | None = None,
    config_toml: str | None = None,
) -> RunSummary:
    """Run one configuration into ``out`` (H5MD). Raises GranpistonError subclasses on bad input.
    ``config_toml``: ``to_toml(cfg)`` when the caller has it already (a sweep's worker)."""
    out = Path(out)
    check_output(out, overwrite=overwrite, resume=resume)
    config_toml = to_toml(cfg) if config_toml is None else config_toml
    ckpt = checkpoint_path(out)

    wall_before = 0.0  # wall seconds of the sessions before a resume
    if resume:
        stored, status, wall_before = _stored_config(out)
        if stored != config_toml:
            raise ConfigError(
                f"{out}: the configuration differs from the run stored there ({_config_difference(stored, config_toml)}); "
                "resume with the same configuration and --set values"
            )
        if status == "completed":
            raise _AlreadyDone(out)
        if cfg.model in ("ode", "langevin"):
            resume = False  # the ODE is cheap: an unfinished ODE run is simply recomputed
            wall_before = 0.0
        elif not ckpt.exists():
            raise OutputError(f"{ckpt}: no checkpoint to resume from; rerun with --overwrite")

    times = sample_times(cfg.record, cfg.t_end, cfg.t_start)
    stream = progress_stream if progress_stream is not None else sys.stderr
    show = (not quiet) and hasattr(stream, "isatty") and stream.isatty()

    def compile_notice() -> None:
        # a cold numba cache: the first MD run compiles for ~20-30 s before its first event
        stream.write("granpiston: first MD run with this installation: compiling the kernels "
                     "(~20-30 s, once; cached for the next runs)\n")
        stream.flush()

    on_compile = compile_notice if show else None
    # Everything that can fail on the input is done before the file is touched.
    fixed = None  # time-independent datasets beside the observables (the profiles' bin edges)
    if cfg.model == "md":
        from piston_cli.md import engine as md_engine

        # the run's wall time counts from here, after the engine's import: its set-up (the
        # placement, and on a cold cache most of the numba compile) is part of the run
        t_start = time.monotonic()
        obs_spec = md_engine.MD_OBSERVABLES
        if cfg.record.profiles:
            from piston_cli.md import profiles

            obs_spec = {**obs_spec, **profiles.observables(cfg.record.profiles)}
            fixed = profiles.fixed_datasets(cfg.record.profiles)
        prepared = None if resume else md_engine.prepare(cfg, on_compile)
        species = md_engine.species_of(cfg)
    elif cfg.model == "langevin":
        from piston_cli import langevin as langevin_engine

        t_start = time.monotonic()
        obs_spec = observables.LANGEVIN
        prepared, species = None, None
    else:
        from piston_cli import ode as ode_engine

        t_start = time.monotonic()
        obs_spec = observables.ODE_FRICTION if cfg.ode.piston_friction else ODE_OBSERVABLES
        prepared, species = None, None

    from piston_cli.io.h5md import H5MDWriter
    from piston_cli.io import h5md_image

    # a short run of a model that is recomputed rather than resumed is written in one piece when
    # it ends (io/h5md_image.py: a few ms instead of tens); MD runs and long runs stream
    one_piece = cfg.model != "md" and len(times) <= h5md_image.MAX_SAMPLES
    if not resume:
        for path in (out, ckpt):
            if path.exists():
                path.unlink()

    control = RunControl(checkpoint_every=checkpoint_every)
    bar = None
    if show:
        from piston_cli.progress import ProgressBar

        bar = ProgressBar(cfg.t_end, label=f"{cfg.model} ", stream=stream)
        control.progress = bar

    try:
        writer = h5md_image.H5MDImageWriter(
            out, observables=obs_spec, config_toml=config_toml, seed=cfg.seed, version=__version__,
            box=(cfg.Lx, cfg.Ly),
        ) if one_piece else H5MDWriter(
            out,
            observables=obs_spec,
            config_toml=config_toml,
            seed=cfg.seed,
            version=__version__,
            box=(cfg.Lx, cfg.Ly),
            species=species,
            snapshot_velocities=cfg.record.snapshot_velocities,
            flush_seconds=flush_seconds,
            resume=resume,
            expected_samples=len(times),
            fixed=fixed,
        )
    except OSError as exc:
        raise OutputError(f"{out}: cannot write ({exc.strerror or exc})") from None

    with writer:
        writer.set_attrs(model=cfg.model, **(extra_attrs or {}))
        writer.set_status("running", "")
        with _signals_to(control):
            try:
                if cfg.model == "md":
                    result = md_engine.run_md(cfg, times, writer, control, ckpt, resume=resume,
                                              prepared=prepared, on_compile=on_compile)
                elif cfg.model == "langevin":
                    result = langevin_engine.run_langevin(cfg, times, writer, control)
                else:
                    result = ode_engine.run_ode(cfg, times, writer, control)
            finally:
                if bar is not None:
                    bar.close()
        reason = result.stop_reason
        status = "interrupted" if reason == "interrupted" else "completed"
        # the file's wall time covers every session of the run (a resume adds to it)
        writer.set_attrs(wall_seconds=wall_before + time.monotonic() - t_start)
        writer.close(status, reason)
    if status == "completed" and ckpt.exists():
        ckpt.unlink()  # a finished run needs no checkpoint

    summary = RunSummary(
        out=out,
        model=cfg.model,
        status=status,
        stop_reason=reason,
        t_final=float(result.t_final),
        wall_seconds=time.monotonic() - t_start,
        X=float(result.X),
        T1=float(result.T1),
        T2=float(result.T2),
        events=result.events,
        collisions=result.collisions,
        collapse_time=result.collapse_time,
        collapse_side=result.collapse_side,
        resumed=resume,
        compiled=_numba_compiled() if cfg.model == "md" else 0,
        sim_seconds=result.wall_seconds,
        piston=(*writer.series("piston/position"), writer.attr("wall_seconds")) if one_piece else None,
    )
    if status == "interrupted":
        exc = RunInterrupted(
            f"interrupted by {control.stop_signal} at t = {summary.t_final:.6g}; output {out} is flushed; "
            f"continue with: granpiston run CONFIG -o {out} --resume (and the same --set options, if any)",
        )
        exc.exit_code = 143 if control.stop_signal == "SIGTERM" else 130
        raise exc
    return summary


def _numba_compiled() -> int:
    """How many MD kernel signatures this process compiled (cache misses), not loaded."""
    from piston_cli.md import kernel

    disp = [v for v in vars(kernel).values() if hasattr(v, "stats") and hasattr(v, "signatures")]
    return sum(len(d.stats.cache_misses) for d in disp)


class _AlreadyDone(GranpistonError):
    exit_code = 0

    def __init__(self, out: Path):
        super().__init__(f"{out}: run already completed; nothing to resume")
