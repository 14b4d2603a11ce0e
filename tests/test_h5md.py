"""H5MD writer/reader: layout, pyh5md interoperability, snapshots, status, resume, crash safety."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import h5py
import numpy as np
import pytest

import piston_cli.io.h5md as h5md_mod
from piston_cli import __version__
from piston_cli.errors import GranpistonError, OutputError
from piston_cli.io.h5md import H5MDWriter, RunData, is_h5md, read_run

FLOAT_OBS = [
    "piston/position",
    "piston/velocity",
    "left/temperature",
    "right/temperature",
    "left/force",
    "right/force",
    "energy/kinetic",
    "energy/dissipated",
    "energy/piston",
]
INT_OBS = ["collisions", "events", "tc_collisions"]
MD_OBS = {**{n: np.float64 for n in FLOAT_OBS}, **{n: np.int64 for n in INT_OBS}}
ODE_OBS = {n: np.float64 for n in FLOAT_OBS}
CONFIG = 'model = "md"\n[gas]\nn_left = 10\n'


def _values(obs, i0, i1, seed=0):
    rng = np.random.default_rng(seed + i0)
    out = {}
    for name, dt in obs.items():
        if np.dtype(dt).kind == "i":
            out[name] = np.arange(i0, i1, dtype=np.int64) * 3 + len(name)
        else:
            out[name] = rng.normal(size=i1 - i0)
    return out


def _times(i0, i1):
    return 0.25 * np.arange(i0, i1) + 1e-3


def _writer(path, obs=MD_OBS, **kw):
    kw.setdefault("config_toml", CONFIG)
    kw.setdefault("seed", 42)
    kw.setdefault("version", __version__)
    return H5MDWriter(path, observables=obs, **kw)


def _write_blocks(w, obs, blocks):
    for i0, i1 in blocks:
        w.append(_times(i0, i1), _values(obs, i0, i1))


# ---------------------------------------------------------------------------------------- layout
def test_layout_hard_links_dtypes_and_roundtrip(tmp_path):
    path = tmp_path / "run.h5"
    with _writer(path, author="tester") as w:
        _write_blocks(w, MD_OBS, [(0, 7), (7, 50), (50, 51)])
        assert w.n_samples == 51
        w.set_status("completed")
    with h5py.File(path, "r") as f:
        ver = f["h5md"].attrs["version"]
        assert ver.dtype == np.int32 and list(ver) == [1, 1]
        assert f["h5md/author"].attrs["name"] == "tester"
        assert f["h5md/creator"].attrs["name"] == "granpiston"
        assert f["h5md/creator"].attrs["version"] == __version__
        first = f["observables/piston/position"]
        for name, dt in MD_OBS.items():
            g = f["observables"][name]
            assert set(g) == {"step", "time", "value"}
            # one sampling grid: the very same HDF5 objects (hard links)
            assert g["step"].id == first["step"].id and g["time"].id == first["time"].id
            assert h5py.h5o.get_info(g["step"].id).addr == h5py.h5o.get_info(first["step"].id).addr
            assert g["value"].dtype == np.dtype(dt)
            for ds in g.values():
                assert ds.chunks is not None and ds.maxshape == (None,) and ds.shape == (51,)
            np.testing.assert_array_equal(g["value"][()], _values(MD_OBS, 0, 7)[name].tolist()
                                          + _values(MD_OBS, 7, 50)[name].tolist()
                                          + _values(MD_OBS, 50, 51)[name].tolist())
        assert first["step"].dtype == np.int64 and first["time"].dtype == np.float64
        np.testing.assert_array_equal(first["step"][()], np.arange(51))
        np.testing.assert_array_equal(first["time"][()], _times(0, 51))
        assert first["step"].id != first["time"].id
        assert "particles" not in f
        params = f["parameters"].attrs
        assert params["config"] == CONFIG and params["seed"] == 42 and params["version"] == __version__
        assert params["status"] == "completed" and params["stop_reason"] == ""
        assert h5py.check_string_dtype(f["parameters"].attrs.get_id("config").dtype).encoding == "utf-8"


def test_read_run_roundtrip_and_subset(tmp_path):
    path = tmp_path / "ode.h5"
    with _writer(path, obs=ODE_OBS) as w:
        _write_blocks(w, ODE_OBS, [(0, 30), (30, 100)])
        w.set_attrs(model="ode", collapse_time=12.5, collapse_side="left", nothing=None)
    run = read_run(path)
    assert isinstance(run, RunData)
    assert set(run.obs) == set(ODE_OBS)  # a subset: no collisions/events
    np.testing.assert_array_equal(run.step, np.arange(100))
    np.testing.assert_array_equal(run.time, _times(0, 100))
    expect = {k: np.concatenate([_values(ODE_OBS, 0, 30)[k], _values(ODE_OBS, 30, 100)[k]]) for k in ODE_OBS}
    for k in ODE_OBS:
        np.testing.assert_array_equal(run.obs[k], expect[k])
    assert run.config_toml == CONFIG
    assert run.attrs["model"] == "ode" and run.attrs["collapse_side"] == "left"
    assert run.attrs["collapse_time"] == 12.5 and "nothing" not in run.attrs
    assert isinstance(run.attrs["seed"], int) and isinstance(run.attrs["status"], str)
    assert run.positions is None and run.species is None and run.box is None
    assert is_h5md(path)


def test_append_validation(tmp_path):
    with _writer(tmp_path / "v.h5", obs=ODE_OBS) as w:
        vals = _values(ODE_OBS, 0, 5)
        with pytest.raises(ValueError, match="missing"):
            w.append(_times(0, 5), {k: v for k, v in vals.items() if k != "energy/piston"})
        with pytest.raises(ValueError, match="undeclared"):
            w.append(_times(0, 5), {**vals, "collisions": np.zeros(5)})
        with pytest.raises(ValueError, match="shape"):
            w.append(_times(0, 4), vals)
        w.append([], {k: [] for k in ODE_OBS})
        assert w.n_samples == 0
        with pytest.raises(ValueError, match="particles"):
            w.append_snapshot(0.0, np.zeros((3, 2)))


def test_vector_observable(tmp_path):
    obs = {"piston/position": np.float64, "hist": (np.int64, (3,))}
    with _writer(tmp_path / "vec.h5", obs=obs) as w:
        w.append([0.0, 1.0], {"piston/position": [1.0, 2.0], "hist": [[1, 2, 3], [4, 5, 6]]})
    run = read_run(tmp_path / "vec.h5")
    assert run.obs["hist"].shape == (2, 3) and run.obs["hist"].dtype == np.int64


def test_pyh5md_reads_the_file(tmp_path):
    pyh5md = pytest.importorskip("pyh5md")
    path = tmp_path / "run.h5"
    species = np.array([0, 0, 1, 1, 1], dtype=np.int32)
    pos = np.random.default_rng(1).random((3, 5, 2))
    with _writer(path, species=species, box=(4.0, 2.0)) as w:
        _write_blocks(w, MD_OBS, [(0, 20), (20, 40)])
        for k in range(3):
            w.append_snapshot(0.5 * k, pos[k])
    with pyh5md.File(str(path), "r") as f:
        assert f["h5md/creator"].attrs["name"] == "granpiston"
        obs = f["observables"]
        for name in ["piston/position", "energy/kinetic", "collisions"]:
            el = pyh5md.element(obs, name)
            assert el.element_type == "TimeElement"
            np.testing.assert_array_equal(el.value[()], read_run(path).obs[name])
            np.testing.assert_array_equal(el.time[()], _times(0, 40))
            np.testing.assert_array_equal(el.step[()], np.arange(40))
        disks = f.particles_group("disks")
        p = pyh5md.element(disks, "position")
        np.testing.assert_array_equal(p.value[()], pos)
        np.testing.assert_array_equal(p.time[()], [0.0, 0.5, 1.0])
        sp = pyh5md.element(disks, "species")
        assert sp.element_type == "FixedElement"
        np.testing.assert_array_equal(sp.value[()], species)
        box = disks["box"]
        assert box.attrs["dimension"] == 2
        assert [b.decode() if isinstance(b, bytes) else b for b in box.attrs["boundary"]] == ["none", "none"]
        np.testing.assert_array_equal(pyh5md.element(box, "edges").value[()], [4.0, 2.0])


# ---------------------------------------------------------------------------------------- snapshots
def test_snapshots_with_velocities(tmp_path):
    path = tmp_path / "snap.h5"
    n = 7
    species = np.array([0, 0, 0, 1, 1, 1, 1])
    rng = np.random.default_rng(3)
    pos, vel = rng.random((4, n, 2)), rng.normal(size=(4, n, 2))
    with _writer(path, species=species, box=(3.0, 1.5), snapshot_velocities=True) as w:
        for k in range(4):
            w.append_snapshot(1.5 * k, pos[k], vel[k])
            _write_blocks(w, MD_OBS, [(10 * k, 10 * k + 10)])
        assert w.n_frames == 4
        with pytest.raises(ValueError, match="velocity"):
            w.append_snapshot(9.0, pos[0])
        with pytest.raises(ValueError, match="shape"):
            w.append_snapshot(9.0, pos[0][:3], vel[0][:3])
    with h5py.File(path, "r") as f:
        d = f["particles/disks"]
        assert d["position/value"].shape == (4, n, 2) and d["position/value"].dtype == np.float64
        assert d["position/value"].maxshape == (None, n, 2) and d["position/value"].chunks is not None
        assert d["velocity/step"].id == d["position/step"].id
        assert d["velocity/time"].id == d["position/time"].id
        assert d["position/step"].id != f["observables/collisions/step"].id
        np.testing.assert_array_equal(d["position/step"][()], np.arange(4))
        assert d["species"].dtype == np.int32 and d["species"].shape == (n,)
        assert d["box"].attrs["dimension"] == 2
        assert list(d["box"].attrs["boundary"]) == ["none", "none"]
        np.testing.assert_array_equal(d["box/edges"][()], [3.0, 1.5])
    run = read_run(path)
    np.testing.assert_array_equal(run.positions, pos)
    np.testing.assert_array_equal(run.velocities, vel)
    np.testing.assert_array_equal(run.snapshot_time, 1.5 * np.arange(4))
    np.testing.assert_array_equal(run.species, species)
    assert run.box == (3.0, 1.5)
    assert run.n_samples == 40


# ---------------------------------------------------------------------------------------- status
def _status(path):
    with h5py.File(path, "r") as f:
        return f["parameters"].attrs["status"], f["parameters"].attrs["stop_reason"]


def test_status_transitions_are_flushed(tmp_path):
    path = tmp_path / "s.h5"
    w = _writer(path, obs=ODE_OBS, flush_seconds=1e9)
    try:
        assert _status(path) == ("running", "")  # visible while the writer is still open
        with pytest.raises(ValueError, match="status"):
            w.set_status("done")
        w.set_status("interrupted", "SIGTERM")
        assert _status(path) == ("interrupted", "SIGTERM")
        w.set_status("running")
        assert _status(path) == ("running", "SIGTERM")
    finally:
        w.close("completed", "max_time reached")
    assert _status(path) == ("completed", "max_time reached")
    assert w.closed
    w.close()  # idempotent
    assert w.n_samples == 0


def test_context_manager_marks_failed(tmp_path):
    path = tmp_path / "f.h5"
    with pytest.raises(RuntimeError, match="boom"):
        with _writer(path, obs=ODE_OBS) as w:
            _write_blocks(w, ODE_OBS, [(0, 10)])
            raise RuntimeError("boom")
    status, reason = _status(path)
    assert status == "failed" and "boom" in reason
    assert read_run(path).n_samples == 10


def test_context_manager_keeps_interrupted(tmp_path):
    path = tmp_path / "i.h5"
    with pytest.raises(RuntimeError):
        with _writer(path, obs=ODE_OBS) as w:
            w.set_status("interrupted", "SIGINT")
            raise RuntimeError("stop")
    assert _status(path) == ("interrupted", "SIGINT")


def test_flush_seconds(tmp_path):
    """Samples reach the disk only once flush_seconds have passed (read while the writer is open)."""
    path = tmp_path / "t.h5"
    w = _writer(path, obs=ODE_OBS, flush_seconds=0.2)
    try:
        _write_blocks(w, ODE_OBS, [(0, 10)])
        assert read_run(path).n_samples == 0
        time.sleep(0.25)
        _write_blocks(w, ODE_OBS, [(10, 20)])
        assert read_run(path).n_samples == 20
        w.flush()
    finally:
        w.close()


# ---------------------------------------------------------------------------------------- resume
@pytest.mark.parametrize("with_snapshots", [False, True])
def test_truncate_and_resume_equals_single_run(tmp_path, with_snapshots):
    kw = dict(species=np.array([0, 1, 1]), box=(2.0, 1.0), snapshot_velocities=True) if with_snapshots else {}
    snap = np.arange(6.0).reshape(3, 2)

    def frames(w, k0, k1):
        if with_snapshots:
            for k in range(k0, k1):
                w.append_snapshot(float(k), snap + k, -snap - k)

    ref = tmp_path / "ref.h5"
    with _writer(ref, **kw) as w:
        _write_blocks(w, MD_OBS, [(0, 60), (60, 100)])
        frames(w, 0, 10)
    res = tmp_path / "res.h5"
    with _writer(res, **kw) as w:
        _write_blocks(w, MD_OBS, [(0, 60), (60, 100)])
        frames(w, 0, 10)
        w.close("interrupted", "SIGTERM")
    with _writer(res, resume=True, **kw) as w:
        assert (w.n_samples, w.n_frames) == (100, 10 if with_snapshots else 0)
        w.truncate(60, 6 if with_snapshots else 0)
        assert (w.n_samples, w.n_frames) == (60, 6 if with_snapshots else 0)
        with pytest.raises(ValueError):
            w.truncate(61, 0)
        _write_blocks(w, MD_OBS, [(60, 100)])
        frames(w, 6, 10)
        assert (w.status, _status(res)) == ("running", ("running", ""))
        w.set_status("completed")
    a, b = read_run(ref), read_run(res)
    np.testing.assert_array_equal(a.step, b.step)
    np.testing.assert_array_equal(a.time, b.time)
    assert a.obs.keys() == b.obs.keys()
    for k in a.obs:
        np.testing.assert_array_equal(a.obs[k], b.obs[k])
    assert b.attrs["status"] == "completed" and b.attrs["stop_reason"] == ""
    if with_snapshots:
        np.testing.assert_array_equal(a.positions, b.positions)
        np.testing.assert_array_equal(a.velocities, b.velocities)
        np.testing.assert_array_equal(a.snapshot_time, b.snapshot_time)
    with h5py.File(res, "r") as f:  # still one shared grid after resume
        assert f["observables/collisions/step"].id == f["observables/energy/kinetic/step"].id


def test_resume_rejects_other_observables(tmp_path):
    path = tmp_path / "r.h5"
    with _writer(path, obs=ODE_OBS):
        pass
    with pytest.raises(OutputError, match="observables"):
        _writer(path, resume=True)
    with pytest.raises(OutputError):
        _writer(tmp_path / "missing.h5", resume=True)


# ---------------------------------------------------------------------------------------- reader errors
def test_read_run_errors(tmp_path):
    with pytest.raises(OutputError, match="no such file"):
        read_run(tmp_path / "nope.h5")
    txt = tmp_path / "x.h5"
    txt.write_text("not hdf5")
    with pytest.raises(GranpistonError, match="not an HDF5"):
        read_run(txt)
    assert not is_h5md(txt) and not is_h5md(tmp_path / "nope.h5")
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f.create_dataset("x", data=[1, 2])
    with pytest.raises(OutputError, match="granpiston"):
        read_run(other)
    assert not is_h5md(other)


# ---------------------------------------------------------------------------------------- crash safety
def _replay(log, upto, buf):
    """Apply write-log entries [len(applied), upto) onto bytearray ``buf`` (in place)."""
    kind, off, data = log[upto]
    if kind == "w":
        if len(buf) < off + len(data):
            buf.extend(b"\0" * (off + len(data) - len(buf)))
        buf[off : off + len(data)] = data
    elif off < len(buf):
        del buf[off:]
    else:
        buf.extend(b"\0" * (off - len(buf)))


def _check_image(img_path, n_min, f_min, names, attrs=True, exact=True):
    """The file at img_path opens and holds >= n_min consistent samples and >= f_min frames
    (``exact=False``: only the first n_min are checked - samples being truncated away)."""
    with h5py.File(img_path, "r") as f:
        if attrs:
            assert dict(f["parameters"].attrs)["config"] == CONFIG
        unreadable = [k for k, v in h5md_mod._read_attrs(f["parameters"]).items() if v is None]
        for name in names:
            g = f["observables"][name]
            step, t, v = g["step"][()], g["time"][()], g["value"][()]
            assert min(len(step), len(t), len(v)) >= n_min
            if not exact:
                step, t, v = step[:n_min], t[:n_min], v[:n_min]
            np.testing.assert_array_equal(step, np.arange(len(step)))
            np.testing.assert_array_equal(t, 0.5 * np.arange(len(t)))
            np.testing.assert_array_equal(v, np.arange(len(v)))
        p = f["particles/disks/position"]
        assert min(p["value"].shape[0], p["time"].shape[0], p["step"].shape[0]) >= f_min
        np.testing.assert_array_equal(p["step"][()], np.arange(p["step"].shape[0]))
    return unreadable


def test_every_prefix_of_the_write_sequence_is_readable(tmp_path, monkeypatch):
    """Deterministic kill -9 model: the file truncated after ANY physical write is readable.

    kill -9 loses nothing that reached the kernel, so the file left by a killed writer is the
    result of a prefix of the writer's write/truncate calls.  Small chunks make every block
    allocate new chunks and split the chunk B-trees; attribute changes, snapshots, truncation and
    resume are included.
    """
    monkeypatch.setattr(h5md_mod, "_CHUNK_BYTES", 128)  # 16 rows: B-tree splits after ~1k samples
    names = ["piston/position", "energy/kinetic", "collisions"]
    obs = {"piston/position": np.float64, "energy/kinetic": np.float64, "collisions": np.int64}
    kw = dict(observables=obs, config_toml=CONFIG, seed=1, version=__version__, flush_seconds=1e9,
              species=np.zeros(3, int), box=(1.0, 1.0), snapshot_velocities=True)
    path = tmp_path / "prefix.h5"
    log: list = []
    m = 250
    w = H5MDWriter(path, _write_log=log, **kw)
    marks = [(len(log), 0, 0)]

    def block(k):
        w.append(0.5 * np.arange(k * m, (k + 1) * m), {n: np.arange(k * m, (k + 1) * m) for n in names})
        if k % 3 == 0:
            w.append_snapshot(float(k), np.ones((3, 2)), np.ones((3, 2)))
        if k in (2, 5):
            w.set_attrs(**{f"extra_{k}": 1.5 * k, f"text_{k}": "x" * (40 * k)})
        if k == 4:
            w.set_status("running", "checkpoint")
        w.flush()
        marks.append((len(log), w.n_samples, w.n_frames))

    for k in range(6):
        block(k)
    w.close("interrupted", "SIGTERM")
    marks.append((len(log), w.n_samples, w.n_frames))
    w = H5MDWriter(path, _write_log=log, resume=True, **kw)
    w.truncate(4 * m, 2)
    marks.append((len(log), w.n_samples, w.n_frames))
    for k in range(4, 6):
        block(k)
    w.close("completed")
    marks.append((len(log), w.n_samples, w.n_frames))
    assert w.n_samples == 6 * m and max(len(d) for k, o, d in log if k == "w") > 0

    img = tmp_path / "image.h5"
    buf = bytearray()
    checked = 0
    attr_windows = 0
    for (e0, n0, f0), (e1, n1, f1) in zip(marks[:-1], marks[1:]):
        while checked < e0:
            _replay(log, checked, buf)
            checked += 1
        for i in range(e0, e1):
            _replay(log, i, buf)
            checked = i + 1
            img.write_bytes(buf)
            try:
                # datasets: always readable, with every sample of the previous flush
                unreadable = _check_image(img, min(n0, n1), min(f0, f1), names, attrs=False, exact=n1 >= n0)
                if i % 7 == 0:
                    assert read_run(img).n_samples >= min(n0, n1)
            except Exception as exc:  # pragma: no cover - the failure report
                raise AssertionError(f"file unreadable after write {i} {log[i][:2]}: {exc!r}") from exc
            # a changed VL-string attribute may be unreadable between its header and heap writes
            attr_windows += bool(unreadable)
        assert not _check_image(img, n1, f1, names)  # after each commit: everything, attributes included
        assert read_run(img).n_samples == n1
    assert checked == len(log)
    print('prefixes with an unreadable attribute:', attr_windows)
    assert attr_windows <= 12, attr_windows  # only while attributes change (a few writes each)


_KILL_SCRIPT = textwrap.dedent(
    """
    import sys, numpy as np
    from piston_cli.io.h5md import H5MDWriter
    names = {names!r}
    obs = {{n: (np.int64 if n in ("collisions", "events", "tc_collisions") else np.float64) for n in names}}
    w = H5MDWriter(sys.argv[1], observables=obs, config_toml="x = 1", seed=1, version="0",
                   species=np.zeros(50, int), box=(1.0, 1.0), flush_seconds=0.0)
    m, k = 2000, 0
    while True:
        i = np.arange(k * m, (k + 1) * m)
        w.append(0.5 * i, {{n: i for n in names}})      # flush_seconds=0: flushed on return
        if k % 4 == 0:
            w.append_snapshot(float(k), np.full((50, 2), float(k)))
        if k % 16 == 5:
            w.set_attrs(**{{f"a{{k}}": float(k)}})
        print(w.n_samples, w.n_frames, flush=True)
        k += 1
    """
)


def test_kill_9_leaves_a_readable_file(tmp_path):
    names = list(MD_OBS)
    script = tmp_path / "writer.py"
    script.write_text(_KILL_SCRIPT.format(names=names))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(os.getcwd()), os.environ.get("PYTHONPATH", "")]))
    rng = np.random.default_rng(7)
    for attempt in range(5):
        path = tmp_path / f"killed{attempt}.h5"
        proc = subprocess.Popen([sys.executable, str(script), str(path)], stdout=subprocess.PIPE,
                                env=env, text=True)
        try:
            want = 3 + 4 * attempt
            last = (0, 0)
            for _ in range(want):
                line = proc.stdout.readline()
                assert line, "writer died"
                last = tuple(int(x) for x in line.split())
            time.sleep(float(rng.uniform(0, 0.01)))  # land anywhere in an append/flush cycle
            proc.send_signal(signal.SIGKILL)
            proc.wait(timeout=10)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            proc.stdout.close()
        n_reported, f_reported = last
        with h5py.File(path, "r") as f:
            assert f["parameters"].attrs["status"] == "running"
            for name in names:
                g = f["observables"][name]
                n = g["step"].shape[0]
                assert n >= n_reported and g["value"].shape[0] >= n_reported
                np.testing.assert_array_equal(g["step"][()], np.arange(n))
                np.testing.assert_array_equal(g["value"][()], np.arange(g["value"].shape[0]))
                assert g["time"].shape[0] >= n_reported
        run = read_run(path)
        assert run.n_samples >= n_reported
        assert np.all(np.diff(run.time) > 0)
        np.testing.assert_array_equal(run.step, np.arange(run.n_samples))
        assert run.positions.shape[0] >= f_reported and run.positions.shape[1:] == (50, 2)


def test_short_runs_get_small_chunks(tmp_path):
    """A run known to be short is chunked to its length (files of a big sweep stay small)."""
    from piston_cli.io.h5md import H5MDWriter, read_run

    obs = {"piston/position": np.float64, "left/temperature": np.float64}
    sizes = {}
    for expected in (None, 100):
        path = tmp_path / f"run-{expected}.h5"
        with H5MDWriter(path, observables=obs, config_toml="N1 = 1\n", seed=0, version="0",
                        expected_samples=expected) as w:
            t = np.arange(100.0)
            w.append(t, {"piston/position": t, "left/temperature": 2 * t})
            w.close("completed", "t_end")
        with h5py.File(path, "r") as f:
            rows = f["observables/piston/position/value"].chunks[0]
        assert rows == (8192 if expected is None else 100)
        d = read_run(path)
        assert np.array_equal(d.obs["left/temperature"], 2 * np.arange(100.0))
        sizes[expected] = path.stat().st_size
    assert sizes[100] < sizes[None] / 4


def test_read_header_is_the_one_reader_of_status_and_config(tmp_path):
    from piston_cli.io.h5md import read_header

    path = tmp_path / "h.h5"
    with _writer(path) as w:
        w.append(_times(0, 5), _values(MD_OBS, 0, 5))
        w.set_attrs(wall_seconds=2.5)
        w.close("completed", "t_end")
    h = read_header(path)
    assert (h.config, h.status, h.stop_reason, h.wall_seconds) == (CONFIG, "completed", "t_end", 2.5)
    for bad in (tmp_path / "nope.h5", tmp_path / "x.txt"):
        if bad.suffix == ".txt":
            bad.write_text("not hdf5")
        with pytest.raises(OutputError):
            read_header(bad)
