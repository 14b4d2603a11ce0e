"""The second process of precompile.start: ``python -m piston_cli.md.compile_child 0|1``.

It compiles the prediction that rebuild calls, then the event loop (1: the look-ahead variant)
into the kernel cache, marks the loop compiled (jit_cache.py) and exits at once (status 0), or
with status 3 when the run that started it is gone.
"""

from __future__ import annotations

import gc
import os
import sys
import threading
from typing import NoReturn

from piston_cli.md import engine, precompile


def _exit_with_parent() -> None:
    """The child's watchdog: its stdin is a pipe from the run, which reaches end of file when the
    run ends, however it ends (kill -9 included); the compile is then of no use to anyone."""
    # the raw descriptor, not sys.stdin: a daemon thread blocked in a buffered read holds the
    # buffer's lock, and the interpreter's shutdown then aborts on it
    try:
        while os.read(0, 1 << 16):
            pass
    finally:
        os._exit(3)


def main(argv: list[str]) -> NoReturn:
    lookahead = argv[:1] == ["1"]
    threading.Thread(target=_exit_with_parent, daemon=True).start()
    gc.disable()  # see precompile.gc_paused; this process ends when the compile does
    args = engine.example_loop_args()
    precompile.compile_predict(args)
    precompile.loop_kernel(lookahead).compile(precompile.loop_types(args))
    precompile.mark_compiled(lookahead)
    # the cache files are written (numba renames them into place); end now: the interpreter's
    # teardown of the compiler's objects takes over a second, and the run waits for this exit
    sys.stderr.flush()
    os._exit(0)


if __name__ == "__main__":
    main(sys.argv[1:])
