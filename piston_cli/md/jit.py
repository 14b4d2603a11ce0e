"""numba options of the MD kernels, and compiled copies of a kernel with other constants.
"""

from __future__ import annotations

import types

from numba import njit


#: Options of the kernels that never allocate. ``_nrt=False`` compiles them without numba's
#: reference-counting runtime, whose atomic incref/decref pairs on the inlined helpers' arrays the
#: refcount pruner cannot remove (numba issue #2350) and which would dominate the loop's profile.
#: A kernel that tried to allocate no longer compiles, which the event loop must never do anyway.
NO_NRT = dict(cache=True, error_model="numpy", _nrt=False)


def specialised(pyfunc, name, **constants):
    """A numba-compiled copy of pyfunc in which the module globals ``constants`` have other
    values: numba freezes globals at compile time, so the copy is a separate function with its
    own constants (and its own cache files, named after ``name``), compiled only when called.
    Without constants: a called (not inlined) copy of an inlined helper, with cache files that
    do not clash with the helper's.

    The alternatives cost more: a run-time flag slows the small-N loop by a few per cent, one
    inlined body behind two thin wrappers doubles the cold compile, and ``numba.literally`` on
    the flag does not finish compiling."""
    g = dict(pyfunc.__globals__)
    g.update(constants)
    f = types.FunctionType(pyfunc.__code__, g, name, pyfunc.__defaults__, pyfunc.__closure__)
    f.__qualname__ = name
    f.__module__ = pyfunc.__module__
    f.__doc__ = pyfunc.__doc__
    return njit(**NO_NRT)(f)
