"""Time stepping of the vehicle between communication points (numpy-free, pure Python).

This module runs inside the vehicle FMU (the slave is a thin FMI layer over
`VehicleSimulator`) and in the monolithic reference (`participants.LocalVehicle`), so both
step the vehicle with the same code.

Within a step of size h the rail displacement under each wheel is extrapolated linearly
with the rail velocity estimated from the last two communication points, and the vehicle
is integrated with the classical Runge–Kutta method in `substeps` substeps, as many as the
configuration's fastest rate asks for at that h: any step the host chooses is stable.
"""

from __future__ import annotations

import math

from .roughness import profile_from_dict
from .two_rail import TwoRailModel
from .vehicle import VehicleModel, VehicleParams

#: Largest ``substep_rate_per_s`` (1/s) and substeps in one step, as the native runtime's
#: VM_MAX_SUBSTEP_RATE and VM_MAX_SUBSTEPS: every step up to 1 s runs.
MAX_SUBSTEP_RATE = 1e6
MAX_SUBSTEPS = 1_000_000


def substeps(h: float, rate: float) -> int:
    """Runge–Kutta substeps for a step of ``h`` (s) at the vehicle's fastest rate ``rate``
    (1/s): ⌈h·rate⌉, at least 1, so |λ h_sub| ≤ 1. ValueError beyond `MAX_SUBSTEPS`."""
    want = math.ceil(h * rate)
    if want > MAX_SUBSTEPS:
        raise ValueError(
            f"step size {h!r} s needs {want} Runge-Kutta substeps at the vehicle's rate "
            f"{rate:.6g} 1/s; at most {MAX_SUBSTEPS} are taken in one step (steps up to "
            f"{MAX_SUBSTEPS / rate:.6g} s)"
        )
    return max(1, want)


class VehicleSimulator:
    """The vehicle of a configuration dict (`vehicle_demo.fmu.vehicle_config`).

    Protocol: `set_rail` (m, channel order of `curvetrack_core.channels`), `start` (static
    equilibrium on the current rail displacements at t = 0), then per communication point
    `set_rail`, `outputs`, `step`.
    """

    def __init__(self, cfg: dict) -> None:
        params = VehicleParams(**cfg["vehicle"])
        self.speed = float(cfg["speed"])
        self.rails = int(cfg.get("rails", 1))
        lateral = float(cfg["lateral_load"])
        if self.rails == 1:
            self.model = VehicleModel(params, self.speed, lateral)
        elif self.rails == 2:
            self.model = TwoRailModel(
                params, self.speed, lateral, float(cfg["rail_distance"]), h_cg=float(cfg["h_cg"])
            )
        else:
            raise ValueError(f"rails must be 1 or 2, got {self.rails}")
        self.params = params
        self.lateral_load = lateral
        self.profile = profile_from_dict(cfg["roughness"], float(cfg["track_length"]))
        self.substep_rate = float(cfg["substep_rate_per_s"])
        if not 0 < self.substep_rate <= MAX_SUBSTEP_RATE:
            raise ValueError(
                f"substep_rate_per_s must be in (0, {MAX_SUBSTEP_RATE:g}] 1/s, "
                f"got {self.substep_rate!r}"
            )
        self.n = self.model.n_channels
        self._offsets = self.model.wheel_offsets
        self.u = [0.0] * self.n
        self._u_prev = [0.0] * self.n
        self._h_prev = 0.0
        self.t = 0.0
        self.x: list[float] | None = None
        self._recent: dict[float, list[float]] = {}  # roughness by time, see `roughness`

    def roughness(self, t: float) -> list[float]:
        """Roughness under each wheel at time ``t`` (m, positive downward); the list is
        shared with later calls at the same ``t`` and must not be changed."""
        r = self._recent.get(t)
        if r is None:
            if self.profile is None:
                r = [0.0] * len(self._offsets)
            else:
                x = self.speed * t
                r = [
                    self.profile.height(x - o, rail)
                    for o, rail in zip(self._offsets, self.model.wheel_rails, strict=True)
                ]
            # A step asks for the same few times again and again (the master's iterations
            # at a point, its Runge-Kutta stages, the next point): keep the last four.
            if len(self._recent) >= 4:
                del self._recent[next(iter(self._recent))]
            self._recent[t] = r
        return r

    def set_rail(self, rail) -> None:
        """Rail displacements at the contacts at the current point (m)."""
        # A numpy array (what the FMU slave passes) gives its Python floats in one call.
        self.u = [float(v) for v in (rail.tolist() if hasattr(rail, "tolist") else rail)]

    def start(self) -> None:
        """Static equilibrium on the current rail displacements, at t = 0."""
        self.x = self.model.state_equilibrium(self.u, self.roughness(0.0))
        self._u_prev = list(self.u)
        self._h_prev = 0.0
        self.t = 0.0

    def outputs(self) -> list[float]:
        """Contact forces (N), their derivatives with respect to the rail displacements
        (N/m), the wheel displacements (m) and the roughness under each wheel (m)."""
        r = self.roughness(self.t)
        F, dF, wheel = self.model.contact(self.x, self.u, r)
        return F + dF + wheel + r

    def step(self, t: float, h: float) -> None:
        """Advance from ``t`` by ``h`` (s); raises ValueError if the step fails (the state
        is then unchanged)."""
        if not (h > 0 and math.isfinite(h)):
            raise ValueError(f"step size {h} s rejected; it must be finite and > 0")
        vr = (
            [(a - b) / self._h_prev for a, b in zip(self.u, self._u_prev, strict=True)]
            if self._h_prev > 0
            else [0.0] * self.n
        )
        u0 = list(self.u)
        rate, roughness = self.model.rate, self.roughness

        def f(x, tau):
            return rate(x, [a + b * tau for a, b in zip(u0, vr, strict=True)], roughness(t + tau))

        n_sub = substeps(h, self.substep_rate)
        x = _rk4(f, self.x, n_sub, h / n_sub)
        if not all(map(math.isfinite, x)):
            raise ValueError("the vehicle state became non-finite")
        self.x = x
        self._u_prev = u0
        self._h_prev = h
        self.t = t + h

    def get_state(self) -> dict:
        """Complete state, JSON-compatible."""
        m = self.model
        return {
            "x": self.x,
            "u": self.u,
            "u_prev": self._u_prev,
            "h_prev": self._h_prev,
            "t": self.t,
            "y0": m.y0,
            "y_off": getattr(m, "y_off", None),
        }

    def set_state(self, state: dict) -> None:
        """Restore a state from `get_state` exactly."""
        self.x = list(state["x"]) if state["x"] is not None else None
        self.u = list(state["u"])
        self._u_prev = list(state["u_prev"])
        self._h_prev = float(state["h_prev"])
        self.t = float(state["t"])
        self.model.y0 = list(state["y0"])
        if state.get("y_off") is not None:
            self.model.y_off = list(state["y_off"])


def _rk4(f, x, n: int, dt: float) -> list[float]:
    """n classical Runge–Kutta steps of size dt from time offset 0."""
    tau = 0.0
    half, sixth = 0.5 * dt, dt / 6  # the factors as the textbook formula rounds them
    for _ in range(n):
        k1 = f(x, tau)
        k2 = f([a + half * b for a, b in zip(x, k1, strict=True)], tau + half)
        k3 = f([a + half * b for a, b in zip(x, k2, strict=True)], tau + half)
        k4 = f([a + dt * b for a, b in zip(x, k3, strict=True)], tau + dt)
        x = [
            a + sixth * (b + 2 * c + 2 * d + e)
            for a, b, c, d, e in zip(x, k1, k2, k3, k4, strict=True)
        ]
        tau += dt
    return x
