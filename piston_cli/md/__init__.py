"""The event-driven MD engine: inelastic hard disks and a massive piston (docs/theory.md).

Importing the package (1) loads numba's implementation registries once, without numba's BLAS
probe: at its first compile or cache load numba imports numba.np.arraymath, which imports
scipy.linalg (a sixth of a small MD run's start-up; docs/startup.md) only to learn whether np.dot
and its kin may call BLAS; no kernel here calls them, and the registries load in numba's own
order, so cached and compiled kernels are the same; (2) decorates every cached numba kernel of
md/ with its cache directory keyed by md/'s sources (jit_cache.py), so that no module of md/ is
ever compiled against a stale copy of another.
"""

import sys
import threading

from piston_cli.md import jit_cache as _jit_cache


def _load_registries_without_blas_probe() -> None:
    key = "scipy.linalg.cython_blas"
    # scipy.linalg loaded already: the probe is free. Another thread could be importing
    # scipy.linalg meanwhile (a dask worker's threads): leave numba to it.
    if "scipy.linalg" in sys.modules or "numba.np.arraymath" in sys.modules or threading.active_count() > 1:
        return
    from numba.core.registry import cpu_target

    sys.modules[key] = None  # `import scipy.linalg.cython_blas` fails at once: numba records no BLAS
    try:
        cpu_target.target_context.refresh()
    finally:
        if key in sys.modules and sys.modules[key] is None:
            del sys.modules[key]  # a later import of scipy.linalg works as usual


_load_registries_without_blas_probe()

with _jit_cache.keyed():
    from piston_cli.md import invariants, kernel, profiles, state  # noqa: F401,E402 (the modules with cached kernels)
