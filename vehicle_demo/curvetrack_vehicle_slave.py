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

Refused calls never raise through pythonfmu (see ``guard.Guard``): they change nothing,
log the reason at error level, and the next doStep returns fmi2Discard until valid inputs
are set.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status

CONFIG_FILE = "vehicle_config.json"


def _import_runtime(resources: Path):
    if str(resources) not in sys.path:
        sys.path.insert(0, str(resources))
    from curvetrack_vehicle_runtime import (  # noqa: PLC0415 - FMU resources
        channels,
        guard,
        simulator,
    )

    return channels, guard, simulator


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
        channels, guard, simulator = _import_runtime(res)
        self._guard = guard.Guard("TwoAxleVehicle", lambda msg: self.log(msg, Fmi2Status.error))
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
        fixed = dict(variability=Fmi2Variability.fixed, initial=Fmi2Initial.calculated)
        calc = Fmi2Causality.calculatedParameter
        real("speed_m_per_s", calc, "Vehicle speed [m/s]", **fixed)
        real("static_wheel_load_N", calc, "Static wheel load [N]", **fixed)
        real(
            "lateral_load_N",
            calc,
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

    # ------------------------------------------------------------------ variables
    def get_real(self, vrs):
        if not self._guard.known(vrs, self._index, "Real"):
            return [0.0] * len(vrs)
        sim = self._sim
        if self._guard.initializing:
            sim.start()  # outputs read during initialisation show the equilibrium
        v = self._values
        n = self._n
        v[n : n + self._n_out] = sim.outputs()
        return [v[self._index[vr]] for vr in vrs]

    def set_real(self, vrs, values):
        updates = self._guard.real_updates(
            vrs,
            values,
            names=self._names,
            index=self._index,
            n_inputs=self._n,
            first_parameter=self._first_parameter,
            current=self._values,
            input_unit="m",
        )
        if updates is None:
            return
        for k, value in updates:
            self._values[k] = value
        self._guard.accept()
        self._sim.set_rail(self._values[: self._n])

    def get_integer(self, vrs):
        self._guard.known(vrs, {}, "Integer")
        return [0] * len(vrs)

    def set_integer(self, vrs, values):
        self._guard.known(vrs, {}, "Integer")

    def get_boolean(self, vrs):
        self._guard.known(vrs, {}, "Boolean")
        return [False] * len(vrs)

    def set_boolean(self, vrs, values):
        self._guard.known(vrs, {}, "Boolean")

    def get_string(self, vrs):
        self._guard.known(vrs, {}, "String")
        return [""] * len(vrs)

    def set_string(self, vrs, values):
        self._guard.known(vrs, {}, "String")

    # ------------------------------------------------------------------ protocol
    def setup_experiment(self, start_time, stop_time, tolerance):
        self._guard.setup_experiment(start_time)

    def enter_initialization_mode(self):
        self._guard.enter_initialization()

    def exit_initialization_mode(self):
        if self._guard.exit_initialization():
            self._sim.start()

    def terminate(self):
        self._guard.terminate()

    def do_step(self, current_time, step_size):
        if not self._guard.begin_step(current_time, step_size):
            return False
        try:
            self._sim.step(current_time, step_size)  # leaves the state unchanged on failure
        except (ValueError, ArithmeticError) as exc:  # e.g. the roughness profile ends
            self.log(
                f"TwoAxleVehicle: step at t = {current_time} s failed: {exc}", Fmi2Status.error
            )
            return False
        self._guard.stepped(current_time, step_size)
        return True

    # ------------------------------------------------------------------ FMU state
    def _get_fmu_state(self):
        return {"sim": self._sim.get_state(), "guard": self._guard.get_state()}

    def _set_fmu_state(self, state):
        backup = self._sim.get_state()
        try:
            self._sim.set_state(state["sim"])
            self._guard.set_state(state["guard"])
        except Exception as exc:  # never raise through pythonfmu (see guard)
            self._sim.set_state(backup)
            self._guard.refuse(f"the FMU state given is not one of this FMU's: {exc}")
