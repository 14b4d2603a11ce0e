"""The `granpiston` command line. Commands parse, validate and call library functions.

Heavy libraries (numba, scipy, h5py, matplotlib) are imported inside the commands that need
them, so `granpiston --help` answers at once. Every GranpistonError becomes one line on stderr
and its exit code, in one place (:class:`_Cli`), never a traceback.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from piston_cli import __version__
from piston_cli.errors import GranpistonError

SET_HELP = "Override a configuration key with a TOML value, e.g. --set alpha=0.95 --set ode.closure=enskog (repeatable)."


class _Cli(click.Group):
    """Maps user-facing errors to one line and an exit code."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except GranpistonError as exc:
            code = getattr(exc, "exit_code", 1)
            prefix = "granpiston: " if code == 0 else "granpiston: error: "
            click.echo(prefix + str(exc), err=True)
            ctx.exit(code)
        except click.UsageError as exc:  # bad option or argument: one line too, not click's block
            where = f" (see 'granpiston {exc.ctx.info_name} --help')" if exc.ctx and exc.ctx.parent else ""
            click.echo(f"granpiston: error: {exc.format_message()}{where}", err=True)
            ctx.exit(2)
        except KeyboardInterrupt:
            click.echo("granpiston: interrupted", err=True)
            ctx.exit(130)


@click.group(cls=_Cli, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="granpiston")
def main():
    """granpiston: granular gases separated by a free piston.

    Event-driven MD of inelastic hard disks and the macroscopic model of Brito, Renne &
    Van den Broeck, EPL 70, 29 (2005). Units: k_B = 1, lengths in sigma, masses in m.
    """


def _load(config: str, overrides, model: str | None = None):
    from piston_cli.config import load_config

    overrides = list(overrides)
    if model is not None:
        overrides.append(f'model="{model}"')
    return load_config(config, overrides)  # a file or a scene name (piston_cli.scenes.resolve)


@main.command()
@click.argument("configs", nargs=-1, required=True, metavar="CONFIG...")
@click.option("-o", "--output", type=click.Path(),
              help="Output H5MD file; with several CONFIGs a directory (created if missing) for their <name>.h5 "
                   "[default: <name>.h5 in the working directory, <name> the CONFIG's file or scene name].")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE", help=SET_HELP)
@click.option("--model", type=click.Choice(["md", "ode", "langevin"]), help="Shortcut for --set model=...")
@click.option("--from", "from_run", type=click.Path(dir_okay=False), metavar="RUN.h5", help="Start the ODE from the state (x, v, T1, T2) of a recorded run ...")
@click.option("--at", "at", type=float, metavar="T", help="... at this time (the sample at or before T); implies --model ode.")
@click.option("--overwrite", is_flag=True, help="Replace an existing output file.")
@click.option("--resume", is_flag=True, help="Continue an interrupted run from its checkpoint (same config).")
@click.option("--checkpoint-every", type=click.FloatRange(min=0.1), default=60.0, show_default=True, metavar="SECONDS", help="Wall time between MD checkpoints.")
@click.option("--flush-every", type=click.FloatRange(min=0.0), default=30.0, show_default=True, metavar="SECONDS", help="Wall time between flushes of the output file.")
@click.option("-q", "--quiet", is_flag=True, help="No progress bar and no summary.")
def run(configs, output, overrides, model, from_run, at, overwrite, resume, checkpoint_every, flush_every, quiet):
    """Run each CONFIG (a TOML file or a scene name, see 'granpiston scenes'; MD or ODE) and
    stream its results to an H5MD file.

    Several CONFIGs run one after the other in this process (the start-up is paid once); a
    failing one is reported and the others still run; the exit code is non-zero if any failed.
    """
    from piston_cli import runner

    if (from_run is None) != (at is None):
        raise click.UsageError("--from and --at go together")
    if from_run is not None and model == "md":
        raise click.UsageError("--from starts the ODE model; it cannot be used with --model md")
    if from_run is not None and len(configs) > 1:
        raise click.UsageError("--from takes one CONFIG")
    opts = dict(overrides=overrides, model=model, from_run=from_run, at=at, overwrite=overwrite,
                resume=resume, checkpoint_every=checkpoint_every, flush_every=flush_every, quiet=quiet)
    if len(configs) == 1:
        out = Path(output) if output else runner.default_output(configs[0])
        summary = _run_one(configs[0], out, **opts)
        if not quiet:
            click.echo(summary.text())
        return
    _run_batch(configs, output, opts)


def _run_one(config, out: Path, *, overrides, model, from_run, at, overwrite, resume,
             checkpoint_every, flush_every, quiet):
    """One configuration into ``out``; raises the GranpistonError of a failure."""
    from piston_cli import runner
    from piston_cli.errors import OutputError

    cfg = _load(config, overrides, model)
    extra = None
    if from_run is not None:
        from piston_cli.handoff import ode_from_run

        cfg, extra = ode_from_run(cfg, from_run, at)
    if out.exists():
        from piston_cli.scenes import resolve

        if out.resolve() == resolve(config).resolve():
            raise OutputError(f"{out}: is the configuration file itself; give another output with -o")
        if from_run is not None and out.resolve() == Path(from_run).resolve():
            raise OutputError(f"{out}: is the run given to --from; give another output with -o")
    return runner.run(
        cfg, out, overwrite=overwrite, resume=resume, quiet=quiet,
        checkpoint_every=checkpoint_every, flush_seconds=flush_every, extra_attrs=extra,
    )


def _run_batch(configs, output, opts) -> None:
    """Several configurations in this process, each into its own <name>.h5 (in -o DIR if given).
    A failure is reported in one line and the next configuration runs; an interrupt (Ctrl-C,
    SIGTERM) ends the batch. Exit code: 0 if every run completed, else the first failure's."""
    from piston_cli import runner
    from piston_cli.errors import OutputError, RunInterrupted

    if output is not None:
        out_dir = Path(output)
        if out_dir.exists() and not out_dir.is_dir():
            raise OutputError(f"{out_dir}: with several CONFIGs, -o names a directory, and this is a file")
        out_dir.mkdir(parents=True, exist_ok=True)
    else:
        out_dir = Path(".")
    outs = [out_dir / runner.default_output(c) for c in configs]
    seen: dict[Path, str] = {}
    for c, o in zip(configs, outs):  # before any run: two configurations must not share a file
        if o in seen:
            raise OutputError(f"{c} and {seen[o]} would both write {o}; run them with different -o")
        seen[o] = c
    failed: list[tuple[str, int]] = []
    for i, (config, out) in enumerate(zip(configs, outs)):
        try:
            summary = _run_one(config, out, **opts)
        except RunInterrupted as exc:
            left = len(configs) - i - 1
            exc.args = (f"{config}: {exc}" + (f"; {left} configuration(s) not started" if left else ""),)
            raise
        except GranpistonError as exc:
            if exc.exit_code == 0:  # e.g. --resume of a run already completed: not a failure
                click.echo(f"granpiston: {exc}", err=True)
                continue
            click.echo(f"granpiston: error: {_named(config, exc)}", err=True)
            failed.append((config, exc.exit_code))
            continue
        except Exception as exc:  # noqa: BLE001 (one broken run must not cost the others)
            click.echo(f"granpiston: error: {config}: {type(exc).__name__}: {exc}", err=True)
            failed.append((config, 1))
            continue
        if not opts["quiet"]:
            click.echo(summary.text())
    n = len(configs)
    if failed:
        err = GranpistonError(f"{len(failed)} of {n} configurations failed ({', '.join(c for c, _ in failed)}); "
                              f"the other {n - len(failed)} completed")
        err.exit_code = failed[0][1]
        raise err
    if not opts["quiet"]:
        click.echo(f"run: all {n} configurations completed")


def _named(config: str, exc: Exception) -> str:
    """The error's message, prefixed with the configuration unless it already starts with it."""
    msg = str(exc)
    return msg if msg.startswith(str(config)) else f"{config}: {msg}"


@main.command()
@click.argument("name", required=False)
def scenes(name):
    """List the packaged scenes, one line each, or print scene NAME's TOML (a copy to edit:
    granpiston scenes fig1 > my.toml). A scene name works wherever a CONFIG is taken."""
    from piston_cli import scenes as sc

    if name is not None:
        click.echo(sc.path(name).read_text(encoding="utf-8"), nl=False)
        return
    for n in sc.names():
        click.echo(f"{n:<16} {sc.describe(n)}")


@main.command()
@click.argument("config", type=click.Path(dir_okay=False))
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE", help=SET_HELP)
def validate(config, overrides):
    """Check CONFIG (a file or a scene name) and print the resolved configuration (TOML)."""
    from piston_cli.config import to_toml

    cfg = _load(config, overrides)
    click.echo(to_toml(cfg), nl=False)


@main.command()
@click.argument("config", type=click.Path(dir_okay=False))
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE", help=SET_HELP)
@click.option("--json", "as_json", is_flag=True, help="Machine-readable output.")
def theory(config, overrides, as_json):
    """Print the closed-form theory for CONFIG (a file or a scene name): gamma, Gamma, t0,
    roots, eq. 9 collapse."""
    from piston_cli import theory as th

    cfg = _load(config, overrides)
    d = th.summary(cfg)
    if as_json:
        click.echo(json.dumps(d, indent=2, allow_nan=False, default=str))
    else:
        click.echo(th.format_summary(d))


@main.command()
@click.argument("runs", nargs=-1, type=click.Path())
@click.option("-o", "--output", type=click.Path(dir_okay=False), help="Write an overlay figure (PDF/PNG by extension).")
@click.option("--json", "as_json", is_flag=True, help="Machine-readable output.")
@click.option("--eta-collapse", type=click.FloatRange(0.0, 0.9069, min_open=True), default=0.5, show_default=True,
              help="A chamber counts as collapsed when its area fraction reaches this.")
@click.option("--figure", "figure", type=click.Choice(["3", "5", "fluctuations"]),
              help="The paper's comparison of fig. 3 (Gamma) or fig. 5 (MD vs ODE); or 'fluctuations': "
                   "the collapse statistics and piston temperature of the sweeps RUNS (MD first).")
@click.option("--data", "data_dir", type=click.Path(file_okay=False), default="data", show_default=True,
              help="With --figure: directory of the runs (reused when their configuration hash matches).")
@click.option("--seeds", type=click.IntRange(min=1), help="With --figure: MD realizations [default: 8 for fig. 3, 1 for fig. 5].")
def compare(runs, output, as_json, eta_collapse, figure, data_dir, seeds):
    """Deviations of RUNS[1:] from RUNS[0]: position, temperatures, collapse, Gamma. With
    --figure fluctuations, RUNS are sweep directories (the MD ensemble first)."""
    from piston_cli.errors import GranpistonError

    if figure == "fluctuations":
        if len(runs) < 2:
            raise click.UsageError("--figure fluctuations: give two or more sweep directories (the MD ensemble first)")
        for p in runs:
            if not Path(p).is_dir():
                raise GranpistonError(f"{p}: not a sweep directory (--figure fluctuations compares sweeps)")
        from piston_cli.analysis import fluctuations as fl
        from piston_cli.figures import fluctuations as fig_fl
        from piston_cli.figures.common import figure_format

        out = Path(output) if output else Path("fluctuations.png")
        figure_format(out, ("pdf", "png"), "compare --figure fluctuations")
        path, d = fig_fl.make(list(runs), out)
        click.echo(json.dumps(d, indent=2, allow_nan=False) if as_json else fl.format_table(d) + f"\nfigure {path}")
        return
    if figure is not None:
        if runs:
            raise click.UsageError("--figure takes no RUNS: it uses the scenes in --data")
        from piston_cli.analysis import paper

        log = lambda msg: click.echo(msg, err=True)
        fn = paper.figure3 if figure == "3" else paper.figure5
        d = fn(Path(data_dir), seeds or (8 if figure == "3" else 1), log)
        click.echo(json.dumps(d, indent=2, allow_nan=False) if as_json else paper.format_figure(d))
        return
    for p in runs:
        if Path(p).is_dir():
            raise GranpistonError(f"{p}: is a directory; give run files (or --figure fluctuations for sweeps)")
    from piston_cli.analysis.compare import compare_runs, format_table
    from piston_cli.io.h5md import read_run

    if len(runs) < 1:
        raise click.UsageError("give at least one run (two or more to compare), or --figure 3|5")
    if output:
        from piston_cli.figures.common import figure_format

        figure_format(output, ("pdf", "png", "svg"), "compare")
    data = [read_run(p) for p in runs]
    for p, d in zip(runs, data):
        if len(d.time) < 2:
            raise GranpistonError(f"{p}: holds {len(d.time)} sample(s) (status "
                                  f"{d.attrs.get('status', '?')}); nothing to compare yet")
    try:
        result = compare_runs(data, list(runs), eta_collapse=eta_collapse)
    except ValueError as exc:
        raise GranpistonError(f"compare: {exc}") from None
    if output:
        from piston_cli.figures.overlay import overlay

        overlay(data, list(runs), output)
    if as_json:
        click.echo(json.dumps(result, indent=2, allow_nan=False, default=str))
    else:
        click.echo(format_table(result))


@main.command()
@click.argument("run_file", required=False, type=click.Path(dir_okay=False), metavar="[RUN.h5]")
@click.option("--figure", "figure", type=click.Choice(["1", "2", "3", "4", "5", "all"]), help="Regenerate a figure of the paper.")
@click.option("--data", "data_dir", type=click.Path(file_okay=False), default="data", show_default=True,
              help="Directory of the runs the figures need (reused when their configuration hash matches).")
@click.option("-o", "--output", type=click.Path(), help="Output file (RUN.h5 quick look) or directory (--figure) [default: RUN.png / figures/].")
@click.option("--seeds", type=click.IntRange(min=1), default=1, show_default=True, help="Realizations per MD scene.")
@click.option("--profiles", "profiles", is_flag=True,
              help="RUN.h5's hydrodynamic profiles ([record] profiles = B, or a mean from 'stats --profiles'): "
                   "x-t maps of density and temperature with the piston's path, and profiles at chosen times "
                   "[default output: RUN_profiles.png].")
@click.option("--at", "at", multiple=True, type=click.FloatRange(min=0.0), metavar="T",
              help="With --profiles: a time of the profiles panel (repeatable) [default: 4 log-spaced times].")
def plot(run_file, figure, data_dir, output, seeds, profiles, at):
    """Quick-look figure of RUN.h5, or regenerate the paper's figures (--figure N|all)."""
    if (run_file is None) == (figure is None):
        raise click.UsageError("give either RUN.h5 (quick look) or --figure N|all")
    if (profiles or at) and run_file is None:
        raise click.UsageError("--profiles and --at go with RUN.h5, not --figure")
    if at and not profiles:
        raise click.UsageError("--at needs --profiles")
    if profiles:
        from piston_cli.figures.profiles import plot_profiles

        for p in plot_profiles(run_file, output, at):
            click.echo(str(p))
        return
    if run_file is not None:
        from piston_cli.figures.quicklook import plot_run

        out = Path(output) if output else Path(run_file).with_suffix(".png")
        written = plot_run(run_file, out)
        for p in written if isinstance(written, (list, tuple)) else [written]:
            click.echo(str(p))
        return
    from piston_cli.plotting import make_figures

    out_dir = Path(output) if output else Path("figures")
    Path(data_dir).mkdir(parents=True, exist_ok=True)
    out_dir.mkdir(parents=True, exist_ok=True)
    log = lambda msg: click.echo(msg, err=True)
    for p in make_figures(figure, Path(data_dir), out_dir, seeds=seeds, log=log):
        click.echo(str(p))


def _count_bar(quiet: bool, label: str):
    """The progress bar of a per-frame command (stderr, only on a terminal and without --quiet)."""
    if quiet or not sys.stderr.isatty():
        return None
    from piston_cli.progress import CountBar

    return CountBar(1, label)


@main.command()
@click.argument("run_file", type=click.Path(dir_okay=False), metavar="RUN.h5")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="OUT.mp4 (imageio-ffmpeg) or OUT.gif (Pillow).")
@click.option("--color", type=click.Choice(["chamber", "speed"]), default="chamber", show_default=True,
              help="Disk colour: the chamber each disk starts in, or |v|/v_rms (needs record.snapshot_velocities).")
@click.option("--fps", type=click.FloatRange(0.5, 60.0), default=10.0, show_default=True, help="Movie frames (snapshots) per second.")
@click.option("--width", type=click.IntRange(320, 3840), default=1120, show_default=True, help="Frame width in pixels (height 0.43 of it; both rounded to 16).")
@click.option("--overwrite", is_flag=True, help="Replace an existing output file.")
@click.option("-q", "--quiet", is_flag=True, help="No progress bar and no summary.")
def movie(run_file, output, color, fps, width, overwrite, quiet):
    """Movie of the particle snapshots of RUN.h5, with X(t), T1(t), T2(t) beside."""
    from piston_cli.movie import make_movie

    bar = _count_bar(quiet, "movie ")
    try:
        out, n, (w, h) = make_movie(run_file, output, color=color, fps=fps, width=width,
                                    overwrite=overwrite, progress=bar)
    finally:
        if bar is not None:
            bar.close()
    if not quiet:
        click.echo(f"{out}: {n} frames, {w} x {h} px, {n / fps:.1f} s at {fps:g} fps")


@main.command()
@click.argument("run_file", type=click.Path(dir_okay=False), metavar="RUN.h5")
@click.option("--format", "fmt", type=click.Choice(["gsd", "xyz"]), help="GSD (HOOMD-blue; OVITO, MDAnalysis) or extended XYZ (ASE, OVITO, VMD) [default: from OUT's suffix].")
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False), help="Output file (.gsd, .xyz).")
@click.option("--overwrite", is_flag=True, help="Replace an existing output file.")
@click.option("-q", "--quiet", is_flag=True, help="No progress bar and no summary.")
def export(run_file, fmt, output, overwrite, quiet):
    """Write the particle snapshots of RUN.h5 as GSD or extended XYZ frames."""
    from piston_cli.export import export as do_export

    bar = _count_bar(quiet, "export ")
    try:
        out, n, fmt = do_export(run_file, output, fmt, overwrite=overwrite,
                                progress=bar)
    finally:
        if bar is not None:
            bar.close()
    if not quiet:
        click.echo(f"{out}: {n} frames ({fmt})")


# The ensemble commands live in their own module (it imports only click at module level).
from piston_cli.cli_ensembles import stats, sweep  # noqa: E402

main.add_command(sweep)
main.add_command(stats)


def entry() -> None:
    """The `granpiston` executable and `python -m piston_cli`: :func:`main`, then the process
    ends without the interpreter's teardown of numba's and llvmlite's objects, ~0.25 s of CPU
    after a small MD run (docs/startup.md). The atexit handlers still run and the standard
    streams are flushed; every output file is closed by then (the runner closes its writer).
    With other threads alive the exit is the usual one (they are waited for)."""
    import threading

    try:
        main()
        code = 0
    except SystemExit as exc:  # click ends every invocation with one
        code = exc.code
    if threading.active_count() > 1:
        sys.exit(code)
    if code is None:
        code = 0
    elif not isinstance(code, int):  # sys.exit("message") prints it and means 1
        print(code, file=sys.stderr)
        code = 1
    import atexit
    import os

    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (granpiston ... | head): nothing to flush
            pass
    os._exit(code)

if __name__ == "__main__":  # pragma: no cover
    entry()
