"""FMI 2.0 co-simulation slave ``TwoAxleVehicle`` (built with pythonfmu): the model's part.

Runs with Python, numpy and the pythonfmu runtime only. Resources: ``vehicle_config.json``
(vehicle parameters, speed, curving load, roughness, number of rails), ``variables.json``
(generated from `vehicle_demo.vehicle_variables`) and the runtime package
``curvetrack_vehicle_runtime``: ``protocol`` (the FMI protocol, `fmu_src.protocol`) and
``model`` (`vehicle_demo.vehicle_runtime`); this class is the FMI face of
``simulator.VehicleSimulator``.

Inputs are the rail displacements at the contacts; outputs are the contact forces of the
wheels on the rail and their derivatives with respect to the rail displacements, for an
implicit contact solve by the master (see `vehicle_demo.master`). Vertical positive
downward, lateral positive outward.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from curvetrack_vehicle_runtime.model import simulator
from curvetrack_vehicle_runtime.protocol.slave import TableSlave, read_resource

CONFIG_FILE = "vehicle_config.json"


class TwoAxleVehicle(TableSlave):
    """Two-axle metro vehicle on one or both rails, Hertz and linear lateral contact."""

    author = "curvetrack"
    description = (
        "Two-axle vehicle with Hertz normal and linear lateral wheel-rail contact. "
        "Inputs: rail displacements at the contacts [m]; outputs: contact forces of the wheels "
        "on the rail [N]. Vertical positive downward, lateral positive outward."
    )
    model_name = "TwoAxleVehicle"
    input_unit = "m"

    def load(self, resources: Path) -> None:
        path = resources / CONFIG_FILE
        text = read_resource(path)
        try:
            self._sim = simulator.VehicleSimulator(json.loads(text))
        except (ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"resource {path}: {exc}") from None

    def inputs_set(self, u: np.ndarray) -> None:
        self._sim.set_rail(u)

    def outputs(self, u: np.ndarray, initializing: bool) -> np.ndarray:
        if initializing:
            self._sim.start()  # outputs read during initialisation show the equilibrium
        return np.asarray(self._sim.outputs(), dtype=float)

    def start(self, u: np.ndarray) -> None:
        self._sim.start()

    def step(self, current_time: float, step_size: float, u: np.ndarray) -> str | None:
        try:
            self._sim.step(current_time, step_size)  # leaves the state unchanged on failure
        except (ValueError, ArithmeticError) as exc:  # e.g. the roughness profile ends
            return f"step at t = {current_time} s failed: {exc}"
        return None

    def model_state(self) -> dict:
        return self._sim.get_state()

    def set_model_state(self, state: dict) -> None:
        self._sim.set_state(state)
