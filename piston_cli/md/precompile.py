"""On a cold numba cache, compile the event loop in a second process while this one compiles the rest.

numba compiles one function at a time in a process (it holds one compiler lock). On a cold cache
the first MD run would compile its kernels in the order it meets them: the placement, the
renumbering and ``rebuild`` with its copy of the prediction, then the event loop, ``run_block``
with the kernels it calls. :func:`start`, called when a run begins, launches ``python -m <this
module>``, which compiles rebuild's prediction first (:func:`compile_predict`) and then the loop
(the longest compile) into the on-disk cache. Meanwhile the run compiles the kernels that the
loop calls (:func:`compile_callees`), which the child's type inference needs only after its
front end has run and then loads from the cache, then the
placement, the renumbering and rebuild (which loads the prediction); :func:`wait`, called before
the first block of events, compiles what the run needs after the loop (:func:`compile_after_loop`)
and waits for the child, and the run then loads the loop from the cache instead of compiling
it. Both processes compile with the cyclic garbage collector paused (:func:`gc_paused`). The
run's wait on a cold cache is thus the longest of the two chains, not their sum.

Nothing depends on it for correctness: numba writes its cache files atomically (a temporary file
renamed), so two processes compiling one kernel are safe, and if the second process fails or is
not started the run compiles the loop itself, as before (a failure is reported in one line).
``GRANPISTON_PRECOMPILE=0`` turns it off; pool workers of a sweep turn it off (they fill the
cores already). Only a cold cache starts it: a loop already compiled or loaded in this process,
or one with a fresh cache index, costs nothing.

The child never outlives its use: it runs in a session of its own, so that a Ctrl-C or SIGTERM
to the terminal's process group reaches only the run, which stops the child while waiting
(:func:`wait`'s ``stop``) and ends as interrupted without compiling the loop; it exits when its
stdin, a pipe from the run, reaches end of file (the run gone, kill -9 included); and the run
stops a child it has not waited for at exit.
"""

from __future__ import annotations

import atexit
import contextlib
import gc
import os
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

from piston_cli.md import jit_cache
from piston_cli.md import kernel as K

#: the module that the second process runs (python -m): it builds the loop's arguments from a
#: tiny engine, which this module does not import (the engine imports it)
CHILD_MODULE = __name__.rsplit(".", 1)[0] + ".compile_child"

#: the second process of each loop variant (True: run_block_lookahead), until waited for, with
#: the temporary file that takes its stderr
_pending: dict[bool, tuple[subprocess.Popen, object]] = {}
#: one thread at a time starts or waits (a Dask worker may run tasks in threads)
_lock = threading.Lock()
#: the loop variants this process has marked compiled (mark_compiled)
_marked: set[bool] = set()
#: how long a run waits for the second process before compiling the loop itself
WAIT_SECONDS = 600.0


@contextlib.contextmanager
def gc_paused():
    """The cyclic garbage collector paused for the duration (as it was, after). For numba's
    compiles on a cold cache: its front end builds large graphs of IR objects (copied again for
    every inlined helper), and the collector's full passes over them would take about a quarter
    of a compile. Reference counting still frees everything outside a cycle; the cycles (~170
    MB of peak RSS for the event loop's compile) are freed by the collector's next passes."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def loop_kernel(lookahead: bool):
    return K.run_block_lookahead if lookahead else K.run_block


def _marker(lookahead: bool) -> str:
    return "run_block_lookahead" if lookahead else "run_block"


def _cached(lookahead: bool) -> bool:
    """Whether this source tree's kernel cache (jit_cache.py) holds the loop variant: marked by
    the second process after its compile and by a run after its first block of events. A marker
    whose cache files numba then rejects (a source's timestamp changed) costs only the run's own
    compile of the loop."""
    return jit_cache.is_ready(_marker(lookahead))


def mark_compiled(lookahead: bool) -> None:
    """Record that the loop variant is compiled (and so cached): a run calls this after its first
    block of events (once per process and variant)."""
    if lookahead not in _marked:
        _marked.add(lookahead)
        if not jit_cache.is_ready(_marker(lookahead)):
            jit_cache.mark_ready(_marker(lookahead))


def start(lookahead: bool, loop_args, on_cold=None) -> None:
    """Start compiling the event loop (the large-N variant if ``lookahead``) in a second process,
    if this process has not got it yet and the kernel cache has not got it either. ``loop_args``:
    a callable returning the loop's arguments as a run passes them (their types are what is
    compiled). ``on_cold``: called (no arguments) when that is so, before this process's own
    compiles (the CLI tells a user at a terminal why the first run takes a while)."""
    if os.environ.get("GRANPISTON_PRECOMPILE", "1") == "0":
        return
    with _lock:
        if lookahead in _pending:
            return
        loop = loop_kernel(lookahead)
        if loop.signatures or _cached(lookahead):
            return
        # the child imports this very package (also a renamed copy, as in benchmarks/ab_pair.py):
        # this process's sys.path, and -P so that the child's working directory does not come
        # first. It runs in a session of its own: a Ctrl-C or a SIGTERM to the terminal's
        # process group is the run's to handle (it stops the child, see wait); its stdin is a
        # pipe whose end tells it that this process is gone (main)
        path = [os.path.abspath(p) for p in sys.path if p]
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(path))
        try:
            err = tempfile.TemporaryFile()
            proc = subprocess.Popen(
                [sys.executable, "-P", "-m", CHILD_MODULE, "1" if lookahead else "0"], env=env,
                stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=err,
                start_new_session=True)
        except Exception:  # noqa: BLE001 (no second process: the run compiles the loop itself)
            return
        _pending[lookahead] = (proc, err)
    if on_cold is not None:
        on_cold()
    with gc_paused():
        compile_callees(loop_args())


def wait(lookahead: bool, loop_args, stop=None) -> bool:
    """Wait for the second process of this loop variant, if one was started (at most
    WAIT_SECONDS; then it is stopped and the run compiles the loop itself). ``loop_args``: as
    for :func:`start`. ``stop``: a
    callable polled while waiting; when it returns True the child is stopped and wait returns
    False (the run stops without the loop). Returns True otherwise."""
    if lookahead not in _pending:  # the usual case, once per block of events: no lock
        return True
    with _lock:
        got = _pending.pop(lookahead, None)
        if got is None:
            return True
        proc, err = got
        if proc.poll() is None and not (stop is not None and stop()):
            try:
                with gc_paused():
                    compile_after_loop(loop_args())
            except Exception:  # noqa: BLE001 (not needed now: the run compiles them when called)
                pass
        t_end = time.monotonic() + WAIT_SECONDS
        while proc.poll() is None:
            stopped = stop is not None and stop()
            if stopped or time.monotonic() > t_end:
                _kill(proc)
                err.close()
                if stopped:
                    return False
                sys.stderr.write(f"granpiston: compiling the event loop in a second process "
                                 f"took over {WAIT_SECONDS:g} s; stopped it, compiling it here\n")
                return True
            time.sleep(0.02)
        if proc.returncode != 0:  # say so (the run goes on and compiles the loop itself)
            err.seek(0)
            last = err.read().decode(errors="replace").strip().splitlines()[-1:] or ["no message"]
            sys.stderr.write(f"granpiston: compiling the event loop in a second process failed "
                             f"(exit {proc.returncode}: {last[0]}); compiling it here\n")
        err.close()
        _close(proc)
        return True


def _kill(proc: subprocess.Popen) -> None:
    proc.kill()
    proc.wait()
    _close(proc)


def _close(proc: subprocess.Popen) -> None:
    if proc.stdin is not None:
        proc.stdin.close()


@atexit.register
def _stop_pending() -> None:
    """A run that ends before waiting (an error, an early return) leaves no child behind."""
    for proc, err in list(_pending.values()):
        if proc.poll() is None:
            _kill(proc)
        err.close()
    _pending.clear()


def _types(args) -> tuple:
    from numba import typeof

    return tuple(typeof(a) for a in args)


def loop_types(args) -> tuple:
    """The numba argument types of the event loop called with ``args``."""
    return _types(args)


def compile_callees(a: tuple) -> None:
    """Compile (or load) the kernels that the event loop calls, in the order its type inference
    meets them: record_sample, the stop check, run_tick (with the queue update and piston check
    it calls), the piston's event and its re-prediction, the zone. Done by the run right after
    it starts the second process, which first compiles the prediction that rebuild calls (for
    this process, compile_predict) and then spends seconds importing, inlining and renaming
    (SSA) run_block's IR before its type inference needs these: it then loads them from the
    cache instead of compiling them, off the compile's critical path (a kernel not ready in time
    is compiled by both). ``a``: the loop's arguments."""
    md = a[0]
    K.record_sample.compile(_types((0.0, md)))
    K.stop_check.compile(_types((md,)))
    K.run_tick.compile(_types((md,)))
    K.piston_event.compile(_types((0.0, md)))
    K.piston_full.compile(_types((0.0, md)))
    K.set_zone.compile(_types((md,)))


def compile_after_loop(a: tuple) -> None:
    """Compile (or load) what a run calls only after its first block of events: the positions
    of a snapshot and the final advance of all disks. Done while the run waits for the second
    process, instead of after the loop. ``a``: the loop's arguments."""
    md = a[0]
    x = np.zeros(1)
    K.positions_at.compile(_types((0.0, md, x, x, x, x)))
    K.advance_all.compile(_types((md,)))


def predict_call_types(a: tuple) -> tuple:
    """The numba types of rebuild's call of predict_call: a disk's index, the time, the
    literal -1 (no crossing direction), which numba types as Literal[int](-1), the scan's stack
    buffer, then the arrays (layout.MdArrays); ``a``: the loop's arguments."""
    from numba import types

    buf = types.Array(types.int64, 1, "C")  # rebuild's stack buffer
    return (types.int64, types.float64, types.literal(-1), buf) + _types((a[0],))


def compile_predict(a: tuple) -> None:
    """Compile (or load) the prediction that rebuild calls (predict_call): the second process's
    first job, done while the run compiles the loop's callees; the run's rebuild, which comes
    later, loads it from the cache."""
    K.predict_call.compile(predict_call_types(a))
