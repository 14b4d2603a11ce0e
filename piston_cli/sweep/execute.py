"""Executing a sweep on any ``concurrent.futures.Executor``: the local process pool or a
dask.distributed client's executor; progress, Ctrl-C/SIGTERM, the index kept up to date."""

from __future__ import annotations

import os
import queue
import signal
import sys
import time
from concurrent.futures import Executor, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping, Sequence

from piston_cli.errors import GranpistonError, OutputError
from piston_cli.sweep.index import (
    INDEX_NAME,
    STOP_NAME,
    SWEEP_LOCK,
    RESULT_KEYS,
    Index,
    try_lock,
    unlock,
)
from piston_cli.sweep.crash import LocalPool, after_crash, is_broken
from piston_cli.sweep.plan import RunSpec, SweepPlan, plan_sweep
from piston_cli.sweep.worker import analyse_file, file_status, pool_initializer, run_batch, run_one

#: most runs of a cheap model (not MD) per worker task; an MD run is a task of its own
MAX_BATCH = 32


class SweepInterrupted(GranpistonError):
    """Ctrl-C / SIGTERM stopped the sweep; finished runs and checkpoints remain; rerun to continue."""

    exit_code = 130


class SweepFailed(GranpistonError):
    """The sweep ended, but some runs failed (recorded in the index with their error)."""

    exit_code = 1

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

    def note(self, msg: str) -> None:
        """One line on the stream, below the progress line if one is shown."""
        try:
            self.stream.write(("\n" if self.enabled and self._shown else "") + msg + "\n")
            self.stream.flush()
        except (OSError, ValueError):
            pass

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


def local_executor(workers: int | None = None, models: Sequence[str] = ("md",)) -> Executor:
    """The local default: a spawn-context process pool whose workers warm up once for the given
    models (for "md": the numba kernels loaded; an ODE-only sweep does not pay for that)."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    n = workers or os.cpu_count() or 1
    return ProcessPoolExecutor(max_workers=n, mp_context=mp.get_context("spawn"), initializer=pool_initializer,
                               initargs=(tuple(models),))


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
    dir_lock = try_lock(out_dir / SWEEP_LOCK)
    if dir_lock is None:
        raise OutputError(f"{out_dir}: another granpiston sweep is running in this directory")
    stream = progress_stream if progress_stream is not None else sys.stderr
    if slots is None:
        slots = getattr(executor, "_max_workers", None)  # ProcessPoolExecutor / ThreadPoolExecutor
    try:
        return _run_sweep_locked(plan, out_dir, executor, checkpoint_every, flush_seconds, stream,
                                 progress, task, t_start, slots)
    finally:
        unlock(dir_lock)


def _run_sweep_locked(plan, out_dir, executor, checkpoint_every, flush_seconds, stream, progress,
                      task, t_start, slots) -> SweepResult:
    stop_file = out_dir / STOP_NAME
    if stop_file.exists():  # left by an interrupted call: this call runs again
        stop_file.unlink()
    index = Index(out_dir, plan)
    records: list[dict] = []
    todo: list[RunSpec] = []
    skipped = 0
    for spec in plan.runs:
        path = out_dir / spec.file
        status, stored = file_status(path)
        if status == "completed" and stored == spec.config_toml:
            old = index.old.get(spec.hash)
            if old and old.get("status") == "completed":
                index.update(spec.hash, {k: old.get(k) for k in ("status", *RESULT_KEYS)})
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
    futures: dict[Future, list[RunSpec]] = {}  # task -> its runs
    ran = 0
    interrupted: str | bool = False
    old_term = None

    terminated = []

    def on_term(signum, frame):
        terminated.append(signum)
        raise KeyboardInterrupt

    def on_int(signum, frame):
        raise KeyboardInterrupt

    old_int = None
    try:
        old_term = signal.signal(signal.SIGTERM, on_term)
        # as a run does (runner._signals_to): Ctrl-C stops the sweep even when it was started
        # with SIGINT ignored (a background job of a non-interactive shell), where Python
        # installs no KeyboardInterrupt of its own
        old_int = signal.signal(signal.SIGINT, on_int)
    except ValueError:  # not the main thread
        old_term = None
    pool = LocalPool(executor)
    crashes: dict[str, int] = {}  # run hash -> times the worker running it died

    finished: queue.SimpleQueue = queue.SimpleQueue()  # futures, as they finish
    # runs resubmitted after a crash: one that had finished before its batch broke comes back
    # "ran": "no" (its file is complete) and was still run by this call
    redone: set[str] = set()

    def submit(specs: list[RunSpec]) -> Future:
        items = [(spec.config_toml, str(out_dir / spec.file), spec.config) for spec in specs]
        fut = pool.submit(run_batch, items, checkpoint_every, flush_seconds, task)
        futures[fut] = specs
        fut.add_done_callback(finished.put)
        return fut

    try:
        try:
            pending = {submit(b) for b in _batches(todo, slots)}
            last_show = 0.0
            while pending:
                # O(1) per finished task: no wait() over every pending future at each wake-up
                done = _drain(finished, timeout=0.5) & pending
                pending -= done
                if any(is_broken(f) for f in done):
                    # a broken local pool fails all its futures at once, the innocent ones too
                    wait(pending)
                    done, pending = done | pending, set()
                    codes = pool.replace()
                    victims = [spec for f in done if is_broken(f) for spec in futures[f]]
                    for fut in done:
                        if not is_broken(fut):
                            ran += _collect(fut, futures[fut], index, records, prog)
                    again = after_crash(victims, codes, crashes, out_dir, index, records, prog)
                    redone.update(spec.hash for spec in again)
                    pending = {submit(b) for b in _batches(again, slots)}
                else:
                    for fut in done:
                        ran += _collect(fut, futures[fut], index, records, prog, redone)
                now = time.monotonic()
                if now - last_show >= 0.5 or not pending:  # the per-run scans, twice a second
                    last_show = now
                    pool.note_processes()
                    n_running = _mark_running(pending, futures, index, slots)
                    index.write(force=False)
                    prog.show(index.counts(), n_running)
        except KeyboardInterrupt:
            interrupted = "SIGTERM" if terminated else "SIGINT"
            _stop(pool.current, futures, index, records, prog, stop_file)
    finally:
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)
        if old_int is not None:
            signal.signal(signal.SIGINT, old_int)
        pool.close()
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


def _drain(finished: queue.SimpleQueue, timeout: float) -> set:
    """The futures finished so far: waits up to ``timeout`` for the first one, then takes all."""
    try:
        out = {finished.get(timeout=timeout)}
    except queue.Empty:
        return set()
    while True:
        try:
            out.add(finished.get_nowait())
        except queue.Empty:
            return out

def _refresh_unfinished(index: Index, out_dir: Path, still_running_elsewhere: bool) -> None:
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


def _batches(specs: list[RunSpec], slots: int | None) -> list[list[RunSpec]]:
    """The worker tasks: each MD run alone (it runs for seconds to hours, checkpoints, and is what
    a crashed worker is found by), the runs of the cheap models in batches of up to MAX_BATCH, so
    that every worker still gets about four batches (the last ones balance the load)."""
    md = [[s] for s in specs if s.model == "md"]
    cheap = [s for s in specs if s.model != "md"]
    size = max(1, min(MAX_BATCH, len(cheap) // (4 * (slots or os.cpu_count() or 1))))
    return md + [cheap[i:i + size] for i in range(0, len(cheap), size)]


def _collect(fut: Future, specs: list[RunSpec], index: Index, records: list, prog: _Progress,
             redone: set[str] = frozenset()) -> int:
    """Record a finished task's runs in the index; returns how many of them ran (in this call)."""
    if fut.cancelled():
        return 0
    try:
        recs = fut.result()
    except Exception as exc:  # the task itself died (worker lost, pickling, ...)
        recs = [dict(file=spec.file, status="failed", error=f"{type(exc).__name__}: {exc}") for spec in specs]
    ran = 0
    for spec, rec in zip(specs, recs):
        rec = dict(rec, hash=spec.hash)
        records.append(rec)
        index.update(spec.hash, rec)
        if rec.get("status") in ("completed", "failed"):
            prog.done_here += 1
        ran += 1 if rec.get("ran") in ("started", "resumed") or (rec.get("ran") == "no" and spec.hash in redone) else 0
    index.write(force=False)
    return ran


def _mark_running(pending, futures, index: Index, slots: int | None) -> int:
    """Mark the runs in progress; returns their number. A dask executor's futures do not report
    running, so there the count is the number of unfinished tasks capped at the worker slots. A
    batch's runs are not marked (which of them runs is not known here; each lasts a few ms)."""
    running = [f for f in pending if f.running()]
    for f in running:
        if len(futures[f]) != 1:
            continue
        e = index.entries[futures[f][0].hash]
        if e["status"] in ("pending", "interrupted"):
            e["status"] = "running"
            index.dirty = True
    if not running and slots:
        return min(len(pending), slots)
    return min(len(running), slots) if slots else len(running)


def _stop(executor: Executor, futures: dict, index: Index, records: list, prog: _Progress,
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
def open_executor(workers: int | None = None, scheduler: str | None = None, models: Sequence[str] = ("md",)):
    """``(executor, slots)``: a dask.distributed client's executor when ``scheduler`` is given
    (``tcp://HOST:PORT``; slots = the cluster's worker threads; a dask worker warms up on its
    first task), else the local process pool, warmed up for ``models``."""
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
    ex = local_executor(workers, models)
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
    with open_executor(workers, scheduler, plan.models) as (ex, slots):
        kw.setdefault("slots", slots)
        return run_sweep(plan, out_dir, ex, **kw)
