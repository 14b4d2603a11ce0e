"""The macroscopic model (piston_cli.ode): exact solutions, limits, events, bookkeeping, streaming."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pytest

from piston_cli import ode
from piston_cli import theory as th
from piston_cli.config import from_dict
from piston_cli.runtime import RunControl
from piston_cli.sampling import sample_times

FIG1 = dict(model="ode", N1=100, N2=100, alpha=0.99, M=2000.0, Lx=100.0, Ly=50.0, T1=1.0, T2=1.0, t_end=1e7)
KEYS = (
    "piston/position", "piston/velocity", "left/temperature", "right/temperature",
    "left/force", "right/force", "energy/kinetic", "energy/piston", "energy/dissipated",
)


class FakeSink:
    """Collects what the driver streams."""

    def __init__(self):
        self.chunks = []
        self.attrs = {}

    def append(self, times, values):
        assert set(values) == set(KEYS)
        for k, a in values.items():
            assert a.dtype == np.float64 and a.shape == times.shape, k
        self.chunks.append((np.array(times), {k: np.array(a) for k, a in values.items()}))

    def set_attrs(self, **attrs):
        self.attrs.update(attrs)

    @property
    def calls(self):
        return len(self.chunks)

    def data(self):
        t = np.concatenate([c[0] for c in self.chunks])
        return t, {k: np.concatenate([c[1][k] for c in self.chunks]) for k in KEYS}


def make(**kw):
    d = dict(FIG1)
    d.update(kw)
    return from_dict(d)


def run(cfg, control=None, params=None):
    sink = FakeSink()
    times = sample_times(cfg.record, cfg.t_end)
    res = ode.run_ode(cfg, times, sink, control, params=params)
    t, v = sink.data()
    # invariants of every run: grid prefix, finite values, consistent result
    assert np.array_equal(t, times[: t.size]) and t.size == res.n_samples
    assert np.all(t <= res.t_final)
    for k in KEYS:
        assert np.all(np.isfinite(v[k])), k
    for name in ("X", "V", "T1", "T2", "t_final"):
        assert math.isfinite(getattr(res, name)), name
    assert sink.attrs["stop_reason"] == res.stop_reason
    return res, t, v, sink


def energy_error(cfg, v):
    """|kinetic + piston + dissipated (+ reservoir work) - E(0)| / E(0)."""
    E = v["energy/kinetic"] + v["energy/piston"] + v["energy/dissipated"]
    if cfg.F2 is not None:
        E = E + cfg.F2 * (v["piston/position"] - cfg.x0)
    return float(np.max(np.abs(E - E[0])) / E[0])


# --------------------------------------------------------------------------------------------
# 1. symmetric exact solution


def test_symmetric_cooling_exact():
    cfg = make()
    res, t, v, _ = run(cfg)
    assert res.stop_reason == "t_end" and res.t_final == 1e7 and t[-1] == 1e7
    g = th.gamma_i(100, 0.99, 50.0)
    T = th.symmetric_temperature(t, 1.0, g, 100.0)
    assert T[-1] < 1e-7  # the whole Haff decay, seven decades of T
    for key in ("left/temperature", "right/temperature"):
        assert np.max(np.abs(v[key] / T - 1)) < 1e-8
    assert np.max(np.abs(v["piston/position"] - 50.0)) < 1e-12
    assert np.max(np.abs(v["piston/velocity"])) < 1e-14
    assert energy_error(cfg, v) < 1e-9


# --------------------------------------------------------------------------------------------
# 2. eq. 9: collapse under a constant force


def _eq9_setup():
    N1, alpha, M, Ly, T10 = 100, 0.99, 2000.0, 50.0, 1.0
    g1 = th.gamma_i(N1, alpha, Ly)
    G1 = th.Gamma(M, g1, N1)
    assert G1 < 0.5
    F = (1 - 2 * G1) * N1 * T10 / 40.0  # x(0) = 40
    x0, v0 = th.collapse_initial_data(N1, g1, M, T10, F)
    tc = th.collapse_tc(N1, g1, M, T10, F)
    cfg = make(N2=0, P2=F / Ly, x0=x0, v0=v0, t_end=1.3 * tc, record=dict(dt=1.0))
    return cfg, (N1, g1, M, T10, F), tc


def test_eq9_parabola_and_collapse_time():
    cfg, args, tc = _eq9_setup()
    res, t, v, sink = run(cfg)
    assert res.stop_reason == "collapse" and res.collapse_side == "left"
    assert sink.attrs["collapse_side"] == "left" and sink.attrs["collapse_time"] == res.collapse_time
    x, _, T1 = th.collapse_solution(t, *args)
    # the neutral (time-shift) mode grows as 1/(t_c - t): 1e-8 holds to within 1 % of t_c
    m = t < 0.99 * tc
    assert m.sum() > 2000
    assert np.max(np.abs(v["piston/position"][m] / x[m] - 1)) < 1e-8
    assert np.max(np.abs(v["left/temperature"][m] / T1[m] - 1)) < 1e-8
    # stop when l1 = 1e-14 Lx, i.e. (t_c - t)/t_c = sqrt(1e-14 Lx / x(0)) = 1.6e-7 before t_c
    assert 0 < (tc - res.collapse_time) / tc < 2e-7
    assert abs(res.collapse_time_extrapolated - tc) / tc < 1e-9
    assert t[-1] < res.collapse_time < t[-1] + cfg.record.dt  # output ends at the last sample before
    # the reservoir: right temperature 0 (no gas), right force constant F
    assert np.all(v["right/temperature"] == 0.0)
    assert np.allclose(v["right/force"], cfg.F2, rtol=1e-15)
    assert energy_error(cfg, v) < 1e-9


def test_eq9_wrong_initial_speed_oscillates_and_collapses():
    """Fig. 4a: a non-matching v(0) adds oscillations whose frequency grows towards t_c."""
    cfg, args, tc = _eq9_setup()
    cfg = cfg.replace(v0=0.5 * cfg.v0)
    res, t, v, _ = run(cfg)
    assert res.stop_reason == "collapse" and res.collapse_side == "left"
    assert res.collapse_time_extrapolated is not None and res.collapse_time < res.collapse_time_extrapolated
    dv = np.diff(np.sign(v["piston/velocity"] - np.gradient(th.collapse_solution(t, *args)[0], t)))
    assert np.count_nonzero(dv) > 4


# --------------------------------------------------------------------------------------------
# 3. linear theory


def _linear_errors(v0):
    cfg = make(v0=v0, record=dict(per_decade=200), ode=dict(rtol=1e-12))
    res, t, v, _ = run(cfg)
    g = th.gamma_i(100, 0.99, 50.0)
    G, t0 = th.Gamma(2000.0, g, 100), th.t0(100.0, g, 1.0)
    xi = v["piston/position"] - 50.0
    xl = th.linear_solution(t, G, t0, 0.0, v0)
    return np.max(np.abs(xi - xl)) / np.max(np.abs(xl)), np.max(np.abs(xi)) / 50.0


def test_linear_solution_small_kick():
    """v0 = 1e-6: the neglected terms are O(eps^2) relative (eps = max|xi|/(Lx/2) = 2.3e-5, the
    system is mirror-symmetric so xi is odd in v0), ~1e-10: what is left is the integration
    floor (position to ~1e-11 Lx); measured 3e-8 of the amplitude at rtol = 1e-12."""
    err, eps = _linear_errors(1e-6)
    assert eps < 3e-5
    assert err < 1e-6


def test_linear_solution_deviation_is_quadratic():
    """The deviation from the exact linear solution is c eps^2 with c = 0.2046 (measured for
    v0 = 2.5e-4 ... 4e-3): quantified, and it doubles the other way, x4 for v0 x2."""
    (e1, s1), (e2, s2) = _linear_errors(5e-4), _linear_errors(1e-3)
    assert e2 / e1 == pytest.approx(4.0, rel=0.01)
    assert e1 / s1**2 == pytest.approx(0.2046, rel=0.01)
    assert e2 / s2**2 == pytest.approx(0.2046, rel=0.01)


# --------------------------------------------------------------------------------------------
# 4. right-hand sides: enskog -> ideal, and the variable transformation

STATES = [
    (50.0, 0.0, 1.0, 1.0),
    (30.0, 0.02, 1.3, 0.4),
    (97.0, -0.3, 1e-6, 2e-9),
    (2.5, 1e-4, 1e-9, 3.0),
]


def _params(closure, sigma_ex=1.0, **kw):
    cfg = make(**kw)
    p = ode.params_from_config(cfg)
    return dataclasses.replace(p, closure=closure, sigma_ex=sigma_ex)


@pytest.mark.parametrize("state", STATES)
def test_enskog_reduces_to_ideal_at_sigma_zero(state):
    """sigma -> 0 in the excluded volume at fixed A (with A -> 0 too both models are elastic)."""
    pi, pe = _params("ideal"), _params("enskog", sigma_ex=0.0)
    assert pe.s1 == pe.s2 == 0.0 and pe.k1 == 0.0
    x, vel, T1, T2 = state
    fi = ode.closure_ideal(pi, x, 100 - x, x, 100 - x, T1, T2)
    fe = ode.closure_enskog(pe, x, 100 - x, x, 100 - x, T1, T2)
    np.testing.assert_allclose(fe, fi, rtol=1e-15, atol=0)
    assert fe[2] == fe[3] == 1.0  # Z = 1 exactly
    y = ode.to_state(pi, x, vel, T1, T2)
    np.testing.assert_allclose(ode.rhs(0.0, y, pe), ode.rhs(0.0, y, pi), rtol=1e-14, atol=1e-300)
    np.testing.assert_allclose(ode.physical_rhs(pe, x, vel, T1, T2), ode.physical_rhs(pi, x, vel, T1, T2), rtol=1e-14)
    # and the approach is at least linear in sigma (corrections O(sigma / X) from l_i, O(eta) =
    # O(sigma^2) from Z and g: quadratic where the linear ones cancel, e.g. at rest)
    d = []
    for s in (1e-3, 1e-4):
        ps = _params("enskog", sigma_ex=s)
        d.append(np.max(np.abs(np.array(ode.physical_rhs(ps, x, vel, T1, T2)[1:]) - ode.physical_rhs(pi, x, vel, T1, T2)[1:])
                        / (np.abs(ode.physical_rhs(pi, x, vel, T1, T2)[1:]) + 1e-300)))
    assert d[0] / d[1] > 5 and d[1] < 1e-3


def test_enskog_closure_formulas():
    """docs/theory.md 2 by hand: eta = pi sigma^2 N/(4 X Ly), F = N T Z/(X - sigma), zeta = A(1-alpha^2) n g sqrt(T)."""
    p = _params("enskog", N1=100, N2=60)
    X1, T1, T2 = 20.0, 0.7, 1.9
    X2 = 100.0 - X1
    F1, F2, Z1, Z2, z1, z2 = ode.closure_enskog(p, X1, X2, X1 - 1, X2 - 1, T1, T2)
    A = math.sqrt(math.pi) * (1 - 0.99**2)
    for N, X, T, F, Z, z in ((100, X1, T1, F1, Z1, z1), (60, X2, T2, F2, Z2, z2)):
        eta = math.pi * N / (4 * X * 50.0)
        Zh = (1 + eta**2 / 8) / (1 - eta) ** 2
        gh = (1 - 7 * eta / 16) / (1 - eta) ** 2
        assert Z == pytest.approx(Zh, rel=1e-14)
        assert F == pytest.approx(N * T * Zh / (X - 1.0), rel=1e-14)
        assert z == pytest.approx(A * N / (X * 50.0) * gh * math.sqrt(T), rel=1e-14)


def test_enskog_integration_tends_to_ideal():
    cfg = make(T2=0.8, alpha=0.95, t_end=1e4)
    _, _, vi, _ = run(cfg)
    devs = []
    for s in (1e-4, 1e-5):
        p = dataclasses.replace(ode.params_from_config(cfg), closure="enskog", sigma_ex=s)
        _, _, ve, _ = run(cfg, params=p)
        devs.append(np.max(np.abs(ve["piston/position"] - vi["piston/position"])) / 50.0)
    assert devs[0] < 1e-3 and 5 < devs[0] / devs[1] < 20


@pytest.mark.parametrize("closure", ["ideal", "enskog"])
@pytest.mark.parametrize("state", STATES)
def test_rhs_matches_physical_form(closure, state):
    """The integration variables [ln(l1/l2), v/c, ln(l1 T1), ln(l2 T2), D] obey the chain rule
    of the physical equations (central difference along the flow)."""
    p = _params(closure)
    y = ode.to_state(p, *state)
    f = np.array(ode.rhs(0.0, y, p))
    h = 1e-3 / np.max(np.abs(f[:4]))  # log variables change by at most 1e-3
    keys = ("x", "v", "T1", "T2", "D")

    def central(hh):
        a, b = ode.from_state(p, y + hh * f), ode.from_state(p, y - hh * f)
        return {k: ((a[k] - b[k]) / (2 * hh), abs(a[k]) + abs(b[k])) for k in keys}

    d1, d2 = central(h), central(h / 2)
    ref = ode.physical_rhs(p, *state)
    for k, r_ in zip(keys, ref):
        num = (4 * d2[k][0] - d1[k][0]) / 3  # Richardson: O(h^4)
        tol = 1e-7 * abs(r_) + 1e-14 * d2[k][1] / h  # truncation + round-off of the differences
        assert abs(num - r_) <= tol, (k, num, r_)


def test_enskog_closure_finite_near_close_packing():
    p = _params("enskog", N1=100, N2=100)
    for X in (1.0 + 1e-13, 1.2, 1.5707963, 1.6, 3.0):
        F1, F2, Z1, Z2, z1, z2 = ode.closure_enskog(p, X, 100 - X, X - 1, 99 - X, 1e-3, 1.0)
        assert all(math.isfinite(u) and u >= 0 for u in (F1, F2, Z1, Z2, z1, z2))
        assert Z1 <= ode.henderson_Z(1e9) + 1e-12
    assert ode.henderson_Z(0.0) == 1.0 and ode.henderson_g(0.0) == 1.0
    assert ode.henderson_Z(0.5) == pytest.approx((1 + 0.25 / 8) / 0.25)  # unchanged in range
    e = np.linspace(0, 5, 2001)
    r = np.array([ode.eta_regularized(u) for u in e])
    assert np.all(np.diff(r[e < 1.5]) > 0) and np.all(np.diff(r) >= 0) and r.max() < 0.9069
    f, s, h = ode.eta_regularized, ode.ETA_SWITCH, 1e-7
    assert (f(s + h) - f(s)) / h == pytest.approx((f(s) - f(s - h)) / h, rel=1e-5)  # C^1 at the switch


def test_enskog_run_reports_range_and_stays_finite():
    cfg = make(N1=1000, N2=1, alpha=0.95, T2=0.8, t_end=2e3, record=dict(per_decade=20), ode=dict(closure="enskog"))
    res, t, v, sink = run(cfg)
    assert 0 < res.closure_out_of_range_time < res.closure_regularized_time < 2e3
    assert sink.attrs["closure_out_of_range_time"] == res.closure_out_of_range_time
    assert sink.attrs["closure_max_eta"] > 0.8
    assert np.all(v["piston/position"] > 1.0)  # X_1 > sigma: l_1 > 0
    assert energy_error(cfg, v) < 1e-9


# --------------------------------------------------------------------------------------------
# 5. bookkeeping, events, special cases


def test_fixed_piston_haff_in_each_chamber():
    cfg = make(M="inf", N1=100, N2=40, T1=2.0, T2=0.5, x0=30.0, t_end=1e6)
    res, t, v, _ = run(cfg)
    assert res.stop_reason == "t_end"
    assert np.max(np.abs(v["piston/position"] - 30.0)) < 1e-13 and np.all(v["piston/velocity"] == 0.0)
    assert np.all(v["energy/piston"] == 0.0)
    for N, T0, X, key in ((100, 2.0, 30.0, "left/temperature"), (40, 0.5, 70.0, "right/temperature")):
        g = th.gamma_i(N, 0.99, 50.0)
        T = T0 * (1 + g * math.sqrt(T0) * t / (2 * X)) ** -2  # d(X T)/dt = -g T^(3/2), X fixed
        assert np.max(np.abs(v[key] / T - 1)) < 1e-8
    assert energy_error(cfg, v) < 1e-9


def test_collapse_of_the_colder_side():
    """Equal densities, T1 > T2: the cold (right) side collapses (docs/theory.md section 1)."""
    cfg = make(T2=0.8, alpha=0.95, t_end=1e7)
    res, t, v, sink = run(cfg)
    assert res.stop_reason == "collapse" and res.collapse_side == "right"
    assert 0 < res.collapse_time < 1e7 and math.isfinite(res.collapse_time)
    assert sink.attrs["collapse_time"] == res.collapse_time and sink.attrs["collapse_side"] == "right"
    assert 100.0 - res.X < 1e-11 and t[-1] < res.collapse_time
    assert res.collapse_time <= res.collapse_time_extrapolated < res.collapse_time * (1 + 1e-5)
    assert energy_error(cfg, v) < 1e-9


def test_inertial_collapse_strong_dissipation():
    """alpha = 0.85 (Gamma_1 > 1/2): inertial collapse, still clean."""
    cfg = make(alpha=0.85, T2=0.8, t_end=1e7)
    res, t, v, _ = run(cfg)
    assert res.stop_reason == "collapse" and res.collapse_side in ("left", "right")
    assert energy_error(cfg, v) < 1e-9


def test_empty_chamber_piston_bounces_off_the_wall():
    cfg = make(N2=0, alpha=0.95, t_end=2e3, record=dict(dt=1.0))
    res, t, v, _ = run(cfg)
    assert res.stop_reason == "t_end" and res.n_bounces >= 1
    assert np.all(v["right/temperature"] == 0.0) and np.all(v["right/force"] == 0.0)
    assert np.all((v["piston/position"] > 0) & (v["piston/position"] <= 100.0))
    assert energy_error(cfg, v) < 1e-9


def test_no_gas_at_all():
    cfg = make(N1=0, N2=0, v0=0.5, t_end=1e3, record=dict(dt=1.0))
    res, t, v, _ = run(cfg)
    assert res.stop_reason == "t_end" and res.n_bounces >= 4
    assert np.all(v["energy/kinetic"] == 0.0) and np.all(v["left/force"] == 0.0)
    assert np.allclose(np.abs(v["piston/velocity"]), 0.5, rtol=1e-12)
    assert energy_error(cfg, v) < 1e-12


def test_stop_wall_distance():
    cfg = make(T2=0.8, alpha=0.95, stop=dict(wall_distance=10.0))
    res, t, v, sink = run(cfg)
    assert res.stop_reason == "wall_distance" and sink.attrs["stop_side"] == "right"
    assert 100.0 - res.X == pytest.approx(10.0, rel=1e-9)
    assert np.all(100.0 - v["piston/position"] > 10.0)
    assert res.collapse_time is None and "collapse_time" not in sink.attrs


def test_stop_temperature_ratio():
    cfg = make(T2=0.8, alpha=0.95, stop=dict(temperature_ratio=0.1))
    res, t, v, _ = run(cfg)
    assert res.stop_reason == "temperature_ratio"
    assert min(res.T1, res.T2) / max(res.T1, res.T2) == pytest.approx(0.1, rel=1e-8)
    r = np.minimum(v["left/temperature"], v["right/temperature"]) / np.maximum(v["left/temperature"], v["right/temperature"])
    assert np.all(r > 0.1)


def test_stop_condition_already_met_at_start():
    cfg = make(T1=1.0, T2=0.01, stop=dict(temperature_ratio=0.1))
    res, t, v, _ = run(cfg)
    assert res.stop_reason == "temperature_ratio" and res.t_final == 0.0 and t.size == 1


EXTREMES = {
    "alpha=1": dict(alpha=1.0, v0=0.01, t_end=1e4),
    "alpha=1-1e-9": dict(alpha=1 - 1e-9, v0=0.01, t_end=1e4),
    "alpha=0.1": dict(alpha=0.1),
    "M=1": dict(M=1.0),
    "M=1e12": dict(M=1e12),
    "M=inf": dict(M="inf"),
    "N1=1000,N2=1": dict(N1=1000, N2=1),
    "N1=1,N2=1000": dict(N1=1, N2=1000),
    "T1/T2=1e6": dict(T1=1e6, T2=1.0),
    "T1/T2=1e-6": dict(T1=1e-6, T2=1.0),
    "t_end=1e12": dict(t_end=1e12, T2=1.0, v0=1e-3),
    "t_end=1e12,M=inf": dict(t_end=1e12, T2=1.0, M="inf"),
    "t_end=1e12,enskog": dict(t_end=1e12, ode=dict(closure="enskog")),
    "T1/T2=1e6,enskog": dict(T1=1e6, T2=1.0, ode=dict(closure="enskog")),
    "P2,alpha=0.1": dict(N2=0, P2=0.05, alpha=0.1),
}


@pytest.mark.timeout(300)  # hang guard only: speed is measured in benchmarks/
@pytest.mark.parametrize("case", list(EXTREMES))
def test_extremes(case):
    kw = dict(alpha=0.95, T2=0.8, record=dict(per_decade=20))
    kw.update(EXTREMES[case])
    cfg = make(**kw)
    res, t, v, _ = run(cfg)
    assert res.stop_reason in ("t_end", "collapse")
    assert energy_error(cfg, v) < 1e-9
    if res.stop_reason == "collapse":
        assert res.collapse_side in ("left", "right") and math.isfinite(res.collapse_time)
    if cfg.alpha == 1.0:
        assert np.all(v["energy/dissipated"] == 0.0)


@pytest.mark.timeout(300)
def test_enskog_dense_chamber_jams_and_agrees_with_radau():
    """N1 = 1000 against N2 = 1: the left chamber is squeezed to close packing, where the enskog
    run ends (jammed); the regularised closure above eta = 0.8 is stiff-ish, and DOP853 and
    Radau agree on the jamming time."""
    cfg = make(N1=1000, N2=1, alpha=0.95, T2=0.8, record=dict(per_decade=20), ode=dict(closure="enskog"))
    res, t, v, sink = run(cfg)
    assert res.stop_reason == "collapse" and sink.attrs["collapse_kind"] == "jammed"
    eta = 1000 * math.pi / 4 / (res.X * cfg.Ly)
    assert eta == pytest.approx(math.pi / (2 * math.sqrt(3)), rel=1e-6)
    assert energy_error(cfg, v) < 1e-9
    ref, _, vr, _ = run(cfg.replace(ode=dataclasses.replace(cfg.ode, method="Radau")))
    assert res.collapse_time == pytest.approx(ref.collapse_time, rel=1e-6)
    assert res.T1 == pytest.approx(ref.T1, rel=1e-5)


@pytest.mark.timeout(300)
def test_interrupt_endless_elastic_oscillation():
    """alpha = 1, v0 != 0, t_end = 1e12 oscillates forever: streams and stops on request."""
    cfg = make(alpha=1.0, v0=0.1, t_end=1e12, record=dict(per_decade=50))
    control = RunControl()
    reports = []

    def progress(t, info):
        reports.append(t)
        if len(reports) == 5:
            control.request_stop()

    control.progress = progress
    res, t, v, sink = run(cfg, control)
    assert res.stop_reason == "interrupted" and sink.attrs["stop_reason"] == "interrupted"
    assert len(reports) >= 5 and res.t_final < 1e12
    assert sink.calls >= 2
    assert energy_error(cfg, v) < 1e-9


def test_interrupt_before_start():
    control = RunControl()
    control.request_stop()
    res, t, v, _ = run(make(), control)
    assert res.stop_reason == "interrupted" and t.size == 1 and res.t_final == 0.0


def test_streaming_long_grid():
    cfg = make(T2=0.9, t_end=2e4, record=dict(dt=1.0))
    res, t, v, sink = run(cfg)
    assert t.size == 20001 and sink.calls >= 20001 // ode.CHUNK_SAMPLES
    assert max(c[0].size for c in sink.chunks) <= ode.CHUNK_SAMPLES
    assert energy_error(cfg, v) < 1e-9


def test_methods_agree():
    cfg = make(v0=1e-3, t_end=1e5, record=dict(per_decade=20))
    _, _, ref, _ = run(cfg)
    for method in ("RK45", "Radau", "LSODA"):
        _, _, v, _ = run(cfg.replace(ode=dataclasses.replace(cfg.ode, method=method)))
        dx = np.max(np.abs(v["piston/position"] - ref["piston/position"]))
        assert dx < 1e-5, method


def test_enskog_stops_when_a_chamber_jams_at_close_packing():
    """A dense chamber cannot be squeezed past close packing: the enskog run ends there."""
    import math

    from piston_cli.config import from_dict
    from piston_cli.hard_disks import ETA_CLOSE_PACKING as ETA_CP
    from piston_cli.ode import run_ode
    from piston_cli.sampling import sample_times

    cfg = from_dict(dict(model="ode", N1=100, N2=100, alpha=0.99, M=2000.0, Lx=100.0, Ly=50.0,
                         T1=0.5, T2=1.0, t_end=1e9, ode={"closure": "enskog"}))

    class Sink:
        attrs = {}
        x = []

        def append(self, t, v):
            self.x.extend(v["piston/position"])

        def set_attrs(self, **a):
            self.attrs.update(a)

    sink = Sink()
    res = run_ode(cfg, sample_times(cfg.record, cfg.t_end), sink)
    assert res.stop_reason == "collapse" and res.collapse_side == "left"
    assert sink.attrs["collapse_kind"] == "jammed"
    eta_final = 100 * math.pi / 4 / (res.X * 50.0)
    assert abs(eta_final / ETA_CP - 1) < 1e-6
    assert res.t_final < cfg.t_end and all(math.isfinite(v) for v in sink.x)


# --------------------------------------------------------------------------------------------
# 6. an inelastic piston (docs/theory.md, "An inelastic piston")


def test_inelastic_piston_cools_elastic_gases_by_the_closed_form():
    """alpha = 1, fixed piston, faces 0.5 and 0.8: each gas follows T0 (1 + c sqrt(T0) t/2)^-2,
    c = (1 - alpha_p) sqrt(2 / (pi m)) / X (theory.piston_cooling_temperature), to 1e-8."""
    cfg = make(M="inf", alpha=1.0, alpha_p=[0.5, 0.8], N1=100, N2=40, T1=2.0, T2=0.5, x0=30.0,
               t_end=1e5)
    res, t, v, _ = run(cfg)
    assert res.stop_reason == "t_end"
    for ap, T0, X, key in ((0.5, 2.0, 30.0, "left/temperature"), (0.8, 0.5, 70.0, "right/temperature")):
        T = th.piston_cooling_temperature(t, T0, ap, X)
        assert np.max(np.abs(v[key] / T - 1)) < 1e-8
    assert v["left/temperature"][-1] < 0.01 * 2.0  # it did cool
    assert energy_error(cfg, v) < 1e-9


@pytest.mark.parametrize("closure", ["ideal", "enskog"])
def test_inelastic_piston_energy_balance_and_extra_cooling(closure):
    """A moving piston with inelastic faces: kinetic + piston + dissipated is kept. Equal faces
    keep the symmetric state and cool both gases more than an elastic piston; faces [1, 0.8]
    break it: the gas behind the lossy right face cools faster and the piston drifts right."""
    base = dict(alpha=0.99, t_end=1e4, ode=dict(closure=closure))
    res0, _, v0, _ = run(make(**base))
    cfg = make(alpha_p=0.8, **base)
    res, _, v, _ = run(cfg)
    assert energy_error(cfg, v) < 1e-9
    assert res.X == pytest.approx(50.0, abs=1e-6)
    assert res.T1 < 0.9 * res0.T1 and res.T2 == pytest.approx(res.T1, rel=1e-6)
    assert v["energy/dissipated"][-1] > v0["energy/dissipated"][-1]
    cfg = make(alpha_p=[1.0, 0.8], **base)
    res, _, v, _ = run(cfg)
    assert energy_error(cfg, v) < 1e-9
    assert res.X > 55.0 and np.all(np.diff(v["piston/position"]) >= -1e-9)


@pytest.mark.parametrize("closure", ["ideal", "enskog"])
def test_face_cooling_is_the_flux_times_the_loss(closure):
    """zeta_i gains (1 - alpha_p,i) n_c Ly sqrt(2 T^3 / (pi m)) / (N_i T_i) with the contact
    density n_c = F_i / (Ly T_i) (contact theorem). The rate from its parts, by quadrature of a
    half-Maxwellian stream of density parameter n_h: flux J, loss per collision (1 - a^2) m u^2/2,
    and n_h fixed by the face's pressure (1 + a) x (incoming momentum flux) = n_c T."""
    p0 = _params(closure)
    p = dataclasses.replace(p0, alpha_p=(0.6, 0.9))
    X1, T1, T2 = 30.0, 1.3, 0.4
    args = (X1, 100 - X1, X1 - p.s1, 100 - X1 - p.s2, T1, T2)
    F1, F2, *_, z1, z2 = ode._CLOSURES[closure](p, *args)
    *_, y1, y2 = ode._CLOSURES[closure](p0, *args)
    for ap, F, T, N, dz in ((0.6, F1, T1, 100, z1 - y1), (0.9, F2 - p.F_res, T2, 100, z2 - y2)):
        W = (1 - ap) * (F / (50.0 * T)) * 50.0 * math.sqrt(2 * T**3 / math.pi)
        assert dz * N * T == pytest.approx(W, rel=1e-12)
    from scipy.integrate import quad

    a, T, n_c, Ly = 0.6, 1.3, 0.2, 50.0
    f = lambda u: math.exp(-u * u / (2 * T)) / math.sqrt(2 * math.pi * T)  # m = 1
    J = quad(lambda u: u * f(u), 0, np.inf)[0]  # per unit n_h
    Pi = quad(lambda u: u * u * f(u), 0, np.inf)[0]
    loss = quad(lambda u: u * f(u) * (1 - a * a) * 0.5 * u * u, 0, np.inf)[0]
    n_h = n_c * T / ((1 + a) * Pi)
    assert loss / J == pytest.approx((1 - a * a) * T, rel=1e-10)
    assert th.piston_face_loss_rate(a, n_c, T, Ly) == pytest.approx(n_h * loss * Ly, rel=1e-10)
    # first order in 1 - a: the naive rate (a full Maxwellian at the face, n_h = n_c)
    naive = lambda a: (1 - a * a) * n_c * Ly * math.sqrt(T**3 / (2 * math.pi))
    assert th.piston_face_loss_rate(0.999, n_c, T, Ly) == pytest.approx(naive(0.999), rel=1e-3)


def test_elastic_piston_never_evaluates_the_face_term(monkeypatch):
    """alpha_p = 1 (the default): the face term is not computed at all, so the ODE's results
    are today's to the bit."""
    def boom(*a):
        raise AssertionError("face_cooling called with alpha_p = 1")

    monkeypatch.setattr(ode, "face_cooling", boom)
    for closure in ("ideal", "enskog"):
        res, *_ = run(make(t_end=1e4, ode=dict(closure=closure)))
        assert res.stop_reason == "t_end"
