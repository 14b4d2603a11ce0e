"""Several configurations in one `granpiston run`, and what a single run imports.

A batch runs each configuration into its own file, reports a failing one in a line and goes on;
runs in one process are independent (an MD run in a batch is bit for bit the same run alone).
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from cli_in import invoke  # tests/cli_in.py

ROOT = Path(__file__).resolve().parents[1]

ODE = """model = "ode"
N1 = 100
N2 = 100
alpha = 0.99
M = 2000.0
Lx = 100.0
Ly = 50.0
T1 = 1.0
T2 = 1.0
v0 = 0.02236
t_end = 2000.0
[record]
per_decade = 20
"""

# 60 disks for 2,000 time units: the size of the start-up measurements (docs/startup.md)
MD = """model = "md"
N1 = 30
N2 = 30
alpha = 0.99
M = 2000.0
Lx = 100.0
Ly = 50.0
T1 = 1.0
T2 = 1.0
t_end = 2000.0
seed = 3
[record]
per_decade = 20
"""




def final(path):
    with h5py.File(path, "r") as f:
        status = f["parameters"].attrs["status"]
        x = f["observables/piston/position/value"][:]
    return (status.decode() if isinstance(status, bytes) else str(status)), x


@pytest.mark.timeout(600)
def test_batch_runs_every_config_and_reports_the_bad_one(tmp_path):
    (tmp_path / "ode.toml").write_text(ODE)
    (tmp_path / "bad.toml").write_text(ODE.replace("N1 = 100", "N1 = -3"))
    (tmp_path / "md.toml").write_text(MD)
    r = invoke(tmp_path, "run", "ode.toml", "bad.toml", "md.toml", "-q")
    assert r.exit_code == 2, r.output  # the bad file's ConfigError code
    err = r.stderr.strip().splitlines()
    assert len(err) == 2 and "Traceback" not in r.output, err
    assert err[0].startswith("granpiston: error: bad.toml:") and "N1" in err[0]
    assert err[1] == "granpiston: error: 1 of 3 configurations failed (bad.toml); the other 2 completed"
    assert not (tmp_path / "bad.h5").exists()
    for name in ("ode", "md"):
        status, x = final(tmp_path / f"{name}.h5")
        assert status == "completed" and len(x) > 10


@pytest.mark.timeout(600)
def test_md_runs_in_one_process_are_independent(tmp_path):
    """The same MD configuration twice in a batch, and alone in another process: one trajectory."""
    for name in ("a", "b"):
        (tmp_path / f"{name}.toml").write_text(MD)
    r = invoke(tmp_path, "run", "a.toml", "b.toml", "-o", "out")
    assert r.exit_code == 0, r.output
    assert r.output.strip().splitlines()[-1] == "run: all 2 configurations completed"
    (tmp_path / "alone").mkdir()
    subprocess.run([sys.executable, "-m", "piston_cli", "run", str(tmp_path / "a.toml"), "-q"],
                   cwd=tmp_path / "alone", check=True, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    _, xa = final(tmp_path / "out" / "a.h5")
    _, xb = final(tmp_path / "out" / "b.h5")
    _, x1 = final(tmp_path / "alone" / "a.h5")
    assert np.array_equal(xa, xb) and np.array_equal(xa, x1)
    assert np.ptp(xa) > 0  # the piston moved: a real trajectory was compared


def test_batch_output_must_be_a_directory(tmp_path):
    (tmp_path / "a.toml").write_text(ODE)
    (tmp_path / "b.toml").write_text(ODE)
    (tmp_path / "taken.h5").write_bytes(b"keep me")
    r = invoke(tmp_path, "run", "a.toml", "b.toml", "-o", "taken.h5")
    assert r.exit_code == 3 and "names a directory" in r.stderr, r.output
    assert (tmp_path / "taken.h5").read_bytes() == b"keep me"
    assert not (tmp_path / "a.h5").exists()


def test_batch_refuses_two_configs_with_one_output(tmp_path):
    for d in ("x", "y"):
        (tmp_path / d).mkdir()
        (tmp_path / d / "a.toml").write_text(ODE)
    r = invoke(tmp_path, "run", "x/a.toml", "y/a.toml")
    assert r.exit_code == 3 and "would both write a.h5" in r.stderr, r.output
    assert not (tmp_path / "a.h5").exists()


def test_batch_rejects_from(tmp_path):
    (tmp_path / "a.toml").write_text(ODE)
    r = invoke(tmp_path, "run", "a.toml", "a.toml", "--from", "x.h5", "--at", "1")
    assert r.exit_code == 2 and "--from takes one CONFIG" in r.stderr


def _imported_by_run(tmp_path, text):
    """The heavy modules in sys.modules after one `run` of ``text`` in a fresh process."""
    (tmp_path / "c.toml").write_text(text)
    code = (
        "import sys, json; from piston_cli.cli import main\n"
        "try: main(['run', 'c.toml', '-q'])\n"
        "except SystemExit as e: assert not e.code, e.code\n"
        "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in "
        "('numba', 'llvmlite', 'matplotlib', 'scipy', 'piston_cli'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                         env=dict(os.environ, PYTHONPATH=str(ROOT)), timeout=600)
    assert out.returncode == 0, out.stderr
    assert final(tmp_path / "c.h5")[0] == "completed"
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


# the fig. 1 scene, and a collapse of the colder side (a terminal event, the collapse extrapolation)
COLLAPSE = ODE.replace("T2 = 1.0", "T2 = 0.8").replace("alpha = 0.99", "alpha = 0.95").replace("t_end = 2000.0", "t_end = 1.0e6")


@pytest.mark.timeout(600)
@pytest.mark.parametrize("text", [ODE, COLLAPSE], ids=["fig1", "collapse"])
def test_ode_run_imports_no_md_no_scipy_and_no_plotting(tmp_path, text):
    mods = _imported_by_run(tmp_path, text)
    assert "piston_cli.ode" in mods and "piston_cli.ode_solver" in mods  # the check sees imports
    # no scipy at all: DOP853 is piston_cli.ode_solver (scipy.integrate's import alone is 0.5 s)
    unwanted = {m for m in mods if m.split(".")[0] in ("numba", "llvmlite", "matplotlib", "scipy")
                or m.startswith("piston_cli.md") or m == "piston_cli.theory"}
    assert not unwanted, sorted(unwanted)


@pytest.mark.timeout(600)
def test_md_run_imports_no_ode_and_no_plotting(tmp_path):
    mods = _imported_by_run(tmp_path, MD)
    assert "numba" in mods and "piston_cli.md.kernel" in mods
    unwanted = {m for m in mods if m.split(".")[0] == "matplotlib"
                or m in ("piston_cli.ode", "piston_cli.theory", "scipy.integrate", "scipy.optimize")}
    assert not unwanted, sorted(unwanted)


def test_the_executable_keeps_exit_codes_and_output(tmp_path):
    """`python -m piston_cli` ends through cli.entry (os._exit after the atexit handlers and a
    flush): the output through a pipe is whole and the exit codes are the commands'."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-m", "piston_cli"]
    out = subprocess.run([*cmd, "scenes"], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert out.returncode == 0 and len(out.stdout.splitlines()) == len(list((ROOT / "piston_cli" / "scenes").glob("*.toml")))
    (tmp_path / "ode.toml").write_text(ODE)
    (tmp_path / "bad.toml").write_text("model = \"ode\"\nN1 = [\n")
    out = subprocess.run([*cmd, "run", "ode.toml", "bad.toml"], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert out.returncode == 2, out.stderr
    assert out.stdout.startswith("ODE run completed") and "malformed TOML" in out.stderr
    assert final(tmp_path / "ode.h5")[0] == "completed"
    out = subprocess.run([*cmd, "--version"], capture_output=True, text=True, env=env)
    assert out.returncode == 0 and "granpiston" in out.stdout
