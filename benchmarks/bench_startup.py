"""Start-up of `granpiston run`: whole processes, warm numba cache (docs/startup.md).

Prints, for a 60-disk scene of 2,000 time units (the fig1 scene with N1 = N2 = 30, no snapshots)
by MD and by ODE, the median wall and CPU (user + sys) seconds of ``python -m piston_cli run``
over --repeat processes, then one `run` of --batch such MD configurations (different seeds), and
the modules each single run imports. CPU time is also given because wall time on a shared
machine grows with the load average (printed); the module counts do not depend on it at all.

    python benchmarks/bench_startup.py [--repeat 7] [--batch 100]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SMALL = ["--set", "N1=30", "--set", "N2=30", "--set", "t_end=2000", "--set", "record.snapshots=[]"]
ENV = dict({k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}, PYTHONPATH=str(ROOT))


def timed(cmd, cwd) -> tuple[float, float]:
    """(wall, user + sys CPU) seconds of one child process."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run(cmd, cwd=cwd, env=ENV, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def modules(scene: str, cwd) -> dict:
    code = ("import sys, json; from piston_cli.cli import main\n"
            f"try: main(['run', {scene!r}, *{SMALL!r}, '-o', 'm.h5', '--overwrite', '-q'])\n"
            "except SystemExit as e: assert not e.code\n"
            "top = lambda p: sum(1 for m in sys.modules if m == p or m.startswith(p + '.'))\n"
            "print(json.dumps(dict(total=len(sys.modules), numba=top('numba'), scipy=top('scipy'), "
            "scipy_linalg='scipy.linalg' in sys.modules, scipy_integrate='scipy.integrate' in sys.modules)))")
    out = subprocess.run([sys.executable, "-c", code], cwd=cwd, env=ENV, check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--batch", type=int, default=100)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        run = [sys.executable, "-m", "piston_cli", "run"]
        timed([*run, "fig1", *SMALL, "-q", "--overwrite"], tmp)  # warm the caches (numba, page cache)
        print(f"start-up of one run, {a.repeat} processes each (load average {os.getloadavg()[0]:.1f}, "
              f"{os.cpu_count()} CPUs):")
        for kind, scene in (("MD ", "fig1"), ("ODE", "ode_fig1")):
            t = [timed([*run, scene, *SMALL, "-o", "x.h5", "--overwrite", "-q"], tmp) for _ in range(a.repeat)]
            w, c = [x for x, _ in t], [y for _, y in t]
            print(f"  {kind} 60 disks, t = 2000: wall median {statistics.median(w):.2f} s (min {min(w):.2f}), "
                  f"CPU median {statistics.median(c):.2f} s (min {min(c):.2f})")
            print(f"      modules imported: {modules(scene, tmp)}")
        src = (ROOT / "piston_cli" / "scenes" / "fig1.toml").read_text()
        cfgs = []
        for i in range(a.batch):
            p = Path(tmp, f"b{i:03d}.toml")
            p.write_text(src.replace("seed = 1", f"seed = {i + 1}").replace("snapshots = [0.0, 1.0e6, 1.0e7]",
                                                                          "snapshots = []"))
            cfgs.append(p.name)
        sets = ["--set", "N1=30", "--set", "N2=30", "--set", "t_end=2000"]
        w, c = timed([*run, *cfgs, *sets, "-o", "batch", "--overwrite", "-q"], tmp)
        print(f"  {a.batch} MD configurations in one run: wall {w:.2f} s, CPU {c:.2f} s "
              f"({1e3 * w / a.batch:.0f} ms wall per configuration)")


if __name__ == "__main__":
    main()
