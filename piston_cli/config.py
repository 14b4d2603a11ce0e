"""Run configuration: schema, defaults, validation and ``--set`` overrides.

A run configuration is a TOML file (see docs/configuration.md for every key). Loading it gives a
frozen :class:`RunConfig`; every check names the key, the bad value and the allowed range, and
raises :class:`~piston_cli.errors.ConfigError`, which the CLI prints as one line.

Units: k_B = 1; lengths in sigma, masses in m, temperatures in k_B T / (k_B), time in
sigma * sqrt(m / (k_B T)) for the unit temperature of the config.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from piston_cli.errors import ConfigError
from piston_cli.hard_disks import ETA_CLOSE_PACKING  # noqa: F401 (re-exported)

# Densest area fraction at which the initial placement is guaranteed (issue: engine, up to 0.75);
# hexagonal close packing is pi / (2 sqrt 3) = 0.9069.
MAX_INITIAL_AREA_FRACTION = 0.75

MODELS = ("md", "ode", "langevin")
CLOSURES = ("ideal", "enskog")
#: md.engine: the fast jitted engine (md/kernel.py) or the plain reference one (md/reference.py)
MD_ENGINES = ("fast", "reference")
ODE_METHODS = ("DOP853", "RK45", "Radau", "BDF", "LSODA")


@dataclass(frozen=True)
class RecordConfig:
    """What is recorded and when. Sample times: t = 0, k*dt, and t_min * 10**(j/per_decade)."""

    dt: float | None = None  # linear sampling interval (time units)
    per_decade: int | None = None  # log-spaced samples per decade of time
    t_min: float = 1.0  # first log-spaced sample time
    snapshots: tuple[float, ...] = ()  # times of particle snapshots (MD only)
    snapshot_velocities: bool = False  # also store velocities in snapshots
    snapshots_per_decade: int | None = None  # MD: log-spaced snapshots from t_min (and t = 0, t_end)
    # MD: bins along x in each chamber for the hydrodynamic profiles at the sample times
    # (md/profiles.py); 0: off
    profiles: int = 0


@dataclass(frozen=True)
class OdeConfig:
    """Options of the macroscopic model (paper eqs. 1-3 or the enskog closure)."""

    closure: str = "ideal"
    method: str = "DOP853"
    rtol: float = 1e-10
    atol: float = 1e-12  # absolute tolerance, relative to the initial scale of each variable
    # the piston's friction and kinetic temperature with its heat exchange (docs/theory.md 8)
    piston_friction: bool = False


@dataclass(frozen=True)
class LangevinConfig:
    """Options of the stochastic model (docs/theory.md 9)."""

    step: float = 0.05  # step = step * (the fastest current rate)^-1
    closure: str = "ideal"  # equation of state and Haff rate, as ode.closure
    # factor on the kinetic friction gamma_i (T7.5) and so on the noise 2 gamma_i T_i: the
    # kinetic value (1) is the short-time one; docs/accuracy.md shows the MD's is weaker
    friction_scale: float = 1.0


@dataclass(frozen=True)
class MdConfig:
    """Options of the event-driven engine."""

    tc: float = 1e-4  # TC model time (Luding & McNamara 1998); 0 disables it
    sync_events: int | None = None  # events between deterministic sync points; None: auto
    # (max(2**20, 16 N), see piston_cli.md.engine.sync_interval)
    stall_events: int = 2_000_000  # window of the stall test (time not advancing, or rate explosion)
    engine: str = "fast"  # "reference": the plain O(N^2) engine that checks the fast one


@dataclass(frozen=True)
class StopConfig:
    """Extra stop conditions, honoured by both models; each is off when None."""

    wall_distance: float | None = None  # stop when X or Lx - X falls below this length
    temperature_ratio: float | None = None  # stop when min(T1,T2)/max(T1,T2) falls below this
    max_events: int | None = None  # MD only: stop after this many events


@dataclass(frozen=True)
class RunConfig:
    """A fully resolved and validated run configuration (k_B = 1)."""

    N1: int
    N2: int
    alpha: float
    M: float  # math.inf for a fixed wall
    Lx: float
    Ly: float
    T1: float
    T2: float
    t_end: float
    model: str = "md"
    t_start: float = 0.0  # ODE only: initial time (an ODE started from an MD state at t_start)
    sigma: float = 1.0
    m: float = 1.0
    x0: float = math.nan  # resolved to Lx / 2 when omitted
    v0: float = 0.0
    P2: float | None = None
    seed: int = 0
    # normal restitution of disk-piston collisions on the (left, right) face; (1, 1): the paper
    alpha_p: tuple[float, float] = (1.0, 1.0)
    record: RecordConfig = field(default_factory=RecordConfig)
    ode: OdeConfig = field(default_factory=OdeConfig)
    langevin: LangevinConfig = field(default_factory=LangevinConfig)
    md: MdConfig = field(default_factory=MdConfig)
    stop: StopConfig = field(default_factory=StopConfig)

    @property
    def F2(self) -> float | None:
        """Constant force on the piston's right face, P2 * Ly (None without a reservoir)."""
        return None if self.P2 is None else self.P2 * self.Ly

    @property
    def piston_elastic(self) -> bool:
        """Both faces of the piston elastic (alpha_p = 1, the paper's piston)."""
        return self.alpha_p == (1.0, 1.0)

    @property
    def fixed_piston(self) -> bool:
        return math.isinf(self.M)

    def replace(self, **changes: Any) -> "RunConfig":
        return dataclasses.replace(self, **changes)


# --------------------------------------------------------------------------------------------
# Schema: key -> (kind, required, default). Kinds drive type checks; ranges are checked after.
_TOP = {
    "model": ("str", False, "md"),
    "N1": ("int", True, None),
    "N2": ("int", True, None),
    "alpha": ("float", True, None),
    "M": ("mass", True, None),
    "Lx": ("float", True, None),
    "Ly": ("float", True, None),
    "T1": ("float", True, None),
    "T2": ("float", True, None),
    "sigma": ("float", False, 1.0),
    "m": ("float", False, 1.0),
    "x0": ("float", False, None),
    "v0": ("float", False, 0.0),
    "P2": ("float", False, None),
    "t_end": ("float", True, None),
    "t_start": ("float", False, 0.0),
    "seed": ("int", False, 0),
    "alpha_p": ("faces", False, (1.0, 1.0)),
}
_TABLES = {
    "record": {
        "dt": ("float", False, None),
        "per_decade": ("int", False, None),
        "t_min": ("float", False, 1.0),
        "snapshots": ("floatlist", False, ()),
        "snapshot_velocities": ("bool", False, False),
        "snapshots_per_decade": ("int", False, None),
        "profiles": ("int", False, 0),
    },
    "ode": {
        "closure": ("str", False, "ideal"),
        "method": ("str", False, "DOP853"),
        "rtol": ("float", False, 1e-10),
        "atol": ("float", False, 1e-12),
        "piston_friction": ("bool", False, False),
    },
    "langevin": {
        "step": ("float", False, 0.05),
        "closure": ("str", False, "ideal"),
        "friction_scale": ("float", False, 1.0),
    },
    "md": {
        "tc": ("float", False, 1e-4),
        "sync_events": ("int", False, None),
        "stall_events": ("int", False, 2_000_000),
        "engine": ("str", False, "fast"),
    },
    "stop": {
        "wall_distance": ("float", False, None),
        "temperature_ratio": ("float", False, None),
        "max_events": ("int", False, None),
    },
}
#: bins per chamber that record.profiles allows (0 turns the profiles off)
PROFILE_BINS = (2, 1000)
# Defaults for "per_decade" when neither dt nor per_decade is given.
DEFAULT_PER_DECADE = 50


def _suggest(key: str, choices) -> str:
    close = difflib.get_close_matches(key, list(choices), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _fmt(value: Any) -> str:
    return repr(value) if isinstance(value, str) else str(value)


def _coerce(name: str, kind: str, value: Any) -> Any:
    """Type-check one value; ints are accepted where floats are expected, bools never."""
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                raise ConfigError(f"{name} = {_fmt(value)}: must be an integer (write {int(value)})")
            raise ConfigError(f"{name} = {_fmt(value)}: must be an integer")
        return value
    if kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{name} = {_fmt(value)}: must be a number")
        value = float(value)
        if math.isnan(value):
            raise ConfigError(f"{name} = nan: must be a number")
        return value
    if kind == "mass":
        if isinstance(value, str):
            if value.strip().lower() in ("inf", "infinity"):
                return math.inf
            raise ConfigError(f"M = {_fmt(value)}: must be a positive number or \"inf\" (fixed wall)")
        return _coerce(name, "float", value)
    if kind == "str":
        if not isinstance(value, str):
            raise ConfigError(f"{name} = {_fmt(value)}: must be a string")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{name} = {_fmt(value)}: must be true or false")
        return value
    if kind == "faces":
        # one value for both faces of the piston, or [left, right]
        if isinstance(value, (list, tuple)):
            if len(value) != 2:
                raise ConfigError(f"{name} = {_fmt(list(value))}: one number, or two [left face, right face]")
            return tuple(_coerce(f"{name}[{i}]", "float", v) for i, v in enumerate(value))
        v = _coerce(name, "float", value)
        return (v, v)
    if kind == "floatlist":
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{name} = {_fmt(value)}: must be a list of times, e.g. [0, 1e6]")
        return tuple(_coerce(f"{name}[{i}]", "float", v) for i, v in enumerate(value))
    raise AssertionError(kind)


def _positive(name: str, value: float, allow_inf: bool = False) -> None:
    if not value > 0 or (math.isinf(value) and not allow_inf):
        if allow_inf:
            raise ConfigError(f"{name} = {_fmt(value)}: must be positive (or \"inf\"), allowed range (0, inf]")
        raise ConfigError(f"{name} = {_fmt(value)}: must be positive and finite, allowed range (0, inf)")


def _require_range(name: str, value: float, lo: float, hi: float, lo_open=True, hi_open=False):
    ok_lo = value > lo if lo_open else value >= lo
    ok_hi = value < hi if hi_open else value <= hi
    if not (ok_lo and ok_hi):
        rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
        raise ConfigError(f"{name} = {_fmt(value)}: outside the allowed range {rng}")


def _read_section(prefix: str, data: Mapping[str, Any], schema) -> dict[str, Any]:
    out = {}
    for key in data:
        if key not in schema:
            where = f"{prefix}.{key}" if prefix else key
            raise ConfigError(f"unknown key '{where}'{_suggest(key, schema)}")
    for key, (kind, required, default) in schema.items():
        name = f"{prefix}.{key}" if prefix else key
        if key in data:
            out[key] = _coerce(name, kind, data[key])
        elif required:
            raise ConfigError(f"missing required key '{name}'")
        else:
            out[key] = default
    return out


def area_fraction(N: int, length: float, Ly: float, sigma: float) -> float:
    """Nominal area fraction eta = N pi sigma^2 / (4 length Ly) of a chamber (docs/theory.md P1)."""
    if length <= 0:
        return math.inf if N > 0 else 0.0
    return N * math.pi * sigma**2 / 4.0 / (length * Ly)


def from_dict(data: Mapping[str, Any]) -> RunConfig:
    """Validate a parsed TOML document and return the resolved configuration."""
    data = dict(data)
    tables = {}
    for tname in _TABLES:
        raw = data.pop(tname, {})
        if not isinstance(raw, dict):
            raise ConfigError(f"{tname} = {_fmt(raw)}: must be a table [{tname}]")
        tables[tname] = _read_section(tname, raw, _TABLES[tname])
    for key, value in data.items():
        if isinstance(value, dict) and key not in _TOP:
            raise ConfigError(f"unknown table [{key}]{_suggest(key, list(_TABLES))}")
    top = _read_section("", data, {**_TOP})

    # ---- ranges of the top level
    if top["model"] not in MODELS:
        raise ConfigError(f"model = {_fmt(top['model'])}: must be one of {', '.join(map(repr, MODELS))}")
    for key in ("N1", "N2"):
        if top[key] < 0:
            raise ConfigError(f"{key} = {top[key]}: must be a non-negative integer, allowed range [0, inf)")
    if top["model"] == "md" and top["N1"] + top["N2"] == 0:
        raise ConfigError("N1 = N2 = 0: the MD needs at least one disk, allowed range N1 + N2 >= 1 "
                          "(model = \"ode\" runs an empty box)")
    _require_range("alpha", top["alpha"], 0.0, 1.0, lo_open=True, hi_open=False)
    # alpha_p = 0 is left out: a disk would then move with the piston, and under the reservoir's
    # force the piston accelerates into it again at once (collisions without end at one time)
    for i, a in enumerate(top["alpha_p"]):
        name = "alpha_p" if top["alpha_p"][0] == top["alpha_p"][1] else f"alpha_p[{i}]"
        _require_range(name, a, 0.0, 1.0, lo_open=True, hi_open=False)
    _positive("M", top["M"], allow_inf=True)
    for key in ("Lx", "Ly", "T1", "T2", "sigma", "m", "t_end"):
        _positive(key, top[key])
    Lx, Ly, sigma = top["Lx"], top["Ly"], top["sigma"]
    if top["x0"] is None:
        top["x0"] = Lx / 2.0
    x0 = top["x0"]
    if not 0.0 < x0 < Lx:
        raise ConfigError(f"x0 = {_fmt(x0)}: piston outside the box, allowed range (0, Lx) = (0, {Lx:g})")
    if not math.isfinite(top["v0"]):
        raise ConfigError(f"v0 = {_fmt(top['v0'])}: must be finite")
    if not 0.0 <= top["t_start"] < top["t_end"]:
        raise ConfigError(f"t_start = {top['t_start']:g}: allowed range [0, t_end) = [0, {top['t_end']:g})")
    if top["t_start"] > 0.0 and top["model"] != "ode":
        raise ConfigError(f"t_start = {top['t_start']:g}: only the ODE model can start later than t = 0 (MD starts from a fresh gas)")
    if top["seed"] < 0:
        raise ConfigError(f"seed = {top['seed']}: must be a non-negative integer, allowed range [0, inf)")
    if top["P2"] is not None:
        _positive("P2", top["P2"])
        if top["N2"] > 0:
            raise ConfigError(f"P2 = {top['P2']:g} with N2 = {top['N2']}: the reservoir replaces the right gas, set N2 = 0")
        if math.isinf(top["M"]):
            raise ConfigError("P2 with M = \"inf\": a fixed piston cannot feel the reservoir; give a finite M")
    if top["model"] == "langevin" and math.isinf(top["M"]):
        raise ConfigError('M = "inf" with model = "langevin": the stochastic model moves the piston; give a finite M, allowed range (0, inf)')
    if math.isinf(top["M"]) and top["v0"] != 0.0:
        raise ConfigError(f"v0 = {top['v0']:g} with M = \"inf\": a fixed wall cannot move, set v0 = 0")
    # Packing: every chamber with disks must hold them at a sane area fraction.
    if top["model"] == "md" or True:  # the ODE closure leaves its range near close packing too
        for key, N, length in (("N1", top["N1"], x0), ("N2", top["N2"], Lx - x0)):
            if N == 0:
                continue
            if length <= sigma or Ly <= sigma:
                raise ConfigError(
                    f"{key} = {N}: the chamber ({length:g} x {Ly:g}) is narrower than one disk diameter sigma = {sigma:g}"
                )
            eta = area_fraction(N, length, Ly, sigma)
            if eta > MAX_INITIAL_AREA_FRACTION:
                nmax = int(MAX_INITIAL_AREA_FRACTION * length * Ly / (math.pi * sigma**2 / 4))
                raise ConfigError(
                    f"{key} = {N}: area fraction {eta:.3f} exceeds {MAX_INITIAL_AREA_FRACTION} "
                    f"(at most {nmax} disks fit in that chamber)"
                )

    # ---- record
    rec = tables["record"]
    if rec["dt"] is not None:
        _positive("record.dt", rec["dt"])
    if rec["per_decade"] is not None and not 1 <= rec["per_decade"] <= 10_000:
        raise ConfigError(f"record.per_decade = {rec['per_decade']}: allowed range [1, 10000]")
    if rec["dt"] is None and rec["per_decade"] is None:
        rec["per_decade"] = DEFAULT_PER_DECADE
    _positive("record.t_min", rec["t_min"])
    if rec["per_decade"] is not None and rec["t_min"] >= top["t_end"]:
        raise ConfigError(f"record.t_min = {rec['t_min']:g} (the first logarithmic sample time): must be below "
                          f"t_end = {top['t_end']:g}, allowed range (0, t_end); set record.t_min or record.dt")
    if rec["dt"] is not None and top["t_end"] / rec["dt"] > 1e8:
        raise ConfigError(f"record.dt = {rec['dt']:g}: more than 1e8 samples up to t_end = {top['t_end']:g}; use per_decade")
    for i, t in enumerate(rec["snapshots"]):
        if not 0.0 <= t <= top["t_end"]:
            raise ConfigError(f"record.snapshots[{i}] = {t:g}: outside the allowed range [0, t_end] = [0, {top['t_end']:g}]")
    rec["snapshots"] = tuple(sorted(set(rec["snapshots"])))
    spd = rec["snapshots_per_decade"]
    if spd is not None:
        if not 1 <= spd <= 1000:
            raise ConfigError(f"record.snapshots_per_decade = {spd}: allowed range [1, 1000]")
        if rec["t_min"] >= top["t_end"]:
            raise ConfigError(f"record.t_min = {rec['t_min']:g} (the first logarithmic snapshot time): must be "
                              f"below t_end = {top['t_end']:g}, allowed range (0, t_end)")
    if rec["profiles"] != 0 and not PROFILE_BINS[0] <= rec["profiles"] <= PROFILE_BINS[1]:
        raise ConfigError(f"record.profiles = {rec['profiles']}: allowed range 0 (off) or "
                          f"[{PROFILE_BINS[0]}, {PROFILE_BINS[1]}] bins per chamber")

    # ---- ode
    ode = tables["ode"]
    if ode["closure"] not in CLOSURES:
        raise ConfigError(f"ode.closure = {_fmt(ode['closure'])}: must be one of {', '.join(map(repr, CLOSURES))}")
    if ode["method"] not in ODE_METHODS:
        raise ConfigError(f"ode.method = {_fmt(ode['method'])}: must be one of {', '.join(ODE_METHODS)}")
    _require_range("ode.rtol", ode["rtol"], 1e-14, 0.1, lo_open=False)
    _require_range("ode.atol", ode["atol"], 0.0, 1.0, lo_open=True)

    # ---- langevin
    lg = tables["langevin"]
    _require_range("langevin.step", lg["step"], 0.0, 0.5, lo_open=True)
    _require_range("langevin.friction_scale", lg["friction_scale"], 0.0, 100.0, lo_open=False)
    if lg["closure"] not in CLOSURES:
        raise ConfigError(f"langevin.closure = {_fmt(lg['closure'])}: must be one of {', '.join(map(repr, CLOSURES))}")

    # ---- md
    md = tables["md"]
    if not 0.0 <= md["tc"] < top["t_end"]:
        raise ConfigError(f"md.tc = {md['tc']:g}: allowed range [0, t_end)")
    if md["sync_events"] is not None and not 1000 <= md["sync_events"] <= 1 << 40:
        raise ConfigError(f"md.sync_events = {md['sync_events']}: allowed range [1000, 2**40]")
    if md["stall_events"] < 1000:
        raise ConfigError(f"md.stall_events = {md['stall_events']}: allowed range [1000, inf)")
    if md["engine"] not in MD_ENGINES:
        raise ConfigError(f"md.engine = {_fmt(md['engine'])}: must be one of {', '.join(map(repr, MD_ENGINES))}")

    # ---- stop
    st = tables["stop"]
    if st["wall_distance"] is not None:
        _require_range("stop.wall_distance", st["wall_distance"], 0.0, Lx / 2, lo_open=True, hi_open=True)
    if st["temperature_ratio"] is not None:
        _require_range("stop.temperature_ratio", st["temperature_ratio"], 0.0, 1.0, lo_open=True, hi_open=True)
    if st["max_events"] is not None and st["max_events"] < 1:
        raise ConfigError(f"stop.max_events = {st['max_events']}: allowed range [1, inf)")

    return RunConfig(
        **top,
        record=RecordConfig(**rec),
        ode=OdeConfig(**ode),
        langevin=LangevinConfig(**lg),
        md=MdConfig(**md),
        stop=StopConfig(**st),
    )


def parse_toml_text(text: str, source: str = "<config>") -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: malformed TOML: {exc}") from None


def parse_override(item: str) -> tuple[list[str], Any]:
    """Parse one ``--set KEY=VALUE``: a dotted key and a TOML literal (bare words are strings)."""
    if "=" not in item:
        raise ConfigError(f"--set {item!r}: expected KEY=VALUE, e.g. --set alpha=0.95")
    key, raw = item.split("=", 1)
    key = key.strip()
    parts = key.split(".")
    if not key or any(not p for p in parts) or len(parts) > 2:
        raise ConfigError(f"--set {item!r}: KEY must be 'name' or 'table.name'")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()  # a bare word such as ode.closure=enskog (the shell ate the quotes)
    return parts, value


def apply_overrides(data: dict[str, Any], overrides: list[str] | tuple[str, ...]) -> dict[str, Any]:
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in data.items()}
    for item in overrides:
        parts, value = parse_override(item)
        if len(parts) == 1:
            if parts[0] in _TABLES:
                raise ConfigError(f"--set {item!r}: '{parts[0]}' is a table; set one of its keys, e.g. {parts[0]}.KEY=VALUE")
            data[parts[0]] = value
        else:
            table, key = parts
            if table not in _TABLES:
                raise ConfigError(f"--set {item!r}: unknown table [{table}]{_suggest(table, list(_TABLES))}")
            data.setdefault(table, {})[key] = value
    return data


def load_config(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> RunConfig:
    """Read, override and validate a run configuration file (or packaged scene, by name)."""
    from piston_cli.scenes import resolve

    path = resolve(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such configuration file") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a directory, not a configuration file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read configuration file ({exc})") from None
    data = parse_toml_text(text, str(path))
    return from_dict(apply_overrides(data, overrides))


# --------------------------------------------------------------------------------------------
# Serialisation: the resolved configuration as canonical TOML text (stored in every output).
def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isinf(value):
            return '"inf"' if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(type(value))


def to_dict(cfg: RunConfig) -> dict[str, Any]:
    """The resolved configuration as a plain dict (None values left out, as TOML has no null)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        if dataclasses.is_dataclass(value):
            out[f.name] = {k: v for k, v in dataclasses.asdict(value).items() if v is not None}
            if f.name == "md" and value.engine == "fast":
                # the default engine is left out: a fast run's text (its hash, its checkpoints)
                # is what it was before md.engine existed
                del out[f.name]["engine"]
        elif f.name == "alpha_p":
            # the elastic piston is left out (a run's text and hash are what they were before
            # alpha_p existed); equal faces are one number
            if value != (1.0, 1.0):
                out[f.name] = value[0] if value[0] == value[1] else list(value)
        elif value is not None:
            out[f.name] = value
    # Keys added with the langevin model are left out at their defaults, so that the text (and
    # the hash naming the run) of every configuration without them stays what it was.
    if not cfg.ode.piston_friction:
        out["ode"].pop("piston_friction", None)
    if not cfg.record.profiles:
        out["record"].pop("profiles", None)
    if cfg.model != "langevin" and cfg.langevin == LangevinConfig():
        out.pop("langevin", None)
    return out


def to_toml(cfg: RunConfig) -> str:
    """Canonical TOML text of the resolved configuration; ``from_dict(tomllib.loads(...))``
    gives back an equal RunConfig."""
    d = to_dict(cfg)
    lines = [f"{k} = {_toml_value(v)}" for k, v in d.items() if not isinstance(v, dict)]
    for k, v in d.items():
        if isinstance(v, dict):
            lines.append("")
            lines.append(f"[{k}]")
            lines.extend(f"{kk} = {_toml_value(vv)}" for kk, vv in v.items())
    return "\n".join(lines) + "\n"


def config_hash(cfg: RunConfig) -> str:
    """Short content hash of the resolved configuration (names runs in data directories)."""
    return toml_hash(to_toml(cfg))


def toml_hash(text: str) -> str:
    """:func:`config_hash` of a configuration from its :func:`to_toml` text, when that is at hand."""
    return hashlib.sha256(text.encode()).hexdigest()[:16]
