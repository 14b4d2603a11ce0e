"""Where the MD kernels' numba cache lives: a directory keyed by the sources of md/.

numba's cache checks only the timestamp of the file that defines a cached function, not of the
modules whose functions are inlined into it (queue.py, rules.py, simd.py and intrinsics.py are
inlined into the event loop, loop.py). The kernels are therefore cached in a directory named by a hash of
every source file of md/ and of the numba and Python versions: a change anywhere in md/ starts a
fresh cache, and a stale compiled loop can never be loaded.

The base directory is ``NUMBA_CACHE_DIR`` if set, else md/__pycache__ if writable, else the user's
cache directory (``XDG_CACHE_HOME`` or ~/.cache, then granpiston/). Only the newest few keyed
directories are kept. This module must not import numba before :func:`keyed` runs.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import sys
from pathlib import Path

MD_DIR = Path(__file__).resolve().parent
#: keyed directories kept beside the current one (the newest by modification time)
KEEP = 3
PREFIX = "granpiston-md-"


def source_key(md_dir: Path = MD_DIR) -> str:
    """A hash of every ``*.py`` file of ``md_dir`` (names and bytes) and the numba and Python
    versions: 16 hex digits."""
    from importlib.metadata import version

    h = hashlib.sha256()
    for path in sorted(md_dir.glob("*.py")):
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    h.update(f"numba {version('numba')} python {sys.version_info[:3]}".encode())
    return h.hexdigest()[:16]


def _base() -> Path:
    env = os.environ.get("NUMBA_CACHE_DIR")
    if env:
        return Path(env)
    local = MD_DIR / "__pycache__"
    with contextlib.suppress(OSError):
        local.mkdir(exist_ok=True)
    if os.access(local, os.W_OK):
        return local
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "granpiston"


_made: dict[Path, Path] = {}


def cache_dir() -> Path:
    """This source tree's kernel cache directory (created once per process and base; older keyed
    siblings pruned then)."""
    base = _base()
    if base in _made and _made[base].is_dir():
        return _made[base]
    here = base / f"{PREFIX}{source_key()}"
    here.mkdir(parents=True, exist_ok=True)
    os.utime(here)
    others = sorted((p for p in base.glob(f"{PREFIX}*") if p.is_dir() and p != here),
                    key=lambda p: p.stat().st_mtime, reverse=True)
    for old in others[KEEP:]:
        shutil.rmtree(old, ignore_errors=True)
    _made[base] = here
    return here


@contextlib.contextmanager
def keyed():
    """numba's cache directory set to :func:`cache_dir` while the kernel modules are imported
    (numba picks a cached function's directory when it is decorated), as it was after."""
    import numba

    was = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = str(cache_dir())
    try:
        yield
    finally:
        numba.config.CACHE_DIR = was


def _marker(name: str) -> Path:
    return cache_dir() / f"{name}.ready"


def is_ready(name: str) -> bool:
    """Whether :func:`mark_ready` was called for ``name`` with this cache directory."""
    return _marker(name).exists()


def mark_ready(name: str) -> None:
    """Record that the kernel ``name`` is compiled into this cache directory."""
    with contextlib.suppress(OSError):
        _marker(name).touch()
