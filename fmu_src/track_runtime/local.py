"""Rolling contacts over changed supports: the periodic rolling model plus internal
channels at fixed positions, the loop closed at every communication point.

With ``F`` (m) the contact forces at positions ``x_j(t) = x_j0 + vt`` and ``f`` (n) the
forces of the changes on the rail at the changed support DOFs ``z_i``
(`curvetrack_core.support_fit`):

* contacts → supports: ``ẏ_k = p_k y_k + R_k(t) F``, ``u_D^A = Re Σ_k y_k``, with
  ``R_k(t)[i, j] = W_k(kind_i, type_j, x_j(t) − z_i)`` interpolated on the fit's grid;
* supports → contacts (reciprocity, the same fit): ``ż_k = p_k z_k + f``,
  ``u_c^C = Re Σ_k R_k(t)ᵀ z_k``;
* supports ↔ supports: the fitted periodic receptance ``G`` (stepped as a
  `stepper.Stepper` steps it, its states among the modal ones), ``u_D = u_D^A + G f``;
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

from .hold import hold_coefficients
from .rolling import RollingStepper
from .stepper import DiscretisationCache, Stepper

#: The public sign of each supported DOF's force of the rail on the support: vertical
#: downward and lateral outward are positive (the centroid's ``u_x`` points towards the
#: centre), the axial force and the twisting moment along +z.
FORCE_SIGN = {"vertical": 1.0, "twist": 1.0, "lateral": -1.0, "axial": 1.0}


class SupportedRollingStepper:
    """`rolling.RollingStepper` with changed supports (module docstring); the same
    protocol, plus `support_forces`.

    Layout, chosen so that a step is few numpy calls on small arrays (at these sizes each
    call's overhead, not its arithmetic, is what a step costs). The modal states of A, C
    and G share one pole axis ``K'``: A's and C's ``K`` poles, then G's; A has zeros on
    G's poles and G's are stepped with G's own step sizes (`_transition`).

    * ``_W``, the fit's weights on its grid: per cell the lower point's weights and
      ``v ∂/∂x`` of them, so that a point gathers its rows in one call, and only when a
      contact enters another cell (`_window`);
    * ``_Q`` (2nm + n² + 2, K'): at the point, ``R_k`` and ``Ṙ_k = v ∂R_k/∂x`` for each
      (contact channel j, support DOF i) on A's poles, G's weights ``W_G[i, i']`` on G's
      poles, then the rows 1 and ``p_k``;
    * ``_Zt`` (2 + 3n, K'): the pending interval's ``β`` and ``pβ + 1``, the modal states
      ``x_A`` and ``[x_C x_G]`` (``_X``, a view; stored without the pending term), then
      ``p [x_C x_G]``. Two products of ``_Q`` with it give every sum over the poles that
      the point needs (`_prepare`);
    * ``_P``: every output at the point as one matrix on ``[1, F]`` (`_at`); the loop's
      part of it is one cached matrix on the sums above (`_loop`).
    """

    def __init__(self, rolling: RollingStepper, model: dict) -> None:
        sup = model["changed_supports"]
        self.rolling = rolling
        self.m = m = rolling.m
        self.speed = float(model["speed_m_per_s"])
        contacts = np.asarray(model["contacts_m"], dtype=float)
        x0 = np.repeat(contacts, 2)  # channel j's contact, vertical and lateral
        direction = np.tile([0, 1], contacts.size)  # channel j's
        L = float(model["fastener_spacing_m"])
        ch = sup["channels"]
        self.n = n = len(ch)
        z = np.array([c["j"] * L for c in ch])
        kind = np.array([c["kind"] for c in ch])
        sign = np.array([FORCE_SIGN[c["name"]] for c in ch])
        pA = np.asarray(sup["transfer_poles"], dtype=complex)
        G = sup["receptance"]
        pG = np.asarray(G["poles"], dtype=complex).reshape(-1)
        WG = np.asarray(G["weights"], dtype=complex)
        self._DG = np.asarray(G["D"], dtype=float)
        self._DG_any = bool(self._DG.any())  # G's D u̇ term, absent from most fits
        if WG.shape != (pG.size, n, n) or self._DG.shape != (n, n):
            raise ValueError("changed supports: receptance arrays have inconsistent shapes")
        if np.any(pG.real >= 0):
            raise ValueError("changed supports: receptance has poles with Re p >= 0 (unstable)")
        K = pA.size
        self._K, self._pA, self._pG, self._WG = K, pA, pG, WG
        self._p = p = np.concatenate([pA, pG])
        Kp = p.size
        nm = n * m

        # The window: the grid, its weights per cell and the point's gathered rows.
        Wt = np.moveaxis(sup["transfer_weights"], 0, 3)  # (kinds, 2, X, K)
        X = Wt.shape[2]
        xi0, dxi = sup["grid"]
        # In blocks of X rows per (support DOF kind, contact direction); cell X − 1 and
        # the cells outside the window read the block's last row, zero.
        lower = np.zeros(Wt.shape[:2] + (X, K), dtype=complex)
        lower[:, :, :-1] = Wt[:, :, :-1]
        rate = np.zeros_like(lower)
        rate[:, :, :-1] = np.diff(Wt, axis=2) * (self.speed / dxi)
        self._W = np.vstack([lower.reshape(-1, K), rate.reshape(-1, K)])
        self._last_cell = np.array(X - 1, dtype=np.uintp)
        first = (direction[:, None] + 2 * kind[None, :]) * X  # (m, n): (channel, DOF)
        self._first = (first[None] + np.array([0, lower.size // K])[:, None, None]).astype(
            np.uintp
        )
        self._rows = np.empty_like(self._first)
        self._gathered = np.empty((2 * nm, K), dtype=complex)  # lower weights and rates
        self._lower_f = self._gathered[:nm].view(float)
        # ξ = x_j0 + vt − z_i on the grid, (m, n), and in seconds of travel (s, the unit
        # of the position in the cell that multiplies the rates).
        self._g0 = ((x0[:, None] - z[None, :]) - xi0) / dxi
        self._rate = self.speed / dxi  # cells per second
        self._s0 = self._g0 / self._rate
        self._cell_s = np.empty((m, n))  # ξ at t = 0 from the cells' lower points, same unit
        self._cells_valid = (np.inf, -np.inf)  # the times at which the rows hold
        self._Q = np.zeros((2 * nm + n * n + 2, Kp), dtype=complex)
        self._Q[2 * nm : 2 * nm + n * n, K:] = WG.reshape(-1, n * n).T  # rows (i, i')
        self._Q[-2], self._Q[-1] = 1.0, p
        self._QR, self._Qd = self._Q[:nm], self._Q[nm : 2 * nm]
        self._QR_f = self._QR[:, :K].view(float)
        self._Qd_f = self._Qd[:, :K].view(float)
        self._tmp_f = np.empty((nm, 2 * K))
        self._w = np.empty((m, n))

        # The modal states.
        self._Zt = np.zeros((2 + 3 * n, Kp), dtype=complex)
        self._X = self._Zt[2 : 2 + 2 * n]  # [x_A; x_C x_G]
        self._beta = np.zeros(Kp, dtype=complex)  # of the pending interval
        self._hG = 0.0  # G's pending step (s), 0: none
        self._drive = np.zeros((2 * n, Kp), dtype=complex)  # [R F; f] of the point
        self._gdrive = np.empty_like(self._drive)
        self._modal = DiscretisationCache()  # by step: E, α, β on K' and G's step
        self._G_steps = DiscretisationCache()  # G's step sizes, as `stepper.Stepper` keeps
        self._gamma_key: tuple = ()
        self._FG_key: tuple = ()

        # The loop: the receptance G between the changed DOFs and the changes' dynamics.
        dyn = sup["dynamics"]
        self._a0, self._a1 = dyn["a0"], dyn["a1"]
        self._S = _optional(dyn["poles"], dyn["W"], n)
        self._Snew = _optional(dyn["new_poles"], dyn["new_W"], n)
        self._new = (sign * dyn["new_a0"], sign * dyn["new_a1"], sign)
        self._loop_key: tuple = ()
        self._f_prev = np.zeros(n)  # f at the start of the pending interval

        # Buffers of the point, rewritten at every point (`_prepare`).
        self._Y = np.empty((self._Q.shape[0], 2 + n), dtype=complex)
        self._Yc = np.empty((2 * m + n, 2), dtype=complex)
        self._BV = np.empty((2 * n, 1 + m))  # [u_D^A + u_D^G; ...]: base and ∂/∂F
        self._BV_0 = self._BV[:, 0].reshape(2, n)
        self._BV_F = self._BV[:, 1:].reshape(2, n, m)
        self._CUV = np.empty((2 * m, 1 + n))  # [u_c^C; u̇_c^C] on [1, f]
        self._CUV_v = self._CUV[m:, 1:].reshape(-1)
        # _P on [1, F]: rows f, u_D, u̇_D, the support forces (n each), u_c^C, u̇_c^C (m
        # each).
        self._P = np.zeros((4 * n + 2 * m, 1 + m))
        self._r = _Rows(n, m)
        self._F1 = np.ones(1 + m)  # [1, F]
        self._F = self._F1[1:]  # the forces set (N)
        self.reset()

    # ------------------------------------------------------------------- geometry
    @property
    def t(self) -> float:
        return self.rolling.t

    def _window(self) -> None:
        """``R_k(t)`` and ``Ṙ_k = v ∂R_k/∂x`` (1/s) into ``_Q``: the weights interpolated
        linearly on the grid at the contacts' positions, zero outside the window."""
        t = self.t
        lo, hi = self._cells_valid
        if not lo <= t < hi:
            self._gather(t)
        # The position in each cell in seconds of travel, (m, n): R = lower + w Ṙ, in real
        # arithmetic (a product of real and complex arrays is cast in a buffer).
        w = np.add(self._cell_s, t, out=self._w)
        np.multiply(w.reshape(-1, 1), self._Qd_f, out=self._tmp_f)
        np.add(self._lower_f, self._tmp_f, out=self._QR_f)

    def _gather(self, t: float) -> None:
        """The rows of the cells the contacts are in at ``t`` (s), and the times over
        which they stay there (the contacts move forward: up to the first entry into a
        next cell, less a margin far above the rounding of ``g``)."""
        g = self._g0 + self._rate * t
        i = np.floor(g)
        # A negative cell is a huge unsigned one: both ends of the window clip to the last
        # cell, whose rows are zero.
        cell = np.minimum(i.astype(np.intp).view(np.uintp), self._last_cell)
        np.add(self._first, cell, out=self._rows)
        # mode="clip": the rows are valid, and "raise" would buffer the output.
        self._W.take(self._rows.reshape(-1), axis=0, out=self._gathered, mode="clip")
        self._Qd[:, : self._K] = self._gathered[self.n * self.m :]
        np.subtract(self._s0, i / self._rate, out=self._cell_s)
        ahead = float(np.min(i + 1.0 - g)) - 1e-9  # cells to the first crossing
        self._cells_valid = (t, t + max(ahead, 0.0) / self._rate)

    # ------------------------------------------------------------------- the loop
    def _feedthrough(self) -> tuple[np.ndarray, np.ndarray]:
        """``(FG, D/h)`` of G over its pending step h (`stepper.Stepper`): ``[u_D^G; u̇_D^G]
        = base + FG f`` with ``FG = [Re Σ W β + D; Re Σ W (pβ + 1) + D/h]``, and ``D/h``
        on the force at the interval's start (before any step: ``[D; Re Σ W]``, 0)."""
        key = self._FG_key
        if key and key[0] is self._beta:
            return self._FG_value
        bG, n = self._beta[self._K :], self.n
        W, D, h = self._WG, self._DG, self._hG
        Dh = D / h if h > 0 else np.zeros((n, n))
        FG = np.vstack([np.einsum("kij,k->ij", W, bG).real + D,
                        np.einsum("kij,k->ij", W, self._pG * bG + 1.0).real + Dh])  # fmt: skip
        self._FG_key, self._FG_value = (self._beta,), (FG, Dh)
        return self._FG_value

    def _loop(self, FG: np.ndarray, FS: np.ndarray | None, FSn: np.ndarray | None):
        """``(M, M_S)`` of the loop for the feedthroughs ``FG``, ``FS`` and ``FSn`` of the
        pending interval (they change only with the step size): the rows ``[f; u_D; u̇_D;
        support forces]`` of `_P` are ``M B + M_S b_S``, ``B = [u_D^A; u̇_D^A]`` plus G's
        base.

        ``f = T B − L⁻¹ b_S`` with ``L = I + K0 FG_u + a1 FG_v``, ``T = −L⁻¹ [K0 a1]`` and
        ``K0`` the change's stiffness (its sleeper poles' feedthrough ``FS`` included);
        ``[u_D; u̇_D] = B + FG f``; the support forces ``K_f [u_D; u̇_D]``, ``K_f`` the new
        support's (`support_forces`; its poles' base is added at each point)."""
        key = self._loop_key
        if key and key[0] is FG and key[1] is FS and key[2] is FSn:
            return self._loop_value
        n = self.n
        K0 = np.diag(self._a0) if FS is None else np.diag(self._a0) + FS[:n]
        Kcat = np.hstack([K0, np.diag(self._a1)])
        Linv = np.linalg.inv(np.eye(n) + Kcat @ FG)
        a0, a1, sign = self._new
        Kf = np.hstack([np.diag(a0) if FSn is None else np.diag(a0) + sign[:, None] * FSn[:n],
                        np.diag(a1)])  # fmt: skip
        T = -(Linv @ Kcat)
        U = np.eye(2 * n) + FG @ T
        M = np.vstack([T, U, Kf @ U])
        M_S = -np.vstack([Linv, FG @ Linv, Kf @ FG @ Linv])
        self._loop_key, self._loop_value = (FG, FS, FSn), (M, M_S)
        return self._loop_value

    def _prepare(self) -> None:
        """Everything at the current point that does not depend on the forces: the loop
        solved for ``f = f0 + Φ F`` and every output as an affine function of ``F``
        (``_P``). A master reads the outputs several times per step while it iterates on
        the forces; each read is then one product (`_at`)."""
        n, m, r = self.n, self.m, self._r
        nm = n * m
        self._window()
        Q, Zt = self._Q, self._Zt
        # Sums over the poles: R β, R (pβ + 1), Ṙ β and the states' Σ x_A, Σ p x_A ...
        Y = np.matmul(Q, Zt[: 2 + n].T, out=self._Y).real
        # ... and per channel j Σ_i R_i x_C,i, Σ_i Ṙ_i x_C,i, Σ_i R_i p x_C,i, then per DOF
        # i G's Σ_i' W_G[i, i'] x_G,i' and Σ_i' W_G[i, i'] p x_G,i'.
        rows = Q[: 2 * nm + n * n].reshape(2 * m + n, -1)
        Yc = np.matmul(rows, Zt[2 + n :].reshape(2, -1).T, out=self._Yc).real
        # Contacts -> supports, and G's response to the stored states, affine in F.
        BV = self._BV
        FG, Dh = self._feedthrough()
        np.add(Y[-2:, 2:], Yc[2 * m :].T, out=self._BV_0)
        if self._hG > 0 and self._DG_any:
            self._BV_0[1] -= Dh @ self._f_prev  # G's D u̇ over the pending interval
        self._BV_F[...] = Y[:nm, :2].reshape(m, n, 2).T  # ∂u_D^A/∂F, ∂u̇_D^A/∂F
        # Supports -> contacts (reciprocity: C has A's poles and steps, so its output
        # weights are A's input weights transposed): u_c^C = Re Σ R_kᵀ (x_C,k + β_k f).
        CUV = self._CUV
        CUV[:m, 0] = Yc[:m, 0]
        np.add(Yc[m : 2 * m, 0], Yc[:m, 1], out=CUV[m:, 0])
        CUV[:m, 1:] = Y[:nm, 0].reshape(m, n)
        np.add(Y[nm : 2 * nm, 0], Y[:nm, 1], out=self._CUV_v)
        FS = FSn = None
        if self._S is not None:
            baseS, FS = self._S.affine()
        if self._Snew is not None:
            baseSn, FSn = self._Snew.affine()
        M, M_S = self._loop(FG, FS, FSn)
        P = self._P
        np.matmul(M, BV, out=P[r.loop])
        if FS is not None:
            P[r.loop, 0] += M_S @ baseS[:n]
        if FSn is not None:
            P[r.force, 0] += self._new[2] * baseSn[:n]
        np.matmul(CUV[:, 1:], P[r.f], out=P[r.contacts])
        P[r.contacts, 0] += CUV[:, 0]
        self._dC = P[r.contacts.start : r.contacts.start + m, 1:]  # MC Φ
        self._fresh = False

    def _at(self) -> None:
        """The point's outputs for the forces set (`_P` on ``[1, F]``)."""
        if not self._fresh:
            self._out = self._P @ self._F1
            self._fresh = True

    def reset(self, u0: np.ndarray | None = None) -> None:
        """As `rolling.RollingStepper.reset`; with ``u0`` the changed supports start in
        the static equilibrium of the contacts at their initial positions."""
        self.rolling.reset(u0)
        F = np.zeros(self.m) if u0 is None else np.asarray(u0, dtype=float).copy()
        n, K, pA, pG = self.n, self._K, self._pA, self._pG
        self._window()
        xA = -(F @ self._QR[:, :K].reshape(self.m, -1)).reshape(n, -1) / pA
        # Static loop: u_D = u_D^A + G(0) f, f = −ΔK(0) u_D.
        uA = xA.real.sum(1)
        G0 = self._DG - np.einsum("kij,k->ij", self._WG, 1.0 / pG).real
        dK0 = np.diag(self._a0) + (self._S.static() if self._S is not None else 0.0)
        uD = np.linalg.solve(np.eye(n) + G0 @ dK0, uA)
        f = -dK0 @ uD
        self._set_modal(
            np.hstack([xA, np.zeros((n, pG.size))]),
            -f[:, None] / self._p,
            np.zeros(self._p.size, complex),
            0.0,
            f,
        )
        for s in (self._S, self._Snew):
            if s is not None:
                s.reset(uD)
        self.set_input(F)
        self._prepare()

    def _set_modal(self, xA, xCG, beta, hG: float, f_prev: np.ndarray) -> None:
        """States (n, K') and the pending interval (``β`` (K',), G's step (s) and the
        force at its start (N)) into ``_Zt``."""
        n, Zt = self.n, self._Zt
        Zt[2 : 2 + n] = xA
        Zt[2 + n : 2 + 2 * n] = xCG
        np.multiply(self._p, xCG, out=Zt[2 + 2 * n :])
        self._hG = hG
        self._f_prev = np.array(f_prev, dtype=float)
        self._set_beta(beta)

    def _set_beta(self, beta: np.ndarray) -> None:
        self._beta = beta
        self._Zt[0] = beta
        self._Zt[1] = self._p * beta + 1.0

    def set_input(self, u: np.ndarray) -> None:
        """Forces (N) at the current communication point."""
        self.rolling.set_input(u)
        self._F[:] = u
        self._fresh = False

    def outputs(self) -> tuple[np.ndarray, np.ndarray]:
        """Rail displacements (m) and velocities (m/s) under the moving contacts."""
        self._at()
        c = self._r.contacts.start
        y, v = self.rolling.outputs()
        return y + self._out[c : c + self.m], v + self._out[c + self.m :]

    def compliance(self) -> np.ndarray:
        """One-step compliance (m/N), the changed supports' loop included."""
        return self.rolling.compliance() + self._dC

    def support_forces(self) -> np.ndarray:
        """The force of the rail on each changed support DOF (N, or N·m for the twist) at
        the current point, signs `FORCE_SIGN`: ``K_new(s) u_D``."""
        self._at()
        return self._out[self._r.force].copy()

    def _transition(self, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """``(E, Γ, β, h_G)`` of a step ``h`` after the pending interval: ``x ← E x + Γ g``
        with ``Γ = α(h) + E β(pending)``, then ``β(h)`` pending. A and C take ``h``; G
        takes a step it has taken before within `stepper.STEP_RTOL`, as a
        `stepper.Stepper` does (the native runtime steps G so)."""
        c = self._modal.get(h)
        if c is None:
            hG = self._G_steps.kept_step(h)
            if hG not in self._G_steps:
                self._G_steps.remember(hG, None)
            A, G = hold_coefficients(self._pA, h), hold_coefficients(self._pG, hG)
            c = tuple(np.concatenate(pair) for pair in zip(A, G, strict=True)) + (hG,)
            self._modal.remember(h, c)
        E, alpha, beta, hG = c
        key = self._gamma_key
        if not (key and key[0] == h and key[1] is self._beta):
            self._gamma = (E, alpha + E * self._beta)
            self._gamma_key = (h, self._beta)
        return self._gamma + (beta, hG)

    def step(self, h: float) -> None:
        """Advance by ``h`` (s, finite and > 0; checked by `rolling`)."""
        self._at()
        n, r = self.n, self._r
        f = self._out[r.f]
        self.rolling.step(h)
        drive = self._drive  # of the point: R F and f (real arithmetic, as in `_window`)
        RF = drive[:n, : self._K].view(float)
        np.matmul(self._F, self._QR_f.reshape(self.m, -1), out=RF.reshape(-1))
        drive[n:] = f[:, None]
        E, gamma, beta, hG = self._transition(h)
        X = self._X
        X *= E
        X += np.multiply(gamma, drive, out=self._gdrive)
        np.multiply(self._p, X[n:], out=self._Zt[2 + 2 * n :])
        self._f_prev = f
        self._hG = hG
        if beta is not self._beta:
            self._set_beta(beta)
        for s in (self._S, self._Snew):
            if s is not None:
                s.set_input(self._out[r.uD])
                s.step(h)
        self._prepare()

    # ------------------------------------------------------------------ state
    def get_state(self) -> dict:
        """Complete state, JSON-compatible (for FMU get/set state)."""
        n, K, b = self.n, self._K, self._beta[: self._K]
        modal = {
            name: {"re": x.real.tolist(), "im": x.imag.tolist(),
                   "beta_re": b.real.tolist(), "beta_im": b.imag.tolist()}
            for name, x in (("A", self._X[:n, :K].T), ("C", self._X[n:, :K].T))
        }  # fmt: skip
        xG, f = self._X[n:, K:].T, self._f_prev.tolist()
        G = {"x_re": xG.real.tolist(), "x_im": xG.imag.tolist(), "u": f, "u_prev": f, "h": self._hG}
        steppers = {
            name: st.get_state()
            for name, st in (("S", self._S), ("Snew", self._Snew))
            if st is not None
        }
        return {"rolling": self.rolling.get_state(), "F": self._F.tolist(), **modal, "G": G,
                **steppers}  # fmt: skip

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
        n, K = self.n, self._K
        new = {}
        for name in ("A", "C"):
            s = state[name]
            x = np.asarray(s["re"], dtype=float) + 1j * np.asarray(s["im"], dtype=float)
            b = np.asarray(s["beta_re"], dtype=float) + 1j * np.asarray(s["beta_im"], float)
            if x.shape != (K, n) or b.shape != (K,):
                raise ValueError("modal state shape")
            new[name] = (x.T, b)
        if not np.array_equal(new["A"][1], new["C"][1]):
            raise ValueError("A and C share their pending interval")
        g = state["G"]
        xG = np.asarray(g["x_re"], dtype=float) + 1j * np.asarray(g["x_im"], dtype=float)
        f_prev = np.asarray(g["u_prev"], dtype=float)
        hG = float(g["h"])
        if xG.shape != (self._pG.size, n) or f_prev.shape != (n,) or not hG >= 0:
            raise ValueError("receptance state")
        F = np.asarray(state["F"], dtype=float)
        if F.shape != (self.m,):
            raise ValueError("force shape")
        self.rolling.set_state(state["rolling"])
        for name, st in (("S", self._S), ("Snew", self._Snew)):
            if st is not None:
                st.set_state(state[name])
        betaG = hold_coefficients(self._pG, hG)[2] if hG > 0 else np.zeros(self._pG.size)
        self._set_modal(
            np.hstack([new["A"][0], np.zeros((n, self._pG.size))]),
            np.hstack([new["C"][0], xG.T]),
            np.concatenate([new["A"][1], betaG]),
            hG,
            f_prev,
        )
        self._F[:] = F
        self._prepare()


class _Rows:
    """The row blocks of `SupportedRollingStepper._P` (see there)."""

    def __init__(self, n: int, m: int) -> None:
        self.f = slice(0, n)
        self.uD = slice(n, 2 * n)
        self.loop = slice(0, 4 * n)  # f, u_D, u̇_D, support forces
        self.force = slice(3 * n, 4 * n)
        self.contacts = slice(4 * n, 4 * n + 2 * m)  # u_c^C, u̇_c^C


def _optional(poles: np.ndarray, W: np.ndarray, n: int) -> Stepper | None:
    if np.size(poles) == 0:
        return None
    return Stepper({"poles": poles, "weights": W, "D": np.zeros((n, n))})


def track_stepper(model: dict, *, derive: bool = True):
    """The stepper of a model file (`model_file.read_model`): fixed contacts
    (`stepper.Stepper`), rolling (`rolling.RollingStepper`) or rolling over changed
    supports (`SupportedRollingStepper`). ``derive`` False: every step size of the track
    computed exactly (`hold.Anchors`), a reference to compare with."""
    if "speed_m_per_s" not in model:
        return Stepper(model, derive=derive)
    rolling = RollingStepper.from_model(model, derive=derive)
    if model.get("changed_supports"):
        return SupportedRollingStepper(rolling, model)
    return rolling
