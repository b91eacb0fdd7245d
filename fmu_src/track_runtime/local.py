"""Rolling contacts over changed supports: the periodic rolling model plus internal
channels at fixed positions, the loop closed at every communication point.

With ``F`` (m) the contact forces at positions ``x_j(t) = x_j0 + vt`` and ``f`` (n) the
forces of the changes on the rail at the changed support DOFs ``z_i``
(`curvetrack_core.support_fit`):

* contacts → supports: ``ẏ_k = p_k y_k + R_k(t) F``, ``u_D^A = Re Σ_k y_k``, with
  ``R_k(t)[i, j] = W_k(kind_i, type_j, x_j(t) − z_i)`` interpolated on the fit's grid;
* supports → contacts (reciprocity, the same fit): ``ż_k = p_k z_k + f``,
  ``u_c^C = Re Σ_k R_k(t)ᵀ z_k``;
* supports ↔ supports: the fitted periodic receptance ``G`` (a `stepper.Stepper`),
  ``u_D = u_D^A + G f``;
* the changes: ``f = −ΔK(s) u_D = −a0 u_D − a1 u̇_D − S(u_D)``, ``S`` the sleeper poles
  (a `stepper.Stepper`; absent without a second layer);
* the contacts: ``u_c = `rolling` (F) + u_c^C``.

The states are stepped exactly for inputs linear over a step (first-order hold) like
`stepper`; ``R_k(t) F(t)`` is taken linear over the step, which is exact for a contact
that does not cross a grid point and otherwise within (v h/Δξ)² of it. At each point the
outputs are affine in ``F`` and ``f``; ``f`` is solved from the loop (n × n), so the outputs
and the one-step compliance include the changed supports' feedthrough.

Numpy only: it runs inside the FMU.
"""

from __future__ import annotations

import numpy as np

from .rolling import RollingStepper
from .stepper import DiscretisationCache, Stepper, hold_coefficients

#: The public sign of each supported DOF's force of the rail on the support: vertical
#: downward and lateral outward are positive (the centroid's ``u_x`` points towards the
#: centre), the axial force and the twisting moment along +z.
FORCE_SIGN = {"vertical": 1.0, "twist": 1.0, "lateral": -1.0, "axial": 1.0}


class _Modal:
    """Modal states ``ẋ_k = p_k x_k + g_k(t)`` (K, n), complex, with per-pole inputs
    ``g`` (K, n), or one input for every pole (n,), linear over each step; stored without
    the pending end-point term, as `stepper`."""

    def __init__(self, poles: np.ndarray, n: int) -> None:
        self.p = np.asarray(poles, dtype=complex)
        self.x = np.zeros((self.p.size, n), dtype=complex)
        self.beta = np.zeros(self.p.size, dtype=complex)  # of the pending interval
        self._cache = DiscretisationCache()

    def coefficients(self, h: float):
        c = self._cache.get(h)
        if c is None:
            c = hold_coefficients(self.p, h)
            self._cache.remember(h, c)
        return c

    def now(self, g: np.ndarray) -> np.ndarray:
        """The state at the current point for the inputs ``g`` (K, n) at that point."""
        return self.x + self.beta[:, None] * g

    def step(self, h: float, g: np.ndarray) -> None:
        E, alpha, beta = self.coefficients(h)
        self.x = E[:, None] * self.now(g) + alpha[:, None] * g
        self.beta = beta

    def equilibrium(self, g: np.ndarray) -> None:
        self.x = -np.broadcast_to(g, self.x.shape) / self.p[:, None]
        self.beta = np.zeros_like(self.beta)


class SupportedRollingStepper:
    """`rolling.RollingStepper` with changed supports (module docstring); the same
    protocol, plus `support_forces`."""

    def __init__(self, rolling: RollingStepper, model: dict) -> None:
        sup = model["changed_supports"]
        self.rolling = rolling
        self.m = rolling.m
        self.speed = float(model["speed_m_per_s"])
        contacts = np.asarray(model["contacts_m"], dtype=float)
        self._x0 = np.repeat(contacts, 2)  # channel j's contact, vertical and lateral
        self._type = np.tile([0, 1], contacts.size)
        L = float(model["fastener_spacing_m"])
        ch = sup["channels"]
        self.n = len(ch)
        self._z = np.array([c["j"] * L for c in ch])
        self._kind = np.array([c["kind"] for c in ch])
        self._sign = np.array([FORCE_SIGN[c["name"]] for c in ch])
        Wt = np.moveaxis(sup["transfer_weights"], 0, 3)  # (kinds, 2, X, K)
        self._X = Wt.shape[2]
        self._W2 = np.ascontiguousarray(Wt.reshape(-1, Wt.shape[3]))
        # The first row of each (support DOF, contact channel) pair's grid in _W2.
        self._rows = (self._kind[:, None] * 2 + self._type[None, :]) * self._X
        self._xi0, self._dxi = sup["grid"]
        # ξ = x_j0 + vt − z_i on the grid at t = 0, (n, m).
        self._g0 = ((self._x0[None, :] - self._z[:, None]) - self._xi0) / self._dxi
        self._A = _Modal(sup["transfer_poles"], self.n)
        self._C = _Modal(sup["transfer_poles"], self.n)
        self._G = Stepper(sup["receptance"])
        dyn = sup["dynamics"]
        self._a0, self._a1 = dyn["a0"], dyn["a1"]
        self._K0, self._eye = np.diag(self._a0), np.eye(self.n)
        self._new_a0, self._new_a1 = dyn["new_a0"], dyn["new_a1"]
        self._S = _optional(dyn["poles"], dyn["W"], self.n)
        self._Snew = _optional(dyn["new_poles"], dyn["new_W"], self.n)
        self.reset()

    # ------------------------------------------------------------------- geometry
    @property
    def t(self) -> float:
        return self.rolling.t

    def _residues(self) -> tuple[np.ndarray, np.ndarray] | None:
        """``R_k(t)`` and its slope in x (1/m) as (n, m, K) arrays, interpolated linearly on
        the grid and zero outside the window; None when no contact is inside it."""
        g = self._g0 + (self.speed / self._dxi) * self.t  # grid coordinate of ξ, (n, m)
        i = np.floor(g)
        inside = (i >= 0) & (i < self._X - 1)
        if not inside.any():
            return None
        i = np.where(inside, i, 0.0)
        row = self._rows + i.astype(int)  # rows of the (kinds·2·X, K) weights
        lo, hi = self._W2[row], self._W2[row + 1]
        on = inside[:, :, None]
        slope = (hi - lo) * on
        return lo * on + (g - i)[:, :, None] * slope, slope / self._dxi

    # ------------------------------------------------------------------- the loop
    def _prepare(self) -> None:
        """Everything at the current point that does not depend on the forces: the loop
        solved for ``f = f0 + Φ F`` and the outputs' affine parts. A master reads the
        outputs several times per step while it iterates on the forces; each read is
        then a few small products (`_at`)."""
        A, C, p = self._A, self._C, self._A.p
        n, m = self.n, self.m
        baseG, FG = self._G.affine()
        K0 = self._K0
        bS = 0.0
        if self._S is not None:
            baseS, FS = self._S.affine()
            K0 = K0 + FS[:n]
            bS = baseS[:n]
        # Contacts -> supports, affine in F: the stored states hold no input of this point.
        bD = A.x.real.sum(0) + baseG[:n]
        bV = (p[:, None] * A.x).real.sum(0) + baseG[n:]
        RdR = self._residues()
        if RdR is None:
            R = None
            MA = MvA = np.zeros((n, m))
            uC0, vC0 = np.zeros(m), np.zeros(m)
            MC = MvC = np.zeros((m, n))
        else:
            R, dR = RdR
            # C has A's poles and steps, hence the same pending β: its output weights are
            # A's input weights transposed (reciprocity).
            beta = A.beta
            R2 = R.reshape(n * m, -1)
            MA = (R2 @ beta).real.reshape(n, m)  # ∂u_D^A/∂F
            MvA = (R2 @ (p * beta + 1.0)).real.reshape(n, m)
            MC = MA.T
            MvC = (self.speed * (dR.reshape(n * m, -1) @ beta)).real.reshape(n, m).T + MvA.T
            # Supports -> contacts: u_c^C = Re Σ R_kᵀ (z_k + β_k f), d/dt R = v dR.
            zx = C.x
            uC0 = np.einsum("ijk,ki->j", R, zx).real
            vC0 = np.einsum("ijk,ki->j", self.speed * dR + R * p, zx).real
        a1 = self._a1[:, None]
        lhs = self._eye + K0 @ FG[:n] + a1 * FG[n:]
        rhs = np.empty((n, 1 + m))
        rhs[:, 0] = -(K0 @ bD) - self._a1 * bV - bS
        rhs[:, 1:] = -(K0 @ MA) - a1 * MvA
        sol = rhs / lhs[0, 0] if n == 1 else np.linalg.solve(lhs, rhs)
        f0, Phi = sol[:, 0], sol[:, 1:]
        self._affine = {
            "R": R,
            "f0": f0,
            "Phi": Phi,
            "uD": (bD + FG[:n] @ f0, MA + FG[:n] @ Phi),
            "vD": (bV + FG[n:] @ f0, MvA + FG[n:] @ Phi),
            "uC": (uC0, MC),
            "vC": (vC0, MvC),
            "dC": MC @ Phi,
        }
        self._at()

    def _at(self) -> None:
        """The point's loop forces and outputs for the forces set."""
        a, F = self._affine, self._F
        f = a["f0"] + a["Phi"] @ F
        self._point = {
            "f": f,
            "uD": a["uD"][0] + a["uD"][1] @ F,
            "vD": a["vD"][0] + a["vD"][1] @ F,
            "uC": a["uC"][0] + a["uC"][1] @ f,
            "vC": a["vC"][0] + a["vC"][1] @ f,
        }

    def _drive(self, R: np.ndarray | None, F: np.ndarray) -> np.ndarray:
        """``R_k F`` (K, n): the contacts' drive of the supports (none outside the window)."""
        return np.zeros(self._A.x.shape, complex) if R is None else np.einsum("ijk,j->ki", R, F)

    def reset(self, u0: np.ndarray | None = None) -> None:
        """As `rolling.RollingStepper.reset`; with ``u0`` the changed supports start in
        the static equilibrium of the contacts at their initial positions."""
        self.rolling.reset(u0)
        F = np.zeros(self.m) if u0 is None else np.asarray(u0, dtype=float).copy()
        RdR = self._residues()
        RF = self._drive(None if RdR is None else RdR[0], F)
        self._A.equilibrium(RF)
        # Static loop: u_D = u_D^A + G(0) f, f = −ΔK(0) u_D.
        uA = (-RF / self._A.p[:, None]).real.sum(0)
        G0 = self._G.static()
        dK0 = self._K0 + (self._S.static() if self._S is not None else 0.0)
        uD = np.linalg.solve(np.eye(self.n) + G0 @ dK0, uA)
        f = -dK0 @ uD
        self._C.equilibrium(f)  # the same force into every pole
        self._G.reset(f)
        for s in (self._S, self._Snew):
            if s is not None:
                s.reset(uD)
        self._F = F
        self._prepare()

    def set_input(self, u: np.ndarray) -> None:
        """Forces (N) at the current communication point."""
        self.rolling.set_input(u)
        self._F = np.array(u, dtype=float)
        self._at()

    def outputs(self) -> tuple[np.ndarray, np.ndarray]:
        """Rail displacements (m) and velocities (m/s) under the moving contacts."""
        y, v = self.rolling.outputs()
        return y + self._point["uC"], v + self._point["vC"]

    def compliance(self) -> np.ndarray:
        """One-step compliance (m/N), the changed supports' loop included."""
        return self.rolling.compliance() + self._affine["dC"]

    def support_forces(self) -> np.ndarray:
        """The force of the rail on each changed support DOF (N, or N·m for the twist) at
        the current point, signs `FORCE_SIGN`: ``K_new(s) u_D``."""
        uD, vD = self._point["uD"], self._point["vD"]
        force = self._new_a0 * uD + self._new_a1 * vD
        if self._Snew is not None:
            base, F = self._Snew.affine()
            force = force + base[: self.n] + F[: self.n] @ uD
        return self._sign * force

    def step(self, h: float) -> None:
        """Advance by ``h`` (s, finite and > 0; checked by `rolling`)."""
        pt = self._point
        self.rolling.step(h)
        self._A.step(h, self._drive(self._affine["R"], self._F))
        self._C.step(h, pt["f"])  # the same force into every pole
        self._G.set_input(pt["f"])
        self._G.step(h)
        for s in (self._S, self._Snew):
            if s is not None:
                s.set_input(pt["uD"])
                s.step(h)
        self._prepare()

    # ------------------------------------------------------------------ state
    def get_state(self) -> dict:
        """Complete state, JSON-compatible (for FMU get/set state)."""
        modal = {
            name: {"re": st.x.real.tolist(), "im": st.x.imag.tolist(),
                   "beta_re": st.beta.real.tolist(), "beta_im": st.beta.imag.tolist()}
            for name, st in (("A", self._A), ("C", self._C))
        }  # fmt: skip
        steppers = {
            name: st.get_state()
            for name, st in (("G", self._G), ("S", self._S), ("Snew", self._Snew))
            if st is not None
        }
        return {"rolling": self.rolling.get_state(), "F": self._F.tolist(), **modal, **steppers}

    def set_state(self, state: dict) -> None:
        """Restore a state from `get_state` exactly; a state that does not fit this model
        raises ValueError and leaves the current state as it was."""
        backup = self.get_state()
        try:
            self._restore(state)
        except (KeyError, TypeError, ValueError):
            self._restore(backup)
            raise ValueError("state does not match this model") from None

    def _restore(self, state: dict) -> None:
        new = {}
        for name, st in (("A", self._A), ("C", self._C)):
            s = state[name]
            x = np.asarray(s["re"], dtype=float) + 1j * np.asarray(s["im"], dtype=float)
            b = np.asarray(s["beta_re"], dtype=float) + 1j * np.asarray(s["beta_im"], float)
            if x.shape != st.x.shape or b.shape != st.beta.shape:
                raise ValueError("modal state shape")
            new[name] = (x, b)
        F = np.asarray(state["F"], dtype=float)
        if F.shape != (self.m,):
            raise ValueError("force shape")
        self.rolling.set_state(state["rolling"])
        for name, st in (("G", self._G), ("S", self._S), ("Snew", self._Snew)):
            if st is not None:
                st.set_state(state[name])
        for name, st in (("A", self._A), ("C", self._C)):
            st.x, st.beta = new[name]
        self._F = F
        self._prepare()


def _optional(poles: np.ndarray, W: np.ndarray, n: int) -> Stepper | None:
    if np.size(poles) == 0:
        return None
    return Stepper({"poles": poles, "weights": W, "D": np.zeros((n, n))})


def track_stepper(model: dict):
    """The stepper of a model file (`model_file.read_model`): fixed contacts
    (`stepper.Stepper`), rolling (`rolling.RollingStepper`) or rolling over changed
    supports (`SupportedRollingStepper`)."""
    if "speed_m_per_s" not in model:
        return Stepper(model)
    rolling = RollingStepper.from_model(model)
    if model.get("changed_supports"):
        return SupportedRollingStepper(rolling, model)
    return rolling
