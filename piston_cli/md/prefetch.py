"""A software prefetch for the jitted event loop (``llvm.prefetch``).

The event loop knows the next event's particle before it needs its rows: once the first disk of
an event is re-predicted the heap's root is (almost always) the next event, so its rows can be
requested while the other disk is re-predicted. ``prefetch_row(A, i)`` asks for the cache line of
``A[i, 0]`` (read, high locality); it has no effect on the results and cannot fault (a prefetch of
a bad address is dropped by the CPU), but the index is clamped to the array anyway.
"""

from __future__ import annotations

from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic


@intrinsic
def prefetch_row(typingctx, arr, idx):
    """Prefetch the cache line holding arr[idx, 0] (arr a C-contiguous 2-d array)."""
    if not (isinstance(arr, types.Array) and arr.ndim == 2 and isinstance(idx, types.Integer)):
        return None
    sig = types.void(arr, idx)

    def codegen(context, builder, signature, args):
        aryty, idxty = signature.args
        ary = context.make_array(aryty)(context, builder, args[0])
        i = context.cast(builder, args[1], idxty, types.intp)
        zero = ir.Constant(ir.IntType(64), 0)
        ptr = cgutils.get_item_pointer2(context, builder, data=ary.data, shape=cgutils.unpack_tuple(builder, ary.shape),
                                        strides=cgutils.unpack_tuple(builder, ary.strides), layout=aryty.layout,
                                        inds=[i, zero], wraparound=False, boundscheck=False)
        i8p = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [i8p, ir.IntType(32), ir.IntType(32), ir.IntType(32)])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0")
        i32 = ir.IntType(32)
        builder.call(fn, [builder.bitcast(ptr, i8p), ir.Constant(i32, 0), ir.Constant(i32, 3),
                          ir.Constant(i32, 1)])
        return context.get_dummy_value()

    return sig, codegen
