"""Ensembles: a Cartesian product of parameter values times K realizations, over any Executor.

A sweep is planned in the calling process and its runs are submitted to a
``concurrent.futures.Executor``: a local ``ProcessPoolExecutor`` by default, or the executor of a
``dask.distributed`` client (``Client(address).get_executor()``) for a cluster. There is no queue
or protocol of our own: the H5MD files are the state of the sweep.

Layout of a sweep directory DIR:

- ``<hash>.h5``: one run per file, named by :func:`~piston_cli.config.config_hash` of its fully
  resolved configuration (seed included), so a run is found again from its parameters alone;
  ``<hash>.h5.ckpt`` while an MD run is unfinished, ``<hash>.h5.lock`` while a process runs it;
- ``index.json``: the plan and the state of every run (rewritten atomically: temp file, fsync,
  rename), with the command that re-runs any single run alone.

Seeds: realization k of every parameter point gets the same seed, the k-th child of
``numpy.random.SeedSequence(base seed).spawn(K)`` (common random numbers across the points; the
first K seeds do not change when K grows, so a sweep can be extended with more seeds).

Idempotent and resumable: the status stored in each file decides. A completed file is not run
again; an interrupted or half-written MD run resumes from its checkpoint (bit for bit); an ODE run,
or an MD run without checkpoint, is rerun from the start.

Modules: :mod:`~piston_cli.sweep.plan` (runs and seeds), :mod:`~piston_cli.sweep.index` (the
directory's files, locks and ``index.json``), :mod:`~piston_cli.sweep.worker` (the task run in a
worker), :mod:`~piston_cli.sweep.execute` (the executors, signals and progress) and
:mod:`~piston_cli.sweep.crash` (a local pool that survives a dying worker). The names
below are the public surface used by the CLI, ``stats`` and the benchmarks.
"""

from piston_cli.sweep.execute import (  # noqa: F401
    SweepFailed,
    SweepInterrupted,
    SweepResult,
    local_executor,
    open_executor,
    run_sweep,
    sweep,
)
from piston_cli.sweep.index import (  # noqa: F401
    INDEX_NAME,
    INDEX_VERSION,
    STATUSES,
    STOP_NAME,
    SWEEP_LOCK,
    read_index,
    try_lock,
    unlock,
    write_json_atomic,
)
from piston_cli.sweep.plan import RunSpec, SweepPlan, derive_seeds, parse_vary, plan_sweep, rerun_command  # noqa: F401
from piston_cli.sweep.worker import analyse_file, file_status, run_batch, run_one, warm_worker  # noqa: F401
