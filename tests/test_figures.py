"""Figures: every figure runs on tiny scenes, writes PDF + PNG with provenance; the data
directory is reused, and a changed configuration is recomputed."""

from __future__ import annotations

import json

import pytest

from piston_cli import scene_runs as scenes
from piston_cli.figures import common

# Tiny scenes: short horizon and few disks in every scene config (also changes every hash).
TINY = {"t_end": 2.0e3, "N1": 20}


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    from piston_cli.plotting import make_figures

    root = tmp_path_factory.mktemp("figs")
    data, out = root / "data", root / "out"
    logs: list[str] = []
    files = make_figures("all", data, out, seeds=1, log=logs.append, overrides=TINY)
    return data, out, files, logs


def test_all_figures_written(made):
    data, out, files, logs = made
    names = sorted(p.name for p in files)
    assert names == sorted(f"fig{n}.{ext}" for n in range(1, 6) for ext in ("pdf", "png"))
    for p in files:
        assert p.stat().st_size > 1000, p
    assert any(line.startswith("run ") for line in logs)


def _record_ok(rec: dict, data):
    assert rec["tool"] == "granpiston" and rec["version"]
    assert rec["config_hashes"], rec
    for name, sha in rec["inputs_sha256"].items():
        assert sha == common.sha256_file(data / name)
    # every input named by its config hash: <scene>-<hash>.h5
    for stem, h in rec["config_hashes"].items():
        assert stem.endswith(h)


def test_png_provenance(made):
    data, out, files, _ = made
    for p in [f for f in files if f.suffix == ".png"]:
        text = common.read_png_text(p)
        rec = json.loads(text[common.PROVENANCE_KEY])
        _record_ok(rec, data)
        assert "granpiston" in text["Software"]
        try:
            from PIL import Image
        except ImportError:  # pragma: no cover
            continue
        with Image.open(p) as im:
            assert json.loads(im.text[common.PROVENANCE_KEY]) == rec


def test_pdf_provenance(made):
    data, out, files, _ = made
    for p in [f for f in files if f.suffix == ".pdf"]:
        raw = common.read_pdf_info(p)
        assert "/Keywords" in raw and "config_hashes" in raw and "inputs_sha256" in raw
        png = common.read_png_text(p.with_suffix(".png"))
        rec = json.loads(png[common.PROVENANCE_KEY])
        for h in rec["config_hashes"].values():
            assert h in raw


def test_second_make_reuses(made):
    from piston_cli.figures import fig5

    data, out, files, _ = made
    before = {p: p.stat().st_mtime_ns for p in data.glob("fig5*.h5")}
    assert len(before) == 3
    logs: list[str] = []
    fig5.make(data, out, log=logs.append, overrides=TINY)
    assert sum(line.startswith("reuse ") for line in logs) == 3, logs
    assert not any(line.startswith(("run ", "rerun ")) for line in logs), logs
    assert {p: p.stat().st_mtime_ns for p in data.glob("fig5*.h5")} == before


def test_changed_config_recomputes(made):
    from piston_cli.figures import fig5

    data, out, files, _ = made
    old = set(data.glob("fig5*.h5"))
    logs: list[str] = []
    fig5.make(data, out, log=logs.append, overrides={**TINY, "t_end": 1.5e3})
    new = set(data.glob("fig5*.h5")) - old
    assert len(new) == 3 and sum(line.startswith("run ") for line in logs) == 3, logs
    for p in old:  # the old runs are still there, untouched
        assert p.exists()


def test_incomplete_run_is_rerun_loudly(tmp_path):
    cfg = scenes.scene_config("fig4a", overrides={"t_end": 100.0})
    logs: list[str] = []
    path = scenes.ensure_run(cfg, tmp_path, "fig4a", log=logs.append)
    assert path.name == f"fig4a-{scenes.config_hash(cfg)}.h5"
    import h5py

    with h5py.File(path, "r+") as f:
        f["parameters"].attrs["status"] = "failed"
    logs.clear()
    scenes.ensure_run(cfg, tmp_path, "fig4a", log=logs.append)
    assert logs[0].startswith("rerun "), logs
    logs.clear()
    scenes.ensure_run(cfg, tmp_path, "fig4a", log=logs.append)
    assert logs[0].startswith("reuse "), logs


def test_quicklook(made, tmp_path):
    from piston_cli.figures.quicklook import plot_run

    data, *_ = made
    for h5 in sorted(data.glob("fig1-*.h5")) + sorted(data.glob("fig4a-*.h5")):
        out = tmp_path / (h5.stem + ".png")
        written = plot_run(h5, out)
        assert written == [out] and out.stat().st_size > 1000
        assert common.PROVENANCE_KEY in common.read_png_text(out)


def test_make_figures_rejects_unknown(tmp_path):
    from piston_cli.plotting import make_figures

    with pytest.raises(ValueError):
        make_figures("6", tmp_path, tmp_path)


def test_scene_configs_valid():
    for name in scenes.SCENES:
        cfg = scenes.scene_config(name)
        assert cfg.t_end > 0
        if name != "fig1":
            assert cfg.record.snapshots == (), name  # only fig. 1 records snapshots
