"""The two sides of the co-simulation, as the master (`master.run`) sees them.

A *track participant* takes the contact forces on the rail and gives the rail
displacements and its one-step compliance; a *vehicle participant* takes the rail
displacements and gives the contact forces and their derivatives. Each has an FMU
implementation (`FmuTrack`, `FmuVehicle`, on `fmu_src.fmi.FmuInstance`) and an in-process
one without the FMI layer (`LocalTrack`, `LocalVehicle`: the monolithic reference), so the
identical algorithm runs on either. `TrackGroup` shows several track participants (one
per rail) as one. Channels are ordered as in `curvetrack_core.channels`; forces in N,
displacements in m.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np

from curvetrack_core.channels import channel_names
from fmu_src.fmi import FmuInstance, RealPort, do_step_function
from fmu_src.track_runtime.local import track_stepper

from .vehicle_runtime.simulator import VehicleSimulator

#: Channels of one CurvedTrack participant (two contacts).
TRACK_CHANNELS = channel_names(2)


class TrackParticipant(Protocol):
    """Forces in, rail displacements out, linear at a communication point:
    ``y = b + C u`` with ``C`` = `compliance`."""

    def init(self, forces) -> None:
        """Initialise in static equilibrium under ``forces``."""

    def displacement(self, forces) -> np.ndarray:
        """Set ``forces`` and return the displacements at the current point."""

    def set_forces(self, forces) -> None: ...

    def point(self) -> tuple[np.ndarray, np.ndarray]:
        """The displacements for the forces set last (m) and the one-step compliance
        ∂y/∂u (m/N, square in the channels) at the current communication point, read
        together (one call of an FMU). The arrays may be the participant's own buffers,
        valid until its next `point` or `displacement`: copy what must outlive that."""

    @property
    def time_varying(self) -> bool:
        """Whether the compliance changes from step to step at a fixed step size (rolling
        contacts: the stiffness under a wheel varies along a fastener span)."""

    def step(self, t: float, h: float) -> None: ...

    def last_message(self) -> str:
        """The last message logged ("" if none)."""

    def close(self) -> None: ...


class VehicleParticipant(Protocol):
    """Rail displacements in, contact forces out."""

    def init(self, rail) -> None:
        """Initialise in static equilibrium on the rail displacements ``rail``."""

    def evaluate(self, rail) -> tuple[np.ndarray, np.ndarray, list[float]]:
        """Set ``rail``; return the forces, ∂F/∂rail (diagonal, N/m) and the vertical
        wheel displacements. The arrays may be the participant's own buffers, valid until
        its next `evaluate`: copy what must outlive that."""

    def set_rail(self, rail) -> None: ...

    def step(self, t: float, h: float) -> None: ...

    def last_message(self) -> str: ...

    def close(self) -> None: ...


class _FmuParticipant:
    def __init__(self, fmu: Path, name: str) -> None:
        self.fmu = FmuInstance(fmu, name)
        self.slave = self.fmu.slave
        self.vr = self.fmu.vr
        # `step(t, h)`: the FMU's fmi2DoStep itself, bound once (the master calls it at
        # every point, and each Python layer in between costs a tenth of a µs).
        self.step = do_step_function(self.fmu)

    def last_message(self) -> str:
        return self.fmu.messages[-1] if self.fmu.messages else ""

    def close(self) -> None:
        self.fmu.close()


class FmuTrack(_FmuParticipant):
    """CurvedTrack FMU: forces in, rail displacements out."""

    def __init__(self, fmu: Path, name: str = "track") -> None:
        super().__init__(fmu, name)
        m = len(TRACK_CHANNELS)
        self._m = m
        self._in = RealPort(self.fmu, [f"force_{c}" for c in TRACK_CHANNELS])
        self._out = RealPort(
            self.fmu,
            [f"disp_{c}" for c in TRACK_CHANNELS]
            + [f"compliance_{a}__{b}" for a in TRACK_CHANNELS for b in TRACK_CHANNELS],
        )
        self.time_varying = "travelled_m" in self.vr  # a rolling-contact build
        out = self._out.values  # the views `point` returns, made once
        self._y, self._C = out[:m], out[m:].reshape(m, m)
        self.set_forces = self._in.set  # bound once, as `step`

    def init(self, forces) -> None:
        s = self.slave
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setBoolean([self.vr["start_in_equilibrium"]], [True])
        self._in.set(forces)
        s.exitInitializationMode()

    def displacement(self, forces) -> np.ndarray:
        self._in.set(forces)
        return self._out.read()[: self._m].copy()

    def point(self) -> tuple[np.ndarray, np.ndarray]:
        self._out.read()
        return self._y, self._C


class FmuVehicle(_FmuParticipant):
    """TwoAxleVehicle FMU: rail displacements in, contact forces out."""

    def __init__(self, fmu: Path, name: str = "vehicle") -> None:
        super().__init__(fmu, name)
        chans = [
            v.name[len("force_") :]
            for v in self.fmu.md.modelVariables
            if v.name.startswith("force_") and v.causality == "output"
        ]
        self.channels = chans
        self._n = len(chans)
        self._in = RealPort(self.fmu, [f"rail_disp_{c}" for c in chans])
        self._out = RealPort(
            self.fmu,
            [f"force_{c}" for c in chans]
            + [f"dforce_{c}_ddisp" for c in chans]
            + [f"wheel_disp_{c}" for c in chans if "vertical" in c],
        )
        n, out = self._n, self._out.values  # the views `evaluate` returns, made once
        self._views = out[:n], out[n : 2 * n], out[2 * n :]
        self.set_rail = self._in.set  # bound once, as `step`

    def init(self, rail) -> None:
        s = self.slave
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        self._in.set(rail)
        s.exitInitializationMode()

    def evaluate(self, rail):
        self._in.set(rail)
        self._out.read()
        return self._views


class _LocalParticipant:
    def last_message(self) -> str:
        return ""

    def close(self) -> None:
        pass


class LocalTrack(_LocalParticipant):
    """The fitted track model (the dict stored in the FMU) stepped in-process."""

    def __init__(self, model: dict) -> None:
        self.st = track_stepper(model)
        self.time_varying = "speed_m_per_s" in model

    def init(self, forces) -> None:
        self.st.reset(np.asarray(forces, dtype=float))

    def displacement(self, forces) -> np.ndarray:
        self.st.set_input(np.asarray(forces, dtype=float))
        return self.st.outputs()[0]

    def set_forces(self, forces) -> None:
        self.st.set_input(np.asarray(forces, dtype=float))

    def point(self) -> tuple[np.ndarray, np.ndarray]:
        return self.st.outputs()[0], self.st.compliance()

    def step(self, t: float, h: float) -> None:
        self.st.step(h)


class LocalVehicle(_LocalParticipant):
    """The vehicle simulator of a configuration (`fmu.vehicle_config`) driven directly."""

    def __init__(self, config: dict) -> None:
        self.sim = VehicleSimulator(config)

    def init(self, rail) -> None:
        self.sim.set_rail(rail)
        self.sim.start()

    def evaluate(self, rail):
        self.sim.set_rail(rail)
        out = self.sim.outputs()  # forces, derivatives, wheel displacements, roughness
        n = self.sim.n
        return np.array(out[:n]), np.array(out[n : 2 * n]), out[2 * n : 2 * n + n // 2]

    def set_rail(self, rail) -> None:
        self.sim.set_rail(rail)

    def step(self, t: float, h: float) -> None:
        self.sim.step(t, h)


class TrackGroup:
    """Several track participants seen as one: channels concatenated (one block per rail)
    and a block-diagonal compliance (the rails are not coupled through the track)."""

    def __init__(self, tracks: list[TrackParticipant]) -> None:
        self.tracks = list(tracks)
        self._m = len(TRACK_CHANNELS)
        self.time_varying = any(t.time_varying for t in self.tracks)

    def _split(self, values):
        m = self._m
        values = list(values)
        return [values[m * j : m * j + m] for j in range(len(self.tracks))]

    def init(self, forces) -> None:
        for t, f in zip(self.tracks, self._split(forces), strict=True):
            t.init(f)

    def displacement(self, forces) -> np.ndarray:
        return np.concatenate(
            [t.displacement(f) for t, f in zip(self.tracks, self._split(forces), strict=True)]
        )

    def set_forces(self, forces) -> None:
        for t, f in zip(self.tracks, self._split(forces), strict=True):
            t.set_forces(f)

    def point(self) -> tuple[np.ndarray, np.ndarray]:
        m = self._m
        C = np.zeros((m * len(self.tracks),) * 2)
        ys = []
        for j, t in enumerate(self.tracks):
            y, C[m * j : m * j + m, m * j : m * j + m] = t.point()
            ys.append(y)
        return np.concatenate(ys), C

    def step(self, t: float, h: float) -> None:
        for tr in self.tracks:
            tr.step(t, h)

    def last_message(self) -> str:
        return "; ".join(m for m in (t.last_message() for t in self.tracks) if m)

    def close(self) -> None:
        for t in self.tracks:
            t.close()
