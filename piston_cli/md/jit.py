"""numba options of the MD kernels, and compiled copies of a kernel with other constants.
"""

from __future__ import annotations

import types

from numba import njit


#: Options of the kernels that never allocate. ``_nrt=False`` compiles them without numba's
#: reference-counting runtime: with it, every array bound to a variable across the branches of the
#: inlined helpers got an atomic NRT_incref/NRT_decref pair that the refcount pruner cannot remove
#: (numba issue #2350), and those calls took ~44 % of the event loop's samples in a perf profile
#: (dense benchmark: 1.21 -> 1.6 M coll/s without them). A kernel that tried to allocate would no
#: longer compile, which is the guarantee we want for the event loop anyway.
NO_NRT = dict(cache=True, error_model="numpy", _nrt=False)


def specialised(pyfunc, name, **constants):
    """A numba-compiled copy of pyfunc in which the module globals ``constants`` have other
    values: numba freezes globals at compile time, so the copy is a separate function with its
    own constants (and its own cache files, named after ``name``), compiled only when called.
    Without constants: a called (not inlined) copy of an inlined helper, with cache files that
    do not clash with the helper's.

    Why not the alternatives (measured): a run-time flag cost the N = 1e4 loop 2-4 % (the dense
    target is at the line); a common body with inline="always" called by two thin wrappers
    doubled the cold compile of fig. 1 (22 -> 41 s); ``numba.literally`` on the flag did not
    finish compiling."""
    g = dict(pyfunc.__globals__)
    g.update(constants)
    f = types.FunctionType(pyfunc.__code__, g, name, pyfunc.__defaults__, pyfunc.__closure__)
    f.__qualname__ = name
    f.__module__ = pyfunc.__module__
    f.__doc__ = pyfunc.__doc__
    return njit(**NO_NRT)(f)
