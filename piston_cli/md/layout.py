"""The layout of the MD state arrays: the columns of a disk's float and int rows, the slots of
the parameter arrays P (float) and Q (int) and of the state arrays S (float) and I (int), the
event types, the sample buffer's columns, the event loop's status codes, and the named bundle of
all these arrays that the kernels take (MdArrays).

Units: lengths in sigma, masses in m, k_B = 1.
"""

from __future__ import annotations

import math
from collections import namedtuple

from piston_cli.md.simd import ROW_LAYOUT

INF = math.inf

# ---- per-disk float columns D[i, :] (one 64-byte line: what a neighbour scan reads is here,
#      including the cell-list link LNK and the collision counter CNT, integers stored as
#      floats, exact below 2**53: the scan's best candidate and an event's partner are checked
#      against their counters without touching their int rows)
RX, RY, VX, VY, TL, LNK, TLAST, CNT = 0, 1, 2, 3, 4, 5, 6, 7
ND = 8
assert ROW_LAYOUT == (RX, RY, VX, VY, TL, ND)  # the vector scan (simd.py) reads rows this way
# ---- per-disk int columns G[i, :]; column CT is a float (the cached best collision time),
#      read and written through GF, a float64 view of the same memory (engine: G.view())
SIDE, CT, CELL, CP, CC = 0, 1, 2, 4, 5
NG = 8
# ---- event columns G[k, :] (k = 0..N, N is the piston); the time is event_time[k]. They are
#      the spare columns of the int rows (G has N + 1 rows, row N the piston's event), so an
#      event touches one int row (64 bytes, one cache line) per disk instead of two.
ETYPE, EPART, ECNT = 3, 6, 7
NE = NG
# ---- event types
EV_NONE = 0
EV_DISK = 1  # disk-disk, partner EPART
EV_WALLX = 2
EV_WALLY = 3
EV_FPISTON = 4  # disk hits the fixed piston
EV_CELL = 5  # cell crossing, EPART = direction 0:+x 1:-x 2:+y 3:-y
EV_PDISK = 6  # (piston event) moving piston hits disk EPART
EV_PWALL = 7  # (piston event) piston hits a box wall
EV_ZONE = 8  # (piston event) piston leaves its zone

# ---- float parameters P (cell sizes per side s: P[P_WX + s], P[P_WY + s])
P_SIGMA, P_M, P_MP, P_ALPHA, P_TC, P_LX, P_LY, P_ACC = 0, 1, 2, 3, 4, 5, 6, 7
P_ZONE, P_STALL_REL, P_WALL_DIST, P_TRATIO, P_F2 = 8, 9, 10, 11, 12
P_WX, P_WY = 13, 15  # 13, 14 and 15, 16
P_STALL_DT = 17  # a window of stall_events events shorter than this is a stall (rate explosion)
P_DX, P_DY = 18, 20  # 18, 19 and 20, 21: crossing tolerance of side s per axis (0: exact crossings)
P_TAU = 22  # tick of the deferred crossings (0: none deferred)
P_TAUINV = 23  # 1 / P_TAU
P_INVNY = 24  # 24, 25: 1 / Q[Q_NY + s], for a cell's column without an integer division
P_ALPHAP = 26  # 26, 27: normal restitution of disk-piston collisions on the piston's face s
NP = 28
# ---- int parameters Q (cell counts per side s: Q[Q_NX + s], Q[Q_NY + s])
Q_N, Q_N1, Q_N2, Q_FIXED, Q_STALL_EVENTS, Q_SYNC_EVENTS, Q_MAX_EVENTS = range(7)
Q_NX, Q_NY = 7, 9  # 7, 8 and 9, 10
Q_LOOKAHEAD = 11  # 1: the look-ahead pipeline of prefetches (large N, see LOOKAHEAD_N)
NQ = 12
# ---- float state S
S_T, S_TBASE, S_X, S_V, S_TP, S_XZ, S_KE1, S_KE2, S_EDISS, S_IMP1, S_IMP2 = range(11)
S_TPREV, S_STALL_T0, S_TSTOP = 11, 12, 13
S_TBUCKET = 14  # time of the next non-empty tick of deferred crossings (inf: none)
S_EPD = 16  # 16, 17: energy dissipated on the piston's face s (included in S_EDISS)
NS = 18
# ---- int state I
I_EVENTS, I_COLL, I_TC, I_PCOLL, I_WCOLL, I_ISAMPLE, I_ISNAP, I_NBUF = range(8)
I_STALL_N0, I_SYNC_N0, I_PCNT, I_HAVE_PREV = 8, 9, 10, 11
I_ZC0, I_ZC1 = 12, 14  # zone columns of side s: [I[I_ZC0 + s], I[I_ZC1 + s]]
I_NCROSS, I_NSTALE, I_NZONE = 16, 17, 18  # diagnostics: cell crossings, stale events, zone scans
I_KCUR, I_KNEXT = 19, 20  # deferred crossings: the first tick not yet run, the first non-empty one
I_NDEFER = 21  # diagnostics: cell crossings run at a tick (included in I_NCROSS)
NI = 24

# ---- sample buffer columns (float) and (int)
O_X, O_V, O_T1, O_T2, O_F1, O_F2, O_KE, O_EP, O_ED = range(9)
NO = 9
OI_EVENTS, OI_COLL, OI_TC = 0, 1, 2
NOI = 3

# ---- run_block status codes
ST_BUDGET, ST_BUFFER, ST_SNAPSHOT, ST_SYNC, ST_END = 0, 1, 2, 3, 4
ST_WALL_DISTANCE, ST_TEMPERATURE_RATIO, ST_MAX_EVENTS, ST_STALL = 5, 6, 7, 8

#: above this many disks the engine sets Q[Q_LOOKAHEAD]: the loop's pipeline of prefetches
#: pays where the rows no longer fit in the L2 cache; below, its own instructions cost more than
#: the misses it hides.
LOOKAHEAD_N = 20_000
#: the temperature-ratio stop is checked every this many events (and at every sample)
TRATIO_CHECK_EVENTS = 1024

#: The arrays of one run, as every kernel that reads across concerns takes them (one argument
#: instead of a list of arrays; numba passes a named tuple of arrays field by field, and an
#: attribute read is free once compiled). Built once by the engine. The kernels read the rows
#: flat (disk i's float row at disk_rows[i * ND : i * ND + ND], its int row at
#: int_rows[i * NG : i * NG + NG]) and name the fields in their bodies by the short names that
#: start each field's comment (D, DI, G, GF, et, head, hh, hb, bt, bl, bh, P, Q, S, I, ...), as
#: do the leaf helpers of one concern that take a few arrays (the queue, the scans, the buckets):
MdArrays = namedtuple("MdArrays", (
    "disk_rows",         # D  float64[N * ND]: position, velocity, local time, link, last collision, counter
    "disk_rows_i64",     # DI int64 view of disk_rows: its cell-list link column LNK
    "int_rows",          # G  int64[(N + 1) * NG]: side, cell, cached best collision, and each particle's event
    "int_rows_f64",      # GF float64 view of int_rows: its cached collision time column CT
    "event_time",        # et float64[N + 1]: each particle's event time (N: the piston), from S_TBASE
    "cell_head",         # int32[2, cells]: first disk of each cell's list, per side
    "queue_heap",        # hh queue.py: the 8-ary heap over the blocks' minima (with its header)
    "queue_record",      # hb queue.py: per block (superblock) its heap slot and earliest particle
    "queue_block_time",  # bt queue.py: per block (superblock) its earliest event time
    "bucket_link",       # bl buckets.py: per disk its deferred crossing's links, tick, direction
    "bucket_head",       # bh buckets.py: the first disk of each tick's bucket (a ring)
    "params_float",      # P  float parameters (P_*)
    "params_int",        # Q  int parameters (Q_*)
    "state_float",       # S  float state (S_*)
    "state_int",         # I  int state (I_*)
    "sample_time",       # outt the sample buffer's times (absolute)
    "sample_float",      # out  its float columns (O_*)
    "sample_int",        # outi its int columns (OI_*)
))
