"""piston_cli.ode_solver (DOP853 without scipy) against exact solutions and against scipy's
solve_ivp DOP853, whose arithmetic it follows step for step: the tables, a harmonic oscillator,
events (direction, terminal, the driver's wall-time yield), the ODE model's runs (fig. 1, a
collapse), the stiffness fallback to scipy's Radau, and an ODE run that imports no scipy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.integrate._ivp import dop853_coefficients as scipy_tables

from piston_cli import dop853_coefficients as tables
from piston_cli import ode, ode_solver
from piston_cli.config import from_dict
from piston_cli.md.sink import MemoryWriter
from piston_cli.sampling import sample_times

FIG1 = dict(model="ode", N1=100, N2=100, alpha=0.99, M=2000.0, Lx=100.0, Ly=50.0, T1=1.0, T2=1.0,
            v0=0.02236, t_end=1e6, record=dict(per_decade=50, t_min=1.0))


def oscillator(t, y):
    """y0'' = -y0 (unit frequency): y = (sin t, cos t) from (0, 1)."""
    return [y[1], -y[0]]


def _event(fun, terminal, direction):
    fun.terminal, fun.direction = terminal, direction
    return fun


def assert_same(a, b):
    """Two solve results identical to the last bit (times, states, events, evaluations)."""
    assert a.status == b.status and a.nfev == b.nfev
    assert np.array_equal(np.asarray(a.t), b.t) and np.array_equal(np.asarray(a.y), b.y)
    assert len(a.t_events or []) == len(b.t_events)  # solve_ivp gives None without events
    for ta, tb, ya, yb in zip(a.t_events or [], b.t_events, a.y_events or [], b.y_events):
        assert np.array_equal(ta, tb) and np.array_equal(ya, yb)


def test_tables_are_scipys():
    for name in ("N_STAGES", "N_STAGES_EXTENDED", "INTERPOLATOR_POWER"):
        assert getattr(tables, name) == getattr(scipy_tables, name), name
    for name in ("A", "B", "C", "E3", "E5", "D"):
        ours, theirs = getattr(tables, name), getattr(scipy_tables, name)
        assert ours.shape == theirs.shape and np.array_equal(ours, theirs), name
    # order conditions the tables must meet: row sums of A are C, the weights sum to 1,
    # both error estimators annihilate constants
    assert np.allclose(tables.A[: tables.N_STAGES].sum(axis=1), tables.C[: tables.N_STAGES], atol=1e-14)
    assert tables.B.sum() == pytest.approx(1.0, abs=1e-14)
    assert abs(tables.E5.sum()) < 1e-14 and abs(tables.E3.sum()) < 1e-14


@pytest.mark.parametrize("rtol", [1e-6, 1e-10])
def test_harmonic_oscillator_exact_and_as_scipy(rtol):
    t_eval = np.linspace(0.0, 20.0, 41)
    ours = ode_solver.solve(oscillator, (0.0, 20.0), [0.0, 1.0], t_eval=t_eval, rtol=rtol, atol=rtol * 1e-2)
    assert ours.status == 0 and ours.success and np.array_equal(ours.t, t_eval)
    err = np.max(np.abs(ours.y - np.vstack([np.sin(t_eval), np.cos(t_eval)])))
    assert err < 30 * rtol  # global error of a tolerance-controlled run over ~3 periods
    ref = solve_ivp(oscillator, (0.0, 20.0), [0.0, 1.0], method="DOP853", t_eval=t_eval, rtol=rtol, atol=rtol * 1e-2)
    assert_same(ref, ours)


def test_dense_output_is_seventh_order():
    """Between the steps the interpolant keeps the method's accuracy: halving a forced step
    size divides the interpolation error of the sine by ~2^8 (order 7 locally, h^8 per step)."""
    errs = []
    for h in (0.4, 0.2):
        s = ode_solver._Dop853(oscillator, 0.0, np.array([0.0, 1.0]), 10.0, 1e-3, 1e-3, h)
        assert s.step() and s.t == h  # accepted at this loose tolerance: one step of exactly h
        sol = s.dense_output()
        x = np.linspace(0.0, h, 9)
        errs.append(np.max(np.abs(sol(x)[0] - np.sin(x))))
        assert np.array_equal(sol(0.0), s.y_old)  # the interpolant starts at the step's start
        assert np.allclose(sol(h), s.y, rtol=0, atol=1e-16)
    assert 2.0**7 < errs[0] / errs[1] < 2.0**10


def test_events_direction_terminal_and_as_scipy():
    """y0 = sin t: falling zeros at pi, 3 pi; rising at 0, 2 pi; maxima where y1 = cos t falls."""
    falls = _event(lambda t, y: y[0], False, -1.0)
    rises = _event(lambda t, y: y[0], False, 1.0)
    maxima = _event(lambda t, y: y[1], False, -1.0)
    stop = _event(lambda t, y: y[0] + 0.5, True, -1.0)  # sin t = -1/2 falling: t = 7 pi / 6
    kw = dict(t_eval=np.linspace(0.0, 12.0, 25), events=[falls, rises, maxima], rtol=1e-10, atol=1e-12)
    ours = ode_solver.solve(oscillator, (0.0, 12.0), [0.0, 1.0], **kw)
    assert ours.status == 0
    assert np.allclose(ours.t_events[0], [math.pi, 3 * math.pi], rtol=1e-10)
    assert np.allclose(ours.t_events[1], [0.0, 2 * math.pi], rtol=1e-10)  # g = 0 at t0, then rising: a root
    assert np.allclose(ours.t_events[2], [math.pi / 2, 2.5 * math.pi], rtol=1e-10)
    assert np.allclose(ours.y_events[0][:, 0], 0.0, atol=1e-12)
    assert_same(solve_ivp(oscillator, (0.0, 12.0), [0.0, 1.0], method="DOP853", **kw), ours)

    kw["events"] = [falls, stop]
    ours = ode_solver.solve(oscillator, (0.0, 12.0), [0.0, 1.0], **kw)
    assert ours.status == 1 and ours.t_events[1][0] == pytest.approx(7 * math.pi / 6, rel=1e-11)
    assert ours.t_events[0] == pytest.approx([math.pi], rel=1e-11)  # before the stop: kept
    assert ours.t[-1] <= ours.t_events[1][0] < ours.t[-1] + 0.5  # samples up to the stop only
    assert_same(solve_ivp(oscillator, (0.0, 12.0), [0.0, 1.0], method="DOP853", **kw), ours)


def test_find_root_brackets_and_precision():
    r = ode_solver.find_root(lambda x: math.cos(x), 1.0, 2.0)
    assert abs(r - math.pi / 2) <= 8 * ode_solver.EPS * math.pi / 2
    assert ode_solver.find_root(lambda x: x - 3.0, 3.0, 4.0) == 3.0  # a root at an end
    assert ode_solver.find_root(lambda x: x * x - 2.0, 0.0, 3.0) == math.sqrt(2.0)
    assert ode_solver.find_root(lambda x: math.exp(x) - 10.0, -3.0, 7.0) == pytest.approx(math.log(10.0), rel=4e-16)
    with pytest.raises(ValueError, match="NaN"):
        ode_solver.find_root(lambda x: math.nan, 0.0, 1.0)


_YIELD = ode._Yield


class StepYield(_YIELD):
    """The driver's wall-time yield, spent after ``EVERY`` steps of each integrator call instead
    of CHUNK_SECONDS of wall time (deterministic, unlike a short budget)."""

    EVERY = 10

    def reset(self, seconds, t0):
        super().reset(seconds, t0)
        self.deadline = math.inf
        self.n_steps = 0

    def __call__(self, t, y):
        if self.t_mark is None and t > self._t_last:  # the end of a new step
            self.n_steps += 1
            if self.n_steps >= self.EVERY:
                self.deadline = -math.inf
        return super().__call__(t, y)


def _run(cfg, solver, monkeypatch, yields=False):
    """run_ode with ``solver`` as the DOP853 integrator: (result, times, observables, attributes,
    number of integrator calls). Without ``yields`` the wall-time yield never fires (the two
    runs' chunks are then the same), with it every StepYield.EVERY steps."""
    calls = []

    def counted(*args, **kw):
        calls.append(args[1])
        return solver(*args, **kw)

    monkeypatch.setitem(ode.SOLVERS, "DOP853", counted)
    monkeypatch.setattr(ode, "CHUNK_SECONDS", 1e9)
    monkeypatch.setattr(ode, "_Yield", StepYield if yields else _YIELD)
    sink = MemoryWriter()
    res = ode.run_ode(cfg, sample_times(cfg.record, cfg.t_end), sink)
    data = {k: np.concatenate(v) for k, v in sink.values.items()}
    return res, np.concatenate(sink.times), data, sink.attrs, len(calls)


@pytest.mark.parametrize("case", ["fig1", "collapse"])
def test_ode_model_as_scipy(case, monkeypatch):
    """The fig. 1 model to t = 1e6, and a collapse (T2 = 0.8, alpha = 0.95: finite-time collapse
    of the colder side near t = 4.7e4): every observable, the stop and the attributes as with
    scipy's DOP853, to the last bit."""
    kw = dict(FIG1) if case == "fig1" else dict(FIG1, T2=0.8, alpha=0.95)
    cfg = from_dict(kw)
    ref = _run(cfg, solve_ivp, monkeypatch)
    ours = _run(cfg, ode_solver.solve, monkeypatch)
    assert ours[0].stop_reason == ("t_end" if case == "fig1" else "collapse")
    assert np.array_equal(ref[1], ours[1])
    for key, a in ref[2].items():
        assert np.array_equal(a, ours[2][key]), key
    assert ref[3] == ours[3]
    if case == "collapse":
        assert ours[3]["collapse_side"] == "right" and ours[3]["collapse_kind"] == "finite-time"
        assert ours[3]["collapse_time_extrapolated"] == pytest.approx(ours[3]["collapse_time"], rel=1e-6)


def test_wall_time_yield_restarts_within_tolerance(monkeypatch):
    """With the wall-time budget spent every few steps, the calls end at the yield event:
    the run is the same as scipy's under the same yields (bit for bit), and agrees with the
    unyielded run to the integration tolerance."""
    cfg = from_dict(dict(FIG1, t_end=2e4))
    monkeypatch.setattr(StepYield, "EVERY", 3)
    plain = _run(cfg, ode_solver.solve, monkeypatch)
    ours = _run(cfg, ode_solver.solve, monkeypatch, yields=True)
    ref = _run(cfg, solve_ivp, monkeypatch, yields=True)
    assert ours[0].stop_reason == "t_end" and np.array_equal(ours[1], plain[1])
    assert ours[4] > plain[4] + 20  # the yields happened: more calls than chunks
    for key, a in ref[2].items():
        assert np.array_equal(a, ours[2][key]), key
    x, x_plain = ours[2]["piston/position"], plain[2]["piston/position"]
    assert np.max(np.abs(x - x_plain) / np.abs(x_plain - cfg.Lx / 2).max()) < 1e-8
    for key in ("left/temperature", "right/temperature"):
        assert np.allclose(ours[2][key], plain[2][key], rtol=1e-9, atol=0), key


def test_yield_event_fires_at_the_first_step():
    yielder = StepYield(None)
    yielder.reset(0.2, 0.0)
    yielder.EVERY = 1
    res = ode_solver.solve(oscillator, (0.0, 10.0), [0.0, 1.0], t_eval=[0.0, 5.0, 10.0],
                           events=[yielder], rtol=1e-8, atol=1e-10)
    assert res.status == 1 and res.t_events[0].size == 1
    assert res.t_events[0][0] == yielder.t_mark == yielder.h > 0
    assert np.allclose(res.y_events[0][0], yielder.y_last, rtol=0, atol=1e-15)  # interpolant at the step's end
    assert list(res.t) == [0.0]


def test_stiffness_fallback_uses_scipys_radau(monkeypatch):
    """With the stiffness threshold at 0 every yield switches the chunk to Radau (scipy, imported
    when needed): the run counts the switches and agrees with the pure DOP853 run."""
    cfg = from_dict(dict(FIG1, t_end=300.0, record=dict(per_decade=20, t_min=1.0)))
    plain = _run(cfg, ode_solver.solve, monkeypatch)
    monkeypatch.setattr(ode, "_STIFF_HRHO", 0.0)
    fb = _run(cfg, ode_solver.solve, monkeypatch, yields=True)
    assert fb[3]["stiff_switches"] >= 1 and "stiff_switches" not in plain[3]
    assert np.allclose(fb[2]["piston/position"], plain[2]["piston/position"], rtol=1e-8, atol=0)


def test_dispatch_dop853_ours_the_others_scipys():
    assert ode._solver("DOP853") is ode_solver.solve
    for method in ("RK45", "Radau", "BDF", "LSODA"):
        assert ode._solver(method) is solve_ivp, method


def test_bad_calls_are_refused():
    with pytest.raises(ValueError, match="DOP853 only"):
        ode_solver.solve(oscillator, (0.0, 1.0), [0.0, 1.0], method="RK45")
    with pytest.raises(ValueError, match="forward"):
        ode_solver.solve(oscillator, (1.0, 0.0), [0.0, 1.0])
    with pytest.raises(ValueError, match="first_step"):
        ode_solver.solve(oscillator, (0.0, 1.0), [0.0, 1.0], first_step=2.0)
    same = ode_solver.solve(oscillator, (0.0, 0.0), [0.0, 1.0], t_eval=[0.0])
    assert same.status == 0 and np.array_equal(same.y, [[0.0], [1.0]])
