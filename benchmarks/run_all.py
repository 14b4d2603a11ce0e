"""`make bench`: every benchmark, one after the other (each prints its own figures)."""

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

for script in ("bench_pipeline.py", "bench_md.py", "bench_kernels.py", "bench_sweep.py"):
    print(f"=== {script}", flush=True)
    subprocess.run([sys.executable, str(HERE / script)], check=True)
