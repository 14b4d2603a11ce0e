"""Contact times of one disk with four candidates at once (AVX2), for the neighbour scans.

``pair_times4(D, cand, q, x, y, u, w, t, sigma2, best)`` is, lane by lane over the disks
``cand[q : q + 4]`` (rows of D), what ``rules.pair_time_below`` gives for the disk at (x, y) with
velocity (u, w) at time t, and returns the earliest (tmin, lane) of the four (the first lane on
a tie; tmin = inf if none comes before best). The same formulas in the same order of operations
as the scalar function, element-wise in one 4-wide vector, so the same bits: each candidate's
position at t is ``RX + VX (t - TL)``; with ``dx, dy`` the separation and ``dvx, dvy`` the
relative velocity, b = dx dvx + dy dvy, c = |dr|^2 - sigma^2; a lane counts only if
max(b, c + 2 b best) < 0 (approaching, and possibly before best), and then its time is 0 if
c <= 0 (touching) and c / (-b + sqrt(b^2 - |dv|^2 c)) if the discriminant is positive, else inf.
Every lane pays the square root and the division (one vsqrtpd and one vdivpd for four), and the
choice is made by selects: no branch.

Why: in the scalar scan each candidate is two or three branches on data (the sign of b, the
bound, the discriminant), coin flips for the branch predictor, and ~25 instructions; four lanes
per instruction pay for the work that the selects no longer skip (a scalar version without
branches is slower than the branchy one). The scans collect their candidates in a buffer first
(kernel._buf_cell), four rows are read with one 32-byte load each (RX, RY, VX, VY are a row's
first four columns) and transposed in registers.

The prune uses the best time from before the group: a lane the scalar scan would have pruned
with a best found earlier in the same group is timed instead and then loses the comparison, so
the result is the same (up to the order of exact ties).

Layout: this module reads D's rows as layout.py lays them out (ROW_LAYOUT: RX, RY, VX, VY, TL
and the row length ND), which layout.py checks at import. It is inlined into the scans' cached
kernels (their cache is keyed by every source of md/: jit_cache.py).

Units: lengths in sigma, times in the time unit of the state (as rules.py).
"""

from __future__ import annotations

from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic

#: (RX, RY, VX, VY, TL, ND): the columns of a disk's row this module reads, and the row length
ROW_LAYOUT = (0, 1, 2, 3, 4, 8)
_TL, _ND = ROW_LAYOUT[4], ROW_LAYOUT[5]


@intrinsic
def pair_times4(typingctx, D, cand, q, x, y, u, w, t, sigma2, best):
    """(tmin, lane): the earliest contact time of the disk at (x, y), velocity (u, w), at time t
    with the disks cand[q : q + 4] (rows of the flat float array D), each as
    rules.pair_time_below against best, and the first lane that has it (see the module
    docstring). cand[q : q + 4] must be valid rows of D (not checked)."""
    if not (isinstance(D, types.Array) and D.ndim == 1 and D.dtype == types.float64
            and isinstance(cand, types.Array) and cand.ndim == 1
            and cand.dtype == types.int64 and isinstance(q, types.Integer)):
        return None
    sig = types.Tuple((types.float64, types.int64))(D, cand, q, x, y, u, w, t, sigma2, best)

    def codegen(context, builder, signature, args):
        Da = context.make_array(signature.args[0])(context, builder, args[0])
        ca = context.make_array(signature.args[1])(context, builder, args[1])
        qv = context.cast(builder, args[2], signature.args[2], types.int64)
        scalars = [context.cast(builder, v, ty, types.float64)
                   for v, ty in zip(args[3:], signature.args[3:])]
        dbl = ir.DoubleType()
        i32 = ir.IntType(32)
        i64 = ir.IntType(64)
        v4 = ir.VectorType(dbl, 4)

        def shuf(a, b, idx):
            return builder.shuffle_vector(a, b, ir.Constant(ir.VectorType(i32, len(idx)), idx))

        def splat(s):
            v = builder.insert_element(ir.Constant(v4, None), s, ir.Constant(i32, 0))
            return shuf(v, v, [0, 0, 0, 0])

        # four rows: (RX, RY, VX, VY) by one vector load each, TL by a scalar one
        rows = []
        TLv = ir.Constant(v4, None)
        for lane in range(4):
            k = builder.load(builder.gep(ca.data, [builder.add(qv, ir.Constant(i64, lane))]))
            base = builder.gep(Da.data, [builder.mul(k, ir.Constant(i64, _ND))])
            rows.append(builder.load(builder.bitcast(base, v4.as_pointer()), align=8))
            TLv = builder.insert_element(
                TLv, builder.load(builder.gep(base, [ir.Constant(i64, _TL)])),
                ir.Constant(i32, lane))
        # transpose: RXv = (RX of the four rows), ...
        t0 = shuf(rows[0], rows[1], [0, 4, 2, 6])
        t1 = shuf(rows[0], rows[1], [1, 5, 3, 7])
        t2 = shuf(rows[2], rows[3], [0, 4, 2, 6])
        t3 = shuf(rows[2], rows[3], [1, 5, 3, 7])
        RXv, VXv = shuf(t0, t2, [0, 1, 4, 5]), shuf(t0, t2, [2, 3, 6, 7])
        RYv, VYv = shuf(t1, t3, [0, 1, 4, 5]), shuf(t1, t3, [2, 3, 6, 7])
        X, Y, U, W, T, S2, B = (splat(a) for a in scalars)
        fs, fm, fa = builder.fsub, builder.fmul, builder.fadd
        # the scan's candidate (kernel._scan_cell) and rules.pair_time_below, lane by lane
        dtj = fs(T, TLv)
        dx = fs(X, fa(RXv, fm(VXv, dtj)))
        dy = fs(Y, fa(RYv, fm(VYv, dtj)))
        dvx = fs(U, VXv)
        dvy = fs(W, VYv)
        b = fa(fm(dx, dvx), fm(dy, dvy))
        c = fs(fa(fm(dx, dx), fm(dy, dy)), S2)
        k = fa(c, fm(fm(splat(ir.Constant(dbl, 2.0)), b), B))
        m = builder.select(builder.fcmp_ordered(">", b, k), b, k)
        zero = ir.Constant(v4, [0.0] * 4)
        inf = ir.Constant(v4, [float("inf")] * 4)
        v2 = fa(fm(dvx, dvx), fm(dvy, dvy))
        disc = fs(fm(b, b), fm(v2, c))
        sqrt = builder.module.declare_intrinsic("llvm.sqrt.v4f64", (), ir.FunctionType(v4, [v4]))
        root = builder.fdiv(c, fa(builder.fneg(b), builder.call(sqrt, [disc])))
        root = builder.select(builder.fcmp_ordered(">", disc, zero), root, inf)
        root = builder.select(builder.fcmp_ordered("<=", c, zero), zero, root)
        tt = builder.select(builder.fcmp_ordered("<", m, zero), root, inf)
        # the earliest lane: a tree of two compare-and-selects, then the first lane equal to it
        m2 = builder.select(builder.fcmp_ordered("<", shuf(tt, tt, [0, 1]), shuf(tt, tt, [2, 3])),
                            shuf(tt, tt, [0, 1]), shuf(tt, tt, [2, 3]))
        a0 = builder.extract_element(m2, ir.Constant(i32, 0))
        a1 = builder.extract_element(m2, ir.Constant(i32, 1))
        mn = builder.select(builder.fcmp_ordered("<", a0, a1), a0, a1)
        mask = builder.bitcast(builder.fcmp_ordered("==", tt, splat(mn)), ir.IntType(4))
        cttz = builder.module.declare_intrinsic("llvm.cttz", [i64],
                                                ir.FunctionType(i64, [i64, ir.IntType(1)]))
        lane = builder.call(cttz, [builder.zext(mask, i64), ir.Constant(ir.IntType(1), 1)])
        return context.make_tuple(builder, signature.return_type, [mn, lane])

    return sig, codegen
