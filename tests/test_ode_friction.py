"""ode.piston_friction: the macroscopic model with the piston's friction and temperature
(docs/theory.md §8)."""

import math

import numpy as np
import pytest

from piston_cli import config, ode
from piston_cli.md.sink import MemoryWriter
from piston_cli.sampling import sample_times


def _cfg(**kw):
    base = dict(model="ode", N1=100, N2=100, alpha=1.0, M=2000.0, Lx=100.0, Ly=50.0, T1=1.0, T2=1.0,
                t_end=1e5, v0=0.05, ode=dict(piston_friction=True))
    base.update(kw)
    return config.from_dict(base)


def _run(cfg):
    s = MemoryWriter()
    r = ode.run_ode(cfg, sample_times(cfg.record, cfg.t_end, cfg.t_start), s)
    return r, s.time, {k: s[k] for k in s.values}


@pytest.mark.timeout(120)
@pytest.mark.parametrize("closure", ["ideal", "enskog"])
def test_energy_closes_at_alpha_1(closure):
    """Gas + piston mean motion + piston thermal energy (M v^2/2 + Tp/2) is conserved at alpha = 1."""
    r, t, o = _run(_cfg(ode=dict(piston_friction=True, closure=closure)))
    E = o["energy/kinetic"] + o["energy/piston"]
    assert np.max(np.abs(E / E[0] - 1)) < 1e-9
    assert np.all(o["energy/dissipated"] == 0.0)
    # the friction damps the mean motion and the piston thermalises with the gases: Tp -> T
    assert abs(o["piston/velocity"][-1]) < 1e-5
    assert o["piston/temperature"][-1] == pytest.approx(o["left/temperature"][-1], rel=1e-3)
    assert o["piston/temperature"][0] == 0.0


@pytest.mark.timeout(120)
def test_energy_with_dissipation_and_the_default_unchanged():
    """At alpha < 1 the dissipated energy closes the balance; without the option the model is eqs. 1-3."""
    r, t, o = _run(_cfg(alpha=0.9, t_end=1e4))
    E = o["energy/kinetic"] + o["energy/piston"] + o["energy/dissipated"]
    assert np.max(np.abs(E / E[0] - 1)) < 1e-9
    r0, t0, o0 = _run(_cfg(alpha=0.9, t_end=1e4, ode={}))
    r1, t1, o1 = _run(_cfg(alpha=0.9, t_end=1e4, ode=dict(piston_friction=False)))
    assert "piston/temperature" not in o0
    np.testing.assert_array_equal(o0["piston/position"], o1["piston/position"])
    assert config.to_toml(_cfg(ode={})) == config.to_toml(_cfg(ode=dict(piston_friction=False)))
    assert "piston_friction" not in config.to_toml(_cfg(ode={}))


def test_rhs_is_the_physical_form():
    """rhs in the integration variables is the chain rule of physical_rhs (central differences)."""
    p = ode.params_from_config(_cfg(alpha=0.85))
    x, v, T1, T2, Tp = 47.0, 0.013, 0.8, 1.3, 0.6
    y = ode.to_state(p, x, v, T1, T2)
    c = math.sqrt(1.0 / (1 / T1 + 1 / T2))
    y[5] = Tp / (c * c)
    f = np.array(ode.rhs(0.0, y, p))
    h = 1e-3  # units of time: x changes by 1e-5, well above rounding
    obs = lambda yy: ode.observables(p, yy.reshape(-1, 1))
    up, dn = obs(y + h * f), obs(y - h * f)
    d = {k: (up[k][0] - dn[k][0]) / (2 * h) for k in up}
    ref = ode.physical_rhs(p, x, v, T1, T2, Tp)
    assert d["piston/position"] == pytest.approx(ref[0], rel=1e-6)
    assert d["piston/velocity"] == pytest.approx(ref[1], rel=1e-6)
    assert d["left/temperature"] == pytest.approx(ref[2], rel=1e-6)
    assert d["right/temperature"] == pytest.approx(ref[3], rel=1e-6)
    assert d["piston/temperature"] == pytest.approx(ref[5], rel=1e-6)
    # the friction is the kinetic one, from each side's contact density (docs/theory.md T7.5)
    g1, g2 = ode.friction_terms(p, 100 * T1 / x, 100 * T2 / (100 - x), T1, T2)
    assert g1 == pytest.approx(2 * 100 / (x * 50) * 50 * math.sqrt(2 * T1 / math.pi), rel=1e-14)


def test_config_errors():
    with pytest.raises(config.ConfigError, match="ode.piston_friction = 1: must be true or false"):
        _cfg(ode=dict(piston_friction=1))
