"""Ensembles: a Cartesian product of parameter values times K realizations, over any Executor.

A sweep is planned in the calling process and its runs are submitted to a
``concurrent.futures.Executor``: a local ``ProcessPoolExecutor`` by default, or the executor of a
``dask.distributed`` client (``Client(address).get_executor()``) for a cluster. There is no queue
or protocol of our own: the H5MD files are the state of the sweep.

Layout of a sweep directory DIR:

- ``<hash>.h5``: one run per file, named by :func:`~piston_cli.config.config_hash` of its fully
  resolved configuration (seed included), so a run is found again from its parameters alone;
  ``<hash>.h5.ckpt`` while an MD run is unfinished, ``<hash>.h5.lock`` while a process runs it;
- ``index.json``: the plan and the state of every run (rewritten atomically: temp file, fsync,
  rename), with the command that re-runs any single run alone.

Seeds: realization k of every parameter point gets the same seed, the k-th child of
``numpy.random.SeedSequence(base seed).spawn(K)`` (common random numbers across the points; the
first K seeds do not change when K grows, so a sweep can be extended with more seeds).

Idempotent and resumable: the status stored in each file decides. A completed file is not run
again; an interrupted or half-written MD run resumes from its checkpoint (bit for bit); an ODE run,
or an MD run without checkpoint, is rerun from the start.
"""

from __future__ import annotations

import fcntl
import itertools
import json
import math
import os
import shlex
import signal
import sys
import tempfile
import time
import tomllib
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import numpy as np

from piston_cli.config import (
    apply_overrides,
    config_hash,
    from_dict,
    parse_override,
    parse_toml_text,
    to_toml,
)
from piston_cli.errors import ConfigError, GranpistonError, OutputError

INDEX_NAME = "index.json"
INDEX_VERSION = 1
STATUSES = ("pending", "running", "completed", "interrupted", "failed")
SWEEP_LOCK = ".sweep.lock"
STOP_NAME = ".sweep.stop"


class SweepInterrupted(GranpistonError):
    """Ctrl-C / SIGTERM stopped the sweep; finished runs and checkpoints remain; rerun to continue."""

    exit_code = 130


class SweepFailed(GranpistonError):
    """The sweep ended, but some runs failed (recorded in the index with their error)."""

    exit_code = 1


# ----------------------------------------------------------------------------------- planning
@dataclass(frozen=True)
class RunSpec:
    """One planned run."""

    point: dict[str, Any]  # varied key -> value (parsed TOML literal)
    point_raw: dict[str, str]  # varied key -> the literal as given on the command line
    realization: int
    seed: int
    hash: str
    file: str  # file name inside DIR
    config_toml: str  # the resolved configuration (seed included)

    @property
    def model(self) -> str:
        return tomllib.loads(self.config_toml).get("model", "md")


@dataclass
class SweepPlan:
    config_path: str
    overrides: tuple[str, ...]
    vary: dict[str, list[str]]  # key -> raw literals, in the order given
    seeds: int
    base_seed: int
    runs: list[RunSpec] = field(default_factory=list)

    @property
    def keys(self) -> list[str]:
        return list(self.vary)


def parse_vary(items: Iterable[str]) -> dict[str, list[str]]:
    """``["M=10,100", "alpha=0.9,0.95"]`` -> ``{"M": ["10", "100"], "alpha": ["0.9", "0.95"]}``.

    Values are TOML literals separated by commas at the top level (a comma inside brackets or
    quotes does not split), e.g. ``record.snapshots=[0,10],[0,100]`` or ``ode.closure="ideal","enskog"``.
    """
    out: dict[str, list[str]] = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--vary {item!r}: expected KEY=V1,V2,..., e.g. --vary M=10,100,1000")
        key, raw = item.split("=", 1)
        key = key.strip()
        if not key:
            raise ConfigError(f"--vary {item!r}: empty key")
        if key in out:
            raise ConfigError(f"--vary {key}: given twice; list all its values in one --vary")
        if key == "seed":
            raise ConfigError("--vary seed=...: seeds are derived from the base seed; use --seeds K (and --set seed=S)")
        values = _split_top_level(raw)
        if not values or any(not v.strip() for v in values):
            raise ConfigError(f"--vary {item!r}: empty value in the list")
        values = [v.strip() for v in values]
        parsed = [parse_override(f"{key}={v}")[1] for v in values]
        for i, a in enumerate(parsed):
            for b in parsed[:i]:
                if type(a) is type(b) and a == b:
                    raise ConfigError(f"--vary {key}: value {values[i]} is listed twice")
        out[key] = values
    return out


def _split_top_level(raw: str) -> list[str]:
    parts, depth, quote, cur = [], 0, None, []
    for ch in raw:
        if quote:
            cur.append(ch)
            if ch == quote:
                quote = None
        elif ch in "\"'":
            quote = ch
            cur.append(ch)
        elif ch in "[{":
            depth += 1
            cur.append(ch)
        elif ch in "]}":
            depth -= 1
            cur.append(ch)
        elif ch == "," and depth == 0:
            parts.append("".join(cur))
            cur = []
        else:
            cur.append(ch)
    parts.append("".join(cur))
    return parts


def derive_seeds(base_seed: int, k: int) -> list[int]:
    """The K realization seeds: ``SeedSequence(base_seed).spawn(k)``, one 63-bit integer each."""
    children = np.random.SeedSequence(base_seed).spawn(k)
    return [int(c.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1)) for c in children]


def plan_sweep(config_path: str | Path, vary: Sequence[str] | Mapping[str, list[str]], seeds: int,
               overrides: Sequence[str] = ()) -> SweepPlan:
    """Resolve every run of the sweep; any invalid parameter point is rejected here, before a
    single run starts, with the point named in the message."""
    if seeds < 1:
        raise ConfigError(f"--seeds {seeds}: must be at least 1")
    path = Path(config_path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such configuration file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read configuration file ({exc})") from None
    data = parse_toml_text(text, str(path))
    base_data = apply_overrides(data, list(overrides))
    base = from_dict(base_data)  # the base itself must be valid
    vary_d = dict(vary) if isinstance(vary, Mapping) else parse_vary(vary)
    seed_list = derive_seeds(base.seed, seeds)
    plan = SweepPlan(str(path.resolve()), tuple(overrides), vary_d, seeds, base.seed)
    keys = list(vary_d)
    seen: dict[str, str] = {}
    for combo in itertools.product(*(vary_d[k] for k in keys)):
        sets = [f"{k}={v}" for k, v in zip(keys, combo)]
        label = ", ".join(sets) if sets else "the base configuration"
        try:
            point_data = apply_overrides(base_data, sets)
            cfg0 = from_dict(point_data)
        except ConfigError as exc:
            raise ConfigError(f"sweep point {label}: {exc}") from None
        point = {k: parse_override(s)[1] for k, s in zip(keys, sets)}
        for r, s in enumerate(seed_list):
            cfg = cfg0.replace(seed=s)
            h = config_hash(cfg)
            if h in seen:
                raise ConfigError(f"sweep points {seen[h]} and {label} resolve to the same configuration")
            seen[h] = label
            plan.runs.append(RunSpec(point, dict(zip(keys, combo)), r, s, h, f"{h}.h5", to_toml(cfg)))
    return plan


def rerun_command(plan: SweepPlan, spec: RunSpec, out_dir: Path) -> str:
    args = ["granpiston", "run", plan.config_path]
    for o in plan.overrides:
        args += ["--set", o]
    args += ["--set", f"seed={spec.seed}"]
    for k, v in spec.point_raw.items():
        args += ["--set", f"{k}={v}"]
    args += ["-o", str(out_dir / spec.file)]
    return " ".join(shlex.quote(a) for a in args)


# ------------------------------------------------------------------------------ worker side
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


def warm_worker() -> dict:
    """Import the MD engine and run a tiny MD scene once per process, so that the numba kernels
    are loaded from the on-disk cache (or compiled into it) before the first real run. Idempotent."""
    if "seconds" in _WARM:
        return dict(_WARM["info"])
    # pool workers usually fill the cores already: no second process to compile the event loop
    # (md/precompile.py) beside each of them
    os.environ.setdefault("GRANPISTON_PRECOMPILE", "0")
    t0 = time.monotonic()
    from piston_cli import runner

    cfg = from_dict(dict(model="md", N1=4, N2=4, alpha=0.9, M=10.0, Lx=12.0, Ly=6.0, T1=1.0, T2=1.0,
                         t_end=5.0, seed=1, record={"per_decade": 2}))
    _WARM["dispatchers"] = _dispatchers()
    from piston_cli.md.precompile import gc_paused

    # on a cold cache this compiles every kernel here: with the cyclic garbage collector paused,
    # as a run's own compiles are (numba's front end ~25 % faster)
    with gc_paused(), tempfile.TemporaryDirectory(prefix="granpiston-warm-") as tmp:
        runner.run(cfg, Path(tmp) / "warm.h5", quiet=True, checkpoint_every=1e9, flush_seconds=1e9)
    loaded, misses = _numba_state()
    _WARM["seconds"] = time.monotonic() - t0
    _WARM["info"] = dict(pid=os.getpid(), warm_seconds=_WARM["seconds"], numba_loaded=loaded, numba_compiled=misses)
    return dict(_WARM["info"])


def _pool_initializer() -> None:
    """Local pool workers: own process group (a terminal Ctrl-C reaches only the parent, which
    forwards exactly one SIGINT to each worker), SIGINT ignored while idle (the runner installs
    its own handler for the duration of a run), then the numba warm-up."""
    try:
        os.setpgrp()
    except OSError:
        pass
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        warm_worker()
    except Exception:  # a failed warm-up shows again, with its message, in the first run
        pass


def file_status(path: Path) -> tuple[str, str]:
    """(status, stored config TOML) of a run file; ("", "") if missing or unreadable."""
    if not path.exists():
        return "", ""
    import h5py

    try:
        with h5py.File(path, "r") as f:
            p = f["parameters"].attrs
            dec = lambda v: v.decode() if isinstance(v, bytes) else ("" if v is None else str(v))
            return dec(p.get("status", "")), dec(p.get("config", ""))
    except Exception:
        return "damaged", ""


def analyse_file(path: Path, *, eta_collapse: float = 0.5, wall_distance: float | None = None,
                 onset_fraction: float = 0.2) -> dict:
    """Collapse side and time, onset time, final X, wall time, stop reason of one run file."""
    from piston_cli.analysis.collapse import first_collapse, onset_time
    from piston_cli.io.h5md import read_run

    d = read_run(path)
    try:
        cfg = from_dict(tomllib.loads(d.config_toml))
        x = d.obs["piston/position"]
    except (tomllib.TOMLDecodeError, KeyError, GranpistonError) as exc:
        raise OutputError(f"{path}: cannot analyse the run ({type(exc).__name__}: {exc})") from None
    c = first_collapse(d.time, x, cfg.Lx, cfg.N1, cfg.N2, cfg.Ly, cfg.sigma,
                       eta_collapse=eta_collapse, wall_distance=wall_distance)
    wall = d.attrs.get("wall_seconds")
    return dict(
        collapse_side=c.side,
        collapse_time=c.time,
        onset_time=onset_time(d.time, x, cfg.Lx, onset_fraction),
        X_final=float(x[-1]) if len(x) else None,
        t_final=float(d.time[-1]) if len(d.time) else None,
        wall_seconds=float(wall) if wall is not None else None,
        stop_reason=d.attrs.get("stop_reason"),
    )


def run_one(config_toml: str, out: str, checkpoint_every: float = 60.0, flush_seconds: float = 30.0) -> dict:
    """Run (or resume, or just analyse) one run of a sweep. Executed in a worker; never raises
    for a run's own failure: the record says ``failed`` with the error message."""
    t0 = time.monotonic()
    out_p = Path(out)
    rec: dict[str, Any] = dict(file=out_p.name, pid=os.getpid(), host=_hostname())
    try:
        warm = warm_worker()
        rec["warm_seconds"] = warm["warm_seconds"]
    except Exception as exc:  # pragma: no cover - the real run below reports the cause
        rec["warm_error"] = f"{type(exc).__name__}: {exc}"
    if (out_p.parent / STOP_NAME).exists():  # the sweep was interrupted before this run started
        rec.update(status="interrupted" if out_p.exists() else "pending", error=None)
        return rec
    lock = _try_lock(out_p.with_name(out_p.name + ".lock"))
    if lock is None:
        rec.update(status="running", error="another process is running this file")
        return rec
    try:
        return _run_locked(config_toml, out_p, rec, checkpoint_every, flush_seconds, t0)
    finally:
        _unlock(lock)


def _run_locked(config_toml, out_p, rec, checkpoint_every, flush_seconds, t0) -> dict:
    from piston_cli import runner
    from piston_cli.errors import RunInterrupted

    try:
        cfg = from_dict(tomllib.loads(config_toml))
        status, stored = file_status(out_p)
        ckpt = runner.checkpoint_path(out_p)
        if status == "completed" and stored == config_toml:
            rec["ran"] = "no"
        else:
            resume = (status in ("running", "interrupted") and stored == config_toml
                      and cfg.model == "md" and ckpt.exists())
            rec["ran"] = "resumed" if resume else "started"
            n0 = _numba_state()
            try:
                runner.run(cfg, out_p, overwrite=not resume, resume=resume, quiet=True,
                           checkpoint_every=checkpoint_every, flush_seconds=flush_seconds)
            except RunInterrupted as exc:
                rec.update(status="interrupted", error=str(exc))
                return rec
            n1 = _numba_state()
            rec["numba_new"] = n1[0] - n0[0]  # specialisations loaded/compiled during this run
            rec["numba_compiled"] = n1[1] - n0[1]
        rec.update(analyse_file(out_p))
        rec["status"] = "completed"
    except Exception as exc:  # noqa: BLE001 - recorded, the sweep goes on
        msg = str(exc) if isinstance(exc, GranpistonError) else f"{type(exc).__name__}: {exc}"
        rec.update(status="failed", error=msg)
    rec["task_seconds"] = time.monotonic() - t0
    return rec


def _hostname() -> str:
    try:
        return os.uname().nodename
    except AttributeError:  # pragma: no cover
        return ""


def _try_lock(path: Path):
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError:
        return -1  # cannot create a lock file (read-only dir?): run unlocked, the runner reports
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    try:  # the holder before us may have unlinked the file after we opened it: lock the live one
        same = os.stat(path).st_ino == os.fstat(fd).st_ino
    except OSError:
        same = False
    if not same:
        os.close(fd)
        return _try_lock(path)
    return (fd, path)


def _unlock(lock) -> None:
    if lock == -1 or lock is None:
        return
    fd, path = lock
    try:
        path.unlink()
    except OSError:
        pass
    fcntl.flock(fd, fcntl.LOCK_UN)
    os.close(fd)


# ------------------------------------------------------------------------------------ index
def write_json_atomic(path: Path, obj: Any) -> None:
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(obj, f, indent=1, allow_nan=False, default=_json_default)
            f.write("\n")
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    try:  # the rename itself is durable once the directory is synced
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:
        pass


def _json_default(v):
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.floating,)):
        return float(v)
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    raise TypeError(type(v))


def _jsonable(v):
    if isinstance(v, float) and not math.isfinite(v):
        return "inf" if v > 0 else ("-inf" if v < 0 else None)
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    return v


def read_index(out_dir: Path) -> dict:
    p = Path(out_dir) / INDEX_NAME
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise OutputError(f"{out_dir}: no {INDEX_NAME}; not a sweep directory (run granpiston sweep first)") from None
    except (OSError, ValueError) as exc:
        raise OutputError(f"{p}: unreadable sweep index ({exc})") from None


_WORKER_KEYS = ("host", "pid", "ran", "task_seconds", "warm_seconds", "numba_new", "numba_compiled")
_RESULT_KEYS = ("collapse_side", "collapse_time", "onset_time", "X_final", "t_final", "wall_seconds", "stop_reason")


class _Index:
    def __init__(self, out_dir: Path, plan: SweepPlan):
        self.path = out_dir / INDEX_NAME
        self.out_dir = out_dir
        self.plan = plan
        self.entries: dict[str, dict] = {}
        self.started = time.time()
        old = {}
        if self.path.exists():
            try:
                old = {e["hash"]: e for e in json.loads(self.path.read_text()).get("runs", [])}
            except (OSError, ValueError, KeyError, TypeError):
                old = {}
        self.old = old
        for spec in plan.runs:
            e = dict(
                hash=spec.hash, file=spec.file, params=_jsonable(spec.point), realization=spec.realization,
                seed=spec.seed, model=spec.model, status="pending", error=None,
                **{k: None for k in _RESULT_KEYS}, worker=None,
                command=rerun_command(plan, spec, out_dir),
            )
            self.entries[spec.hash] = e
        self._last = 0.0
        self.dirty = True

    def update(self, h: str, rec: Mapping[str, Any]) -> None:
        e = self.entries[h]
        for k in ("status", "error", *_RESULT_KEYS):
            if k in rec:
                e[k] = _jsonable(rec[k])
        w = {k: rec[k] for k in _WORKER_KEYS if k in rec}
        if w:
            e["worker"] = _jsonable(w)
        if e["status"] == "completed":
            e["error"] = None
        self.dirty = True

    def counts(self) -> dict[str, int]:
        c = {s: 0 for s in STATUSES}
        for e in self.entries.values():
            c[e["status"]] = c.get(e["status"], 0) + 1
        return c

    def write(self, force: bool = True) -> None:
        now = time.monotonic()
        if not force and (not self.dirty or now - self._last < 1.0):
            return
        self._last = now
        self.dirty = False
        p = self.plan
        doc = dict(
            version=INDEX_VERSION,
            config=p.config_path,
            overrides=list(p.overrides),
            vary={k: [_jsonable(parse_override(f"{k}={v}")[1]) for v in vs] for k, vs in p.vary.items()},
            vary_literals=p.vary,
            seeds=p.seeds,
            base_seed=p.base_seed,
            updated=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            counts=self.counts(),
            runs=list(self.entries.values()),
        )
        write_json_atomic(self.path, doc)


# ------------------------------------------------------------------------------ execution
class _Progress:
    def __init__(self, total: int, stream, enabled: bool | None = None):
        self.total = total
        self.stream = stream
        self.enabled = (hasattr(stream, "isatty") and stream.isatty()) if enabled is None else enabled
        self.t0 = time.monotonic()
        self.done_here = 0
        self._last = 0.0
        self._shown = False

    def show(self, counts: Mapping[str, int], running: int, force=False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if not force and now - self._last < 0.5:
            return
        self._last = now
        done = counts.get("completed", 0)
        failed = counts.get("failed", 0)
        left = self.total - done - failed
        eta = "?"
        if self.done_here > 0 and left > 0:
            eta = _fmt_seconds((now - self.t0) / self.done_here * left)
        elif left == 0:
            eta = "0s"
        line = f"sweep: {done}/{self.total} done, {running} running, {failed} failed, ETA {eta}"
        self.stream.write("\r" + line + "\x1b[K")
        self.stream.flush()
        self._shown = True

    def close(self) -> None:
        if self.enabled and self._shown:
            self.stream.write("\n")
            self.stream.flush()


def _fmt_seconds(s: float) -> str:
    s = int(round(s))
    if s < 60:
        return f"{s}s"
    if s < 3600:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s // 3600}h{(s % 3600) // 60:02d}m"


@dataclass
class SweepResult:
    out_dir: Path
    total: int
    counts: dict[str, int]
    ran: int  # runs executed (started or resumed) in this call
    skipped: int  # runs found completed
    records: list[dict]
    wall_seconds: float

    def text(self) -> str:
        c = self.counts
        return (f"sweep {self.out_dir}: {c.get('completed', 0)}/{self.total} completed "
                f"({self.ran} run now, {self.skipped} already done), {c.get('failed', 0)} failed, "
                f"{c.get('interrupted', 0) + c.get('pending', 0) + c.get('running', 0)} unfinished; "
                f"wall {self.wall_seconds:.1f} s; index {self.out_dir / INDEX_NAME}")


def local_executor(workers: int | None = None) -> Executor:
    """The local default: a spawn-context process pool whose workers warm the numba cache once."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    n = workers or os.cpu_count() or 1
    return ProcessPoolExecutor(max_workers=n, mp_context=mp.get_context("spawn"), initializer=_pool_initializer)


def _worker_pids(executor: Executor) -> list[int]:
    procs = getattr(executor, "_processes", None)  # ProcessPoolExecutor's workers
    if not procs:
        return []
    return [p.pid for p in list(procs.values()) if p.pid and p.is_alive()]


def run_sweep(plan: SweepPlan, out_dir: str | Path, executor: Executor, *,
              checkpoint_every: float = 60.0, flush_seconds: float = 30.0,
              progress_stream=None, progress: bool | None = None,
              task: Callable[..., dict] = run_one, slots: int | None = None) -> SweepResult:
    """Run the planned sweep on ``executor`` into ``out_dir`` (created if needed).

    Completed runs (by the status stored in their files) are not submitted again. Raises
    :class:`SweepInterrupted` on Ctrl-C/SIGTERM after cancelling what has not started, asking the
    runs in progress to stop (local pool: one SIGINT each; they write a checkpoint) and writing
    the index. Failed runs are recorded (status, error) and do not stop the others.
    """
    out_dir = Path(out_dir)
    t_start = time.monotonic()
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputError(f"{out_dir}: exists and is not a directory")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{out_dir}: cannot create directory ({exc.strerror or exc})") from None
    if not os.access(out_dir, os.W_OK | os.X_OK):
        raise OutputError(f"{out_dir}: directory is not writable")
    dir_lock = _try_lock(out_dir / SWEEP_LOCK)
    if dir_lock is None:
        raise OutputError(f"{out_dir}: another granpiston sweep is running in this directory")
    stream = progress_stream if progress_stream is not None else sys.stderr
    if slots is None:
        slots = getattr(executor, "_max_workers", None)  # ProcessPoolExecutor / ThreadPoolExecutor
    try:
        return _run_sweep_locked(plan, out_dir, executor, checkpoint_every, flush_seconds, stream,
                                 progress, task, t_start, slots)
    finally:
        _unlock(dir_lock)


def _run_sweep_locked(plan, out_dir, executor, checkpoint_every, flush_seconds, stream, progress,
                      task, t_start, slots) -> SweepResult:
    stop_file = out_dir / STOP_NAME
    if stop_file.exists():  # left by an interrupted call: this call runs again
        stop_file.unlink()
    index = _Index(out_dir, plan)
    records: list[dict] = []
    todo: list[RunSpec] = []
    skipped = 0
    for spec in plan.runs:
        path = out_dir / spec.file
        status, stored = file_status(path)
        if status == "completed" and stored == spec.config_toml:
            old = index.old.get(spec.hash)
            if old and old.get("status") == "completed":
                index.update(spec.hash, {k: old.get(k) for k in ("status", *_RESULT_KEYS)})
                if isinstance(old.get("worker"), dict):
                    index.entries[spec.hash]["worker"] = old["worker"]
            else:
                try:
                    index.update(spec.hash, dict(status="completed", **analyse_file(path)))
                except GranpistonError as exc:
                    index.update(spec.hash, dict(status="failed", error=str(exc)))
                    continue
            skipped += 1
            continue
        if status in ("interrupted", "running"):
            index.update(spec.hash, dict(status="interrupted"))
        todo.append(spec)
    index.write()

    prog = _Progress(len(plan.runs), stream, progress)
    futures: dict[Future, RunSpec] = {}
    ran = 0
    interrupted: str | bool = False
    old_term = None

    terminated = []

    def on_term(signum, frame):
        terminated.append(signum)
        raise KeyboardInterrupt

    try:
        old_term = signal.signal(signal.SIGTERM, on_term)
    except ValueError:  # not the main thread
        old_term = None
    try:
        try:
            for spec in todo:
                fut = executor.submit(task, spec.config_toml, str(out_dir / spec.file), checkpoint_every, flush_seconds)
                futures[fut] = spec
            pending = set(futures)
            while pending:
                done, pending = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
                for fut in done:
                    ran += _collect(fut, futures[fut], index, records, prog)
                n_running = _mark_running(pending, futures, index, slots)
                index.write(force=False)
                prog.show(index.counts(), n_running)
        except KeyboardInterrupt:
            interrupted = "SIGTERM" if terminated else "SIGINT"
            _stop(executor, futures, index, records, prog, stop_file)
    finally:
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)
        prog.show(index.counts(), 0, force=True)
        prog.close()
        local_pool = isinstance(executor, ProcessPoolExecutor)  # its runs are stopped and collected
        if interrupted:
            _refresh_unfinished(index, out_dir, still_running_elsewhere=not local_pool)
        for h, e in index.entries.items():  # a local run is not "running" once we return
            if e["status"] == "running" and (local_pool or not interrupted):
                e["status"] = "interrupted" if (out_dir / e["file"]).exists() else "pending"
        index.write()
    counts = index.counts()
    result = SweepResult(out_dir, len(plan.runs), counts, ran, skipped, records, time.monotonic() - t_start)
    if interrupted:
        elsewhere = f"{counts['running']} still running on the cluster (they finish there), " if counts["running"] else ""
        exc = SweepInterrupted(
            f"sweep interrupted: {counts['completed']}/{len(plan.runs)} completed, {elsewhere}"
            f"{counts['interrupted']} interrupted (an MD run resumes from its checkpoint), {counts['pending']} not started; "
            f"rerun the same command to continue. Index {out_dir / INDEX_NAME}"
        )
        exc.exit_code = 143 if interrupted == "SIGTERM" else 130
        raise exc
    return result


def _refresh_unfinished(index: _Index, out_dir: Path, still_running_elsewhere: bool) -> None:
    """After an interrupt, the unfinished entries say what their files say. On a cluster the runs
    already started cannot be stopped from here: their files are "running" and stay so listed."""
    for e in index.entries.values():
        if e["status"] in ("completed", "failed"):
            continue
        st, _ = file_status(out_dir / e["file"])
        if st == "":
            e["status"] = "pending"
        elif st == "completed":
            try:
                index.update(e["hash"], dict(status="completed", **analyse_file(out_dir / e["file"])))
            except GranpistonError:
                e["status"] = "interrupted"
        elif st == "running" and still_running_elsewhere:
            e["status"] = "running"
        else:
            e["status"] = "interrupted"
    index.dirty = True


def _collect(fut: Future, spec: RunSpec, index: _Index, records: list, prog: _Progress) -> int:
    if fut.cancelled():
        return 0
    try:
        rec = fut.result()
    except Exception as exc:  # the task itself died (worker lost, pickling, ...)
        rec = dict(file=spec.file, status="failed", error=f"{type(exc).__name__}: {exc}")
    rec = dict(rec, hash=spec.hash)
    records.append(rec)
    index.update(spec.hash, rec)
    index.write(force=False)
    if rec.get("status") in ("completed", "failed"):
        prog.done_here += 1
    return 1 if rec.get("ran") in ("started", "resumed") else 0


def _mark_running(pending, futures, index: _Index, slots: int | None) -> int:
    """Mark the runs in progress; returns their number. A dask executor's futures do not report
    running, so there the count is the number of unfinished runs capped at the worker slots."""
    running = [f for f in pending if f.running()]
    for f in running:
        e = index.entries[futures[f].hash]
        if e["status"] in ("pending", "interrupted"):
            e["status"] = "running"
            index.dirty = True
    if not running and slots:
        return min(len(pending), slots)
    return min(len(running), slots) if slots else len(running)


def _stop(executor: Executor, futures: dict, index: _Index, records: list, prog: _Progress,
          stop_file: Path) -> None:
    """Ctrl-C: cancel what has not started, ask the running runs to checkpoint, collect them."""
    try:  # tasks already handed to a worker but not started yet see it and do not start
        stop_file.touch()
    except OSError:
        pass
    not_done = [f for f in futures if not f.done()]
    for f in not_done:
        f.cancel()
    running = [f for f in not_done if not f.cancelled()]
    pids = _worker_pids(executor)
    if not pids:  # e.g. a dask cluster: running tasks cannot be interrupted from here; they
        return    # finish on their workers and the next sweep call finds their files completed
    for pid in pids:
        try:
            os.kill(pid, signal.SIGINT)
        except OSError:
            pass
    try:
        done, _ = wait(running, timeout=120)
    except KeyboardInterrupt:  # second Ctrl-C: do not wait any longer
        for pid in pids:
            try:
                os.kill(pid, signal.SIGINT)  # the runner's second signal ends the worker at once
            except OSError:
                pass
        done = [f for f in running if f.done()]
    for f in done:
        _collect(f, futures[f], index, records, prog)
    shutdown = getattr(executor, "shutdown", None)
    if shutdown is not None:
        try:
            shutdown(wait=False, cancel_futures=True)
        except TypeError:
            shutdown(wait=False)


@contextmanager
def open_executor(workers: int | None = None, scheduler: str | None = None):
    """``(executor, slots)``: a dask.distributed client's executor when ``scheduler`` is given
    (``tcp://HOST:PORT``; slots = the cluster's worker threads), else the local process pool."""
    if scheduler:
        try:
            from distributed import Client
        except ImportError:
            raise GranpistonError("--scheduler needs the 'distributed' package (pip install distributed)") from None
        try:
            if scheduler.endswith(".json") and Path(scheduler).is_file():  # dask scheduler --scheduler-file
                client = Client(scheduler_file=scheduler, timeout="10s")
            else:
                client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise GranpistonError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        try:
            yield client.get_executor(pure=False), (sum(client.nthreads().values()) or None)
        finally:
            client.close()
        return
    ex = local_executor(workers)
    try:
        yield ex, ex._max_workers
    finally:
        ex.shutdown(wait=True, cancel_futures=True)


def sweep(config_path, vary, seeds, out_dir, *, overrides=(), workers: int | None = None,
          scheduler: str | None = None, executor: Executor | None = None, **kw) -> SweepResult:
    """Plan and run a sweep: on ``executor`` if given, else on a dask scheduler at ``scheduler``
    (``tcp://HOST:PORT``), else on a local process pool of ``workers`` processes."""
    plan = plan_sweep(config_path, vary, seeds, overrides)
    if executor is not None:
        return run_sweep(plan, out_dir, executor, **kw)
    with open_executor(workers, scheduler) as (ex, slots):
        kw.setdefault("slots", slots)
        return run_sweep(plan, out_dir, ex, **kw)
