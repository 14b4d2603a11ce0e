"""Orchestration of an MD run: blocks of events, samples, snapshots, stops and checkpoints.

:func:`run_md` is the entry point of the runner. It calls the jitted block loop
(:func:`piston_cli.md.loop.run_block`) repeatedly; every call ends at a block boundary (sample
buffer full, snapshot due, sync point, event budget of ~0.15 s of wall time, stop condition) and
the engine hands the samples to the writer, polls ``control.stop_requested`` and reports
progress.

Determinism: every :func:`sync_interval` events (``cfg.md.sync_events``, or when unset max(2**20, 16 N):
growing with N) the engine synchronises (all disks and the piston advanced to the current time, the time
base moved there, cells and events rebuilt from scratch). The trajectory depends only on the
configuration, never on wall-clock time or on where blocks end. Checkpoints are written only at
sync points (at least every ``control.checkpoint_every`` wall seconds, when a sync point comes by)
and hold the state right after the sync; an interrupt writes the state of the latest sync point
(kept in memory) and resume replays from there, so a resumed run is bit for bit the
uninterrupted one.

Stops (``MdResult.stop_reason``): "t_end"; "wall_distance", "temperature_ratio" (cfg.stop, checked
at every sample and, respectively, every piston event and every 1024 events); "max_events";
"stall" (``cfg.md.stall_events`` events during which the simulated time advanced by less than
``STALL_REL * max(1, t)``, or by less than :func:`stall_window`: an event rate STALL_RATE_FACTOR
times the initial collision rate; inelastic collapse or a jam); "interrupted". A stop other than t_end
and interrupted appends one last sample at the stop time.

Observables (docs/theory.md P2): see :data:`MD_OBSERVABLES`. ``left/force`` is the impulse the left
gas gave the piston (pushing it to +x) per unit time over each sampling interval, ``right/force``
the same for the right gas (pushing to -x) plus the reservoir force F2 = P2 Ly when P2 is set; the
first sample has force 0 (plus F2). ``energy/piston`` is M V^2/2 only; with a reservoir the work F2
(X(0) - X) is not included, so kinetic + piston + dissipated + F2 X is the conserved sum.
``events`` counts every event of the queue (collisions, wall and piston contacts, cell crossings,
zone changes and re-predictions of stale events); cell crossings run at ticks in dilute chambers
(crossings.py) are not queue events: they are counted in the output's
``md_cell_crossings`` and ``md_deferred_crossings`` attributes.

Profiles (``record.profiles``, md/profiles.py): the loop's snapshot stops then include every
sample time, where the engine bins the state; off, the loop gets exactly the snapshot times.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from piston_cli import config as _config
from piston_cli import observables
from piston_cli.config import RunConfig
from piston_cli.errors import ConfigError
from piston_cli.md import kernel as K
from piston_cli.md import precompile
from piston_cli.md import queue as event_queue
from piston_cli.md.checkpoint import read_checkpoint, write_checkpoint
from piston_cli.md.limits import REPORT_SECONDS, STALL_RATE_FACTOR, STALL_REL, stall_window  # noqa: F401
from piston_cli.md.profiles import ProfileRecorder
from piston_cli.md.state import MdState, initial_state, species  # noqa: F401 (re-exported)
from piston_cli.result import RunResult
from piston_cli.sampling import snapshot_times

MD_OBSERVABLES = observables.MD
_FLOAT_COLS = {
    "piston/position": K.O_X,
    "piston/velocity": K.O_V,
    "left/temperature": K.O_T1,
    "right/temperature": K.O_T2,
    "left/force": K.O_F1,
    "right/force": K.O_F2,
    "energy/kinetic": K.O_KE,
    "energy/piston": K.O_EP,
    "energy/dissipated": K.O_ED,
}
_INT_COLS = {"events": K.OI_EVENTS, "collisions": K.OI_COLL, "tc_collisions": K.OI_TC}



#: with the default md.sync_events the sync interval is at least this many events per disk: a
#: sync (advance, renumber, rebuild) costs O(N), so a fixed 2**20 events between syncs would
#: spend a large share of a large run in rebuilds. 16 keeps the syncs to a few per cent of the
#: loop and still brings a checkpoint (written at sync points) about every minute of an N = 1e6
#: run; the renumbering's locality lasts that long, so the loop does not slow down between syncs
SYNC_EVENTS_PER_DISK = 16


#: sync interval for small systems when md.sync_events is not set
SYNC_EVENTS_MIN = 1 << 20


def sync_interval(cfg: RunConfig) -> int:
    """Events between sync points: md.sync_events when set, else max(2**20, SYNC_EVENTS_PER_DISK
    * N) (the rebuild costs O(N), so large systems sync less often: above N = 65536 disks).
    A function of the configuration only, so runs stay reproducible and a resumed run syncs
    where the uninterrupted one does."""
    if cfg.md.sync_events is not None:
        return int(cfg.md.sync_events)
    return int(max(SYNC_EVENTS_MIN, SYNC_EVENTS_PER_DISK * (cfg.N1 + cfg.N2)))


#: the cell lists' heads are int32 (see Engine.__init__)
MAX_DISKS = 2**31 - 2

#: mean number of disks per cell aimed at (cells are never smaller than sigma)
CELL_OCCUPANCY = 0.7
#: deferred crossings (crossings.py) on a side whose cells are at least this many sigma wide
DEFER_MIN_WIDTH = 1.5
#: mean number of disks per cell aimed at where that gives cells wide enough to defer crossings
#: (wider cells defer more crossings; the dilute gas runs fastest near 0.4)
DEFER_OCCUPANCY = 0.4
#: tolerance per axis, as a fraction of (cell width - sigma) (below 1/2: no collision is missed)
DEFER_TOLERANCE = 0.45
#: the tick lets a disk at this many times its chamber's rms speed per axis qualify
DEFER_SPEEDS = 3.0
#: buckets in the ring of ticks (a power of 2): crossings further ahead are exact events
DEFER_BUCKETS = 1024
#: each chamber may have at least this many cells (more cells cost 8 bytes each, nothing else)
CELL_CAP_MIN = 1 << 18
#: wall-clock length of one kernel call aimed at (stop requests and progress stay timely)
BLOCK_SECONDS = 0.15
#: samples buffered in one kernel call
BUFFER_SAMPLES = 4096
_STATUS_REASON = {
    K.ST_END: "t_end",
    K.ST_WALL_DISTANCE: "wall_distance",
    K.ST_TEMPERATURE_RATIO: "temperature_ratio",
    K.ST_MAX_EVENTS: "max_events",
    K.ST_STALL: "stall",
}


#: The MD result is the run result of every model (piston_cli/result.py).
MdResult = RunResult


def _grid(cfg: RunConfig, side: int, X: float, cap: int) -> tuple[int, int, float, float]:
    """Cell grid of one chamber for the piston at X: about CELL_OCCUPANCY disks per cell at the
    chamber's current mean density, cells never smaller than sigma, at most ``cap`` cells."""
    sigma = cfg.sigma
    N = cfg.N1 if side == 0 else cfg.N2
    length = max(X if side == 0 else cfg.Lx - X, sigma)
    if N == 0:
        return 1, 1, cfg.Lx, cfg.Ly
    n = N / (length * cfg.Ly)
    w = max(sigma * (1.0 + 1e-9), math.sqrt(CELL_OCCUPANCY / n))
    w_defer = math.sqrt(DEFER_OCCUPANCY / n)
    if w_defer >= DEFER_MIN_WIDTH * sigma:
        # deferred crossings (set_deferral) make a crossing cheap: smaller cells pay
        w = w_defer
    while True:
        nx = max(1, int(cfg.Lx / w))
        ny = max(1, int(cfg.Ly / w))
        if nx * ny <= cap:
            return nx, ny, cfg.Lx / nx, cfg.Ly / ny
        w *= 1.05 * math.sqrt(nx * ny / cap)


def _aligned_zeros(n: int, cols: int = 0, dtype=np.float64) -> np.ndarray:
    """Zeros (8-byte dtype; n elements, or n rows of ``cols`` if cols > 0) whose first element
    sits on a 64-byte boundary (cache-line aligned): rows of 64 bytes then fill one cache line
    each (a plain numpy allocation of this size sits 16 bytes off a line, so every 64-byte row
    would straddle two lines; the alignment costs nothing)."""
    size = n * cols if cols > 0 else n
    raw = np.zeros(size + 8, dtype)
    off = (-raw.ctypes.data % 64) // 8
    a = raw[off:off + size]
    return a.reshape(n, cols) if cols > 0 else a


def _given(value, otherwise):
    return otherwise if value is None else value


#: The parameter slots (layout.py) that the configuration fills, with their values; the grid's
#: slots (P_WX, P_WY, P_INVNY, P_ZONE, Q_NX, Q_NY) follow the piston at every sync (set_grid),
#: the deferred crossings' (P_DX, P_DY, P_TAU, P_TAUINV) the grid (set_deferral).
FLOAT_PARAMETERS = (
    (K.P_SIGMA, lambda cfg: cfg.sigma),  # disk diameter, the unit of length
    (K.P_M, lambda cfg: cfg.m),  # disk mass, the unit of mass
    (K.P_MP, lambda cfg: cfg.M),  # piston mass (inf: a fixed wall)
    (K.P_ALPHA, lambda cfg: cfg.alpha),  # restitution coefficient of disk-disk collisions
    (K.P_TC, lambda cfg: cfg.md.tc),  # TC model: elastic within tc of a disk's last collision
    (K.P_LX, lambda cfg: cfg.Lx),
    (K.P_LY, lambda cfg: cfg.Ly),
    # the piston's acceleration under the reservoir's force F2 = P2 Ly (its parabola)
    (K.P_ACC, lambda cfg: 0.0 if cfg.fixed_piston else -(cfg.F2 or 0.0) / cfg.M),
    (K.P_F2, lambda cfg: cfg.F2 or 0.0),
    (K.P_STALL_REL, lambda cfg: STALL_REL),
    (K.P_STALL_DT, lambda cfg: stall_window(cfg)),
    (K.P_WALL_DIST, lambda cfg: _given(cfg.stop.wall_distance, -1.0)),  # -1: no such stop
    (K.P_TRATIO, lambda cfg: _given(cfg.stop.temperature_ratio, -1.0)),
    # restitution of disk-piston collisions on the left and right face (1: elastic, the paper)
    (K.P_ALPHAP, lambda cfg: cfg.alpha_p[0]),
    (K.P_ALPHAP + 1, lambda cfg: cfg.alpha_p[1]),
)
INT_PARAMETERS = (
    (K.Q_N, lambda cfg: cfg.N1 + cfg.N2),
    (K.Q_N1, lambda cfg: cfg.N1),
    (K.Q_N2, lambda cfg: cfg.N2),
    # a fixed piston is a wall in the disks' predictions (hit_fixed_piston, inlined in the loop:
    # elastic only); with an inelastic face it is run as a moving piston of infinite mass, whose
    # contacts are the piston's own called event (_hit_piston), so the loop keeps its code
    (K.Q_FIXED, lambda cfg: 1 if cfg.fixed_piston and cfg.piston_elastic else 0),
    (K.Q_STALL_EVENTS, lambda cfg: cfg.md.stall_events),
    (K.Q_SYNC_EVENTS, lambda cfg: sync_interval(cfg)),
    (K.Q_MAX_EVENTS, lambda cfg: _given(cfg.stop.max_events, -1)),
    (K.Q_LOOKAHEAD, lambda cfg: 1 if cfg.N1 + cfg.N2 > K.LOOKAHEAD_N else 0),
)


class Engine:
    """The arrays of one run and the operations on them (thin wrappers around the kernels)."""

    def __init__(self, cfg: RunConfig):
        self.cfg = cfg
        _check_size(cfg)
        N = cfg.N1 + cfg.N2
        self.N = N
        self.cell_cap = max(4 * N + 64, CELL_CAP_MIN)
        self.D = _aligned_zeros(N, K.ND)
        # one int row per disk and one for the piston: the disk's columns and its event's share
        # the row (layout.py), so an event touches one int cache line per disk
        self.G = _aligned_zeros(N + 1, K.NG, np.int64)
        self.perm = np.arange(N, dtype=np.int64)  # engine index -> writer's disk index
        self._sync_buf: dict[str, np.ndarray] | None = None  # sync_arrays' copies
        # event times, cache-line aligned: a queue block (16 or 32 of them) is then exactly 2 or
        # 4 lines, the ones the look-ahead requests (queue.queue_prefetch_block)
        self.et = _aligned_zeros(N + 1)
        self.et[:] = np.inf
        # int32 heads (disk indices; MAX_DISKS): half the bytes of random accesses of int64
        # heads, and a cell column's three heads straddle a cache line in 2 of 16 alignments
        # instead of 2 of 8
        self.head = np.full((2, self.cell_cap), -1, np.int32)
        self.hh, self.hb, self.bt = event_queue.allocate(N + 1, _aligned_zeros)
        # deferred cell crossings (buckets.py): per-disk bucket links, and the ring of buckets
        self.bl = np.full(N * K.NB, -1, np.int64)
        self.bh = np.full(DEFER_BUCKETS, -1, np.int64)
        P = np.zeros(K.NP)
        for slot, value in FLOAT_PARAMETERS:
            P[slot] = value(cfg)
        Q = np.zeros(K.NQ, np.int64)
        for slot, value in INT_PARAMETERS:
            Q[slot] = value(cfg)
        self.P, self.Q = P, Q
        self.S = np.zeros(K.NS)
        self.I = np.zeros(K.NI, np.int64)
        self.outt = np.zeros(BUFFER_SAMPLES)
        self.out = np.zeros((BUFFER_SAMPLES, K.NO))
        self.outi = np.zeros((BUFFER_SAMPLES, K.NOI), np.int64)
        self.extra_samples = 0  # the sample at a stop time that is not on the grid
        self.profiles = None  # md/profiles.ProfileRecorder with record.profiles (run_md)
        self.md = self.arrays()

    def arrays(self) -> K.MdArrays:
        """The kernels' bundle of this engine's arrays (built once, in __init__; again only by
        a test that replaces one of them).

        The kernels take the rows flat (row i at [i * 8, i * 8 + 8): a constant stride instead
        of a multiply by the row length in every address of the neighbour scan's chain) and
        through views of other types: the int64 view of the float rows for their link column
        (LNK), the float64 view of the int rows for their cached time (CT)."""
        D = self.D.reshape(-1)
        G = self.G.reshape(-1)
        return K.MdArrays(
            disk_rows=D, disk_rows_i64=D.view(np.int64), int_rows=G,
            int_rows_f64=G.view(np.float64), event_time=self.et, cell_head=self.head,
            queue_heap=self.hh, queue_record=self.hb, queue_block_time=self.bt,
            bucket_link=self.bl, bucket_head=self.bh, params_float=self.P, params_int=self.Q,
            state_float=self.S, state_int=self.I, sample_time=self.outt, sample_float=self.out,
            sample_int=self.outi)

    # ---- state in and out
    def load_state(self, st: MdState) -> None:
        D = self.D
        D[:, K.RX] = st.x
        D[:, K.RY] = st.y
        D[:, K.VX] = st.vx
        D[:, K.VY] = st.vy
        D[:, K.TL] = 0.0
        D[:, K.TLAST] = st.t_last - st.t
        self.G[:self.N, K.SIDE] = st.side
        S = self.S
        S[K.S_TBASE] = st.t
        S[K.S_T] = 0.0
        S[K.S_X] = st.X
        S[K.S_V] = st.V
        S[K.S_TP] = 0.0
        S[K.S_STALL_T0] = st.t

    def sync_arrays(self) -> dict[str, np.ndarray]:
        """The state right after a sync (all at the time base): what a checkpoint holds.

        The arrays are the engine's own copies, overwritten by the next call (the run keeps only
        the latest sync's state): fresh copies at every sync would page-fault their memory in again
        each time, several times the cost of a copy into memory already mapped."""
        src = {"D": self.D, "side": self.G[:self.N, K.SIDE], "perm": self.perm, "S": self.S,
               "I": self.I}
        buf = self._sync_buf
        if buf is None:
            buf = self._sync_buf = {k: np.empty_like(v, order="C") for k, v in src.items()}
        for k, v in src.items():
            np.copyto(buf[k], v)
        return buf

    def restore(self, arrays: dict[str, np.ndarray]) -> None:
        self.D[:] = arrays["D"]
        self.G[:self.N, K.SIDE] = arrays["side"]
        self.perm[:] = arrays["perm"]
        # a checkpoint written before S_EPD existed has a shorter S: its piston was elastic, so
        # the missing slots (energy dissipated on each face) are 0
        self.S[:len(arrays["S"])] = arrays["S"]
        self.I[:] = arrays["I"]

    def set_grids(self) -> None:
        """Choose each chamber's cell grid for the current piston position (at sync points only,
        so the choice is a function of the synchronised state)."""
        X = float(self.S[K.S_X])
        for side in (0, 1):
            nx, ny, wx, wy = _grid(self.cfg, side, X, self.cell_cap)
            self.Q[K.Q_NX + side] = nx
            self.Q[K.Q_NY + side] = ny
            self.P[K.P_WX + side] = wx
            self.P[K.P_WY + side] = wy
            self.P[K.P_INVNY + side] = 1.0 / ny
        self.P[K.P_ZONE] = 0.5 * min(self.P[K.P_WX], self.P[K.P_WX + 1])
        self.set_deferral()

    def set_deferral(self) -> None:
        """Crossing tolerances and the tick of deferred crossings (crossings.py) for the current
        grids and velocities (at sync points only: a function of the synchronised state).

        A side defers its crossings when its cells are at least DEFER_MIN_WIDTH sigma wide
        (dilute gases, where crossings are most of the events); the tolerance is a little under
        half of what the cells exceed sigma by. The tick is the shortest time in which a disk
        at DEFER_SPEEDS times its chamber's rms speed per axis crosses its tolerance: such disks
        always qualify, faster ones when the tick happens to come soon enough."""
        P, Q, D, N = self.P, self.Q, self.D, self.N
        sigma = self.cfg.sigma
        tau = math.inf
        side = self.G[:N, K.SIDE]
        for s in (0, 1):
            P[K.P_DX + s] = 0.0
            P[K.P_DY + s] = 0.0
            wx, wy = P[K.P_WX + s], P[K.P_WY + s]
            on = side == s
            if min(wx, wy) < DEFER_MIN_WIDTH * sigma or not on.any():
                continue
            v = math.sqrt(float(np.mean(D[:N, K.VX][on] ** 2 + D[:N, K.VY][on] ** 2)) / 2.0)
            if not v > 0.0:
                continue
            dx = DEFER_TOLERANCE * (wx - sigma)
            dy = DEFER_TOLERANCE * (wy - sigma)
            P[K.P_DX + s] = dx
            P[K.P_DY + s] = dy
            tau = min(tau, min(dx, dy) / (DEFER_SPEEDS * v))
        P[K.P_TAU] = tau if math.isfinite(tau) else 0.0
        P[K.P_TAUINV] = 1.0 / tau if math.isfinite(tau) else 0.0

    def rebuild(self) -> None:
        self.set_grids()
        K.sort_by_cell(self.md, self.perm)
        K.rebuild(self.md)
        self.I[K.I_SYNC_N0] = self.I[K.I_EVENTS]

    def advance_all(self) -> None:
        K.advance_all(self.md)

    def loop_args(self, times, snaps, budget: int) -> tuple:
        """The event loop's arguments (also what precompile.loop_types types)."""
        return (self.md, times, snaps, budget)

    def run_block(self, times, snaps, budget: int) -> int:
        # the large-N loop (its prefetch pipeline) is a separate compilation (jit.specialised)
        lookahead = bool(self.Q[K.Q_LOOKAHEAD])
        precompile.wait(lookahead, example_loop_args)  # on a cold cache: compiled by a second process
        loop = K.run_block_lookahead if lookahead else K.run_block
        status = int(loop(*self.loop_args(times, snaps, budget)))
        precompile.mark_compiled(lookahead)
        return status

    def positions(self, t_abs: float):
        N = self.N
        x, y, vx, vy = (np.empty(N) for _ in range(4))
        K.positions_at(t_abs, self.md, x, y, vx, vy)
        pos = np.empty((N, 2))
        vel = np.empty((N, 2))
        pos[self.perm, 0] = x
        pos[self.perm, 1] = y
        vel[self.perm, 0] = vx
        vel[self.perm, 1] = vy
        return pos, vel

    def piston(self, t_abs: float) -> tuple[float, float]:
        tau = t_abs - self.S[K.S_TBASE] - self.S[K.S_TP]
        a = self.P[K.P_ACC]
        return (self.S[K.S_X] + self.S[K.S_V] * tau + 0.5 * a * tau * tau,
                self.S[K.S_V] + a * tau)

    @property
    def t_now(self) -> float:
        return float(self.S[K.S_TBASE] + self.S[K.S_T])

    def temperatures(self) -> tuple[float, float]:
        cfg = self.cfg
        t1 = self.S[K.S_KE1] / cfg.N1 if cfg.N1 else 0.0
        t2 = self.S[K.S_KE2] / cfg.N2 if cfg.N2 else 0.0
        return float(t1), float(t2)

    # ---- samples to the writer
    def drain(self, writer) -> None:
        n = int(self.I[K.I_NBUF])
        if n == 0:
            return
        values = {name: self.out[:n, c].copy() for name, c in _FLOAT_COLS.items()}
        values.update({name: self.outi[:n, c].copy() for name, c in _INT_COLS.items()})
        if self.profiles is not None:
            values.update(self.profiles.take(self.outt[:n]))
        writer.append(self.outt[:n].copy(), values)
        self.I[K.I_NBUF] = 0


def _header(cfg: RunConfig, finished: bool, stop_reason: str = "") -> dict:
    return {"config": _config.to_toml(cfg), "finished": finished, "stop_reason": stop_reason}


def prepare(cfg: RunConfig, on_compile=None) -> MdState:
    """The initial state (raises ConfigError if the disks cannot be placed): call it before any
    output file is touched and pass the result to :func:`run_md` as ``prepared``. On a cold numba
    cache it also starts compiling the event loop in a second process (precompile.py), and
    calls ``on_compile()`` first if given."""
    _check_size(cfg)
    # first: the second process then overlaps the placement's compile too (a configuration that
    # the placement refuses ends the run, and its exit stops the child)
    if cfg.md.engine == "fast":
        _start_loop_compile(cfg, on_compile)
    return initial_state(cfg)


def _start_loop_compile(cfg: RunConfig, on_compile=None) -> None:
    precompile.start(cfg.N1 + cfg.N2 > K.LOOKAHEAD_N, example_loop_args, on_compile)


def example_loop_args() -> tuple:
    """The event loop's arguments from a tiny engine: their numba types, which do not depend on
    the number of disks, are what precompile.py compiles ahead of a run."""
    cfg = _config.from_dict(dict(N1=4, N2=4, alpha=0.9, M=10.0, Lx=12.0, Ly=6.0, T1=1.0, T2=1.0,
                                 t_end=5.0))
    return Engine(cfg).loop_args(np.zeros(1), np.zeros(0), 1)


def _check_size(cfg: RunConfig) -> None:
    N = cfg.N1 + cfg.N2
    if N > MAX_DISKS:
        raise ConfigError(f"N1 + N2 = {N}: the MD engine holds at most {MAX_DISKS} disks")


def species_of(cfg: RunConfig) -> np.ndarray:
    """Species array [N] for the writer: 0 left gas, 1 right gas (disk order of the engine)."""
    return species(cfg)


def run_md(cfg: RunConfig, times, writer, control, checkpoint_path: Path,
           resume: bool = False, prepared: MdState | None = None, on_compile=None) -> MdResult:
    """Run (or resume) the MD of ``cfg``, writing samples at ``times`` and snapshots to ``writer``.

    ``control`` is a :class:`piston_cli.runtime.RunControl`; ``checkpoint_path`` where the
    checkpoints go. With ``resume`` the checkpoint is loaded, the writer truncated to the
    checkpoint's samples and frames, and the run continues. ``prepared``: the initial state from
    :func:`prepare` (built here if None). ``on_compile``: as for :func:`prepare`, when this
    call starts the compile (a resume, or no ``prepared``).
    """
    if cfg.md.engine == "reference":  # the plain engine that checks this one (md/reference.py)
        from piston_cli.md.reference import run_reference

        return run_reference(cfg, times, writer, control, checkpoint_path, resume, prepared)
    wall0 = time.monotonic()
    checkpoint_path = Path(checkpoint_path)
    times = np.ascontiguousarray(np.asarray(times, dtype=np.float64))
    # record.snapshots, plus the log grid of record.snapshots_per_decade (off by default)
    snaps = np.ascontiguousarray(snapshot_times(cfg.record, cfg.t_end))
    eng = Engine(cfg)
    if cfg.record.profiles:
        # the loop then returns at every sample time too (md/profiles.py): snaps are its stops
        eng.profiles = ProfileRecorder(cfg, times, snaps)
        snaps = eng.profiles.stops
    if resume:
        arrays, header = read_checkpoint(checkpoint_path)
        if header.get("config") != _config.to_toml(cfg):
            raise ConfigError(f"{checkpoint_path}: checkpoint belongs to a different configuration")
        if arrays["D"].shape != eng.D.shape:
            raise ConfigError(f"{checkpoint_path}: checkpoint has {arrays['D'].shape[0]} disks, expected {eng.N}")
        eng.restore(arrays)
        writer.truncate(int(eng.I[K.I_ISAMPLE]), _frames(eng))
        if header.get("finished"):
            return _result(eng, header.get("stop_reason", "t_end"), wall0)
    else:
        eng.load_state(prepared if prepared is not None else initial_state(cfg))
    if resume or prepared is None:  # else prepare() has started it
        _start_loop_compile(cfg, on_compile)
    last_sync = eng.sync_arrays()
    eng.rebuild()
    last_ckpt = time.monotonic()
    if not resume:
        # the initial state, for a resume after a kill: not fsync'ed (checkpoint.py), it costs
        # nothing to make again (config and seed)
        write_checkpoint(checkpoint_path, last_sync, _header(cfg, False), durable=False)

    budget = 20_000
    last_report = 0.0
    rate_events = eng.I[K.I_EVENTS]
    rate_coll = eng.I[K.I_COLL]
    rate_wall = time.monotonic()
    coll_per_s = 0.0

    def interrupted() -> MdResult:
        eng.drain(writer)
        writer.flush()
        write_checkpoint(checkpoint_path, last_sync, _header(cfg, False))
        _attrs(eng, writer, "interrupted")
        writer.flush()
        return _result(eng, "interrupted", wall0)

    # on a cold cache, the loop compiled by a second process (precompile.py): a stop asked for
    # meanwhile ends the run here, without compiling the loop
    if not precompile.wait(bool(eng.Q[K.Q_LOOKAHEAD]), example_loop_args, lambda: control.stop_requested):
        return interrupted()
    while True:
        c0 = time.monotonic()
        status = eng.run_block(times, snaps, budget)
        dt = time.monotonic() - c0
        if status == K.ST_BUDGET:
            budget = int(min(max(budget * BLOCK_SECONDS / max(dt, 1e-4), 1000), 50_000_000))
        # a snapshot stop leaves the samples in the kernel's buffer (drained when it is full, at
        # sync points before a checkpoint, at budget stops and at the end): a drain per frame cost
        # ~15 ms of h5py calls, 10x the frame itself, at 100 frames per decade
        if status != K.ST_SNAPSHOT:
            eng.drain(writer)
        if status == K.ST_SNAPSHOT:
            k = int(eng.I[K.I_ISNAP])
            if eng.profiles is None or eng.profiles.is_frame[k]:
                pos, vel = eng.positions(float(snaps[k]))
                writer.append_snapshot(float(snaps[k]), pos, vel if cfg.record.snapshot_velocities else None)
            if eng.profiles is not None and eng.profiles.is_sample[k]:
                eng.profiles.record(eng, float(snaps[k]))
            eng.I[K.I_ISNAP] = k + 1
        elif status == K.ST_SYNC:
            eng.advance_all()
            last_sync = eng.sync_arrays()
            eng.rebuild()
            if time.monotonic() - last_ckpt >= control.checkpoint_every:
                writer.flush()
                write_checkpoint(checkpoint_path, last_sync, _header(cfg, False))
                last_ckpt = time.monotonic()
        elif status not in (K.ST_BUDGET, K.ST_BUFFER):
            return _finish(eng, status, writer, wall0)
        now = time.monotonic()
        if now - last_report >= REPORT_SECONDS:
            if now > rate_wall:
                coll_per_s = (eng.I[K.I_COLL] - rate_coll) / (now - rate_wall)
            rate_events, rate_coll, rate_wall = eng.I[K.I_EVENTS], eng.I[K.I_COLL], now
            control.report(eng.t_now, events=int(eng.I[K.I_EVENTS]), collisions=int(eng.I[K.I_COLL]),
                           collisions_per_second=float(coll_per_s))
            last_report = now
        if control.stop_requested:
            return interrupted()


def _frames(eng: Engine) -> int:
    """Snapshot frames taken: the loop's stops so far, less those only for profiles."""
    n = int(eng.I[K.I_ISNAP])
    return n if eng.profiles is None else eng.profiles.frames(n)


def _attrs(eng: Engine, writer, reason: str) -> None:
    I = eng.I
    writer.set_attrs(
        md_engine="fast",
        md_events=int(I[K.I_EVENTS]),
        md_collisions=int(I[K.I_COLL]),
        md_tc_collisions=int(I[K.I_TC]),
        md_piston_collisions=int(I[K.I_PCOLL]),
        md_wall_collisions=int(I[K.I_WCOLL]),
        md_cell_crossings=int(I[K.I_NCROSS]),
        md_deferred_crossings=int(I[K.I_NDEFER]),
        md_stale_events=int(I[K.I_NSTALE]),
        md_piston_rescans=int(I[K.I_NZONE]),
        md_t=eng.t_now,
        md_stop_reason=reason,
        md_cells=np.array([[int(eng.Q[K.Q_NX + s]), int(eng.Q[K.Q_NY + s])] for s in (0, 1)], np.int64),
        md_piston_dissipated=np.array([float(eng.S[K.S_EPD + s]) for s in (0, 1)]),
    )


def _finish(eng: Engine, status: int, writer, wall0: float) -> MdResult:
    reason = _STATUS_REASON[status]
    S, I = eng.S, eng.I
    if status != K.ST_END:
        # one last sample at the stop time (the state is exact there), unless a sample is there
        t_stop = float(S[K.S_TSTOP])
        if I[K.I_HAVE_PREV] != 0:
            t_stop = max(t_stop, float(S[K.S_TPREV]))
        S[K.S_TSTOP] = t_stop
        if I[K.I_HAVE_PREV] == 0 or t_stop > S[K.S_TPREV]:
            K.record_sample(t_stop, eng.md)
            eng.extra_samples = 1
            if eng.profiles is not None:
                eng.profiles.record(eng, t_stop)
            eng.drain(writer)
    else:
        t_stop = float(S[K.S_TPREV])  # the last sample, at t_end
    # the final state at the stop time (no event lies between the last event and t_stop)
    S[K.S_T] = max(float(S[K.S_T]), t_stop - float(S[K.S_TBASE]))
    if status == K.ST_STALL:
        writer.set_attrs(stall=True, stall_time=float(eng.S[K.S_TSTOP]),
                         stall_events=int(eng.cfg.md.stall_events),
                         stall_note="event rate exploded (inelastic collapse or jam): "
                                    f"{eng.cfg.md.stall_events} events advanced time by less than "
                                    f"max({STALL_REL:g} * max(1, t), {stall_window(eng.cfg):.3g}) "
                                    f"(= {STALL_RATE_FACTOR:g} x the initial collision rate)")
    _attrs(eng, writer, reason)
    writer.flush()
    eng.advance_all()
    # no final checkpoint: the runner deletes the checkpoint of a finished run, and a crash
    # before it marks the file completed resumes from the last checkpoint to the same bits (a
    # final one would cost two fsync'd writes, a few per cent of a fig. 1 run; checkpoints
    # of older versions marked "finished" are still honoured above)
    return _result(eng, reason, wall0, stall=status == K.ST_STALL)


def _result(eng: Engine, reason: str, wall0: float, stall: bool = False) -> MdResult:
    I = eng.I
    t = eng.t_now
    X, V = eng.piston(t)
    T1, T2 = eng.temperatures()
    return MdResult(
        stop_reason=reason,
        t_final=t,
        events=int(I[K.I_EVENTS]),
        collisions=int(I[K.I_COLL]),
        tc_collisions=int(I[K.I_TC]),
        piston_collisions=int(I[K.I_PCOLL]),
        wall_collisions=int(I[K.I_WCOLL]),
        wall_seconds=time.monotonic() - wall0,
        X=float(X),
        V=float(V),
        T1=T1,
        T2=T2,
        n_samples=int(I[K.I_ISAMPLE]) + eng.extra_samples,
        n_frames=_frames(eng),
        stall=stall,
    )
