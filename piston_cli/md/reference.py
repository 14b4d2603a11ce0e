"""The reference MD engine: plain, slow and obviously correct (``md.engine = "reference"``).

The textbook event-driven algorithm for the same system as the fast engine (kernel.py), kept
beside it to check it (tests/test_md_reference.py) and to check a surprising result on a small
scene. What it shares with the fast engine is only the physics: the collision rules and contact
times of ``rules.py``, the initial state (state.py), the observables and the output.

* One event per particle (disks 0..N-1; N is the moving piston), predicted against every other
  particle (all pairs: O(N) per prediction), kept in a binary heap (heapq). A prediction
  replaces the particle's event: older heap entries are superseded (skipped when popped). An
  event with a partner stores the partner's collision counter; if the counter changed by the
  time the event comes, the event is stale and its particle is re-predicted.
* Disks move on straight lines and are advanced lazily (position at a local time); the moving
  piston moves on a parabola under the reservoir force F2 = P2 Ly (acceleration -F2/M) and owns
  the earliest of its contacts with the disks and with the box walls. A fixed piston (M = inf) is
  a wall in the disks' predictions.
* TC model (Luding & McNamara 1998): a disk-disk collision within ``md.tc`` of either disk's
  last collision (with a disk, a wall or the piston) is elastic; so is a disk-piston collision
  within ``md.tc`` of the disk's last collision (an inelastic face, ``alpha_p`` < 1: the
  elastic rule then, as for a face with alpha_p = 1; rules.disk_piston_inelastic).
* Stops, samples and snapshots follow engine.py's rules; ``events`` counts this engine's own
  events (collisions, contacts and stale events), so it is not the fast engine's count.

Units: lengths in sigma, masses in m, k_B = 1.
"""

from __future__ import annotations

import heapq
import math
import time
from pathlib import Path

import numpy as np

from piston_cli import config as _config
from piston_cli.errors import ConfigError
from piston_cli.md import limits, profiles, rules
from piston_cli.md.checkpoint import read_checkpoint, write_checkpoint
from piston_cli.md.state import MdState, initial_state
from piston_cli.result import RunResult

INF = math.inf
# the rules' pure-Python bodies (the jitted dispatchers cost ~10 us a call from Python): the
# same operations, so the same results
_pair_time = rules.pair_time_below.py_func
_gap_time = rules.gap_time.py_func
_disk_disk = rules.disk_disk.py_func
_disk_disk_loss = rules.disk_disk_loss.py_func
_disk_piston = rules.disk_piston.py_func
_disk_piston_inelastic = rules.disk_piston_inelastic.py_func
_wall = rules.wall.py_func
#: the temperature-ratio stop is checked at every sample and every this many events (engine.py)
TRATIO_CHECK_EVENTS = 1024
#: event kinds (the physical ones; a stale event is re-predicted and has no kind)
DISK, WALL_X, WALL_Y, PISTON, PISTON_WALL = "disk", "wall_x", "wall_y", "piston", "piston_wall"


class ReferenceEngine:
    """Disks, piston, events and counters of one run; :meth:`step` processes the next event."""

    def __init__(self, cfg, st: MdState, stall_rel: float = 0.0, stall_dt: float = 0.0):
        self.cfg = cfg
        self.N = st.N
        self.sigma, self.m, self.M, self.alpha = cfg.sigma, cfg.m, cfg.M, cfg.alpha
        self.fixed = cfg.fixed_piston
        self.acc = 0.0 if self.fixed else -(cfg.F2 or 0.0) / cfg.M
        self.t = st.t  # time of the last event
        self.x, self.y, self.vx, self.vy = (a.astype(float).copy() for a in (st.x, st.y, st.vx, st.vy))
        self.tl = np.full(self.N, st.t)  # local time of each disk's stored position
        self.side = st.side.astype(np.int64).copy()
        self.t_last = st.t_last.astype(float).copy()
        self.count = np.zeros(self.N + 1, np.int64)  # collision counters (N: the piston)
        self.X, self.V, self.tp = st.X, st.V, st.t  # piston at time tp
        ke = 0.5 * self.m * (self.vx**2 + self.vy**2)
        self.ke = [float(np.sum(ke[self.side == s])) for s in (0, 1)]
        self.e_diss = 0.0
        self.e_piston = [0.0, 0.0]  # of e_diss, the energy dissipated on each face of the piston
        self.impulse = [0.0, 0.0]  # impulse given to the piston since the last sample, +x
        self.n = dict(events=0, collisions=0, tc=0, piston=0, wall=0, stale=0, rescans=0)
        self.heap: list = []
        self.event: list = [None] * (self.N + 1)  # owner -> (time, kind, partner, partner count)
        self.seq = 0
        for i in range(self.N):
            self.predict_disk(i, self.t)
        self.predict_piston(self.t)

    # ---- motion
    def advance(self, i, t):
        dt = t - self.tl[i]
        self.x[i] += self.vx[i] * dt
        self.y[i] += self.vy[i] * dt
        self.tl[i] = t

    def piston_at(self, t):
        tau = t - self.tp
        return self.X + self.V * tau + 0.5 * self.acc * tau * tau, self.V + self.acc * tau

    def advance_piston(self, t):
        self.X, self.V = self.piston_at(t)
        self.tp = t

    def kinetic(self, i):
        return 0.5 * self.m * (self.vx[i] ** 2 + self.vy[i] ** 2)

    # ---- predictions
    def schedule(self, owner, t, kind, partner=-1):
        """Make (t, kind, partner) owner's event, superseding its previous one."""
        self.seq += 1
        pc = int(self.count[partner]) if partner >= 0 else 0
        self.event[owner] = (t, kind, partner, pc, self.seq)
        if t < INF:
            heapq.heappush(self.heap, (t, self.seq, owner))

    def predict_disk(self, i, t):
        """The next event of disk i (at time t, advanced there): another disk, a wall or the
        fixed piston; the moving piston's contacts are the piston's own event."""
        x, y, u, w, s = self.x[i], self.y[i], self.vx[i], self.vy[i], self.side[i]
        sigma2 = self.sigma * self.sigma
        best, partner = INF, -1
        with np.errstate(invalid="ignore"):  # pair_time's 0 * inf = nan is meant (rules.py)
            for j in range(self.N):
                if j == i or self.side[j] != s:
                    continue
                dtj = t - self.tl[j]
                dx = x - (self.x[j] + self.vx[j] * dtj)
                dy = y - (self.y[j] + self.vy[j] * dtj)
                tt = _pair_time(dx, dy, u - self.vx[j], w - self.vy[j], sigma2, INF)
                if tt < best:
                    best, partner = tt, j
        bt = t + best
        tbest = bt - t
        kind = DISK if partner >= 0 else None
        h, Lx, Ly = 0.5 * self.sigma, self.cfg.Lx, self.cfg.Ly
        xlo = h if s == 0 else (self.X + h if self.fixed else -INF)
        xhi = (self.X - h if self.fixed else INF) if s == 0 else Lx - h
        if u != 0.0:
            tt = ((xhi if u > 0.0 else xlo) - x) / u
            if tt < tbest:
                tbest = max(tt, 0.0)
                kind = (PISTON if s == 0 else WALL_X) if u > 0.0 else (WALL_X if s == 0 else PISTON)
        if w != 0.0:
            tt = ((Ly - h if w > 0.0 else h) - y) / w
            if tt < tbest:
                tbest = max(tt, 0.0)
                kind = WALL_Y
        if kind == DISK:
            self.schedule(i, bt, DISK, partner)
        else:
            self.schedule(i, t + tbest if kind is not None else INF, kind)

    def contact_time(self, i, t, X, V):
        """Time from t until disk i touches the moving piston (at X, V at time t)."""
        xi = self.x[i] + self.vx[i] * (t - self.tl[i])
        sg = 1.0 if self.side[i] == 0 else -1.0
        return _gap_time(sg * (X - xi) - 0.5 * self.sigma, sg * (V - self.vx[i]), sg * self.acc)

    def predict_piston(self, t):
        """The moving piston's next event: a box wall or its first contact with any disk."""
        if self.fixed:
            return
        self.n["rescans"] += 1
        X, V = self.piston_at(t)
        best, kind, partner = INF, None, -1
        for tt in (_gap_time(X, V, self.acc), _gap_time(self.cfg.Lx - X, -V, -self.acc)):
            if tt < best:
                best, kind = tt, PISTON_WALL
        for i in range(self.N):
            tt = self.contact_time(i, t, X, V)
            if tt < best:
                best, kind, partner = tt, PISTON, i
        self.schedule(self.N, t + best, kind, partner)

    def piston_check(self, i, t):
        """Disk i changed at time t: it becomes the piston's event if it touches it first."""
        if self.fixed:
            return
        X, V = self.piston_at(t)
        tt = t + self.contact_time(i, t, X, V)
        if tt < self.event[self.N][0]:
            self.schedule(self.N, tt, PISTON, i)

    # ---- events: each changes velocities and counters; step() re-predicts
    def collide_disks(self, i, j, t):
        dx, dy = self.x[i] - self.x[j], self.y[i] - self.y[j]
        r = math.sqrt(dx * dx + dy * dy)
        tc = self.cfg.md.tc
        elastic = (t - self.t_last[i] < tc) or (t - self.t_last[j] < tc)
        alpha = 1.0 if elastic else self.alpha
        ei, ej = self.kinetic(i), self.kinetic(j)
        self.vx[i], self.vy[i], self.vx[j], self.vy[j], gn = _disk_disk(
            self.vx[i], self.vy[i], self.vx[j], self.vy[j], dx / r, dy / r, alpha)
        self.ke[self.side[i]] += self.kinetic(i) - ei
        self.ke[self.side[j]] += self.kinetic(j) - ej
        if elastic:
            self.n["tc"] += 1 if self.alpha < 1.0 else 0
        else:
            self.e_diss += _disk_disk_loss(gn, alpha, self.m)
        self.n["collisions"] += 1
        self.bump(i, t)
        self.bump(j, t)

    def hit_wall(self, i, kind, t):
        if kind == WALL_X:
            self.vx[i] = _wall(self.vx[i])
        else:
            self.vy[i] = _wall(self.vy[i])
        self.n["wall"] += 1
        self.bump(i, t)

    def hit_piston(self, i, t):
        """Disk i meets the piston (fixed: V = 0, M = inf) at time t; the piston is at t."""
        u, e0, s = self.vx[i], self.kinetic(i), self.side[i]
        V = 0.0 if self.fixed else self.V
        ap = self.cfg.alpha_p[s]
        if ap == 1.0 or t - self.t_last[i] < self.cfg.md.tc:
            self.vx[i], V2 = _disk_piston(u, V, self.m, self.M)
        else:
            self.vx[i], V2, loss = _disk_piston_inelastic(u, V, self.m, self.M, ap)
            self.e_diss += loss
            self.e_piston[s] += loss
        if not self.fixed:
            self.V = V2
            self.count[self.N] += 1
        self.ke[self.side[i]] += self.kinetic(i) - e0
        self.impulse[self.side[i]] += self.m * (u - self.vx[i])
        self.n["piston"] += 1
        self.bump(i, t)

    def piston_wall(self):
        self.V = -self.V
        self.X = min(max(self.X, 0.0), self.cfg.Lx)  # inside the box against round-off
        self.count[self.N] += 1

    def bump(self, i, t):
        self.count[i] += 1
        self.t_last[i] = t

    # ---- the loop
    def next_time(self):
        """Time of the next event (superseded heap entries dropped)."""
        while self.heap:
            t, seq, owner = self.heap[0]
            if self.event[owner][4] == seq:
                return t
            heapq.heappop(self.heap)
        return INF

    def step(self):
        """Process the next event; return (time, kind, owner, partner), kind None if stale."""
        self.next_time()  # drops superseded entries
        t, _, owner = heapq.heappop(self.heap)
        _, kind, partner, pc, _ = self.event[owner]
        t = float(t)
        self.t = t
        self.n["events"] += 1
        stale = bool(partner >= 0 and self.count[partner] != pc)
        self.n["stale"] += int(stale)
        if owner == self.N:  # the moving piston
            if not stale:
                self.advance_piston(t)
                if kind == PISTON:
                    self.advance(partner, t)
                    self.hit_piston(partner, t)
                    self.predict_disk(partner, t)
                else:
                    self.piston_wall()
            self.predict_piston(t)
            return (t, None if stale else kind, owner, partner)
        self.advance(owner, t)
        changed = [owner]
        if stale:
            kind = None
        elif kind == DISK:
            self.advance(partner, t)
            self.collide_disks(owner, partner, t)
            changed.append(partner)
        elif kind == PISTON:
            self.hit_piston(owner, t)
        else:
            self.hit_wall(owner, kind, t)
        for i in changed:
            self.predict_disk(i, t)
        for i in changed:
            self.piston_check(i, t)
        return (t, kind, owner, partner)

    def positions(self, t):
        dt = t - self.tl
        return np.stack([self.x + self.vx * dt, self.y + self.vy * dt], 1), np.stack([self.vx, self.vy], 1)

    def temperatures(self):
        N1, N2 = self.cfg.N1, self.cfg.N2
        return float(self.ke[0] / N1 if N1 else 0.0), float(self.ke[1] / N2 if N2 else 0.0)

    def stop_check(self, t):
        """The wall-distance and temperature-ratio stops (cfg.stop) on the state at t."""
        stop = self.cfg.stop
        if stop.wall_distance is not None:
            X = self.piston_at(t)[0]
            if X < stop.wall_distance or self.cfg.Lx - X < stop.wall_distance:
                return "wall_distance"
        if stop.temperature_ratio is not None and self.cfg.N1 > 0 and self.cfg.N2 > 0:
            t1, t2 = self.temperatures()
            if max(t1, t2) > 0.0 and min(t1, t2) < stop.temperature_ratio * max(t1, t2):
                return "temperature_ratio"
        return None


class _Recorder:
    """The observables at the sample times (kernel.record_sample's definitions)."""

    def __init__(self, eng: ReferenceEngine):
        self.eng = eng
        self.t_prev = None
        self.rows: list = []

    def sample(self, t):
        e = self.eng
        X, V = e.piston_at(t)
        T1, T2 = e.temperatures()
        dt = t - self.t_prev if self.t_prev is not None else 0.0
        f1, f2 = (e.impulse[0] / dt, -e.impulse[1] / dt) if dt > 0.0 else (0.0, 0.0)
        self.rows.append((t, {
            "piston/position": X, "piston/velocity": V,
            "left/temperature": T1, "right/temperature": T2,
            "left/force": f1, "right/force": f2 + (e.cfg.F2 or 0.0),
            "energy/kinetic": e.ke[0] + e.ke[1],
            "energy/piston": 0.0 if e.fixed else 0.5 * e.M * V * V,
            "energy/dissipated": e.e_diss,
            "events": e.n["events"], "collisions": e.n["collisions"], "tc_collisions": e.n["tc"]}))
        if e.cfg.record.profiles:  # the state is exact at t (no event since the last one)
            pos, vel = e.positions(t)
            self.rows[-1][1].update(profiles.bin_state(pos[:, 0], vel[:, 0], vel[:, 1], e.side, X,
                                                       e.cfg, e.cfg.record.profiles))
        e.impulse = [0.0, 0.0]
        self.t_prev = t

    def drain(self, writer):
        if self.rows:
            names = self.rows[0][1].keys()
            writer.append(np.array([r[0] for r in self.rows]),
                          {k: np.array([r[1][k] for r in self.rows]) for k in names})
            self.rows = []


def run_reference(cfg, times, writer, control, checkpoint_path: Path, resume: bool = False,
                  prepared: MdState | None = None):
    """engine.run_md for ``md.engine = "reference"``: the same samples, snapshots, stops and
    attributes. Its checkpoint holds only the configuration: a resumed run starts over (it is
    deterministic, so it writes the same file)."""
    wall0 = time.monotonic()
    header = {"config": _config.to_toml(cfg), "finished": False, "stop_reason": ""}
    if resume:
        if read_checkpoint(Path(checkpoint_path))[1].get("config") != header["config"]:
            raise ConfigError(f"{checkpoint_path}: checkpoint belongs to a different configuration")
        writer.truncate(0, 0)
        prepared = None
    write_checkpoint(Path(checkpoint_path), {}, header, durable=False)
    eng = ReferenceEngine(cfg, prepared if prepared is not None else initial_state(cfg))
    rec = _Recorder(eng)
    times = np.asarray(times, float)
    snaps = np.asarray(cfg.record.snapshots, float)
    k_sample = k_snap = 0
    stall_n0, stall_t0, stall_dt = 0, eng.t, limits.stall_window(cfg)
    reason, t_stop, last_report = None, eng.t, 0.0
    while reason is None:
        te = eng.next_time()
        if k_snap < len(snaps) and snaps[k_snap] <= te and (
                k_sample >= len(times) or snaps[k_snap] <= times[k_sample]):
            pos, vel = eng.positions(snaps[k_snap])
            rec.drain(writer)
            writer.append_snapshot(float(snaps[k_snap]), pos, vel if cfg.record.snapshot_velocities else None)
            k_snap += 1
            continue
        if k_sample < len(times) and times[k_sample] <= te:
            rec.sample(float(times[k_sample]))
            t_stop = float(times[k_sample])
            k_sample += 1
            reason = "t_end" if k_sample >= len(times) else eng.stop_check(t_stop)
            continue
        if k_sample >= len(times):
            reason = "t_end"
            break
        if cfg.stop.max_events is not None and eng.n["events"] >= cfg.stop.max_events:
            reason, t_stop = "max_events", eng.t
            break
        t, kind, owner, _ = eng.step()
        t_stop = t
        if owner == eng.N and cfg.stop.wall_distance is not None:
            reason = eng.stop_check(t)
        if reason is None and cfg.stop.temperature_ratio is not None and (
                eng.n["events"] % TRATIO_CHECK_EVENTS == 0):
            reason = eng.stop_check(t)
        if reason is None and eng.n["events"] - stall_n0 >= cfg.md.stall_events:
            if t - stall_t0 <= max(limits.STALL_REL * max(1.0, abs(t)), stall_dt):
                reason = "stall"
            stall_n0, stall_t0 = eng.n["events"], t
        now = time.monotonic()
        if now - last_report >= limits.REPORT_SECONDS:
            rec.drain(writer)
            control.report(t, events=eng.n["events"], collisions=eng.n["collisions"])
            last_report = now
            if control.stop_requested:
                rec.drain(writer)
                writer.flush()
                return _result(eng, "interrupted", wall0, k_sample, k_snap, writer)
    extra = 0
    if reason != "t_end" and rec.t_prev is not None:
        t_stop = max(t_stop, rec.t_prev)  # a sample after the last event: the state is exact
    if reason != "t_end" and (rec.t_prev is None or t_stop > rec.t_prev):
        rec.sample(t_stop)  # one last sample at the stop time
        extra = 1
    eng.t = max(eng.t, t_stop)
    if reason == "stall":
        writer.set_attrs(stall=True, stall_time=t_stop, stall_events=int(cfg.md.stall_events),
                         stall_note="event rate exploded (inelastic collapse or jam)")
    rec.drain(writer)
    return _result(eng, reason, wall0, k_sample + extra, k_snap, writer)


def _result(eng, reason, wall0, n_samples, n_frames, writer):

    n = eng.n
    writer.set_attrs(
        md_engine="reference", md_events=n["events"], md_collisions=n["collisions"],
        md_tc_collisions=n["tc"], md_piston_collisions=n["piston"], md_wall_collisions=n["wall"],
        md_cell_crossings=0, md_deferred_crossings=0, md_stale_events=n["stale"],
        md_piston_rescans=n["rescans"], md_t=eng.t, md_stop_reason=reason,
        md_cells=np.ones((2, 2), np.int64),  # all pairs: one cell per chamber
        md_piston_dissipated=np.array(eng.e_piston))
    writer.flush()
    X, V = eng.piston_at(eng.t)
    T1, T2 = eng.temperatures()
    return RunResult(stop_reason=reason, t_final=eng.t, events=n["events"],
                    collisions=n["collisions"], tc_collisions=n["tc"],
                    piston_collisions=n["piston"], wall_collisions=n["wall"],
                    wall_seconds=time.monotonic() - wall0, X=float(X), V=float(V), T1=T1, T2=T2,
                    n_samples=n_samples, n_frames=n_frames, stall=reason == "stall")
