"""FMI 2.0 co-simulation slave ``CurvedTrack`` (built with pythonfmu).

Runs inside the FMU with only Python, numpy and the pythonfmu runtime; it never imports
curvetrack_core. Its resources hold ``curvetrack_model.txt`` (the fitted model and the build,
`fmu_src.model_file`) and the runtime package ``curvetrack_track_runtime`` (``stepper``,
``model_file`` and ``channels``).

Signs: vertical force and displacement positive downward, lateral positive outward (away
from the curve centre); forces are those of the wheels on the rail. Master protocol: at
each communication point set the forces, read the outputs (they include the direct
feedthrough of the forces just set), then call doStep. The force is taken to vary
linearly between communication points.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.enums import Fmi2Status

MODEL_FILE = "curvetrack_model.txt"


def _import_runtime(resources: Path):
    if str(resources) not in sys.path:
        sys.path.insert(0, str(resources))
    from curvetrack_track_runtime import (  # noqa: PLC0415 - FMU resources
        channels,
        model_file,
        stepper,
    )

    return channels, model_file, stepper


class CurvedTrack(Fmi2Slave):
    """Curved railway track seen from n wheel–rail contact points."""

    author = "curvetrack"
    description = (
        "Curved railway track receptance at wheel-rail contact points (periodic-structure "
        "model, causal passive rational fit). Inputs: wheel forces on the rail [N]; outputs: "
        "rail-head displacements [m] and velocities [m/s]. Vertical positive downward, "
        "lateral positive outward (away from the curve centre)."
    )

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        if self.resources is None:
            raise RuntimeError("CurvedTrack: no resources folder given")
        res = Path(self.resources)
        path = res / MODEL_FILE
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise RuntimeError(f"CurvedTrack: cannot read resource {path}: {exc}") from None
        channels, model_file, stepper = _import_runtime(res)
        try:
            build = model_file.read_model(text)
            self._stepper = stepper.Stepper(build)
        except ValueError as exc:
            raise RuntimeError(f"CurvedTrack: resource {path} is invalid: {exc}") from None
        contacts = build["contacts_m"]
        n = len(contacts)
        if 2 * n != self._stepper.m:
            raise RuntimeError(f"CurvedTrack: resource {path}: contacts do not match channels")
        self._n = n
        m = 2 * n
        self._u = np.zeros(m)
        self._out = None
        self.start_in_equilibrium = True
        # Value table of every Real variable, indexed by its position in self._real_vrs.
        self._real_names: list[str] = []

        def real(name, causality, description, variability=None, initial=None, start=0.0):
            setattr(self, name, float(start))
            self.register_variable(
                Real(
                    name,
                    causality=causality,
                    description=description,
                    variability=variability,
                    initial=initial,
                )
            )
            self._real_names.append(name)

        for i in range(n):
            real(
                f"force_vertical_{i + 1}",
                Fmi2Causality.input,
                f"Vertical force of wheel {i + 1} on the rail at contact {i + 1} [N], "
                "positive downward",
            )
            real(
                f"force_lateral_{i + 1}",
                Fmi2Causality.input,
                f"Lateral force of wheel {i + 1} on the rail at contact {i + 1} [N], "
                "positive outward (away from the curve centre)",
            )
        out_kw = dict(variability=Fmi2Variability.continuous, initial=Fmi2Initial.exact)
        for i in range(n):
            real(
                f"disp_vertical_{i + 1}",
                Fmi2Causality.output,
                f"Vertical rail-head displacement at contact {i + 1} [m], positive downward",
                **out_kw,
            )
            real(
                f"disp_lateral_{i + 1}",
                Fmi2Causality.output,
                f"Lateral rail-head displacement at contact {i + 1} [m], positive outward",
                **out_kw,
            )
        for i in range(n):
            real(
                f"vel_vertical_{i + 1}",
                Fmi2Causality.output,
                f"Vertical rail-head velocity at contact {i + 1} [m/s], positive downward",
                **out_kw,
            )
            real(
                f"vel_lateral_{i + 1}",
                Fmi2Causality.output,
                f"Lateral rail-head velocity at contact {i + 1} [m/s], positive outward",
                **out_kw,
            )
        chans = channels.channel_names(n)
        for a in chans:
            for b in chans:
                real(
                    f"compliance_{a}__{b}",
                    Fmi2Causality.output,
                    f"One-step compliance d(disp_{a})/d(force_{b}) at the current "
                    "communication point [m/N]: the direct feedthrough of the force just "
                    "set, for an implicit contact solve",
                    **out_kw,
                )
        # Build description: parameters that can be read but not changed (a different value
        # needs a new table and fit, i.e. `curvetrack build-fmu`).
        fixed = dict(variability=Fmi2Variability.fixed, initial=Fmi2Initial.exact)
        real(
            "radius_m",
            Fmi2Causality.parameter,
            "Radius of curvature of the track [m] (1e300 for a straight track)",
            start=min(build["radius_m"], 1e300),
            **fixed,
        )
        real(
            "fastener_spacing_m",
            Fmi2Causality.parameter,
            "Fastener spacing [m]",
            start=build["fastener_spacing_m"],
            **fixed,
        )
        for i, z in enumerate(contacts):
            real(
                f"contact_position_{i + 1}_m",
                Fmi2Causality.parameter,
                f"Position of contact {i + 1} along the rail from a fastener [m]",
                start=float(z),
                **fixed,
            )
        real(
            "fit_order",
            Fmi2Causality.parameter,
            "Number of poles of the rational model [-]",
            start=float(build["fit_order"]),
            **fixed,
        )
        self.register_variable(
            Boolean(
                "start_in_equilibrium",
                causality=Fmi2Causality.parameter,
                variability=Fmi2Variability.fixed,
                description="Start from static equilibrium under the initial forces "
                "(true) or from rest with zero state (false)",
            )
        )
        self._index = {}
        for vr, var in self.vars.items():
            if var.name in self._real_names:
                self._index[vr] = self._real_names.index(var.name)
        self._n_in = m
        self._first_parameter = 3 * m + m * m
        self._values = np.array([getattr(self, k) for k in self._real_names], dtype=float)
        # valueReference → position in self._values (-1 marks a non-Real variable, which
        # numpy indexing turns into an IndexError only when it is out of range, so map it
        # past the end instead).
        self._vr_index = np.full(len(self.vars), len(self._real_names), dtype=int)
        for vr, k in self._index.items():
            self._vr_index[vr] = k
        self._initializing = True

    # ------------------------------------------------------------------ variables
    def _refresh(self) -> None:
        if self._out is None:
            st = self._stepper
            if self._initializing:
                # Outputs read during initialisation already show the starting state.
                st.reset(self._u.copy() if self.start_in_equilibrium else None)
            m = self._n_in
            v = self._values
            v[:m] = self._u
            st.set_input(self._u)
            y, vel = st.outputs()
            v[m : 2 * m] = y
            v[2 * m : 3 * m] = vel
            v[3 * m : 3 * m + m * m] = st.compliance().ravel()
            self._out = True

    def get_real(self, vrs):
        self._refresh()
        try:
            return self._values[self._vr_index[vrs]].tolist()
        except IndexError:
            raise TypeError(f"valueReferences {vrs} include a non-Real variable") from None

    def set_real(self, vrs, values):
        m = self._n_in
        for vr, value in zip(vrs, values, strict=True):
            k = self._index.get(vr)
            if k is None:
                self.log(
                    f"CurvedTrack: valueReference {vr} is not a Real variable", Fmi2Status.error
                )
                raise ValueError(f"valueReference {vr} is not a Real variable")
            name = self._real_names[k]
            if k >= m:
                if k >= self._first_parameter and value == self._values[k]:
                    continue  # masters may set parameters to their start values
                self.log(
                    f"CurvedTrack: {name} cannot be set"
                    + (
                        " (it describes the build; rebuild the FMU with curvetrack "
                        "build-fmu to change it)"
                        if k >= self._first_parameter
                        else ""
                    ),
                    Fmi2Status.error,
                )
                raise ValueError(f"{name} cannot be set")
            if not math.isfinite(value):
                self.log(
                    f"CurvedTrack: input {name} = {value} is not finite; forces must be "
                    "finite numbers in N",
                    Fmi2Status.error,
                )
                raise ValueError(f"{name} is not finite")
            self._u[k] = value
        self._out = None

    # ------------------------------------------------------------------- protocol
    def exit_initialization_mode(self):
        self._stepper.reset(self._u.copy() if self.start_in_equilibrium else None)
        self._initializing = False
        self._out = None

    def do_step(self, current_time, step_size):
        if not (step_size > 0 and math.isfinite(step_size)):
            self.log(
                f"CurvedTrack: step size {step_size} s rejected; it must be finite and > 0",
                Fmi2Status.error,
            )
            return False
        self._stepper.set_input(self._u)  # the force at the start of this interval
        self._stepper.step(step_size)
        self._out = None
        return True

    # ---------------------------------------------------------------- FMU state
    def _get_fmu_state(self):
        return {
            "stepper": self._stepper.get_state(),
            "u": self._u.tolist(),
            "start_in_equilibrium": bool(self.start_in_equilibrium),
        }

    def _set_fmu_state(self, state):
        self._stepper.set_state(state["stepper"])
        self._u = np.asarray(state["u"], dtype=float)
        self.start_in_equilibrium = bool(state["start_in_equilibrium"])
        self._out = None
