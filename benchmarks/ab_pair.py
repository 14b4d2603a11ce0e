"""Paired timing of two or more versions of the MD engine in one process.

Run: .venv/bin/python benchmarks/ab_pair.py [--N 1e6] [--eta 0.5] [--t-end 1.5] [--slice 2e5]
         [--processes R] VERSION VERSION [...]

A VERSION is a git revision of this repository (``HEAD``, ``HEAD~1``, a commit) or a directory
holding a ``piston_cli`` package ("." is the working tree). Each version's package is copied
under a name of its own (``pv_<label>``), so all of them are imported side by side; each builds
the same scene (same config and seed, hence the same initial state) and the versions then run
in alternating slices of ``--slice`` events until t_end. The CPU time of each version's slices
is summed, so that a slow phase of the machine (seconds long on the project machine, see
docs/performance.md) hits every version alike: a best-of-N of separate processes needs many
more runs to see a difference of a few per cent. The final states are hashed: versions that
claim to change only the speed must print the same hash (of the disks' rows; the tests compare
the whole state of the look-ahead loop bit for bit).

The copies and their numba cache live in a temporary directory of their own (CACHE), reused
between calls; the first call compiles every version (~20-40 s each).

Caveat (measured): two instances of the same version in one process can differ by up to 5 %
at N = 1e4 and at N = 1e6 (their arrays sit at different addresses), so repeat with the order
rotated and trust only differences that keep their sign.

``--processes R`` runs each version instead R times in turn, each time in a fresh process (its
own memory placement): the mean over R processes resolves 2 % at N = 1e6 with R = 4-5, where the
paired mode's instances differ by up to 5 %. Each process times the event loop to t_end after a
short warm-up (set-up excluded), syncs included.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

#: where the renamed copies and their numba cache live (numba reads NUMBA_CACHE_DIR when it is
#: first imported, which bench_md does)
CACHE = Path(tempfile.gettempdir()) / "granpiston_ab_pair"
os.environ.setdefault("NUMBA_CACHE_DIR", str(CACHE / "numba"))

from bench_md import box_for  # noqa: E402 (the benchmarks' box; this directory is on sys.path)

ROOT = Path(__file__).resolve().parents[1]


def _export(version: str, dst: Path) -> None:
    """Copy the piston_cli package of VERSION (a directory holding one, or a git revision of
    this repository) to dst."""
    src = Path(version)
    if src.is_dir():
        if not (src / "piston_cli").is_dir():
            raise SystemExit(f"ab_pair: no piston_cli package in directory {version}")
        shutil.copytree(src / "piston_cli", dst, ignore=shutil.ignore_patterns("__pycache__"))
        return
    with tempfile.TemporaryDirectory() as tmp:
        got = subprocess.run(["git", "-C", str(ROOT), "archive", version, "piston_cli"],
                             capture_output=True)
        if got.returncode != 0:
            raise SystemExit(f"ab_pair: {version} is neither a directory nor a git revision")
        subprocess.run(["tar", "-x", "-C", tmp], input=got.stdout, check=True)
        shutil.copytree(Path(tmp) / "piston_cli", dst)


def _install(version: str, root: Path) -> str:
    """The package of VERSION under root, renamed (one name per version: a directory by its
    resolved path, a revision by its spelling); returns its module name. An unchanged copy is
    left alone, so that its numba cache (checked against the files' times) stays valid."""
    key = str(Path(version).resolve()) if Path(version).is_dir() else version
    label = re.sub(r"\W", "_", Path(key).name if Path(version).is_dir() else version)
    name = f"pv_{label}_{hashlib.sha256(key.encode()).hexdigest()[:6]}"
    dst = root / name
    with tempfile.TemporaryDirectory(dir=root) as tmp:
        new = Path(tmp) / name
        _export(version, new)
        for p in new.rglob("*.py"):
            p.write_text(p.read_text().replace("piston_cli", name))
        same = dst.exists() and all(
            (dst / p.relative_to(new)).is_file()
            and (dst / p.relative_to(new)).read_bytes() == p.read_bytes()
            for p in new.rglob("*.py"))
        if not same:
            if dst.exists():
                shutil.rmtree(dst)
            shutil.move(str(new), str(dst))
    return name


def _build(name: str, N: int, eta: float, t_end: float):
    """The benchmark scene built by the installed version ``name``, warmed up: (engine, its
    kernel module, the sample times)."""
    cfgm = importlib.import_module(name + ".config")
    eng_m = importlib.import_module(name + ".md.engine")
    Lx, Ly = box_for(N, eta)
    cfg = cfgm.from_dict(dict(N1=N // 2, N2=N - N // 2, alpha=1.0, M="inf", Lx=Lx, Ly=Ly,
                              T1=1.0, T2=1.0, t_end=t_end,
                              record={"per_decade": 10, "t_min": 1e-3}))
    e = eng_m.Engine(cfg)
    e.load_state(eng_m.prepare(cfg))
    e.rebuild()
    times = np.array([0.0, cfg.t_end])
    e.run_block(times, np.zeros(0), 1000)  # compile or load from the cache
    return e, eng_m.K, times


def _state_hash(e, K) -> str:
    """Hash of the disks' float rows without the link column (LNK: how the cell lists are
    linked, not the physics)."""
    cols = [c for c in range(K.ND) if c != K.LNK]
    return hashlib.sha256(np.ascontiguousarray(e.D[:, cols]).tobytes()).hexdigest()[:12]


def _run_slice(e, K, times, n_events: int) -> bool:
    """Run n_events events (syncs handled as the engine does); False once the run has ended."""
    n0 = int(e.I[K.I_EVENTS])
    while int(e.I[K.I_EVENTS]) - n0 < n_events:
        st = e.run_block(times, np.zeros(0), n_events - (int(e.I[K.I_EVENTS]) - n0))
        e.I[K.I_NBUF] = 0
        if st == K.ST_SYNC:
            e.advance_all()
            e.rebuild()
        elif st not in (K.ST_BUDGET, K.ST_BUFFER):
            return False
    return True


def _worker(name: str, N: int, eta: float, t_end: float) -> None:
    """One process of --processes: print 'rate hash' of the version's run to t_end."""
    sys.path.insert(0, str(CACHE))
    e, K, times = _build(name, N, eta, t_end)
    c0, t0 = int(e.I[K.I_COLL]), time.process_time()
    while _run_slice(e, K, times, 1 << 22):
        pass
    rate = (int(e.I[K.I_COLL]) - c0) / (time.process_time() - t0)
    print(f"{rate} {_state_hash(e, K)}")


def _processes(a, names) -> None:
    rates = {v: [] for v in a.versions}
    hashes = {}
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    for rep in range(a.processes):
        for v, name in zip(a.versions, names):
            got = subprocess.run([sys.executable, __file__, "--worker", name, "--N", str(a.N),
                                  "--eta", str(a.eta), "--t-end", str(a.t_end)],
                                 capture_output=True, text=True, env=env)
            if got.returncode != 0:
                raise SystemExit(f"ab_pair: {v} failed:\n{got.stderr[-2000:]}")
            rate, h = got.stdout.split()[-2:]
            rates[v].append(float(rate))
            if hashes.setdefault(v, h) != h:  # a run is a function of its configuration
                raise SystemExit(f"ab_pair: {v} ended in state {h} after {hashes[v]} before")
            print(f"{v}: {float(rate) / 1e6:.4f} M coll/s", file=sys.stderr)
    ref = np.mean(rates[a.versions[0]])
    print(f"N = {int(a.N)}, area fraction {a.eta}, t_end = {a.t_end}, {a.processes} processes "
          "per version in turn (event loop after set-up)")
    for v in a.versions:
        r = np.array(rates[v])
        print(f"{v:>24s}  mean {r.mean() / 1e6:.4f} M coll/s ({r.mean() / ref:.3f})  "
              f"min {r.min() / 1e6:.4f}  max {r.max() / 1e6:.4f}  state {hashes[v]}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("versions", nargs="*")
    ap.add_argument("--N", type=float, default=1e6)
    ap.add_argument("--eta", type=float, default=0.5)
    ap.add_argument("--t-end", type=float, default=1.5)
    ap.add_argument("--slice", type=float, default=2e5, help="events per slice")
    ap.add_argument("--processes", type=int, default=0, metavar="R",
                    help="run each version R times, each in a fresh process, in turn")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        return _worker(a.worker, int(a.N), a.eta, a.t_end)
    if len(a.versions) < 2:
        ap.error("give at least two versions")
    N, sl = int(a.N), int(a.slice)
    root = CACHE
    root.mkdir(parents=True, exist_ok=True)
    sys.path.insert(0, str(root))
    names = [_install(v, root) for v in a.versions]
    if a.processes > 0:
        return _processes(a, names)
    runs = []
    for v, name in zip(a.versions, names):
        e, K, times = _build(name, N, a.eta, a.t_end)
        runs.append(dict(v=v, e=e, K=K, times=times, cpu=0.0, coll=0, done=False))
        print(f"{v}: ready ({name})", file=sys.stderr)
    while not all(r["done"] for r in runs):
        for r in runs:
            if r["done"]:
                continue
            e, K = r["e"], r["K"]
            c0, t0 = int(e.I[K.I_COLL]), time.process_time()
            r["done"] = not _run_slice(e, K, r["times"], sl)
            r["cpu"] += time.process_time() - t0
            r["coll"] += int(e.I[K.I_COLL]) - c0
    ref = runs[0]["coll"] / runs[0]["cpu"]
    print(f"N = {N}, area fraction {a.eta}, t_end = {a.t_end}, slices of {sl} events")
    for r in runs:
        rate = r["coll"] / r["cpu"]
        h = _state_hash(r["e"], r["K"])
        print(f"{r['v']:>24s}  {r['coll']} collisions  {r['cpu']:.2f} s CPU  "
              f"{rate / 1e6:.3f} M coll/s ({rate / ref:.3f})  state {h}")


if __name__ == "__main__":
    main()
