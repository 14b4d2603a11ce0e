"""Ensembles: `granpiston sweep` / `granpiston stats` (piston_cli/sweep/, stats.py, cli_ensembles.py).

Small scenes only (ODE, and MD with N1 = N2 = 10): the whole file runs in well under a minute on
two cores. The local pool and the dask LocalCluster use 2 workers at most.
"""

from __future__ import annotations

import json
import math
import os
import shlex
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from piston_cli import sweep as sw
from piston_cli.cli import _Cli
from piston_cli.cli_ensembles import stats as stats_cmd
from piston_cli.cli_ensembles import sweep as sweep_cmd
from piston_cli.config import config_hash, from_dict, load_config
from piston_cli.errors import ConfigError, OutputError
from piston_cli.stats import point_stats, quartiles, sweep_stats, wilson_interval

ROOT = Path(__file__).resolve().parents[1]

ODE = """
model = "ode"
N1 = 100
N2 = 100
alpha = 0.95
M = 200.0
Lx = 100.0
Ly = 50.0
T1 = 1.0
T2 = 1.0
v0 = 1e-3
t_end = 1e5
seed = 7
[record]
per_decade = 20
"""

MD = """
model = "md"
N1 = 10
N2 = 10
alpha = 0.9
M = 50.0
Lx = 20.0
Ly = 10.0
T1 = 1.0
T2 = 1.0
t_end = 1000.0
seed = 3
[record]
per_decade = 20
"""

# an MD scene that lasts a few s of wall time (elastic: the gas does not cool)
MD_LONG = MD.replace("alpha = 0.9", "alpha = 1.0").replace("t_end = 1000.0", "t_end = 2e5")


@pytest.fixture
def cli():
    g = _Cli(name="granpiston")
    g.add_command(sweep_cmd)
    g.add_command(stats_cmd)
    return g


def _write(tmp_path, text, name="scene.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _obs(path):
    with h5py.File(path, "r") as f:
        out = {}
        f["observables"].visititems(lambda n, o: out.__setitem__(n, o[()]) if isinstance(o, h5py.Dataset) else None)
        return out


def _same_obs(a, b):
    oa, ob = _obs(a), _obs(b)
    assert oa.keys() == ob.keys() and oa
    for k in oa:
        assert oa[k].dtype == ob[k].dtype and oa[k].shape == ob[k].shape, k
        assert np.array_equal(oa[k], ob[k], equal_nan=True), k


class CountingExecutor(ThreadPoolExecutor):
    def __init__(self, n=2):
        super().__init__(n)
        self.submitted = 0

    def submit(self, *a, **k):
        self.submitted += 1
        return super().submit(*a, **k)


# ------------------------------------------------------------------------------ planning
def test_parse_vary_splits_top_level_and_rejects_mistakes():
    assert sw.parse_vary(["M=10,100", 'ode.closure="ideal","enskog"', "record.snapshots=[0,10],[0, 20]"]) == {
        "M": ["10", "100"], "ode.closure": ['"ideal"', '"enskog"'], "record.snapshots": ["[0,10]", "[0, 20]"]}
    for bad in (["M"], ["M=10,,20"], ["M=10,10"], ["seed=1,2"], ["M=1", "M=2"]):
        with pytest.raises(ConfigError):
            sw.parse_vary(bad)


def test_plan_is_the_product_times_seeds_from_seedsequence(tmp_path):
    cfgp = _write(tmp_path, ODE)
    plan = sw.plan_sweep(cfgp, ["M=100,1000", "alpha=0.9,0.95,0.99"], 3, overrides=["t_end=2e4"])
    assert len(plan.runs) == 2 * 3 * 3
    expected = [int(c.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))
                for c in np.random.SeedSequence(7).spawn(3)]
    points = {}
    for spec in plan.runs:
        points.setdefault((spec.point["M"], spec.point["alpha"]), []).append(spec.seed)
        cfg = from_dict(__import__("tomllib").loads(spec.config_toml))
        assert cfg.seed == spec.seed and cfg.M == spec.point["M"] and cfg.alpha == spec.point["alpha"]
        assert cfg.t_end == 2e4  # the --set override reaches every run
        assert spec.hash == config_hash(cfg) and spec.file == spec.hash + ".h5"
    assert sorted(points) == sorted((m, a) for m in (100, 1000) for a in (0.9, 0.95, 0.99))
    assert all(s == expected for s in points.values())  # the same K seeds at every point
    assert len({s.hash for s in plan.runs}) == len(plan.runs)
    # more seeds later: the first K stay the same
    assert sw.derive_seeds(7, 5)[:3] == expected


def test_invalid_point_is_rejected_before_anything_runs(tmp_path, cli):
    cfgp = _write(tmp_path, ODE)
    out = tmp_path / "sw"
    r = CliRunner().invoke(cli, ["sweep", str(cfgp), "--vary", "M=100,-5", "--seeds", "2", "-o", str(out)])
    assert r.exit_code == 2
    assert "sweep point M=-5" in r.output and "M = -5.0" in r.output
    assert not out.exists()
    r = CliRunner().invoke(cli, ["sweep", str(cfgp), "--vary", "alhpa=0.9", "--seeds", "1", "-o", str(out)])
    assert r.exit_code == 2 and "unknown key 'alhpa'" in r.output


def test_rerun_command_reproduces_the_run(tmp_path):
    cfgp = _write(tmp_path, ODE)
    plan = sw.plan_sweep(cfgp, ["M=100,1000"], 2, overrides=["alpha=0.9"])
    for spec in plan.runs:
        args = shlex.split(sw.rerun_command(plan, spec, tmp_path))
        assert args[:3] == ["granpiston", "run", str(cfgp.resolve())]
        sets = [args[i + 1] for i, a in enumerate(args) if a == "--set"]
        assert config_hash(load_config(args[2], sets)) == spec.hash
        assert args[-1] == str(tmp_path / spec.file)


# ------------------------------------------------------------------------------ running
def test_local_md_sweep_files_index_warm_cache_and_idempotence(tmp_path):
    cfgp = _write(tmp_path, MD)
    out = tmp_path / "sw"
    plan = sw.plan_sweep(cfgp, ["M=20,50"], 2)
    ex = sw.local_executor(2)
    try:
        res = sw.run_sweep(plan, out, ex)
    finally:
        ex.shutdown(wait=True)
    assert res.counts["completed"] == 4 and res.ran == 4
    names = sorted(p.name for p in out.glob("*.h5"))
    assert names == sorted(s.hash + ".h5" for s in plan.runs)
    assert not list(out.glob("*.ckpt")) and not list(out.glob("*.lock"))
    # the warm-up in each worker's initializer loaded the kernels: no run loaded or compiled any
    assert {r["numba_new"] for r in res.records} == {0} and {r["numba_compiled"] for r in res.records} == {0}
    assert len({r["pid"] for r in res.records}) <= 2

    doc = json.loads((out / "index.json").read_text())
    assert doc["vary"] == {"M": [20, 50]} and doc["seeds"] == 2 and doc["counts"]["completed"] == 4
    from piston_cli.analysis.collapse import first_collapse, onset_time
    from piston_cli.io.h5md import read_run

    for e in doc["runs"]:
        d = read_run(out / e["file"])
        cfg = from_dict(__import__("tomllib").loads(d.config_toml))
        assert e["hash"] == config_hash(cfg) and e["seed"] == cfg.seed and e["params"] == {"M": cfg.M}
        x = d.obs["piston/position"]
        c = first_collapse(d.time, x, cfg.Lx, cfg.N1, cfg.N2, cfg.Ly, cfg.sigma)
        assert (e["collapse_side"], e["collapse_time"]) == (c.side, c.time)
        assert e["onset_time"] == onset_time(d.time, x, cfg.Lx, 0.2)
        assert e["X_final"] == float(x[-1]) and e["status"] == "completed" and e["error"] is None
        assert e["wall_seconds"] > 0 and f"--set seed={cfg.seed}" in e["command"]
        assert e["worker"]["ran"] == "started" and e["worker"]["numba_new"] == 0 == e["worker"]["numba_compiled"]

    # second call: nothing submitted, no file touched
    mtimes = {p.name: p.stat().st_mtime_ns for p in out.glob("*.h5")}
    ex2 = CountingExecutor()
    with ex2:
        res2 = sw.run_sweep(plan, out, ex2)
    assert ex2.submitted == 0 and res2.ran == 0 and res2.skipped == 4 and res2.counts["completed"] == 4
    assert mtimes == {p.name: p.stat().st_mtime_ns for p in out.glob("*.h5")}
    # the file's status decides, not the index: a run whose file is gone is run again, alone
    (out / plan.runs[1].file).unlink()
    ex3 = CountingExecutor()
    with ex3:
        res3 = sw.run_sweep(plan, out, ex3)
    assert ex3.submitted == 1 and res3.ran == 1 and res3.counts["completed"] == 4


def test_runtime_failure_is_recorded_and_the_others_complete(tmp_path, monkeypatch, cli):
    from piston_cli import runner

    cfgp = _write(tmp_path, ODE)
    out = tmp_path / "sw"
    plan = sw.plan_sweep(cfgp, ["M=100,1000"], 2)
    bad = plan.runs[2].seed
    real = runner.run

    def flaky(cfg, *a, **k):
        if cfg.seed == bad and cfg.M == 1000:
            raise RuntimeError("boom in the worker")
        return real(cfg, *a, **k)

    monkeypatch.setattr(runner, "run", flaky)
    with ThreadPoolExecutor(2) as ex:
        res = sw.run_sweep(plan, out, ex)
    assert res.counts == {"pending": 0, "running": 0, "completed": 3, "interrupted": 0, "failed": 1}
    doc = json.loads((out / "index.json").read_text())
    failed = [e for e in doc["runs"] if e["status"] == "failed"]
    assert len(failed) == 1 and failed[0]["hash"] == plan.runs[2].hash
    assert failed[0]["error"] == "RuntimeError: boom in the worker"
    # the failure is retried by the next call; the completed runs are not
    monkeypatch.setattr(runner, "run", real)
    ex2 = CountingExecutor()
    with ex2:
        res2 = sw.run_sweep(plan, out, ex2)
    assert ex2.submitted == 1 and res2.counts["completed"] == 4
    # the CLI exits non-zero when runs failed, after running the rest
    monkeypatch.setattr(runner, "run", flaky)
    monkeypatch.setattr(sw.execute, "local_executor", lambda n=None, models=(): ThreadPoolExecutor(2))
    (out / plan.runs[2].file).unlink()
    r = CliRunner().invoke(cli, ["sweep", str(cfgp), "--vary", "M=100,1000", "--seeds", "2", "-o", str(out)])
    assert r.exit_code == 1 and "1 of 4 runs failed" in r.output


def test_interrupted_md_run_is_resumed_from_its_checkpoint(tmp_path, monkeypatch):
    """A run left interrupted (SIGINT in the runner: checkpoint + file marked interrupted) is
    continued with resume=True by the next sweep call, bit for bit equal to an uninterrupted run."""
    from piston_cli import runner
    from piston_cli.errors import RunInterrupted
    from piston_cli.md import engine

    # the SIGINT comes from inside the run (after its 5th block), not from a wall-clock timer,
    # so the test does not depend on how fast the engine is
    real_block = engine.Engine.run_block
    calls = [0]

    def block_then_sigint(self, *a):
        calls[0] += 1
        if calls[0] == 5:
            os.kill(os.getpid(), signal.SIGINT)
        return real_block(self, *a)

    cfgp = _write(tmp_path, MD_LONG)
    out = tmp_path / "sw"
    out.mkdir()
    plan = sw.plan_sweep(cfgp, [], 1)
    spec = plan.runs[0]
    cfg = from_dict(__import__("tomllib").loads(spec.config_toml))
    sw.warm_worker()
    monkeypatch.setattr(engine, "BLOCK_SECONDS", 1e-3)
    monkeypatch.setattr(engine.Engine, "run_block", block_then_sigint)
    with pytest.raises(RunInterrupted):
        runner.run(cfg, out / spec.file, quiet=True, checkpoint_every=0.0)
    monkeypatch.setattr(engine.Engine, "run_block", real_block)
    assert calls[0] >= 5
    assert sw.file_status(out / spec.file)[0] == "interrupted"
    assert (out / (spec.file + ".ckpt")).exists()
    with ThreadPoolExecutor(1) as ex:
        res = sw.run_sweep(plan, out, ex)
    assert res.records[0]["ran"] == "resumed" and res.counts["completed"] == 1
    runner.run(cfg, tmp_path / "ref.h5", quiet=True)
    _same_obs(out / spec.file, tmp_path / "ref.h5")


def test_ctrl_c_stops_the_sweep_cleanly_and_a_rerun_completes_it(tmp_path):
    """SIGINT to `granpiston sweep`: pending runs cancelled, running workers checkpoint, finished
    runs intact, index consistent, exit 130; the same command then finishes the sweep."""
    cfgp = _write(tmp_path, MD_LONG)
    out = tmp_path / "sw"
    script = (
        "import sys\n"
        "from piston_cli.cli import _Cli\n"
        "from piston_cli.cli_ensembles import sweep\n"
        "g = _Cli(name='granpiston'); g.add_command(sweep)\n"
        "if __name__ == '__main__':\n"
        "    g()\n"
    )
    (tmp_path / "gp.py").write_text(script)
    cmd = [sys.executable, str(tmp_path / "gp.py"), "sweep", str(cfgp), "--vary", "M=50,60,70", "--seeds", "1",
           "-o", str(out), "--workers", "2", "--checkpoint-every", "0.1"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        deadline = time.monotonic() + 40
        while time.monotonic() < deadline and not list(out.glob("*.ckpt")):
            time.sleep(0.05)
        assert list(out.glob("*.ckpt")), "no run started"
        p.send_signal(signal.SIGINT)
        stdout, stderr = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.communicate()
    assert p.returncode == 130, stderr
    assert "sweep interrupted" in stderr and "Traceback" not in stderr
    doc = json.loads((out / "index.json").read_text())
    statuses = {e["file"]: e["status"] for e in doc["runs"]}
    assert set(statuses.values()) <= {"completed", "interrupted", "pending"}
    assert "interrupted" in statuses.values()
    for f, s in statuses.items():
        assert sw.file_status(out / f)[0] == ("" if s == "pending" else s)
        if s == "interrupted":
            assert (out / (f + ".ckpt")).exists()
    assert not (out / sw.SWEEP_LOCK).exists() and not list(out.glob("*.h5.lock"))

    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    doc2 = json.loads((out / "index.json").read_text())
    assert all(e["status"] == "completed" for e in doc2["runs"])
    # a resumed run equals the same run done in one go
    from piston_cli import runner

    f = next(f for f, s in statuses.items() if s == "interrupted")
    cfg = from_dict(__import__("tomllib").loads(sw.file_status(out / f)[1]))
    runner.run(cfg, tmp_path / "ref.h5", quiet=True)
    _same_obs(out / f, tmp_path / "ref.h5")


# ------------------------------------------------------------------------- crashed workers
def _crash_sweep(tmp_path, monkeypatch, mode):
    """A 4-run MD sweep on a local pool of 2 whose worker SIGKILLs itself on run 1 (once, or on
    every attempt): the test hook of piston_cli/sweep/worker.py, inherited by the spawned workers."""
    cfgp = _write(tmp_path, MD)
    out = tmp_path / "sw"
    plan = sw.plan_sweep(cfgp, ["M=20,50"], 2)
    target = plan.runs[1]
    monkeypatch.setenv(sw.worker.TEST_KILL_ENV, target.file + mode)
    ex = sw.local_executor(2)
    try:
        res = sw.run_sweep(plan, out, ex, progress_stream=open(os.devnull, "w"))
    finally:
        ex.shutdown(wait=True)
    assert (out / (target.file + ".killed")).exists()  # the hook did kill a worker
    doc = json.loads((out / "index.json").read_text())
    return plan, target, out, res, {e["hash"]: e for e in doc["runs"]}


def _assert_like_a_lone_run(tmp_path, out, spec):
    """MD: bit for bit. ODE: to 1e-9 (two ODE runs of one configuration in one process already
    differ in the last bits)."""
    from piston_cli import runner

    cfg = from_dict(__import__("tomllib").loads(spec.config_toml))
    ref = tmp_path / f"ref-{spec.hash}.h5"
    runner.run(cfg, ref, quiet=True)
    if cfg.model == "md":
        _same_obs(out / spec.file, ref)
        return
    oa, ob = _obs(out / spec.file), _obs(ref)
    assert oa.keys() == ob.keys() and oa
    for k in oa:
        assert oa[k].shape == ob[k].shape and np.allclose(oa[k], ob[k], rtol=1e-9, atol=1e-9, equal_nan=True), k


@pytest.mark.timeout(900)
def test_local_worker_killed_once_is_rerun_in_a_fresh_pool(tmp_path, monkeypatch):
    """kill -9 of the worker running one run breaks the process pool; the sweep starts a fresh
    pool, runs that run once more and every other run too (none counted as failed)."""
    plan, target, out, res, runs = _crash_sweep(tmp_path, monkeypatch, "")
    assert res.counts == {"pending": 0, "running": 0, "completed": 4, "interrupted": 0, "failed": 0}
    assert all(e["status"] == "completed" and e["error"] is None for e in runs.values())
    for spec in plan.runs:
        assert sw.file_status(out / spec.file) == ("completed", spec.config_toml)
    assert not list(out.glob("*.lock")) and not list(out.glob("*.ckpt"))
    # the rerun of the killed run and the resubmitted victims give the same data as lone runs
    for spec in plan.runs:
        _assert_like_a_lone_run(tmp_path, out, spec)


@pytest.mark.timeout(900)
def test_local_worker_killed_every_time_fails_that_run_only(tmp_path, monkeypatch):
    plan, target, out, res, runs = _crash_sweep(tmp_path, monkeypatch, ":always")
    assert res.counts == {"pending": 0, "running": 0, "completed": 3, "interrupted": 0, "failed": 1}
    bad = runs[target.hash]
    assert bad["status"] == "failed"
    assert bad["error"] == ("its worker process was killed by SIGKILL while running it, "
                            "on the first attempt and on the retry")
    for spec in plan.runs:
        if spec is not target:
            assert runs[spec.hash]["status"] == "completed" and runs[spec.hash]["error"] is None
            assert sw.file_status(out / spec.file)[0] == "completed"
            _assert_like_a_lone_run(tmp_path, out, spec)


def _dask_crash_sweep(tmp_path, monkeypatch, mode):
    distributed = pytest.importorskip("distributed")
    import dask

    # ODE runs: a restarted dask worker has no numba warm-up to redo before its next task
    cfgp = _write(tmp_path, ODE)
    out = tmp_path / "sw"
    plan = sw.plan_sweep(cfgp, ["M=100,1000"], 2)
    target = plan.runs[1]
    monkeypatch.setenv(sw.worker.TEST_KILL_ENV, target.file + mode)  # inherited by the nannies' workers
    # one task at a time per worker: a dying worker takes no innocent queued task with it; the
    # scheduler gives a task up after its second dead worker (KilledWorker)
    with dask.config.set({"distributed.scheduler.worker-saturation": 1.0,
                          "distributed.scheduler.allowed-failures": 1}):
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                      dashboard_address=None) as cluster:
            with sw.open_executor(scheduler=cluster.scheduler_address) as (ex, slots):
                res = sw.run_sweep(plan, out, ex, slots=slots, progress_stream=open(os.devnull, "w"))
    assert (out / (target.file + ".killed")).exists()
    doc = json.loads((out / "index.json").read_text())
    return plan, target, out, res, {e["hash"]: e for e in doc["runs"]}


@pytest.mark.timeout(900)
def test_dask_worker_killed_once_the_task_is_retried_and_the_index_is_right(tmp_path, monkeypatch):
    plan, target, out, res, runs = _dask_crash_sweep(tmp_path, monkeypatch, "")
    assert res.counts["completed"] == 4 and res.counts["failed"] == 0
    assert all(e["status"] == "completed" and e["error"] is None for e in runs.values())
    assert runs[target.hash]["worker"]["ran"] in ("started", "resumed")
    _assert_like_a_lone_run(tmp_path, out, target)


@pytest.mark.timeout(900)
def test_dask_worker_killed_every_time_fails_that_run_only(tmp_path, monkeypatch):
    plan, target, out, res, runs = _dask_crash_sweep(tmp_path, monkeypatch, ":always")
    assert res.counts["completed"] == 3 and res.counts["failed"] == 1
    bad = runs[target.hash]
    assert bad["status"] == "failed" and bad["error"].startswith("KilledWorker")
    assert all(runs[s.hash]["status"] == "completed" for s in plan.runs if s is not target)


def test_second_sweep_in_the_same_directory_is_refused(tmp_path):
    cfgp = _write(tmp_path, ODE)
    out = tmp_path / "sw"
    out.mkdir()
    lock = sw.try_lock(out / sw.SWEEP_LOCK)
    try:
        with pytest.raises(OutputError, match="another granpiston sweep"):
            with ThreadPoolExecutor(1) as ex:
                sw.run_sweep(sw.plan_sweep(cfgp, [], 1), out, ex)
    finally:
        sw.unlock(lock)


def test_dask_local_cluster_gives_the_local_results_bit_for_bit(tmp_path, cli):
    distributed = pytest.importorskip("distributed")
    cfgp = _write(tmp_path, MD)
    args = ["sweep", str(cfgp), "--vary", "M=20,50", "--seeds", "2"]
    r = CliRunner().invoke(cli, args + ["-o", str(tmp_path / "local"), "--workers", "2"])
    assert r.exit_code == 0, r.output
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        r = CliRunner().invoke(cli, args + ["-o", str(tmp_path / "dask"), "--scheduler", cluster.scheduler_address])
        assert r.exit_code == 0, r.output
    a = sorted(p.name for p in (tmp_path / "local").glob("*.h5"))
    b = sorted(p.name for p in (tmp_path / "dask").glob("*.h5"))
    assert a == b and len(a) == 4
    for name in a:
        _same_obs(tmp_path / "local" / name, tmp_path / "dask" / name)
    ia = json.loads((tmp_path / "local" / "index.json").read_text())["runs"]
    ib = json.loads((tmp_path / "dask" / "index.json").read_text())["runs"]
    keys = ("hash", "seed", "params", "status", "collapse_side", "collapse_time", "onset_time", "X_final")
    assert [{k: e[k] for k in keys} for e in ia] == [{k: e[k] for k in keys} for e in ib]
    # the dask workers warmed themselves on their first task: no run loaded or compiled a kernel
    assert all(e["worker"]["numba_new"] == 0 == e["worker"]["numba_compiled"] for e in ib)


def test_read_observable_gives_read_runs_series_and_attributes(tmp_path):
    """The index's read-back (analyse_file) takes one series and three attributes: the same
    values read_run gives, and a clear OutputError for a file that is not a run."""
    from piston_cli import runner
    from piston_cli.io.h5md import read_observable, read_run

    cfg = from_dict(__import__("tomllib").loads(sw.plan_sweep(_write(tmp_path, ODE), [], 1).runs[0].config_toml))
    runner.run(cfg, tmp_path / "r.h5", quiet=True)
    d = read_run(tmp_path / "r.h5")
    t, x, attrs = read_observable(tmp_path / "r.h5", "piston/position", ("config", "stop_reason", "wall_seconds", "nope"))
    assert np.array_equal(t, d.time) and np.array_equal(x, d.obs["piston/position"])
    assert attrs == {"config": d.config_toml, "stop_reason": d.attrs["stop_reason"],
                     "wall_seconds": d.attrs["wall_seconds"], "nope": None}
    with pytest.raises(OutputError, match="observable 'piston/nothing'"):
        read_observable(tmp_path / "r.h5", "piston/nothing")
    (tmp_path / "junk.h5").write_text("not hdf5")
    with pytest.raises(OutputError, match="cannot open HDF5 file"):
        read_observable(tmp_path / "junk.h5", "piston/position")


# -------------------------------------------------------------------------------- stats
def test_wilson_interval_known_values():
    lo, hi = wilson_interval(5, 10)
    assert lo == pytest.approx(0.2366, abs=5e-5) and hi == pytest.approx(0.7634, abs=5e-5)
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=5e-5)
    lo, hi = wilson_interval(10, 10)
    assert hi == 1.0 and lo == pytest.approx(0.7225, abs=5e-5)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def _entry(i, M, side, tc, onset, X, status="completed"):
    return dict(hash=f"{i:016x}", file=f"{i:016x}.h5", params={"M": M}, seed=i, status=status,
                collapse_side=side, collapse_time=tc, onset_time=onset, X_final=X)


def test_stats_on_a_constructed_index(tmp_path, cli):
    runs = []
    # M = 10: 10 completed runs, 5 left, 3 right, 2 no collapse; one failed run
    sides = ["left"] * 5 + ["right"] * 3 + [None] * 2
    for i, s in enumerate(sides):
        runs.append(_entry(i, 10, s, None if s is None else 100.0 + i, 10.0 * (i + 1), 1.0 + i))
    runs.append(_entry(99, 10, None, None, None, None, status="failed"))
    runs.append(_entry(100, 1000, None, None, None, 50.0))
    out = tmp_path / "sw"
    out.mkdir()
    (out / "index.json").write_text(json.dumps(dict(version=1, vary={"M": [10, 1000]}, seeds=10, runs=runs)))
    res = sweep_stats(out)
    assert [p["params"] for p in res["points"]] == [{"M": 10}, {"M": 1000}]
    p = res["points"][0]
    assert (p["runs"], p["completed"], p["failed"], p["collapsed"], p["left"], p["right"], p["survived"]) == (11, 10, 1, 8, 5, 3, 2)
    assert p["collapsed_fraction"] == 0.8 and p["left_fraction"] == 5 / 8
    assert p["left_ci95"] == pytest.approx(list(wilson_interval(5, 8)))
    assert p["collapsed_ci95"] == pytest.approx(list(wilson_interval(8, 10)))
    assert p["onset_time"] == dict(n=10, median=55.0, q1=32.5, q3=77.5)
    assert p["collapse_time"]["n"] == 8 and p["collapse_time"]["median"] == pytest.approx(103.5)
    assert p["X_final"]["median"] == pytest.approx(5.5)
    q = res["points"][1]
    assert q["left_fraction"] is None and q["left_ci95"] is None and q["collapsed_fraction"] == 0.0
    assert quartiles([None, float("nan")]) == dict(n=0, median=None, q1=None, q3=None)
    assert point_stats([])["completed"] == 0

    r = CliRunner().invoke(cli, ["stats", str(out), "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.output)["points"][0]["left"] == 5
    fig = tmp_path / "stats.png"
    r = CliRunner().invoke(cli, ["stats", str(out), "-o", str(fig)])
    assert r.exit_code == 0, r.output
    assert "0.625 [" in r.output and fig.stat().st_size > 1000
    r = CliRunner().invoke(cli, ["stats", str(tmp_path / "nope")])
    assert r.exit_code != 0 and "no such sweep directory" in r.output


def test_stats_recomputes_from_the_files_with_other_criteria(tmp_path, cli):
    cfgp = _write(tmp_path, ODE.replace("t_end = 1e5", "t_end = 3e5"))
    out = tmp_path / "sw"
    with ThreadPoolExecutor(2) as ex:
        sw.run_sweep(sw.plan_sweep(cfgp, ["M=20,200"], 1, overrides=["alpha=0.9"]), out, ex)
    default = sweep_stats(out)
    other = sweep_stats(out, onset_fraction=0.05, wall_distance=2.0)
    for a, b in zip(default["points"], other["points"]):
        if a["onset_time"]["n"] and b["onset_time"]["n"]:
            assert b["onset_time"]["median"] <= a["onset_time"]["median"]
    r = CliRunner().invoke(cli, ["stats", str(out), "--eta-collapse", "0.4", "--wall-distance", "1"])
    assert r.exit_code == 2


def test_cli_module_imports_only_click():
    code = ("import sys, piston_cli.cli_ensembles; "
            "print(','.join(m for m in ('numpy', 'h5py', 'numba', 'distributed', 'matplotlib') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0 and r.stdout.strip() == "", r.stdout + r.stderr


def test_cheap_runs_go_to_the_workers_in_batches_md_runs_alone(tmp_path):
    """MD runs are one task each; ode/langevin runs go in batches, every run exactly once, and
    the index (one run per line) records each of them as a task of one run would."""
    cfgp = _write(tmp_path, MD)
    plan = sw.plan_sweep(cfgp, ['model="md","ode"'], 40)
    batches = sw.execute._batches(plan.runs, 2)
    md = [b for b in batches if b[0].model == "md"]
    cheap = [b for b in batches if b[0].model != "md"]
    assert len(md) == 40 and all(len(b) == 1 for b in md)
    assert [len(b) for b in cheap] == [5] * 8 and all(s.model == "ode" for b in cheap for s in b)
    assert sorted(s.hash for b in batches for s in b) == sorted(s.hash for s in plan.runs)
    assert sw.execute._batches(plan.runs[40:43], 2) == [[s] for s in plan.runs[40:43]]  # few runs: one each

    plan = sw.plan_sweep(_write(tmp_path, ODE), [], 24)
    out = tmp_path / "sw"
    with ThreadPoolExecutor(2) as ex:
        res = sw.run_sweep(plan, out, ex, progress=False)
    assert res.counts["completed"] == 24 and res.ran == 24
    text = (out / "index.json").read_text()
    doc = json.loads(text)
    lines = text.splitlines()
    for e in doc["runs"]:
        assert e["status"] == "completed" and e["worker"]["ran"] == "started" and e["X_final"] is not None
        assert sum(1 for ln in lines if f'"hash": "{e["hash"]}"' in ln) == 1  # one line per run
    assert len(lines) < 60
