"""Build the CurvedTrack FMU (FMI 2.0): pythonfmu runtime, or native C (`native_build`).

The chain: track → `curvetrack_core.table.build_table` → `curvetrack_core.rational` fit →
the FMU resources:

* ``curvetrack_model.txt`` — the model file (`track_runtime.model_file`): the fitted model and
  the build (contacts, radius, spacing, order, track parameters), checksummed;
* ``variables.json`` (pythonfmu) — the variables, from the table `fmu_src.track_variables`;
* pythonfmu runtime: the runtime package ``curvetrack_track_runtime`` (the folders
  `fmu_src.protocol` and `fmu_src.track_runtime`) and the slave module
  ``curvetrack_curvedtrack_slave.py``; native runtime: see `fmu_src.native_build`.

The receptance table itself is not stored (``curvetrack table --csv`` exports it);
`table_from_fmu` recomputes it from the recorded build.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from curvetrack_core.params import Track
from curvetrack_core.rational import RationalModel, fit_table
from curvetrack_core.table import ReceptanceTable, build_table

from .description import TRACK_STEP
from .packaging import build_pythonfmu
from .track_runtime.model_file import model_text, read_model, rolling_text, runtime_arrays
from .track_variables import track_rows
from .variables import VARIABLES_FILE, rows_json

HERE = Path(__file__).resolve().parent
SLAVE = HERE / "curvetrack_curvedtrack_slave.py"
#: The FMU's runtime package (see `fmu_src.packaging`) and the folders it is made of.
RUNTIME_PACKAGE = "curvetrack_track_runtime"
RUNTIME_FOLDERS = {"protocol": HERE / "protocol", "model": HERE / "track_runtime"}
MODEL_FILE = "curvetrack_model.txt"
MODEL_IDENTIFIER = "CurvedTrack"
RUNTIMES = ("pythonfmu", "native")

#: Default contacts: two wheels 2.5 m apart, the rear one at mid-span of a 0.6 m spacing.
DEFAULT_WHEELBASE = 2.5


def default_contacts(track: Track) -> list[float]:
    """Two contacts of a two-axle vehicle travelling towards +z: the first (the front,
    leading wheel) one wheelbase (2.5 m) ahead of the second, which is at mid-span."""
    return [track.L / 2 + DEFAULT_WHEELBASE, track.L / 2]


def build_description(table, model: RationalModel | None = None) -> dict:
    """What the FMU's model file records about the build (`model_file.model_text`): the
    track and contacts of ``table`` (a receptance or moving table) and the order of
    ``model`` (0 without one; `model_file.rolling_text` counts its own poles)."""
    t = table.track
    R = t.R if math.isfinite(t.R) else 1e300
    return {
        "contacts_m": [float(z) for z in table.contacts],
        "R_m": R,
        "L_m": t.L,
        "order": 0 if model is None else model.order,
        "track": t.as_dict() | {"R": R},
        "support_changes": getattr(table, "support_changes", None) or {},
    }


#: Contacts one CurvedTrack FMU can have: the native runtime's fixed-size buffers hold
#: ``CT_MAX_CHANNELS`` = 64 force channels, two per contact (``native/curvetrack_model.h``;
#: a test reads the value there). Checked before any table is built.
MAX_CONTACTS = 32


def check_contacts(contacts) -> list[float]:
    """``contacts`` (m) if an FMU can have them; ValueError naming the limit otherwise."""
    z = list(contacts)
    if not 1 <= len(z) <= MAX_CONTACTS:
        raise ValueError(
            f"contacts: a CurvedTrack FMU has 1 to {MAX_CONTACTS} contacts (two force channels "
            f"each, {2 * MAX_CONTACTS} at most), got {len(z)}"
        )
    return z


def fitted(
    track: Track,
    contacts: list[float] | None,
    table: ReceptanceTable | None,
    support_changes: object = None,
):
    """The table (built for ``track`` at ``contacts`` with ``support_changes`` unless
    given) and its fitted model (the table's own fit when it carries one)."""
    if table is None:
        table = build_table(
            track,
            check_contacts(default_contacts(track) if contacts is None else contacts),
            support_changes=support_changes,
        )
    elif support_changes:
        raise ValueError(
            "support_changes cannot be given with a table: the table's own changes are used"
        )
    else:
        check_contacts(table.contacts)
    model = RationalModel.from_dict(table.fit) if table.fit else fit_table(table)
    return table, model


def build_fmu(
    track: Track,
    out: str | Path,
    *,
    contacts: list[float] | None = None,
    table: ReceptanceTable | None = None,
    runtime: str = "pythonfmu",
    support_changes: object = None,
) -> Path:
    """Build ``out`` (an ``.fmu`` path) for ``track`` at ``contacts`` (m from a fastener).

    A given ``table`` is used as it is (its contacts, track and support changes win); if it
    carries a fit (``table.fit``) that model is used, otherwise one is fitted.
    ``support_changes`` (``{j: {field: value}}``, `curvetrack_core.supports`): supports of
    the track that differ from the periodic ones, for the fixed contacts of this FMU; they
    are recorded in its model file (`table_from_fmu` rebuilds the same table). ``runtime``:
    ``"pythonfmu"`` (co-simulation, needs Python with numpy on the target) or ``"native"``
    (C sources plus a compiled binary, co-simulation and model exchange;
    `fmu_src.native_build`). Returns the FMU path.
    """
    if runtime not in RUNTIMES:
        raise ValueError(f"runtime must be one of {RUNTIMES}, got {runtime!r}")
    table, model = fitted(track, contacts, table, support_changes)
    return package_track(model_text(model.to_dict(), build_description(table, model)), out, runtime)


def package_track(text: str, out: str | Path, runtime: str = "pythonfmu") -> Path:
    """The CurvedTrack FMU ``out`` of the model file ``text`` (either schema, see
    `model_file`) in ``runtime`` (`RUNTIMES`): both runtimes step the same model file."""
    if runtime not in RUNTIMES:
        raise ValueError(f"runtime must be one of {RUNTIMES}, got {runtime!r}")
    if runtime == "native":
        from .native_build import build_native_fmu

        return build_native_fmu(text, out)
    return build_pythonfmu(
        SLAVE,
        out,
        package=RUNTIME_PACKAGE,
        folders=RUNTIME_FOLDERS,
        data={
            MODEL_FILE: text,
            VARIABLES_FILE: rows_json(track_rows(read_model(text), "pythonfmu")),
        },
        canGetAndSetFMUstate=True,
        canSerializeFMUstate=True,
        canHandleVariableCommunicationStepSize=True,
        needsExecutionTool=True,
        step_size=TRACK_STEP,
    )


#: Harmonics a rolling build computes (the table keeps those above the 0.5 % rule).
ROLLING_HARMONICS = 6
#: Rounds of the fits' check between the moving table's samples
#: (`curvetrack_core.harmonic_fit.fit_moving_table_checked`): one round removes the
#: spurious poles between samples that make a wheel-rail loop grow, and doubles the cost.
MIDPOINT_ROUNDS = 1
#: Harmonics whose quasi-static part a rolling build includes exactly (`static_corrections`).
STATIC_HARMONICS = 16


def default_moving_freqs() -> np.ndarray:
    """Default load frequencies of a moving table (Hz): two quasi-static points, then 120
    log-spaced to 3 kHz (about 0.5 s each on a 2-core machine)."""
    return np.concatenate([[2.0, 3.0], np.geomspace(4.0, 3000.0, 120)])


def supports_block(track: Track, support_changes: object) -> dict | None:
    """The changed supports' model of a rolling build (`model_file.supports_lines`), fitted
    by `curvetrack_core.support_fit` up to the rolling table's top frequency; None for
    none. The changes are checked (`curvetrack_core.supports.check_support_changes`)."""
    from curvetrack_core.support_fit import support_model
    from curvetrack_core.supports import check_support_changes

    changes = check_support_changes(track, support_changes)
    if changes is None:
        return None
    sm = support_model(track, changes, f_max=float(default_moving_freqs()[-1]))
    rec = runtime_arrays(sm.receptance.to_dict())
    d = sm.dynamics
    return {
        "changes": changes.as_dict(),
        "channels": [{"j": c.j, "kind": c.kind, "name": c.name} for c in sm.channels],
        "grid": (float(sm.transfer.xi[0]), float(sm.transfer.xi[1] - sm.transfer.xi[0])),
        "transfer_poles": sm.transfer.poles,
        "transfer_weights": sm.transfer.W,
        "receptance": {"poles": rec[0], "weights": rec[1], "D": rec[2]},
        "dynamics": {
            "a0": d.a0, "a1": d.a1, "new_a0": d.new_a0, "new_a1": d.new_a1,
            "poles": d.poles, "W": d.W, "new_poles": d.new_poles, "new_W": d.new_W,
        },
    }  # fmt: skip


def rolling_model_text(
    track: Track,
    *,
    speed: float,
    contacts: list[float] | None = None,
    table=None,
    n_harmonics: int = ROLLING_HARMONICS,
    support_changes: object = None,
) -> str:
    """The model file (schema 2) of contacts rolling at ``speed`` (m/s) from ``contacts``
    (their positions at t = 0, m from a fastener; `default_contacts` when omitted): the
    moving table (``table``, a `curvetrack_core.table.MovingTable`, or built on
    `default_moving_freqs`), the kept harmonics fitted and checked between the table's
    samples (`curvetrack_core.harmonic_fit`), and the exact quasi-static corrections.
    ``support_changes`` (``{j: {field: value}}``, `curvetrack_core.supports`): supports the
    contacts roll over that differ from the periodic track's, carried as internal channels
    (`track_runtime.local`); checked before the table is built."""
    from curvetrack_core.harmonic_fit import fit_moving_table_checked, static_corrections
    from curvetrack_core.moving import moving_transfer_harmonics
    from curvetrack_core.table import build_moving_table

    track_for_changes = track if table is None else table.track
    supports = supports_block(track_for_changes, support_changes)
    if table is None:
        z = check_contacts(default_contacts(track) if contacts is None else contacts)
        table = build_moving_table(
            track, z, speed=speed, freqs=default_moving_freqs(), n_harmonics=n_harmonics
        )
    check_contacts(table.contacts)
    table, fits, _ = fit_moving_table_checked(table, rounds=MIDPOINT_ROUNDS)
    quasi = moving_transfer_harmonics(
        track,
        table.freqs[:1],
        speed=table.speed,
        contacts=table.contacts,
        n_harmonics=max(STATIC_HARMONICS, int(table.n.max())),
    )
    build = build_description(table)
    if supports is not None:
        build["support_changes"] = supports["changes"]
    return rolling_text(
        [(n, f.poles, f.residues) for n, f in fits],
        build,
        table.speed,
        static_corrections(table, fits, quasi),
        supports,
    )


def build_rolling_fmu(
    track: Track,
    out: str | Path,
    *,
    speed: float,
    contacts: list[float] | None = None,
    table=None,
    n_harmonics: int = ROLLING_HARMONICS,
    runtime: str = "pythonfmu",
    support_changes: object = None,
) -> Path:
    """Build a CurvedTrack FMU whose contacts roll at ``speed`` (m/s): the model file of
    `rolling_model_text` (same arguments) in ``runtime``, as in `build_fmu`."""
    if runtime not in RUNTIMES:
        raise ValueError(f"runtime must be one of {RUNTIMES}, got {runtime!r}")
    text = rolling_model_text(
        track, speed=speed, contacts=contacts, table=table, n_harmonics=n_harmonics,
        support_changes=support_changes,
    )  # fmt: skip
    return package_track(text, out, runtime)


def read_fmu_model(fmu: str | Path) -> dict:
    """The verified model file of a CurvedTrack FMU (`model_file.read_model`)."""
    import zipfile

    from .fmi import check_fmu_file

    with zipfile.ZipFile(check_fmu_file(fmu)) as zf:
        try:
            text = zf.read(f"resources/{MODEL_FILE}").decode("ascii")
        except KeyError:
            raise ValueError(f"{fmu} is not a CurvedTrack FMU (no {MODEL_FILE})") from None
    return read_model(text)


def model_track(model: dict) -> Track:
    """The `Track` a model file (`read_fmu_model`) records as its build; the file writes
    every number in round-trip form and a straight track's R as 1e300."""
    fields = {}
    for k, v in model["track"].items():
        try:
            fields[k] = float(v)
        except ValueError:
            fields[k] = v
    if fields.get("R") == 1e300:
        fields["R"] = math.inf
    return Track.from_mapping(fields)


def table_from_fmu(fmu: str | Path) -> ReceptanceTable:
    """The receptance table a CurvedTrack FMU was fitted to, recomputed from the track and
    contacts recorded in its model file (`build_table` is deterministic)."""
    model = read_fmu_model(fmu)
    return build_table(
        model_track(model), model["contacts_m"], support_changes=model["support_changes"]
    )
