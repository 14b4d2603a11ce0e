"""Shared plumbing of the figures: Agg backend, the packaged style, saving PDF + PNG with provenance.

Every figure is written twice, ``STEM.pdf`` and ``STEM.png``, and both carry the same provenance
record: the granpiston version, the configuration hash of every run the figure was drawn from,
and the sha256 of each input file. In the PDF it is the document information dictionary
(``Subject``: one readable line; ``Keywords``: the JSON record); in the PNG it is a set of tEXt
chunks (``Software``, ``Description`` and ``granpiston-provenance`` with the JSON record).
:func:`read_png_text` reads the PNG chunks back without PIL.
"""

from __future__ import annotations

import hashlib
import json
import struct
import zlib
from contextlib import contextmanager
from pathlib import Path
from typing import Iterable, Mapping

import matplotlib

matplotlib.use("Agg")  # never needs a display; set before pyplot is imported anywhere here
import matplotlib.pyplot as plt  # noqa: E402

from piston_cli import __version__  # noqa: E402

STYLE = Path(__file__).with_name("style.mplstyle")
PROVENANCE_KEY = "granpiston-provenance"


@contextmanager
def style():
    """The packaged style for the duration of a figure (leaves the caller's rcParams alone)."""
    with plt.style.context(str(STYLE)):
        yield


def sha256_file(path: str | Path, chunk: int = 1 << 20) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(chunk), b""):
            h.update(block)
    return h.hexdigest()


def provenance(inputs: Iterable[str | Path] = (), config_hashes: Mapping[str, str] | None = None,
               figure: str = "") -> dict:
    """The provenance record of a figure: version, config hashes, sha256 of every input file."""
    files = {}
    for p in inputs:
        p = Path(p)
        files[p.name] = sha256_file(p)
    return {
        "tool": "granpiston",
        "version": __version__,
        "figure": figure,
        "config_hashes": dict(config_hashes or {}),
        "inputs_sha256": files,
    }


def figure_format(out: str | Path, allowed: tuple[str, ...], who: str) -> str:
    """The format of figure file ``out`` from its suffix (lower case, no dot), if ``who`` (a
    command) writes it; else an OutputError (exit 3) before any work is done."""
    from piston_cli.errors import OutputError

    out = Path(out)
    fmt = out.suffix.lower().lstrip(".")
    if fmt not in allowed:
        raise OutputError(f"{out}: unknown figure format {out.suffix or '(none)'!r}; {who} writes "
                          + ", ".join(f".{a}" for a in allowed))
    return fmt


def save(fig, out_dir: str | Path, stem: str, prov: dict, formats=("pdf", "png"),
         path: Path | None = None) -> list[Path]:
    """Write ``out_dir/stem.pdf`` and ``out_dir/stem.png`` (or only those of ``formats``; with
    ``path``, the one format to that file) with the provenance record; close fig."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    record = json.dumps(prov, sort_keys=True, separators=(",", ":"))
    line = (f"granpiston {prov.get('version', __version__)} {prov.get('figure', stem)}; configs "
            + ", ".join(f"{k}={v}" for k, v in prov.get("config_hashes", {}).items()))
    title = f"granpiston {prov.get('figure') or stem}"
    written = []
    named = {f: (path if path is not None and len(formats) == 1 else out_dir / f"{stem}.{f}")
             for f in formats}
    if "pdf" in formats:
        written.append(named["pdf"])
        fig.savefig(written[-1], metadata={"Title": title, "Creator": f"granpiston {__version__}",
                                           "Subject": line, "Keywords": record})
    if "png" in formats:
        written.append(named["png"])
        fig.savefig(written[-1], metadata={"Title": title, "Software": f"granpiston {__version__}",
                                           "Description": line, PROVENANCE_KEY: record})
    plt.close(fig)
    return written


def read_png_text(path: str | Path) -> dict[str, str]:
    """The tEXt / zTXt / iTXt chunks of a PNG file as a dict (no PIL needed)."""
    data = Path(path).read_bytes()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError(f"{path}: not a PNG file")
    out, i = {}, 8
    while i + 8 <= len(data):
        (n,), kind = struct.unpack(">I", data[i:i + 4]), data[i + 4:i + 8]
        body = data[i + 8:i + 8 + n]
        i += 12 + n
        if kind == b"tEXt":
            k, _, v = body.partition(b"\0")
            out[k.decode("latin-1")] = v.decode("latin-1")
        elif kind == b"zTXt":
            k, _, v = body.partition(b"\0")
            out[k.decode("latin-1")] = zlib.decompress(v[1:]).decode("latin-1")
        elif kind == b"iTXt":
            k, _, rest = body.partition(b"\0")
            flag, rest = rest[0], rest[2:]
            _lang, _, rest = rest.partition(b"\0")
            _tk, _, v = rest.partition(b"\0")
            out[k.decode("latin-1")] = (zlib.decompress(v) if flag else v).decode("utf-8")
        elif kind == b"IEND":
            break
    return out


def read_pdf_info(path: str | Path) -> str:
    """The raw bytes of a PDF as text, for checking the (uncompressed) information dictionary."""
    return Path(path).read_bytes().decode("latin-1")


def log_time_axis(t) -> bool:
    """Whether samples are log-spaced (ratio of successive positive times about constant)."""
    import numpy as np

    t = np.asarray(t, float)
    t = t[t > 0]
    if len(t) < 8:
        return False
    d = np.diff(t)
    return bool(d[-1] > 5.0 * d[len(d) // 4] and t[-1] / t[0] > 100.0)
