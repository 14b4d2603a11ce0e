"""compare's metrics on constructed runs with known answers; collapse/onset rules; --from/--at."""

import math
from dataclasses import dataclass, field

import numpy as np
import pytest
from click.testing import CliRunner

from piston_cli.analysis.collapse import collapse_thresholds, first_collapse, onset_time, reversal
from piston_cli.analysis.compare import compare_runs, format_table
from piston_cli.cli import main
from piston_cli.config import from_dict, to_toml

SCENE = dict(N1=100, N2=100, alpha=0.95, M=2000.0, Lx=100.0, Ly=50.0, T1=1.0, T2=1.0, t_end=1e6, model="ode")


@dataclass
class FakeRun:
    time: np.ndarray
    obs: dict
    config_toml: str
    attrs: dict = field(default_factory=lambda: {"model": "ode", "status": "completed"})
    path: str = "fake"


def fake(x, T1, T2, t, **scene):
    cfg = from_dict({**SCENE, **scene})
    obs = {"piston/position": np.asarray(x, float), "piston/velocity": np.gradient(x, t),
           "left/temperature": np.asarray(T1, float), "right/temperature": np.asarray(T2, float)}
    return FakeRun(time=t, obs=obs, config_toml=to_toml(cfg))


def test_known_deviations():
    t = np.concatenate([[0.0], np.geomspace(1.0, 1e6, 601)])
    T = 1.0 / (1 + t / 100.0) ** 2
    a = fake(50 + 0 * t, T, T, t)
    b = fake(51 + 0 * t, 1.1 * T, 0.9 * T, t)  # shifted by exactly 1, temperatures +-10 %
    res = compare_runs([a, b], ["a", "b"])
    d = res["deviations"][0]
    assert d["x_max"] == pytest.approx(1.0, rel=1e-12) and d["x_rms"] == pytest.approx(1.0, rel=1e-12)
    assert d["T1_rel_rms"] == pytest.approx(0.1, rel=1e-9) and d["T2_rel_max"] == pytest.approx(0.1, rel=1e-9)
    assert d["t_from"] == 1.0 and d["t_to"] == 1e6
    assert d["same_collapse_side"] is None  # neither collapses
    assert "deviations from a" in format_table(res)


def test_another_scene_is_named():
    t = np.concatenate([[0.0], np.geomspace(1.0, 1e6, 61)])
    T = 1.0 / (1 + t / 100.0) ** 2
    a = fake(50 + 0 * t, T, T, t)
    same = fake(50 + 0 * t, T, T, t, model="md", seed=3)  # another model and seed: the same scene
    other = fake(50 + 0 * t, T, T, t, N1=50, N2=50, alpha=0.9)
    hot = fake(50 + 0 * t, T, T, t, x0=41.0)  # another start: another scene
    handoff = fake(50 + 0 * t, T, T, t, x0=41.0, v0=0.01)  # an ODE started from a's state
    handoff.attrs = {**handoff.attrs, "from_run": "a.h5"}
    res = compare_runs([a, same, other, hot, handoff], ["a", "same", "other", "hot", "handoff"])
    assert [d["scene_differs"] for d in res["deviations"]] == [(), ("N1", "N2", "alpha"), ("x0",), ()]
    table = format_table(res)
    assert "note: other is another scene than a (N1, N2, alpha differ)" in table
    assert "note: same" not in table and "note: handoff" not in table


def test_rms_of_a_sine_and_common_range():
    t = np.concatenate([[0.0], np.geomspace(1.0, 1e4, 20001)])
    u = np.log(t[1:])
    x = np.concatenate([[50.0], 50 + 2 * np.sin(40 * u)])
    a = fake(50 + 0 * t, 1 + 0 * t, 1 + 0 * t, t)
    short = t <= 1e3
    b = fake(x[short], 1 + 0 * t[short], 1 + 0 * t[short], t[short])
    d = compare_runs([a, b], ["a", "b"])["deviations"][0]
    assert d["t_to"] == pytest.approx(1e3)  # common range ends with the shorter run
    assert d["x_rms"] == pytest.approx(2 / math.sqrt(2), rel=0.02)
    assert d["x_max"] == pytest.approx(2.0, rel=1e-3)


def test_collapse_rule_and_sides():
    lo, hi = collapse_thresholds(100, 50, 50.0)
    assert lo == pytest.approx(100 * math.pi / 4 / (50 * 0.5)) and hi == pytest.approx(lo / 2)
    t = np.linspace(0, 10, 11)
    x = 50 - 5 * t  # reaches x = 0 at t = 10; the left threshold pi = 3.14 is crossed at t = 10
    c = first_collapse(t, x, 100.0, 100, 100, 50.0)
    assert c.side == "left" and c.time == 10.0
    c = first_collapse(t, 100 - x, 100.0, 100, 100, 50.0)
    assert c.side == "right" and c.time == 10.0
    assert first_collapse(t, 50 + 0 * t, 100.0, 100, 100, 50.0).side is None
    assert first_collapse(t, x, 100.0, 100, 100, 50.0, wall_distance=21.0).time == 6.0
    assert onset_time(t, x, 100.0, fraction=0.2) == 3.0  # |dx| = 15 > 10
    r = reversal(t, 50 + 3 * t - 0.5 * t**2, 50.0)
    assert r["direction"] == "right" and r["time_of_max"] == 3.0 and r["return_time"] == 6.0


def test_collapse_times_compared():
    t = np.concatenate([[0.0], np.geomspace(1.0, 1e3, 300)])
    a = fake(np.maximum(50 - 0.1 * t, 0.1), 1 + 0 * t, 1 + 0 * t, t)
    b = fake(np.maximum(50 - 0.05 * t, 0.1), 1 + 0 * t, 1 + 0 * t, t)
    res = compare_runs([a, b], ["a", "b"])
    ta, tb = (r["collapse_time"] for r in res["runs"])
    assert res["runs"][0]["collapse_side"] == "left" and res["deviations"][0]["same_collapse_side"]
    assert res["deviations"][0]["collapse_time_ratio"] == pytest.approx(tb / ta)
    assert tb / ta == pytest.approx(2.0, rel=0.02)


def test_ode_from_md_state_and_compare_cli(tmp_path):
    """--from/--at starts the ODE at the recorded state; compare reads both files."""
    cfg = tmp_path / "s.toml"
    cfg.write_text("\n".join(f'{k} = "{v}"' if isinstance(v, str) else f"{k} = {v}" for k, v in SCENE.items())
                   + "\nv0 = 0.02\n[record]\nper_decade = 40\n")
    r = CliRunner().invoke(main, ["run", str(cfg), "-o", str(tmp_path / "a.h5"), "-q"])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(main, ["run", str(cfg), "--from", str(tmp_path / "a.h5"), "--at", "1000",
                                  "-o", str(tmp_path / "b.h5"), "-q"])
    assert r.exit_code == 0, r.output
    from piston_cli.io.h5md import read_run

    a, b = read_run(tmp_path / "a.h5"), read_run(tmp_path / "b.h5")
    i = np.searchsorted(a.time, 1000.0, side="right") - 1
    assert b.time[0] == a.time[i] and b.attrs["from_time"] == a.time[i]
    # same autonomous model, same state: the continuation equals the original run
    j = np.searchsorted(a.time, b.time)
    assert np.allclose(b.obs["piston/position"], a.obs["piston/position"][j], rtol=1e-7, atol=1e-7)
    r = CliRunner().invoke(main, ["compare", str(tmp_path / "a.h5"), str(tmp_path / "b.h5"), "--json",
                                  "-o", str(tmp_path / "cmp.png")])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "cmp.png").stat().st_size > 1000
    import json

    d = json.loads(r.stdout)["deviations"][0]
    assert d["x_max"] < 1e-5
    # a different scene is refused
    r = CliRunner().invoke(main, ["run", str(cfg), "--set", "N1=50", "--from", str(tmp_path / "a.h5"),
                                  "--at", "1000", "-o", str(tmp_path / "c.h5")])
    assert r.exit_code != 0 and "N1 = 100 there but 50" in r.stderr


def test_paper_comparisons_on_small_scenes(tmp_path):
    """compare --figure 3/5 logic on shortened scenes: numbers present, runs reused the 2nd time."""
    from piston_cli.analysis import paper

    logs = []
    d5 = paper.figure5(tmp_path, seeds=1, log=logs.append, overrides={"t_end": 2e4})
    rows = {r["run"]: r for r in d5["runs"]}
    assert set(rows) == {"md", "ode/ideal", "ode/enskog"}
    for r in rows.values():  # N1 = 50 > N2 = 20 at equal T: the piston first moves right
        assert r["first_motion"] == "right" and r["max_excursion"] > 0
    assert "fig. 5" in paper.format_figure(d5)
    n_runs = sum(m.startswith("run ") for m in logs)
    assert n_runs == 3
    logs.clear()
    paper.figure5(tmp_path, seeds=1, log=logs.append, overrides={"t_end": 2e4})
    assert sum(m.startswith("reuse ") for m in logs) == 3 and not any(m.startswith("run ") for m in logs)
    d3 = paper.figure3(tmp_path, seeds=2, log=logs.append, overrides={"t_end": 3e5})
    assert d3["Gamma_theory"] == pytest.approx(6.2205e-3, rel=1e-4)
    assert len(d3["realizations"]) == 2 and "Gamma" in paper.format_figure(d3)
