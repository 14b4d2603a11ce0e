"""Configuration schema: defaults, validation ranges, --set overrides, TOML round trip."""

import math
import tomllib

import numpy as np
import pytest

from piston_cli import config as C
from piston_cli.errors import ConfigError
from piston_cli.sampling import sample_times

BASE = dict(N1=100, N2=100, alpha=0.99, M=2000.0, Lx=100.0, Ly=50.0, T1=1.0, T2=1.0, t_end=1e7)


def make(**kw):
    d = dict(BASE)
    d.update(kw)
    return C.from_dict(d)


def test_defaults_resolved():
    cfg = make()
    assert cfg.model == "md"
    assert cfg.x0 == 50.0 and cfg.v0 == 0.0 and cfg.sigma == 1.0 and cfg.m == 1.0
    assert cfg.P2 is None and cfg.F2 is None
    assert cfg.record.per_decade == C.DEFAULT_PER_DECADE and cfg.record.dt is None
    assert cfg.ode.closure == "ideal" and cfg.md.tc == 1e-4


def test_mass_inf_string_and_float():
    assert math.isinf(make(M="inf").M) and make(M="inf").fixed_piston
    assert math.isinf(make(M=math.inf).M)


def test_toml_round_trip_is_exact():
    cfg = make(M="inf", record={"dt": 10.0, "snapshots": [1e6, 0.0]}, ode={"closure": "enskog"})
    text = C.to_toml(cfg)
    again = C.from_dict(tomllib.loads(text))
    assert again == cfg
    assert C.config_hash(again) == C.config_hash(cfg)
    assert again.record.snapshots == (0.0, 1e6)  # sorted
    assert C.config_hash(make(seed=2)) != C.config_hash(make(seed=1))


@pytest.mark.parametrize(
    "kw, fragment",
    [
        (dict(alpah=0.9), "did you mean 'alpha'"),
        (dict(N1="100"), "N1 = '100': must be an integer"),
        (dict(N1=1.5), "N1 = 1.5: must be an integer"),
        (dict(N1=100.0), "write 100"),
        (dict(N2=-1), "N2 = -1: must be a non-negative integer"),
        (dict(alpha=0.0), "alpha = 0.0: outside the allowed range (0, 1]"),
        (dict(alpha=1.2), "alpha = 1.2: outside the allowed range (0, 1]"),
        (dict(alpha=True), "alpha = True: must be a number"),
        (dict(Lx=0.0), "Lx = 0.0: must be positive"),
        (dict(Ly=-5.0), "Ly = -5.0: must be positive"),
        (dict(T1=-1.0), "T1 = -1.0: must be positive"),
        (dict(M=0.0), "M = 0.0: must be positive"),
        (dict(M="heavy"), "must be a positive number or \"inf\""),
        (dict(m=0.0), "m = 0.0: must be positive"),
        (dict(sigma=-1.0), "sigma = -1.0"),
        (dict(t_end=0.0), "t_end = 0.0"),
        (dict(x0=0.0), "x0 = 0.0: piston outside the box"),
        (dict(x0=100.0), "x0 = 100.0: piston outside the box"),
        (dict(x0=150.0), "allowed range (0, Lx)"),
        (dict(N1=5000), "N1 = 5000: area fraction"),
        (dict(P2=0.01), "P2 = 0.01 with N2 = 100"),
        (dict(N2=0, P2=0.01, M="inf"), "fixed piston"),
        (dict(N2=0, P2=-1.0), "P2 = -1.0: must be positive"),
        (dict(seed=-3), "seed = -3"),
        (dict(model="pde"), "model = 'pde': must be one of"),
        (dict(record={"dt": -1.0}), "record.dt = -1.0"),
        (dict(record={"per_decade": 0}), "record.per_decade = 0"),
        (dict(record={"snapshots": [2e7]}), "record.snapshots[0] = 2e+07"),
        (dict(record={"snapshot": [1.0]}), "did you mean 'snapshots'"),
        (dict(ode={"closure": "vdw"}), "ode.closure = 'vdw'"),
        (dict(ode={"rtol": 0.5}), "ode.rtol = 0.5"),
        (dict(md={"tc": -1.0}), "md.tc = -1"),
        (dict(md={"engine": "slow"}), "md.engine = 'slow': must be one of 'fast', 'reference'"),
        (dict(stop={"temperature_ratio": 2.0}), "stop.temperature_ratio = 2.0"),
        (dict(stop={"wall_distance": 0.0}), "stop.wall_distance = 0.0"),
        (dict(recrod={"dt": 1.0}), "unknown table [recrod] (did you mean 'record'?)"),
        (dict(alpha_p=0.0), "alpha_p = 0.0: outside the allowed range (0, 1]"),
        (dict(alpha_p=1.2), "alpha_p = 1.2: outside the allowed range (0, 1]"),
        (dict(alpha_p=[1.0, -0.5]), "alpha_p[1] = -0.5: outside the allowed range (0, 1]"),
        (dict(alpha_p=[0.9, 0.8, 0.7]), "alpha_p = [0.9, 0.8, 0.7]: one number, or two"),
        (dict(alpha_p="soft"), "alpha_p = 'soft': must be a number"),
        (dict(alpha_p=[0.9, "x"]), "alpha_p[1] = 'x': must be a number"),
    ],
)
def test_bad_values_name_key_and_range(kw, fragment):
    with pytest.raises(ConfigError) as err:
        make(**kw)
    msg = str(err.value)
    assert fragment in msg
    assert "\n" not in msg


def test_missing_required_key():
    d = dict(BASE)
    del d["alpha"]
    with pytest.raises(ConfigError, match="missing required key 'alpha'"):
        C.from_dict(d)


def test_packing_limit_is_the_placement_limit():
    # 0.75 area fraction fits, just above does not.
    n_max = int(C.MAX_INITIAL_AREA_FRACTION * 50 * 50 / (math.pi / 4))
    make(N1=n_max)
    with pytest.raises(ConfigError, match="at most"):
        make(N1=n_max + 2)


def test_overrides_dotted_and_bare_strings(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text("\n".join(f"{k} = {v!r}" if not isinstance(v, str) else f'{k} = "{v}"' for k, v in BASE.items()))
    cfg = C.load_config(p, ["alpha=0.95", 'ode.closure="enskog"', "model=ode", "record.dt=5", "M=inf"])
    assert cfg.alpha == 0.95 and cfg.ode.closure == "enskog" and cfg.model == "ode"
    assert cfg.record.dt == 5.0 and math.isinf(cfg.M)
    with pytest.raises(ConfigError, match="expected KEY=VALUE"):
        C.load_config(p, ["alpha"])
    with pytest.raises(ConfigError, match="unknown table"):
        C.load_config(p, ["foo.bar=1"])


def test_malformed_toml_reports_line(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("N1 = 100\nN2 = = 3\n")
    with pytest.raises(ConfigError, match="line 2"):
        C.load_config(p)


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="no such configuration file"):
        C.load_config(tmp_path / "nope.toml")


def test_sample_grid_union_sorted_and_bounded():
    rec = C.RecordConfig(dt=250.0, per_decade=10, t_min=1.0)
    t = sample_times(rec, 1000.0)
    assert t[0] == 0.0 and t[-1] == 1000.0
    assert (t[1:] > t[:-1]).all()
    assert {250.0, 500.0, 750.0} <= set(t.tolist())
    logs = t[(t > 0) & (t < 250)]
    assert len(logs) == 24  # 10**(0/10) ... 10**(23/10) = 199.5
    np_t = sample_times(C.RecordConfig(per_decade=5, t_min=1.0), 1e7)
    assert len(np_t) == 1 + 7 * 5 + 1


def test_t_start_is_ode_only_and_bounded():
    assert make(model="ode", t_start=10.0).t_start == 10.0
    with pytest.raises(ConfigError, match="only the ODE model"):
        make(t_start=10.0)
    with pytest.raises(ConfigError, match=r"t_start = 1e\+07: allowed range"):
        make(model="ode", t_start=1e7)
    t = sample_times(C.RecordConfig(per_decade=10, t_min=1.0), 1000.0, t_start=5.0)
    assert t[0] == 5.0 and t[-1] == 1000.0 and (np.diff(t) > 0).all()
    full = sample_times(C.RecordConfig(per_decade=10, t_min=1.0), 1000.0)
    assert set(t[1:]) == set(full[full > 5.0])  # the same grid, cut at t_start


def test_sync_interval_auto_grows_with_N_and_explicit_values_are_kept():
    from piston_cli.md.engine import sync_interval

    assert make().md.sync_events is None and "sync_events" not in C.to_toml(make())
    assert sync_interval(make()) == 1 << 20
    big = make(N1=300_000, N2=300_000, Lx=2000.0, Ly=1000.0)
    assert sync_interval(big) == 16 * 600_000
    assert sync_interval(make(md={"sync_events": 1 << 20})) == 1 << 20
    assert sync_interval(big.replace(md=C.MdConfig(sync_events=1 << 20))) == 1 << 20
    with pytest.raises(ConfigError, match="md.sync_events = 10"):
        make(md={"sync_events": 10})


def test_md_engine_default_and_reference():
    """md.engine defaults to "fast" and is left out of the canonical text then (a fast run's
    hash and checkpoints are what they were before the key existed); "reference" round-trips."""
    fast, ref = make(), make(md={"engine": "reference"})
    assert fast.md.engine == "fast" and "engine" not in C.to_toml(fast)
    assert 'engine = "reference"' in C.to_toml(ref)
    assert C.from_dict(tomllib.loads(C.to_toml(ref))) == ref
    assert C.config_hash(fast) != C.config_hash(ref)


def test_alpha_p_default_one_or_two_faces():
    """alpha_p: (1, 1) by default and then left out of the canonical text (a run's hash is what
    it was before the key existed); one number sets both faces; [left, right] round-trips."""
    default, both, faces = make(), make(alpha_p=0.9), make(alpha_p=[1, 0.8])
    assert default.alpha_p == (1.0, 1.0) and default.piston_elastic
    assert "alpha_p" not in C.to_toml(default)
    assert both.alpha_p == (0.9, 0.9) and "alpha_p = 0.9\n" in C.to_toml(both)
    assert faces.alpha_p == (1.0, 0.8) and "alpha_p = [1.0, 0.8]" in C.to_toml(faces)
    assert not faces.piston_elastic
    for cfg in (both, faces):
        assert C.from_dict(tomllib.loads(C.to_toml(cfg))) == cfg
    assert make(alpha_p=[1, 1]) == default
    data = C.apply_overrides({"alpha_p": 0.5}, ["alpha_p=[0.7, 0.6]"])
    assert data["alpha_p"] == [0.7, 0.6]
