"""What the loop records: a sample of the observables, the stop conditions on the state, and
the disks' positions for a snapshot.
"""

from __future__ import annotations

from numba import njit

from piston_cli.md.jit import NO_NRT
from piston_cli.md.layout import (INF, I_COLL, I_EVENTS, I_HAVE_PREV, I_NBUF, I_TC, ND, OI_COLL,
                                  OI_EVENTS, OI_TC, O_ED, O_EP, O_F1, O_F2, O_KE, O_T1, O_T2, O_V,
                                  O_X, P_F2, P_LX, P_MP, P_TRATIO, P_WALL_DIST, Q_FIXED, Q_N, Q_N1,
                                  Q_N2, RX, RY, ST_TEMPERATURE_RATIO, ST_WALL_DISTANCE, S_EDISS,
                                  S_IMP1, S_IMP2, S_KE1, S_KE2, S_T, S_TBASE, S_TPREV, TL, VX, VY)
from piston_cli.md.piston import piston_at


@njit(**NO_NRT)
def record_sample(t_abs, md):
    """Append the observables at absolute time t_abs (>= every processed event) to the sample
    buffer (sample_time, sample_float, sample_int; I_NBUF rows used)."""
    outt, out, outi = md.sample_time, md.sample_float, md.sample_int
    P, Q, S, I = md.params_float, md.params_int, md.state_float, md.state_int
    k = I[I_NBUF]
    X, V = piston_at(t_abs - S[S_TBASE], S, P)
    outt[k] = t_abs
    out[k, O_X] = X
    out[k, O_V] = V
    out[k, O_T1] = S[S_KE1] / Q[Q_N1] if Q[Q_N1] > 0 else 0.0
    out[k, O_T2] = S[S_KE2] / Q[Q_N2] if Q[Q_N2] > 0 else 0.0
    f1 = 0.0
    f2 = 0.0
    if I[I_HAVE_PREV] != 0:
        dt = t_abs - S[S_TPREV]
        if dt > 0.0:
            f1 = S[S_IMP1] / dt
            f2 = S[S_IMP2] / dt
    out[k, O_F1] = f1
    out[k, O_F2] = f2 + P[P_F2]
    out[k, O_KE] = S[S_KE1] + S[S_KE2]
    # M = inf with Q_FIXED = 0: a fixed piston with an inelastic face (V = 0, no energy)
    out[k, O_EP] = 0.0 if (Q[Q_FIXED] != 0 or P[P_MP] == INF) else 0.5 * P[P_MP] * V * V
    out[k, O_ED] = S[S_EDISS]
    outi[k, OI_EVENTS] = I[I_EVENTS]
    outi[k, OI_COLL] = I[I_COLL]
    outi[k, OI_TC] = I[I_TC]
    S[S_IMP1] = 0.0
    S[S_IMP2] = 0.0
    S[S_TPREV] = t_abs
    I[I_HAVE_PREV] = 1
    I[I_NBUF] = k + 1


@njit(**NO_NRT)
def stop_check(md):
    """Wall-distance and temperature-ratio stop conditions on the current state (called, not
    inlined: at most once per sample, per piston event or per TRATIO_CHECK_EVENTS events)."""
    P, Q, S = md.params_float, md.params_int, md.state_float
    if P[P_WALL_DIST] > 0.0:
        X = piston_at(S[S_T], S, P)[0]
        if X < P[P_WALL_DIST] or P[P_LX] - X < P[P_WALL_DIST]:
            return ST_WALL_DISTANCE
    if P[P_TRATIO] > 0.0 and Q[Q_N1] > 0 and Q[Q_N2] > 0:
        t1 = S[S_KE1] / Q[Q_N1]
        t2 = S[S_KE2] / Q[Q_N2]
        hi = max(t1, t2)
        if hi > 0.0 and min(t1, t2) < P[P_TRATIO] * hi:
            return ST_TEMPERATURE_RATIO
    return -1


@njit(**NO_NRT)
def positions_at(t_abs, md, outx, outy, outvx, outvy):
    """Positions (and velocities) of all disks at absolute time t_abs (no state change)."""
    D, Q, S = md.disk_rows, md.params_int, md.state_float
    t = t_abs - S[S_TBASE]
    for i in range(Q[Q_N]):
        dt = t - D[i * ND + TL]
        outx[i] = D[i * ND + RX] + D[i * ND + VX] * dt
        outy[i] = D[i * ND + RY] + D[i * ND + VY] * dt
        outvx[i] = D[i * ND + VX]
        outvy[i] = D[i * ND + VY]
