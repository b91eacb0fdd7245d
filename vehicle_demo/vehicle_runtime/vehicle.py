"""Two-axle vehicle on one rail (the outer rail of the curve), with wheel–rail contact.

The vehicle on both rails is `two_rail.TwoRailModel`; both share the interface described
in `VehicleModel`.

numpy-only: this module also runs inside the vehicle FMU.

Degrees of freedom (vertical positive downward, lateral positive outward, SI units)
------------------------------------------------------------------------------------
* car-body share for this rail: bounce ``z_c`` (m) and pitch ``θ`` (rad, front down);
* wheel i = 1 (front, at ``+a``) and 2 (rear, at ``−a``), ``a`` = half the wheelbase:
  vertical ``z_i`` and lateral ``y_i`` (m). A wheel is half a wheelset.

The car body carries the share of the vehicle mass that rests on this rail (half the sprung
mass); its lateral motion is not modelled. Primary suspension per wheel: vertical spring
``kz`` and damper ``cz`` to the car body, lateral spring ``ky`` and damper ``cy`` (which
carry no static load: the quasi-static curving force acts on the wheel directly).

Contact (force of the wheel on the rail, positive down / outward)
-----------------------------------------------------------------
* normal (Hertz): ``F = C_H δ^{3/2}`` for ``δ > 0``, else 0 (loss of contact), with the
  compression ``δ = z_i − z_r − r`` (``z_r`` rail displacement, ``r`` roughness, both
  positive downward: a dip is positive). For two bodies of the same elastic material with
  rolling radius ``R_w`` and rail-head transverse radius ``R_r`` the circular-contact
  approximation (Johnson, *Contact Mechanics*, 1985, §4.2 with ``R_e = √(R_w R_r)``) gives
  ``C_H = (4/3) E* √R_e`` with ``E* = E / (2(1 − ν²))``.
* lateral (linear): ``Y = Y_qs + k_yc (y_i − y_r − s_i)``, ``ṡ_i = k_yc (y_i − y_r − s_i)
  / c_yc`` — the contact stiffness ``k_yc`` in series with Kalker's linear creep damping
  ``c_yc = f22 / v`` (the creep "slides" at the rate set by the dynamic lateral force; the
  series coupling keeps the contact's time constant c_yc/k_yc ≈ 0.4 ms resolvable). The
  quasi-static curving load is the unbalanced lateral acceleration ``a_u = v²/R − g h/s``
  (cant ``h``, rail-centre distance ``s``) times the axle's mass share:
  ``Y_qs = 2 W a_u / g`` per wheel on the outer rail, with ``W`` the static wheel load (the
  outer wheel guides the wheelset).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

G_ACC = 9.81  # m/s²


@dataclass(frozen=True)
class VehicleParams:
    """Two-axle metro vehicle, per rail. Defaults: the trailer car of Zhang et al.,
    *Math. Probl. Eng.* 2020, art. 1584624, Table 6 (personnel-quota load), lumped onto two
    axles: sprung mass per wheel = (car body 35.8 t + two bogie frames 2 × 5.4 t) / 8;
    unsprung mass per wheel = wheelset 1.42 t / 2; primary vertical and lateral stiffness per
    axle box 1.7 and 5.2 MN/m. Not in that table, and chosen here: wheelbase 2.5 m (a bogie
    wheelbase, the track FMU's default contact spacing), primary vertical damping giving 20 %
    of critical damping of the sprung-mass bounce, lateral primary damping 10 kN·s/m, wheel
    radius 0.42 m (840 mm metro wheel), rail head radius 0.3 m (60 kg/m rail), steel
    E = 210 GPa and ν = 0.3, creep coefficient f22 = 8 MN and a lateral contact stiffness of
    1 GN/m (Mindlin, 4Ga/(2 − ν) for the 5 mm contact patch)."""

    sprung_mass: float = 5825.0  # kg per wheel (car body + bogie share)
    unsprung_mass: float = 710.0  # kg per wheel
    wheelbase: float = 2.5  # m
    kz: float = 1.7e6  # N/m per wheel
    cz: float = 2.0 * 0.2 * math.sqrt(1.7e6 * 5825.0)  # N s/m per wheel
    ky: float = 5.2e6  # N/m per wheel
    cy: float = 1.0e4  # N s/m per wheel
    wheel_radius: float = 0.42  # m
    rail_head_radius: float = 0.30  # m
    E: float = 2.1e11  # Pa
    nu: float = 0.3
    f22: float = 8.0e6  # N, lateral creep coefficient
    k_lateral_contact: float = 1.0e9  # N/m

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"vehicle.{f.name} must be a finite number, got {v!r}")
            limit_ok = (0 < v < 0.5) if f.name == "nu" else v > 0
            if not limit_ok:
                rng = "0 < nu < 0.5" if f.name == "nu" else "> 0"
                raise ValueError(f"vehicle.{f.name} = {v} is not physical; allowed: {rng}")

    def as_dict(self) -> dict:
        return asdict(self)

    @property
    def static_wheel_load(self) -> float:
        """Static vertical wheel load W (N): (sprung + unsprung mass) g."""
        return (self.sprung_mass + self.unsprung_mass) * G_ACC

    @property
    def hertz_constant(self) -> float:
        """C_H (N/m^1.5), circular-contact approximation (module docstring)."""
        e_star = self.E / (2 * (1 - self.nu**2))
        return 4.0 / 3.0 * e_star * math.sqrt(math.sqrt(self.wheel_radius * self.rail_head_radius))

    def static_compression(self) -> float:
        """Hertz compression under the static wheel load (m)."""
        return (self.static_wheel_load / self.hertz_constant) ** (2.0 / 3.0)

    def linear_contact_stiffness(self) -> float:
        """dF/dδ at the static load (N/m): 1.5 C_H δ_s^{1/2}."""
        return 1.5 * self.hertz_constant * math.sqrt(self.static_compression())


def hertz_force(C_H: float, d: float) -> tuple[float, float]:
    """Hertz force ``C_H d^{3/2}`` (N, 0 without contact) and its derivative dF/dd (N/m)."""
    if d <= 0.0:
        return 0.0, 0.0
    s = math.sqrt(d)
    return C_H * d * s, 1.5 * C_H * s


def quasi_static_lateral(
    params: VehicleParams, speed: float, radius: float, cant: float, rail_distance: float
) -> float:
    """Quasi-static lateral wheel force on the outer rail (N, outward), module docstring."""
    a_u = (speed**2 / radius if math.isfinite(radius) else 0.0) - G_ACC * cant / rail_distance
    return 2.0 * params.static_wheel_load * a_u / G_ACC


class VehicleModel:
    """Equations of motion and contact of the vehicle (module docstring).

    State ``x`` (list of 14 floats): ``[z_c, θ, z_1, z_2, y_1, y_2]``, their rates, then the
    creep states ``s_1, s_2``.
    Rail inputs per wheel: vertical and lateral displacement and velocity. `equilibrium`
    also fixes the lateral spring's unloaded position (so it carries no static load).
    """

    def __init__(self, params: VehicleParams, speed: float, lateral_load: float) -> None:
        self.p = params
        self.speed = speed
        self.Y_qs = lateral_load
        self.C_H = params.hertz_constant
        self.c_yc = params.f22 / speed
        self.a = params.wheelbase / 2
        # Pitch inertia of the sprung mass: its two shares sit over the two axles.
        self.J = 2 * params.sprung_mass * self.a**2
        self.y0 = [0.0, 0.0]  # unloaded lateral position of the primary springs (m)
        p = params
        self._rate_constants = (
            p.kz, p.cz, p.ky, p.cy, p.k_lateral_contact, self.C_H, self.a,
            2 * p.sprung_mass, p.unsprung_mass, self.J, self.c_yc,
        )  # fmt: skip

    # ------------------------------------------------------------------ contact
    def normal_force(self, z_w: float, z_r: float, r: float) -> tuple[float, float]:
        """Hertz force (N, ≥ 0) and its derivative with respect to ``z_r`` (N/m)."""
        F, k = hertz_force(self.C_H, z_w - z_r - r)
        return F, -k

    def lateral_force(self, y_w: float, y_r: float, s: float) -> float:
        """Lateral contact force (N, outward on the rail); ``s`` is the creep state (m)."""
        return self.Y_qs + self.p.k_lateral_contact * (y_w - y_r - s)

    # ---------------------------------------------------------------- equilibrium
    def equilibrium(
        self, z_r: tuple[float, float], y_r: tuple[float, float], r: tuple[float, float]
    ) -> list[float]:
        """Static state for rail displacements ``z_r``, ``y_r`` and roughness ``r`` (m): each
        wheel carries the static load and the lateral contact carries ``Y_qs``."""
        p = self.p
        dz = p.static_compression()
        z1 = z_r[0] + r[0] + dz
        z2 = z_r[1] + r[1] + dz
        defl = p.sprung_mass * G_ACC / p.kz  # spring shortening under the car body share
        # Springs: S_i = kz (z_i − z_c − s_i a θ) = −M_s g per wheel, s_1 = +1, s_2 = −1.
        z_c = 0.5 * (z1 + z2) + defl
        theta = (z1 - z2) / (2 * self.a)
        self.y0 = [y_r[0], y_r[1]]
        return [z_c, theta, z1, z2, y_r[0], y_r[1]] + [0.0] * 8

    # ------------------------------------------------- interface shared with TwoRailModel
    # Both vehicle models expose ``n_channels`` (force channels in `curvetrack_core.channels`
    # order), ``wheel_offsets`` (distance behind wheel 1 of the roughness each wheel sees,
    # m), ``wheel_rails`` (the rail of each wheel: 0 outer, 1 inner; this model is the
    # outer rail's), ``state_equilibrium(u, r)``, ``contact(x, u, r)`` → (forces, dF/du, wheel
    # displacements) and ``rate(x, u, r)`` for the flat rail-displacement vector ``u`` and
    # the roughness ``r`` under each wheel.
    n_channels = 4

    @property
    def wheel_offsets(self) -> list[float]:
        return [0.0, self.p.wheelbase]

    wheel_rails = (0, 0)

    def state_equilibrium(self, u: list[float], r: list[float]) -> list[float]:
        return self.equilibrium((u[0], u[2]), (u[1], u[3]), (r[0], r[1]))

    def contact(self, x: list[float], u: list[float], r: list[float]):
        f1, df1 = self.normal_force(x[2], u[0], r[0])
        f2, df2 = self.normal_force(x[3], u[2], r[1])
        l1 = self.lateral_force(x[4], u[1], x[12])
        l2 = self.lateral_force(x[5], u[3], x[13])
        dl = -self.p.k_lateral_contact
        return [f1, l1, f2, l2], [df1, dl, df2, dl], [x[2], x[3]]

    def rate(self, x: list[float], u: list[float], r: list[float]) -> list[float]:
        """State rate (module docstring) for the rail displacements ``u`` (m, channel order)
        and the roughness ``r`` under each wheel (m) at one instant."""
        # Four calls per Runge-Kutta step: the parameters are read from one tuple and the
        # Hertz law is written out (the same operations as `hertz_force`, so the same bits).
        zc, th, z1, z2, y1, y2, vzc, vth, vz1, vz2, vy1, vy2, c1, c2 = x
        kz, cz, ky, cy, kc, C_H, a, Ms, mw, J, c_yc = self._rate_constants
        s1 = kz * (z1 - zc - a * th) + cz * (vz1 - vzc - a * vth)
        s2 = kz * (z2 - zc + a * th) + cz * (vz2 - vzc + a * vth)
        d1 = z1 - u[0] - r[0]
        d2 = z2 - u[2] - r[1]
        f1 = 0.0 if d1 <= 0.0 else C_H * d1 * math.sqrt(d1)
        f2 = 0.0 if d2 <= 0.0 else C_H * d2 * math.sqrt(d2)
        e1 = kc * (y1 - u[1] - c1)  # dynamic part of the lateral contact force
        e2 = kc * (y2 - u[3] - c2)
        y0 = self.y0
        return [
            vzc,
            vth,
            vz1,
            vz2,
            vy1,
            vy2,
            G_ACC + (s1 + s2) / Ms,
            a * (s1 - s2) / J,
            G_ACC - (s1 + f1) / mw,
            G_ACC - (s2 + f2) / mw,
            (-ky * (y1 - y0[0]) - cy * vy1 - e1) / mw,
            (-ky * (y2 - y0[1]) - cy * vy2 - e2) / mw,
            e1 / c_yc,
            e2 / c_yc,
        ]


def linear_receptances(params: VehicleParams, speed: float, omega: float):
    """Linearised vehicle and contact about the static state, channels
    ``[vertical_1, lateral_1, vertical_2, lateral_2]``, at ``omega`` (rad/s):

    * ``alpha_W`` (4×4, m/N): wheel displacement per unit force *on the wheel* (down/out),
      from the bounce–pitch–wheel system and the lateral wheel on its primary suspension;
    * ``alpha_C`` (4×4 diagonal, m/N): contact compliance, ``1/k_H`` (linearised Hertz)
      vertically and ``1/k_yc + 1/(iω c_yc)`` laterally (spring and creep in series).

    With these and the rail receptance α_R the contact forces on the rail under a roughness
    ``r`` (positive downward) satisfy ``(α_W + α_C + α_R) F = −r``.
    """
    import numpy as np

    a = params.wheelbase / 2
    Ms = 2 * params.sprung_mass
    J = 2 * params.sprung_mass * a**2
    M = np.diag([Ms, J, params.unsprung_mass, params.unsprung_mass])
    K = np.zeros((4, 4))
    for i, s in ((2, 1.0), (3, -1.0)):
        g = np.zeros(4)
        g[i], g[0], g[1] = 1.0, -1.0, -s * a
        K += np.outer(g, g)
    D = -(omega**2) * M + (params.kz + 1j * omega * params.cz) * K
    Hv = np.linalg.inv(D)[2:, 2:]
    h_lat = 1.0 / (params.ky + 1j * omega * params.cy - omega**2 * params.unsprung_mass)
    alpha_W = np.zeros((4, 4), dtype=complex)
    alpha_W[0, 0], alpha_W[0, 2], alpha_W[2, 0], alpha_W[2, 2] = (
        Hv[0, 0],
        Hv[0, 1],
        Hv[1, 0],
        Hv[1, 1],
    )
    alpha_W[1, 1] = alpha_W[3, 3] = h_lat
    c_lat = 1.0 / params.k_lateral_contact + 1.0 / (1j * omega * params.f22 / speed)
    alpha_C = np.diag(
        [
            1.0 / params.linear_contact_stiffness(),
            c_lat,
            1.0 / params.linear_contact_stiffness(),
            c_lat,
        ]
    ).astype(complex)
    return alpha_W, alpha_C
