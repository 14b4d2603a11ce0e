"""The ring of buckets of the deferred cell crossings: one list of disks per tick, and the rule
that decides whether a disk's crossing may wait for a tick.
"""

from __future__ import annotations

import math

from numba import njit

from piston_cli.md.intrinsics import ux
from piston_cli.md.jit import NO_NRT
from piston_cli.md.layout import INF, I_KCUR, I_KNEXT, P_DX, P_DY, P_TAU, P_TAUINV, S_TBUCKET


# A cell crossing changes no velocity: it only moves the disk to its new cell list (so that disks
# moving near it find it) and scans the newly adjacent cells (so that it finds them). Where the
# cells are wider than sigma that need not happen at the exact crossing time: if every disk is at
# most P_DX (P_DY) outside its cell along x (y), with 2 P_DX < wx - sigma, two disks in cells that
# are not adjacent are still more than sigma apart, so no collision can be missed. A crossing is
# therefore run at the first tick k * P_TAU after it (ticks are fixed times, so the trajectory is
# a function of the state at the last sync point, not of where blocks end) provided the disk is
# still inside that tolerance then; all crossings of one tick are run together, outside the event
# queue (a ring of bucket lists, one per tick), so they cost neither a queue update nor, unless
# the scan of the new cells finds an earlier collision, a change of the disk's event. A crossing
# that does not qualify (a fast disk, one too far ahead) is an exact event as before.
# bl[i * NB + ...]: the disk's bucket links (next, prev), its tick (-1: in no bucket) and the
# direction of its crossing; bh[k & (B - 1)]: the first disk of tick k's bucket (B a power of 2).
BN, BP, BK, BD = 0, 1, 2, 3
NB = 4
#: I[I_KNEXT] when no bucket holds a disk
K_NONE = 1 << 62


@njit(cache=True, inline="always", error_model="numpy")
def _bucket_unlink(i, bl, bh):
    n = bl[ux(i * NB + BN)]
    p = bl[ux(i * NB + BP)]
    if p >= 0:
        bl[ux(p * NB + BN)] = n
    else:
        bh[ux(bl[ux(i * NB + BK)] & (bh.shape[0] - 1))] = n
    if n >= 0:
        bl[ux(n * NB + BP)] = p
    bl[ux(i * NB + BK)] = -1


@njit(cache=True, inline="always", error_model="numpy")
def bucket_try(i, t, tc, dirc, tl, bl, bh, P, S, I):
    """Defer disk i's crossing (in direction dirc, tc after t) to the first tick at or after it,
    if that tick comes before tl (from t), when the disk leaves its cell's tolerance, and lies
    within the ring. Returns whether it did. (The tick is found with a multiply by 1 / tau: a
    tick a rounding error before the crossing is as good, the tolerance holds on both sides.)"""
    # the ring starts at the first tick not yet run; ticks before now that hold no disk are
    # past too (without this, a ring that ran empty would stay behind and refuse every disk)
    # (every float is bounded before it becomes an integer: a disk almost at rest has a crossing
    # time far beyond any int64 tick, and the ring's end is checked on the float)
    kc = max(I[I_KCUR], int(math.floor(min(t * P[P_TAUINV], float(I[I_KNEXT])))))
    I[I_KCUR] = kc
    xk = (t + tc) * P[P_TAUINV]
    if not xk < kc + bh.shape[0] - 1:
        return False
    k = max(int(math.ceil(xk)), kc)
    tk = k * P[P_TAU]
    if not tk <= t + tl:
        return False
    slot = k & (bh.shape[0] - 1)
    f = bh[ux(slot)]
    bl[ux(i * NB + BN)] = f
    bl[ux(i * NB + BP)] = -1
    if f >= 0:
        bl[ux(f * NB + BP)] = i
    bh[ux(slot)] = i
    bl[ux(i * NB + BK)] = k
    bl[ux(i * NB + BD)] = dirc
    if k < I[I_KNEXT]:
        I[I_KNEXT] = k
        S[S_TBUCKET] = tk
    return True


@njit(**NO_NRT)
def defer_schedule(i, t, tc, dirc, tcx, tcy, u, w, side, bl, bh, P, S, I):
    """predict's part on a side with deferred crossings: void disk i's deferred crossing, and
    defer its new one (tc after t, in direction dirc; inf: none comes first) if it qualifies.
    Returns whether it did. Called, not inlined, to keep the event loop's compile time down (the
    call costs less than the seconds of compile an inlined copy adds)."""
    if bl[ux(i * NB + BK)] >= 0:
        _bucket_unlink(i, bl, bh)
    if tc < INF:
        # before the disk is more than the tolerance outside its cell on either axis
        tl = min(tcx + P[ux(P_DX + side)] / abs(u), tcy + P[ux(P_DY + side)] / abs(w))
        return bucket_try(i, t, tc, dirc, tl, bl, bh, P, S, I)
    return False
