"""The native TwoAxleVehicle FMU: the vehicle demo's vehicle in C99, no Python at run time.

The same vehicle as the pythonfmu FMU (`vehicle_demo.fmu`): the C runtime in ``native/``
(``vehicle_model.c`` the equations, transcribed operation by operation from `vehicle`,
`two_rail`, `roughness` and `simulator`; ``vehicle_fmi.c`` its variables) on the FMI
plumbing shared with the native CurvedTrack (`fmu_src.native_build`). Same variable names,
value references, units and sign conventions; co-simulation (the vehicle's Runge–Kutta
substeps) and model exchange (its 14 or 22 states integrated by the host). ``curvetrack demo
--runtime native`` runs it with the native track, so that the whole co-simulation runs
without Python inside the FMUs: the Python vehicle is what limits a co-simulation once the
track is native (README, Benchmarks).

Resource ``vehicle_config.txt`` (schema ``curvetrack-vehicle/3``, sealed with a CRC-32 that
is part of the GUID)::

    curvetrack-vehicle/3
    rails <1|2>
    substep_rate_per_s <the fastest rate (1/s): a step h takes ceil(h rate) RK4 substeps>
    speed_m_per_s <v>
    lateral_load_N <Y>            quasi-static lateral load per outer wheel
    rail_distance_m <s>
    h_cg_m <h>
    vehicle <13 numbers>          `vehicle.VehicleParams` in its field order
    roughness none | sinusoid <A> <λ> | dipped_joint <depth> <length> <position>
            | table <x0> <dx> <n> <k>   then k·n lines: k = 1, a sampled profile of both
                                        rails (m); k = 2, the outer rail's, then the inner's
    crc32 <8 hex digits>
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import fields
from pathlib import Path

from fmu_src.description import add_initial_unknowns, add_units, set_default_experiment
from fmu_src.native_build import NativeRuntime, add_interfaces, write_native_fmu
from fmu_src.track_runtime.model_file import sealed
from fmu_src.variables import add_model_variables

from .fmu import substep_rate
from .scenario import H_CG, Scenario
from .vehicle_runtime.roughness import (
    DippedJoint,
    RandomProfile,
    SampledProfile,
    Sinusoid,
)
from .vehicle_runtime.vehicle import VehicleParams
from .vehicle_variables import vehicle_rows

NATIVE = Path(__file__).resolve().parent / "native"
VEHICLE_RUNTIME = NativeRuntime(
    "TwoAxleVehicle",
    (NATIVE / "vehicle_model.c", NATIVE / "vehicle_fmi.c"),
    (NATIVE / "vehicle_model.h", NATIVE / "vehicle_vr.h"),
)
CONFIG_FILE = "vehicle_config.txt"
SCHEMA = "curvetrack-vehicle/3"


def config_text(sc: Scenario) -> str:
    """The native vehicle's configuration file for scenario ``sc``."""
    p = sc.vehicle
    lines = [
        SCHEMA,
        f"rails {sc.rails}",
        f"substep_rate_per_s {substep_rate(sc)!r}",
        f"speed_m_per_s {float(sc.speed)!r}",
        f"lateral_load_N {float(sc.lateral_load)!r}",
        f"rail_distance_m {float(sc.rail_distance)!r}",
        f"h_cg_m {float(H_CG)!r}",
        "vehicle " + " ".join(repr(float(getattr(p, f.name))) for f in fields(VehicleParams)),
    ]
    profile = sc.profile()
    if profile is None:
        lines.append("roughness none")
    elif isinstance(profile, Sinusoid):
        lines.append(f"roughness sinusoid {profile.amplitude!r} {profile.wavelength!r}")
    elif isinstance(profile, DippedJoint):
        lines.append(
            f"roughness dipped_joint {profile.depth!r} {profile.length!r} {profile.position!r}"
        )
    elif isinstance(profile, (RandomProfile, SampledProfile)):
        x0, dx, heights = profile.samples()  # (rails, n): both rails alike, or per rail
        lines.append(f"roughness table {x0!r} {dx!r} {heights.shape[1]} {heights.shape[0]}")
        lines += [repr(float(v)) for v in heights.ravel()]
    else:  # a new profile type must be added here and in vehicle_model.c
        raise ValueError(f"the native vehicle has no roughness profile {type(profile).__name__}")
    return sealed(lines)


def guid(text: str) -> str:
    """The GUID: the configuration file's CRC-32 (checked at instantiation)."""
    return f"{{curvetrack-vehicle-{text.rstrip().rsplit(' ', 1)[1]}}}"


def model_description(sc: Scenario, text: str) -> bytes:
    """modelDescription.xml of the native vehicle: the variables of the table
    `vehicle_variables` (whose value references ``native/vehicle_vr.h`` gives the C
    runtime)."""
    root = ET.Element(
        "fmiModelDescription",
        fmiVersion="2.0",
        modelName="TwoAxleVehicle",
        guid=guid(text),
        description=(
            "Two-axle vehicle with Hertz normal and linear lateral wheel-rail contact, native "
            "C runtime. Inputs: rail displacements at the contacts [m]; outputs: contact forces "
            "of the wheels on the rail [N]. Vertical positive downward, lateral positive "
            "outward."
        ),
        generationTool="curvetrack",
        variableNamingConvention="flat",
        numberOfEventIndicators="0",
    )
    add_interfaces(root, VEHICLE_RUNTIME, directional_derivatives=False)
    set_default_experiment(root, step_size=sc.step, stop_time=sc.duration)
    variables = vehicle_rows(sc, "native")
    index = add_model_variables(root, variables)
    add_units(root)
    structure = ET.SubElement(root, "ModelStructure")
    outputs = ET.SubElement(structure, "Outputs")
    for v in variables:
        if v.causality == "output":
            ET.SubElement(outputs, "Unknown", index=str(index[v.name]))
    derivatives = ET.SubElement(structure, "Derivatives")
    for v in variables:
        if v.derivative_of is not None:
            ET.SubElement(derivatives, "Unknown", index=str(index[v.name]))
    add_initial_unknowns(root)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def build_native_vehicle_fmu(sc: Scenario, out: str | Path) -> Path:
    """Write the native vehicle FMU of scenario ``sc`` to ``out`` (``.fmu``), atomically."""
    text = config_text(sc)
    return write_native_fmu(out, VEHICLE_RUNTIME, model_description(sc, text), {CONFIG_FILE: text})
