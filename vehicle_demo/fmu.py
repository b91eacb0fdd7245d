"""Build the TwoAxleVehicle FMU (FMI 2.0 co-simulation, pythonfmu) for a scenario.

Resources: ``vehicle_config.json`` (vehicle parameters, speed, quasi-static lateral load,
roughness description and the synthesised track length), ``variables.json`` (from the
table `vehicle_variables`), the runtime package ``curvetrack_vehicle_runtime`` (the folders
`fmu_src.protocol` and `vehicle_runtime`, numpy-only) and the slave module
``curvetrack_vehicle_slave.py``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import fmu_src.protocol
from fmu_src.packaging import build_pythonfmu
from fmu_src.variables import VARIABLES_FILE, rows_json

from .scenario import H_CG, Scenario
from .vehicle_variables import vehicle_rows

HERE = Path(__file__).resolve().parent
SLAVE = HERE / "curvetrack_vehicle_slave.py"
#: The FMU's runtime package (see `fmu_src.packaging`) and the folders it is made of.
RUNTIME_PACKAGE = "curvetrack_vehicle_runtime"
RUNTIME_FOLDERS = {
    "protocol": Path(fmu_src.protocol.__file__).parent,
    "model": HERE / "vehicle_runtime",
}
CONFIG_FILE = "vehicle_config.json"


def vehicle_config(sc: Scenario) -> dict:
    """The JSON configuration stored in the vehicle FMU."""
    return {
        "vehicle": sc.vehicle.as_dict(),
        "speed": sc.speed,
        "lateral_load": sc.lateral_load,
        "roughness": sc.fmu_roughness(),
        "track_length": sc.track_length,
        "rails": sc.rails,
        "rail_distance": sc.rail_distance,
        "h_cg": H_CG,
        "substep_rate_per_s": substep_rate(sc),
    }


def substep_rate(sc: Scenario) -> float:
    """The vehicle's fastest rate |λ| (1/s): the lateral creep relaxation k_yc v/f22 or
    the Hertz contact on the unsprung mass √(k_H/m_w). A communication step h is taken in
    ⌈h |λ|⌉ Runge–Kutta substeps (`vehicle_runtime.simulator.substeps`), so |λ h_sub| ≤ 1,
    inside RK4's stability region, whatever step the host chooses."""
    p = sc.vehicle
    return max(
        p.k_lateral_contact * sc.speed / p.f22,
        math.sqrt(p.linear_contact_stiffness() / p.unsprung_mass),
    )


def build_vehicle_fmu(sc: Scenario, out: str | Path) -> Path:
    """Write the vehicle FMU of scenario ``sc`` to ``out`` (``.fmu``)."""
    return build_pythonfmu(
        SLAVE,
        out,
        package=RUNTIME_PACKAGE,
        folders=RUNTIME_FOLDERS,
        data={
            CONFIG_FILE: json.dumps(vehicle_config(sc)),
            VARIABLES_FILE: rows_json(vehicle_rows(sc, "pythonfmu")),
        },
        canGetAndSetFMUstate=True,
        canSerializeFMUstate=True,
        canHandleVariableCommunicationStepSize=True,
        step_size=sc.step,
        stop_time=sc.duration,
    )
