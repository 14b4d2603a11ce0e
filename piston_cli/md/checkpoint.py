"""MD checkpoints: the full engine state at a deterministic sync point, written atomically.

A checkpoint is an ``.npz`` file (numpy's zip of arrays) holding the disks' float columns, their
sides, the scalar state arrays and a JSON header (format version, the resolved configuration as
TOML, whether the run has finished). It is written to a temporary file in the same directory,
fsync'ed, renamed over the old checkpoint and the directory fsync'ed, so a kill at any moment
leaves either the old or the new checkpoint, never a torn one. The checkpoint of a run's initial
state skips the fsyncs (``durable=False``): a kill of the process still leaves it whole, but a
crash of the machine may lose or truncate it (a resume then says "damaged checkpoint"), which
costs nothing: the initial state is made again from the configuration and seed.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path

import numpy as np

from piston_cli.errors import ConfigError

FORMAT = 1


def write_checkpoint(path: Path, arrays: dict[str, np.ndarray], header: dict,
                     durable: bool = True) -> None:
    """Atomically write ``arrays`` and ``header`` (JSON-able) to ``path``.

    ``durable=False`` skips the two fsyncs (most of the write's time): the rename is still
    atomic and the file survives a kill of the process (it is in the page cache), but a crash
    of the machine may lose or truncate it; for a state that costs nothing to make again (the
    engine's checkpoint of a run's initial state)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    payload = dict(arrays)
    payload["header"] = np.frombuffer(json.dumps({"format": FORMAT, **header}).encode(), np.uint8)
    # streamed into the file (numpy copies at most 16 MiB of an array at a time), not built in
    # a BytesIO first, which would hold 1.5x the payload and add ~400 MB to an N = 1e6 run's
    # peak RSS
    try:
        with open(tmp, "wb") as f:
            np.savez(f, **payload)
            f.flush()
            if durable:
                os.fsync(f.fileno())
    except BaseException:  # a full disk, an interrupt: no partial temporary file left behind
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, path)
    if not durable:
        return
    try:
        fd = os.open(path.parent, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def read_checkpoint(path: Path) -> tuple[dict[str, np.ndarray], dict]:
    """Read a checkpoint; raises ConfigError with a clear message if it is missing or damaged."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no checkpoint to resume from")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise ConfigError(f"{path}: damaged checkpoint ({exc})") from None
    header = json.loads(bytes(arrays.pop("header")).decode())
    if header.get("format") != FORMAT:
        raise ConfigError(f"{path}: checkpoint format {header.get('format')} is not {FORMAT}")
    return arrays, header
