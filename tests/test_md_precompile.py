"""The event loop compiled by a second process on a cold numba cache (piston_cli/md/precompile.py)."""

import os
import subprocess
import sys
import types

from piston_cli.config import from_dict
from piston_cli.md import kernel as K
from piston_cli.md import precompile
from piston_cli.md.sink import run_in_memory


def _small_run():
    run_in_memory(from_dict(dict(N1=20, N2=20, alpha=0.95, M=20.0, Lx=20.0, Ly=10.0, T1=1.0,
                                 T2=1.0, t_end=20.0, seed=3)))


def test_loop_types_are_the_signature_a_run_uses():
    """The second process compiles exactly the signature that a run calls: otherwise the run
    would find no cached loop for its arguments and compile it again."""
    _small_run()
    assert precompile.loop_types() in K.run_block.signatures


def test_cache_check_tells_a_cold_cache_from_a_warm_one(tmp_path):
    _small_run()  # the loop is in this process's cache now
    assert precompile._cached(K.run_block)
    code = ("from piston_cli.md import kernel as K, precompile as p; "
            "print(p._cached(K.run_block), p._cached(K.run_block_lookahead))")
    out = subprocess.run([sys.executable, "-c", code], env=dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path)),
                         capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]


def test_start_does_nothing_when_the_loop_is_here_or_turned_off(monkeypatch):
    _small_run()
    precompile.start(False)  # compiled or loaded in this process already
    assert False not in precompile._pending
    monkeypatch.setattr(precompile, "_loop", lambda la: types.SimpleNamespace(signatures=[]))
    monkeypatch.setattr(precompile, "_cached", lambda d: False)
    monkeypatch.setenv("GRANPISTON_PRECOMPILE", "0")
    precompile.start(False)
    assert False not in precompile._pending


def test_second_process_compiles_the_loop_into_the_cache(tmp_path, monkeypatch, capsys):
    """start() on a cold cache (faked: this process has the loop) launches the second process;
    wait() returns once it has written the loop into the cache (a fresh NUMBA_CACHE_DIR)."""
    monkeypatch.setattr(precompile, "_loop", lambda la: types.SimpleNamespace(signatures=[]))
    monkeypatch.setattr(precompile, "_cached", lambda d: False)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("GRANPISTON_PRECOMPILE", raising=False)
    precompile.start(False)
    assert False in precompile._pending
    precompile.wait(False)
    assert False not in precompile._pending
    assert capsys.readouterr().err == ""
    assert list(tmp_path.rglob("kernel.run_block-*.nbi")) and list(tmp_path.rglob("kernel.run_block-*.nbc"))
    assert not list(tmp_path.rglob("kernel.run_block_lookahead-*"))


def test_a_failed_second_process_is_reported_and_the_run_goes_on(monkeypatch, capsys):
    monkeypatch.setattr(precompile, "_loop", lambda la: types.SimpleNamespace(signatures=[]))
    monkeypatch.setattr(precompile, "_cached", lambda d: False)
    monkeypatch.delenv("GRANPISTON_PRECOMPILE", raising=False)
    monkeypatch.setattr(precompile, "__name__", "piston_cli.md.no_such_module")
    precompile.start(True)
    precompile.wait(True)
    err = capsys.readouterr().err
    assert "compiling the event loop in a second process failed" in err and "no_such_module" in err
    assert err.count("\n") == 1
    _small_run()  # the run itself is unaffected
