"""The event loop indexes its arrays with unsigned indices (``A[ux(k)]``, md/intrinsics.py), which
numba does not wrap around: a negative index would read or write outside the array instead of at
its other end. Here the loop runs, in a subprocess, compiled with numba's bounds checking
(``NUMBA_BOUNDSCHECK=1``: every access tested, an IndexError on the first one outside), over
scenes that reach every kind of event: a moving piston between two gases (its zone, walls and
disks), the same with the large-N look-ahead loop forced on, a constant-pressure reservoir
with no right gas, a dilute gas whose cell crossings are deferred to ticks, and a dense gas
against a fixed piston. The runs must end cleanly and bit for bit as the unchecked loop's."""

import atexit
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

SCENES = {
    "piston": dict(N1=120, N2=80, alpha=0.9, M=20.0, Lx=40.0, Ly=20.0, T1=1.0, T2=0.5,
                   t_end=200.0, seed=4, record={"per_decade": 5}),
    "reservoir": dict(N1=60, N2=0, P2=0.05, alpha=0.95, M=10.0, Lx=60.0, Ly=20.0, T1=1.0, T2=1.0,
                      t_end=300.0, seed=2, record={"per_decade": 5}),
    "dilute": dict(N1=100, N2=100, alpha=0.99, M=2000.0, Lx=100.0, Ly=50.0, T1=1.0, T2=1.0,
                   t_end=3000.0, seed=1, record={"per_decade": 5}),
    "dense": dict(N1=200, N2=200, alpha=1.0, M="inf", Lx=32.0, Ly=16.0, T1=1.0, T2=1.0,
                  t_end=20.0, seed=3, record={"per_decade": 5}),
}

#: run in the subprocess and here: one hash per (scene, look-ahead flag) of the final state
RUN = r'''
import hashlib, json, sys
import numpy as np
sys.path.insert(0, TESTS)
from md_loop import run_loop
from piston_cli.md import kernel as K

def run(d, lookahead):
    eng = run_loop(d, lookahead)
    h = hashlib.sha256()
    for a in (eng.D.view(np.int64), eng.S, eng.I):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16], int(eng.I[K.I_COLL]), int(eng.I[K.I_NDEFER]), int(eng.I[K.I_PCOLL])

def hashes(scenes, lookahead=(0, 1)):
    return {f"{name}/{la}": run(d, la) for name, d in scenes.items()
            for la in ((0, 1) if name == "piston" else (0,)) if la in lookahead}
'''.replace("TESTS", repr(str(Path(__file__).parent)))

CHILD = RUN + r'''
import numba
from numba import njit
from piston_cli.md.intrinsics import ux
assert numba.config.BOUNDSCHECK, "bounds checking is not on"

@njit(cache=False)
def outside(A, k):
    return A[ux(k)]

try:  # the check sees an unsigned index past the end (the test can fail)
    outside(np.zeros(4), 4)
    raise SystemExit("no IndexError for an index outside the array")
except IndexError:
    pass
print(json.dumps(hashes(json.loads(sys.argv[1]), (int(sys.argv[2]),))))
'''


#: the checked runs, started by tests/conftest.py when this test is collected (their compiles take
#: minutes, and run beside the rest of the suite), as {look-ahead flag: Popen}
_CHECKED = {}


def start_checked_runs():
    """Start the two checked subprocesses, one per loop (the small-N loop and the look-ahead one):
    each compiles its loop with the checks (minutes), numba compiling one function at a time."""
    if _CHECKED:
        return
    cache = Path(tempfile.mkdtemp(prefix="granpiston-bounds-"))
    atexit.register(shutil.rmtree, cache, True)
    for la in (0, 1):
        env = dict(os.environ, NUMBA_BOUNDSCHECK="1", NUMBA_CACHE_DIR=str(cache / f"nb{la}"),
                   GRANPISTON_PRECOMPILE="0")
        proc = subprocess.Popen([sys.executable, "-c", CHILD, json.dumps(SCENES), str(la)], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        atexit.register(proc.kill)  # an interrupted session leaves no compile behind
        _CHECKED[la] = proc


@pytest.mark.timeout(2400)
def test_event_loop_stays_inside_its_arrays():
    start_checked_runs()  # already running when conftest started them at collection
    checked = {}
    for p in _CHECKED.values():
        out, err = p.communicate(timeout=2000)
        assert p.returncode == 0, err[-3000:]
        checked.update(json.loads(out.strip().splitlines()[-1]))
    ns = {}
    exec(RUN, ns)
    unchecked = ns["hashes"](SCENES)
    assert checked == {k: list(v) for k, v in unchecked.items()}
    # the scenes reach what they are for: collisions everywhere, piston contacts where it moves,
    # deferred crossings in the dilute gas
    assert all(v[1] > 500 for v in unchecked.values())
    assert unchecked["piston/0"][3] > 10 and unchecked["reservoir/0"][3] > 10
    assert unchecked["dilute/0"][2] > 1000
