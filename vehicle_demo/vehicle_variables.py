"""The variable table of the TwoAxleVehicle FMU: the one place its variables are written.

Both runtimes are generated from it (`fmu_src.variables`): the pythonfmu registration, the
native modelDescription.xml and ``native/vehicle_vr.h``. A build is a scenario
(`scenario.Scenario`). Inputs are the rail displacements at the contacts; outputs the
contact forces of the wheels on the rail and their derivatives with respect to the rail
displacements (for an implicit contact solve by the master, `vehicle_demo.master`).
Vertical positive downward, lateral positive outward.
"""

from __future__ import annotations

from pathlib import Path

from curvetrack_core.channels import rail_channel_names
from fmu_src.variables import Element, Group, ModelTable, Variable, rows, write_header

from .scenario import Scenario


def _sign(c: str) -> str:
    return "positive downward" if "vertical" in c else "positive outward"


def _channels(sc: Scenario) -> list[str]:
    return rail_channel_names(sc.rails)


def _wheels(sc: Scenario) -> list[str]:
    return [c for c in _channels(sc) if "vertical" in c]


def _rail_disp(sc: Scenario) -> list[Element]:
    return [
        Element(f"rail_disp_{c}", f"Rail displacement {c} [m], {_sign(c)}", start="0.0")
        for c in _channels(sc)
    ]


def _forces(sc: Scenario) -> list[Element]:
    return [
        Element(f"force_{c}", f"Contact force {c} of the wheel on the rail [N], {_sign(c)}")
        for c in _channels(sc)
    ]


def _dforce(sc: Scenario) -> list[Element]:
    return [
        Element(f"dforce_{c}_ddisp", f"d(force_{c})/d(rail_disp_{c}) [N/m]") for c in _channels(sc)
    ]


def _wheel_disp(sc: Scenario) -> list[Element]:
    return [
        Element(f"wheel_disp_{c}", f"Wheel displacement {c} [m], positive downward")
        for c in _wheels(sc)
    ]


def _roughness(sc: Scenario) -> list[Element]:
    return [
        Element(
            f"roughness_{c.replace('vertical_', '')}",
            f"Rail roughness under wheel {c} [m], positive downward (a dip)",
        )
        for c in _wheels(sc)
    ]


def _parameters(sc: Scenario) -> list[Element]:
    return [
        Element("speed_m_per_s", "Vehicle speed [m/s]", value=float(sc.speed)),
        Element(
            "static_wheel_load_N",
            "Static wheel load [N]",
            value=float(sc.vehicle.static_wheel_load),
        ),
        Element(
            "lateral_load_N",
            "Quasi-static lateral wheel load from cant deficiency [N]",
            value=float(sc.lateral_load),
        ),
    ]


_OUT = dict(causality="output", variability="continuous", initial="calculated")

TWO_AXLE_VEHICLE = ModelTable(
    model="TwoAxleVehicle",
    prefix="vm",
    sizes={"n": "channels: 4 per rail (vertical and lateral of two wheels)"},
    sizes_of=lambda sc: {"n": len(_channels(sc))},
    groups=(
        Group("rail_disp", "n", "input", "continuous", _rail_disp),
        Group("force", "n", elements=_forces, **_OUT),
        Group("dforce", "n", elements=_dforce, **_OUT),
        Group("wheel_disp", "n/2", elements=_wheel_disp, **_OUT),
        Group("roughness", "n/2", elements=_roughness, **_OUT),
        Group(
            "parameter",
            "3",
            "calculatedParameter",
            "fixed",
            _parameters,
            initial="calculated",
        ),
    ),
)


def vehicle_rows(sc: Scenario, runtime: str = "native") -> list[Variable]:
    """The TwoAxleVehicle variables of scenario ``sc`` in ``runtime``."""
    return rows(TWO_AXLE_VEHICLE, sc, runtime)


#: The C header of the table's value references, included by ``native/vehicle_fmi.c``.
HEADER = Path(__file__).resolve().parent / "native" / "vehicle_vr.h"

if __name__ == "__main__":  # `make headers`
    print(write_header(TWO_AXLE_VEHICLE, "vehicle_demo/vehicle_variables.py", HEADER))
