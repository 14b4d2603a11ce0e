"""The command line: one-line errors, exit codes, untouched outputs, lazy imports, ODE runs."""

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from piston_cli.cli import main

ROOT = Path(__file__).resolve().parents[1]

ODE_CFG = """
model = "ode"
N1 = 100
N2 = 100
alpha = 0.99
M = 2000.0
Lx = 100.0
Ly = 50.0
T1 = 1.0
T2 = 1.0
v0 = 1e-3
t_end = 1e5
[record]
per_decade = 20
"""


@pytest.fixture
def cfgfile(tmp_path):
    p = tmp_path / "scene.toml"
    p.write_text(ODE_CFG)
    return p


def invoke(*args, cwd=None):
    runner = CliRunner()
    old = os.getcwd()
    try:
        if cwd:
            os.chdir(cwd)
        return runner.invoke(main, [str(a) for a in args], catch_exceptions=False)
    finally:
        os.chdir(old)


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def assert_one_line_error(result, fragment):
    assert result.exit_code != 0, result.output
    err = result.stderr.strip()
    assert err.count("\n") == 0, err
    assert "Traceback" not in result.output
    assert fragment in err, err


def test_help_does_not_import_heavy_libraries():
    code = (
        "import sys; import piston_cli.cli as c;"
        "heavy = [m for m in ('numba', 'scipy', 'h5py', 'matplotlib', 'numpy') if m in sys.modules];"
        "print(','.join(heavy))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_python_dash_m_and_version():
    out = subprocess.run([sys.executable, "-m", "piston_cli", "--version"], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0 and "granpiston" in out.stdout


def test_validate_prints_resolved_config(cfgfile):
    r = invoke("validate", cfgfile, "--set", "alpha=0.95", "--set", "ode.closure=enskog")
    assert r.exit_code == 0, r.output
    assert "alpha = 0.95" in r.stdout and 'closure = "enskog"' in r.stdout and "x0 = 50.0" in r.stdout


@pytest.mark.parametrize(
    "sets, fragment",
    [
        (["alpah=0.5"], "did you mean 'alpha'"),
        (["alpha=1.5"], "alpha = 1.5: outside the allowed range (0, 1]"),
        (["N1=-4"], "N1 = -4"),
        (["N1=2.5"], "must be an integer"),
        (["Lx=0"], "Lx = 0.0"),
        (["T2=-1"], "T2 = -1.0"),
        (["M=0"], "M = 0.0"),
        (["x0=101"], "x0 = 101.0"),
        (["N1=100000"], "area fraction"),
        (["P2=0.1"], "P2 = 0.1 with N2 = 100"),
        (["N1='many'"], "must be an integer"),
        (["model='md'", "N1=0", "N2=0"], "N1 = N2 = 0: the MD needs at least one disk"),
    ],
)
def test_bad_input_one_line_and_existing_output_untouched(tmp_path, cfgfile, sets, fragment):
    out = tmp_path / "old.h5"
    out.write_bytes(b"precious results")
    before = digest(out)
    args = ["run", cfgfile, "-o", out, "--overwrite"]
    for s in sets:
        args += ["--set", s]
    r = invoke(*args)
    assert_one_line_error(r, fragment)
    assert digest(out) == before
    r = invoke("validate", cfgfile, *sum((["--set", s] for s in sets), []))
    assert_one_line_error(r, fragment)


def test_malformed_toml_and_missing_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("N1 = 100\nalpha = \n")
    assert_one_line_error(invoke("run", bad), "line 2")
    assert_one_line_error(invoke("validate", tmp_path / "none.toml"), "no such configuration file")


def test_output_paths(tmp_path, cfgfile):
    assert_one_line_error(invoke("run", cfgfile, "-o", tmp_path / "nodir" / "x.h5"), "does not exist")
    assert_one_line_error(invoke("run", cfgfile, "-o", tmp_path), "is a directory")
    assert_one_line_error(invoke("run", cfgfile, "-o", "/proc/granpiston-test.h5"), "cannot")
    out = tmp_path / "exists.h5"
    out.write_bytes(b"keep me")
    assert_one_line_error(invoke("run", cfgfile, "-o", out), "pass --overwrite")
    assert out.read_bytes() == b"keep me"
    assert_one_line_error(invoke("run", cfgfile, "-o", tmp_path / "new.h5", "--resume"), "nothing to resume")


def test_ode_run_writes_h5md_and_default_name(tmp_path, cfgfile):
    r = invoke("run", cfgfile, cwd=tmp_path)
    assert r.exit_code == 0, r.output
    out = tmp_path / "scene.h5"  # derived from the config file name
    assert out.exists() and "ODE run completed" in r.stdout
    with h5py.File(out, "r") as f:
        assert list(f["h5md"].attrs["version"]) == [1, 1]
        p = f["parameters"].attrs
        assert p["status"] == "completed" and p["model"] == "ode"
        x = f["observables/piston/position/value"][:]
        t = f["observables/piston/position/time"][:]
        assert np.isfinite(x).all() and t[0] == 0.0
        assert f["observables/left/temperature/time"].id == f["observables/piston/position/time"].id
    # a second run refuses to overwrite, --overwrite replaces, identical bytes of data
    assert invoke("run", cfgfile, cwd=tmp_path).exit_code != 0
    r2 = invoke("run", cfgfile, "--overwrite", "-q", cwd=tmp_path)
    assert r2.exit_code == 0 and r2.stdout == ""


def test_resume_of_completed_run_is_a_no_op(tmp_path, cfgfile):
    out = tmp_path / "a.h5"
    assert invoke("run", cfgfile, "-o", out, "-q").exit_code == 0
    before = digest(out)
    r = invoke("run", cfgfile, "-o", out, "--resume")
    assert r.exit_code == 0 and "already completed" in r.stderr
    assert digest(out) == before
    r = invoke("run", cfgfile, "-o", out, "--resume", "--set", "alpha=0.9")
    assert_one_line_error(r, "configuration differs")


def test_theory_json(cfgfile):
    r = invoke("theory", cfgfile, "--json")
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    flat = json.dumps(d)
    assert "Gamma" in flat and "t0" in flat
    r = invoke("theory", cfgfile)
    assert r.exit_code == 0 and "Gamma" in r.stdout


LONG_ODE = """
model = "ode"
N1 = 100
N2 = 100
alpha = 1.0
M = 2000.0
Lx = 100.0
Ly = 50.0
T1 = 1.0
T2 = 1.0
v0 = 0.05
t_end = 1e9
[record]
dt = 50.0
"""


def test_kill_minus_9_of_long_ode_run_leaves_readable_file(tmp_path):
    """Elastic oscillations forever (alpha = 1), 2e7 samples: the run streams; kill -9 it."""
    cfg = tmp_path / "long.toml"
    cfg.write_text(LONG_ODE)
    out = tmp_path / "long.h5"
    proc = subprocess.Popen(
        [sys.executable, "-m", "piston_cli", "run", str(cfg), "-o", str(out), "-q", "--flush-every", "0.2"],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )
    try:
        deadline = time.monotonic() + 60
        n = 0
        while time.monotonic() < deadline:
            time.sleep(0.5)
            if out.exists():
                try:
                    with h5py.File(out, "r") as f:
                        n = f["observables/piston/position/value"].shape[0]
                except OSError:
                    n = 0
                if n > 200:
                    break
        assert proc.poll() is None, proc.stderr.read().decode()
        assert n > 200
        time.sleep(0.5)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    with h5py.File(out, "r") as f:
        v = f["observables/piston/position/value"][:]
        t = f["observables/piston/position/time"][:]
        assert len(v) >= n and len(t) == len(v)
        assert np.isfinite(v).all() and (np.diff(t) > 0).all()
        assert f["parameters"].attrs["status"] == "running"


def test_sigint_marks_interrupted_and_exits_nonzero(tmp_path):
    cfg = tmp_path / "long.toml"
    cfg.write_text(LONG_ODE)
    out = tmp_path / "long.h5"
    proc = subprocess.Popen(
        [sys.executable, "-m", "piston_cli", "run", str(cfg), "-o", str(out), "-q"],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )
    deadline = time.monotonic() + 60
    while not out.exists() and time.monotonic() < deadline:
        time.sleep(0.2)
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err.decode()
    assert err.decode().count("\n") == 1 and "--resume" in err.decode()
    with h5py.File(out, "r") as f:
        assert f["parameters"].attrs["status"] == "interrupted"
        assert f["parameters"].attrs["stop_reason"] == "interrupted"
        assert np.isfinite(f["observables/piston/position/value"][:]).all()


def test_summary_names_compilation_instead_of_a_misleading_rate():
    from piston_cli.runner import RunSummary

    kw = dict(out=Path("x.h5"), model="md", status="completed", stop_reason="t_end", t_final=1e7,
              wall_seconds=2.0, X=50.0, T1=1e-8, T2=1e-8, events=4_000_000, collisions=3_000_000)
    warm = RunSummary(**kw).text()
    cold = RunSummary(**kw, compiled=4).text()
    assert "(1.50 M/s)" in warm and "compilation" not in warm
    assert "M/s" not in cold and "numba compilation" in cold
    assert "3,000,000 collisions" in cold and "final X = 50" in cold
    # the rate is the simulation's own (the engine's run_md), not the command's wall time with
    # its imports and placement; the wall time shown is the whole run's
    sim = RunSummary(**kw, sim_seconds=1.5).text()
    assert "(2.00 M/s)" in sim and "wall 2.00 s" in sim


def test_summary_of_a_resumed_run_gives_no_rate():
    from piston_cli.runner import RunSummary

    kw = dict(out=Path("x.h5"), model="md", status="completed", stop_reason="t_end", t_final=1e7,
              wall_seconds=2.0, X=50.0, T1=1e-8, T2=1e-8, events=4_000_000, collisions=3_000_000)
    text = RunSummary(**kw, resumed=True).text()
    # the counts are the whole run's, the wall time this session's: their ratio is no rate
    assert "M/s" not in text and "wall 2.00 s since the resume" in text


def test_output_that_is_the_config_is_refused(tmp_path, cfgfile):
    before = digest(cfgfile)
    r = invoke("run", cfgfile, "-o", cfgfile, "--overwrite")
    assert_one_line_error(r, "is the configuration file itself")
    assert r.exit_code == 3 and digest(cfgfile) == before


def _empty_run(path):
    """An output as a run killed before its first flush leaves it: no samples, status running."""
    from piston_cli.io.h5md import H5MDWriter
    from piston_cli.runner import ODE_OBSERVABLES

    w = H5MDWriter(path, observables=ODE_OBSERVABLES, config_toml=ODE_CFG, seed=0, version="test")
    w.set_status("running", "")
    w.close()
    return path


def test_quicklook_writes_only_the_format_asked_for(tmp_path, cfgfile):
    out = tmp_path / "r.h5"
    assert invoke("run", cfgfile, "-o", out).exit_code == 0
    png = tmp_path / "q.png"
    png.write_bytes(b"an unrelated figure")
    r = invoke("plot", out, "-o", tmp_path / "q.pdf")
    assert r.exit_code == 0, r.output
    assert (tmp_path / "q.pdf").read_bytes()[:4] == b"%PDF" and png.read_bytes() == b"an unrelated figure"
    r = invoke("plot", out, "-o", tmp_path / "q.svg")
    assert_one_line_error(r, "unknown figure format '.svg'")
    assert r.exit_code == 3 and not (tmp_path / "q.svg").exists()
    r = invoke("plot", out, "-o", tmp_path / "Q.PNG")  # the name as given
    assert r.exit_code == 0 and (tmp_path / "Q.PNG").read_bytes()[:4] == b"\x89PNG"
    r = invoke("compare", out, out, "-o", tmp_path / "c.h5")
    assert_one_line_error(r, "unknown figure format '.h5'")
    assert r.exit_code == 3 and not (tmp_path / "c.h5").exists()


def test_output_that_is_the_from_run_is_refused(tmp_path, cfgfile):
    src = tmp_path / "src.h5"
    assert invoke("run", cfgfile, "-o", src).exit_code == 0
    before = digest(src)
    r = invoke("run", cfgfile, "--from", src, "--at", "100", "-o", src, "--overwrite")
    assert_one_line_error(r, "is the run given to --from")
    assert r.exit_code == 3 and digest(src) == before


def test_plot_and_compare_of_a_run_without_samples(tmp_path, cfgfile):
    good = tmp_path / "good.h5"
    assert invoke("run", cfgfile, "-o", good).exit_code == 0
    empty = _empty_run(tmp_path / "empty.h5")
    assert_one_line_error(invoke("plot", empty), "holds no samples yet (status running)")
    for pair in ((empty, good), (good, empty)):
        assert_one_line_error(invoke("compare", *pair), "empty.h5: holds 0 sample(s)")
