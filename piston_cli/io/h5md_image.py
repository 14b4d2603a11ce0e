"""A run file written in one piece when the run ends: the H5MD layout of :mod:`piston_cli.io.h5md`
(observables only, no particles group), for short runs of the models that are recomputed rather
than resumed (ode, langevin).

Why: a sweep of cheap runs (a langevin realization costs ~1 ms) is otherwise dominated by the
file. The streaming writer creates resizable chunked data sets, writes each block through
:class:`~piston_cli.io.commit_file.CommitFile` and flushes at every status change; that costs
tens of ms per file. Here the samples stay in memory, and :meth:`close` builds the whole file in
an in-memory HDF5 image (the core driver, no backing store) with h5py's low-level API (one call
per object, none of the high-level bookkeeping: ~5 ms of CPU for the 9 observables of a langevin
run against ~8 ms with the high-level API), contiguous data sets of the final length, and writes
the image to a temporary file in the same directory that is renamed over ``path``.

Crash safety: the rename is atomic, so ``path`` is either absent (or the file it replaces) or
the complete run; a killed run leaves no partial file (a sweep reruns it from the start, as it
would an unfinished ode or langevin file) and at worst a ``.NAME.*.tmp`` file. Readers cannot
tell the two writers' files apart (same groups, data sets, hard links and attributes).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Mapping

import h5py
import numpy as np
from h5py import h5a, h5f, h5g, h5d, h5p, h5s, h5t

from piston_cli.errors import OutputError, RunInterrupted
from piston_cli.io.h5md import (CREATOR, H5MD_VERSION, STATUSES, _obs_dtype, checked_block,
                                 default_author)

#: runs with at most this many samples may be written in one piece (9 observables: ~7 MB held)
MAX_SAMPLES = 100_000

_STR = h5t.py_create(h5py.string_dtype(), logical=True)  # variable-length UTF-8, as attrs[...] = str
_SCALAR = h5s.create(h5s.SCALAR)
_TYPES: dict[str, Any] = {}  # HDF5 type ids by numpy dtype, made once per process


def _type(dtype: np.dtype):
    tid = _TYPES.get(dtype.str)
    if tid is None:
        tid = _TYPES[dtype.str] = h5t.py_create(dtype)
    return tid


def _attr(loc, key: str, value: Any) -> None:
    """One attribute, of the type the high-level ``attrs[key] = value`` gives (h5md._set_attr)."""
    if isinstance(value, Path):
        value = str(value)
    if isinstance(value, str):
        arr, tid = np.array(value, dtype=h5py.string_dtype()), _STR
    else:
        arr = np.asarray(value)
        if arr.dtype.kind == "U":
            arr = arr.astype(h5py.string_dtype())
        tid = _STR if arr.dtype.kind == "O" else _type(arr.dtype)
    sid = _SCALAR if arr.shape == () else h5s.create_simple(arr.shape)
    h5a.create(loc, key.encode(), tid, sid).write(np.ascontiguousarray(arr))


def _dataset(loc, name: str, arr: np.ndarray):
    ds = h5d.create(loc, name.encode(), _type(arr.dtype), h5s.create_simple(arr.shape))
    if arr.size:
        ds.write(h5s.ALL, h5s.ALL, np.ascontiguousarray(arr))
    return ds


class H5MDImageWriter:
    """The run file of a short run, written whole at :meth:`close` (see the module docstring).

    The interface is the part of :class:`~piston_cli.io.h5md.H5MDWriter`'s that the ode and
    langevin engines and the runner use: ``append``, ``set_attrs``, ``set_status``, ``flush``,
    ``close``, ``n_samples``, ``status``, ``closed``, the context manager.
    """

    def __init__(self, path, *, observables: Mapping[str, Any], config_toml: str, seed: int, version: str,
                 author: str | None = None, box=None) -> None:
        if not observables:
            raise ValueError("H5MDImageWriter needs at least one observable")
        self.path = Path(path)
        parent = self.path.parent if str(self.path.parent) else Path(".")
        if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
            raise OutputError(f"cannot create output file {self.path}: directory {parent} is not writable")
        self._specs = {str(k).strip("/"): _obs_dtype(v) for k, v in observables.items()}
        self._times: list[np.ndarray] = []
        self._blocks: dict[str, list[np.ndarray]] = {k: [] for k in self._specs}
        self._n = 0
        self._author = str(author if author is not None else default_author())
        self._version = str(version)
        self._params: dict[str, Any] = dict(config=str(config_toml), seed=np.int64(seed), version=str(version),
                                            status="running", stop_reason="")
        self._status = "running"
        self._closed = False

    # ------------------------------------------------------------------ the writer's interface
    @property
    def n_samples(self) -> int:
        return self._n

    @property
    def n_frames(self) -> int:
        return 0

    @property
    def status(self) -> str:
        return self._status

    @property
    def closed(self) -> bool:
        return self._closed

    def _require_open(self) -> None:
        if self._closed:
            raise ValueError(f"H5MD writer for {self.path} is closed")

    def append(self, times, values: Mapping[str, Any]) -> None:
        """Append one block of samples (checked as :meth:`H5MDWriter.append` checks them)."""
        self._require_open()
        # copies: the caller may reuse its buffers before the file is written
        t, blocks = checked_block(self._specs, times, values, copy=True)
        m = t.shape[0]
        if m == 0:
            return
        self._times.append(t.copy())
        for name, v in blocks.items():
            self._blocks[name].append(v)
        self._n += m

    def append_snapshot(self, time: float, position, velocity=None) -> None:
        raise ValueError("append_snapshot: the writer has no particles group (species=None)")

    def set_attrs(self, **attrs) -> None:
        """Set attributes of /parameters (``None`` values are skipped)."""
        self._require_open()
        self._params.update({k: v for k, v in attrs.items() if v is not None})

    def set_status(self, status: str, stop_reason: str | None = None) -> None:
        if status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {status!r}")
        self._require_open()
        self._params["status"] = status
        if stop_reason is not None:
            self._params["stop_reason"] = str(stop_reason)
        self._status = status

    def flush(self) -> None:
        """Nothing reaches the disk before :meth:`close`."""

    def close(self, status: str | None = None, stop_reason: str | None = None) -> None:
        """Set the final status (if given), then write the file; closing twice is a no-op."""
        if self._closed:
            return
        if status is not None or stop_reason is not None:
            self.set_status(status or self._status, stop_reason)
        self._closed = True
        _replace(self.path, self._image())

    def series(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """``(time, value)`` of one observable as written (also after close): what
        :func:`~piston_cli.io.h5md.read_observable` would read back from the file."""
        t = np.concatenate(self._times) if self._times else np.zeros(0)
        dtype, shape = self._specs[name]
        blocks = self._blocks[name]
        return t, (np.concatenate(blocks) if blocks else np.zeros((0, *shape), dtype=dtype))

    def attr(self, key: str) -> Any:
        """An attribute of /parameters as written (None if not set)."""
        return self._params.get(key)

    def __enter__(self) -> "H5MDImageWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if self._closed:
            return
        if exc_type is not None and self._status != "interrupted":
            if issubclass(exc_type, (KeyboardInterrupt, RunInterrupted)):
                self.set_status("interrupted", str(exc) or exc_type.__name__)
            else:
                self.set_status("failed", f"{exc_type.__name__}: {exc}")
        self.close()

    # ------------------------------------------------------------------ the file
    def _image(self) -> bytes:
        """The whole file, built in memory (layout of piston_cli/io/h5md.py)."""
        from piston_cli.io.h5md import LIBVER

        fapl = h5p.create(h5p.FILE_ACCESS)
        fapl.set_fapl_core(1 << 16, False)  # in memory, no backing store
        fapl.set_fclose_degree(h5f.CLOSE_STRONG)  # as h5py.File: closing frees every object
        bounds = {"earliest": h5f.LIBVER_EARLIEST, "v110": h5f.LIBVER_V110}
        fapl.set_libver_bounds(bounds[LIBVER[0]], bounds[LIBVER[1]])
        fid = h5f.create(self.path.name.encode(), h5f.ACC_TRUNC, fapl=fapl)
        try:
            h5md = h5g.create(fid, b"h5md")
            _attr(h5md, "version", H5MD_VERSION)
            _attr(h5g.create(h5md, b"author"), "name", self._author)
            creator = h5g.create(h5md, b"creator")
            _attr(creator, "name", CREATOR)
            _attr(creator, "version", self._version)
            params = h5g.create(fid, b"parameters")
            for key, value in self._params.items():
                _attr(params, key, value)
            obs = h5g.create(fid, b"observables")
            groups: dict[str, Any] = {"": obs}
            n = self._n
            step = np.arange(n, dtype=np.int64)
            time = self.series(next(iter(self._specs)))[0]
            first = None
            for name, (dtype, shape) in self._specs.items():
                parent = ""
                for part in name.split("/")[:-1]:
                    path = f"{parent}/{part}" if parent else part
                    if path not in groups:
                        groups[path] = h5g.create(groups[parent], part.encode())
                    parent = path
                g = h5g.create(groups[parent], name.rsplit("/", 1)[-1].encode())
                if first is None:
                    _dataset(g, "step", step)
                    _dataset(g, "time", time)
                    first = g
                else:  # hard links: one shared sampling grid, as the streaming writer's
                    g.links.create_hard(b"step", first, b"step")
                    g.links.create_hard(b"time", first, b"time")
                _dataset(g, "value", self.series(name)[1])
            h5f.flush(fid, h5f.SCOPE_GLOBAL)
            return fid.get_file_image()
        finally:
            fid.close()


def _replace(path: Path, image: bytes) -> None:
    """Write ``image`` to a temporary file beside ``path`` and rename it over ``path``."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
        try:
            view = memoryview(image)
            while view:
                view = view[os.write(fd, view):]
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except OSError as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise OutputError(f"cannot write output file {path}: {exc.strerror or exc}") from None
