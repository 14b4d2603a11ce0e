"""Log-spaced snapshots, `granpiston movie` (decoded back) and `granpiston export` (read back by
gsd, OVITO, ASE and MDAnalysis): frame counts, frame sizes, positions, types, box, time."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from piston_cli import runner
from piston_cli.cli import main
from piston_cli.config import from_dict
from piston_cli.errors import ConfigError, GranpistonError
from piston_cli.io.h5md import read_run
from piston_cli.sampling import sample_times, snapshot_times

SCENE = dict(N1=30, N2=30, alpha=0.9, M=50.0, Lx=30.0, Ly=15.0, T1=1.0, T2=1.0, t_end=2e3, seed=3,
             record={"per_decade": 20, "t_min": 1.0, "snapshots_per_decade": 5, "snapshot_velocities": True})


def scene(**record):
    """SCENE with record keys replaced (None: the key left out, its default)."""
    rec = {k: v for k, v in {**SCENE["record"], **record}.items() if v is not None}
    return from_dict({**SCENE, "record": rec})


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("viz") / "run.h5"
    runner.run(scene(), path, quiet=True)
    return path


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def one_line_error(result, fragment):
    assert result.exit_code != 0
    err = result.stderr if hasattr(result, "stderr") else result.output
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert fragment in err, err


# ------------------------------------------------------------------------ log-spaced snapshots
def test_snapshot_times_log_grid():
    cfg = scene()
    t = snapshot_times(cfg.record, cfg.t_end)
    # 0, t_end and 10**(j/5) for j = 0..16 (10**3.2 = 1585 < 2000 < 10**3.4)
    expect = np.concatenate([[0.0], 10.0 ** (np.arange(17) / 5), [2e3]])
    np.testing.assert_allclose(t, expect, rtol=1e-15)
    assert np.all(np.diff(t) > 0)
    # 5 divides 20: every frame is a sample, so the piston position of a frame is exact
    assert np.isin(t, sample_times(cfg.record, cfg.t_end)).all()
    # explicit snapshots are kept; without snapshots_per_decade the schedule is record.snapshots
    both = scene(snapshots=[7.0, 1e3])
    assert {7.0, 1e3} <= set(snapshot_times(both.record, both.t_end).tolist())
    plain = scene(snapshots_per_decade=None, snapshots=[5.0, 1.0])
    assert snapshot_times(plain.record, plain.t_end).tolist() == [1.0, 5.0]


@pytest.mark.parametrize("bad, fragment", [(0, "record.snapshots_per_decade = 0: allowed range [1, 1000]"),
                                           (5000, "record.snapshots_per_decade = 5000")])
def test_snapshots_per_decade_range(bad, fragment):
    with pytest.raises(ConfigError, match=fragment.replace("[", r"\[").replace("]", r"\]")):
        scene(snapshots_per_decade=bad)


@pytest.mark.timeout(600)
def test_log_snapshots_leave_the_trajectory_alone(run_file, tmp_path):
    """Frames are taken without touching the dynamics: the samples are the same bits without them."""
    ref = tmp_path / "nosnap.h5"
    runner.run(scene(snapshots_per_decade=None), ref, quiet=True)
    a, b = read_run(run_file), read_run(ref)
    assert np.array_equal(a.time, b.time)
    for k in b.obs:
        assert np.array_equal(a.obs[k], b.obs[k]), k
    assert len(b.snapshot_time) == 0
    cfg = scene()
    np.testing.assert_array_equal(a.snapshot_time, snapshot_times(cfg.record, cfg.t_end))
    assert a.positions.shape == (19, 60, 2) and a.velocities.shape == (19, 60, 2)
    # disks stay inside the box, on their side of the piston (x = X at the frame's sample)
    X = np.interp(a.snapshot_time, a.time, a.obs["piston/position"])
    r = cfg.sigma / 2
    left = a.species == 0
    assert np.all(a.positions[:, left, 0] <= X[:, None] - r + 1e-9)
    assert np.all(a.positions[:, ~left, 0] >= X[:, None] + r - 1e-9)
    assert np.all((a.positions[..., 1] >= r - 1e-9) & (a.positions[..., 1] <= cfg.Ly - r + 1e-9))


# ------------------------------------------------------------------------------------- movie
def _near(img, rgb, tol=40):
    return np.all(np.abs(img.astype(int) - np.array(rgb)) <= tol, axis=-1)


@pytest.mark.timeout(600)
def test_movie_gif_frames_and_size(run_file, tmp_path):
    from PIL import Image

    out = tmp_path / "m.gif"
    r = invoke("movie", run_file, "-o", out, "--width", 480)
    assert r.exit_code == 0, r.output
    assert "19 frames, 480 x 208 px" in r.output
    with Image.open(out) as im:
        assert im.n_frames == 19 and im.size == (480, 208)
        im.seek(0)
        rgb = np.asarray(im.convert("RGB"))
    # both chambers' colours (quick look's blue and red) are on the first frame
    assert _near(rgb, (0x1F, 0x77, 0xB4)).sum() > 50 and _near(rgb, (0xD6, 0x27, 0x28)).sum() > 50


@pytest.mark.timeout(600)
def test_movie_mp4_decodes(run_file, tmp_path):
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg", reason="the mp4 encoder (extra 'movie') is not installed")
    out = tmp_path / "m.mp4"
    r = invoke("movie", run_file, "-o", out, "--color", "speed", "--fps", 5, "--width", 640)
    assert r.exit_code == 0, r.output
    reader = imageio_ffmpeg.read_frames(str(out))
    meta = reader.__next__()
    assert tuple(meta["size"]) == (640, 272)
    assert abs(meta["fps"] - 5) < 1e-6
    frames = [np.frombuffer(f, np.uint8) for f in reader]
    assert len(frames) == 19 and all(f.size == 640 * 272 * 3 for f in frames)
    assert not os.path.exists(tmp_path / ".m.partial.mp4")


def test_movie_errors_leave_files_alone(run_file, tmp_path, monkeypatch):
    import sys

    existing = tmp_path / "old.gif"
    existing.write_bytes(b"not ours to replace")
    h = digest(existing)
    one_line_error(invoke("movie", run_file, "-o", existing), "exists; use --overwrite")
    one_line_error(invoke("movie", run_file, "-o", tmp_path / "m.avi"), "movie writes .mp4 or .gif")
    # a run without snapshots, an ODE run
    plain = tmp_path / "plain.h5"
    runner.run(from_dict({**SCENE, "model": "ode", "v0": 1e-3, "record": {"per_decade": 20}}), plain, quiet=True)
    one_line_error(invoke("movie", plain, "-o", tmp_path / "p.gif"), "an ODE run has no particles")
    one_line_error(invoke("export", plain, "-o", tmp_path / "p.gsd"), "record MD snapshots")
    # the encoder missing: one line naming the extra to install, nothing written
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    one_line_error(invoke("movie", run_file, "-o", tmp_path / "m.mp4"), "pip install 'granpiston[movie]'")
    assert not (tmp_path / "m.mp4").exists()
    assert digest(existing) == h
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.gif", "plain.h5"]


def test_movie_speed_needs_velocities(tmp_path):
    path = tmp_path / "novel.h5"
    runner.run(scene(snapshot_velocities=False, snapshots_per_decade=1), path, quiet=True)
    one_line_error(invoke("movie", path, "-o", tmp_path / "m.gif", "--color", "speed"), "snapshot_velocities = true")


# ------------------------------------------------------------------------------------ export
def _reference(run_file):
    d = read_run(run_file)
    X = np.interp(d.snapshot_time, d.time, d.obs["piston/position"])
    return d, X


@pytest.mark.timeout(300)
def test_export_gsd_reads_back(run_file, tmp_path):
    gsd_hoomd = pytest.importorskip("gsd.hoomd", reason="gsd (extra 'export') is not installed")
    out = tmp_path / "run.gsd"
    r = invoke("export", run_file, "--format", "gsd", "-o", out)
    assert r.exit_code == 0 and "19 frames (gsd)" in r.output, r.output
    d, X = _reference(run_file)
    with gsd_hoomd.open(str(out)) as f:
        assert len(f) == 19
        for k in (0, 9, 18):
            fr = f[k]
            assert fr.particles.N == 61 and fr.configuration.dimensions == 2
            assert fr.particles.types == ["left", "right", "piston"]
            np.testing.assert_array_equal(fr.particles.typeid, np.r_[d.species, 2])
            np.testing.assert_allclose(fr.configuration.box, [30.0, 15.0, 1.0, 0, 0, 0])
            shift = np.array([15.0, 7.5])
            np.testing.assert_allclose(fr.particles.position[:60, :2], d.positions[k] - shift, atol=2e-5)
            np.testing.assert_allclose(fr.particles.position[60, :2], [X[k] - 15.0, 0.0], atol=2e-5)
            np.testing.assert_allclose(fr.particles.velocity[:60, :2], d.velocities[k], rtol=1e-6, atol=1e-6)
            assert fr.log["granpiston/time"][0] == d.snapshot_time[k]
            assert fr.log["granpiston/piston_position"][0] == X[k]
            assert fr.configuration.step == k


@pytest.mark.timeout(300)
def test_export_read_by_ovito(run_file, tmp_path):
    try:
        from ovito.io import import_file
    except Exception as exc:  # e.g. missing libGL/libEGL on a headless machine
        pytest.skip(f"OVITO's Python module cannot be imported here ({type(exc).__name__}: {exc}); "
                    "the gsd and ASE read-backs still check the files")
    d, X = _reference(run_file)
    gsd_out, xyz_out = tmp_path / "run.gsd", tmp_path / "run.xyz"
    assert invoke("export", run_file, "-o", gsd_out).exit_code == 0
    assert invoke("export", run_file, "-o", xyz_out).exit_code == 0
    p = import_file(str(gsd_out))
    assert p.source.num_frames == 19
    data = p.compute(18)
    assert data.particles.count == 61
    assert [t.name for t in data.particles.particle_types.types] == ["left", "right", "piston"]
    np.testing.assert_array_equal(np.asarray(data.particles.particle_types), np.r_[d.species, 2])
    cell = np.asarray(data.cell[...])
    np.testing.assert_allclose(cell[:, :3], np.diag([30.0, 15.0, 1.0]))
    np.testing.assert_allclose(cell[:2, 3], [-15.0, -7.5])  # HOOMD's box is centred at 0
    np.testing.assert_allclose(np.asarray(data.particles.positions)[:60, :2], d.positions[18] - [15.0, 7.5], atol=2e-5)
    assert data.attributes["granpiston/time"] == d.snapshot_time[18]
    p = import_file(str(xyz_out))
    assert p.source.num_frames == 19
    data = p.compute(9)
    np.testing.assert_allclose(np.asarray(data.particles.positions)[:60, :2], d.positions[9], rtol=1e-12)
    np.testing.assert_allclose(np.asarray(data.particles["Radius"]), 0.5)
    np.testing.assert_allclose(np.asarray(data.cell[...])[:, :3], np.diag([30.0, 15.0, 1.0]))
    assert data.attributes["Time"] == d.snapshot_time[9]


@pytest.mark.timeout(300)
def test_export_xyz_read_by_ase(run_file, tmp_path):
    ase_io = pytest.importorskip("ase.io", reason="ASE is not installed")
    out = tmp_path / "run.xyz"
    r = invoke("export", run_file, "-o", out)
    assert r.exit_code == 0 and "19 frames (xyz)" in r.output, r.output
    d, X = _reference(run_file)
    frames = ase_io.read(str(out), index=":")
    assert len(frames) == 19
    for k in (0, 18):
        a = frames[k]
        np.testing.assert_array_equal(a.positions[:60, :2], d.positions[k])  # %.17g: exact
        np.testing.assert_array_equal(a.positions[60], [X[k], 7.5, 0.0])
        np.testing.assert_array_equal(a.arrays["chamber"], np.r_[d.species, 2])
        assert a.get_chemical_symbols()[-1] == "X" and set(a.get_chemical_symbols()[:60]) == {"H", "He"}
        np.testing.assert_allclose(a.cell[:], np.diag([30.0, 15.0, 1.0]))
        assert a.info["Time"] == d.snapshot_time[k]
        np.testing.assert_array_equal(a.get_velocities()[:60, :2] if "momenta" in a.arrays else a.arrays["velo"][:60, :2],
                                      d.velocities[k])


@pytest.mark.timeout(300)
def test_export_gsd_read_by_mdanalysis(run_file, tmp_path):
    """MDAnalysis reads the GSD export (its H5MD reader needs a 3D layout, docs/output.md)."""
    mda = pytest.importorskip("MDAnalysis", reason="MDAnalysis is not installed")
    out = tmp_path / "run.gsd"
    assert invoke("export", run_file, "-o", out).exit_code == 0
    d, _ = _reference(run_file)
    u = mda.Universe(str(out))
    assert u.trajectory.n_frames == 19 and len(u.atoms) == 61
    u.trajectory[5]
    np.testing.assert_allclose(u.atoms.positions[:60, :2], d.positions[5] - [15.0, 7.5], atol=2e-5)
    np.testing.assert_allclose(u.dimensions[:3], [30.0, 15.0, 1.0])


def test_export_errors(run_file, tmp_path):
    one_line_error(invoke("export", run_file, "-o", tmp_path / "x.pdb"), "give --format gsd|xyz")
    one_line_error(invoke("export", run_file, "-o", run_file, "--format", "gsd", "--overwrite"), "is the run file itself")
    with pytest.raises(GranpistonError, match="no such file"):
        from piston_cli.export import export

        export(tmp_path / "missing.h5", tmp_path / "y.gsd")
    assert sorted(p.name for p in tmp_path.iterdir()) == []


@pytest.mark.timeout(600)
@pytest.mark.parametrize("stop_after", [3, 40])
def test_resume_with_log_snapshots_bit_for_bit(tmp_path, monkeypatch, stop_after):
    """Snapshot stops leave the samples in the kernel's buffer (engine.run_md); an interrupt and a
    resume in between still give the samples and frames of an uninterrupted run."""
    from piston_cli.md import engine
    from piston_cli.md.sink import MemoryWriter, run_in_memory
    from piston_cli.runtime import RunControl

    class StopAfter(RunControl):
        def __init__(self, n):
            super().__init__(checkpoint_every=0.0)
            self.left = n

        def report(self, t, **info):
            self.left -= 1
            if self.left <= 0:
                self.request_stop("test")

    cfg = from_dict({**SCENE, "t_end": 300.0, "md": {"sync_events": 1000},
                     "record": {"dt": 1.0, "snapshots_per_decade": 50, "snapshot_velocities": True}})
    ra, wa = run_in_memory(cfg)
    monkeypatch.setattr(engine, "REPORT_SECONDS", 0.0)
    monkeypatch.setattr(engine, "BLOCK_SECONDS", 1e-4)
    wb = MemoryWriter()
    rb1, _ = run_in_memory(cfg, checkpoint_dir=tmp_path, control=StopAfter(stop_after), writer=wb)
    assert rb1.stop_reason == "interrupted" and 0 < rb1.t_final < cfg.t_end
    # the interrupted file holds every sample up to the stop (the buffer is drained first)
    assert wb.n_samples == np.count_nonzero(wa.time <= rb1.t_final)
    rb2, _ = run_in_memory(cfg, checkpoint_dir=tmp_path, resume=True, writer=wb)
    assert rb2.stop_reason == "t_end"
    assert np.array_equal(wa.time, wb.time)
    for k in wa.values:
        assert np.array_equal(wa[k], wb[k]), k
    assert len(wa.frames) == len(wb.frames) == len(snapshot_times(cfg.record, cfg.t_end))
    for (ta, pa, va), (tb, pb, vb) in zip(wa.frames, wb.frames):
        assert ta == tb and np.array_equal(pa, pb) and np.array_equal(va, vb)


def test_count_bar_draws_done_and_total():
    import io

    from piston_cli.progress import CountBar

    out = io.StringIO()
    bar = CountBar(1, "movie ", stream=out, min_interval=0.0)
    for k in range(1, 6):
        bar(k, 5)
    bar.close()
    last = out.getvalue().rstrip("\n").split("\r")[-1]
    assert "[" + "#" * 24 + "]" in last and "5 / 5 frames" in last and out.getvalue().endswith("\n")
    assert "2 / 5 frames" in out.getvalue()
