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


def write_atomic(path: str | Path, text: str | bytes) -> Path:
    """Write ``text`` (str as UTF-8, or bytes) to ``path`` through a temporary file and a
    rename: a reader, or a full disk, never leaves half a file under ``path``. An OSError
    names ``path`` (not the temporary file)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.part")
    data = text.encode("utf-8") if isinstance(text, str) else text
    try:
        tmp.write_bytes(data)
        os.replace(tmp, path)
    except OSError as exc:
        raise OSError(exc.errno, f"cannot write {path}: {exc.strerror}", str(path)) from None
    finally:
        tmp.unlink(missing_ok=True)
    return path


def read_text(path: str | Path, what: str, *, missing: str = "does not exist") -> str:
    """The UTF-8 text of the file at ``path``; ValueError naming ``what`` and the file if it
    is missing (``missing`` says so), unreadable or not UTF-8 (the byte named)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{what} {path} {missing}")
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(
            f"{what} {path} is not UTF-8 text (byte {exc.start}: {exc.reason})"
        ) from None
    except OSError as exc:
        raise ValueError(f"{what} {path} cannot be read: {exc.strerror}") from None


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
