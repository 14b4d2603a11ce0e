"""A software prefetch for the jitted event loop (``llvm.prefetch``).

The event loop can guess the next event's particle before it needs its rows: the particle of
the runner-up block of the queue (queue.queue_runner_up) is usually the next event, so its rows
are requested while the current event is processed; a full neighbour scan requests the first
disk of each of its 9 cells before it walks them. ``prefetch(A, k)`` asks for the cache line of
``A[k]`` (read, high locality); it has no effect on the results and cannot fault (a prefetch of
a bad address is dropped by the CPU), but the callers keep the index inside the array anyway.

This module is inlined into the cached kernels of kernel.py, whose cache does not see changes
here: after editing it, update ``kernel.INLINED_SOURCES`` (tests/test_md_queue.py prints the
new table).
"""

from __future__ import annotations

from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic


@intrinsic
def prefetch(typingctx, arr, idx):
    """Prefetch the cache line holding arr[idx] (arr a contiguous 1-d array)."""
    if not (isinstance(arr, types.Array) and arr.ndim == 1 and arr.layout == "C"
            and isinstance(idx, types.Integer)):
        return None
    sig = types.void(arr, idx)

    def codegen(context, builder, signature, args):
        aryty, idxty = signature.args
        ary = context.make_array(aryty)(context, builder, args[0])
        i = context.cast(builder, args[1], idxty, types.intp)
        ptr = builder.gep(ary.data, [i])
        i8p = ir.IntType(8).as_pointer()
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32])
        # llvmlite mangles the overloaded name for the pointer mode of its LLVM
        # ("llvm.prefetch.p0" with opaque pointers, "llvm.prefetch.p0i8" with typed ones)
        fn = builder.module.declare_intrinsic("llvm.prefetch", [i8p], fnty)
        # read (0), high temporal locality (3), data cache (1)
        builder.call(fn, [builder.bitcast(ptr, i8p), ir.Constant(i32, 0), ir.Constant(i32, 3),
                          ir.Constant(i32, 1)])
        return context.get_dummy_value()

    return sig, codegen
