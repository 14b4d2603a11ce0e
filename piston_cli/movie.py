"""`granpiston movie`: the snapshots of a run as an MP4 or GIF movie, one movie frame per snapshot.

Each frame shows the box with the disks drawn to scale (diameter sigma in data units, the
drawing of the quick look, figures/quicklook.draw_disks), coloured by chamber (the chamber each
disk starts in) or by speed |v| / v_rms of that frame (needs record.snapshot_velocities), the
piston line at X(t_k) and the time; a side panel shows X(t) and T1(t), T2(t) from the samples up to
the frame's time. Axis ranges are those of the whole run, so the curves grow from frame to frame.

Encoders: MP4 (H.264, yuv420p) through imageio-ffmpeg, which bundles an ffmpeg binary
(pip install 'granpiston[movie]'); GIF through Pillow (a dependency of matplotlib). The frame size
is a multiple of 16 pixels in both directions, so H.264 needs no rescaling.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from piston_cli.errors import GranpistonError, OutputError
from piston_cli.export import check_output, partial_path
from piston_cli.io.frames import Snapshots

FORMATS = ("mp4", "gif")
COLORS = ("chamber", "speed")
#: colour scale of --color speed: |v| / v_rms from 0 to this
SPEED_MAX = 2.5


def movie_format(out: Path) -> str:
    fmt = out.suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        raise OutputError(f"{out}: unknown movie format {out.suffix or '(none)'!r}; movie writes .mp4 or .gif")
    return fmt


def frame_size(width: int) -> tuple[int, int]:
    """(width, height) in pixels, both multiples of 16 (H.264 macro blocks)."""
    w = max(16, 16 * round(width / 16))
    return w, max(16, 16 * round(0.43 * w / 16))


def _mp4_writer(path: Path, size: tuple[int, int], fps: float):
    try:
        import imageio_ffmpeg

        imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):
        raise GranpistonError("movie: .mp4 needs the ffmpeg encoder of imageio-ffmpeg: pip install "
                              "'granpiston[movie]' (or pip install imageio-ffmpeg), or write a .gif") from None
    gen = imageio_ffmpeg.write_frames(str(path), size, fps=fps, codec="libx264", pix_fmt_in="rgb24",
                                      pix_fmt_out="yuv420p", macro_block_size=16, ffmpeg_log_level="error")
    gen.send(None)
    return gen


class _Scene:
    """The figure of one movie frame: created once, updated per frame."""

    def __init__(self, snaps: Snapshots, color: str, size: tuple[int, int], title: str):
        import matplotlib.pyplot as plt
        from matplotlib.cm import ScalarMappable
        from matplotlib.colors import Normalize

        from piston_cli.figures import common
        from piston_cli.figures.quicklook import draw_disks

        self.snaps, self.color = snaps, color
        run = snaps.run
        w, h = size
        # the layout is that of a 1120-pixel frame at 100 dpi, scaled: fonts and lines keep their
        # proportions at every width
        dpi = 100.0 * w / 1120
        with common.style():
            fig = plt.figure(figsize=(w / dpi, h / dpi), dpi=dpi)
            if tuple(fig.canvas.get_width_height()) != (w, h):  # w / dpi * dpi rounded down
                fig.set_size_inches((w + 0.25) / dpi, (h + 0.25) / dpi)
            gs = fig.add_gridspec(2, 2, width_ratios=[1.55, 1.0], left=0.05, right=0.98, bottom=0.12,
                                  top=0.93, wspace=0.22, hspace=0.08)
            self.ax = ax = fig.add_subplot(gs[:, 0])
            first = snaps.frame(0)
            draw_disks(ax, first.position, snaps.species, snaps.box, first.piston_x, snaps.sigma)
            self.disks, self.piston = ax.collections[-1], ax.lines[-1]
            ax.set_xlabel(r"$x$ [$\sigma$]")
            ax.set_ylabel(r"$y$ [$\sigma$]")
            ax.set_title(title, fontsize=8, loc="left")
            self.clock = ax.text(0.99, 1.01, "", transform=ax.transAxes, ha="right", va="bottom", fontsize=9)
            self.cmap, self.norm = plt.get_cmap("viridis"), Normalize(0.0, SPEED_MAX)
            if color == "speed":
                fig.colorbar(ScalarMappable(self.norm, self.cmap), ax=ax, shrink=0.6, pad=0.01,
                             label=r"$|v| / v_\mathrm{rms}$")
            t = run.time
            self.logt = common.log_time_axis(t)
            sel = (t > 0) if self.logt else np.ones(len(t), bool)
            self.t = t[sel]
            self.x = run.obs["piston/position"][sel]
            self.T = [run.obs[k][sel] for k in ("left/temperature", "right/temperature")]
            self.ax_x, self.ax_T = fig.add_subplot(gs[0, 1]), fig.add_subplot(gs[1, 1])
            self.ax_T.sharex(self.ax_x)
            self.line_x, = self.ax_x.plot([], [], color="k")
            self.dot_x, = self.ax_x.plot([], [], "o", color="k", ms=3)
            Lx = snaps.box[0]
            self.ax_x.set_ylim(0, Lx)
            self.ax_x.axhline(Lx / 2, color="0.7", lw=0.6, ls=":")
            self.ax_x.set_ylabel(r"$X$ [$\sigma$]")
            self.ax_x.tick_params(labelbottom=False)
            self.lines_T = [self.ax_T.plot([], [], label=lab)[0] for lab in ("$T_1$ (left)", "$T_2$ (right)")]
            pos_T = np.concatenate([T[T > 0] for T in self.T] + [np.ones(0)])
            if len(pos_T):
                lo, hi = float(pos_T.min()), float(pos_T.max())
                self.ax_T.set_yscale("log")
                self.ax_T.set_ylim(lo / 1.5, hi * 1.5)
            self.ax_T.set_ylabel(r"$T$ [$T_0$]")
            self.ax_T.legend(loc="lower left")
            self.ax_T.set_xlabel(r"$t$ [$\sigma\sqrt{m/k_BT_0}$]")
            if len(self.t):
                t_hi = max(float(self.t[-1]), float(snaps.times[-1]))
                if self.logt:
                    self.ax_x.set_xscale("log")
                    self.ax_x.set_xlim(float(self.t[0]), t_hi)
                else:
                    self.ax_x.set_xlim(float(self.t[0]), t_hi if t_hi > self.t[0] else self.t[0] + 1.0)
        self.fig = fig
        self.size = size
        # blitting: the static parts (axes, ticks, labels, box) are drawn once; per frame only the
        # artists that change are drawn over that background (5-10 times faster than a full draw)
        self.dynamic = [self.disks, self.piston, self.clock, self.line_x, self.dot_x, *self.lines_T]
        for a in self.dynamic:
            a.set_animated(True)
        fig.canvas.draw()
        self.background = fig.canvas.copy_from_bbox(fig.bbox)

    def render(self, k: int) -> np.ndarray:
        """The RGB image [h][w][3] (uint8) of frame k."""
        fr = self.snaps.frame(k)
        self.disks.set_offsets(fr.position)
        if self.color == "speed":
            speed = np.hypot(fr.velocity[:, 0], fr.velocity[:, 1])
            vrms = float(np.sqrt(np.mean(speed**2))) if len(speed) else 0.0
            self.disks.set_facecolor(self.cmap(self.norm(speed / vrms if vrms > 0 else speed)))
        Ly = self.snaps.box[1]
        self.piston.set_data([fr.piston_x, fr.piston_x], [0, Ly])
        self.clock.set_text(f"t = {fr.time:.4g}")
        upto = self.t <= fr.time
        self.line_x.set_data(self.t[upto], self.x[upto])
        for line, T in zip(self.lines_T, self.T):
            m = upto & (T > 0)
            line.set_data(self.t[m], T[m])
        if upto.any():
            self.dot_x.set_data([self.t[upto][-1]], [self.x[upto][-1]])
        else:
            self.dot_x.set_data([], [])
        canvas = self.fig.canvas
        canvas.restore_region(self.background)
        for a in self.dynamic:
            a.axes.draw_artist(a)
        img = np.asarray(canvas.buffer_rgba())[:, :, :3]
        if img.shape[:2] != self.size[::-1]:  # pragma: no cover - Agg renders figsize * dpi exactly
            raise RuntimeError(f"movie frame is {img.shape[1]} x {img.shape[0]}, expected {self.size}")
        return np.ascontiguousarray(img)

    def close(self) -> None:
        import matplotlib.pyplot as plt

        plt.close(self.fig)


def make_movie(run_file, out, color: str = "chamber", fps: float = 10.0, width: int = 1120,
               overwrite: bool = False, progress=None) -> tuple[Path, int, tuple[int, int]]:
    """Write the movie of ``run_file`` to ``out`` (.mp4 or .gif).

    Returns (out, frames, (width, height) in pixels). ``progress``: a callable (frames done,
    frames in all), or None. Every check (format, output, snapshots, velocities, encoder) is done
    before the first frame is drawn; the movie goes to a temporary file renamed at the end."""
    out = Path(out)
    fmt = movie_format(out)
    if color not in COLORS:
        raise GranpistonError(f"--color {color}: must be one of {', '.join(COLORS)}")
    check_output(out, overwrite, [run_file])
    size = frame_size(width)
    tmp = partial_path(out)
    with Snapshots(run_file) as snaps:
        if color == "speed" and not snaps.has_velocities:
            raise GranpistonError(f"{run_file}: --color speed needs the disk velocities; record them with "
                                  "[record] snapshot_velocities = true")
        n = snaps.n_frames
        run = snaps.run
        title = f"{Path(run_file).name}: N1 + N2 = {len(snaps.species)}, {run.attrs.get('status', '')}"
        writer = _mp4_writer(tmp, size, fps) if fmt == "mp4" else None
        scene = _Scene(snaps, color, size, title)
        tick = progress or (lambda k, n: None)
        try:
            if fmt == "mp4":
                for k in range(n):
                    writer.send(scene.render(k))
                    tick(k + 1, n)
                writer.close()
            else:
                from PIL import Image

                def images():
                    for k in range(1, n):
                        img = Image.fromarray(scene.render(k))
                        tick(k + 1, n)
                        yield img

                first = Image.fromarray(scene.render(0))
                tick(1, n)
                # GIF delays are in 1/100 s; loop = 0: repeat for ever
                first.save(tmp, format="GIF", save_all=True, append_images=images(),
                           duration=max(20, int(round(1000 / fps))), loop=0, optimize=False)
            os.replace(tmp, out)
        except BaseException:
            if writer is not None:
                try:
                    writer.close()
                except Exception:
                    pass
            tmp.unlink(missing_ok=True)
            raise
        finally:
            scene.close()
    return out, n, size
