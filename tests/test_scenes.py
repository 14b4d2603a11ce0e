"""The packaged scenes: named instead of a path, listed, and found by a plain (wheel) install."""

import json
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import h5py
import pytest

from piston_cli import scenes
from cli_in import invoke  # tests/cli_in.py
from piston_cli.config import config_hash, load_config

ROOT = Path(__file__).resolve().parents[1]




def test_every_figure_scene_is_packaged():
    from piston_cli.scene_runs import SCENES

    files = {p.stem for p in (ROOT / "piston_cli" / "scenes").glob("*.toml")}
    assert set(scenes.names()) == files and {"fig1", "ode_fig1"} <= files
    assert {Path(f).stem for f, _ in SCENES.values()} <= files
    for name in files:  # each one valid as it ships
        assert load_config(name).t_end > 0


def test_scenes_lists_one_line_each(tmp_path):
    r = invoke(tmp_path, "scenes")
    assert r.exit_code == 0
    lines = r.output.strip().splitlines()
    assert [ln.split()[0] for ln in lines] == scenes.names()
    for ln in lines:
        name, text = ln.split(None, 1)
        first = next(s for s in scenes.path(name).read_text().splitlines() if s.startswith("#"))
        assert text == first.lstrip("# ").strip() and len(text) > 20


def test_scenes_name_prints_an_editable_copy(tmp_path):
    r = invoke(tmp_path, "scenes", "fig5")
    assert r.exit_code == 0 and tomllib.loads(r.output)["N1"] == 50
    (tmp_path / "mine.toml").write_text(r.output)
    assert config_hash(load_config(tmp_path / "mine.toml")) == config_hash(load_config("fig5"))


def test_run_a_scene_by_name(tmp_path):
    r = invoke(tmp_path, "run", "ode_fig1", "--set", "t_end=1e3", "-q")
    assert r.exit_code == 0, r.output
    with h5py.File(tmp_path / "ode_fig1.h5", "r") as f:  # default output: <name>.h5 in the cwd
        stored = f["parameters"].attrs["config"]
    stored = stored.decode() if isinstance(stored, bytes) else stored
    assert tomllib.loads(stored)["v0"] == 0.02236 and tomllib.loads(stored)["t_end"] == 1e3


def test_theory_and_validate_by_name(tmp_path):
    r = invoke(tmp_path, "theory", "fig4a", "--json")
    assert r.exit_code == 0
    # the scene's comment: t_c = (8 N1 - M gamma1^2) sqrt(T1) / (2 gamma1 F) = 2799.85
    assert json.loads(r.output)["eq9_tc"] == pytest.approx(2799.85, abs=0.01)
    r = invoke(tmp_path, "validate", "fig2b", "--set", "alpha=0.9")
    assert r.exit_code == 0 and tomllib.loads(r.output)["alpha"] == 0.9


def test_a_local_file_wins_over_a_scene(tmp_path):
    (tmp_path / "fig1").write_text(scenes.path("fig1").read_text().replace("N1 = 100", "N1 = 7"))
    r = invoke(tmp_path, "validate", "fig1")
    assert r.exit_code == 0 and tomllib.loads(r.output)["N1"] == 7


def test_the_old_configs_paths_still_resolve(tmp_path):
    """configs/<scene>.toml (the layout before the scenes were packaged, kept in old sweep indexes
    and notes) names the scene when no such file exists."""
    a = invoke(tmp_path, "validate", "configs/fig5.toml")
    b = invoke(tmp_path, "validate", "fig5")
    assert a.exit_code == 0 and a.output == b.output


def test_unknown_scene_is_one_line(tmp_path):
    r = invoke(tmp_path, "run", "fig9")
    assert r.exit_code == 2 and "Traceback" not in r.output
    err = r.stderr.strip()
    assert "\n" not in err and "fig9: no such configuration file or scene" in err and "fig1" in err


def test_sweep_takes_a_scene_name(tmp_path):
    r = invoke(tmp_path, "sweep", "fig2b", "--seeds", "3", "-o", "side", "--dry-run")
    by_path = invoke(tmp_path, "sweep", scenes.path("fig2b"), "--seeds", "3", "-o", "side", "--dry-run")
    assert r.exit_code == 0 and len(r.stdout.strip().splitlines()) == 3 and r.stdout == by_path.stdout


# --------------------------------------------------------------------------------------------
# A plain install: the wheel in a fresh virtual environment, run from outside the checkout.

def _site_packages() -> list[str]:
    return [p for p in sys.path if p.endswith("site-packages") and Path(p).is_dir()]


@pytest.mark.slow
@pytest.mark.timeout(2400)
def test_wheel_install_runs_a_scene_and_a_figure_anywhere(tmp_path):
    """Build the wheel (offline, no build isolation), install it into a new venv that sees this
    environment's dependencies (a .pth line, not its packages: the checkout's editable install
    is not on that path), and from a directory outside the checkout run a scene by name and
    regenerate fig. 4. The installed copy compiles its own numba kernels (a new install: a cold
    cache, ~1-2 min)."""
    src = tmp_path / "src"
    src.mkdir()
    for f in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / f, src / f)
    shutil.copytree(ROOT / "piston_cli", src / "piston_cli",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc"))
    pip = [sys.executable, "-m", "pip"]
    subprocess.run([*pip, "wheel", "-q", "--no-deps", "--no-build-isolation", "--no-index",
                    "-w", str(tmp_path / "dist"), str(src)], check=True, cwd=tmp_path, timeout=600)
    wheel = next((tmp_path / "dist").glob("granpiston-*.whl"))
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    purelib = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                             capture_output=True, text=True, check=True).stdout.strip()
    Path(purelib, "deps.pth").write_text("\n".join(_site_packages()) + "\n")
    subprocess.run([*pip, "--python", str(py), "install", "-q", "--no-deps", "--no-index", str(wheel)],
                   check=True, timeout=600)
    shutil.rmtree(src)  # nothing of the checkout is left to find

    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "GRANPISTON_PRECOMPILE")}
    gp = str(venv / "bin" / "granpiston")

    def cli(*args, timeout=1200):
        return subprocess.run([gp, *args], cwd=work, env=env, capture_output=True, text=True, timeout=timeout)

    where = subprocess.run([str(py), "-c", "import piston_cli; print(piston_cli.__file__)"], cwd=work, env=env,
                           capture_output=True, text=True, check=True).stdout.strip()
    assert where.startswith(purelib), where
    r = cli("scenes")
    assert r.returncode == 0 and [ln.split()[0] for ln in r.stdout.splitlines()] == scenes.names()

    # a scene by name, shortened; the installed copy runs the checkout's trajectory bit for bit
    short = ["--set", "t_end=2000", "--set", "N1=30", "--set", "N2=30", "--set", "record.snapshots=[]"]
    r = cli("run", "fig1", *short, "-q")
    assert r.returncode == 0, r.stderr
    from piston_cli.runner import run

    here = run(load_config("fig1", short[1::2]), tmp_path / "here.h5", quiet=True)
    with h5py.File(work / "fig1.h5", "r") as f:
        x_installed = f["observables/piston/position/value"][:]
    with h5py.File(tmp_path / "here.h5", "r") as f:
        x_here = f["observables/piston/position/value"][:]
    assert x_installed.tolist() == x_here.tolist() and x_here[-1] == here.X

    # a figure of the paper: its scenes come from the package
    r = cli("plot", "--figure", "4", "--data", "data", "-o", "figs")
    assert r.returncode == 0, r.stderr
    assert (work / "figs" / "fig4.png").stat().st_size > 10_000
    fig4a = next((work / "data").glob("fig4a-*.h5"))
    with h5py.File(fig4a, "r") as f:
        tc = float(f["parameters"].attrs["collapse_time"])
    assert tc == pytest.approx(2799.85, rel=1e-3)  # eq. 9's t_c for the fig4a scene
