"""Streaming H5MD 1.1 output (plain h5py) and its reader.

Layout of a run file::

    /h5md                     attr version = [1, 1] (int32)
        author                attr name
        creator               attrs name = "granpiston", version
    /observables/<name>       one H5MD time-dependent element per observable:
        step   int64 [n]      the SAMPLE INDEX 0, 1, 2, ... (event-driven MD has no time step,
                              so "step" counts samples of the common sampling grid)
        time   float64 [n]    the sampling times
        value  dtype [n, ...] the sampled values
    /observables/<path>       (optional) time-independent datasets beside them, e.g. the bin
                              edges of the hydrodynamic profiles (``fixed``)
    /particles/disks          (MD runs with snapshots only)
        box                   attrs dimension = 2, boundary = ["none", "none"]; dataset edges [Lx, Ly]
        position              time-dependent element, value float64 [frame][N][2];
                              its own step (frame index) and time
        velocity              (optional) same, step/time hard-linked to position's
        species               fixed dataset int32 [N]: 0 = left gas, 1 = right gas
    /parameters               attrs config (resolved configuration, TOML text), seed, version,
                              status ("running" | "completed" | "interrupted" | "failed"),
                              stop_reason ("" until known), plus engine-specific extras

All observables share ONE sampling grid: ``step`` and ``time`` are created in the first observable
and hard-linked into every other one (they are the same HDF5 objects), so they are written once
per block.  Datasets are chunked, uncompressed and resizable along the first axis (maxshape None),
and samples are appended in blocks.

Crash safety (kill -9): the file is written through :class:`piston_cli.io.commit_file.CommitFile`,
which orders the writes so that every prefix of them is a readable file; its module says how and why.
"""

from __future__ import annotations

import os
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import h5py
import numpy as np

from piston_cli.errors import OutputError, RunInterrupted
from piston_cli.io.commit_file import CommitFile

__all__ = [
    "H5MDWriter",
    "RunData",
    "RunHeader",
    "read_header",
    "read_run",
    "is_h5md",
    "STATUSES",
    "LIBVER",
    "CREATOR",
]

STATUSES = ("running", "completed", "interrupted", "failed")
LIBVER = ("earliest", "v110")
CREATOR = "granpiston"

H5MD_VERSION = np.array([1, 1], dtype=np.int32)

#: target size in bytes of one chunk of an observable or snapshot dataset
_CHUNK_BYTES = 1 << 16
_PARTICLES = "particles/disks"


def default_author() -> str:
    """The H5MD author (the person who ran the program; the program is the creator):
    $GRANPISTON_AUTHOR, else the login name."""
    name = os.environ.get("GRANPISTON_AUTHOR", "").strip()
    if name:
        return name
    try:
        import getpass

        return getpass.getuser()
    except Exception:  # no login name (some containers)
        return "unknown"


def _chunk_rows(row_bytes: int, max_rows: int) -> int:
    return int(max(1, min(max_rows, _CHUNK_BYTES // max(1, row_bytes))))


def _obs_dtype(dt: Any) -> tuple[np.dtype, tuple[int, ...]]:
    """Split a dtype-like (possibly a sub-array dtype such as ``(float, (3,))``) into base and shape."""
    d = np.dtype(dt)
    if d.subdtype is not None:
        return d.subdtype[0], tuple(d.subdtype[1])
    return d, ()


#: most samples per chunk of an observable; fewer when the run is known to be short
_MAX_CHUNK_ROWS = 8192
_MIN_CHUNK_ROWS = 64


def _create_series(group: h5py.Group, name: str, dtype: np.dtype, shape: tuple[int, ...],
                   max_rows: int = _MAX_CHUNK_ROWS) -> h5py.Dataset:
    row_bytes = int(dtype.itemsize * int(np.prod(shape, dtype=np.int64)))
    rows = _chunk_rows(row_bytes, max_rows)
    return group.create_dataset(
        name,
        shape=(0, *shape),
        maxshape=(None, *shape),
        chunks=(rows, *shape),
        dtype=dtype,
    )


def _decode(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "SO":
            return [_decode(v) for v in value.tolist()]
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def _set_attr(obj, key: str, value: Any) -> None:
    """Write an attribute, in place when it exists with the same type and shape.

    ``attrs[key] = value`` deletes and re-creates an existing attribute, which reshuffles the
    object-header messages (possibly across header chunks); an in-place write changes only the
    value, which keeps the crash window of the update minimal.
    """
    if isinstance(value, str):
        arr = np.array(value, dtype=h5py.string_dtype())
    else:
        arr = np.asarray(value)
        if arr.dtype.kind == "U":
            arr = arr.astype(h5py.string_dtype())
    if key in obj.attrs:
        attr = obj.attrs.get_id(key)
        if attr.shape == arr.shape and attr.dtype == arr.dtype:
            sd_new, sd_old = h5py.check_string_dtype(arr.dtype), h5py.check_string_dtype(attr.dtype)
            if sd_new == sd_old:
                attr.write(np.ascontiguousarray(arr))
                return
    obj.attrs[key] = arr


def checked_block(specs: Mapping[str, tuple], times, values: Mapping[str, Any], copy: bool):
    """(times, {name: array}) of one block of samples, checked against the declared observables
    ``specs`` {name: (dtype, per-sample shape)}: every one present, none extra, each with one row
    per time. ``copy``: arrays the caller may reuse afterwards are copied."""
    t = np.asarray(times, dtype=np.float64).reshape(-1)
    m = t.shape[0]
    missing = [k for k in specs if k not in values]
    extra = [k for k in values if k not in specs]
    if missing or extra:
        raise ValueError(f"append: missing observables {missing}, undeclared observables {extra}")
    blocks = {}
    for name, (dtype, shape) in specs.items():
        v = (np.array if copy else np.asarray)(values[name], dtype=dtype)
        if v.shape != (m, *shape):
            if v.ndim == 0 and m == 1 and shape == ():
                v = v.reshape(1)
            else:
                raise ValueError(f"append: {name!r} has shape {v.shape}, expected {(m, *shape)}")
        blocks[name] = v
    return t, blocks


class H5MDWriter:
    """Streaming writer of one run file (see the module docstring for layout and crash safety).

    ``observables`` maps each observable path below /observables (e.g. ``"piston/position"``) to a
    dtype-like; a sub-array dtype such as ``(np.float64, (3,))`` gives values of shape [n, 3].
    ``species`` (int array [N]) enables the /particles/disks group; ``box`` = (Lx, Ly) its edges.
    ``fixed`` maps paths below /observables to (array, {attribute: value}): time-independent
    datasets written once, when the file is created.
    """

    def __init__(
        self,
        path,
        *,
        observables: Mapping[str, Any],
        config_toml: str,
        seed: int,
        version: str,
        author: str | None = None,
        box=None,
        species=None,
        snapshot_velocities: bool = False,
        flush_seconds: float = 30.0,
        resume: bool = False,
        expected_samples: int | None = None,
        fixed: Mapping[str, Any] | None = None,
        _write_log: list | None = None,
    ) -> None:
        # A short run gets chunks sized to it: a 700-sample run otherwise takes 64 KiB per
        # observable (about 1 MiB per file), which adds up over a sweep of thousands of runs.
        self._max_rows = _MAX_CHUNK_ROWS if not expected_samples else int(
            min(_MAX_CHUNK_ROWS, max(_MIN_CHUNK_ROWS, expected_samples)))
        self.path = Path(path)
        self._write_log = _write_log  # tests only: records every physical write
        self._fo: CommitFile | None = None
        self.flush_seconds = float(flush_seconds)
        if not observables:
            raise ValueError("H5MDWriter needs at least one observable")
        self._specs = {str(k).strip("/"): _obs_dtype(v) for k, v in observables.items()}
        self._fixed = dict(fixed or {})
        self._file: h5py.File | None = None
        self._status = "running"
        try:
            if resume:
                self._open_existing(species, snapshot_velocities)
            else:
                self._create(author, version, box, species, snapshot_velocities)
            self._count()
            params = self._file["parameters"]
            _set_attr(params, "config", str(config_toml))
            _set_attr(params, "seed", np.int64(seed))
            _set_attr(params, "version", str(version))
            _set_attr(params, "status", "running")
            _set_attr(params, "stop_reason", "")
            _set_attr(self._file["h5md/creator"], "version", str(version))
            self._file.flush()
            self._fo.commit()
        except BaseException:
            if self._file is not None:
                self._file.close()
                self._file = None
            if self._fo is not None:
                self._fo.close()
                self._fo = None
            raise
        self._last_flush = _time.monotonic()

    def _count(self) -> None:
        self._n = int(self._step.shape[0])
        self._nf = 0 if self._frame_step is None else int(self._frame_step.shape[0])

    # ------------------------------------------------------------------ construction
    def _create(self, author, version, box, species, snapshot_velocities) -> None:
        try:
            self._fo = CommitFile(self.path, create=True, log=self._write_log)
            f = h5py.File(self._fo, "w", libver=LIBVER)
        except OSError as exc:
            raise OutputError(f"cannot create output file {self.path}: {exc}") from exc
        self._file = f
        h5md = f.create_group("h5md")
        h5md.attrs["version"] = H5MD_VERSION
        f.create_group("h5md/author").attrs["name"] = str(author if author is not None else default_author())
        creator = f.create_group("h5md/creator")
        creator.attrs["name"] = CREATOR
        creator.attrs["version"] = str(version)
        f.create_group("parameters")
        obs_root = f.create_group("observables")
        self._values: dict[str, h5py.Dataset] = {}
        first = None
        for name, (dtype, shape) in self._specs.items():
            g = obs_root.create_group(name)
            if first is None:
                _create_series(g, "step", np.dtype(np.int64), (), self._max_rows)
                _create_series(g, "time", np.dtype(np.float64), (), self._max_rows)
                first = g
            else:
                g["step"] = first["step"]  # hard links: one shared sampling grid
                g["time"] = first["time"]
            self._values[name] = _create_series(g, "value", dtype, shape, self._max_rows)
        self._step = first["step"]
        self._time = first["time"]
        for name, (data, attrs) in self._fixed.items():
            ds = obs_root.create_dataset(str(name).strip("/"), data=np.asarray(data))
            for key, value in attrs.items():
                _set_attr(ds, key, value)

        self._pos = self._vel = self._frame_step = self._frame_time = None
        self._n_particles = None
        if species is not None:
            species = np.asarray(species)
            if species.ndim != 1:
                raise ValueError(f"species must be a 1-d array, got shape {species.shape}")
            n = species.shape[0]
            self._n_particles = n
            disks = f.create_group(_PARTICLES)
            boxg = disks.create_group("box")
            boxg.attrs["dimension"] = np.int32(2)
            boxg.attrs["boundary"] = np.array(["none", "none"], dtype=h5py.string_dtype())
            if box is not None:
                edges = np.asarray(box, dtype=np.float64)
                if edges.shape != (2,):
                    raise ValueError(f"box must be (Lx, Ly), got {box!r}")
                boxg.create_dataset("edges", data=edges)
            disks.create_dataset("species", data=species.astype(np.int32))
            pos = disks.create_group("position")
            rows = _chunk_rows(n * 2 * 8, 64)
            self._frame_step = pos.create_dataset(
                "step", shape=(0,), maxshape=(None,), chunks=(256,), dtype=np.int64
            )
            self._frame_time = pos.create_dataset(
                "time", shape=(0,), maxshape=(None,), chunks=(256,), dtype=np.float64
            )
            self._pos = pos.create_dataset(
                "value", shape=(0, n, 2), maxshape=(None, n, 2), chunks=(rows, n, 2), dtype=np.float64
            )
            if snapshot_velocities:
                vel = disks.create_group("velocity")
                vel["step"] = pos["step"]
                vel["time"] = pos["time"]
                self._vel = vel.create_dataset(
                    "value", shape=(0, n, 2), maxshape=(None, n, 2), chunks=(rows, n, 2), dtype=np.float64
                )

    def _open_existing(self, species, snapshot_velocities) -> None:
        if not is_h5md(self.path):
            raise OutputError(f"cannot resume: {self.path} is not a granpiston H5MD file")
        try:
            self._fo = CommitFile(self.path, create=False, log=self._write_log)
            f = h5py.File(self._fo, "r+", libver=LIBVER)
        except OSError as exc:
            raise OutputError(f"cannot reopen output file {self.path}: {exc}") from exc
        self._file = f
        found = sorted(_find_elements(f["observables"]))
        if found != sorted(self._specs):
            raise OutputError(
                f"cannot resume {self.path}: it holds observables {found}, expected {sorted(self._specs)}"
            )
        self._values = {name: f["observables"][name]["value"] for name in self._specs}
        first = f["observables"][next(iter(self._specs))]
        self._step, self._time = first["step"], first["time"]
        self._pos = self._vel = self._frame_step = self._frame_time = None
        self._n_particles = None
        if _PARTICLES + "/position" in f:
            pos = f[_PARTICLES + "/position"]
            self._pos, self._frame_step, self._frame_time = pos["value"], pos["step"], pos["time"]
            self._n_particles = self._pos.shape[1]
            if _PARTICLES + "/velocity" in f:
                self._vel = f[_PARTICLES + "/velocity/value"]

    # ------------------------------------------------------------------ properties
    @property
    def n_samples(self) -> int:
        """Samples written so far (also valid after close)."""
        return self._n

    @property
    def n_frames(self) -> int:
        """Snapshot frames written so far (also valid after close)."""
        return self._nf

    @property
    def status(self) -> str:
        return self._status

    @property
    def closed(self) -> bool:
        return self._file is None

    def _require_open(self) -> h5py.File:
        if self._file is None:
            raise ValueError(f"H5MD writer for {self.path} is closed")
        return self._file

    # ------------------------------------------------------------------ writing
    def append(self, times, values: Mapping[str, Any]) -> None:
        """Append one block of samples; ``step`` gets the running sample index."""
        self._require_open()
        t, blocks = checked_block(self._specs, times, values, copy=False)
        m = t.shape[0]
        if m == 0:
            return
        n0 = self.n_samples
        n1 = n0 + m
        self._step.resize((n1,))
        self._step[n0:n1] = np.arange(n0, n1, dtype=np.int64)
        self._time.resize((n1,))
        self._time[n0:n1] = t
        for name, ds in self._values.items():
            ds.resize(n1, axis=0)
            ds[n0:n1] = blocks[name]
        self._n = n1
        self._maybe_flush()

    def append_snapshot(self, time: float, position, velocity=None) -> None:
        """Append one frame [N][2] of positions (and velocities if the writer was made with them)."""
        self._require_open()
        if self._pos is None:
            raise ValueError("append_snapshot: the writer has no particles group (species=None)")
        n = self._n_particles
        pos = np.asarray(position, dtype=np.float64)
        if pos.shape != (n, 2):
            raise ValueError(f"append_snapshot: position has shape {pos.shape}, expected {(n, 2)}")
        if self._vel is not None:
            if velocity is None:
                raise ValueError("append_snapshot: this writer records velocities; pass velocity")
            vel = np.asarray(velocity, dtype=np.float64)
            if vel.shape != (n, 2):
                raise ValueError(f"append_snapshot: velocity has shape {vel.shape}, expected {(n, 2)}")
        k = self.n_frames
        self._frame_step.resize((k + 1,))
        self._frame_step[k] = k
        self._frame_time.resize((k + 1,))
        self._frame_time[k] = float(time)
        self._pos.resize(k + 1, axis=0)
        self._pos[k] = pos
        if self._vel is not None:
            self._vel.resize(k + 1, axis=0)
            self._vel[k] = vel
        self._nf = k + 1
        self._maybe_flush()

    def set_attrs(self, **attrs) -> None:
        """Set attributes of /parameters (``None`` values are skipped); flushed with the next flush."""
        params = self._require_open()["parameters"]
        for key, value in attrs.items():
            if value is None:
                continue
            if isinstance(value, Path):
                value = str(value)
            _set_attr(params, key, value)

    def set_status(self, status: str, stop_reason: str | None = None) -> None:
        if status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {status!r}")
        params = self._require_open()["parameters"]
        _set_attr(params, "status", status)
        if stop_reason is not None:
            _set_attr(params, "stop_reason", str(stop_reason))
        self._status = status
        self.flush()

    def truncate(self, n_samples: int, n_frames: int) -> None:
        """Drop samples and frames written after a checkpoint (``n_samples``/``n_frames`` kept)."""
        self._require_open()
        n_samples, n_frames = int(n_samples), int(n_frames)
        if not 0 <= n_samples <= self.n_samples:
            raise ValueError(f"truncate: n_samples={n_samples} outside [0, {self.n_samples}]")
        if not 0 <= n_frames <= self.n_frames:
            raise ValueError(f"truncate: n_frames={n_frames} outside [0, {self.n_frames}]")
        self._step.resize((n_samples,))
        self._time.resize((n_samples,))
        for ds in self._values.values():
            ds.resize(n_samples, axis=0)
        if self._pos is not None:
            for ds in (self._frame_step, self._frame_time, self._pos, self._vel):
                if ds is not None:
                    ds.resize(n_frames, axis=0)
        self._count()
        self._require_open().flush()
        self._fo.commit(shrink=True)
        self._last_flush = _time.monotonic()

    def _maybe_flush(self) -> None:
        if _time.monotonic() - self._last_flush >= self.flush_seconds:
            self.flush()

    def flush(self) -> None:
        """H5Fflush, then write the buffered in-place updates in crash-safe order."""
        self._require_open().flush()
        self._fo.commit()
        self._last_flush = _time.monotonic()

    def close(self, status: str | None = None, stop_reason: str | None = None) -> None:
        """Set the final status (if given), flush and close; closing twice is a no-op."""
        if self._file is None:
            return
        try:
            if status is not None or stop_reason is not None:
                self.set_status(status or self._status, stop_reason)
            self._file.flush()
        finally:
            self._file.close()
            self._file = None
            self._fo.close()
            self._fo = None

    def __enter__(self) -> "H5MDWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if self._file is None:
            return
        if exc_type is None:
            self.close()
            return
        try:
            if self._status != "interrupted":
                if issubclass(exc_type, (KeyboardInterrupt, RunInterrupted)):
                    self.set_status("interrupted", str(exc) or exc_type.__name__)
                else:
                    self.set_status("failed", f"{exc_type.__name__}: {exc}")
        finally:
            self.close()

    def __del__(self):  # pragma: no cover - safety net only
        for name in ("_file", "_fo"):
            f = getattr(self, name, None)
            if f is not None:
                try:
                    f.close()
                except Exception:
                    pass


# ---------------------------------------------------------------------- reading
def _find_elements(group: h5py.Group, prefix: str = "") -> list[str]:
    """Names (relative paths) of the H5MD time-dependent elements below ``group``."""
    names = []
    for key in group:
        obj = group.get(key)
        if isinstance(obj, h5py.Group):
            if "value" in obj and "step" in obj:
                names.append(prefix + key)
            else:
                names.extend(_find_elements(obj, prefix + key + "/"))
    return names


@dataclass
class RunData:
    path: Path
    time: np.ndarray
    step: np.ndarray
    obs: dict[str, np.ndarray]
    config_toml: str
    attrs: dict[str, Any]
    snapshot_time: np.ndarray | None = None
    positions: np.ndarray | None = None
    velocities: np.ndarray | None = None
    species: np.ndarray | None = None
    box: tuple[float, float] | None = None
    author: str = ""
    creator_version: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def status(self) -> str:
        return self.attrs.get("status", "")

    @property
    def n_samples(self) -> int:
        return int(self.time.shape[0])


def _read_attrs(obj) -> dict[str, Any]:
    """All attributes of ``obj``, decoded; one that cannot be read (a writer killed while it was
    changing it, see "Crash safety") is returned as None instead of failing the whole read."""
    out: dict[str, Any] = {}
    for key in obj.attrs:
        try:
            out[key] = _decode(obj.attrs[key])
        except OSError:
            out[key] = None
    return out


def is_h5md(path) -> bool:
    """True if ``path`` is an HDF5 file with an H5MD root group (/h5md with a version attribute)."""
    p = Path(path)
    if not p.is_file():
        return False
    try:
        if not h5py.is_hdf5(p):
            return False
        with h5py.File(p, "r") as f:
            g = f.get("h5md")
            return isinstance(g, h5py.Group) and "version" in g.attrs
    except (OSError, ValueError):
        return False


@dataclass(frozen=True)
class RunHeader:
    """What /parameters says of a run, without its series: the resolved configuration (TOML),
    the status ("running" | "completed" | "interrupted" | "failed"; "" if never set), the stop
    reason and the wall seconds of its sessions so far."""

    config: str
    status: str
    stop_reason: str
    wall_seconds: float


def read_header(path) -> RunHeader:
    """The header of a run file; raises OutputError if it is missing or has no /parameters
    with a configuration (not HDF5, damaged, not a granpiston file). The one reader of a run's
    status and configuration for the runner, the sweep and the figures."""
    p = Path(path)
    if not p.is_file():
        raise OutputError(f"{p}: no such file")
    try:
        with h5py.File(p, "r") as f:
            a = f["parameters"].attrs
            if "config" not in a:
                raise KeyError("no stored configuration")
            text = lambda key: "" if a.get(key) is None else str(_decode(a.get(key)))
            return RunHeader(config=text("config"), status=text("status"),
                             stop_reason=text("stop_reason"),
                             wall_seconds=float(a.get("wall_seconds", 0.0)))
    except (OSError, KeyError, TypeError, ValueError) as exc:
        raise OutputError(f"{p}: no readable granpiston parameters ({exc})") from None



def read_observable(path, name: str, attrs: tuple[str, ...] = ()) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """``(time, value, {attr: value})`` of one observable (e.g. ``"piston/position"``) and a few
    attributes of /parameters, without reading the rest of the file: each HDF5 attribute read
    costs about as much as a small data set, and :func:`read_run` reads them all.

    Raises :class:`~piston_cli.errors.OutputError` like :func:`read_run`."""
    p = Path(path)
    try:
        f = h5py.File(p, "r")
    except (OSError, ValueError) as exc:
        raise OutputError(f"{p}: cannot open HDF5 file: {exc}") from None
    with f:
        try:
            g = f["observables"][name]
            params = f["parameters"].attrs
            out = {}
            for key in attrs:
                try:
                    out[key] = _decode(params[key]) if key in params else None
                except OSError:  # unreadable, as in _read_attrs
                    out[key] = None
            time, value = g["time"][()], g["value"][()]
        except KeyError as exc:
            raise OutputError(f"{p}: not a granpiston H5MD file with observable {name!r} ({exc})") from None
    n = min(len(time), len(value))  # a writer killed mid-flush may leave one extent a block longer
    return time[:n], value[:n], out


def read_run(path, particles: bool = True) -> RunData:
    """Read a whole granpiston run file into memory.

    ``particles=False`` leaves the snapshot frames on disk (``positions`` and ``velocities`` are
    None; ``snapshot_time`` still lists the readable frames): for readers that load one frame at
    a time (piston_cli/io/frames.py).

    Raises :class:`~piston_cli.errors.OutputError` if the file is missing, not HDF5, or not a
    granpiston H5MD file.
    """
    p = Path(path)
    if not p.exists():
        raise OutputError(f"{p}: no such file")
    if not p.is_file() or not h5py.is_hdf5(p):
        raise OutputError(f"{p}: not an HDF5 file")
    try:
        f = h5py.File(p, "r")
    except OSError as exc:
        raise OutputError(f"{p}: cannot open HDF5 file: {exc}") from exc
    with f:
        creator = f.get("h5md/creator")
        if (
            not isinstance(f.get("h5md"), h5py.Group)
            or creator is None
            or _read_attrs(creator).get("name") != CREATOR
            or not isinstance(f.get("observables"), h5py.Group)
            or not isinstance(f.get("parameters"), h5py.Group)
        ):
            raise OutputError(f"{p}: not a granpiston H5MD file (no /h5md creator {CREATOR!r})")
        try:
            attrs = _read_attrs(f["parameters"])
            names = _find_elements(f["observables"])
            obs = {}
            time = np.zeros(0, dtype=np.float64)
            step = np.zeros(0, dtype=np.int64)
            for i, name in enumerate(names):
                g = f["observables"][name]
                obs[name] = g["value"][()]
                if i == 0:
                    step = g["step"][()]
                    time = g["time"][()]
            # a writer killed in the middle of a flush may leave some extents one block longer
            # than others (each with valid data); keep the common length
            n = min([len(step), len(time)] + [len(v) for v in obs.values()])
            step, time = step[:n], time[:n]
            obs = {k: v[:n] for k, v in obs.items()}
            data = RunData(
                path=p,
                time=time,
                step=step,
                obs=obs,
                config_toml=str(attrs.get("config") or ""),
                attrs=attrs,
                author=str(_read_attrs(f["h5md/author"]).get("name") or "") if "h5md/author" in f else "",
                creator_version=str(_read_attrs(creator).get("version") or ""),
            )
            if _PARTICLES in f:
                disks = f[_PARTICLES]
                if "species" in disks:
                    data.species = disks["species"][()]
                if "box/edges" in disks:
                    e = disks["box/edges"][()]
                    data.box = (float(e[0]), float(e[1]))
                if "position" in disks:
                    pos = disks["position"]
                    parts = [pos["value"], pos["time"]]
                    if "velocity" in disks:
                        parts.append(disks["velocity/value"])
                    k = min(len(a) for a in parts + [pos["step"]])
                    data.snapshot_time = parts[1][:k]
                    if particles:
                        data.positions = parts[0][:k]
                        if len(parts) == 3:
                            data.velocities = parts[2][:k]
        except (OSError, KeyError) as exc:
            raise OutputError(f"{p}: damaged granpiston H5MD file: {exc}") from exc
    return data
