"""The native TwoAxleVehicle FMU: the vehicle demo's vehicle in C99, no Python at run time.

The same vehicle as the pythonfmu FMU (`vehicle_demo.fmu`): the C runtime in ``native/``
(``vehicle_model.c`` the equations, transcribed operation by operation from `vehicle`,
`two_rail`, `roughness` and `simulator`; ``vehicle_fmi.c`` its variables) on the FMI
plumbing shared with the native CurvedTrack (`fmu_src.native_build`). Same variable names,
value references, units and sign conventions; co-simulation only. ``curvetrack demo
--runtime native`` runs it with the native track, so that the whole co-simulation runs
without Python inside the FMUs: the Python vehicle is what limits a co-simulation once the
track is native (README, Benchmarks).

Resource ``vehicle_config.txt`` (schema ``curvetrack-vehicle/1``, sealed with a CRC-32 that
is part of the GUID)::

    curvetrack-vehicle/1
    rails <1|2>
    substeps <Runge-Kutta substeps per step>
    speed_m_per_s <v>
    lateral_load_N <Y>            quasi-static lateral load per outer wheel
    rail_distance_m <s>
    h_cg_m <h>
    vehicle <13 numbers>          `vehicle.VehicleParams` in its field order
    roughness none | sinusoid <A> <λ> | dipped_joint <depth> <length> <position>
            | table <x0> <dx> <n>   then n lines: the sampled random profile (m)
    crc32 <8 hex digits>
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import fields
from pathlib import Path

from curvetrack_core.channels import rail_channel_names
from fmu_src.description import (
    add_initial_unknowns,
    add_units,
    add_variable,
    set_default_experiment,
)
from fmu_src.model_file import sealed
from fmu_src.native_build import NativeRuntime, source_files_element, write_native_fmu

from .fmu import substeps
from .roughness import DippedJoint, RandomProfile, Sinusoid, profile_from_dict
from .scenario import H_CG, Scenario
from .vehicle import VehicleParams

NATIVE = Path(__file__).resolve().parent / "native"
VEHICLE_RUNTIME = NativeRuntime(
    "TwoAxleVehicle",
    (NATIVE / "vehicle_model.c", NATIVE / "vehicle_fmi.c"),
    (NATIVE / "vehicle_model.h",),
)
CONFIG_FILE = "vehicle_config.txt"
SCHEMA = "curvetrack-vehicle/1"


def config_text(sc: Scenario) -> str:
    """The native vehicle's configuration file for scenario ``sc``."""
    p = sc.vehicle
    lines = [
        SCHEMA,
        f"rails {sc.rails}",
        f"substeps {substeps(sc)}",
        f"speed_m_per_s {float(sc.speed)!r}",
        f"lateral_load_N {float(sc.lateral_load)!r}",
        f"rail_distance_m {float(sc.rail_distance)!r}",
        f"h_cg_m {float(H_CG)!r}",
        "vehicle " + " ".join(repr(float(getattr(p, f.name))) for f in fields(VehicleParams)),
    ]
    profile = profile_from_dict(sc.roughness, sc.track_length)
    if profile is None:
        lines.append("roughness none")
    elif isinstance(profile, Sinusoid):
        lines.append(f"roughness sinusoid {profile.amplitude!r} {profile.wavelength!r}")
    elif isinstance(profile, DippedJoint):
        lines.append(
            f"roughness dipped_joint {profile.depth!r} {profile.length!r} {profile.position!r}"
        )
    elif isinstance(profile, RandomProfile):
        x0, dx, heights = profile.samples()
        lines.append(f"roughness table {x0!r} {dx!r} {heights.size}")
        lines += [repr(float(v)) for v in heights]
    else:  # a new profile type must be added here and in vehicle_model.c
        raise ValueError(f"the native vehicle has no roughness profile {type(profile).__name__}")
    return sealed(lines)


def guid(text: str) -> str:
    """The GUID: the configuration file's CRC-32 (checked at instantiation)."""
    return f"{{curvetrack-vehicle-{text.rstrip().rsplit(' ', 1)[1]}}}"


def model_description(sc: Scenario, text: str) -> bytes:
    """modelDescription.xml of the native vehicle (variables as in ``native/vehicle_fmi.c``,
    named as the pythonfmu vehicle's)."""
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
    cs = ET.SubElement(
        root,
        "CoSimulation",
        modelIdentifier=VEHICLE_RUNTIME.model_identifier,
        canHandleVariableCommunicationStepSize="true",
        canGetAndSetFMUstate="true",
        canSerializeFMUstate="true",
        canNotUseMemoryManagementFunctions="true",
    )
    source_files_element(cs, VEHICLE_RUNTIME)
    set_default_experiment(root, step_size=sc.step, stop_time=sc.duration)
    mv = ET.SubElement(root, "ModelVariables")
    chans = rail_channel_names(sc.rails)
    out = dict(causality="output", variability="continuous", initial="calculated")

    def sign(c):
        return "positive downward" if "vertical" in c else "positive outward"

    vr = 0

    def var(name, desc, **kw):
        nonlocal vr
        add_variable(mv, name, desc, vr=vr, **kw)
        vr += 1

    for c in chans:
        var(
            f"rail_disp_{c}",
            f"Rail displacement {c} [m], {sign(c)}",
            causality="input",
            variability="continuous",
            start="0.0",
        )
    for c in chans:
        var(f"force_{c}", f"Contact force {c} of the wheel on the rail [N], {sign(c)}", **out)
    for c in chans:
        var(f"dforce_{c}_ddisp", f"d(force_{c})/d(rail_disp_{c}) [N/m]", **out)
    wheels = [c for c in chans if "vertical" in c]
    for c in wheels:
        var(f"wheel_disp_{c}", f"Wheel displacement {c} [m], positive downward", **out)
    for c in wheels:
        var(
            f"roughness_{c.replace('vertical_', '')}",
            f"Rail roughness under wheel {c} [m], positive downward (a dip)",
            **out,
        )
    calc = dict(causality="calculatedParameter", variability="fixed", initial="calculated")
    var("speed_m_per_s", "Vehicle speed [m/s]", **calc)
    var("static_wheel_load_N", "Static wheel load [N]", **calc)
    var("lateral_load_N", "Quasi-static lateral wheel load from cant deficiency [N]", **calc)
    add_units(root)
    structure = ET.SubElement(root, "ModelStructure")
    outputs = ET.SubElement(structure, "Outputs")
    for i, sv in enumerate(mv, start=1):
        if sv.get("causality") == "output":
            ET.SubElement(outputs, "Unknown", index=str(i))
    add_initial_unknowns(root)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def build_native_vehicle_fmu(sc: Scenario, out: str | Path) -> Path:
    """Write the native vehicle FMU of scenario ``sc`` to ``out`` (``.fmu``), atomically."""
    text = config_text(sc)
    return write_native_fmu(out, VEHICLE_RUNTIME, model_description(sc, text), {CONFIG_FILE: text})
