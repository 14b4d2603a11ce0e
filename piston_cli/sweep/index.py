"""The sweep directory's bookkeeping: its file names, the locks (of the directory and of each run
file) and ``index.json``, the plan and the state of every run, rewritten atomically."""

from __future__ import annotations

import fcntl
import json
import math
import os
import tempfile
import time
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from piston_cli.config import parse_override
from piston_cli.io.sweep_index import INDEX_NAME, read_index  # noqa: F401 (re-exported)
from piston_cli.sweep.plan import SweepPlan, rerun_command

INDEX_VERSION = 1
STATUSES = ("pending", "running", "completed", "interrupted", "failed")
SWEEP_LOCK = ".sweep.lock"
STOP_NAME = ".sweep.stop"


def try_lock(path: Path):
    """Hold an exclusive flock on ``path`` (created), with this process's pid written in it; None
    if another process holds it, -1 if it cannot be created. A holder that dies releases the lock
    but leaves the file and its pid: the sweep reads it to tell which run a crashed worker ran."""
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
        return try_lock(path)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, b"%d\n" % os.getpid())
    except OSError:
        pass
    return (fd, path)


def lock_pid(path: Path) -> int | None:
    """The pid written in a lock file by its last holder, None if absent, empty or unreadable."""
    try:
        return int(Path(path).read_text().strip())
    except (OSError, ValueError):
        return None


def unlock(lock) -> None:
    if lock == -1 or lock is None:
        return
    fd, path = lock
    try:
        path.unlink()
    except OSError:
        pass
    fcntl.flock(fd, fcntl.LOCK_UN)
    os.close(fd)


def write_json_atomic(path: Path, obj: Any) -> None:
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(_dumps(obj))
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


def _dumps(obj: Any) -> str:
    """JSON text of ``obj``: a dict's items one per line, and the items of a list value one per
    line too (the runs of an index), each in compact form. Every line goes through the C encoder;
    ``json.dump(indent=1)`` takes the pure-Python one (70 against 25 ms of CPU for a 1,000-run
    index)."""
    enc = json.JSONEncoder(allow_nan=False, default=_json_default, separators=(", ", ": "))
    if not isinstance(obj, dict):
        return enc.encode(obj) + "\n"
    items = []
    for k, v in obj.items():
        if isinstance(v, list) and v:
            body = ",\n  ".join(enc.encode(x) for x in v)
            items.append(f"{enc.encode(k)}: [\n  {body}\n ]")
        else:
            items.append(f"{enc.encode(k)}: {enc.encode(v)}")
    return "{\n " + ",\n ".join(items) + "\n}\n"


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


_WORKER_KEYS = ("host", "pid", "ran", "task_seconds", "warm_seconds", "numba_new", "numba_compiled")
RESULT_KEYS = ("collapse_side", "collapse_time", "onset_time", "X_final", "t_final", "wall_seconds", "stop_reason")


class Index:
    """The entries of ``index.json`` for one plan, updated from the runs' records and written
    whole (:func:`write_json_atomic`); the previous index's entries are kept in ``old``."""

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
                **{k: None for k in RESULT_KEYS}, worker=None,
                command=rerun_command(plan, spec, out_dir),
            )
            self.entries[spec.hash] = e
        self._last = 0.0
        self._cost = 0.0  # wall seconds of the last write
        self.dirty = True

    def update(self, h: str, rec: Mapping[str, Any]) -> None:
        e = self.entries[h]
        for k in ("status", "error", *RESULT_KEYS):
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
        # between forced writes, at most once a second and at most ~5 % of the parent's time (a
        # large index costs tens of ms to write; the workers need the cores)
        if not force and (not self.dirty or now - self._last < max(1.0, 20.0 * self._cost)):
            return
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
        self._last = time.monotonic()
        self._cost = self._last - now
