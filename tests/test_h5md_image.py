"""The one-piece run file (piston_cli/io/h5md_image.py) against the streaming writer: the same
file for every reader, written atomically, and what the runner picks."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from piston_cli import runner
from piston_cli.io import h5md_image
from piston_cli.io.h5md import H5MDWriter, read_header, read_run
from piston_cli.scene_runs import scene_config

OBS = {"piston/position": np.float64, "piston/velocity": np.float64, "energy/kinetic": np.float64,
       "left/vec": (np.float64, (3,))}


def _fill(w, n=50, blocks=3):
    rng = np.random.default_rng(3)
    for b in range(blocks):
        t = np.arange(b * n, (b + 1) * n, dtype=float) + 0.5
        w.append(t, {k: rng.standard_normal((n, 3) if k == "left/vec" else n) for k in OBS})
    w.set_attrs(model="langevin", t_final=12.5, stop_side="left", final_x=np.float64(3.0), count=np.int64(7))
    w.close("completed", "wall_distance")


def _objects(path):
    out = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            attrs = {k: (obj.attrs.get_id(k).dtype, obj.attrs.get_id(k).shape,
                         obj.attrs.get_id(k).get_type().get_class()) for k in obj.attrs}
            kind = ("dataset", obj.dtype, obj.shape) if isinstance(obj, h5py.Dataset) else ("group",)
            out[name] = (kind, attrs)
        f.visititems(visit)
        # the shared sampling grid: step and time are one object, hard-linked into every element
        links = {h5py.h5o.get_info(f[f"observables/{k}/{n}"].id).rc for k in OBS for n in ("step", "time")}
    return out, links


def test_one_piece_file_is_the_streaming_file(tmp_path):
    a, b = tmp_path / "stream.h5", tmp_path / "one.h5"
    kw = dict(observables=OBS, config_toml='model = "langevin"\n', seed=5, version="9.9", author="me")
    _fill(H5MDWriter(a, box=(10.0, 5.0), **kw))
    _fill(h5md_image.H5MDImageWriter(b, box=(10.0, 5.0), **kw))
    oa, links_a = _objects(a)
    ob, links_b = _objects(b)
    assert oa == ob  # every group, data set and attribute, with its type and shape
    assert links_a == links_b == {len(OBS)}  # one step and one time, linked into every element
    ra, rb = read_run(a), read_run(b)
    assert ra.obs.keys() == rb.obs.keys() and ra.n_samples == rb.n_samples == 150
    for k in ra.obs:
        assert np.array_equal(ra.obs[k], rb.obs[k])
    assert np.array_equal(ra.time, rb.time) and np.array_equal(rb.step, np.arange(150))
    assert ra.attrs == rb.attrs and rb.attrs["status"] == "completed" and rb.attrs["stop_reason"] == "wall_distance"
    assert (ra.author, ra.creator_version) == (rb.author, rb.creator_version) == ("me", "9.9")


def test_one_piece_file_appears_only_when_closed_and_replaces_atomically(tmp_path, monkeypatch):
    out = tmp_path / "run.h5"
    out.write_bytes(b"old")
    w = h5md_image.H5MDImageWriter(out, observables=OBS, config_toml="", seed=1, version="v")
    w.append([1.0], {k: (np.zeros((1, 3)) if k == "left/vec" else [2.0]) for k in OBS})
    assert out.read_bytes() == b"old"  # nothing written before close
    w.close("completed", "t_end")
    assert read_header(out).status == "completed" and read_run(out).n_samples == 1
    assert [p.name for p in tmp_path.iterdir()] == ["run.h5"]  # no temporary file left
    # a write that fails leaves the old file and no temporary one
    monkeypatch.setattr(h5md_image.os, "replace", lambda *a: (_ for _ in ()).throw(OSError(28, "No space left")))
    w = h5md_image.H5MDImageWriter(out, observables=OBS, config_toml="", seed=1, version="v")
    with pytest.raises(Exception, match="No space left"):
        w.close("completed", "t_end")
    assert read_header(out).status == "completed" and [p.name for p in tmp_path.iterdir()] == ["run.h5"]


def test_a_failing_run_leaves_a_failed_file(tmp_path):
    out = tmp_path / "run.h5"
    with pytest.raises(RuntimeError):
        with h5md_image.H5MDImageWriter(out, observables=OBS, config_toml="", seed=1, version="v"):
            raise RuntimeError("boom")
    h = read_header(out)
    assert h.status == "failed" and h.stop_reason == "RuntimeError: boom"


def test_runner_writes_short_cheap_runs_in_one_piece(tmp_path, monkeypatch):
    """A langevin run gives the same file through either writer; MD and long runs stream."""
    cfg = scene_config("fig2b", ['model="langevin"', "seed=3"])
    made = []
    real = h5md_image.H5MDImageWriter
    monkeypatch.setattr(h5md_image, "H5MDImageWriter", lambda *a, **k: made.append(1) or real(*a, **k))
    runner.run(cfg, tmp_path / "one.h5", quiet=True)
    assert made == [1]
    monkeypatch.setattr(h5md_image, "MAX_SAMPLES", 10)  # this run has ~600 samples: it streams
    runner.run(cfg, tmp_path / "stream.h5", quiet=True)
    assert made == [1]
    a, b = read_run(tmp_path / "one.h5"), read_run(tmp_path / "stream.h5")
    assert a.n_samples > 100 and a.attrs["stop_reason"] == "wall_distance"
    for k in a.obs:
        assert np.array_equal(a.obs[k], b.obs[k]), k
    drop = lambda d: {k: v for k, v in d.items() if not k.endswith("seconds")}
    assert drop(a.attrs) == drop(b.attrs)
