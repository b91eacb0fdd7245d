"""The results folder of a study: one folder and one atomic ``row.json`` per point, the
fingerprint that refuses another study's folder, and the results table.

Layout of the results folder ``out``::

    study.toml, study.json     the study file as given, and the fingerprint of its points
    fmu_cache/                 FMUs, one per distinct track (and vehicle), shared by points
    points/p0003-<key>/        one folder per point: its outputs and ``row.json``
    results.csv                one row per point of the study (units in the headers), status
                               ``ok``, ``failed`` or ``not run``; results.parquet as well
                               when pyarrow is installed
    summary.json               whether the table is complete: ``"complete"``, the counts per
                               status and, when not complete, the reason
    plots/                     the plots the study file asks for (`studies.plots`)

Each point's outputs are written to a temporary folder and renamed into place (`staged`),
and its ``row.json`` is written atomically after them, so a point either has its complete
row or none.

``summary.json`` says ``"complete": false`` from the moment a run starts until its table
is final, so a folder whose run was killed outright (SIGKILL, power loss) is never taken
for a finished study; an interrupt writes the table of the rows so far (the rest ``not
run``) and the reason.
"""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from curvetrack_core.csvfile import write_atomic

from .metrics import unit_of
from .study_file import Point, Study, axis_fields


@contextmanager
def staged(folder: Path) -> Iterator[Path]:
    """A temporary folder beside ``folder`` that replaces it, by rename, when the block
    ends without an error (and is removed otherwise): a point's folder is never half
    written."""
    folder.parent.mkdir(parents=True, exist_ok=True)
    tmp = folder.parent / f".{folder.name}.{uuid.uuid4().hex[:8]}.tmp"
    tmp.mkdir()
    try:
        yield tmp
        if folder.exists():
            shutil.rmtree(folder)
        os.replace(tmp, folder)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


class ResultsFolder:
    """The results folder of one study."""

    def __init__(self, study: Study, out: Path) -> None:
        self.study, self.out = study, Path(out)
        self.points_dir = self.out / "points"
        self.cache = self.out / "fmu_cache"

    def prepare(self) -> None:
        if self.out.exists() and not self.out.is_dir():
            raise ValueError(f"{self.out} is a file; give a folder for the results")
        self.out.mkdir(parents=True, exist_ok=True)
        if not os.access(self.out, os.W_OK | os.X_OK):
            raise ValueError(f"results folder {self.out} is not writable")
        marker = self.out / "study.json"
        fp = self.study.fingerprint()
        if marker.exists():
            try:
                old = json.loads(marker.read_text(encoding="utf-8"))
            except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
                raise ValueError(
                    f"{marker} cannot be read as a study's record ({exc}); give another "
                    "--out or remove it"
                ) from None
            if not isinstance(old, dict) or not isinstance(old.get("fingerprint"), str):
                raise ValueError(
                    f"{marker} is not a study's record (a JSON object with its fingerprint); "
                    "give another --out or remove it"
                )
            if old.get("fingerprint") != fp:
                raise ValueError(
                    f"{self.out} holds the results of another study ({old.get('name')!r}, "
                    "different points or settings); give another --out or remove it"
                )
        else:
            write_atomic(
                marker,
                json.dumps(
                    {"name": self.study.name, "kind": self.study.kind, "fingerprint": fp},
                    indent=2,
                )
                + "\n",
            )
        write_atomic(self.out / "study.toml", self.study.text)
        self.points_dir.mkdir(exist_ok=True)
        if self.study.kind == "co-simulation":
            self.cache.mkdir(exist_ok=True)

    def folder(self, p: Point) -> Path:
        return self.points_dir / p.folder

    def row(self, p: Point) -> dict | None:
        path = self.folder(p) / "row.json"
        if not path.exists():
            return None
        try:
            row = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError):
            return None  # never completed: computed again
        return row if row.get("key") == p.key else None

    def write_row(self, p: Point, status: str, metrics: dict, error: str | None, dt: float):
        folder = self.folder(p)
        folder.mkdir(parents=True, exist_ok=True)
        row = {
            "point": p.index,
            "key": p.key,
            "folder": str(folder.relative_to(self.out)),
            "values": p.values,
            "status": status,
            "metrics": metrics,
            "error": error,
            "elapsed_s": dt,
        }
        write_atomic(folder / "row.json", json.dumps(row, indent=1, default=repr) + "\n")
        return row


NOT_RUN = "not run"


def not_run_row(p: Point) -> dict:
    """The table row of a point without a result: its axis values and no metrics."""
    return {
        "point": p.index,
        "key": p.key,
        "folder": "",
        "values": p.values,
        "status": NOT_RUN,
        "metrics": {},
        "error": None,
        "elapsed_s": float("nan"),
    }


def write_summary(out: Path, rows: list[dict], *, reason: str | None) -> Path:
    """``summary.json``: ``"complete"`` (every point has a row of its own and ``reason`` is
    None), the number of points per status, and ``incomplete_reason`` when not complete.
    Failed points count as done: their row holds the error."""
    counts = {s: 0 for s in ("ok", "failed", NOT_RUN)}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    complete = reason is None and counts[NOT_RUN] == 0
    info: dict = {"complete": complete, "points": len(rows), **counts}
    if not complete:
        info["incomplete_reason"] = reason or f"{counts[NOT_RUN]} points not run"
    return write_atomic(out / "summary.json", json.dumps(info, indent=2) + "\n")


def read_summary(out: str | Path) -> dict:
    """The ``summary.json`` of a results folder (`write_summary`)."""
    return json.loads((Path(out) / "summary.json").read_text(encoding="utf-8"))


def write_table(study: Study, rows: list[dict], out: Path) -> tuple[Path, Path | None]:
    """``results.csv`` (and ``results.parquet`` with pyarrow): one row per point in
    study order, the axes and metrics with their units in the headers. ``rows`` holds
    every point of the study (`not_run_row` for those without a result)."""
    rows = sorted(rows, key=lambda r: r["point"])
    metrics = []
    for r in rows:
        metrics += [m for m in r["metrics"] if m not in metrics]
    axes = list(study.axes)
    header = (
        ["point", "status"]
        + [f"{a} [{study.units(a)}]" for a in axes]
        + [f"{m} [{unit_of(m)}]" for m in metrics]
        + ["elapsed [s]", "error", "folder"]
    )
    columns: dict[str, list] = {h: [] for h in header}
    for r in rows:
        vals = [r["point"], r["status"]] + [r["values"][a] for a in axes]
        vals += [r["metrics"].get(m, float("nan")) for m in metrics]
        vals += [r["elapsed_s"], r["error"] or "", r["folder"]]
        for h, v in zip(header, vals, strict=True):
            columns[h].append(v)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for i in range(len(rows)):
        w.writerow([_cell(columns[h][i]) for h in header])
    table = write_atomic(out / "results.csv", buf.getvalue())
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return table, None
    parquet = out / "results.parquet"
    tmp = out / f".results.{uuid.uuid4().hex[:8]}.parquet"
    pq.write_table(pa.table({h: columns[h] for h in header}), tmp)
    os.replace(tmp, parquet)
    return table, parquet


def _cell(v) -> str:
    if isinstance(v, float):
        return repr(v)
    return str(v)


def read_table(path: str | Path) -> list[dict]:
    """The rows of a ``results.csv`` as dicts: numbers as floats where they parse, except in
    the columns of text axes (``track.rail``, ``track.preset``, ``contact``, ...), whose
    values stay text even where they read as numbers (the rail ``60E1`` is not 600.0)."""
    text_axes = {name for name, (kind, _) in axis_fields("co-simulation").items() if kind is str}
    with open(path, encoding="utf-8", newline="") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        for k, v in r.items():
            if k.rsplit(" [", 1)[0] in text_axes:
                continue
            try:
                r[k] = float(v)
            except (TypeError, ValueError):
                pass
    return rows
