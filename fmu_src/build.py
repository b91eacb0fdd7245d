"""Build the CurvedTrack FMU (FMI 2.0 co-simulation) with pythonfmu.

The chain: track → `curvetrack_core.table.build_table` → `curvetrack_core.rational` fit →
the FMU resources:

* ``curvetrack_model.json`` — the rational model (schema ``curvetrack-rational/1``,
  see `curvetrack_core.rational`) plus ``build``: contacts, radius, spacing, order and the
  track parameters; checksummed;
* ``receptance_table.csv`` — the table the model was fitted to (`ReceptanceTable.to_csv`);
* the runtime package ``curvetrack_track_runtime`` (`fmu_src.stepper` and
  `curvetrack_core.channels`) and the slave module ``curvetrack_curvedtrack_slave.py``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import curvetrack_core.channels
from curvetrack_core.params import Track
from curvetrack_core.rational import RationalModel, fit_table
from curvetrack_core.table import ReceptanceTable, build_table, table_from_csv

from .packaging import build_pythonfmu

CHANNELS_SOURCE = Path(curvetrack_core.channels.__file__)

HERE = Path(__file__).resolve().parent
SLAVE = HERE / "curvetrack_curvedtrack_slave.py"
#: The FMU's runtime package (see `fmu_src.packaging`) and its modules.
RUNTIME_PACKAGE = "curvetrack_track_runtime"
RUNTIME_MODULES = {"stepper.py": HERE / "stepper.py", "channels.py": CHANNELS_SOURCE}
MODEL_FILE = "curvetrack_model.json"
MODEL_IDENTIFIER = "CurvedTrack"

#: Default contacts: two wheels 2.5 m apart, the first at mid-span of a 0.6 m spacing.
DEFAULT_WHEELBASE = 2.5


def default_contacts(track: Track) -> list[float]:
    """Two contacts, the first at mid-span and the second one wheelbase (2.5 m) later."""
    return [track.L / 2, track.L / 2 + DEFAULT_WHEELBASE]


def model_resource(table: ReceptanceTable, model: RationalModel) -> dict:
    """The JSON dict stored in the FMU: the model plus the build description."""
    t = table.track
    build = {
        "contacts_m": [float(z) for z in table.contacts],
        "R_m": t.R if math.isfinite(t.R) else 1e300,
        "L_m": t.L,
        "order": model.order,
        "track": t.as_dict() | {"R": t.R if math.isfinite(t.R) else 1e300},
        "table_sha256": table.checksum(),
    }
    return model.to_dict(extra={"build": build})


def build_fmu(
    track: Track,
    out: str | Path,
    *,
    contacts: list[float] | None = None,
    table: ReceptanceTable | None = None,
) -> Path:
    """Build ``out`` (an ``.fmu`` path) for ``track`` at ``contacts`` (m from a fastener).

    A given ``table`` is used as it is (its contacts and track win); if it carries a fit
    (``table.fit``) that model is used, otherwise one is fitted. Returns the FMU path.
    """
    if table is None:
        table = build_table(track, default_contacts(track) if contacts is None else contacts)
    model = RationalModel.from_dict(table.fit) if table.fit else fit_table(table)
    return build_pythonfmu(
        SLAVE,
        out,
        package=RUNTIME_PACKAGE,
        modules=RUNTIME_MODULES,
        data={
            MODEL_FILE: json.dumps(model_resource(table, model)),
            "receptance_table.csv": table.to_csv_text(),
        },
        canGetAndSetFMUstate=True,
        canSerializeFMUstate=True,
        canHandleVariableCommunicationStepSize=True,
        needsExecutionTool=True,
    )


def table_from_fmu(fmu: str | Path) -> ReceptanceTable:
    """The receptance table stored (as CSV, with the build description) in a CurvedTrack
    FMU built by `build_fmu`."""
    import zipfile

    with zipfile.ZipFile(fmu) as zf:
        text = zf.read("resources/receptance_table.csv").decode()
        build = json.loads(zf.read(f"resources/{MODEL_FILE}"))["build"]
    return table_from_csv(text, Track.from_mapping(build["track"]), build["contacts_m"])
