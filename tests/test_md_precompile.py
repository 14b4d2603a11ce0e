"""The event loop compiled by a second process on a cold numba cache (piston_cli/md/precompile.py)."""

import json
import os
import subprocess
import sys
import types

import pytest

from piston_cli.config import from_dict
from piston_cli.md import kernel as K
from piston_cli.md import engine, precompile
from piston_cli.md.sink import run_in_memory

ARGS = engine.example_loop_args  # the loop's arguments, as a run passes them to precompile


def _small_run():
    """The MdResult of a small MD run."""
    return run_in_memory(from_dict(dict(N1=20, N2=20, alpha=0.95, M=20.0, Lx=20.0, Ly=10.0, T1=1.0,
                                        T2=1.0, t_end=20.0, seed=3)))[0]


@pytest.fixture
def cold(monkeypatch):
    """precompile as on a cold cache (this process has the loop already: faked), with no child
    of another test pending."""
    monkeypatch.setattr(precompile, "_pending", {})
    monkeypatch.setattr(precompile, "loop_kernel", lambda la: types.SimpleNamespace(signatures=[]))
    monkeypatch.setattr(precompile, "_cached", lambda la: False)
    monkeypatch.delenv("GRANPISTON_PRECOMPILE", raising=False)
    return precompile


@pytest.fixture(autouse=True)
def _collector_back_on():
    """A test that failed midway leaves no paused collector behind."""
    import gc

    yield
    gc.enable()


def test_loop_types_are_the_signature_a_run_uses():
    """The second process compiles exactly the signature that a run calls: otherwise the run
    would find no cached loop for its arguments and compile it again."""
    _small_run()
    assert precompile.loop_types(ARGS()) in K.run_block.signatures


def test_cache_check_tells_a_cold_cache_from_a_warm_one(tmp_path):
    _small_run()  # the loop is in this process's cache now
    assert precompile._cached(False)
    code = ("from piston_cli.md import kernel as K, precompile as p; "
            "print(p._cached(False), p._cached(True))")
    out = subprocess.run([sys.executable, "-c", code], env=dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path)),
                         capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False"]


def test_start_does_nothing_when_the_loop_is_here_or_turned_off(monkeypatch):
    monkeypatch.setattr(precompile, "_pending", {})
    _small_run()
    precompile.start(False, ARGS)  # compiled or loaded in this process already
    assert precompile._pending == {}
    monkeypatch.setattr(precompile, "loop_kernel", lambda la: types.SimpleNamespace(signatures=[]))
    monkeypatch.setattr(precompile, "_cached", lambda la: False)
    monkeypatch.setenv("GRANPISTON_PRECOMPILE", "0")
    precompile.start(False, ARGS)
    assert precompile._pending == {}


def test_cold_run_loads_the_loop_compiled_by_the_second_process(cold_cache_run):
    """The promise itself: a run on an empty cache gets its event loop from the cache (a hit, no
    compile of its own), written there by the second process, and runs as before."""
    tmp_path, p = cold_cache_run
    assert p.returncode == 0, p.stderr
    assert p.stderr == ""
    got = json.loads(p.stdout)
    assert got["hits"] == 1 and got["misses"] == 0
    assert got["collisions"] == _small_run().collisions
    assert not list(tmp_path.rglob("*.run_block_lookahead-*"))  # only the variant needed
    assert got["gc"]  # the collector, paused while this process compiled, runs
    # the prediction the second process compiles first is the one rebuild called here (loaded
    # from the cache, or compiled here if the child was late): one signature, the same
    assert got["predict"] == [got["predict_child"]]


def test_the_collector_is_paused_only_while_compiling(cold, tmp_path, monkeypatch):
    """A cold start pauses the cyclic garbage collector (numba's compiles run ~25 % faster
    without it) for this process's compiles of the loop's callees, and for those it does while
    it waits, and for nothing else: it runs again when start and wait return, and a run that
    fails in its set-up leaves it running."""
    import gc

    from piston_cli.md import engine

    seen = []
    monkeypatch.setattr(precompile, "compile_callees", lambda a: seen.append(gc.isenabled()))
    monkeypatch.setattr(precompile, "compile_after_loop", lambda a: seen.append(gc.isenabled()))
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert gc.isenabled()
    precompile.start(False, ARGS)
    assert seen == [False] and gc.isenabled()
    polls = iter([False, True])  # go on for the after-loop compile, then stop the wait
    assert not precompile.wait(False, ARGS, stop=lambda: next(polls))
    assert seen == [False, False] and gc.isenabled()

    def refuse(cfg):
        raise engine.ConfigError("no room")

    monkeypatch.setattr(engine, "initial_state", refuse)
    cfg = from_dict(dict(N1=4, N2=4, alpha=0.9, M=10.0, Lx=12.0, Ly=6.0, T1=1.0, T2=1.0, t_end=5.0))
    with pytest.raises(engine.ConfigError):
        engine.prepare(cfg)
    assert seen == [False, False, False] and gc.isenabled()
    precompile._stop_pending()


def test_gc_paused_restores_the_collector_as_it_was():
    import gc

    with pytest.raises(RuntimeError):
        with precompile.gc_paused():
            assert not gc.isenabled()
            raise RuntimeError("a failed compile")
    assert gc.isenabled()
    gc.disable()
    try:
        with precompile.gc_paused():
            pass
        assert not gc.isenabled()  # off before: off after
    finally:
        gc.enable()


def test_only_a_cold_start_calls_on_cold(cold, tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    calls = []
    precompile.start(False, ARGS, on_cold=lambda: calls.append(1))
    assert calls == [1]
    precompile.start(False, ARGS, on_cold=lambda: calls.append(2))  # already started: nothing
    assert calls == [1]
    assert not precompile.wait(False, ARGS, stop=lambda: True)
    monkeypatch.setattr(precompile, "_cached", lambda la: True)  # a warm cache: nothing
    precompile.start(False, ARGS, on_cold=lambda: calls.append(3))
    assert calls == [1] and precompile._pending == {}


def test_a_failed_second_process_is_reported_and_the_run_goes_on(cold, monkeypatch, capsys):
    monkeypatch.setattr(precompile, "CHILD_MODULE", "piston_cli.md.no_such_module")
    precompile.start(True, ARGS)
    assert True in precompile._pending
    assert precompile.wait(True, ARGS)
    err = capsys.readouterr().err
    assert "compiling the event loop in a second process failed" in err and "no_such_module" in err
    assert err.count("\n") == 1
    assert precompile._pending == {}


def test_a_stop_while_waiting_stops_the_second_process(cold, tmp_path, monkeypatch, capsys):
    """A Ctrl-C during the wait: the child (in a session of its own, so the terminal's signal
    does not reach it) is stopped at once, and wait says so instead of compiling."""
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    precompile.start(False, ARGS)
    proc = precompile._pending[False][0]
    assert not precompile.wait(False, ARGS, stop=lambda: True)
    assert proc.returncode is not None and proc.returncode < 0  # killed, not finished
    assert capsys.readouterr().err == ""
    assert precompile._pending == {}


def test_the_second_process_ends_with_the_run(cold, tmp_path, monkeypatch):
    """The child's stdin is a pipe from the run: when the run is gone (here: the pipe closed, as
    at a kill -9), the child exits instead of compiling on."""
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    precompile.start(False, ARGS)
    proc, err = precompile._pending.pop(False)
    proc.stdin.close()
    assert proc.wait(timeout=30) == 3
    err.close()


def test_a_run_stopped_while_its_loop_compiles_ends_interrupted_and_resumable(tmp_path, monkeypatch):
    """A stop during the wait ends the run as an interrupt does: checkpoint written, status
    "interrupted", no event run; the resumed run then equals an uninterrupted one."""
    from piston_cli.runtime import RunControl

    cfg = from_dict(dict(N1=20, N2=20, alpha=0.95, M=20.0, Lx=20.0, Ly=10.0, T1=1.0, T2=1.0,
                         t_end=20.0, seed=3))
    real_wait = precompile.wait
    monkeypatch.setattr(precompile, "wait", lambda la, args, stop=None: not (stop is not None and stop()))
    control = RunControl()
    control.request_stop("SIGINT")
    res, _ = run_in_memory(cfg, checkpoint_dir=tmp_path, control=control)
    assert res.stop_reason == "interrupted" and res.events == 0
    assert (tmp_path / "run.ckpt.npz").exists()
    monkeypatch.setattr(precompile, "wait", real_wait)
    resumed, _ = run_in_memory(cfg, checkpoint_dir=tmp_path, resume=True)
    assert resumed.stop_reason == "t_end" and resumed.collisions == _small_run().collisions
