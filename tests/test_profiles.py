"""Hydrodynamic profiles (record.profiles, md/profiles.py): the binning's physics on synthetic
states, and what an MD run writes (both engines)."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from piston_cli.config import from_dict
from piston_cli.errors import ConfigError
from piston_cli.md import engine
from piston_cli.md import profiles as P
from piston_cli.md.sink import MemoryWriter, run_in_memory
from piston_cli.observables import MD
from piston_cli.runtime import RunControl

from cli_in import invoke

BOX = dict(N1=30, N2=20, alpha=0.9, M=40.0, Lx=24.0, Ly=12.0, T1=1.0, T2=0.6, t_end=100.0, seed=4)


def _cfg(**record):
    return from_dict({**BOX, "record": {"dt": 2.0, **record}})


def test_uniform_state_bins_to_uniform_density():
    cfg = _cfg(profiles=10)
    X, N = 9.3, 400
    lo, hi = P.accessible(0, X, cfg.Lx, cfg.sigma)
    x = lo + (np.arange(N) + 0.5) * (hi - lo) / N  # 40 centres in each bin
    d, T, u = P.bin_chamber(x, np.zeros(N), np.ones(N), lo, hi, 10, cfg.m, cfg.Ly)
    np.testing.assert_allclose(d, N / ((X - cfg.sigma) * cfg.Ly), rtol=1e-13)
    np.testing.assert_allclose(T, 0.5, rtol=1e-13)  # m v_y^2 / 2 with v_y = 1
    np.testing.assert_array_equal(u, 0.0)


def test_counts_sum_to_N_and_density_integrates_to_N():
    cfg = _cfg(profiles=7)
    rng = np.random.default_rng(1)
    X = 10.0
    side = np.repeat([0, 1], [cfg.N1, cfg.N2])
    x = np.where(side == 0, rng.uniform(0.5, X - 0.5, side.size), rng.uniform(X + 0.5, cfg.Lx - 0.5, side.size))
    x[0], x[-1] = 0.5, cfg.Lx - 0.5  # centres on the outer edges go to the end bins
    vx, vy = rng.normal(size=(2, side.size))
    prof = P.bin_state(x, vx, vy, side, X, cfg, 7)
    for s, name in enumerate(P.SIDES):
        n = P.counts(prof[f"profiles/{name}/density"], X, cfg, s)
        np.testing.assert_allclose(n, np.round(n), atol=1e-9)  # whole disks per bin
        assert n.sum() == pytest.approx((cfg.N1, cfg.N2)[s], rel=1e-13)
        lo, hi = P.accessible(s, X, cfg.Lx, cfg.sigma)
        # the density integrated over the chamber's strip (width l/B, height Ly) is N_i
        integral = np.sum(prof[f"profiles/{name}/density"]) * (hi - lo) / 7 * cfg.Ly
        assert integral == pytest.approx((cfg.N1, cfg.N2)[s], rel=1e-13)


def test_maxwellian_state_has_its_temperature_and_flow_in_every_bin():
    rng = np.random.default_rng(7)
    N, T, u0, m, B = 200_000, 1.7, 0.4, 2.0, 5
    x = rng.uniform(0.5, 19.5, N)
    vx = u0 + rng.normal(scale=np.sqrt(T / m), size=N)
    vy = rng.normal(scale=np.sqrt(T / m), size=N)
    d, Tb, ub = P.bin_chamber(x, vx, vy, 0.5, 19.5, B, m, 10.0)
    # 40000 disks per bin: T to 1/sqrt(N_b) relative (2 degrees of freedom), u to sqrt(T/(m N_b))
    nb = N / B
    assert np.all(np.abs(Tb / T - 1) < 4 / np.sqrt(nb))
    assert np.all(np.abs(ub - u0) < 4 * np.sqrt(T / m / nb))
    # the chamber temperature of P2 (flow included) from the profiles
    cfg = from_dict({**BOX, "m": m, "Lx": 40.0, "Ly": 10.0})
    Tc = P.chamber_temperature(d, Tb, ub, 20.0, cfg, 0)
    assert Tc == pytest.approx(0.5 * m * np.mean(vx**2 + vy**2), rel=1e-12)


def test_empty_bins_are_nan():
    d, T, u = P.bin_chamber(np.array([0.6, 0.7]), np.ones(2), np.ones(2), 0.5, 10.5, 4, 1.0, 5.0)
    assert d[0] > 0 and np.all(d[1:] == 0)
    assert T[0] == pytest.approx(0.5) and np.all(np.isnan(T[1:])) and np.all(np.isnan(u[1:]))


def _run(tmp_path, name, engine="fast", stop="max_events = 800", t_end=BOX["t_end"], **record):
    toml = "\n".join(f"{k} = {v}" for k, v in {**BOX, "t_end": t_end}.items())
    rec = "\n".join(f"{k} = {v}" for k, v in {"dt": 0.5, "snapshots": "[0.0, 2.25, 5.1]", **record}.items())
    (tmp_path / f"{name}.toml").write_text(f"{toml}\n[record]\n{rec}\n[md]\nengine = \"{engine}\"\n"
                                           f"[stop]\n{stop}\n")
    r = invoke(tmp_path, "run", f"{name}.toml", "-o", f"{name}.h5")
    assert r.exit_code == 0, r.output
    return h5py.File(tmp_path / f"{name}.h5", "r")


def _datasets(g, prefix=""):
    """Every dataset path, hard links included (visititems visits a linked object once)."""
    out = set()
    for k, o in g.items():
        out |= _datasets(o, f"{prefix}{k}/") if isinstance(o, h5py.Group) else {prefix + k}
    return out


def test_md_run_writes_profiles_consistent_with_the_chamber_temperatures(tmp_path):
    from piston_cli.config import load_config

    B = 6
    with _run(tmp_path, "on", profiles=B) as f, _run(tmp_path, "off") as g:
        cfg = load_config(tmp_path / "on.toml", [])
        n = f["observables/piston/position/value"].shape[0]
        t = f["observables/piston/position/time"][()]
        assert f["parameters"].attrs["stop_reason"] == "max_events"  # the extra sample at the stop
        assert n > 10 and t[-1] % 0.5 != 0  # ... which is not on the grid
        X = f["observables/piston/position/value"][()]
        for s, side in enumerate(P.SIDES):
            rows = {q: f[f"observables/profiles/{side}/{q}/value"][()] for q in P.FIELDS}
            for q, v in rows.items():
                assert v.shape == (n, B), q
                assert np.array_equal(f[f"observables/profiles/{side}/{q}/time"][()], t)
            edges = f[f"observables/profiles/{side}/edges"]
            np.testing.assert_array_equal(edges[()], np.linspace(0, 1, B + 1))
            assert "xi" in edges.attrs["coordinate"]
            counts = P.counts(rows["density"], X, cfg, s)
            np.testing.assert_allclose(counts.sum(axis=1), (cfg.N1, cfg.N2)[s], rtol=1e-12)
            Tc = P.chamber_temperature(rows["density"], rows["temperature"], rows["velocity"], X, cfg, s)
            Trec = f[f"observables/{side}/temperature/value"][()]
            np.testing.assert_allclose(Tc, Trec, rtol=1e-11)
        # profiles on change nothing else: the same samples, frames and datasets besides them
        assert _datasets(f) - _datasets(g) == {f"observables/profiles/{s}/{q}/{d}" for s in P.SIDES
                                               for q in P.FIELDS for d in ("value", "step", "time")
                                               } | {f"observables/profiles/{s}/edges" for s in P.SIDES}
        for k in _datasets(g):
            if "wall" not in k:
                assert np.array_equal(f[k][()], g[k][()]), k
        assert f["particles/disks/position/value"].shape[0] == 3
        # profiles off: the layout of a file without the key, and a configuration text without it
        obs = {k.rsplit("/", 1)[0][len("observables/"):] for k in _datasets(g) if k.startswith("observables/")}
        assert obs == set(MD)
        assert "profiles" not in g["parameters"].attrs["config"]
        assert "profiles = 6" in f["parameters"].attrs["config"]


def test_reference_engine_records_the_same_profiles(tmp_path):
    # a short run, to t_end (the engines count events differently: no max_events stop)
    kw = dict(stop="", t_end=6.0, profiles=4)
    with _run(tmp_path, "fast", **kw) as f, _run(tmp_path, "ref", engine="reference", **kw) as g:
        assert g["parameters"].attrs["md_engine"] == "reference"
        for side in P.SIDES:
            for q in P.FIELDS:
                k = f"observables/profiles/{side}/{q}/value"
                # the same trajectory to round-off over this short run (test_md_reference.py)
                np.testing.assert_allclose(f[k][()], g[k][()], rtol=1e-8, atol=1e-8, err_msg=k)


@pytest.mark.parametrize("value", [1, -2, 1001, 2.5, "true", '"10"'])
def test_bad_profiles_value_is_a_one_line_error(tmp_path, value):
    with pytest.raises(ConfigError, match=r"record\.profiles"):
        from_dict({**BOX, "record": {"profiles": value if not isinstance(value, str) else value}})
    toml = "\n".join(f"{k} = {v}" for k, v in BOX.items())
    (tmp_path / "bad.toml").write_text(f"{toml}\n[record]\nprofiles = {value}\n")
    r = invoke(tmp_path, "run", "bad.toml", "-o", "bad.h5")
    assert r.exit_code != 0
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and "record.profiles" in lines[0] and "Traceback" not in r.output
    assert not (tmp_path / "bad.h5").exists()


class _StopAfter(RunControl):
    """Stop requested after ``n`` progress polls (kernel blocks)."""

    def __init__(self, n):
        super().__init__(checkpoint_every=0.0)
        self.left = n

    def report(self, t, **info):
        self.left -= 1
        if self.left <= 0:
            self.request_stop("test")


def test_interrupted_run_resumes_to_the_same_profiles_and_frames(tmp_path, monkeypatch):
    cfg = from_dict(dict(N1=60, N2=60, alpha=0.98, M=30.0, Lx=30.0, Ly=15.0, T1=1.0, T2=1.0,
                         t_end=300.0, seed=5, md={"sync_events": 1000},
                         record={"dt": 1.0, "snapshots": [0.0, 7.25, 30.0], "profiles": 5}))
    ra, wa = run_in_memory(cfg)
    assert ra.events > 10 * 1000  # many sync points
    monkeypatch.setattr(engine, "REPORT_SECONDS", 0.0)
    monkeypatch.setattr(engine, "BLOCK_SECONDS", 1e-5)
    monkeypatch.setattr(engine, "BUFFER_SAMPLES", 3)
    wb = MemoryWriter()
    rb1, _ = run_in_memory(cfg, checkpoint_dir=tmp_path, control=_StopAfter(40), writer=wb)
    assert rb1.stop_reason == "interrupted" and 0 < rb1.t_final < cfg.t_end
    rb2, _ = run_in_memory(cfg, checkpoint_dir=tmp_path, resume=True, writer=wb)
    assert (rb2.stop_reason, rb2.n_frames, ra.n_frames) == ("t_end", 3, 3)
    assert np.array_equal(wa.time, wb.time) and set(wa.values) == set(wb.values)
    for k in wa.values:
        assert np.array_equal(wa[k], wb[k], equal_nan=True), k
    assert [fr[0] for fr in wb.frames] == [0.0, 7.25, 30.0]
