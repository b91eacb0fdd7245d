"""The `Track` fields: SI unit and meaning of each, in declaration order.

Standard library only: besides `params`, the CurvedTrack FMU's variable table
(`fmu_src.track_variables`) reads it to declare every numeric field of its build as a
calculated parameter ``track_<field>`` with its unit.

Units are written as in messages and TOML comments (``"N s/m"``, ``"m^4"``; ``"1"`` for a
pure number, ``""`` for text); `fmi_unit` gives the FMI spelling.
"""

from __future__ import annotations

TRACK_FIELDS: dict[str, tuple[str, str]] = {
    "E": ("Pa", "Young's modulus of the rail"),
    "G": ("Pa", "shear modulus of the rail"),
    "A": ("m^2", "cross-sectional area of the rail"),
    "Ix": ("m^4", "second moment of area of the rail for vertical bending"),
    "Iy": ("m^4", "second moment of area of the rail for lateral bending"),
    "Id": ("m^4", "torsional constant of the rail"),
    "I0": ("m^4", "polar moment of area of the rail (torsional inertia)"),
    "kappa_vertical": ("1", "shear factor of vertical bending"),
    "kappa_lateral": ("1", "shear factor of lateral bending"),
    "eta": ("1", "rail loss factor"),
    "rho": ("kg/m^3", "rail density"),
    "kv": ("N/m", "vertical fastener (pad) stiffness per support"),
    "cv": ("N s/m", "vertical fastener damping per support"),
    "kh": ("N/m", "lateral fastener stiffness per support"),
    "ch": ("N s/m", "lateral fastener damping per support"),
    "kz": ("N/m", "axial fastener stiffness per support"),
    "cz": ("N s/m", "axial fastener damping per support"),
    "kr": ("N m/rad", "torsional fastener stiffness per support"),
    "cr": ("N m s/rad", "torsional fastener damping per support"),
    "L": ("m", "fastener (support) spacing"),
    "R": ("m", "radius of curvature (1e300: straight)"),
    "h1": ("m", "height of the lateral load point B above the rail's centroid"),
    "b": ("m", "lateral offset of the vertical load point A from the head centreline"),
    "support": ("", "discrete or continuous support"),
    "ms": ("kg", "sleeper (or slab) mass per support; 0: no second layer"),
    "Is": ("kg m^2", "sleeper rotary inertia about the rail axis per support"),
    "kbv": ("N/m", "vertical ballast (isolator) stiffness per support"),
    "cbv": ("N s/m", "vertical ballast damping per support"),
    "kbh": ("N/m", "lateral ballast stiffness per support"),
    "cbh": ("N s/m", "lateral ballast damping per support"),
    "kbz": ("N/m", "axial ballast stiffness per support"),
    "cbz": ("N s/m", "axial ballast damping per support"),
    "kbr": ("N m/rad", "rotational ballast stiffness per support"),
    "cbr": ("N m s/rad", "rotational ballast damping per support"),
}


def fmi_unit(unit: str) -> str:
    """The FMI spelling of a field unit: ``"N s/m"`` → ``"N.s/m"``, ``"m^4"`` → ``"m4"``,
    ``"1"`` → ``"-"`` (a pure number)."""
    return "-" if unit in ("1", "") else unit.replace(" ", ".").replace("^", "")


def track_parameter(field: str) -> tuple[str, str]:
    """Name and description (unit in brackets) of the FMU's calculated parameter for the
    `Track` field ``field``."""
    unit, meaning = TRACK_FIELDS[field]
    return f"track_{field}", f"Track: {meaning} [{fmi_unit(unit)}]; fixed by the build"
