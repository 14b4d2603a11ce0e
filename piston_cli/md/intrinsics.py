"""numba intrinsics of the jitted event loop: a software prefetch, an unsigned index, bit casts,
a vector minimum.

``prefetch(A, k)`` (``llvm.prefetch``) asks for the cache line of ``A[k]`` (read, high
locality). The event loop can guess the next event's particle before it needs its rows: the
particle of the runner-up block of the queue (queue.queue_runner_up) is usually the next event,
so its rows are requested while the current event is processed (above kernel.LOOKAHEAD_N, a
pipeline of requests over the next three events' cells). A prefetch has no effect on the
results and cannot fault (a prefetch of a bad address is dropped by the CPU), but the callers
keep the index inside the array anyway.

``A[ux(k)]`` indexes A without numba's negative-index wrap-around. numba turns every array
index of a signed type into ``k + (k < 0 ? len : 0)``: three more instructions per access,
and the event loop makes some two hundred accesses per event. An unsigned index skips it, and
``ux(k)`` is k retyped as uint64 (the same bits, no instruction). Only for an index known to be
>= 0: a negative one would read outside the array. The kernels use it on every array index
that is a variable (an index of constants only, ``S[S_T]``, folds at compile time).

``int_bits(x)`` and ``float_bits(k)`` reinterpret a float64 as an int64 and back (a move, no
conversion): the event queue keeps block numbers in its float heap array by their bits
(queue.py).

``stack_i64(n)`` is an int64 array of n elements on the stack (the buffer in which scans.py's
full neighbour scans collect their candidates for simd.py).

``first_min16(A, k)`` is (p, m): the minimum m of A[k : k + 16] and the position p of its
first occurrence, from one 128-byte vector load, a tree of four vector compare-and-selects
(vminpd) and the trailing zeros of an equality mask: no branch. It rescans the event queue's
blocks of 16 (queue.py, N <= 2**18), where a loop of 16 compares and branches costs more. The
heap's sift-down keeps its scalar loop over a slot's 8 children: there the result is the address
of the next load, which the branchy loop reaches early by predicting its branches, and the
children were just written by scalar stores, which a wide load cannot take from the store
buffer. ``first_min32`` is the same tree over 32 doubles, for the blocks of 32 above 2**18
particles and the superblocks' block minima.

This module is inlined into the cached kernels of md/; the cache directory is
keyed by every source of md/ (jit_cache.py), so an edit here recompiles them.
"""

from __future__ import annotations

from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic
from numba.np.arrayobj import populate_array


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


@intrinsic
def ux(typingctx, k):
    """The integer k as an unsigned array index: the same bits, typed uint64 (see the module
    docstring). k must be >= 0."""
    if not isinstance(k, types.Integer):
        return None
    sig = types.uint64(k)

    def codegen(context, builder, signature, args):
        # int32 and narrower are sign-extended to 64 bits first (the same value for k >= 0)
        return context.cast(builder, args[0], signature.args[0], types.int64)

    return sig, codegen


@intrinsic
def int_bits(typingctx, x):
    """The int64 whose bits are those of the float64 x (no conversion: a reinterpretation)."""
    if not isinstance(x, types.Float) or x.bitwidth != 64:
        return None
    sig = types.int64(x)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return sig, codegen


@intrinsic
def float_bits(typingctx, k):
    """The float64 whose bits are those of the int64 k (the inverse of int_bits)."""
    if not isinstance(k, types.Integer):
        return None
    sig = types.float64(k)

    def codegen(context, builder, signature, args):
        v = context.cast(builder, args[0], signature.args[0], types.int64)
        return builder.bitcast(v, ir.DoubleType())

    return sig, codegen


def _first_min(n):
    """An intrinsic first_min<n>(arr, k): (position p of the first minimum, minimum) of the n
    doubles arr[k : k + n], with arr[k + p] the minimum and no element before it equal to it."""

    def codegen(context, builder, signature, args):
        aryty, idxty = signature.args
        ary = context.make_array(aryty)(context, builder, args[0])
        i = context.cast(builder, args[1], idxty, types.intp)
        i32 = ir.IntType(32)
        vty = ir.VectorType(ir.DoubleType(), n)
        keys = builder.load(builder.bitcast(builder.gep(ary.data, [i]), vty.as_pointer()), align=8)
        # a tree of halves: lo < hi ? lo : hi is one vminpd per level
        v = keys
        m = n
        while m > 1:
            h = m // 2
            lo = builder.shuffle_vector(v, v, ir.Constant(ir.VectorType(i32, h), list(range(h))))
            hi = builder.shuffle_vector(v, v, ir.Constant(ir.VectorType(i32, h),
                                                          list(range(h, m))))
            v = builder.select(builder.fcmp_ordered("<", lo, hi), lo, hi)
            m = h
        mn = builder.extract_element(v, ir.Constant(i32, 0))
        # the first lane equal to the minimum: the trailing zeros of the equality mask
        splat = builder.shuffle_vector(v, v, ir.Constant(ir.VectorType(i32, n), [0] * n))
        mask = builder.bitcast(builder.fcmp_ordered("==", keys, splat), ir.IntType(n))
        i64 = ir.IntType(64)
        cttz = builder.module.declare_intrinsic("llvm.cttz", [i64],
                                                ir.FunctionType(i64, [i64, ir.IntType(1)]))
        pos = builder.call(cttz, [builder.zext(mask, i64), ir.Constant(ir.IntType(1), 1)])
        return context.make_tuple(builder, signature.return_type, [pos, mn])

    def first_min(typingctx, arr, idx):
        if not (isinstance(arr, types.Array) and arr.ndim == 1 and arr.layout == "C"
                and arr.dtype == types.float64 and isinstance(idx, types.Integer)):
            return None
        return types.Tuple((types.int64, types.float64))(arr, idx), codegen

    first_min.__name__ = f"first_min{n}"
    first_min.__doc__ = f"(p, m): the first minimum m = arr[k + p] of arr[k : k + {n}]."
    return intrinsic(first_min)


#: (p, m): the first minimum m = arr[k + p] of arr[k : k + 16] (32), without a branch (see
#: the module docstring); arr[k : k + 16] (32) must lie inside arr (not checked)
first_min16 = _first_min(16)
first_min32 = _first_min(32)


@intrinsic
def stack_i64(typingctx, n):
    """A 1-d int64 array of n elements (n a literal) on the stack of the compiled function: an
    alloca in its entry block, so that a loop does not grow the stack. For scratch space in the
    kernels, which may not allocate (kernel.NO_NRT). Its contents start undefined; it must not
    outlive the function (it is not returned or stored anywhere)."""
    if not isinstance(n, types.IntegerLiteral) or n.literal_value <= 0:
        return None
    size = n.literal_value
    aty = types.Array(types.int64, 1, "C")

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        ptr = cgutils.alloca_once(builder, i64, size=ir.Constant(i64, size))
        ary = context.make_array(aty)(context, builder)
        populate_array(ary, data=ptr, shape=[ir.Constant(i64, size)],
                       strides=[ir.Constant(i64, 8)], itemsize=ir.Constant(i64, 8),
                       meminfo=None)
        return ary._getvalue()

    return aty(n), codegen
