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


#: The native model's continuous states (model exchange), in the order of
#: `vehicle_runtime.vehicle.VehicleModel` (one rail) and `vehicle_runtime.two_rail` (two):
#: (name, unit, meaning).
_BODY_ONE_RAIL = [
    ("z_c", "m", "bounce of the car body"),
    ("theta", "rad", "pitch of the car body"),
    ("z_1", "m", "vertical displacement of wheel 1"),
    ("z_2", "m", "vertical displacement of wheel 2"),
    ("y_1", "m", "lateral displacement of wheel 1"),
    ("y_2", "m", "lateral displacement of wheel 2"),
]
_BODY_TWO_RAILS = [
    ("z_c", "m", "bounce of the car body"),
    ("theta", "rad", "pitch of the car body"),
    ("psi", "rad", "roll of the car body"),
    ("z_1", "m", "vertical displacement of axle 1"),
    ("phi_1", "rad", "roll of axle 1"),
    ("z_2", "m", "vertical displacement of axle 2"),
    ("phi_2", "rad", "roll of axle 2"),
    ("y_1", "m", "lateral displacement of axle 1"),
    ("y_2", "m", "lateral displacement of axle 2"),
]


def state_table(rails: int) -> list[tuple[str, str, str]]:
    """(name, unit, meaning) of the vehicle's continuous states on ``rails`` rails: the
    body and wheel coordinates (down and outward positive), their rates, then the lateral
    creep states of the wheels."""
    body = _BODY_ONE_RAIL if rails == 1 else _BODY_TWO_RAILS
    rates = [(f"v_{n}", f"{u}/s", f"rate of the {m}") for n, u, m in body]
    wheels = ["1", "2"] if rails == 1 else ["outer_1", "outer_2", "inner_1", "inner_2"]
    creep = [(f"creep_{w}", "m", f"lateral creep displacement of wheel {w}") for w in wheels]
    return body + rates + creep


def _states(sc: Scenario) -> list[Element]:
    return [
        Element(f"state_{n}", f"Vehicle state: {meaning} [{unit}]")
        for n, unit, meaning in state_table(sc.rails)
    ]


def _per_second(unit: str) -> str:
    return unit[:-2] + "/s2" if unit.endswith("/s") else unit + "/s"


def _derivatives(sc: Scenario) -> list[Element]:
    return [
        Element(f"der(state_{n})", f"Time derivative of the {meaning} [{_per_second(unit)}]")
        for n, unit, meaning in state_table(sc.rails)
    ]


_OUT = dict(causality="output", variability="continuous", initial="calculated")
_LOCAL = dict(
    causality="local", variability="continuous", initial="calculated", runtimes=("native",)
)

TWO_AXLE_VEHICLE = ModelTable(
    model="TwoAxleVehicle",
    prefix="vm",
    sizes={
        "n": "channels: 4 per rail (vertical and lateral of two wheels)",
        "n_x": "continuous states (native model exchange): 14 on one rail, 22 on two",
    },
    sizes_of=lambda sc: {"n": len(_channels(sc)), "n_x": len(state_table(sc.rails))},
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
        Group("state", "n_x", elements=_states, **_LOCAL),
        Group("derivative", "n_x", elements=_derivatives, derivative_of="state", **_LOCAL),
    ),
)


def vehicle_rows(sc: Scenario, runtime: str = "native") -> list[Variable]:
    """The TwoAxleVehicle variables of scenario ``sc`` in ``runtime``."""
    return rows(TWO_AXLE_VEHICLE, sc, runtime)


#: The C header of the table's value references, included by ``native/vehicle_fmi.c``.
HEADER = Path(__file__).resolve().parent / "native" / "vehicle_vr.h"

if __name__ == "__main__":  # `make headers`
    print(write_header(TWO_AXLE_VEHICLE, "vehicle_demo/vehicle_variables.py", HEADER))
