"""Planning a sweep: the --vary values and the K seeds expanded into one :class:`RunSpec` per run,
each named by the config hash of its resolved configuration (see the package docstring)."""

from __future__ import annotations

import itertools
import shlex
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from piston_cli.config import apply_overrides, from_dict, parse_override, parse_toml_text, to_toml, toml_hash
from piston_cli.errors import ConfigError


@dataclass(frozen=True)
class RunSpec:
    """One planned run."""

    point: dict[str, Any]  # varied key -> value (parsed TOML literal)
    point_raw: dict[str, str]  # varied key -> the literal as given on the command line
    realization: int
    seed: int
    hash: str
    file: str  # file name inside DIR
    config_toml: str  # the resolved configuration (seed included)
    model: str = "md"  # its model (kept here: parsing the TOML again costs ~2 ms a run)
    #: the parsed configuration (to_toml(config) == config_toml), handed to the worker with it
    config: Any = field(default=None, repr=False, compare=False)


@dataclass
class SweepPlan:
    config_path: str
    overrides: tuple[str, ...]
    vary: dict[str, list[str]]  # key -> raw literals, in the order given
    seeds: int
    base_seed: int
    runs: list[RunSpec] = field(default_factory=list)

    @property
    def keys(self) -> list[str]:
        return list(self.vary)

    @property
    def models(self) -> tuple[str, ...]:
        """The models its runs use (``--vary model=...`` may mix them), for the workers' warm-up."""
        return tuple(sorted({s.model for s in self.runs}))


def parse_vary(items: Iterable[str]) -> dict[str, list[str]]:
    """``["M=10,100", "alpha=0.9,0.95"]`` -> ``{"M": ["10", "100"], "alpha": ["0.9", "0.95"]}``.

    Values are TOML literals separated by commas at the top level (a comma inside brackets or
    quotes does not split), e.g. ``record.snapshots=[0,10],[0,100]`` or ``ode.closure="ideal","enskog"``.
    """
    out: dict[str, list[str]] = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--vary {item!r}: expected KEY=V1,V2,..., e.g. --vary M=10,100,1000")
        key, raw = item.split("=", 1)
        key = key.strip()
        if not key:
            raise ConfigError(f"--vary {item!r}: empty key")
        if key in out:
            raise ConfigError(f"--vary {key}: given twice; list all its values in one --vary")
        if key == "seed":
            raise ConfigError("--vary seed=...: seeds are derived from the base seed; use --seeds K (and --set seed=S)")
        values = _split_top_level(raw)
        if not values or any(not v.strip() for v in values):
            raise ConfigError(f"--vary {item!r}: empty value in the list")
        values = [v.strip() for v in values]
        parsed = [parse_override(f"{key}={v}")[1] for v in values]
        for i, a in enumerate(parsed):
            for b in parsed[:i]:
                if type(a) is type(b) and a == b:
                    raise ConfigError(f"--vary {key}: value {values[i]} is listed twice")
        out[key] = values
    return out


def _split_top_level(raw: str) -> list[str]:
    parts, depth, quote, cur = [], 0, None, []
    for ch in raw:
        if quote:
            cur.append(ch)
            if ch == quote:
                quote = None
        elif ch in "\"'":
            quote = ch
            cur.append(ch)
        elif ch in "[{":
            depth += 1
            cur.append(ch)
        elif ch in "]}":
            depth -= 1
            cur.append(ch)
        elif ch == "," and depth == 0:
            parts.append("".join(cur))
            cur = []
        else:
            cur.append(ch)
    parts.append("".join(cur))
    return parts


def derive_seeds(base_seed: int, k: int) -> list[int]:
    """The K realization seeds: ``SeedSequence(base_seed).spawn(k)``, one 63-bit integer each."""
    children = np.random.SeedSequence(base_seed).spawn(k)
    return [int(c.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1)) for c in children]


def plan_sweep(config_path: str | Path, vary: Sequence[str] | Mapping[str, list[str]], seeds: int,
               overrides: Sequence[str] = ()) -> SweepPlan:
    """Resolve every run of the sweep; any invalid parameter point is rejected here, before a
    single run starts, with the point named in the message."""
    if seeds < 1:
        raise ConfigError(f"--seeds {seeds}: must be at least 1")
    from piston_cli import scenes

    path = scenes.resolve(config_path)  # a file, or a packaged scene by name
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such configuration file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read configuration file ({exc})") from None
    data = parse_toml_text(text, str(path))
    base_data = apply_overrides(data, list(overrides))
    base = from_dict(base_data)  # the base itself must be valid
    vary_d = dict(vary) if isinstance(vary, Mapping) else parse_vary(vary)
    seed_list = derive_seeds(base.seed, seeds)
    plan = SweepPlan(str(path.resolve()), tuple(overrides), vary_d, seeds, base.seed)
    keys = list(vary_d)
    seen: dict[str, str] = {}
    for combo in itertools.product(*(vary_d[k] for k in keys)):
        sets = [f"{k}={v}" for k, v in zip(keys, combo)]
        label = ", ".join(sets) if sets else "the base configuration"
        try:
            point_data = apply_overrides(base_data, sets)
            cfg0 = from_dict(point_data)
        except ConfigError as exc:
            raise ConfigError(f"sweep point {label}: {exc}") from None
        point = {k: parse_override(s)[1] for k, s in zip(keys, sets)}
        for r, s in enumerate(seed_list):
            cfg = cfg0.replace(seed=s)
            run_toml = to_toml(cfg)
            h = toml_hash(run_toml)  # = config_hash(cfg), without a second to_toml
            if h in seen:
                raise ConfigError(f"sweep points {seen[h]} and {label} resolve to the same configuration")
            seen[h] = label
            plan.runs.append(RunSpec(point, dict(zip(keys, combo)), r, s, h, f"{h}.h5", run_toml, cfg.model, cfg))
    return plan


def rerun_command(plan: SweepPlan, spec: RunSpec, out_dir: Path) -> str:
    args = ["granpiston", "run", plan.config_path]
    for o in plan.overrides:
        args += ["--set", o]
    args += ["--set", f"seed={spec.seed}"]
    for k, v in spec.point_raw.items():
        args += ["--set", f"{k}={v}"]
    args += ["-o", str(out_dir / spec.file)]
    return " ".join(shlex.quote(a) for a in args)
