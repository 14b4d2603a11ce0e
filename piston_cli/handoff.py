"""Start the macroscopic model from the state of a recorded run (paper fig. 3 right, fig. 5).

The ODE started from a single thermal kick at t = 0 misses the MD's initial random phase; the fair
comparison (docs/theory.md section 3, "Starting from an MD state") takes x, v, T1, T2 of the MD run
at a later time t* as initial data and starts the ODE there (``t_start = t*``; the model is
autonomous, so only the clock is shifted and both runs share one time axis).
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np

from piston_cli.config import RunConfig
from piston_cli.errors import ConfigError

# Keys that define the scene: CONFIG and the source run must agree on them.
SCENE_KEYS = ("N1", "N2", "alpha", "M", "Lx", "Ly", "sigma", "m", "P2")


def state_at(run, at: float) -> tuple[float, dict[str, float]]:
    """The recorded sample at or just before time ``at``: (time, {x, v, T1, T2})."""
    t = np.asarray(run.time)
    if not (t[0] <= at <= t[-1]):
        raise ConfigError(f"--at {at:g}: outside the recorded times [{t[0]:g}, {t[-1]:g}] of {run.path}")
    i = int(np.searchsorted(t, at, side="right") - 1)
    o = run.obs
    return float(t[i]), dict(
        x=float(o["piston/position"][i]),
        v=float(o["piston/velocity"][i]),
        T1=float(o["left/temperature"][i]),
        T2=float(o["right/temperature"][i]),
    )


def ode_from_run(cfg: RunConfig, run_path: str | Path, at: float) -> tuple[RunConfig, dict]:
    """``cfg`` turned into an ODE run that starts from ``run_path``'s state at time ``at``.

    Returns the new configuration and the provenance attributes for the output file."""
    from piston_cli.io.h5md import read_run

    run = read_run(run_path)
    src = tomllib.loads(run.config_toml)
    for key in SCENE_KEYS:
        a = getattr(cfg, key)
        b = src.get(key)
        if b == "inf":
            b = math.inf
        if not (a == b or (a is None and b is None)):
            raise ConfigError(f"--from {run_path}: {key} = {b} there but {a} in CONFIG; give the same scene")
    t_star, s = state_at(run, at)
    if t_star >= cfg.t_end:
        raise ConfigError(f"--at {at:g}: must be before t_end = {cfg.t_end:g}")
    changes = dict(model="ode", x0=s["x"], v0=0.0 if cfg.fixed_piston else s["v"], t_start=t_star)
    # An empty chamber has no temperature (0 in the file); any positive value is equivalent.
    changes["T1"] = s["T1"] if cfg.N1 > 0 else 1.0
    changes["T2"] = s["T2"] if cfg.N2 > 0 else 1.0
    for key in ("T1", "T2"):
        if not changes[key] > 0:
            raise ConfigError(f"--at {at:g}: {key} = {changes[key]:g} in {run_path} at t = {t_star:g}; pick an earlier time")
    from piston_cli.config import from_dict, to_dict

    d = to_dict(cfg)
    d.update(changes)
    new = from_dict(d)
    return new, {"from_run": str(run_path), "from_time": t_star}
