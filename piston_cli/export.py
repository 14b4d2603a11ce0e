"""`granpiston export`: the snapshots of a run as GSD (HOOMD-blue's format) or extended XYZ.

Both formats hold one frame per snapshot of RUN.h5, with the disks as two particle types (left
and right chamber, by the chamber each disk starts in, /particles/disks/species) and the piston
as a third type: one particle at (X, Ly/2) (the piston is the line x = X, 0 <= y <= Ly).
Lengths in sigma, time in sigma sqrt(m / k_B T0).

* GSD (the `gsd` package, gsd.hoomd, single precision as HOOMD writes it): types
  ["left", "right", "piston"], diameter sigma, a 2D box [Lx, Ly, 1, 0, 0, 0]. HOOMD's box is
  centred at the origin, so positions are shifted by (-Lx/2, -Ly/2). configuration.step is the
  frame index; the frame's time is the log quantity ``granpiston/time`` (also
  ``granpiston/piston_position`` and ``granpiston/piston_velocity``, in the file's coordinates).
  OVITO, MDAnalysis and HOOMD read it.
* Extended XYZ (ASE, OVITO; VMD reads the plain XYZ part): per frame the count, then
  ``Lattice="Lx 0 0 0 Ly 0 0 0 sigma" Properties=species:S:1:pos:R:3:radius:R:1:chamber:I:1
  [:velo:R:3] Time=t pbc="F F F"``, positions as in the run file (box corner at the origin, z = 0).
  Species are the chemical symbols H (left), He (right) and X (piston): ASE accepts only chemical
  symbols; ``chamber`` is 0, 1 or 2. Written by hand (two header lines per frame); ASE reads it
  back in the tests.

Files are written to a hidden temporary name next to OUT and renamed at the end, so a failed
export never leaves a partial OUT or damages an existing one.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from piston_cli.errors import GranpistonError, OutputError
from piston_cli.io.frames import Frame, Snapshots

FORMATS = ("gsd", "xyz")
GSD_TYPES = ("left", "right", "piston")
XYZ_SYMBOLS = ("H", "He", "X")


def export_format(out: Path, fmt: str | None) -> str:
    """The format: ``fmt`` if given, else from OUT's suffix (.gsd or .xyz/.extxyz)."""
    if fmt is None:
        suffix = out.suffix.lower().lstrip(".")
        fmt = {"gsd": "gsd", "xyz": "xyz", "extxyz": "xyz"}.get(suffix)
        if fmt is None:
            raise OutputError(f"{out}: unknown export format {out.suffix or '(none)'!r}; "
                              "give --format gsd|xyz or a .gsd/.xyz output")
    return fmt


def partial_path(out: Path) -> Path:
    """The temporary file a command writes before renaming it to ``out`` (same suffix)."""
    return out.with_name(f".{out.stem}.partial{out.suffix}")


def check_output(out: Path, overwrite: bool, sources=()) -> None:
    if out.exists() and not overwrite:
        raise OutputError(f"{out}: exists; use --overwrite to replace it")
    for s in sources:
        if out.exists() and out.resolve() == Path(s).resolve():
            raise OutputError(f"{out}: is the run file itself; give another output with -o")
    if out.is_dir():
        raise OutputError(f"{out}: is a directory")


def _default_mode(path: Path) -> None:
    """The permissions of a file made with open() (libgsd creates its files 0640)."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(path, 0o666 & ~umask)


def _with_piston(snaps: Snapshots, fr: Frame) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Positions [N+1][3] (z = 0), type ids [N+1] and velocities [N+1][3] (or None)."""
    n = len(fr.position)
    Ly = snaps.box[1]
    pos = np.zeros((n + 1, 3))
    pos[:n, :2] = fr.position
    pos[n, :2] = (fr.piston_x, Ly / 2)
    typeid = np.concatenate([snaps.species, [2]]).astype(np.int32)
    vel = None
    if fr.velocity is not None:
        vel = np.zeros((n + 1, 3))
        vel[:n, :2] = fr.velocity
        vel[n, 0] = fr.piston_v
    return pos, typeid, vel


def _write_gsd(snaps: Snapshots, tmp: Path, tick) -> None:
    try:
        import gsd.hoomd
    except ImportError:
        raise GranpistonError("export --format gsd needs the gsd package: pip install 'granpiston[export]' "
                              "(or pip install gsd)") from None
    Lx, Ly = snaps.box
    shift = np.array([Lx / 2, Ly / 2, 0.0])
    with gsd.hoomd.open(str(tmp), mode="w") as f:
        for fr in snaps:
            pos, typeid, vel = _with_piston(snaps, fr)
            g = gsd.hoomd.Frame()
            g.configuration.step = fr.index
            g.configuration.dimensions = 2
            g.configuration.box = [Lx, Ly, 1.0, 0.0, 0.0, 0.0]
            g.particles.N = len(pos)
            g.particles.types = list(GSD_TYPES)
            g.particles.typeid = typeid
            g.particles.position = (pos - shift).astype(np.float32)
            g.particles.diameter = np.full(len(pos), snaps.sigma, dtype=np.float32)
            if vel is not None:
                g.particles.velocity = vel.astype(np.float32)
            g.log["granpiston/time"] = np.array([fr.time], dtype=np.float64)
            g.log["granpiston/piston_position"] = np.array([fr.piston_x], dtype=np.float64)
            g.log["granpiston/piston_velocity"] = np.array([fr.piston_v], dtype=np.float64)
            f.append(g)
            tick(fr.index + 1)


def _write_xyz(snaps: Snapshots, tmp: Path, tick) -> None:
    Lx, Ly = snaps.box
    symbols = np.array(XYZ_SYMBOLS, dtype=object)
    with open(tmp, "w", encoding="ascii", newline="\n") as f:
        for fr in snaps:
            pos, typeid, vel = _with_piston(snaps, fr)
            props = "species:S:1:pos:R:3:radius:R:1:chamber:I:1" + (":velo:R:3" if vel is not None else "")
            f.write(f"{len(pos)}\n")
            f.write(f'Lattice="{Lx!r} 0.0 0.0 0.0 {Ly!r} 0.0 0.0 0.0 {snaps.sigma!r}" Properties={props} '
                    f'Time={fr.time!r} pbc="F F F"\n')
            cols = [symbols[typeid], *(pos[:, i] for i in range(3)), np.full(len(pos), snaps.sigma / 2), typeid]
            fmt = "%s %.17g %.17g %.17g %.17g %d"
            if vel is not None:
                cols += [vel[:, i] for i in range(3)]
                fmt += " %.17g %.17g %.17g"
            rows = np.empty((len(pos), len(cols)), dtype=object)
            for j, c in enumerate(cols):
                rows[:, j] = c
            np.savetxt(f, rows, fmt=fmt)
            tick(fr.index + 1)


def export(run_file, out, fmt: str | None = None, overwrite: bool = False, progress=None) -> tuple[Path, int, str]:
    """Write the snapshots of ``run_file`` to ``out``; returns (out, frames written, format).

    ``progress``: a callable (frames done, frames in all), or None."""
    out = Path(out)
    fmt = export_format(out, fmt)
    if fmt not in FORMATS:
        raise OutputError(f"--format {fmt}: must be one of {', '.join(FORMATS)}")
    check_output(out, overwrite, [run_file])
    with Snapshots(run_file) as snaps:
        n = snaps.n_frames
        tick = (lambda k: progress(k, n)) if progress is not None else (lambda k: None)
        tmp = partial_path(out)
        try:
            (_write_gsd if fmt == "gsd" else _write_xyz)(snaps, tmp, tick)
            _default_mode(tmp)
            os.replace(tmp, out)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
    return out, n, fmt
