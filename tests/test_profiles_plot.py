"""The profiles' ensemble means (granpiston stats DIR --profiles) and figure (plot --profiles)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from piston_cli.analysis import profiles as AP
from piston_cli.config import from_dict
from piston_cli.md import profiles as P

from cli_in import invoke

BASE = dict(N1=30, N2=20, alpha=0.9, M=40.0, Lx=24.0, Ly=12.0, T1=1.0, T2=0.6, t_end=40.0,
            record={"per_decade": 10, "t_min": 1.0, "profiles": 5}, stop={"max_events": 2500})


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    """Two runs (seeds) of one point, indexed as granpiston sweep indexes them."""
    from piston_cli.runner import run

    d = tmp_path_factory.mktemp("sweep")
    runs = []
    for seed in (1, 2):
        out = d / f"s{seed}.h5"
        run(from_dict({**BASE, "seed": seed}), out, quiet=True)
        runs.append({"file": out.name, "status": "completed", "params": {}, "seed": seed})
    (d / "index.json").write_text(json.dumps({"vary": {}, "seeds": 2, "runs": runs}))
    return d


def _fake(X, density, T, u, time):
    cfg = from_dict({**BASE, "seed": 1})
    side = {s: np.asarray(v, float) for s, v in zip(P.SIDES, (density, density))}
    return AP.Profiles(path="x", cfg=cfg, time=np.asarray(time, float), X=np.asarray(X, float),
                       T={s: np.ones(len(time)) for s in P.SIDES}, density=side,
                       temperature={s: np.asarray(T, float) for s in P.SIDES},
                       velocity={s: np.asarray(u, float) for s in P.SIDES})


def test_ensemble_mean_weights_temperature_by_the_disks_in_each_bin():
    # one sample, two bins; run a has 3 and 1 disks per bin, run b 1 and 0
    X = 12.0
    cfg = from_dict({**BASE, "seed": 1})
    w = (X - cfg.sigma) / 2 * cfg.Ly
    a = _fake([X], [[3 / w, 1 / w]], [[1.0, 4.0]], [[0.5, 1.0]], [2.0])
    b = _fake([X], [[1 / w, 0.0]], [[3.0, np.nan]], [[-0.5, np.nan]], [2.0])
    m = AP.ensemble_mean([a, b], [0.0, 2.0, 3.0])
    assert list(m["time"]) == [2.0] and list(m["ensemble/runs"]) == [2]
    np.testing.assert_allclose(m["profiles/left/density"], [[2 / w, 0.5 / w]])
    np.testing.assert_allclose(m["profiles/left/temperature"], [[(3 * 1 + 1 * 3) / 4, 4.0]])
    np.testing.assert_allclose(m["profiles/left/velocity"], [[(3 * 0.5 - 0.5) / 4, 1.0]])


def test_stats_writes_means_that_plot_reads(sweep_dir, tmp_path):
    r = invoke(tmp_path, "stats", sweep_dir, "--profiles", tmp_path / "means")
    assert r.exit_code == 0, r.output
    mean = AP.read_profiles(tmp_path / "means" / "point0.h5")
    runs = [AP.read_profiles(sweep_dir / f"s{s}.h5") for s in (1, 2)]
    n = min(len(x.time) for x in runs) - 1  # the shorter run's grid samples (its last is the stop's)
    assert mean.attrs["ensemble_runs"] == 2 and np.all(mean.runs[:n] == 2)
    np.testing.assert_allclose(mean.X[:n], 0.5 * (runs[0].X[:n] + runs[1].X[:n]), rtol=1e-12)
    np.testing.assert_allclose(mean.density["right"][:n],
                               0.5 * (runs[0].density["right"][:n] + runs[1].density["right"][:n]), rtol=1e-12)
    # a bin's ensemble temperature lies between the runs' values (a weighted mean)
    T = np.stack([x.temperature["left"][:n] for x in runs])
    ok = np.all(np.isfinite(T), axis=0)
    m = mean.temperature["left"][:n][ok]
    assert np.all((m >= T.min(0)[ok] * (1 - 1e-12)) & (m <= T.max(0)[ok] * (1 + 1e-12)))
    out = tmp_path / "mean.png"  # a run file's figure is the same code (read_profiles reads both)
    r = invoke(tmp_path, "plot", tmp_path / "means" / "point0.h5", "--profiles", "-o", out, "--at", "3", "--at", "30")
    assert r.exit_code == 0, r.output
    assert out.stat().st_size > 10_000


def test_plot_profiles_of_a_run_without_them_is_a_one_line_error(sweep_dir, tmp_path):
    from piston_cli.runner import run

    out = tmp_path / "plain.h5"
    cfg = dict(BASE, record={"per_decade": 10, "t_min": 1.0}, seed=1, t_end=2.0)
    run(from_dict(cfg), out, quiet=True)
    r = invoke(tmp_path, "plot", out, "--profiles")
    assert r.exit_code != 0 and "holds no profiles" in r.output and len(r.output.strip().splitlines()) == 1
    r = invoke(tmp_path, "plot", out, "--at", "1")
    assert r.exit_code != 0 and "--at needs --profiles" in r.output
