"""Checkpoint and resume: bit-for-bit continuation, interrupts, kill -9 (physics-free plumbing)."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from piston_cli.config import from_dict
from piston_cli.md import engine
from piston_cli.md.sink import MemoryWriter, run_in_memory
from piston_cli.runtime import RunControl


def small_cfg(**kw):
    base = dict(N1=60, N2=60, alpha=0.98, M=30.0, Lx=30.0, Ly=15.0, T1=1.0, T2=1.0, t_end=300.0,
                seed=5, md={"sync_events": 1000})
    base.update(kw)
    t_end = base["t_end"]
    base["record"] = {"dt": t_end / 300, "snapshots": [0.0, t_end / 6, t_end / 2, t_end * 0.998],
                      "snapshot_velocities": True}
    return from_dict(base)


class StopAfter(RunControl):
    """A RunControl whose stop flag goes up after ``n`` progress polls (i.e. kernel blocks)."""

    def __init__(self, n_reports):
        super().__init__(checkpoint_every=0.0)
        self.left = n_reports

    def report(self, t, **info):
        self.left -= 1
        if self.left <= 0:
            self.request_stop("test")


def assert_same(a: MemoryWriter, b: MemoryWriter):
    assert np.array_equal(a.time, b.time)
    assert set(a.values) == set(b.values)
    for k in a.values:
        assert np.array_equal(a[k], b[k]), k
    assert len(a.frames) == len(b.frames)
    for (ta, pa, va), (tb, pb, vb) in zip(a.frames, b.frames):
        assert ta == tb and np.array_equal(pa, pb) and np.array_equal(va, vb)


def test_resume_bit_for_bit(tmp_path, monkeypatch):
    cfg = small_cfg()
    ra, wa = run_in_memory(cfg)
    assert ra.stop_reason == "t_end" and ra.events > 10 * 1000  # many sync points
    # B: small kernel blocks so that the interrupt falls between sync points
    monkeypatch.setattr(engine, "REPORT_SECONDS", 0.0)
    monkeypatch.setattr(engine, "BLOCK_SECONDS", 1e-4)
    wb = MemoryWriter()
    rb1, _ = run_in_memory(cfg, checkpoint_dir=tmp_path, control=StopAfter(15), writer=wb)
    assert rb1.stop_reason == "interrupted"
    assert 0 < rb1.t_final < cfg.t_end
    n_before = wb.n_samples
    rb2, _ = run_in_memory(cfg, checkpoint_dir=tmp_path, resume=True, writer=wb)
    assert rb2.stop_reason == "t_end"
    assert wb.n_samples == wa.n_samples and n_before <= wb.n_samples
    assert_same(wa, wb)
    assert (rb2.events, rb2.collisions, rb2.X, rb2.T1) == (ra.events, ra.collisions, ra.X, ra.T1)


def test_resume_twice_and_block_size_independence(tmp_path, monkeypatch):
    cfg = small_cfg(alpha=0.7, M=3.0)
    ra, wa = run_in_memory(cfg)
    monkeypatch.setattr(engine, "REPORT_SECONDS", 0.0)
    monkeypatch.setattr(engine, "BLOCK_SECONDS", 1e-5)
    monkeypatch.setattr(engine, "BUFFER_SAMPLES", 3)
    wb = MemoryWriter()
    r1, _ = run_in_memory(cfg, checkpoint_dir=tmp_path, control=StopAfter(10), writer=wb)
    r2, _ = run_in_memory(cfg, checkpoint_dir=tmp_path, control=StopAfter(30), resume=True, writer=wb)
    assert r1.stop_reason == r2.stop_reason == "interrupted"
    r3, _ = run_in_memory(cfg, checkpoint_dir=tmp_path, resume=True, writer=wb)
    assert r3.stop_reason == "t_end"
    assert_same(wa, wb)


@pytest.mark.parametrize("stop", [{}, {"max_events": 5_000}])
def test_resume_of_a_finished_run_not_yet_marked_completed(tmp_path, stop):
    """A crash after the run's end but before the runner marks the file completed: a finished
    run writes no final checkpoint, so the resume reruns from the last one and gives the same
    samples and frames (with a stop before t_end, its extra sample at the stop time too)."""
    cfg = small_cfg(stop=stop) if stop else small_cfg()
    ra, wa = run_in_memory(cfg)
    wb = MemoryWriter()
    rb1, _ = run_in_memory(cfg, checkpoint_dir=tmp_path, writer=wb)
    assert rb1.stop_reason == ra.stop_reason == ("max_events" if stop else "t_end")
    assert (tmp_path / "run.ckpt.npz").exists()  # the run's last checkpoint, not a final one
    rb2, _ = run_in_memory(cfg, checkpoint_dir=tmp_path, resume=True, writer=wb)
    assert rb2.stop_reason == ra.stop_reason
    assert_same(wa, wb)
    assert (rb2.events, rb2.collisions, rb2.X, rb2.T1) == (ra.events, ra.collisions, ra.X, ra.T1)


def test_resume_refuses_other_config(tmp_path):
    cfg = small_cfg(t_end=20.0)
    run_in_memory(cfg, checkpoint_dir=tmp_path)
    from piston_cli.errors import ConfigError

    with pytest.raises(ConfigError, match="different configuration"):
        run_in_memory(small_cfg(t_end=20.0, alpha=0.5), checkpoint_dir=tmp_path, resume=True)


def test_checkpoint_written_atomically(tmp_path):
    cfg = small_cfg(t_end=30.0)
    run_in_memory(cfg, checkpoint_dir=tmp_path)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["run.ckpt.npz"]  # no temporary file left behind


def test_checkpoint_streams_to_disk(tmp_path):
    """A checkpoint is written straight into its file: building the zip in memory first would
    add ~400 MB to the peak RSS of an N = 1e6 run."""
    import tracemalloc

    from piston_cli.md.checkpoint import read_checkpoint, write_checkpoint

    # 32 MiB: numpy writes an array into a zip member in chunks of at most 16 MiB
    D = np.random.default_rng(0).random((1 << 19, 8))
    tracemalloc.start()
    try:
        write_checkpoint(tmp_path / "c.npz", {"D": D}, {"finished": False})
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 0.6 * D.nbytes, peak
    arrays, header = read_checkpoint(tmp_path / "c.npz")
    assert np.array_equal(arrays["D"], D) and header["finished"] is False


_CHILD = textwrap.dedent(
    """
    import sys
    from pathlib import Path
    from piston_cli.config import from_dict
    from piston_cli.io.h5md import H5MDWriter
    from piston_cli.md.engine import MD_OBSERVABLES, run_md, species_of
    from piston_cli.runtime import RunControl
    from piston_cli.sampling import sample_times
    from piston_cli import config as C
    import tomllib
    cfg = C.from_dict(tomllib.loads(Path(sys.argv[1]).read_text()))
    out, ckpt, resume = Path(sys.argv[2]), Path(sys.argv[3]), sys.argv[4] == "1"
    w = H5MDWriter(out, observables=MD_OBSERVABLES, config_toml=C.to_toml(cfg), seed=cfg.seed,
                   version="test", box=(cfg.Lx, cfg.Ly), species=species_of(cfg),
                   snapshot_velocities=cfg.record.snapshot_velocities, flush_seconds=0.2,
                   resume=resume)
    print("started", flush=True)
    r = run_md(cfg, sample_times(cfg.record, cfg.t_end), w, RunControl(checkpoint_every=0.2),
               ckpt, resume=resume)
    w.close("completed", r.stop_reason)
    print("done", r.stop_reason, flush=True)
    """
)


def _child(args, env):
    return subprocess.Popen([sys.executable, "-c", _CHILD, *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


KILL_T_END = 12000.0


def test_kill_9_leaves_readable_file_and_resumable_checkpoint(tmp_path):
    pytest.importorskip("h5py")
    from piston_cli import config as C
    from piston_cli.io.h5md import read_run

    cfg = from_dict(dict(N1=200, N2=200, alpha=1.0, M=50.0, Lx=60.0, Ly=30.0, T1=1.0, T2=1.0,
                         t_end=KILL_T_END, seed=2, md={"sync_events": 20000},
                         record={"dt": 1.0, "snapshots": [0.0, 100.0, KILL_T_END / 2]}))
    toml = tmp_path / "cfg.toml"
    toml.write_text(C.to_toml(cfg))
    env = {**os.environ, "PYTHONPATH": os.getcwd()}
    ref, ckpt_ref = tmp_path / "ref.h5", tmp_path / "ref.ckpt.npz"
    out, ckpt = tmp_path / "run.h5", tmp_path / "run.ckpt.npz"

    p = _child([str(toml), str(out), str(ckpt), "0"], env)
    assert p.stdout.readline().strip() == "started"
    # wait until a checkpoint beyond t = 0 exists and the file has been flushed with samples
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        time.sleep(0.3)
        if ckpt.exists() and ckpt.stat().st_mtime > os.path.getmtime(toml) + 0.5:
            break
    time.sleep(0.5)
    assert p.poll() is None, "the run ended before it could be killed"
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    data = read_run(out)  # readable after kill -9
    assert data.status == "running"
    n_killed = data.n_samples

    p = _child([str(toml), str(out), str(ckpt), "1"], env)
    o, e = p.communicate(timeout=300)
    assert p.returncode == 0, e
    p = _child([str(toml), str(ref), str(ckpt_ref), "0"], env)
    o, e = p.communicate(timeout=300)
    assert p.returncode == 0, e

    a, b = read_run(ref), read_run(out)
    assert n_killed < b.n_samples == a.n_samples
    assert np.array_equal(a.time, b.time) and np.array_equal(a.step, b.step)
    for k in a.obs:
        assert np.array_equal(a.obs[k], b.obs[k]), k
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.snapshot_time, b.snapshot_time)


def test_only_the_initial_checkpoint_skips_fsync(tmp_path, monkeypatch):
    """Checkpoints are fsync'ed (file and directory), except the one of a run's initial state,
    which costs nothing to make again: it is still written atomically and read back whole."""
    from piston_cli.md import checkpoint
    from piston_cli.md.checkpoint import read_checkpoint, write_checkpoint

    calls = []
    real = os.fsync
    monkeypatch.setattr(checkpoint.os, "fsync", lambda fd: (calls.append(fd), real(fd)))
    D = np.arange(16.0).reshape(2, 8)
    write_checkpoint(tmp_path / "a.npz", {"D": D}, {"finished": False})
    assert len(calls) == 2
    write_checkpoint(tmp_path / "b.npz", {"D": D}, {"finished": False}, durable=False)
    assert len(calls) == 2 and not list(tmp_path.glob("*.tmp"))
    assert np.array_equal(read_checkpoint(tmp_path / "b.npz")[0]["D"], D)
    # a run: its initial checkpoint (the only one of a short run) without fsync
    calls.clear()
    cfg = from_dict(dict(N1=10, N2=10, alpha=0.9, M=20.0, Lx=20.0, Ly=10.0, T1=1.0, T2=1.0,
                         t_end=5.0, seed=2))
    run_in_memory(cfg, checkpoint_dir=tmp_path)
    assert calls == []
