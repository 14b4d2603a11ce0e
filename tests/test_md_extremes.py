"""Stability at the extremes: every run ends cleanly with finite values and the invariants held."""

import math

import numpy as np
import pytest

from piston_cli.config import from_dict
from piston_cli.md.invariants import energy_drift, max_overlap, side_violation
from piston_cli.md.sink import run_in_memory

ALPHAS = [1.0, 1 - 1e-9, 0.5, 0.1]
MASSES = [1.0, 1e12, "inf"]
POPULATIONS = [(1, 0, 0.5), (1, 1, None), (100, 1, None), (0, 100, None)]  # (N1, N2, P2)


def run_checked(d, n_snap=10, energy_tol=1e-10):
    t_end = d["t_end"]
    dt = t_end / (2 * n_snap)
    d = {**d, "record": {"dt": dt, "snapshots": [2 * k * dt for k in range(n_snap + 1)]}}
    cfg = from_dict(d)
    res, w = run_in_memory(cfg)
    assert res.stop_reason in ("t_end", "wall_distance", "temperature_ratio"), res
    for name in w.values:
        assert np.all(np.isfinite(w[name])), name
    assert energy_drift(cfg, w) < energy_tol
    X = w["piston/position"]
    assert np.all((X >= 0.0) & (X <= cfg.Lx))
    side = np.concatenate([np.zeros(cfg.N1, np.int64), np.ones(cfg.N2, np.int64)])
    for time, pos, _ in w.frames:
        k = int(np.searchsorted(w.time, time))
        assert max_overlap(pos, side, cfg.sigma) <= 1e-9
        assert side_violation(pos, side, X[k], cfg.Lx, cfg.Ly, cfg.sigma) <= 1e-9
    return cfg, res, w


# Every combination but a reservoir against a fixed piston, which the configuration rejects
# (tests/test_config.py checks that).
MATRIX = [
    pytest.param(alpha, M, pop, id=f"{alpha}-{M}-{pop[0]}/{pop[1]}" + ("+P2" if pop[2] else ""))
    for alpha in ALPHAS
    for M in MASSES
    for pop in POPULATIONS
    if not (pop[2] is not None and M == "inf")
]


@pytest.mark.parametrize("alpha, M, pop", MATRIX)
def test_matrix(alpha, M, pop):
    N1, N2, P2 = pop
    d = dict(N1=N1, N2=N2, alpha=alpha, M=M, Lx=30.0, Ly=12.0, T1=1.0, T2=1.0, t_end=200.0)
    if P2 is not None:
        d["P2"] = P2 / d["Ly"]
    run_checked(d)


def test_initial_area_fraction_075():
    # 0.75 in each chamber: 1146 disks per 40 x 30 chamber
    N = int(0.75 * 40 * 30 / (math.pi / 4))
    cfg, res, w = run_checked(dict(N1=N, N2=N, alpha=0.9, M=100.0, Lx=80.0, Ly=30.0, T1=1.0,
                                   T2=1.0, t_end=2.0), n_snap=2)
    assert res.collisions > 10 * 2 * N


def test_temperature_ratio_1e6():
    cfg, res, w = run_checked(dict(N1=50, N2=50, alpha=0.95, M=10.0, Lx=40.0, Ly=15.0, T1=1e6,
                                   T2=1.0, t_end=2.0))
    assert w["piston/position"][-1] > 20.0  # the hot side pushes


def test_t_end_1e12_with_collapse_stop():
    cfg, res, w = run_checked(dict(N1=40, N2=40, alpha=0.7, M=50.0, Lx=40.0, Ly=10.0, T1=1.0,
                                   T2=1.0, t_end=1e12, seed=1, stop={"wall_distance": 5.0},
                                   record={"per_decade": 5}))
    assert res.stop_reason == "wall_distance"
    assert min(res.X, cfg.Lx - res.X) < 5.0


def test_t_end_1e12_after_collapse_runs_on_or_stalls_cleanly():
    # After the collapse the cold packing is held by the TC model and time runs on over many
    # decades; a packing squeezed to round-off gaps may instead make the event rate explode,
    # which must end as a clean "stall" (never a hang, never non-finite values).
    cfg = from_dict(dict(N1=16, N2=16, alpha=0.5, M=20.0, Lx=30.0, Ly=4.0, T1=1.0, T2=1.0,
                         t_end=1e12, seed=3, md={"stall_events": 2_000_000},
                         record={"per_decade": 4}))
    res, w = run_in_memory(cfg)
    assert res.stop_reason in ("t_end", "stall"), res
    assert res.t_final > 1e5  # far beyond the collapse (t ~ 1e3)
    assert energy_drift(cfg, w) < 1e-10
    for name in w.values:
        assert np.all(np.isfinite(w[name])), name
    assert w.time[-1] == res.t_final


@pytest.mark.slow
def test_fig1_collapsed_packing_held_to_1e7():
    # docs/theory.md P4: N1 = 100, Ly = 50 ends at X_f of about 2-3 sigma. The piston starts at
    # x0 = 40 so that the (denser) left gas collapses before 1e7 whatever the seed and round-off
    # (from the middle, when it collapses depends on the initial fluctuation).
    cfg = from_dict(dict(N1=100, N2=100, alpha=0.99, M=2000.0, Lx=100.0, Ly=50.0, T1=1.0,
                         T2=1.0, t_end=1e7, seed=1, x0=40.0, record={"per_decade": 10}))
    res, w = run_in_memory(cfg)
    assert res.stop_reason == "t_end" and not res.stall
    X = w["piston/position"]
    late = w.time >= 5e6
    assert 1.5 < X[late].min() and X[late].max() < 3.5
    assert energy_drift(cfg, w) < 1e-10


def test_inelastic_collapse_without_tc_is_a_clean_stall():
    # tc = 0: a dense, strongly inelastic gas collapses (infinitely many collisions in finite time)
    cfg = from_dict(dict(N1=60, N2=60, alpha=0.1, M=20.0, Lx=30.0, Ly=6.0, T1=1.0, T2=1.0,
                         t_end=1e6, seed=3, md={"tc": 0.0, "stall_events": 100_000},
                         record={"per_decade": 4}))
    res, w = run_in_memory(cfg)
    assert res.stop_reason == "stall" and res.stall
    assert w.attrs["stall"] is True and w.attrs["stall_time"] == res.t_final
    assert w.time[-1] == res.t_final < cfg.t_end  # the last sample is the stall time
    assert energy_drift(cfg, w) < 1e-10
    # the same scene with the TC model runs on (no collapse)
    res2, _ = run_in_memory(cfg.replace(md=cfg.md.__class__(tc=1e-4, stall_events=100_000), t_end=50.0))
    assert res2.stop_reason == "t_end" and res2.tc_collisions > 0


def test_max_events_and_temperature_ratio_stops():
    base = dict(N1=40, N2=40, alpha=0.9, M=10.0, Lx=30.0, Ly=12.0, T1=1.0, T2=1.0, t_end=1e4)
    res, w = run_in_memory(from_dict({**base, "stop": {"max_events": 5000}}))
    assert res.stop_reason == "max_events" and res.events == 5000 and w["events"][-1] == 5000
    res, w = run_in_memory(from_dict({**base, "T2": 0.5, "stop": {"temperature_ratio": 0.6}}))
    assert res.stop_reason == "temperature_ratio"
    T1, T2 = w["left/temperature"][-1], w["right/temperature"][-1]
    assert min(T1, T2) / max(T1, T2) < 0.6
    assert np.all(np.diff(w.time) > 0)


def test_packing_jammed_against_a_reservoir_is_a_clean_stall():
    """A cold packing squeezed by the constant force P2 Ly: the event rate grows without bound
    while time still advances; the rate test (1000 x the initial collision rate) ends it."""
    from piston_cli.md import engine

    cfg = from_dict(dict(N1=100, N2=0, P2=0.04, alpha=0.99, M=2000.0, Lx=100.0, Ly=50.0, T1=1.0,
                         T2=1.0, t_end=1e5, md={"stall_events": 200_000}, record={"dt": 10.0}))
    res, w = run_in_memory(cfg)
    assert res.stop_reason == "stall" and res.stall
    assert 1e3 < res.t_final < 1e4  # the collapse is over by t ~ 3.6e3
    assert res.X < 3.0  # a close-packed layer of 100 disks in a 50-high box
    assert energy_drift(cfg, w) < 1e-10
    for name in w.values:
        assert np.all(np.isfinite(w[name])), name
    # the gas phase is nowhere near the limit: most events come in the final squeeze
    t, ev = w.time, w["events"]
    assert ev[np.searchsorted(t, 0.5 * res.t_final)] < 0.25 * res.events
    assert engine.stall_window(cfg) == pytest.approx(
        200_000 / (100 * engine.STALL_RATE_FACTOR * 2 * 0.04 * (1 - 7 * 0.04 * math.pi / 64) / (1 - 0.04 * math.pi / 4) ** 2 * math.sqrt(math.pi)))


def test_more_disks_than_the_engine_indexes_is_a_clear_error_before_any_placement():
    """The cell lists hold int32 disk indices: a larger N is refused with the keys named, before
    the placement (which would otherwise try to allocate and place 2**31 disks)."""
    from piston_cli.errors import ConfigError
    from piston_cli.md import engine

    cfg = from_dict(dict(N1=2**31 - 10, N2=10, Lx=1e6, Ly=1e5, alpha=1.0, M="inf", t_end=10.0,
                         T1=1.0, T2=1.0))
    with pytest.raises(ConfigError, match=r"N1 \+ N2 = 2147483648: .* at most 2147483646 disks"):
        engine.prepare(cfg)
    with pytest.raises(ConfigError, match=r"N1 \+ N2 = 2147483648"):
        engine.Engine(cfg)
