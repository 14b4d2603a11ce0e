"""Suite-wide test settings.

Hypothesis runs derandomized by default (profile "gate"): each property test tries the same
examples on every run, so `make test` on a clean clone passes or fails the same way every time.
A random search belongs in an exploratory run: `HYPOTHESIS_PROFILE=explore make test` draws
fresh examples (a find there is fixed, then kept as a named test or a narrower assumption, as in
test_md_rules.py, whose pair-time test such a search once broke with an underflowing product).
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest
from hypothesis import settings

settings.register_profile("gate", derandomize=True, database=None)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "gate"))


# One run on an empty numba cache, in a subprocess with the second process on (as a first run of
# a fresh clone). Two files check it: test_md_precompile (the run loads the loop the second
# process compiled) and test_md_jit_cache (where the loop is cached). A cold compile of the
# kernels is the most expensive step of the suite, so it is paid once.
_COLD_RUN = textwrap.dedent(
    """
    import json
    from piston_cli.config import from_dict
    from piston_cli.md import kernel as K
    from piston_cli.md.sink import run_in_memory
    r = run_in_memory(from_dict(dict(N1=20, N2=20, alpha=0.95, M=20.0, Lx=20.0, Ly=10.0, T1=1.0,
                                     T2=1.0, t_end=20.0, seed=3)))[0]
    import gc
    from piston_cli.md import engine, precompile
    st = K.run_block.stats
    print(json.dumps(dict(hits=sum(st.cache_hits.values()), misses=sum(st.cache_misses.values()),
                          collisions=r.collisions, gc=gc.isenabled(),
                          predict=[str(s) for s in K.predict_call.signatures],
                          predict_child=str(precompile.predict_call_types(engine.example_loop_args())))))
    """
)


@pytest.fixture(scope="session")
def cold_cache_run(tmp_path_factory):
    """(cache directory, completed process) of the cold run above."""
    cache = tmp_path_factory.mktemp("cold_numba_cache")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    env.pop("GRANPISTON_PRECOMPILE", None)
    proc = subprocess.run([sys.executable, "-c", _COLD_RUN], env=env, capture_output=True, text=True,
                          timeout=900)
    return cache, proc


@pytest.hookimpl(trylast=True)
def pytest_collection_modifyitems(session, config, items):
    """The bounds-checked event loop (test_md_bounds) compiles for minutes in two subprocesses:
    the test that checks them runs last, and they start when the collection is done (below),
    beside the rest of the suite."""
    bounds = [it for it in items if it.nodeid.startswith("tests/test_md_bounds.py")]
    items[:] = [it for it in items if it not in bounds] + bounds


def pytest_collection_finish(session):
    bounds = [it for it in session.items if it.nodeid.startswith("tests/test_md_bounds.py")]
    if bounds and not session.config.option.collectonly:
        bounds[0].module.start_checked_runs()
