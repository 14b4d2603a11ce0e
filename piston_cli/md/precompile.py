"""On a cold numba cache, compile the event loop in a second process while this one compiles the rest.

numba compiles one function at a time in a process (it holds one compiler lock). On a cold cache
the first MD run compiles its kernels in the order it meets them: the placement, the renumbering
and ``rebuild`` with its copy of the prediction first (~8.5 s on the AMD host of
docs/performance.md), then the event loop, ``run_block`` with the kernels it calls (~24.5 s).
:func:`start`, called when a run begins, launches ``python -m <this module>``, which compiles the
loop into the on-disk cache meanwhile; :func:`wait`, called before the first block of events,
waits for it, and the run then loads the loop from the cache instead of compiling it.

Nothing depends on it for correctness: numba writes its cache files atomically (a temporary file
renamed), so two processes compiling one kernel are safe, and if the second process fails or is
not started the run compiles the loop itself, as before. ``GRANPISTON_PRECOMPILE=0`` turns it
off. Only a cold cache starts it: a loop already compiled or loaded in this process, or one with
a fresh cache index, costs nothing.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np

from . import kernel as K

#: the second process of each loop variant (True: run_block_lookahead), until waited for
_pending: dict[bool, subprocess.Popen] = {}
#: how long a run waits for the second process before compiling the loop itself
WAIT_SECONDS = 600.0


def _loop(lookahead: bool):
    return K.run_block_lookahead if lookahead else K.run_block


def _cached(dispatcher) -> bool:
    """Whether dispatcher's on-disk cache has a fresh index with entries (numba drops an index
    whose source stamp is not the source file's). This reads numba's private cache layout; on
    any surprise it answers True, so that no second process starts."""
    try:
        return bool(dispatcher._cache._cache_file._load_index())
    except Exception:  # noqa: BLE001 (a private API: any failure means "do nothing")
        return True


def start(lookahead: bool) -> None:
    """Start compiling the event loop (the large-N variant if ``lookahead``) in a second process,
    if this process has not got it yet and the on-disk cache has no index for it."""
    if os.environ.get("GRANPISTON_PRECOMPILE", "1") == "0" or lookahead in _pending:
        return
    loop = _loop(lookahead)
    if loop.signatures or _cached(loop):
        return
    # the child must import this very package (also a renamed copy, as in benchmarks/ab_pair.py)
    path = [os.path.abspath(p) for p in sys.path if p]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(path))
    try:
        _pending[lookahead] = subprocess.Popen(
            [sys.executable, "-m", __name__, "1" if lookahead else "0"], env=env,
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    except OSError:  # no second process: the run compiles the loop itself
        pass


def wait(lookahead: bool) -> None:
    """Wait for the second process of this loop variant, if one was started (at most
    WAIT_SECONDS; then it is stopped and the run compiles the loop itself)."""
    proc = _pending.pop(lookahead, None)
    if proc is None:
        return
    try:
        err = proc.communicate(timeout=WAIT_SECONDS)[1]
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        return
    if proc.returncode != 0:  # say so (the run goes on and compiles the loop itself)
        last = err.decode(errors="replace").strip().splitlines()[-1:] or ["no message"]
        sys.stderr.write(f"granpiston: compiling the event loop in a second process failed "
                         f"(exit {proc.returncode}: {last[0]}); compiling it here\n")


def loop_types() -> tuple:
    """The numba argument types of the event loop as an engine calls it (from a tiny engine:
    the types do not depend on the number of disks)."""
    from numba import typeof

    from ..config import from_dict
    from .engine import _Engine

    cfg = from_dict(dict(N1=4, N2=4, alpha=0.9, M=10.0, Lx=12.0, Ly=6.0, T1=1.0, T2=1.0,
                         t_end=5.0))
    eng = _Engine(cfg)
    times = np.ascontiguousarray(np.zeros(1))
    snaps = np.ascontiguousarray(np.zeros(0))
    return tuple(typeof(a) for a in eng.loop_args(times, snaps, 1))


def main(argv: list[str]) -> int:
    lookahead = argv[:1] == ["1"]
    _loop(lookahead).compile(loop_types())
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
