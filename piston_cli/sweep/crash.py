"""A local process pool that survives a dying worker (OOM kill, segfault).

A worker that dies breaks a ``ProcessPoolExecutor``: every future it holds fails with
``BrokenProcessPool``. :class:`LocalPool` starts a fresh pool of the same make, and
:func:`after_crash` decides which of the failed runs to submit again: the run whose worker died
once more (failed with the cause if its worker dies again), every other one without counting.
"""

from __future__ import annotations

import signal
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from piston_cli.sweep.index import Index, lock_pid
from piston_cli.sweep.plan import RunSpec


class LocalPool:
    """The executor runs are submitted to. A local process pool broken by a dying worker (OOM
    kill, segfault) is replaced by a fresh one of the same make; the replacements are ours to
    shut down. ``procs`` keeps the current pool's processes, whose exit codes name the cause."""

    def __init__(self, executor: Executor):
        self.current = executor
        self.ours: list[Executor] = []
        self.procs: dict = {}

    def note_processes(self) -> None:
        self.procs.update(getattr(self.current, "_processes", None) or {})

    def submit(self, *args) -> Future:
        try:
            fut = self.current.submit(*args)
        except BrokenProcessPool as exc:  # broke since the last wait: this run joins its victims
            fut = Future()
            fut.set_exception(exc)
        self.note_processes()
        return fut

    def replace(self) -> dict[int, int | None]:
        """Wait until the broken pool's workers have exited (a run in progress in a surviving
        worker writes its checkpoint on the pool's SIGTERM and frees its file), start a fresh pool,
        and return the old workers' exit codes by pid."""
        old = self.current
        old.shutdown(wait=True)
        codes = {pid: p.exitcode for pid, p in self.procs.items()}
        self.current = ProcessPoolExecutor(max_workers=old._max_workers, mp_context=old._mp_context,
                                           initializer=old._initializer, initargs=old._initargs)
        self.ours.append(self.current)
        self.procs = {}
        return codes

    def close(self) -> None:
        for ex in self.ours:
            ex.shutdown(wait=True, cancel_futures=True)


def is_broken(fut: Future) -> bool:
    return not fut.cancelled() and isinstance(fut.exception(), BrokenProcessPool)


def exit_cause(code: int | None) -> str:
    if code is None:
        return "its worker process was lost"
    if code < 0:
        try:
            return f"its worker process was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"its worker process was killed by signal {-code}"
    return f"its worker process exited with code {code}"


def after_crash(victims: list[RunSpec], codes: dict[int, int | None], crashes: dict[str, int],
                out_dir: Path, index: Index, records: list, prog) -> list[RunSpec]:
    """The runs a broken pool failed: the ones to submit again to the fresh pool.

    A run was in flight if its lock file names a worker of the broken pool (the lock file stays
    when its holder dies; a run that ends, or stops on the pool's SIGTERM, removes it). The dead
    worker is the one whose exit was neither clean nor that SIGTERM; if none is, every run in
    flight counts. Such a run is run once more and failed with the cause if its worker dies again;
    the other victims are resubmitted without counting. ``prog`` is the sweep's progress line
    (``note``, ``done_here``)."""
    causes = {}  # run hash -> the exit of the worker that held its lock
    for spec in victims:
        pid = lock_pid(out_dir / (spec.file + ".lock"))
        if pid in codes:
            causes[spec.hash] = codes[pid]
    dead = {h for h, c in causes.items() if c not in (0, -signal.SIGTERM)} or set(causes)
    causes = {h: exit_cause(c) for h, c in causes.items()}
    if not causes:  # a worker died outside any run (in its warm-up, say): count the break itself
        crashes[""] = crashes.get("", 0) + 1
        if crashes[""] >= 3:  # no run can start: fail them all rather than loop
            cause = next((exit_cause(c) for c in codes.values() if c not in (0, -signal.SIGTERM)),
                         "its worker process died before running it")
            dead = {spec.hash for spec in victims}
            causes = {h: cause for h in dead}
            crashes.update({h: 1 for h in dead})
    again = []
    for spec in victims:
        if spec.hash not in dead:
            again.append(spec)
            continue
        cause = causes[spec.hash]
        crashes[spec.hash] = crashes.get(spec.hash, 0) + 1
        if crashes[spec.hash] < 2:
            prog.note(f"sweep: {spec.file}: {cause}; running it once more in a fresh pool")
            again.append(spec)
            continue
        rec = dict(file=spec.file, hash=spec.hash, status="failed",
                   error=f"{cause} while running it, on the first attempt and on the retry")
        records.append(rec)
        index.update(spec.hash, rec)
        prog.done_here += 1
        prog.note(f"sweep: {spec.file}: {cause} again; recorded as failed")
    return again
