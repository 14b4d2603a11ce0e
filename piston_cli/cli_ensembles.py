"""The `granpiston sweep` and `granpiston stats` commands (registered in cli.py).

Only click is imported here at module level; the sweep machinery, numpy, h5py, numba, dask and
matplotlib are imported inside the commands, so `granpiston --help` stays fast.
"""

from __future__ import annotations

import click

SET_HELP = "Override a key of CONFIG for every run, e.g. --set alpha=0.95 (repeatable)."


@click.command()
@click.argument("config", type=click.Path(dir_okay=False))
@click.option("--vary", "vary", multiple=True, metavar="KEY=V1,V2,...",
              help="Values of one key (TOML literals, comma-separated); several --vary make a Cartesian product.")
@click.option("--seeds", type=click.IntRange(min=1), required=True, metavar="K",
              help="Realizations per parameter point (seeds from SeedSequence(seed).spawn(K)).")
@click.option("-o", "--output", "out_dir", type=click.Path(file_okay=False), required=True, metavar="DIR",
              help="Sweep directory: one <config-hash>.h5 per run and index.json.")
@click.option("--workers", type=click.IntRange(min=1), metavar="N",
              help="Local worker processes [default: the number of CPUs].")
@click.option("--scheduler", metavar="ADDRESS",
              help="Run on a dask.distributed scheduler instead: tcp://HOST:PORT, or the JSON file of 'dask scheduler --scheduler-file'.")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE", help=SET_HELP)
@click.option("--checkpoint-every", type=click.FloatRange(min=0.1), default=60.0, show_default=True,
              metavar="SECONDS", help="Wall time between MD checkpoints of each run.")
@click.option("--dry-run", is_flag=True, help="Print the planned runs (hash, parameters, seed) and exit.")
def sweep(config, vary, seeds, out_dir, workers, scheduler, overrides, checkpoint_every, dry_run):
    """Run CONFIG (a file or a scene name) over the product of --vary values times K seeds, into DIR.

    Idempotent and resumable: completed runs are skipped (by the status in their files), an
    interrupted MD run resumes from its checkpoint. Ctrl-C stops cleanly; rerun to continue.
    """
    from pathlib import Path

    from piston_cli import sweep as sw

    if workers is not None and scheduler:
        raise click.UsageError("--workers and --scheduler exclude each other (the cluster has its own workers)")
    from piston_cli.scenes import resolve

    plan = sw.plan_sweep(resolve(config), vary, seeds, overrides)  # CONFIG: a file or a scene name
    if dry_run:
        for spec in plan.runs:
            params = " ".join(f"{k}={v}" for k, v in spec.point_raw.items())
            click.echo(f"{spec.file}  seed={spec.seed}  {params}".rstrip())
        click.echo(f"{len(plan.runs)} runs", err=True)
        return
    n = len(plan.runs)
    where = f"scheduler {scheduler}" if scheduler else f"{workers or __import__('os').cpu_count()} local workers"
    click.echo(f"sweep: {n} runs ({n // seeds} point(s) x {seeds} seed(s)) on {where} -> {out_dir}", err=True)
    if scheduler:
        executor_kw = dict(scheduler=scheduler)
    else:
        executor_kw = dict(workers=workers)
    result = _run(sw, plan, Path(out_dir), executor_kw, checkpoint_every)
    click.echo(result.text())
    failed = result.counts.get("failed", 0)
    if failed:
        raise sw.SweepFailed(f"{failed} of {result.total} runs failed; their errors are in {Path(out_dir) / sw.INDEX_NAME}")


def _run(sw, plan, out_dir, executor_kw, checkpoint_every):
    with sw.open_executor(executor_kw.get("workers"), executor_kw.get("scheduler"), plan.models) as (ex, slots):
        return sw.run_sweep(plan, out_dir, ex, checkpoint_every=checkpoint_every, slots=slots)


@click.command()
@click.argument("sweep_dir", metavar="DIR", type=click.Path(file_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Machine-readable output.")
@click.option("-o", "--output", "figure", type=click.Path(dir_okay=False), metavar="FIG",
              help="Write a figure of the statistics against the varied key (PDF/PNG by extension).")
@click.option("--onset-fraction", type=click.FloatRange(0.0, 1.0, min_open=True, max_open=True), default=0.2,
              show_default=True, help="Onset: first time |X - Lx/2| exceeds this fraction of Lx/2.")
@click.option("--eta-collapse", type=click.FloatRange(0.0, 0.9069, min_open=True), default=None,
              help="A chamber counts as collapsed when its area fraction reaches this [default: 0.5].")
@click.option("--wall-distance", type=click.FloatRange(0.0, min_open=True), default=None,
              help="... or when its length falls below this distance (instead of --eta-collapse).")
@click.option("--profiles", "profiles_dir", type=click.Path(file_okay=False), metavar="OUT",
              help="Also average the runs' hydrodynamic profiles per parameter point into OUT/point<k>.h5 "
                   "(run files that 'granpiston plot --profiles' reads).")
def stats(sweep_dir, as_json, figure, onset_fraction, eta_collapse, wall_distance, profiles_dir):
    """Per parameter point of the sweep in DIR: collapse side fractions (95% Wilson intervals),
    onset and collapse times, final piston position (medians and quartiles)."""
    import json

    from piston_cli import stats as st

    if eta_collapse is not None and wall_distance is not None:
        raise click.UsageError("--eta-collapse and --wall-distance exclude each other")
    result = st.sweep_stats(sweep_dir, onset_fraction=onset_fraction,
                            eta_collapse=0.5 if eta_collapse is None else eta_collapse,
                            wall_distance=wall_distance)
    if figure:
        st.plot(result, figure)
    if profiles_dir:
        from piston_cli.stats import profile_means

        for params, path, n in profile_means(sweep_dir, profiles_dir):
            label = " ".join(f"{k}={v}" for k, v in params.items()) or "(one point)"
            click.echo(f"profiles: {path} (mean of {n} runs, {label})", err=True)
    if as_json:
        click.echo(json.dumps(result, indent=2, allow_nan=False))
    else:
        click.echo(st.format_table(result))
