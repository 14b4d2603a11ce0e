"""Where a sweep's time goes for small runs: prints the cost of each part, per run and once.

Three short scenes: the langevin model of the fig. 2b scene (to the collapse, ~1 ms of kernel),
the ODE model of the fig. 1 scene up to t = 1e3, and a 60-disk MD scene of 2,000 time units.
For each, with a warm numba cache:

- ``alone``: the parts of one run measured in this process, one after the other (median of the
  runs): the run itself (``runner.run``: engine and file writes; wall and CPU), the engine alone
  into memory (ode, langevin), creating and closing an empty H5MD file (streaming, and in one
  piece as short ode/langevin runs are written), and the read-back that fills the index
  (``analyse_file``);
- ``pool``: starting the local pool until each worker can take a run (spawn, imports, the
  worker's warm-up), and the warm-up alone as the workers report it;
- ``parent``: the calling process alone, on 1,000 runs: planning, and a sweep whose tasks return
  at once (the loop, the bookkeeping, the index writes);
- ``sweep``: a whole ``run_sweep`` of the runs on a fresh pool, its wall time, the median
  ``run_one`` task time and its phases, the index writes, and the rest once the pool start and
  the tasks (spread over the workers) are taken away: the parent, the process hop, the waiting;
- ``cli``: the command ``granpiston sweep fig2b --set model="langevin" --seeds 1000`` itself, in
  a fresh process on a fresh directory (process start, pool start, plan, runs, index): its wall.

Usage: .venv/bin/python benchmarks/bench_sweep.py [--runs 40] [--workers 2]
       [--scene langevin|ode|md|all|none] [--parent-runs 1000] [--cli-seeds 1000]. With PYTHONPATH set, the piston_cli found there is measured (e.g. an
       older checkout, for before/after figures); its numba cache must be warm.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if "PYTHONPATH" not in os.environ:  # else the tree given there (e.g. an older checkout to compare)
    sys.path.insert(0, str(ROOT))

SCENES = {
    "langevin": ("fig2b", ['model="langevin"']),
    "ode": ("ode_fig1", ["t_end=1e3"]),
    "md": ("fig1",
           ["N1=30", "N2=30", "Lx=30.0", "Ly=15.0", "M=50.0", "alpha=0.9", "t_end=2000.0",
            "record.snapshots=[]", "record.per_decade=20"]),
}


def _ms(s: float) -> str:
    return f"{s * 1e3:8.1f} ms"


def alone(scene: str, runs: int, tmp: Path) -> dict:
    from piston_cli import runner
    from piston_cli.io.h5md import H5MDWriter
    from piston_cli.sweep import analyse_file, plan_sweep, warm_worker

    path, over = SCENES[scene]
    plan = plan_sweep(path, [], runs, over)
    warm_worker()
    from piston_cli.config import from_dict
    import tomllib

    t_run, t_file, t_an, t_eng, t_one, c_run = [], [], [], [], [], []
    for i, spec in enumerate(plan.runs):
        cfg = from_dict(tomllib.loads(spec.config_toml))
        out = tmp / f"alone-{scene}-{i}.h5"
        t0 = time.perf_counter()
        c0 = time.process_time()
        runner.run(cfg, out, quiet=True)
        c1 = time.process_time()
        t1 = time.perf_counter()
        analyse_file(out)
        t2 = time.perf_counter()
        with H5MDWriter(tmp / f"empty-{scene}-{i}.h5", observables=runner.ODE_OBSERVABLES, config_toml=spec.config_toml,
                        seed=cfg.seed, version="bench", box=(cfg.Lx, cfg.Ly)) as w:
            w.close("completed", "t_end")
        t3 = time.perf_counter()
        one = _one_piece_file(tmp / f"one-{scene}-{i}.h5", runner, spec.config_toml, cfg)
        eng = _engine_alone(cfg)
        if i:  # the first run of the process pays imports
            t_run.append(t1 - t0)
            c_run.append(c1 - c0)
            t_an.append(t2 - t1)
            t_file.append(t3 - t2)
            t_one.append(one)
            t_eng.append(eng)
    med = lambda v: statistics.median(v) if v and None not in v else None
    return dict(run=med(t_run), run_cpu=med(c_run), file=med(t_file), analyse=med(t_an), one_piece=med(t_one),
                engine=med(t_eng))


def _one_piece_file(path, runner, config_toml, cfg):
    """Seconds to write an empty file in one piece (io/h5md_image.py), None if this tree has none."""
    try:
        from piston_cli.io.h5md_image import H5MDImageWriter
    except ImportError:
        return None
    t = time.perf_counter()
    with H5MDImageWriter(path, observables=runner.ODE_OBSERVABLES, config_toml=config_toml, seed=cfg.seed,
                         version="bench") as w:
        w.close("completed", "t_end")
    return time.perf_counter() - t


def _engine_alone(cfg):
    """Seconds of the engine alone into memory (no file): the physics of one run; None for MD."""
    from piston_cli.md.sink import MemoryWriter
    from piston_cli.sampling import sample_times

    times = sample_times(cfg.record, cfg.t_end, cfg.t_start)
    t = time.perf_counter()
    if cfg.model == "langevin":
        from piston_cli import langevin

        langevin.run_langevin(cfg, times, MemoryWriter())
    elif cfg.model == "ode":
        from piston_cli import ode

        ode.run_ode(cfg, times, MemoryWriter())
    else:
        return None
    return time.perf_counter() - t


def cli_sweep(seeds: int, workers: int, tmp: Path) -> tuple[float, float, str]:
    """Wall and CPU seconds of the whole command, process start included, on a fresh directory:
    granpiston sweep fig2b --set model="langevin" --seeds K -o DIR --workers W."""
    import subprocess

    out = tmp / f"cli-{seeds}"
    cmd = [sys.executable, "-m", "piston_cli", "sweep", "fig2b", "--set", 'model="langevin"', "--seeds", str(seeds),
           "-o", str(out), "--workers", str(workers)]
    import resource

    env = dict(os.environ)
    env.setdefault("PYTHONPATH", str(ROOT))
    ru0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    # cwd: not this checkout, which ``python -m`` would put first on sys.path over PYTHONPATH
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tmp)
    wall = time.perf_counter() - t
    ru1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode != 0:
        raise SystemExit(f"the sweep failed ({r.returncode}): {r.stderr.strip()}")
    cpu = (ru1.ru_utime - ru0.ru_utime) + (ru1.ru_stime - ru0.ru_stime)  # the command and its workers
    return wall, cpu, r.stdout.strip().splitlines()[-1]


def _pool(workers: int, scene: str):
    from piston_cli.sweep import local_executor

    try:
        return local_executor(workers, (scene,))
    except TypeError:  # the code before the warm-up per model (for the "before" figures)
        return local_executor(workers)


def pool_start(workers: int, scene: str) -> tuple[float, list[float]]:
    from piston_cli.sweep.worker import warm_worker

    t0 = time.perf_counter()
    ex = _pool(workers, scene)
    nap = 0.3  # each worker sleeps once, so every worker has started before the pool counts as up
    for f in [ex.submit(time.sleep, nap) for _ in range(workers)]:
        f.result()
    up = time.perf_counter() - t0 - nap
    warm = [f.result()["warm_seconds"] for f in [ex.submit(warm_worker) for _ in range(workers)]] if scene == "md" else [0.0]
    ex.shutdown(wait=True)
    return up, warm


def whole_sweep(scene: str, runs: int, workers: int, tmp: Path) -> dict:
    import piston_cli.sweep.index as index_mod
    from piston_cli.sweep import plan_sweep, run_sweep

    path, over = SCENES[scene]
    t_plan = time.perf_counter()
    plan = plan_sweep(path, [], runs, over)
    t_plan = time.perf_counter() - t_plan
    writes = []
    real = index_mod.write_json_atomic

    def timed_write(p, obj):
        t = time.perf_counter()
        real(p, obj)
        writes.append(time.perf_counter() - t)

    index_mod.write_json_atomic = timed_write
    try:
        t0 = time.perf_counter()
        ex = _pool(workers, scene)
        try:
            res = run_sweep(plan, tmp / f"sweep-{scene}", ex, progress=False)
        finally:
            ex.shutdown(wait=True)
        wall = time.perf_counter() - t0
    finally:
        index_mod.write_json_atomic = real
    assert res.counts["completed"] == runs, res.counts
    task = [r["task_seconds"] for r in res.records]
    phases = {}
    for r in res.records:
        for k, v in r.get("phase_seconds", {}).items():
            phases.setdefault(k, []).append(v)
    warm = max(r.get("warm_seconds", 0.0) for r in res.records)
    return dict(wall=wall, plan=t_plan, task=statistics.median(task), task_max=max(task), task_sum=sum(task), warm=warm,
                index_writes=len(writes), index_seconds=sum(writes),
                phases={k: statistics.median(v) for k, v in phases.items()})


def _instant_task(config_toml, out, checkpoint_every, flush_seconds):
    return dict(file=Path(out).name, status="completed", ran="started", task_seconds=0.0)


def parent_only(runs: int, tmp: Path) -> dict:
    """The calling process's share alone: planning, then a sweep whose tasks return at once (a
    thread pool, no files): the loop, the bookkeeping and the index writes per run."""
    from concurrent.futures import ThreadPoolExecutor

    from piston_cli.sweep import plan_sweep, run_sweep

    path, over = SCENES["ode"]
    t0 = time.perf_counter()
    plan = plan_sweep(path, [], runs, over)
    t1 = time.perf_counter()
    with ThreadPoolExecutor(2) as ex:
        run_sweep(plan, tmp / "parent", ex, progress=False, task=_instant_task)
    t2 = time.perf_counter()
    return dict(plan=(t1 - t0) / runs, loop=(t2 - t1) / runs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scene", choices=("langevin", "ode", "md", "all", "none"), default="all")
    ap.add_argument("--parent-runs", type=int, default=1000, help="runs of the parent-only sweep (0: skip)")
    ap.add_argument("--cli-seeds", type=int, default=1000,
                    help='seeds of the timed command granpiston sweep fig2b --set model="langevin" (0: skip)')
    a = ap.parse_args()
    os.environ.setdefault("GRANPISTON_PRECOMPILE", "0")
    scenes = {"all": ("langevin", "ode", "md"), "none": ()}.get(a.scene, (a.scene,))
    print(f"sweep overhead, {a.runs} runs per scene, {a.workers} workers, {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.1f}")
    with tempfile.TemporaryDirectory(prefix="granpiston-bench-sweep-") as d:
        tmp = Path(d)
        if a.parent_runs:
            p = parent_only(a.parent_runs, tmp)
            print(f"parent alone, {a.parent_runs} runs: planning {_ms(p['plan'])} per run, "
                  f"loop and index {_ms(p['loop'])} per run")
        for scene in scenes:
            up, warm = pool_start(a.workers, scene)
            al = alone(scene, min(a.runs, 12), tmp)
            sw = whole_sweep(scene, a.runs, a.workers, tmp)
            spread = sw["task_sum"] / a.workers
            rest = sw["wall"] - spread - up  # the parent, the process hop, idle workers at the end
            print(f"{scene}: pool start (spawn, imports, warm-up) {_ms(up)}" +
                  (f"; MD warm-up alone {_ms(max(warm))} per worker" if scene == "md" else ""))
            extra = f", engine alone {_ms(al['engine'])}" if al["engine"] is not None else ""
            print(f"{scene}: alone: run {_ms(al['run'])} (CPU {_ms(al['run_cpu'])}){extra}, "
                  f"empty streaming file {_ms(al['file'])}"
                  + (f", empty one-piece file {_ms(al['one_piece'])}" if al["one_piece"] is not None else "")
                  + f", read-back {_ms(al['analyse'])}")
            print(f"{scene}: sweep wall {sw['wall']:.2f} s = {_ms(sw['wall'] / a.runs)} per run; "
                  f"task {_ms(sw['task'])} per run (median; max {_ms(sw['task_max'])}); plan {_ms(sw['plan'])}; "
                  f"index {sw['index_writes']} writes, {_ms(sw['index_seconds'])} in all")
            if sw["phases"]:
                print(f"{scene}: task phases (median): " + ", ".join(f"{k} {_ms(v)}" for k, v in sw["phases"].items()))
            print(f"{scene}: the rest (parent, process hop, waiting) {_ms(rest / a.runs)} per run; the share of the sweep wall "
                  f"beyond the runs themselves (runner.run alone, spread over the workers): "
                  f"{1 - al['run'] * a.runs / a.workers / sw['wall']:.0%}")
        if a.cli_seeds:
            load0 = os.getloadavg()[0]
            wall, cpu, line = cli_sweep(a.cli_seeds, a.workers, tmp)
            print(f'granpiston sweep fig2b --set model="langevin" --seeds {a.cli_seeds} --workers {a.workers}: '
                  f"wall {wall:.1f} s, process start included ({_ms(wall / a.cli_seeds)} per run); CPU of the "
                  f"command and its workers {cpu:.1f} s; load average {load0:.1f} before, {os.getloadavg()[0]:.1f} after")
            print(f"  {line}")

if __name__ == "__main__":
    main()
