"""The data directory of the figures: every run a figure needs, named by its configuration hash.

A *scene* is a packaged configuration file (:mod:`piston_cli.scenes`) plus ``--set`` overrides
(e.g. the seed); the run of a resolved configuration ``cfg`` lives in
``DATA/<name>-<config_hash(cfg)>.h5``.
:func:`ensure_run` reuses that file when it exists and is marked completed, resumes it when it was
interrupted with a checkpoint, and otherwise (absent, failed, running when killed) runs it; each
decision is reported through the ``log`` callable ("reuse ...", "run ...", "rerun ...",
"resume ..."), so nothing is ever recomputed silently. A changed configuration has a new hash, so
it is a new file: old runs are never overwritten by a different configuration.

Test and preview runs pass ``overrides`` (``{"t_end": 1e4, "N1": 20}`` or ``["t_end=1e4"]``),
applied after the scene's own ones to every scene; snapshot times beyond a shortened ``t_end`` are
rescaled onto the new horizon so that fig. 1 keeps three panels.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Callable, Iterable, Mapping

from piston_cli import scenes as packaged
from piston_cli.config import (RunConfig, apply_overrides, config_hash, from_dict,
                               parse_toml_text)


# name -> (config file, scene overrides). Seeds of MD scenes are set by the figure modules.
SCENES: dict[str, tuple[str, tuple[str, ...]]] = {
    # fig. 1 / fig. 2 (left): seed 67 is the first of seeds 1-100 whose piston has collapsed to
    # the left by t = 1e7 (x(1e7) = 2.65 sigma), as in the realization shown in the paper.
    "fig1": ("fig1.toml", ("seed=67",)),
    "fig2b": ("fig2b.toml", ()),
    # fig. 3: the fig. 1 parameters without snapshots (the fit needs only the trajectory)
    "fig3": ("fig1.toml", ("record.snapshots=[]",)),
    "fig4a": ("fig4a.toml", ()),
    "fig4a_mismatch": ("fig4a_mismatch.toml", ()),
    "fig4b_gas": ("fig4b_gas.toml", ()),
    "fig4b_p2": ("fig4b_p2.toml", ()),
    "fig5": ("fig5.toml", ()),
    "fig5_ode_ideal": ("fig5.toml", ("model=\"ode\"", "ode.closure=\"ideal\"", "record.per_decade=200")),
    "fig5_ode_enskog": ("fig5.toml", ("model=\"ode\"", "ode.closure=\"enskog\"", "record.per_decade=200")),
}

Log = Callable[[str], None]


def _as_list(overrides) -> list[str]:
    if not overrides:
        return []
    if isinstance(overrides, Mapping):
        out = []
        for k, v in overrides.items():
            if isinstance(v, str) and not v.startswith(("[", '"')):
                v = f'"{v}"'
            elif isinstance(v, bool):
                v = "true" if v else "false"
            out.append(f"{k}={v}")
        return out
    return [str(o) for o in overrides]


def scene_config(name: str, extra: Iterable[str] = (), overrides=None) -> RunConfig:
    """Resolved configuration of a scene: config file, scene overrides, ``extra``, ``overrides``."""
    fname, own = SCENES[name]
    path = packaged.path(Path(fname).stem)  # package data: found from any directory, installed or not
    data = parse_toml_text(path.read_text(encoding="utf-8"), str(path))
    data = apply_overrides(data, list(own) + list(extra) + _as_list(overrides))
    rec = data.get("record", {})
    snaps = rec.get("snapshots")
    t_end = float(data["t_end"])
    if snaps and max(snaps) > t_end:  # a shortened horizon (tests): rescale the snapshot times
        top = max(snaps)
        rec["snapshots"] = [float(s) * t_end / top for s in snaps]
    return from_dict(data)


def run_path(cfg: RunConfig, data_dir: str | Path, name: str) -> Path:
    return Path(data_dir) / f"{name}-{config_hash(cfg)}.h5"


def _status(path: Path) -> str:
    from piston_cli.errors import OutputError
    from piston_cli.io.h5md import read_header

    try:
        return read_header(path).status
    except OutputError:
        return "unreadable"


def ensure_run(cfg: RunConfig, data_dir: str | Path, name: str, log: Log = print) -> Path:
    """``DATA/<name>-<hash>.h5`` for ``cfg``: reused if completed, else (re)run; logged either way."""
    from piston_cli.runner import checkpoint_path, run

    data_dir = Path(data_dir)
    data_dir.mkdir(parents=True, exist_ok=True)
    out = run_path(cfg, data_dir, name)
    resume = False
    if out.exists():
        status = _status(out)
        if status == "completed":
            log(f"reuse {out} (completed)")
            return out
        if status == "interrupted" and checkpoint_path(out).exists() and cfg.model == "md":
            resume = True
            log(f"resume {out} (status {status})")
        else:
            log(f"rerun {out} (status {status or 'unknown'}: not a completed run)")
    else:
        log(f"run {name} ({cfg.model}) -> {out}")
    t = time.monotonic()
    summary = run(cfg, out, overwrite=out.exists() and not resume, resume=resume, quiet=True)
    log(f"  done in {time.monotonic() - t:.1f} s: {summary.stop_reason} at t = {summary.t_final:.6g}")
    return out


def ensure_scene(name: str, data_dir: str | Path, log: Log = print, extra: Iterable[str] = (),
                 overrides=None, tag: str | None = None) -> tuple[Path, RunConfig]:
    """Resolve scene ``name`` (plus ``extra`` and ``overrides``) and ensure its run exists."""
    cfg = scene_config(name, extra, overrides)
    return ensure_run(cfg, data_dir, tag or name, log), cfg
