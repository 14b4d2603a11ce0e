"""Sync points: every event re-predicted from the disks' positions, and the time base moved to
the present.
"""

from __future__ import annotations

from numba import njit

from piston_cli.md.buckets import BK, K_NONE, NB
from piston_cli.md.cells import cell_index, cell_insert
from piston_cli.md.disks import advance
from piston_cli.md.intrinsics import stack_i64
from piston_cli.md.jit import NO_NRT
from piston_cli.md.layout import (CNT, INF, I_KCUR, I_KNEXT, I_PCNT, ND, NG, P_M, Q_N, Q_NX, Q_NY,
                                  RX, RY, SIDE, S_KE1, S_KE2, S_T, S_TBASE, S_TBUCKET, S_TP, S_XZ,
                                  TL, TLAST, VX, VY)
from piston_cli.md.piston import advance_piston, piston_at, piston_full, set_zone
from piston_cli.md.predict import predict_call
from piston_cli.md.queue import queue_build
from piston_cli.md.scans import BUF_CELL


@njit(**NO_NRT)
def rebuild(md):
    """Rebuild cells, energies and all events from the disks' positions (all at S_T)."""
    D, DI, G, head = md.disk_rows, md.disk_rows_i64, md.int_rows, md.cell_head
    bl, bh, P, Q, S, I = (md.bucket_link, md.bucket_head, md.params_float, md.params_int,
                          md.state_float, md.state_int)
    N = Q[Q_N]
    m = P[P_M]
    t = S[S_T]
    for s in range(2):
        head[s, : Q[Q_NX + s] * Q[Q_NY + s]] = -1
    # no deferred crossing survives a sync; ticks count from the new time base
    bh[:] = -1
    for i in range(N):
        bl[i * NB + BK] = -1
    I[I_KCUR] = 0
    I[I_KNEXT] = K_NONE
    S[S_TBUCKET] = INF
    ke1 = 0.0
    ke2 = 0.0
    for i in range(N):
        D[i * ND + CNT] = 0.0
        cell_insert(i, cell_index(D[i * ND + RX], D[i * ND + RY], G[i * NG + SIDE], P, Q), DI, G, head)
        e = 0.5 * m * (D[i * ND + VX] * D[i * ND + VX] + D[i * ND + VY] * D[i * ND + VY])
        if G[i * NG + SIDE] == 0:
            ke1 += e
        else:
            ke2 += e
    S[S_KE1] = ke1
    S[S_KE2] = ke2
    I[I_PCNT] = 0
    # the disks are in cell order (renumbered before): most share the last one's buffer
    buf = stack_i64(40)  # SCAN_BUF_SIZE
    buf[BUF_CELL] = -1
    for i in range(N):
        predict_call(i, t, -1, buf, md)
    S[S_XZ] = piston_at(t, S, P)[0]
    set_zone(md)
    piston_full(t, md)
    queue_build(md.event_time, md.queue_heap, md.queue_record, md.queue_block_time)


@njit(**NO_NRT)
def advance_all(md):
    """Move every disk and the piston to the current time S_T and move the time base there."""
    D, P, Q, S = md.disk_rows, md.params_float, md.params_int, md.state_float
    N = Q[Q_N]
    t = S[S_T]
    for i in range(N):
        advance(i, t, D)
        D[i * ND + TL] = 0.0
        D[i * ND + TLAST] -= t
    advance_piston(t, S, P)
    S[S_TP] = 0.0
    S[S_TBASE] += t
    S[S_T] = 0.0
