"""`granpiston compare --figure fluctuations`: collapse statistics and piston temperature of two
sweeps (piston_cli/analysis/fluctuations.py, piston_cli/figures/fluctuations.py), on two small
langevin ensembles of the fig. 2b scene standing in for the MD one."""

from __future__ import annotations

import json
import tomllib
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from click.testing import CliRunner

from piston_cli import sweep as sw
from piston_cli.cli import main
from piston_cli.config import from_dict
from piston_cli.figures.common import PROVENANCE_KEY, read_png_text
from piston_cli.io.h5md import read_run
from scipy.stats import binomtest


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory):
    root = tmp_path_factory.mktemp("fl")
    dirs = []
    for name, sets in (("ref", ['model="langevin"', "langevin.friction_scale=0.3"]), ("lg", ['model="langevin"'])):
        plan = sw.plan_sweep("fig2b", [], 12, sets)
        with ThreadPoolExecutor(1) as ex:
            res = sw.run_sweep(plan, root / name, ex, progress=False)
        assert res.counts["completed"] == 12
        dirs.append(root / name)
    return dirs


def _by_hand(d):
    """Collapse times and sides (chamber < 3 sigma, the scene's stop) and M<V^2>/<T> at t = 100."""
    times, sides, mv2, tg = [], [], [], []
    for f in sorted(d.glob("*.h5")):
        r = read_run(f)
        cfg = from_dict(tomllib.loads(r.config_toml))
        x, t = r.obs["piston/position"], r.time
        hit = np.flatnonzero((x <= 3.0) | (cfg.Lx - x <= 3.0))
        if hit.size:
            times.append(t[hit[0]])
            sides.append("left" if x[hit[0]] <= 3.0 else "right")
        i = np.flatnonzero(t <= 100.0)[-1]
        mv2.append(cfg.M * r.obs["piston/velocity"][i] ** 2)
        tg.append(0.5 * (r.obs["left/temperature"][i] + r.obs["right/temperature"][i]))  # N1 = N2
    return np.array(times), sides, np.mean(mv2) / np.mean(tg)


def test_figure_and_numbers_of_two_sweeps(sweeps, tmp_path):
    out = tmp_path / "fl.png"
    r = CliRunner().invoke(main, ["compare", "--figure", "fluctuations", *map(str, sweeps), "-o", str(out), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    assert d["criterion"] == {"wall_distance": 3.0}
    for e, path in zip(d["ensembles"], sweeps):
        times, sides, ratio = _by_hand(path)
        k, n = sides.count("left"), len(sides)
        assert e["runs"] == 12 and (e["collapsed"], e["left"]) == (n, k) and n >= 6
        assert e["P_left"] == pytest.approx(k / n)
        ci = binomtest(k, n).proportion_ci(method="wilson")  # scipy's interval = the project's
        assert e["P_left_ci95"] == pytest.approx([ci.low, ci.high], abs=1e-12)
        q1, med, q3 = np.percentile(times, [25, 50, 75])
        assert [e["collapse_time"][q] for q in ("q1", "median", "q3")] == pytest.approx([q1, med, q3])
        assert e["piston_temperature"]["100"] == pytest.approx(ratio, rel=1e-12)
    # the two ensembles differ (the friction scale changes the collapse), and the ODE from the
    # thermal kick collapses earlier than either (docs/accuracy.md: a factor ~10 against the MD)
    a, b = (e["collapse_time"]["median"] for e in d["ensembles"])
    assert a != b
    ode = d["ode_collapse_time"]
    assert 3e3 < ode["ideal"] < 6e3 and 3e3 < ode["enskog"] < 7e3 and max(ode.values()) < min(a, b)
    prov = json.loads(read_png_text(out)[PROVENANCE_KEY])
    assert prov["figure"] == "fluctuations" and set(prov["inputs_sha256"]) == {"index.json"}


def test_bad_input_is_a_one_line_error(sweeps, tmp_path):
    r = CliRunner().invoke(main, ["compare", "--figure", "fluctuations", str(sweeps[0])])
    assert r.exit_code == 2 and "two or more sweep directories" in r.output
    f = next(sweeps[0].glob("*.h5"))
    r = CliRunner().invoke(main, ["compare", "--figure", "fluctuations", str(sweeps[0]), str(f)])
    assert r.exit_code != 0 and "not a sweep directory" in r.output and "Traceback" not in r.output
    r = CliRunner().invoke(main, ["compare", "--figure", "fluctuations", *map(str, sweeps), "-o", str(tmp_path / "x.gif")])
    assert r.exit_code != 0 and "unknown figure format" in r.output
