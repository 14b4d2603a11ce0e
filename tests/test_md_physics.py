"""Physics invariants of the MD engine (docs/theory.md P1-P4): energy, overlaps, sides, statistics.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from piston_cli.config import from_dict
from piston_cli.errors import ConfigError
from piston_cli.md.invariants import energy_drift, max_overlap, side_violation
from piston_cli.md.sink import run_in_memory
from piston_cli.md.state import initial_state


def cfg_of(**kw):
    base = dict(N1=40, N2=40, alpha=0.9, M=20.0, Lx=30.0, Ly=15.0, T1=1.0, T2=1.0, t_end=50.0)
    base.update(kw)
    return from_dict(base)


def with_snapshots(kw, n=25, velocities=False):
    """Snapshots on the sample grid, so the piston position there is known exactly."""
    t_end = kw["t_end"]
    dt = t_end / (2 * n)
    return {**kw, "record": {"dt": dt, "snapshots": [2 * k * dt for k in range(n + 1)],
                             "snapshot_velocities": velocities}}


def check_frames(cfg, w, tol=1e-9):
    """Every snapshot: no overlaps, every disk on its side and in the box, piston in the box."""
    side = np.concatenate([np.zeros(cfg.N1, np.int64), np.ones(cfg.N2, np.int64)])
    t = w.time
    X = w["piston/position"]
    assert np.all((X >= 0) & (X <= cfg.Lx))
    for time, pos, _ in w.frames:
        k = int(np.searchsorted(t, time))
        assert t[k] == time
        assert max_overlap(pos, side, cfg.sigma) <= tol * cfg.sigma, f"overlap at t={time}"
        assert side_violation(pos, side, X[k], cfg.Lx, cfg.Ly, cfg.sigma) <= tol, f"side at t={time}"


# ------------------------------------------------------------------------------ initial state
def test_initial_energy_exact_and_momentum_removed():
    cfg = cfg_of(N1=300, N2=120, T1=2.5, T2=0.3, Lx=60.0, Ly=30.0)
    st = initial_state(cfg)
    for sl, N, T in ((slice(0, 300), 300, 2.5), (slice(300, 420), 120, 0.3)):
        ke = 0.5 * cfg.m * np.sum(st.vx[sl] ** 2 + st.vy[sl] ** 2)
        assert ke == pytest.approx(N * T, rel=1e-14)
        assert abs(st.vx[sl].sum()) < 1e-10 and abs(st.vy[sl].sum()) < 1e-10
    assert st.X == cfg.x0 and st.V == 0.0


def test_initial_state_reproducible_from_seed():
    a, b, c = initial_state(cfg_of(seed=7)), initial_state(cfg_of(seed=7)), initial_state(cfg_of(seed=8))
    for name in ("x", "y", "vx", "vy"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
        assert not np.array_equal(getattr(a, name), getattr(c, name))


@pytest.mark.parametrize("N1,N2,Lx,Ly", [(100, 100, 100.0, 50.0), (190, 3, 40.0, 10.0),
                                          (955, 955, 80.0, 40.0), (2, 1, 5.0, 2.0)])
def test_initial_placement_no_overlap_inside(N1, N2, Lx, Ly):
    # (955, 955) in 40 x 40 chambers is area fraction 0.75, the guaranteed maximum
    cfg = cfg_of(N1=N1, N2=N2, Lx=Lx, Ly=Ly)
    st = initial_state(cfg)
    pos = np.stack([st.x, st.y], axis=1)
    assert max_overlap(pos, st.side, cfg.sigma) == 0.0
    assert side_violation(pos, st.side, st.X, cfg.Lx, cfg.Ly, cfg.sigma) <= 0.0


@given(st.floats(1.5, 40.0), st.floats(1.5, 40.0), st.floats(0.0, 0.75), st.integers(0, 10**6))
@settings(max_examples=150, deadline=None)
def test_placement_property(L, Ly, eta, seed):
    N = int(eta * L * Ly / (math.pi / 4))
    if N == 0:
        return
    try:
        cfg = cfg_of(N1=N, N2=0, Lx=2 * L, Ly=Ly, x0=L, M="inf", seed=seed)
    except ConfigError:
        return
    try:
        st_ = initial_state(cfg)
    except ConfigError as exc:
        # a chamber a few sigma wide can be genuinely too small at 0.75 (the centres' region is
        # (L - sigma) x (Ly - sigma)); the message says which chamber
        assert "N1" in str(exc)
        assert min(L, Ly) <= 5.0
        return
    pos = np.stack([st_.x, st_.y], axis=1)
    assert max_overlap(pos, st_.side, 1.0) <= 1e-9
    assert side_violation(pos, st_.side, st_.X, cfg.Lx, cfg.Ly, 1.0) <= 1e-12


def test_placement_impossible_is_config_error():
    # allowed by the area-fraction check (0.74) but no 16 disks fit in a 0.7-high strip of centres
    cfg = cfg_of(N1=16, N2=0, Lx=20.0, Ly=1.7, x0=10.0, M="inf")
    with pytest.raises(ConfigError, match="N1 = 16"):
        initial_state(cfg)


# ------------------------------------------------------------------------------ energy
@pytest.mark.parametrize("alpha", [1.0, 0.95, 0.7, 0.3])
@pytest.mark.parametrize("M", [1.0, 50.0, "inf"])
def test_energy_balance(alpha, M):
    cfg = cfg_of(alpha=alpha, M=M, t_end=100.0)
    res, w = run_in_memory(cfg)
    assert res.stop_reason == "t_end" and res.collisions > 300
    assert energy_drift(cfg, w) < 1e-10
    if alpha == 1.0:
        assert w["energy/dissipated"][-1] == 0.0


@pytest.mark.parametrize("alpha_p", [1.0, 0.9, 0.5, (1.0, 0.8)])
@pytest.mark.parametrize("M", [20.0, "inf"])
@pytest.mark.parametrize("alpha", [1.0, 0.9])
def test_energy_balance_inelastic_piston(alpha_p, M, alpha):
    """An inelastic piston: kinetic + piston + dissipated stays at its initial value to 1e-10,
    the piston's share of the dissipated energy is recorded per face (md_piston_dissipated: all
    of it for elastic gases, none on an elastic face)."""
    ap = alpha_p if isinstance(alpha_p, tuple) else (alpha_p, alpha_p)
    cfg = cfg_of(alpha=alpha, M=M, t_end=100.0, alpha_p=list(ap))
    res, w = run_in_memory(cfg)
    assert res.stop_reason == "t_end" and res.piston_collisions > 100
    assert energy_drift(cfg, w) < 1e-10
    face = w.attrs["md_piston_dissipated"]
    for s in (0, 1):
        assert (face[s] > 0.0) == (ap[s] < 1.0)
    if alpha == 1.0:
        assert w["energy/dissipated"][-1] == pytest.approx(face.sum(), rel=1e-12, abs=0.0)
    else:
        assert w["energy/dissipated"][-1] > face.sum()


def test_energy_balance_inelastic_piston_reservoir():
    """An inelastic piston under a P2 reservoir: kinetic + piston + dissipated + F2 X kept."""
    cfg = from_dict(dict(N1=60, N2=0, alpha=0.95, M=30.0, Lx=40.0, Ly=15.0, T1=1.0, T2=1.0,
                         P2=0.05, t_end=200.0, alpha_p=0.7))
    res, w = run_in_memory(cfg)
    assert res.piston_collisions > 100
    assert energy_drift(cfg, w) < 1e-10
    assert w.attrs["md_piston_dissipated"][0] > 0.0


def test_energy_balance_pressure_reservoir():
    cfg = from_dict(dict(N1=60, N2=0, alpha=0.9, M=30.0, Lx=40.0, Ly=15.0, T1=1.0, T2=1.0,
                         P2=0.05, t_end=200.0))
    res, w = run_in_memory(cfg)
    assert res.collisions > 1000 and res.piston_collisions > 100
    assert energy_drift(cfg, w) < 1e-10
    assert np.all(w["right/force"] == pytest.approx(cfg.F2))


def test_elastic_energy_conserved_over_a_million_collisions():
    cfg = from_dict(dict(N1=100, N2=100, alpha=1.0, M=5.0, Lx=24.0, Ly=12.0, T1=1.0, T2=1.0,
                         t_end=1100.0, record={"dt": 10.0}))
    res, w = run_in_memory(cfg)
    assert res.collisions >= 1_000_000
    assert energy_drift(cfg, w) < 1e-10


# ------------------------------------------------------------------------------ geometry
@pytest.mark.parametrize("kw", [
    dict(alpha=0.9, M=20.0),
    dict(alpha=1.0, M=1.0),
    dict(alpha=0.5, M="inf"),
    dict(N1=150, N2=150, alpha=0.8, M=3.0),  # dense: area fraction 0.52
    dict(N1=50, N2=0, alpha=0.9, M=10.0, P2=0.2, Lx=40.0),
    dict(N1=0, N2=60, alpha=0.95, M=2.0),
])
def test_no_overlap_own_side_piston_in_box(kw):
    base = dict(N1=40, N2=40, Lx=30.0, Ly=15.0, T1=1.0, T2=1.0, t_end=100.0)
    cfg = from_dict(with_snapshots({**base, **kw}))
    res, w = run_in_memory(cfg)
    assert res.stop_reason == "t_end"
    assert len(w.frames) == 26
    check_frames(cfg, w)


def test_snapshot_is_the_state_at_that_time():
    cfg = from_dict(with_snapshots(dict(N1=30, N2=30, alpha=1.0, M="inf", Lx=30.0, Ly=15.0,
                                        T1=1.0, T2=1.0, t_end=20.0), n=4, velocities=True))
    res, w = run_in_memory(cfg)
    t0, pos0, vel0 = w.frames[0]
    st = initial_state(cfg)
    assert t0 == 0.0
    assert np.array_equal(pos0[:, 0], st.x) and np.array_equal(vel0[:, 1], st.vy)
    # T from the snapshot velocities equals the sampled temperature
    for time, pos, vel in w.frames:
        k = int(np.searchsorted(w.time, time))
        T1 = 0.5 * np.sum(vel[:30] ** 2) / 30
        assert T1 == pytest.approx(w["left/temperature"][k], rel=1e-12)


def test_piston_force_balances_in_equilibrium():
    # elastic gas, fixed wall in the middle: the mean force is the 2D hard-disk pressure * Ly
    cfg = from_dict(dict(N1=200, N2=200, alpha=1.0, M="inf", Lx=60.0, Ly=30.0, T1=1.0, T2=1.0,
                         t_end=400.0, record={"dt": 100.0}))
    res, w = run_in_memory(cfg)
    f1, f2 = w["left/force"][1:], w["right/force"][1:]
    eta = 200 * math.pi / 4 / (29.0 * 29.0)  # accessible region per chamber ~ 29 x 29
    n = 200 / (29.0 * 29.0)
    Z = (1 + eta**2 / 8) / (1 - eta) ** 2
    assert np.mean(f1) == pytest.approx(n * Z * 29.0, rel=0.05)
    assert np.mean(f2) == pytest.approx(n * Z * 29.0, rel=0.05)


def test_velocity_distribution_is_maxwellian():
    cfg = from_dict(with_snapshots(dict(N1=400, N2=0, alpha=1.0, M="inf", Lx=60.0, Ly=40.0,
                                        x0=40.0, T1=1.0, T2=1.0, t_end=60.0), n=3,
                                   velocities=True))
    res, w = run_in_memory(cfg)
    assert res.collisions > 20 * 400
    _, _, vel = w.frames[-1]
    c = vel.reshape(-1) / math.sqrt(1.0)  # T = 1 exactly (elastic)
    assert stats.kstest(c, "norm").pvalue > 1e-3
    # and the initial one too (Maxwellian draw)
    _, _, vel0 = w.frames[0]
    assert stats.kstest(vel0.reshape(-1), "norm").pvalue > 1e-3


def test_haff_law_free_cooling():
    # homogeneous cooling at low density: T(t) = T0 / (1 + t/t0)^2 with 1/t0 = A (1-a^2) n g sqrt(T0) / 2
    alpha = 0.95
    cfg = from_dict(dict(N1=1000, N2=0, alpha=alpha, M="inf", Lx=200.0, Ly=100.0, x0=100.0,
                         T1=1.0, T2=1.0, t_end=300.0, record={"dt": 50.0}))
    res, w = run_in_memory(cfg)
    n = 1000 / (99.0 * 99.0)
    eta = n * math.pi / 4
    g = (1 - 7 * eta / 16) / (1 - eta) ** 2
    zeta0 = math.sqrt(math.pi) * (1 - alpha**2) * n * g  # docs/theory.md 2: d T/dt = -zeta T
    T_haff = 1.0 / (1 + zeta0 * w.time / 2) ** 2
    assert w["left/temperature"][-1] == pytest.approx(T_haff[-1], rel=0.1)  # Sonine corrections, walls


def test_same_seed_same_output():
    cfg = cfg_of(alpha=0.8, t_end=80.0, seed=3)
    _, a = run_in_memory(cfg)
    _, b = run_in_memory(cfg)
    assert np.array_equal(a.time, b.time)
    for k in a.values:
        assert np.array_equal(a[k], b[k]), k


# ------------------------------------------------------------------------------ deferred crossings
@pytest.mark.parametrize("M", [50.0, "inf"])
def test_deferred_crossings_follow_the_exact_trajectory(M, monkeypatch):
    """Cell crossings run at ticks (crossings.py) miss no collision: the same
    dilute run with every crossing an exact event of the queue (and the denser grid that goes
    with it) has the same collisions, and the positions at every snapshot agree to round-off
    (before the gas's chaos has amplified it: the difference grows ~10x per time unit here, and
    two exact runs on different grids differ by 4e-10 sigma at t = 5, 1e-6 at t = 10)."""
    from piston_cli.md import engine

    cfg = from_dict(with_snapshots(dict(N1=300, N2=300, alpha=0.95, M=M, Lx=120.0, Ly=60.0,
                                        T1=1.0, T2=2.0, t_end=6.0), n=4))
    res_d, w_d = run_in_memory(cfg)
    assert w_d.attrs["md_deferred_crossings"] > 0.9 * w_d.attrs["md_cell_crossings"] > 0
    check_frames(cfg, w_d)
    monkeypatch.setattr(engine, "DEFER_MIN_WIDTH", math.inf)
    res_e, w_e = run_in_memory(cfg)
    assert w_e.attrs["md_deferred_crossings"] == 0 < w_e.attrs["md_cell_crossings"]
    assert res_d.collisions == res_e.collisions > 500
    assert res_d.wall_collisions == res_e.wall_collisions
    assert res_d.piston_collisions == res_e.piston_collisions > 0
    assert len(w_d.frames) == len(w_e.frames) == 5
    for (t1, p1, _), (t2, p2, _) in zip(w_d.frames, w_e.frames):
        assert t1 == t2
        assert np.max(np.abs(p1 - p2)) < 1e-7, f"t={t1}"
    assert np.max(np.abs(w_d["piston/position"] - w_e["piston/position"])) < 1e-7


@pytest.mark.timeout(600)
def test_inelastic_piston_cooling_against_ode():
    """Elastic gases (alpha = 1) cooled only by a fixed piston with alpha_p = 0.9: the MD
    ensemble's mean temperature (12 seeds, 200 disks, area fraction 0.079) follows the enskog
    ODE (theory.piston_face_loss_rate at the contact density n Z) within 3 % over a tenfold
    cooling (measured: MD / ODE 0.999-1.015, standard errors 0.5-0.7 %). The ideal closure
    (contact density n, Z = 1.18 left out) is 25 % off there, and the naive rate
    (1 - alpha_p^2) n_c Ly sqrt(T^3 / (2 pi m)) 5 % slower, about 10 % in T at the end: both
    would fail."""
    from piston_cli import ode
    from piston_cli.sampling import sample_times

    base = dict(N1=100, N2=100, alpha=1.0, M="inf", Lx=40.0, Ly=50.0, T1=1.0, T2=1.0,
                t_end=1000.0, alpha_p=0.9, record={"dt": 100.0})
    rows = []
    for seed in range(12):
        res, w = run_in_memory(from_dict({**base, "seed": seed}))
        assert res.stop_reason == "t_end" and energy_drift(from_dict(base), w) < 1e-10
        rows.append(0.5 * (w["left/temperature"] + w["right/temperature"]))
    T = np.array(rows)
    mean, err = T.mean(0), T.std(0, ddof=1) / np.sqrt(len(T))

    class Sink:
        def __init__(self):
            self.T = []

        def append(self, times, values):
            self.T.append(values["left/temperature"])

        def set_attrs(self, **kw):
            pass

    cfg = from_dict({**base, "model": "ode", "ode": {"closure": "enskog"}})
    sink = Sink()
    ode.run_ode(cfg, sample_times(cfg.record, cfg.t_end), sink)
    T_ode = np.concatenate(sink.T)
    assert T_ode[-1] < 0.1  # a tenfold cooling
    assert np.all(np.abs(mean / T_ode - 1) < 0.03), mean / T_ode
