"""Writing numeric CSV files with a commented header, atomically.

Every CSV the project writes has ``#`` lines describing the content (what, units, sign
conventions, the track), one line of column names that carry their units
(``frequency_Hz``, ``re_m_per_N``), then the rows. The file is written to a temporary name
beside the target and renamed into place, so a reader never sees half a file.
"""

from __future__ import annotations

import io
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .params import Track


def track_lines(track: Track) -> list[str]:
    """The track's TOML, one ``track: …`` comment line per field."""
    return ["track: " + line for line in track.to_toml().splitlines()[1:]]


def write_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file and a rename."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.part")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def csv_text(
    comments: Sequence[str], columns: Sequence[str], data: np.ndarray, fmt: str = "%.10e"
) -> str:
    """CSV text: ``# `` + each comment line, the column names, then ``data`` (rows)."""
    fh = io.StringIO()
    for line in comments:
        fh.write(f"# {line}\n")
    fh.write(",".join(columns) + "\n")
    np.savetxt(fh, np.asarray(data), delimiter=",", fmt=fmt)
    return fh.getvalue()


def write_csv(
    path: str | Path,
    comments: Sequence[str],
    columns: Sequence[str],
    data: np.ndarray,
    fmt: str = "%.10e",
) -> Path:
    """Write `csv_text` to ``path`` atomically; returns the path."""
    return write_atomic(path, csv_text(comments, columns, data, fmt))
