"""The MD engine's kernels: one import point for the orchestration (engine.py) and the tests.

The kernels live in modules by concern (each one's docstring says what it holds):

* layout.py     the columns of the state rows, the slots of the parameter and state arrays, and
                the bundle of arrays that the kernels take (MdArrays)
* jit.py        numba options, compiled copies of a kernel with other constants
* cells.py      cell lists, cell crossings' geometry, the renumbering in cell order
* disks.py      a disk's free flight, energy, disk-disk and wall collisions (rules.py's rules)
* scans.py      neighbour scans (scalar, and four at a time through simd.py)
* buckets.py    the ring of buckets of deferred crossings
* predict.py    a disk's next event
* piston.py     the moving piston: its event, its zone, disk-piston collisions
* crossings.py  the deferred crossings of a tick (run_tick)
* lookahead.py  the look-ahead's prefetches (large N)
* samples.py    samples of the observables, stop conditions, snapshot positions
* sync.py       sync points: rebuild every event, move the time base
* loop.py       the event loop, run_block (and run_block_lookahead): pop, dispatch, re-predict
* queue.py      the event queue; rules.py the collision rules; simd.py, intrinsics.py helpers

Design (after Smallenburg's EDMD; measurements in docs/performance.md):

* State is plain arrays, which the kernels take as one named tuple, ``md``
  (``layout.MdArrays``: ``md.disk_rows``, ``md.int_rows``, ``md.event_time``, ``md.cell_head``,
  ``md.queue_heap``, ``md.params_float``, ``md.state_int``, ...), built once by the engine; the
  event loop is ``run_block(md, times, snaps, budget)``, an event handler ``f(i, t, md)``, and
  only the leaf helpers of one concern (the queue, the scans, the buckets, a disk's free flight)
  take their few arrays. Per disk, one 64-byte row of floats (position, velocity, local time,
  cell-list link, time of last collision, collision counter) and one of ints (side, cached best
  collision time, cell, cached partner and its counter, and the event's type, partner and
  partner counter; N + 1 int rows, row N the piston's event). The rows are flat: disk i's float
  row is ``D[i * ND : i * ND + ND]`` (``D = md.disk_rows``), its int row ``G[i * NG : i * NG +
  NG]`` (``G = md.int_rows``); the link (an int among the floats) is read through the int64
  view ``DI = md.disk_rows_i64``, the cached time (a float among the ints) through the float64
  view ``GF = md.int_rows_f64``. Positions are stored at the disk's local time
  ``D[i * ND + TL]`` and advanced lazily.
* One event per particle (index N is the piston), in a two-level queue keyed on the event time
  ``et`` (queue.py: blocks of consecutive particles, an 8-ary heap over the blocks' minima; above
  queue.SUPER_N particles a third level, superblocks of 32 blocks, between them): a
  particle's event is updated in place, there are no stale queue entries. An event
  with a partner stores the partner's collision counter; if the counter changed by the time the
  event is reached the event is stale and the particle is simply re-predicted.
* Cell lists, one grid per chamber sized to that chamber's density (re-chosen at every sync
  point, when the disks are also renumbered in cell order for memory locality), singly linked,
  x-major cells so a column of cells is a contiguous index range, with cell-crossing events.
  Each disk caches its best disk-disk candidate, so a cell crossing scans only the newly
  adjacent cells (unless that candidate went stale).
* Deferred crossings: where the cells are at least 1.5 sigma wide, a disk may be a tolerance
  outside its cell, so crossings run at fixed ticks, many at once, outside the event queue
  (``run_tick``, section "deferred crossings").
* The moving piston owns one event: the earliest of its contacts with the disks in its "zone"
  (the cell columns it can reach while it stays within ``P_ZONE`` of the zone centre), its
  leaving the zone, and its reaching a wall. Disk events never involve the moving piston. When V
  changes only the zone is re-scanned, not all N disks. A fixed piston (M = inf) is a wall in
  the disks' own predictions and has no event; one with an inelastic face (``alpha_p`` < 1) is
  run as a moving piston of infinite mass instead (V = 0, Q_FIXED = 0), so that the inelastic
  rule stays out of the loop's inlined code. The piston's code (its event, its re-prediction,
  the check of a disk in its zone) is called from the loop, not inlined (``piston_event``): a
  piston event is rare, and its inlined copies were a third of the loop's compile.
* Times are relative to a base time (``S_TBASE``, absolute) that is moved at sync points, so
  precision follows the local time scale over 1e12 time units.
* ``run_block`` runs events until a block boundary (sample buffer full, snapshot due, sync due,
  event budget used, stop condition) and returns a status code; it never allocates. Every event
  first does its own update, then one common tail re-predicts; each helper has a single call
  site there, so inlining them keeps the compiled loop (and the compile time) small.
* ``error_model="numpy"``: a float division by zero gives inf (the contact-time formulas rely on
  IEEE semantics) instead of a Python exception check on every division; ``_nrt=False`` (NO_NRT)
  for the kernels that do not allocate: no reference counting in the loop.
* Software prefetch (intrinsics.py) of the likely next event's rows; above LOOKAHEAD_N disks
  (Q_LOOKAHEAD) a three-stage pipeline of requests over the next three events instead; the
  deferred crossings of a tick (run_tick) run under a three-stage pipeline of their own over the
  tick's list of disks.
* A full scan (all 9 cells) walks the lists into a buffer on the stack, each cell's first disk
  without a branch (``buf_cell``), and then times the candidates four at a time (simd.py: AVX2
  lanes, the scalar rule's formulas, no branches); the strip scans of crossings stay scalar
  (``scan_cell``).
* Every array index that is a variable is written ``A[ux(k)]`` (intrinsics.py): an unsigned
  index, which numba does not wrap around (the wrap-around of a signed index adds three
  instructions to each access: 6-7 % of the dense loop). Such an index must be >= 0, which the
  loop's indices are by construction (-1 sentinels are tested before any access).

Units: lengths in sigma, masses in m, k_B = 1.
"""

from __future__ import annotations

from piston_cli.md.buckets import BD, BK, BN, BP, K_NONE, NB, bucket_try  # noqa: F401
from piston_cli.md.cells import cell_index, cell_insert, cell_remove, sort_by_cell  # noqa: F401
from piston_cli.md.crossings import run_tick  # noqa: F401
from piston_cli.md.jit import NO_NRT, specialised  # noqa: F401
from piston_cli.md.layout import *  # noqa: F401,F403 (the slots: K.RX, K.P_SIGMA, K.I_EVENTS, ...)
from piston_cli.md.loop import run_block, run_block_lookahead  # noqa: F401
from piston_cli.md.piston import piston_event, piston_full, set_zone  # noqa: F401
from piston_cli.md.predict import predict, predict_call  # noqa: F401
from piston_cli.md.samples import positions_at, record_sample, stop_check  # noqa: F401
from piston_cli.md.scans import BUF_CELL, BUF_N, BUF_SIDE, SCAN_BUF, SCAN_BUF_SIZE, scan_cell  # noqa: F401
from piston_cli.md.sync import advance_all, rebuild  # noqa: F401
