"""model = "langevin": the stochastic piston (docs/theory.md §9)."""

import dataclasses
import json
import math

import h5py
import numpy as np
import pytest
from click.testing import CliRunner
from scipy.integrate import solve_ivp

from piston_cli import config, kinetics, langevin, ode, theory
from piston_cli.cli import main
from piston_cli.md.sink import MemoryWriter
from piston_cli.sampling import sample_times


def _cfg(**kw):
    base = dict(model="langevin", N1=100, N2=100, alpha=1.0, M=2000.0, Lx=100.0, Ly=50.0, T1=1.0, T2=1.0,
                t_end=1e4, seed=3)
    for k, v in kw.items():
        if isinstance(v, dict):
            base.setdefault(k, {}).update(v)
        else:
            base[k] = v
    return config.from_dict(base)


def _run(cfg, times=None):
    s = MemoryWriter()
    times = sample_times(cfg.record, cfg.t_end, 0.0) if times is None else times
    r = langevin.run_langevin(cfg, times, s)
    return r, s.time, {k: s[k] for k in s.values}, s.attrs


def test_jitted_closure_is_the_ode_closure():
    for eta in (0.0, 0.1, 0.5, 0.79, 0.85, 0.9, 1.2):
        assert langevin.henderson_Z_jit(eta) == pytest.approx(ode.henderson_Z(eta), rel=1e-15)
        assert langevin.henderson_g_jit(eta) == pytest.approx(ode.henderson_g(eta), rel=1e-15)
    for closure in ("ideal", "enskog"):
        p = langevin.params_from_config(_cfg(langevin=dict(closure=closure)))
        P = langevin.kernel_params(p, 0.05)
        X, E = 37.0, 80.0
        F, gam, kappa = langevin._gas(P, 0, X, E)
        T = E / 100
        F1, _ = ode._forces_vec(p, np.array([X]), np.array([100 - X]), np.array([X - p.s1]), np.array([100 - X - p.s2]),
                                np.array([T]), np.array([T]))
        assert F == pytest.approx(F1[0], rel=1e-14)
        assert gam == pytest.approx(kinetics.friction_from_force(F, T), rel=1e-14)
        g = ode.henderson_g(p.k1 / X) if closure == "enskog" else 1.0
        zeta = p.A * p.dissipation * (100 / (X * 50)) * g * math.sqrt(T)  # physics.md 5
        assert kappa * E ** 1.5 == pytest.approx(zeta * E, rel=1e-14)
        # an inelastic face (alpha_p = [0.6, 0.9]): kappa is the ODE's zeta, face term included
        p = langevin.params_from_config(_cfg(alpha=0.9, alpha_p=[0.6, 0.9], langevin=dict(closure=closure)))
        P = langevin.kernel_params(p, 0.05)
        X2, E2 = 100 - X, 30.0
        *_, z1, z2 = ode._CLOSURES[closure](p, X, X2, X - p.s1, X2 - p.s2, E / 100, E2 / 100)
        assert langevin._gas(P, 0, X, E)[2] * E ** 1.5 == pytest.approx(z1 * E, rel=1e-13)
        assert langevin._gas(P, 1, X2, E2)[2] * E2 ** 1.5 == pytest.approx(z2 * E2, rel=1e-13)
        assert z1 > ode._CLOSURES[closure](dataclasses.replace(p, alpha_p=(1.0, 1.0)), X, X2, X - p.s1, X2 - p.s2,
                                           E / 100, E2 / 100)[4] * 1.2


@pytest.mark.timeout(300)
@pytest.mark.parametrize("kw", [dict(), dict(langevin=dict(closure="enskog")), dict(v0=0.05, T2=0.5, N2=60),
                                dict(alpha=0.8, stop=dict(wall_distance=3.0), t_end=1e6),
                                dict(alpha_p=[1.0, 0.8]), dict(alpha=0.9, alpha_p=0.7, langevin=dict(closure="enskog"))])
def test_energy_is_conserved_along_each_path(kw):
    """Gas + piston (+ dissipated) energy at every sample, to rounding: the noise's energy comes from the gases."""
    r, t, o, attrs = _run(_cfg(**kw))
    E = o["energy/kinetic"] + o["energy/piston"] + o["energy/dissipated"]
    assert np.max(np.abs(E / E[0] - 1)) < 1e-12
    assert np.all(np.diff(o["energy/dissipated"]) >= 0)
    assert np.std(o["piston/velocity"][1:]) > 0  # it is noisy
    lossy = kw.get("alpha", 1.0) < 1 or "alpha_p" in kw  # a face's loss is dissipated energy too
    assert (o["energy/dissipated"][-1] > 1e-3 * E[0]) == lossy


@pytest.mark.timeout(300)
def test_reservoir_work_closes_the_balance():
    cfg = _cfg(N2=0, P2=0.05, alpha=1.0, t_end=3e3)
    r, t, o, attrs = _run(cfg)
    E = o["energy/kinetic"] + o["energy/piston"] + cfg.P2 * cfg.Ly * (o["piston/position"] - cfg.x0)
    assert np.max(np.abs(E / E[0] - 1)) < 1e-12


def _mean_rhs(p):
    """The noise-free model (mean forces and friction, no piston temperature) in physical variables."""
    def f(t, y):
        X, V, E1, E2 = y
        T1, T2 = E1 / p.N1, E2 / p.N2
        F1, F2, _, _, z1, z2 = ode.closure_ideal(p, X, p.Lx - X, X, p.Lx - X, T1, T2)
        g1, g2 = kinetics.friction_from_force(F1, T1, p.m), kinetics.friction_from_force(F2, T2, p.m)
        return [V, (F1 - F2 - (g1 + g2) * V) / p.M, -F1 * V + g1 * V * V - z1 * E1, F2 * V + g2 * V * V - z2 * E2]
    return f


@pytest.mark.timeout(300)
def test_step_halving_shows_second_order_over_decades():
    """Without noise the splitting is a second-order integrator of the mean equations; with the
    step following the rates, the error stays small up to t = 1e5 (T falls by 1e-4)."""
    cfg = _cfg(alpha=0.95, v0=0.05, T2=0.8)
    p = langevin.params_from_config(cfg)
    times = np.concatenate([[0.0], np.logspace(0, 5, 11)])
    y0 = [cfg.x0, cfg.v0, cfg.N1 * cfg.T1, cfg.N2 * cfg.T2]
    ref = solve_ivp(_mean_rhs(p), (0, times[-1]), y0, method="DOP853", t_eval=times, rtol=1e-12, atol=1e-14)
    errs = []
    for h in (0.04, 0.02, 0.01):
        S = np.array([0.0, cfg.x0, cfg.v0, y0[2], y0[3], 0.0])
        out = np.zeros((5, times.size))
        Z = np.zeros(1 << 22)
        status, i, kz = langevin._advance(S, langevin.kernel_params(p, h), times, 1, out, Z, 0, times.size)
        assert status == 0 and i == times.size
        errs.append(np.max(np.abs(out[0, 1:] - ref.y[0, 1:])) / (cfg.Lx / 2))
    r1, r2 = errs[0] / errs[1], errs[1] / errs[2]
    assert 3.0 < r1 < 5.0 and 3.0 < r2 < 5.0, errs
    assert errs[1] < 1e-5  # measured 1.4e-6 of Lx/2 over five decades


@pytest.mark.timeout(900)
@pytest.mark.parametrize("closure", ["ideal", "enskog"])
def test_equilibrium_at_alpha_1(closure):
    """alpha = 1, fig. 1 box: the long-time variance of X is the equilibrium one (point disks:
    X/Lx ~ Beta(N+1, N+1), var X = 12.32; with the excluded area, docs/theory.md T7.9: 10.43),
    and M <V^2> = T. Heat crosses the piston in ~ N M / gamma ~ 6e4, so samples start at 3e5;
    32 paths to 1e6 give ~ 3 % statistical error; tolerance 8 %."""
    _, exact = kinetics.equilibrium_position(100, 100, 100.0, 50.0, 1.0, closure)
    xs, vs, Ts = [], [], []
    for seed in range(32):
        cfg = _cfg(seed=seed, t_end=1e6, record=dict(dt=2000.0, per_decade=1), langevin=dict(step=0.1, closure=closure))
        r, t, o, _ = _run(cfg)
        keep = t >= 3e5
        xs.append(o["piston/position"][keep])
        vs.append(o["piston/velocity"][keep])
        Ts.append(o["left/temperature"][keep])
    x, v = np.concatenate(xs), np.concatenate(vs)
    assert np.var(x) == pytest.approx(exact, rel=0.08)
    assert cfg.M * np.mean(v * v) == pytest.approx(np.mean(np.concatenate(Ts)), rel=0.05)


def test_equilibrium_position_formula():
    """T7.9: point disks give the Beta variance; the excluded area narrows it."""
    m, v = kinetics.equilibrium_position(100, 100, 100.0, 50.0, 1.0, "ideal")
    assert m == pytest.approx(50.0, abs=1e-9) and v == pytest.approx(100.0**2 / (4 * 203), rel=1e-6)
    m, v = kinetics.equilibrium_position(30, 60, 100.0, 50.0, 1.0, "ideal")
    a, b = 31, 61  # Beta(N1 + 1, N2 + 1)
    assert m == pytest.approx(100 * a / (a + b), rel=1e-6)
    assert v == pytest.approx(1e4 * a * b / ((a + b) ** 2 * (a + b + 1)), rel=1e-5)
    assert kinetics.equilibrium_position(100, 100, 100.0, 50.0, 1.0, "enskog")[1] == pytest.approx(10.43, abs=0.01)


def test_config_errors():
    for kw, msg in [(dict(langevin=dict(step=0.0)), "langevin.step = 0.0: outside the allowed range (0, 0.5]"),
                    (dict(langevin=dict(step=0.7)), "langevin.step = 0.7"),
                    (dict(langevin=dict(closure="hard")), "langevin.closure = 'hard': must be one of"),
                    (dict(langevin=dict(stepp=0.1)), "unknown key 'langevin.stepp'"),
                    (dict(langevin=dict(friction_scale=-1.0)), "langevin.friction_scale = -1.0: outside the allowed range [0, 100]"),
                    (dict(M="inf"), 'M = "inf" with model = "langevin"')]:
        with pytest.raises(config.ConfigError, match=None) as e:
            _cfg(**kw)
        assert msg in str(e.value) and "\n" not in str(e.value)


@pytest.mark.timeout(600)
def test_cli_run_sweep_stats_compare_plot(tmp_path):
    """The langevin runs go through run, sweep, stats, compare and plot unchanged."""
    cfgp = tmp_path / "scene.toml"
    cfgp.write_text((
        'model = "md"\nN1 = 100\nN2 = 100\nalpha = 0.85\nM = 2000.0\nLx = 100.0\nLy = 50.0\nT1 = 1.0\nT2 = 1.0\n'
        't_end = 1.0e6\nseed = 1\n[record]\nper_decade = 100\nt_min = 1.0\n[stop]\nwall_distance = 3.0\n'))
    cli = CliRunner()
    out = tmp_path / "one.h5"
    r = cli.invoke(main, ["run", str(cfgp), "--model", "langevin", "-o", str(out), "-q"], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    with h5py.File(out, "r") as f:
        assert f["parameters"].attrs["model"] == "langevin"
        assert f["parameters"].attrs["stop_reason"] in ("wall_distance", "t_end")
        x = f["observables/piston/position/value"][:]
    assert x[0] == 50.0 and np.all((x > 0) & (x < 100))
    d = tmp_path / "sweep"
    r = cli.invoke(main, ["sweep", str(cfgp), "--set", 'model="langevin"', "--seeds", "8", "-o", str(d),
                          "--workers", "1"], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    r = cli.invoke(main, ["stats", str(d), "--wall-distance", "3", "--json"], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    st = json.loads(r.output)
    pt = st["points"][0]
    assert pt["completed"] == 8 and pt["collapsed"] >= 4 and pt["left"] + pt["right"] == pt["collapsed"]
    r = cli.invoke(main, ["compare", str(out), str(out)], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    assert "langevin" in r.output
    r = cli.invoke(main, ["plot", str(out), "-o", str(tmp_path / "q.png")], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    assert (tmp_path / "q.png").stat().st_size > 0


class _Null:
    def append(self, t, obs):
        self.x_last = obs["piston/position"][-1]
        self.t_last = t[-1]

    def set_attrs(self, **a):
        pass


@pytest.mark.timeout(600)
def test_fig2b_ensemble_side_and_documented_collapse_times():
    """The fig2b scene, 128 realizations in-process: P(left) with its 95 % interval contains
    0.5, and the median collapse time (3 sigma from a wall) stays at the value docs/accuracy.md
    reports for the kinetic coefficients (6.35e4 from 256 runs; MD 3.83e4), within the noise."""
    from piston_cli.stats import wilson_interval

    cfg0 = config.load_config("fig2b", ['model="langevin"'])
    times = sample_times(cfg0.record, cfg0.t_end, 0.0)
    side, tc = [], []
    for seed in range(128):
        s = _Null()
        r = langevin.run_langevin(cfg0.replace(seed=1000 + seed), times, s)
        if r.stop_reason == "wall_distance":
            side.append(s.x_last < cfg0.Lx / 2)
            tc.append(r.t_final)
    lo, hi = wilson_interval(sum(side), len(side))
    assert lo < 0.5 < hi
    assert len(tc) > 100
    assert 4.5e4 < np.median(tc) < 9e4


def test_inelastic_face_cools_elastic_gases_by_the_closed_form():
    """alpha = 1, alpha_p = 0.8 on both faces, a piston too heavy to move (M = 1e12): each gas
    cools only through its face, T(t) = T0 (1 + c sqrt(T0) t / 2)^-2 (docs/theory.md §10), as in
    the ODE. The cooling step is exact at fixed X, so the match is to rounding of X's motion."""
    times = np.concatenate([[0.0], np.logspace(0, 4, 9)])
    cfg = _cfg(alpha_p=0.8, M=1e12, t_end=1e4)
    r, t, o, _ = _run(cfg, times)
    T = theory.piston_cooling_temperature(t, 1.0, 0.8, 50.0)
    assert T[-1] < 0.1  # a tenfold cooling
    assert np.max(np.abs(o["left/temperature"] / T - 1)) < 1e-6
    assert np.max(np.abs(o["right/temperature"] / T - 1)) < 1e-6


def test_asymmetric_piston_drifts_as_the_ode():
    """Elastic gases, faces alpha_p = [1, 0.8] (the asymmetric_piston scene): every path drifts
    right, towards the gas that cools through its face, and the ensemble mean X(t) of 32 paths
    follows the ODE with the piston's friction (the model's mean equations, docs/theory.md §8)
    within 4 standard errors at every sample up to t = 1500 (measured at most 2.0)."""
    times = np.concatenate([[0.0], np.linspace(100, 1500, 15)])
    for closure in ("ideal", "enskog"):
        base = dict(alpha_p=[1.0, 0.8], t_end=1500.0, langevin=dict(closure=closure))
        X = []
        for seed in range(32):
            r, t, o, _ = _run(_cfg(seed=seed, **base), times)
            assert r.stop_reason == "t_end"
            X.append(o["piston/position"])
        X = np.array(X)
        assert np.all(X[:, -1] > 80.0)
        s = MemoryWriter()
        ode.run_ode(_cfg(model="ode", ode=dict(closure=closure, piston_friction=True), **base), times, s)
        x_ode = np.asarray(s["piston/position"])
        se = X.std(axis=0, ddof=1)[1:] / math.sqrt(len(X))
        assert np.max(np.abs(X.mean(axis=0)[1:] - x_ode[1:]) / se) < 4.0
