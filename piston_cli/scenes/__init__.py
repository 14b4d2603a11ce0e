"""The scenes of the paper: run configurations shipped inside the package, named by file stem.

``piston_cli/scenes/<name>.toml`` is package data, so a plain (non-editable) install has them
too. Wherever a command takes a CONFIG, :func:`resolve` accepts a path or a scene name: a path
that exists is read as is, so a local file always wins over a scene of the same name; otherwise
a bare name (``fig1``) is the packaged scene. The first comment line of each file is its
one-line description (``granpiston scenes``).

Only the standard library is imported: the CLI resolves names before anything heavy is loaded.
"""

from __future__ import annotations

from pathlib import Path

from piston_cli.errors import ConfigError

SCENE_DIR = Path(__file__).resolve().parent


def names() -> list[str]:
    """The packaged scene names, sorted."""
    return sorted(p.stem for p in SCENE_DIR.glob("*.toml"))


def path(name: str) -> Path:
    """The packaged configuration file of scene ``name``."""
    p = SCENE_DIR / f"{name}.toml"
    if not p.is_file():
        raise ConfigError(f"{name}: no such scene; scenes: {', '.join(names())}")
    return p


def describe(name: str) -> str:
    """The scene's first comment line, without the '#'."""
    for line in path(name).read_text(encoding="utf-8").splitlines():
        if line.startswith("#"):
            return line.lstrip("#").strip()
    return ""


def resolve(config: str | Path) -> Path:
    """The configuration file that a CONFIG argument names: an existing path as is, otherwise
    the packaged scene of that name. ``<anything>/configs/<scene>.toml`` (the repository's
    layout before the scenes were packaged, still in old sweep indexes and notes) resolves to
    the scene too when no such file exists."""
    p = Path(config)
    if p.exists():
        return p
    s = str(config)
    if s in names():
        return SCENE_DIR / f"{s}.toml"
    if p.suffix == ".toml" and p.parent.name == "configs" and p.stem in names():
        return SCENE_DIR / p.name
    hint = "" if ("/" in s or s.endswith(".toml")) else f" (scenes: {', '.join(names())})"
    raise ConfigError(f"{config}: no such configuration file or scene{hint}")
