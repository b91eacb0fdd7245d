"""The two-axle vehicle on both rails, with wheelset roll (``rails = 2``).

numpy-only: this module also runs inside the vehicle FMU. Signs and the contact laws are
those of `vehicle`; the interface (``n_channels``, ``wheel_offsets``,
``state_equilibrium``, ``contact``, ``rate``) is the one `vehicle.VehicleModel` describes.
"""

from __future__ import annotations

import numpy as np

from .vehicle import G_ACC, VehicleParams, hertz_force


class TwoRailModel:
    """The whole two-axle vehicle on both rails, with wheelset roll (``rails = 2``).

    DOFs: car body bounce ``z_c``, pitch ``θ``, roll ``ψ`` (outer side down); per wheelset i
    bounce ``z_i``, roll ``φ_i`` (outer wheel down) and lateral ``y_i`` (outward); creep
    states per contact. Wheel j of wheelset i (σ = +1 outer, −1 inner) is at ``±s/2`` (rail
    distance s), its vertical displacement ``z_i + σ s/2 φ_i``; the primary springs sit at
    ``±d`` (``spring_half_track`` = 1.0 m). The car body's mass is four sprung shares, its
    roll inertia ``M d²`` and pitch inertia ``M a²``; a wheelset is two unsprung shares with
    roll inertia ``m (s/2)²``. The quasi-static lateral load of each axle, ``Y_axle = 2 W
    a_u / g``, acts on the outer wheel; acting at the centre-of-gravity height ``h_cg`` (1.5
    m) it transfers ``ΔQ = Y_axle h_cg / s`` of vertical load from the inner to the outer
    wheel (applied as the roll moment ``2 Y_axle h_cg`` on the car body).
    """

    n_channels = 8

    def __init__(
        self,
        params: VehicleParams,
        speed: float,
        lateral_load: float,
        rail_distance: float,
        spring_half_track: float = 1.0,
        h_cg: float = 1.5,
    ):
        self.p = params
        self.speed = speed
        self.Y_axle = lateral_load
        self.s = rail_distance
        self.d = spring_half_track
        self.h_cg = h_cg
        self.C_H = params.hertz_constant
        self.c_yc = params.f22 / speed
        self.a = params.wheelbase / 2
        self.Mc = 4 * params.sprung_mass
        self.J = self.Mc * self.a**2
        self.Ixx = self.Mc * self.d**2
        self.mw = 2 * params.unsprung_mass
        self.Iw = self.mw * (rail_distance / 2) ** 2
        self.M_roll = 2 * lateral_load * h_cg
        self.dQ = lateral_load * h_cg / rail_distance
        self.y0 = [0.0, 0.0]

    @property
    def wheel_offsets(self):
        b = self.p.wheelbase
        return [0.0, b, 0.0, b]  # outer wheels 1, 2, inner wheels 1, 2

    wheel_rails = (0, 0, 1, 1)  # each rail its own profile when it has one

    # channel index of (rail j: 0 outer / 1 inner, wheelset i, direction 0 v / 1 l)
    @staticmethod
    def _ch(j, i, d):
        return 4 * j + 2 * i + d

    def state_equilibrium(self, u, r):
        p = self.p
        W = p.static_wheel_load
        z, phi = [], []
        for i in range(2):
            w = []
            for j, sign in ((0, 1.0), (1, -1.0)):
                F = W + sign * self.dQ
                delta = (F / self.C_H) ** (2.0 / 3.0)
                w.append(u[self._ch(j, i, 0)] + r[2 * j + i] + delta)
            z.append(0.5 * (w[0] + w[1]))
            phi.append((w[0] - w[1]) / self.s)
        g = G_ACC
        # Spring forces per side (same on both axles): S = −Mc g/4 ∓ M_roll/(4d).
        e_out = (-self.Mc * g / 4 - self.M_roll / (4 * self.d)) / p.kz
        e_in = (-self.Mc * g / 4 + self.M_roll / (4 * self.d)) / p.kz
        # z_c + σ d ψ + s_i a θ = z_i + σ d φ_i − e_σ, solved for (z_c, θ, ψ).
        rows, rhs = [], []
        for i, si in ((0, 1.0), (1, -1.0)):
            for sign, e in ((1.0, e_out), (-1.0, e_in)):
                rows.append([1.0, si * self.a, sign * self.d])
                rhs.append(z[i] + sign * self.d * phi[i] - e)
        zc, th, psi = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)[0]
        y = [u[self._ch(0, 0, 1)], u[self._ch(0, 1, 1)]]
        self.y0 = list(y)
        # Lateral: the wheelset follows the outer rail; the inner contact is offset so that
        # it carries no static force.
        self.y_off = [y[i] - u[self._ch(1, i, 1)] for i in range(2)]
        state = [float(zc), float(th), float(psi), z[0], phi[0], z[1], phi[1], y[0], y[1]]
        return state + [0.0] * 13

    def _forces(self, x, u, r):
        zc, th, psi, z1, f1, z2, f2, y1, y2 = x[:9]
        zs, phis, ys = (z1, z2), (f1, f2), (y1, y2)
        creep = x[18:22]
        F = [0.0] * 8
        dF = [0.0] * 8
        kc = self.p.k_lateral_contact
        for j, sign in ((0, 1.0), (1, -1.0)):
            for i in range(2):
                w = zs[i] + sign * 0.5 * self.s * phis[i]
                f, k = hertz_force(self.C_H, w - u[self._ch(j, i, 0)] - r[2 * j + i])
                F[self._ch(j, i, 0)] = f
                dF[self._ch(j, i, 0)] = -k
                off = 0.0 if j == 0 else self.y_off[i]
                e = kc * (ys[i] - u[self._ch(j, i, 1)] - off - creep[2 * j + i])
                F[self._ch(j, i, 1)] = (self.Y_axle if j == 0 else 0.0) + e
                dF[self._ch(j, i, 1)] = -kc
        return F, dF

    def contact(self, x, u, r):
        F, dF = self._forces(x, u, r)
        s = self.s
        wheel = [
            x[3] + 0.5 * s * x[4],
            x[5] + 0.5 * s * x[6],
            x[3] - 0.5 * s * x[4],
            x[5] - 0.5 * s * x[6],
        ]
        return F, dF, wheel

    def rate(self, x, u, r):
        p = self.p
        zc, th, psi, z1, f1, z2, f2, y1, y2 = x[:9]
        v = x[9:18]
        vzc, vth, vpsi, vz1, vf1, vz2, vf2, vy1, vy2 = v
        F, _ = self._forces(x, u, r)
        a, d, s = self.a, self.d, self.s
        acc_c = self.Mc * G_ACC
        mom_th = 0.0
        mom_psi = self.M_roll
        wz = [self.mw * G_ACC, self.mw * G_ACC]
        wphi = [0.0, 0.0]
        zw, fw, vzw, vfw = (z1, z2), (f1, f2), (vz1, vz2), (vf1, vf2)
        for i, si in ((0, 1.0), (1, -1.0)):
            for sign in (1.0, -1.0):
                e = zw[i] + sign * d * fw[i] - (zc + sign * d * psi + si * a * th)
                ev = vzw[i] + sign * d * vfw[i] - (vzc + sign * d * vpsi + si * a * vth)
                S = p.kz * e + p.cz * ev
                acc_c += S
                mom_th += si * a * S
                mom_psi += sign * d * S
                wz[i] -= S
                wphi[i] -= sign * d * S
        for i in range(2):
            for j, sign in ((0, 1.0), (1, -1.0)):
                Fv = F[self._ch(j, i, 0)]
                wz[i] -= Fv
                wphi[i] -= sign * 0.5 * s * Fv
        ys, vys = (y1, y2), (vy1, vy2)
        lat = [0.0, 0.0]
        dcreep = [0.0] * 4
        for i in range(2):
            lat[i] = self.Y_axle - 2 * p.ky * (ys[i] - self.y0[i]) - 2 * p.cy * vys[i]
            for j in range(2):
                e = F[self._ch(j, i, 1)] - (self.Y_axle if j == 0 else 0.0)
                lat[i] -= F[self._ch(j, i, 1)]
                dcreep[2 * j + i] = e / self.c_yc
        return (
            list(v)
            + [
                acc_c / self.Mc,
                mom_th / self.J,
                mom_psi / self.Ixx,
                wz[0] / self.mw,
                wphi[0] / self.Iw,
                wz[1] / self.mw,
                wphi[1] / self.Iw,
                lat[0] / self.mw,
                lat[1] / self.mw,
            ]
            + dcreep
        )
