"""The event-driven MD engine: inelastic hard disks and a massive piston (docs/theory.md).

Importing the package decorates every cached numba kernel of md/ with its cache directory keyed
by md/'s sources (jit_cache.py), so that no module of md/ is ever compiled against a stale copy
of another.
"""

from piston_cli.md import jit_cache as _jit_cache

with _jit_cache.keyed():
    from piston_cli.md import invariants, kernel, state  # noqa: F401 (the modules with cached kernels)
