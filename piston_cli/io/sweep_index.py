"""Reading a sweep directory's index (``index.json``, written by piston_cli/sweep/index.py).

Here, below the sweep package, so that the analyses of a sweep's runs read it without
importing the machinery that runs sweeps.
"""

from __future__ import annotations

import json
from pathlib import Path

from piston_cli.errors import OutputError

INDEX_NAME = "index.json"


def read_index(out_dir: Path) -> dict:
    """The parsed index of the sweep directory ``out_dir`` (an OutputError if it has none)."""
    p = Path(out_dir) / INDEX_NAME
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise OutputError(f"{out_dir}: no {INDEX_NAME}; not a sweep directory (run granpiston sweep first)") from None
    except (OSError, ValueError) as exc:
        raise OutputError(f"{p}: unreadable sweep index ({exc})") from None
