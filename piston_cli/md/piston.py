"""The moving piston: its parabola between collisions, its own event (the earliest contact with
a disk of its zone, a wall or the zone's edge), the zone's columns, and the disk-piston
collision.
"""

from __future__ import annotations

import math

from numba import njit

from piston_cli.md.cells import cell_column
from piston_cli.md.disks import add_kinetic_energy, advance, kinetic_energy
from piston_cli.md.intrinsics import ux
from piston_cli.md.jit import NO_NRT
from piston_cli.md.layout import (CELL, CNT, ECNT, EPART, ETYPE, EV_NONE, EV_PDISK, EV_PWALL,
                                  EV_ZONE, INF, I_NZONE, I_PCNT, I_PCOLL, I_ZC0, I_ZC1, LNK, ND, NG,
                                  P_ACC, P_ALPHAP, P_DX, P_LX, P_M, P_MP, P_SIGMA, P_TC, P_WX,
                                  P_ZONE, Q_FIXED, Q_N, Q_NX, Q_NY, RX, SIDE, S_EDISS, S_EPD,
                                  S_IMP1, S_IMP2, S_TP, S_V, S_X, S_XZ, TL, TLAST, VX)
from piston_cli.md.rules import disk_piston, disk_piston_inelastic, gap_time


@njit(cache=True, inline="always", error_model="numpy")
def piston_at(t, S, P):
    """Piston position and velocity at time t (it moves on a parabola under the reservoir)."""
    tau = t - S[S_TP]
    a = P[P_ACC]
    return S[S_X] + S[S_V] * tau + 0.5 * a * tau * tau, S[S_V] + a * tau


@njit(cache=True, inline="always", error_model="numpy")
def advance_piston(t, S, P):
    X, V = piston_at(t, S, P)
    S[S_X] = X
    S[S_V] = V
    S[S_TP] = t


@njit(cache=True, inline="always", error_model="numpy")
def _contact_time(i, t, X, V, D, G, P):
    """Time from t until disk i touches the piston (at X, V at time t); inf if never."""
    h = 0.5 * P[P_SIGMA]
    xi = D[ux(i * ND + RX)] + D[ux(i * ND + VX)] * (t - D[ux(i * ND + TL)])
    # left disk: gap X - xi - h; right disk: xi - X - h, the same with the signs flipped (exact:
    # b - a == -(a - b) in IEEE arithmetic), so one inlined copy of gap_time serves both sides
    sg = 1.0 if G[ux(i * NG + SIDE)] == 0 else -1.0
    return gap_time(sg * (X - xi) - h, sg * (V - D[ux(i * ND + VX)]), sg * P[P_ACC])


@njit(**NO_NRT)
def set_zone(md):
    """Zone columns of each side's grid: those a disk can touch the piston from while the piston
    stays within P_ZONE of the zone centre S_XZ."""
    P, Q, S, I = md.params_float, md.params_int, md.state_float, md.state_int
    eps = 1e-9 * P[P_SIGMA]
    for s in range(2):
        # a disk may be up to P_DX outside its cell (deferred crossings)
        reach = P[P_ZONE] + 0.5 * P[P_SIGMA] + eps + P[P_DX + s]
        nx = Q[Q_NX + s]
        c0 = int(math.floor((S[S_XZ] - reach) / P[P_WX + s]))
        c1 = int(math.floor((S[S_XZ] + reach) / P[P_WX + s]))
        I[I_ZC0 + s] = min(max(c0, 0), nx - 1)
        I[I_ZC1 + s] = min(max(c1, 0), nx - 1)


@njit(**NO_NRT)
def piston_full(t, md):
    """Re-predict the piston's event from scratch (its zone, walls and zone disks) at time t;
    the caller restores the queue (queue_update of particle N). Called, not inlined (see
    piston_event)."""
    D, DI, G, et, head = md.disk_rows, md.disk_rows_i64, md.int_rows, md.event_time, md.cell_head
    P, Q, S, I = md.params_float, md.params_int, md.state_float, md.state_int
    N = Q[Q_N]
    if Q[Q_FIXED] != 0:
        et[N] = INF
        G[N * NG + ETYPE] = EV_NONE
        return
    I[I_NZONE] += 1
    X, V = piston_at(t, S, P)
    a = P[P_ACC]
    d = P[P_ZONE]
    best = INF
    typ = EV_ZONE
    part = -1
    # the zone's right and left edges, then the left and right walls: gaps X_edge - X (sign +1)
    # or X - X_edge (sign -1), one inlined copy of gap_time for the four (see _contact_time)
    for k in range(4):
        edge = S[S_XZ] + d if k == 0 else (S[S_XZ] - d if k == 1 else (0.0 if k == 2 else P[P_LX]))
        sg = 1.0 if (k == 0 or k == 3) else -1.0
        tt = gap_time(sg * (edge - X), -sg * V, -sg * a)
        if tt < best:
            best = tt
            typ = EV_ZONE if k < 2 else EV_PWALL
    for s in range(2):
        ny = Q[ux(Q_NY + s)]
        for c in range(I[ux(I_ZC0 + s)] * ny, (I[ux(I_ZC1 + s)] + 1) * ny):
            i = head[ux(s), ux(c)]
            while i >= 0:
                tt = _contact_time(i, t, X, V, D, G, P)
                if tt < best:
                    best = tt
                    typ = EV_PDISK
                    part = i
                i = DI[ux(i * ND + LNK)]
    et[N] = t + best
    G[N * NG + ETYPE] = typ
    G[N * NG + EPART] = part
    G[N * NG + ECNT] = int(D[ux(part * ND + CNT)]) if part >= 0 else 0


@njit(cache=True, inline="always", error_model="numpy")
def zone_column(cx, s, I):
    """Whether column cx of side s's grid is one of the zone's (where a disk may reach the
    piston)."""
    return cx >= I[ux(I_ZC0 + s)] and cx <= I[ux(I_ZC1 + s)]


@njit(cache=True, inline="always", error_model="numpy")
def in_zone(i, G, P, I):
    """Whether disk i's cell is in its side's zone columns."""
    s = G[ux(i * NG + SIDE)]
    return zone_column(cell_column(G[ux(i * NG + CELL)], s, P), s, I)


@njit(**NO_NRT)
def piston_check(i, t, md):
    """After disk i changed (at time t): make it the piston's event if it hits first (the
    caller restores the queue for particle N). Returns True if the piston's event changed.
    Called, not inlined (see piston_event), and only for a disk in the zone: its callers test
    that first (in_zone, or run_tick with the disk's column at hand), so that a disk outside it
    costs no call."""
    D, G, et, P, Q, S = (md.disk_rows, md.int_rows, md.event_time, md.params_float, md.params_int,
                         md.state_float)
    X, V = piston_at(t, S, P)
    tt = t + _contact_time(i, t, X, V, D, G, P)
    N = Q[Q_N]
    if tt < et[N]:
        et[N] = tt
        G[N * NG + ETYPE] = EV_PDISK
        G[N * NG + EPART] = i
        G[N * NG + ECNT] = int(D[ux(i * ND + CNT)])
        return True
    return False


@njit(cache=True, inline="always", error_model="numpy")
def _hit_piston(i, t, md):
    """Disk i hits the moving piston at time t (piston advanced to t); also the fixed piston
    (M = inf, V = 0) when a face is inelastic (see hit_fixed_piston)."""
    D, G, P, S, I = md.disk_rows, md.int_rows, md.params_float, md.state_float, md.state_int
    m = P[P_M]
    u = D[ux(i * ND + VX)]
    e0 = kinetic_energy(i, D, m)
    s = G[ux(i * NG + SIDE)]
    ap = P[ux(P_ALPHAP + s)]
    # an elastic face (or the TC model, rules.disk_piston_inelastic) keeps the elastic rule's
    # own formula: alpha_p = 1 gives the paper's trajectories bit for bit
    if ap == 1.0 or t - D[ux(i * ND + TLAST)] < P[P_TC]:
        u2, V2 = disk_piston(u, S[S_V], m, P[P_MP])
    else:
        u2, V2, loss = disk_piston_inelastic(u, S[S_V], m, P[P_MP], ap)
        S[S_EDISS] += loss
        S[ux(S_EPD + s)] += loss
    D[ux(i * ND + VX)] = u2
    S[S_V] = V2
    add_kinetic_energy(i, kinetic_energy(i, D, m) - e0, G, S)
    if G[ux(i * NG + SIDE)] == 0:
        S[S_IMP1] += m * (u - u2)
    else:
        S[S_IMP2] -= m * (u - u2)
    I[I_PCOLL] += 1
    D[ux(i * ND + CNT)] += 1.0
    I[I_PCNT] += 1
    D[ux(i * ND + TLAST)] = t


@njit(cache=True, inline="always", error_model="numpy")
def hit_fixed_piston(i, t, md):
    """Disk i hits the fixed piston (M = inf) at time t: a reflection, its impulse booked on its
    side's force. Elastic faces only: a fixed piston with an inelastic face (alpha_p < 1) is run
    as a moving piston of infinite mass (engine.INT_PARAMETERS, Q_FIXED = 0; _hit_piston), so
    that this code, inlined in the event loop, is what it was before alpha_p existed."""
    D, G, P, S, I = md.disk_rows, md.int_rows, md.params_float, md.state_float, md.state_int
    u = D[ux(i * ND + VX)]
    D[ux(i * ND + VX)] = -u
    if G[ux(i * NG + SIDE)] == 0:
        S[S_IMP1] += 2.0 * P[P_M] * u
    else:
        S[S_IMP2] -= 2.0 * P[P_M] * u
    I[I_PCOLL] += 1
    D[ux(i * ND + CNT)] += 1.0
    D[ux(i * ND + TLAST)] = t


@njit(**NO_NRT)
def piston_event(te, md):
    """The moving piston's own event at te (a disk, a wall or its zone's edge); returns the disk
    it hit, to re-predict, or -1. The caller re-predicts the piston (piston_full).

    The piston's code is called from the event loop, not inlined: numba re-runs its front end
    on every inlined copy (numba issue #8989), and inlined, the piston's helpers would make up
    a third of the loop's compile, while a piston event is at most one in a few events (fig. 1)
    and none with a fixed piston (the speed benchmarks)."""
    D, G, P, Q, S, I = (md.disk_rows, md.int_rows, md.params_float, md.params_int, md.state_float,
                        md.state_int)
    N = Q[Q_N]
    typ = G[N * NG + ETYPE]
    if typ == EV_PDISK:
        i = G[N * NG + EPART]
        if D[ux(i * ND + CNT)] == G[N * NG + ECNT]:
            advance_piston(te, S, P)
            advance(i, te, D)
            _hit_piston(i, te, md)
            return i
        return -1
    advance_piston(te, S, P)
    if typ == EV_PWALL:
        S[S_V] = -S[S_V]
        I[I_PCNT] += 1
        # keep the piston inside the box against round-off
        S[S_X] = min(max(S[S_X], 0.0), P[P_LX])
    elif typ == EV_ZONE:
        S[S_XZ] = S[S_X]
        set_zone(md)
    return -1
