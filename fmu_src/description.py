"""modelDescription.xml metadata shared by every FMU of the project: units and the default
experiment.

Every Real variable of our FMUs states its unit in its description, in brackets (``"... [N],
positive downward"``; ``[-]`` for a pure number). `add_units` turns that into the variable's
``unit`` attribute and declares the units used in ``<UnitDefinitions>``, so the unit a tool
shows and the one the description states cannot disagree; a description without a known
unit is a build error. The pythonfmu runtime cannot write units itself, so
`fmu_src.packaging` applies this to the description pythonfmu generates; the native runtime
applies it to its own.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

#: Recommended communication step of the CurvedTrack FMU (s): the harmonic accuracy table of
#: the README holds at it.
TRACK_STEP = 2e-5

#: SI units used by the FMUs, with their exponents of the SI base units.
UNITS: dict[str, dict[str, str]] = {
    "N": {"kg": "1", "m": "1", "s": "-2"},
    "m": {"m": "1"},
    "s": {"s": "1"},
    "m/s": {"m": "1", "s": "-1"},
    "m/N": {"kg": "-1", "s": "2"},
    "N/m": {"kg": "1", "s": "-2"},
    "N.s": {"kg": "1", "m": "1", "s": "-1"},
    # The build's track parameters (`curvetrack_core.fields`).
    "Pa": {"kg": "1", "m": "-1", "s": "-2"},
    "m2": {"m": "2"},
    "m4": {"m": "4"},
    "kg": {"kg": "1"},
    "kg/m3": {"kg": "1", "m": "-3"},
    "kg.m2": {"kg": "1", "m": "2"},
    "N.s/m": {"kg": "1", "s": "-1"},
    "N.m/rad": {"kg": "1", "m": "2", "s": "-2", "rad": "-1"},
    "N.m.s/rad": {"kg": "1", "m": "2", "s": "-1", "rad": "-1"},
    "m/s2": {"m": "1", "s": "-2"},
    "rad": {"rad": "1"},
    "rad/s": {"rad": "1", "s": "-1"},
    "rad/s2": {"rad": "1", "s": "-2"},
}
DIMENSIONLESS = "-"
_BRACKETS = re.compile(r"\[([^\[\]]+)\]")

# Order of the children of fmiModelDescription in the FMI 2.0 schema.
_ORDER = [
    "ModelExchange",
    "CoSimulation",
    "UnitDefinitions",
    "TypeDefinitions",
    "LogCategories",
    "DefaultExperiment",
    "VendorAnnotations",
    "ModelVariables",
    "ModelStructure",
]


def unit_of(name: str, description: str) -> str | None:
    """The unit stated in ``description`` (None for ``[-]``); ValueError if it states none
    or more than one."""
    found = {u for u in _BRACKETS.findall(description) if u in UNITS or u == DIMENSIONLESS}
    if len(found) != 1:
        raise ValueError(
            f"the description of variable {name!r} must state exactly one unit in brackets "
            f"(one of {sorted(UNITS)} or [-]); it reads {description!r}"
        )
    unit = found.pop()
    return None if unit == DIMENSIONLESS else unit


def _insert(root: ET.Element, element: ET.Element) -> None:
    rank = _ORDER.index(element.tag)
    for old in root.findall(element.tag):
        root.remove(old)
    at = len(root)
    for i, child in enumerate(root):
        if child.tag in _ORDER and _ORDER.index(child.tag) > rank:
            at = i
            break
    root.insert(at, element)


def add_units(root: ET.Element) -> None:
    """Give every Real variable of the modelDescription ``root`` the unit its description
    states, and declare the units used in ``<UnitDefinitions>``."""
    used: set[str] = set()
    for sv in root.iter("ScalarVariable"):
        real = sv.find("Real")
        if real is None:
            continue
        unit = unit_of(sv.get("name", "?"), sv.get("description", ""))
        if unit is not None:
            real.set("unit", unit)
            used.add(unit)
    defs = ET.Element("UnitDefinitions")
    for name in sorted(used):
        ET.SubElement(ET.SubElement(defs, "Unit", name=name), "BaseUnit", UNITS[name])
    _insert(root, defs)


def set_default_experiment(root: ET.Element, *, step_size: float, stop_time: float) -> None:
    """Set ``<DefaultExperiment>`` (start 0 s) of the modelDescription ``root``."""
    if not (step_size > 0 and stop_time > 0):
        raise ValueError(f"step_size and stop_time must be > 0 s, got {step_size}, {stop_time}")
    _insert(
        root,
        ET.Element(
            "DefaultExperiment",
            startTime="0.0",
            stopTime=repr(float(stop_time)),
            stepSize=repr(float(step_size)),
        ),
    )


def add_variable(
    variables: ET.Element,
    name: str,
    description: str,
    *,
    vr: int,
    causality: str,
    variability: str,
    initial: str | None = None,
    start: str | None = None,
    derivative: int | None = None,
    kind: str = "Real",
) -> int:
    """Append a ``<ScalarVariable>`` to ``<ModelVariables>`` ``variables``; returns its
    1-based index (what ``<ModelStructure>`` refers to)."""
    attrs = dict(
        name=name,
        valueReference=str(vr),
        description=description,
        causality=causality,
        variability=variability,
    )
    if initial:
        attrs["initial"] = initial
    sv = ET.SubElement(variables, "ScalarVariable", attrs)
    t = {}
    if start is not None:
        t["start"] = start
    if derivative is not None:
        t["derivative"] = str(derivative)
    ET.SubElement(sv, kind, t)
    return len(variables)


def add_initial_unknowns(root: ET.Element) -> None:
    """List in ``<ModelStructure><InitialUnknowns>`` what FMI 2.0 requires there (section
    2.2.8): calculated parameters, and outputs, continuous states and state derivatives whose
    initial value is calculated or approx (without dependencies, i.e. depending on
    everything). Replaces an existing list."""
    structure = root.find("ModelStructure")
    if structure is None:
        structure = ET.SubElement(root, "ModelStructure")
    variables = list(root.iter("ScalarVariable"))
    derivative_of = {
        int(real.get("derivative"))
        for sv in variables
        for real in sv.iter("Real")
        if real.get("derivative")
    }
    unknowns = []
    for i, sv in enumerate(variables, start=1):
        causality, initial = sv.get("causality", "local"), sv.get("initial")
        continuous = i in derivative_of or any(r.get("derivative") for r in sv.iter("Real"))
        if causality == "calculatedParameter" or (
            (causality == "output" or continuous) and initial in ("approx", "calculated", None)
        ):
            unknowns.append(i)
    for old in structure.findall("InitialUnknowns"):
        structure.remove(old)
    if unknowns:
        el = ET.SubElement(structure, "InitialUnknowns")
        for i in unknowns:
            ET.SubElement(el, "Unknown", index=str(i))


def complete(xml: bytes, *, step_size: float, stop_time: float) -> bytes:
    """``xml`` (a modelDescription.xml) with units, a default experiment and the initial
    unknowns added."""
    root = ET.fromstring(xml)
    add_units(root)
    set_default_experiment(root, step_size=step_size, stop_time=stop_time)
    add_initial_unknowns(root)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)
