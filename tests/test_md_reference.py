"""The fast engine (md/kernel.py) against the plain reference engine (md/reference.py).

Both start from the same state; the fast engine is stepped one event at a time (an event budget
of 1 per block) and its physical events (disk-disk, disk-wall, disk-piston, piston-wall) are read
off its counters; its bookkeeping events (cell crossings, deferred crossings at ticks, zone
changes, stale events) have no counterpart in an all-pairs engine and are skipped. Over a horizon
of a few collisions per disk the two must process the same events (kind, partners, time to 1e-12
relative) and keep the same state (positions, velocities, piston, energies, counters to 1e-9).
Each of the fast engine's speed paths is forced on at small N: the look-ahead loop (normally
above kernel.LOOKAHEAD_N disks), superblocks in the queue (above queue.SUPER_N) with blocks of
two, deferred crossings (normally only where cells are >= 1.5 sigma wide) on wide cells holding
several disks each (full scans that overflow the scan buffer), and sync points (renumbering,
rebuild, a new time base) every N/2 + 3 events.

Beyond the horizon a hard-disk gas is chaotic and the two trajectories part: there the engines
must agree in the statistics (Haff cooling, pressure on a fixed piston, energy balance).

Mutation checked (by hand, in a copy of the tree, not committed): in kernel.collide_disks,
``alpha = 1.0 if elastic else P[P_ALPHA]`` changed to ``... else P[P_ALPHA] * (1.0 - 1e-6)``:
63 of the 70 step-by-step tests failed (every scene with a disk-disk collision; the 7 that
passed are the two-disk scenes, one disk per chamber, where no two disks ever meet).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from piston_cli.config import from_dict
from piston_cli.md import engine, kernel as K, queue
from piston_cli.md.reference import DISK, PISTON, PISTON_WALL, WALL_X, WALL_Y, ReferenceEngine
from piston_cli.md.sink import run_in_memory
from piston_cli.md.state import initial_state

#: speed paths forced on: look-ahead loop, superblocks (blocks of 2), deferred crossings on wide
#: cells, sync points every sync_events(N) events
PATHS = {
    "plain": dict(),
    "lookahead": dict(lookahead=True),
    "superblocks": dict(superblocks=True),
    "deferred": dict(defer=True),
    "all": dict(lookahead=True, superblocks=True, defer=True, sync=True),
}


def sync_events(N):
    """Events between sync points when they are forced (md.sync_events allows >= 1000; the
    stepper sets the engine's parameter directly): a few in the horizon, and a tick of deferred
    crossings (which a sync voids) between them."""
    return N // 2 + 3


def _scene(N, alpha, M, P2, tc, seed, alpha_p=1.0):
    """A box of N disks (both chambers, or the left one against a P2 reservoir)."""
    N2 = 0 if P2 is not None else N // 2
    N1 = N - N2
    L = max(4.0, math.sqrt(N / 0.25))  # area fraction ~0.2
    d = dict(N1=N1, N2=N2, alpha=alpha, M=M, Lx=2 * L, Ly=L, T1=1.0, T2=0.6, t_end=1e6,
             seed=seed, v0=0.0 if M == "inf" else 0.05, md={"tc": tc, "stall_events": 10**9},
             alpha_p=alpha_p)
    if P2 is not None:
        d["P2"] = P2
    return from_dict(d)


class FastStepper:
    """The fast engine stepped one queue event at a time; ``next()`` returns its next physical
    event as (time, kind, partners) in the writer's disk numbering."""

    def __init__(self, cfg, st, monkeypatch, lookahead=False, superblocks=False, defer=False, sync=False):
        if defer:  # wide cells, several disks each: crossings deferred to ticks, long scans
            monkeypatch.setattr(engine, "DEFER_MIN_WIDTH", 1.05)
            monkeypatch.setattr(engine, "DEFER_OCCUPANCY", 4.0)
        eng = engine.Engine(cfg)
        if superblocks:
            eng.hh, eng.hb, eng.bt = queue.allocate(eng.N + 1, engine._aligned_zeros, 1, queue.SUPER_SHIFT)
            eng.md = eng.arrays()
        eng.load_state(st)
        eng.Q[K.Q_LOOKAHEAD] = int(lookahead)
        if sync:
            eng.Q[K.Q_SYNC_EVENTS] = sync_events(eng.N)
        eng.rebuild()
        self.eng, self.N = eng, eng.N
        self.times = np.array([0.0, 1e300])
        self.deferred = self.syncs = 0

    def next(self):
        e = self.eng
        while True:
            I0 = e.I.copy()
            cnt0 = e.D[:, K.CNT].copy()
            vx0 = e.D[:, K.VX].copy()
            status = e.run_block(self.times, np.zeros(0), 1)
            e.I[K.I_NBUF] = 0
            assert status in (K.ST_BUDGET, K.ST_SYNC), status
            # the event's disks, read before a sync renumbers them (a call may run one event
            # and then stop at the sync point)
            dI = e.I - I0
            moved = np.flatnonzero(e.D[:, K.CNT] != cnt0)
            who = tuple(sorted(int(e.perm[k]) for k in moved))
            kind = None
            if dI[K.I_COLL]:
                kind = DISK
            elif dI[K.I_PCOLL]:
                kind = PISTON
            elif dI[K.I_WCOLL]:
                kind = WALL_X if e.D[moved[0], K.VX] != vx0[moved[0]] else WALL_Y
            elif dI[K.I_PCNT]:
                kind = PISTON_WALL
            self.deferred = int(e.I[K.I_NDEFER])
            if status == K.ST_SYNC:
                e.advance_all()
                e.rebuild()
                self.syncs += 1
            if kind is not None:
                return e.t_now, kind, who

    def state(self, t):
        pos, vel = self.eng.positions(t)
        X, V = self.eng.piston(t)
        S, I = self.eng.S, self.eng.I
        return dict(pos=pos, vel=vel, X=X, V=V, ke=S[K.S_KE1] + S[K.S_KE2], ed=S[K.S_EDISS],
                    coll=I[K.I_COLL], tc=I[K.I_TC], pcoll=I[K.I_PCOLL],
                    epd=S[K.S_EPD:K.S_EPD + 2].copy())


def _ref_next(ref):
    while True:
        t, kind, owner, partner = ref.step()
        if kind is None:
            continue
        if kind == DISK:
            return t, kind, tuple(sorted((owner, partner)))
        if kind == PISTON:
            return t, kind, (partner if owner == ref.N else owner,)
        if kind == PISTON_WALL:
            return t, kind, ()
        return t, kind, (owner,)


def _ref_state(ref, t):
    pos, vel = ref.positions(t)
    X, V = ref.piston_at(t)
    n = ref.n
    return dict(pos=pos, vel=vel, X=X, V=V, ke=ref.ke[0] + ref.ke[1], ed=ref.e_diss,
                coll=n["collisions"], tc=n["tc"], pcoll=n["piston"], epd=np.array(ref.e_piston))


def _compare(cfg, monkeypatch, path, per_disk=3.0):
    """Step both engines over per_disk collisions (with disks, walls or the piston) per disk;
    return the kinds of events they processed and the fast engine."""
    st = initial_state(cfg)
    fast = FastStepper(cfg, st, monkeypatch, **PATHS[path])
    ref = ReferenceEngine(cfg, st)
    N = cfg.N1 + cfg.N2
    kinds = set()
    n_events = contacts = 0
    while contacts < per_disk * N:
        tf, kf, wf = fast.next()
        tr, kr, wr = _ref_next(ref)
        where = f"event {n_events} ({path}, N={N}, seed={cfg.seed})"
        assert (kf, wf) == (kr, wr), f"{where}: fast {kf} {wf} at {tf}, reference {kr} {wr} at {tr}"
        assert abs(tf - tr) <= 1e-12 * max(1.0, abs(tr)), f"{where}: times {tf} {tr}"
        a, b = fast.state(tr), _ref_state(ref, tr)
        for k in a:
            assert np.allclose(a[k], b[k], rtol=1e-9, atol=1e-9), f"{where}: {k} {a[k]} {b[k]}"
        kinds.add(kf)
        n_events += 1
        contacts += len(wf)
    return kinds, fast, ref


def _cases():
    """alpha x M x speed path, with N from 2 to 60, P2 and a long TC time in turn; two seeds."""
    Ns = [2, 5, 12, 30, 60, 20, 45]
    out = []
    k = 0
    for path in PATHS:
        for alpha in (1.0, 0.9, 0.5):
            for M in (1.0, 2000.0, "inf"):
                N = Ns[k % len(Ns)]
                P2 = 0.02 if (k % 3 == 1 and M != "inf") else None
                tc = 0.3 if k % 2 else 1e-4  # 0.3: a good share of the collisions elastic
                out.append(pytest.param(N, alpha, M, P2, tc, path, 11 + k,
                                        id=f"{path}-N{N}-a{alpha}-M{M}-P2{P2}-tc{tc}"))
                k += 1
    return out


@pytest.mark.timeout(600)
@pytest.mark.parametrize("N,alpha,M,P2,tc,path,seed", _cases())
def test_same_events_and_states(N, alpha, M, P2, tc, path, seed, monkeypatch):
    """Both engines process the same physical events, at the same times, to the same state."""
    cfg = _scene(N, alpha, M, P2, tc, seed)
    kinds, fast, _ = _compare(cfg, monkeypatch, path)
    if PATHS[path].get("sync"):
        assert fast.syncs > 0
    assert DISK in kinds or N <= 5
    assert WALL_X in kinds or WALL_Y in kinds
    if tc > 0.1 and alpha < 1.0 and N >= 20:
        assert fast.eng.I[K.I_TC] > 0  # the TC model acted
    if PATHS[path].get("defer") and N >= 30:  # (smaller boxes have a cell or two)
        assert fast.deferred > 0  # the forced path ran


@pytest.mark.timeout(600)
@pytest.mark.parametrize("seed", range(20))
def test_many_seeds_with_every_path_on(seed, monkeypatch):
    """Every speed path at once, a moving piston between two inelastic gases, the TC model."""
    cfg = _scene(40, 0.8, 20.0, None, 0.3, 100 + seed)
    kinds, fast, _ = _compare(cfg, monkeypatch, "all")
    assert {DISK, PISTON} <= kinds and fast.deferred > 0 and fast.syncs > 0
    assert fast.eng.I[K.I_TC] > 0  # the TC model acted


@pytest.mark.timeout(600)
@pytest.mark.parametrize("path", list(PATHS))
def test_piston_reaching_a_wall(path, monkeypatch):
    """A free piston (no right gas, no reservoir) driven to the right wall and back."""
    cfg = from_dict(dict(N1=6, N2=0, alpha=0.7, M=3.0, Lx=12.0, Ly=6.0, T1=1.0, T2=1.0, x0=8.0,
                         v0=1.5, t_end=1e6, seed=3, md={"tc": 0.3, "stall_events": 10**9}))
    kinds, _, _ = _compare(cfg, monkeypatch, path, per_disk=6.0)
    assert {PISTON, PISTON_WALL, DISK} <= kinds


def _inelastic_piston_cases():
    """alpha_p one value for both faces or two, finite M and a fixed piston, the plain loop and
    every speed path at once, the TC model short and long (tc = 0.3: some piston collisions
    elastic by it)."""
    out = []
    k = 0
    for alpha_p in (0.9, 0.5, (1.0, 0.8), (0.5, 0.9)):
        for M in (20.0, "inf"):
            for path in ("plain", "all"):
                tc = 0.3 if k % 2 else 1e-4
                out.append(pytest.param(alpha_p, M, path, tc, 300 + k,
                                        id=f"{path}-ap{alpha_p}-M{M}-tc{tc}"))
                k += 1
    return out


@pytest.mark.timeout(600)
@pytest.mark.parametrize("alpha_p,M,path,tc,seed", _inelastic_piston_cases())
def test_inelastic_piston_same_events_and_states(alpha_p, M, path, tc, seed, monkeypatch):
    """An inelastic piston (alpha_p < 1 on one face or both): both engines process the same
    events to the same state, the energy dissipated on each face included (state key epd)."""
    ap = alpha_p if isinstance(alpha_p, tuple) else (alpha_p, alpha_p)
    cfg = _scene(30, 0.9, M, None, tc, seed, alpha_p=list(ap))
    # a narrow box: many disk-piston collisions within the horizon
    cfg = cfg.replace(Lx=16.0, Ly=8.0, x0=8.0)
    kinds, fast, ref = _compare(cfg, monkeypatch, path, per_disk=4.0)
    assert PISTON in kinds
    for s in (0, 1):  # each inelastic face dissipated, an elastic one did not
        assert (ref.e_piston[s] > 0.0) == (ap[s] < 1.0), (s, ref.e_piston)


def _run(data, engine_name):
    cfg = from_dict({**data, "md": {**data.get("md", {}), "engine": engine_name}})
    return run_in_memory(cfg)


def _agree(a, b):
    """Ensemble means (axis 0: seeds) of two engines agree within 4 combined standard errors."""
    err = np.sqrt(a.var(axis=0, ddof=1) / len(a) + b.var(axis=0, ddof=1) / len(b))
    return np.all(np.abs(a.mean(axis=0) - b.mean(axis=0)) <= 4 * err + 1e-12)


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_statistics_agree_beyond_the_chaotic_horizon():
    """Far beyond the horizon (tens of collisions per disk), over ensembles of seeds: Haff
    cooling T(t) and the pressure on a fixed piston; the piston's mean position against a P2
    reservoir (independent ensembles of 12 runs each). Each engine keeps its own energy balance to round-off: kinetic + dissipated
    (fixed piston), kinetic + piston + dissipated + F2 X (reservoir; engine.py)."""
    haff = dict(N1=30, N2=30, alpha=0.8, M="inf", Lx=24.0, Ly=12.0, T1=1.0, T2=1.0, t_end=40.0,
                record={"dt": 4.0})
    reservoir = dict(N1=40, N2=0, P2=0.05, alpha=0.9, M=20.0, Lx=30.0, Ly=10.0, T1=1.0, T2=1.0,
                     x0=20.0, t_end=60.0, record={"dt": 6.0}, md={"tc": 0.0})
    out = {}
    # independent ensembles (seeds apart): with the same seeds the runs stay correlated long
    # after their trajectories part, and the comparison would test less
    for name, seeds in (("fast", range(12)), ("reference", range(100, 112))):
        rows = {"logT": [], "force": [], "X": []}
        for seed in seeds:
            res, w = _run({**haff, "seed": seed}, name)
            assert res.stop_reason == "t_end"
            e = w["energy/kinetic"] + w["energy/dissipated"]
            assert np.allclose(e, e[0], rtol=1e-10)
            rows["logT"].append(np.log(0.5 * (w["left/temperature"] + w["right/temperature"])))
            rows["force"].append(w["left/force"][1:])
            res, w = _run({**reservoir, "seed": seed}, name)
            X = w["piston/position"]
            e = w["energy/kinetic"] + w["energy/piston"] + w["energy/dissipated"] + 0.05 * 10.0 * X
            assert np.allclose(e, e[0], rtol=1e-10)
            rows["X"].append(X[1:])
        out[name] = {k: np.array(v) for k, v in rows.items()}
    for k in ("logT", "force", "X"):
        assert _agree(out["fast"][k], out["reference"][k]), k
    # the gas did cool (Haff: T fell by more than a factor of 3) and the piston moved
    assert out["reference"]["logT"][:, -1].mean() < math.log(1 / 3)
    assert abs(out["reference"]["X"][:, -1].mean() - 20.0) > 1.0


@pytest.mark.timeout(600)
def test_reference_run_writes_the_same_file(tmp_path):
    """granpiston run with md.engine = "reference": the same H5MD layout as the fast engine's
    file, the same samples to round-off over a short run (within the horizon), the same stop."""
    import h5py

    from piston_cli.runner import run

    data = dict(N1=10, N2=8, alpha=0.9, M=50.0, Lx=12.0, Ly=6.0, T1=1.0, T2=0.5, t_end=1.0,
                seed=5, record={"dt": 0.25, "snapshots": [0.5], "snapshot_velocities": True},
                stop={"wall_distance": 0.5})
    files = {}
    for name in ("fast", "reference"):
        out = tmp_path / f"{name}.h5"
        summary = run(from_dict({**data, "md": {"engine": name}}), out, quiet=True)
        assert summary.status == "completed" and summary.stop_reason == "t_end"
        files[name] = out
    with h5py.File(files["fast"]) as f, h5py.File(files["reference"]) as g:
        names = []
        f.visit(names.append)
        g_names = []
        g.visit(g_names.append)
        assert names == g_names
        for k in names:
            if isinstance(f[k], h5py.Dataset):
                assert f[k].shape == g[k].shape and f[k].dtype == g[k].dtype, k
                if k.endswith("/value") and "events" not in k and f[k].dtype.kind == "f":
                    np.testing.assert_allclose(f[k][()], g[k][()], rtol=1e-9, atol=1e-9, err_msg=k)
        fp, gp = f["parameters"].attrs, g["parameters"].attrs
        assert set(fp) == set(gp)
        assert (fp["md_engine"], gp["md_engine"]) == ("fast", "reference")
        for k in ("md_collisions", "md_piston_collisions", "md_wall_collisions", "md_stop_reason"):
            assert fp[k] == gp[k], k


@pytest.mark.timeout(600)
@pytest.mark.parametrize("stop,extra", [
    ({"max_events": 150}, {}),
    ({"temperature_ratio": 0.7}, {"alpha": 0.5, "T2": 0.9}),
    ({"wall_distance": 5.0}, {"v0": -1.0, "M": 5.0, "T1": 0.2, "T2": 2.0}),
])
def test_stop_conditions(stop, extra):
    """The stops of cfg.stop end both engines for the same reason, with the stop's condition
    met in the final sample (max_events: each after exactly that many of its own events)."""
    data = {**dict(N1=12, N2=12, alpha=0.9, M=50.0, Lx=16.0, Ly=6.0, T1=1.0, T2=1.0, t_end=200.0,
                   seed=9, record={"dt": 0.5}, stop=stop), **extra}
    for name in ("fast", "reference"):
        res, w = _run(data, name)
        X, T1, T2 = w["piston/position"][-1], w["left/temperature"][-1], w["right/temperature"][-1]
        key = next(iter(stop))
        assert res.stop_reason == key, name
        if key == "max_events":
            assert res.events == w["events"][-1] == 150
        elif key == "temperature_ratio":
            assert min(T1, T2) < 0.7 * max(T1, T2)
        else:
            assert min(X, 16.0 - X) < 5.0
        assert res.t_final == w.time[-1] < 200.0
