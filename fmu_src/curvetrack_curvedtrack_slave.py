"""FMI 2.0 co-simulation slave ``CurvedTrack`` (built with pythonfmu): the model's part.

Runs inside the FMU with only Python, numpy and the pythonfmu runtime; it never imports
curvetrack_core. The FMU's resources hold ``curvetrack_model.txt`` (the fitted model and the
build, `fmu_src.track_runtime.model_file`), ``variables.json`` (the variables, generated from
`fmu_src.track_variables`) and the runtime package ``curvetrack_track_runtime``: ``protocol``
(the FMI protocol, `fmu_src.protocol`) and ``model`` (`fmu_src.track_runtime`).

Signs: vertical force and displacement positive downward, lateral positive outward (away
from the curve centre); forces are those of the wheels on the rail. Master protocol: at
each communication point set the forces, read the outputs (they include the direct
feedthrough of the forces just set), then call doStep. The force is taken to vary
linearly between communication points.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from curvetrack_track_runtime.model import local, model_file
from curvetrack_track_runtime.protocol.slave import TableSlave, read_resource

MODEL_FILE = "curvetrack_model.txt"


class CurvedTrack(TableSlave):
    """Curved railway track seen from n wheel–rail contact points."""

    author = "curvetrack"
    description = (
        "Curved railway track receptance at wheel-rail contact points (periodic-structure "
        "model, causal passive rational fit). Inputs: wheel forces on the rail [N]; outputs: "
        "rail-head displacements [m] and velocities [m/s]. Vertical positive downward, "
        "lateral positive outward (away from the curve centre)."
    )
    model_name = "CurvedTrack"
    input_unit = "N"

    def load(self, resources: Path) -> None:
        path = resources / MODEL_FILE
        text = read_resource(path)
        try:
            build = model_file.read_model(text)
        except ValueError as exc:
            raise ValueError(f"resource {path}: {exc}") from None
        self._speed = build.get("speed_m_per_s")  # None: contacts at fixed positions
        self._stepper = local.track_stepper(build)
        self._supports = bool(build.get("changed_supports"))
        if 2 * len(build["contacts_m"]) != self._stepper.m:
            raise ValueError(f"resource {path}: contacts do not match channels")

    def _start_state(self, u: np.ndarray) -> None:
        self._stepper.reset(u if self.start_in_equilibrium else None)

    def outputs(self, u: np.ndarray, initializing: bool) -> np.ndarray:
        st = self._stepper
        if initializing:
            self._start_state(u)  # outputs read during initialisation show the start
        st.set_input(u)
        y, vel = st.outputs()
        parts = [y, vel, st.compliance().ravel()]
        if self._speed is not None:
            parts.append([self._speed * st.t])
        if self._supports:
            parts.append(st.support_forces())
        return np.concatenate(parts)

    def start(self, u: np.ndarray) -> None:
        self._start_state(u)

    def step(self, current_time: float, step_size: float, u: np.ndarray) -> str | None:
        self._stepper.set_input(u)  # the force at the start of this interval
        self._stepper.step(step_size)
        return None

    def model_state(self) -> dict:
        return self._stepper.get_state()

    def set_model_state(self, state: dict) -> None:
        self._stepper.set_state(state)
