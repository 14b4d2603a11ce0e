"""Regenerate the paper's figures: ``make_figures("1".."5" | "all", data_dir, out_dir, ...)``.

Each figure module (piston_cli/figures/figN.py) runs the scenes it needs through
:func:`piston_cli.scene_runs.ensure_run` (reused when ``DATA/<name>-<config_hash>.h5`` is a
completed run, logged either way) and writes ``figN.pdf`` and ``figN.png`` with provenance metadata.
"""

from __future__ import annotations

import importlib
import time
from pathlib import Path
from typing import Callable

FIGURES = ("1", "2", "3", "4", "5")


def make_figures(which: str, data_dir, out_dir, seeds: int = 1, log: Callable[[str], None] = print,
                 overrides=None) -> list[Path]:
    """Make figure ``which`` ("1".."5") or all of them ("all"); returns the files written.

    ``seeds``: realizations for the figures that average over them (fig. 3's fitted Gamma).
    ``overrides``: ``--set`` strings (or a dict) applied to every scene config, for quick previews
    and tests; they change the configuration hashes, so they never reuse the full-size runs.
    """
    which = str(which).strip().lower()
    if which == "all":
        todo = FIGURES
    elif which in FIGURES:
        todo = (which,)
    else:
        raise ValueError(f"figure {which!r}: must be one of {', '.join(FIGURES)} or 'all'")
    data_dir, out_dir = Path(data_dir), Path(out_dir)
    data_dir.mkdir(parents=True, exist_ok=True)
    out_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for n in todo:
        mod = importlib.import_module(f"piston_cli.figures.fig{n}")
        t = time.monotonic()
        files = mod.make(data_dir, out_dir, seeds=seeds, log=log, overrides=overrides)
        log(f"fig{n}: {', '.join(str(p) for p in files)} ({time.monotonic() - t:.1f} s)")
        written.extend(files)
    return written
