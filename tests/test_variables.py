"""One variable table per FMU model (`fmu_src.variables`): the committed C headers are the
tables', and the three views (pythonfmu registration, native modelDescription.xml, C value
references) agree with the table and with each other."""

from __future__ import annotations

import os
import subprocess
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave

from fmu_src.build import read_fmu_model
from fmu_src.track_variables import CURVED_TRACK, HEADER, TrackBuild, track_rows
from fmu_src.variables import by_group, c_header
from vehicle_demo.vehicle_variables import HEADER as VEHICLE_HEADER
from vehicle_demo.vehicle_variables import TWO_AXLE_VEHICLE, vehicle_rows


@pytest.mark.parametrize(
    "table, source, header",
    [
        (CURVED_TRACK, "fmu_src/track_variables.py", HEADER),
        (TWO_AXLE_VEHICLE, "vehicle_demo/vehicle_variables.py", VEHICLE_HEADER),
    ],
    ids=["track", "vehicle"],
)
def test_committed_header_is_the_tables(table, source, header):
    """Regenerating the C header from the table gives the committed file byte for byte
    (`make headers` rewrites it after a table change)."""
    assert header.read_text(encoding="utf-8") == c_header(table, source)


def _view(md) -> list[tuple]:
    return [
        (v.name, v.valueReference, v.type, v.causality, v.variability, v.initial, v.unit)
        for v in md.modelVariables
    ]


def _same(md_view: list[tuple], table_view: list[tuple]) -> bool:
    """The views agree; where the table leaves ``initial`` to the standard's default
    (inputs), fmpy's filled-in default is not compared."""
    if len(md_view) != len(table_view):
        return False
    for a, b in zip(md_view, table_view, strict=True):
        if b[5] is None:
            a = a[:5] + (None,) + a[6:]
        if a != b:
            return False
    return True


def _table_view(rows) -> list[tuple]:
    return [(v.name, v.vr, v.kind, v.causality, v.variability, v.initial, v.unit) for v in rows]


def _header_offsets(tmp_path, header, prefix, sizes, groups) -> dict[str, int]:
    """Compile a C program that prints the header's first value reference of each group for
    ``sizes``."""
    body = ", ".join(f".{k} = {v}u" for k, v in sizes.items())
    prints = "\n".join(f'    printf("{g} %u\\n", {prefix}_vr_{g}(&s));' for g in [*groups, "end"])
    src = tmp_path / "offsets.c"
    src.write_text(
        f'#include <stdio.h>\n#include "{header.name}"\nint main(void)\n{{\n'
        f"    const {prefix}_sizes s = {{{body}}};\n{prints}\n    return 0;\n}}\n",
        encoding="utf-8",
    )
    exe = tmp_path / "offsets"
    cc = [
        os.environ.get("CC", "cc"),
        "-std=c99",
        "-Wall",
        "-Wextra",
        "-pedantic",
        "-Werror",
        f"-I{header.parent}",
    ]
    subprocess.run([*cc, str(src), "-o", str(exe)], check=True)
    out = subprocess.run([str(exe)], check=True, capture_output=True, text=True).stdout
    return {k: int(v) for k, v in (line.split() for line in out.splitlines())}


def _first_vrs(table, rows_all, build) -> dict[str, int]:
    """The table's first value reference of every group (an empty group: where it would
    start) and the end."""
    sizes = table.sizes_of(build)
    out, vr = {}, 0
    for g in table.groups:
        out[g.key] = vr
        vr += len(g.elements(build))
    out["end"] = vr
    groups = by_group(rows_all)
    for key, first in out.items():
        if key in groups:
            assert groups[key][0].vr == first
    assert set(sizes) == set(table.sizes)
    return out


@pytest.mark.parametrize("kind", ["stationary", "rolling"])
def test_track_views_agree(kind, request, tmp_path):
    """Both CurvedTrack runtimes declare exactly the table's variables (name, value
    reference, type, causality, variability, initial, unit; outputs ``calculated``), the
    pythonfmu one the table's prefix without the native model-exchange states; the
    committed header's value references are the table's for this build's sizes; and each
    runtime's instance reports every calculated parameter at its value reference with the
    table's value (the C code reads the header the way the table means it)."""
    py = request.getfixturevalue("track_fmu" if kind == "stationary" else "rolling_track_fmu")
    nat = request.getfixturevalue("native_fmu" if kind == "stationary" else "rolling_native_fmu")
    model = read_fmu_model(nat)
    native_rows = track_rows(model, "native")
    python_rows = track_rows(model, "pythonfmu")
    assert _same(_view(read_model_description(str(nat))), _table_view(native_rows))
    assert _same(_view(read_model_description(str(py))), _table_view(python_rows))
    assert native_rows[: len(python_rows)] == python_rows
    assert {v.group for v in native_rows} - {v.group for v in python_rows} == {
        "state",
        "derivative",
    }
    build = TrackBuild(model)
    sizes = CURVED_TRACK.sizes_of(build)
    offsets = _header_offsets(tmp_path, HEADER, "ct", sizes, [g.key for g in CURVED_TRACK.groups])
    assert offsets == _first_vrs(CURVED_TRACK, native_rows, build)
    calc = [v for v in python_rows if v.causality == "calculatedParameter"]
    for fmu in (py, nat):
        md = read_model_description(str(fmu))
        unzip = tmp_path / f"u_{fmu.stem}_{md.modelExchange is not None}"
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall(unzip)
        s = FMU2Slave(
            guid=md.guid,
            unzipDirectory=str(unzip),
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName="views",
        )
        s.instantiate()
        try:
            # Values may be read from initialization mode on (FMI 2.0 state machine).
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
            reals = [v for v in calc if v.kind == "Real"]
            integers = [v for v in calc if v.kind == "Integer"]
            assert [v.name for v in integers] == ["fit_order"]
            assert s.getReal([v.vr for v in reals]) == [v.value for v in reals]
            assert s.getInteger([v.vr for v in integers]) == [v.value for v in integers]
            (eq,) = s.getBoolean([by_group(python_rows)["start_in_equilibrium"][0].vr])
            assert eq
        finally:
            s.freeInstance()


@pytest.mark.parametrize("rails", [1, 2])
def test_vehicle_views_agree(rails, tmp_path):
    """Both TwoAxleVehicle runtimes declare exactly the table's variables (the pythonfmu one
    the prefix without the native model-exchange states and derivatives), and the
    header's value references are the table's, on one rail and on two."""
    import dataclasses

    from vehicle_demo.fmu import build_vehicle_fmu
    from vehicle_demo.native_vehicle import build_native_vehicle_fmu
    from vehicle_demo.scenario import builtin, load

    sc = dataclasses.replace(load(builtin("default")), rails=rails)
    rows = vehicle_rows(sc, "native")
    python_rows = vehicle_rows(sc, "pythonfmu")
    assert rows[: len(python_rows)] == python_rows
    assert {v.group for v in rows} - {v.group for v in python_rows} == {"state", "derivative"}
    py = build_vehicle_fmu(sc, tmp_path / "py.fmu")
    nat = build_native_vehicle_fmu(sc, tmp_path / "nat.fmu")
    assert _same(_view(read_model_description(str(py))), _table_view(python_rows))
    assert _same(_view(read_model_description(str(nat))), _table_view(rows))
    offsets = _header_offsets(
        tmp_path,
        VEHICLE_HEADER,
        "vm",
        TWO_AXLE_VEHICLE.sizes_of(sc),
        [g.key for g in TWO_AXLE_VEHICLE.groups],
    )
    assert offsets == _first_vrs(TWO_AXLE_VEHICLE, rows, sc)


def test_group_sizes_are_checked():
    """A table whose group lists a different number of elements than its size expression
    states is refused, naming the group (the header would then disagree with the
    descriptions)."""
    import dataclasses

    from fmu_src.variables import rows

    bad = dataclasses.replace(
        CURVED_TRACK,
        groups=tuple(
            dataclasses.replace(g, count="m+1") if g.key == "vel" else g
            for g in CURVED_TRACK.groups
        ),
    )
    model = {"contacts_m": [0.3], "poles": np.zeros(0), "track": {}}
    model |= {"radius_m": 300.0, "fastener_spacing_m": 0.6, "fit_order": 0}
    with pytest.raises(AssertionError, match="group vel"):
        rows(bad, TrackBuild(model))
