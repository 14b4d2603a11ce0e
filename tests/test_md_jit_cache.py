"""The MD kernels' numba cache is keyed by the sources of md/ (piston_cli/md/jit_cache.py)."""

from __future__ import annotations

import os
import shutil


from piston_cli.md import jit_cache


def test_the_key_changes_with_any_source_of_md(tmp_path):
    """numba checks only the defining file's timestamp; the key sees every file of md/, so an edit
    of a module inlined into the loop (rules.py here) gives the loop a fresh cache."""
    copy = tmp_path / "md"
    shutil.copytree(jit_cache.MD_DIR, copy, ignore=shutil.ignore_patterns("__pycache__"))
    key = jit_cache.source_key(copy)
    assert key == jit_cache.source_key(jit_cache.MD_DIR)
    for name in ("rules.py", "queue.py", "intrinsics.py", "simd.py", "kernel.py"):
        path = copy / name
        old = path.read_bytes()
        path.write_bytes(old + b"\n# an edit\n")
        assert jit_cache.source_key(copy) != key, name
        path.write_bytes(old)
        os.utime(path, (1, 1))  # a timestamp alone is not a change of source
        assert jit_cache.source_key(copy) == key


def test_kernels_are_cached_in_the_keyed_directory(cold_cache_run):
    """A run with NUMBA_CACHE_DIR set caches the event loop below that directory, in the
    directory named by the key, and marks it compiled there."""
    tmp_path, proc = cold_cache_run
    assert proc.returncode == 0, proc.stderr
    keyed = tmp_path / f"{jit_cache.PREFIX}{jit_cache.source_key()}"
    assert list(keyed.rglob("loop.run_block-*.nbi")), sorted(p.name for p in tmp_path.rglob("*"))[:20]
    assert (keyed / "run_block.ready").exists()
    assert not [p for p in tmp_path.rglob("*.nbi") if keyed not in p.parents]


def test_old_keyed_directories_are_pruned(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(jit_cache, "_made", {})
    for k in range(jit_cache.KEEP + 3):
        old = tmp_path / f"{jit_cache.PREFIX}old{k}"
        old.mkdir()
        os.utime(old, (1000 + k, 1000 + k))
    (tmp_path / "someone-else").mkdir()
    here = jit_cache.cache_dir()
    left = sorted(p.name for p in tmp_path.iterdir())
    kept = [f"{jit_cache.PREFIX}old{k}" for k in range(3, jit_cache.KEEP + 3)]
    assert left == sorted(kept + [here.name, "someone-else"])
