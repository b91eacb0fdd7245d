"""FMI 2.0 co-simulation slave ``TwoAxleVehicle`` (built with pythonfmu).

Runs with Python, numpy and the pythonfmu runtime only. Resources: ``vehicle_config.json``
(vehicle parameters, speed, curving load, roughness, number of rails) and the runtime
package ``curvetrack_vehicle_runtime`` (``vehicle``, ``two_rail``, ``roughness``,
``simulator`` and ``channels``); this class is the FMI layer over
``simulator.VehicleSimulator``.

Inputs are the rail displacements at the contacts; outputs are the contact forces of the
wheels on the rail and their derivatives with respect to the rail displacements, for an
implicit contact solve by the master (see `vehicle_demo.master`). Vertical positive
downward, lateral positive outward. Channel names are those of
``channels.rail_channel_names``.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status

CONFIG_FILE = "vehicle_config.json"


def _import_runtime(resources: Path):
    if str(resources) not in sys.path:
        sys.path.insert(0, str(resources))
    from curvetrack_vehicle_runtime import channels, simulator  # noqa: PLC0415 - FMU resources

    return channels, simulator


class TwoAxleVehicle(Fmi2Slave):
    """Two-axle metro vehicle on one or both rails, Hertz and linear lateral contact."""

    author = "curvetrack"
    description = (
        "Two-axle vehicle with Hertz normal and linear lateral wheel-rail contact. "
        "Inputs: rail displacements at the contacts [m]; outputs: contact forces of the wheels "
        "on the rail [N]. Vertical positive downward, lateral positive outward."
    )

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        res = Path(self.resources)
        channels, simulator = _import_runtime(res)
        path = res / CONFIG_FILE
        try:
            cfg = json.loads(path.read_text(encoding="utf-8"))
            self._sim = simulator.VehicleSimulator(cfg)
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise RuntimeError(f"TwoAxleVehicle: resource {path} is invalid: {exc}") from None
        params = self._sim.params
        rails = self._sim.rails
        chans = channels.rail_channel_names(rails)
        n = len(chans)
        self._n = n
        self._names = []

        def real(name, causality, description, **kw):
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=causality, description=description, **kw))
            self._names.append(name)

        def unit(c):
            return "positive downward" if "vertical" in c else "positive outward"

        for c in chans:
            real(f"rail_disp_{c}", Fmi2Causality.input, f"Rail displacement {c} [m], {unit(c)}")
        out = dict(variability=Fmi2Variability.continuous, initial=Fmi2Initial.exact)
        for c in chans:
            real(
                f"force_{c}",
                Fmi2Causality.output,
                f"Contact force {c} of the wheel on the rail [N], {unit(c)}",
                **out,
            )
        for c in chans:
            real(
                f"dforce_{c}_ddisp",
                Fmi2Causality.output,
                f"d(force_{c})/d(rail_disp_{c}) [N/m]",
                **out,
            )
        wheels = [c for c in chans if "vertical" in c]
        for c in wheels:
            real(
                f"wheel_disp_{c}",
                Fmi2Causality.output,
                f"Wheel displacement {c} [m], positive downward",
                **out,
            )
        for c in wheels:
            real(
                f"roughness_{c.replace('vertical_', '')}",
                Fmi2Causality.output,
                f"Rail roughness under wheel {c} [m], positive downward (a dip)",
                **out,
            )
        fixed = dict(variability=Fmi2Variability.fixed, initial=Fmi2Initial.exact)
        real("speed_m_per_s", Fmi2Causality.parameter, "Vehicle speed [m/s]", **fixed)
        real("static_wheel_load_N", Fmi2Causality.parameter, "Static wheel load [N]", **fixed)
        real(
            "lateral_load_N",
            Fmi2Causality.parameter,
            "Quasi-static lateral wheel load from cant deficiency [N]",
            **fixed,
        )
        self.speed_m_per_s = self._sim.speed
        self.static_wheel_load_N = params.static_wheel_load
        self.lateral_load_N = self._sim.lateral_load
        self._index = {vr: self._names.index(v.name) for vr, v in self.vars.items()}
        self._values = [getattr(self, name) for name in self._names]
        self._n_out = 3 * n  # forces, derivatives, then wheel displacements and roughness
        self._first_parameter = n + 3 * n
        self._initializing = True

    # ------------------------------------------------------------------ variables
    def get_real(self, vrs):
        sim = self._sim
        if self._initializing:
            sim.start()  # outputs read during initialisation show the equilibrium
        v = self._values
        n = self._n
        v[n : n + self._n_out] = sim.outputs()
        return [v[self._index[vr]] for vr in vrs]

    def set_real(self, vrs, values):
        n = self._n
        for vr, value in zip(vrs, values, strict=True):
            k = self._index[vr]
            if k >= n:
                if k >= self._first_parameter and value == self._values[k]:
                    continue
                self.log(f"TwoAxleVehicle: {self._names[k]} cannot be set", Fmi2Status.error)
                raise ValueError(f"{self._names[k]} cannot be set")
            if not math.isfinite(value):
                self.log(
                    f"TwoAxleVehicle: input {self._names[k]} = {value} is not finite",
                    Fmi2Status.error,
                )
                raise ValueError(f"{self._names[k]} is not finite")
            self._values[k] = value
        self._sim.set_rail(self._values[:n])

    # ------------------------------------------------------------------ protocol
    def exit_initialization_mode(self):
        self._sim.start()
        self._initializing = False

    def do_step(self, current_time, step_size):
        try:
            self._sim.step(current_time, step_size)
        except ValueError as exc:  # e.g. the roughness profile ends
            self.log(
                f"TwoAxleVehicle: step at t = {current_time} s failed: {exc}", Fmi2Status.error
            )
            return False
        return True

    # ------------------------------------------------------------------ FMU state
    def _get_fmu_state(self):
        return {"sim": self._sim.get_state(), "initializing": self._initializing}

    def _set_fmu_state(self, state):
        self._sim.set_state(state["sim"])
        self._initializing = bool(state.get("initializing", False))
