"""Rolling contacts in the time domain: the moving-load harmonics as modulated causal models.

Contacts roll together at speed v; for forces ``F(t)`` on the channels the rail
displacements under the moving contacts are (issue 12's realisation, exact for constant
speed)

    u(t) = Re y_0(t) + 2 Re Σ_{n ≥ 1} e^{inΩt} y_n(t),   y_n = h_n ∗ F,   Ω = 2πv/L,
           + Re C_0 u_ref + 2 Re Σ_{n ≥ 1} e^{inΩt} C_n u_ref,

with ``ĥ_n(ω) = A_n(ω)`` fitted causally on negative and positive frequencies
(`curvetrack_core.harmonic_fit`; ``h_{−n} = conj(h_n)``, which is what makes the sum real).
Each ``y_n`` is stepped exactly by the first-order-hold recursion of `stepper` with complex
output, and the modulation is applied at the communication point, so the one-step
compliance includes it: ``C(t) = Re F_0 + 2 Re Σ e^{inΩt} F_n``. All harmonics share the
step, so their poles are stepped as one stack and the modulated terms are summed as one
array: a Python step costs a fixed few numpy calls plus one product per harmonic. The
``C_n`` terms make the response to the constant forces ``u_ref`` the model was reset under
(the static wheel loads) the table's quasi-static response exactly
(`curvetrack_core.harmonic_fit.static_corrections`); the fits then carry only the force
variations.

Numpy only, like `stepper`: it is meant to run inside an FMU.
"""

from __future__ import annotations

import math

import numpy as np

from .hold import Anchors
from .stepper import DiscretisationCache, feedthrough_weights, pending_anchor


class RollingStepper:
    """The rolling-contact model for ``m`` force channels.

    ``parts``: ``(n, poles (K,), residues (K, m, m))`` for n = 0 and each kept n ≥ 1;
    ``Omega``: the fastener-passing circular frequency 2πv/L (rad/s); ``corrections``:
    ``[(n, C_n (m, m)), ...]`` for n >= 0 (module docstring); ``derive`` as for
    `stepper.Stepper`. Protocol as `stepper.Stepper`: reset, then at each point set the
    forces, read the outputs, step.
    """

    def __init__(
        self,
        parts: list[tuple[int, np.ndarray, np.ndarray]],
        Omega: float,
        corrections: list | None = None,
        *,
        derive: bool = True,
    ) -> None:
        orders = [int(n) for n, _, _ in parts]
        if 0 not in orders or len(set(orders)) != len(orders) or min(orders) < 0:
            raise ValueError(f"parts must hold n = 0 once and distinct n >= 1, got {orders}")
        if not (np.isfinite(Omega) and Omega > 0):
            raise ValueError(f"Omega must be finite and > 0 rad/s, got {Omega!r}")
        self.Omega = float(Omega)
        poles = [np.asarray(p, dtype=complex).reshape(-1) for _, p, _ in parts]
        weights = [np.asarray(R, dtype=complex) for _, _, R in parts]
        self.m = m = weights[0].shape[-1]
        if any(W.shape != (p.size, m, m) for p, W in zip(poles, weights, strict=True)):
            raise ValueError("model arrays have inconsistent shapes")
        self._p = np.concatenate(poles)
        if np.any(self._p.real >= 0):
            raise ValueError("model has poles with Re p >= 0 (unstable)")
        corrections = [(int(n), np.asarray(C, dtype=complex)) for n, C in corrections or []]
        if any(n < 0 or C.shape != (m, m) for n, C in corrections):
            raise ValueError("corrections must be (n >= 0, (m, m) array) pairs")
        self._corrections = corrections
        # Every harmonic's states are rows of one stack x[k, j] (pole k, force channel j),
        # stepped together. The outputs keep each harmonic's own products and add the
        # modulated terms in a fixed order (the parts', then the corrections'), so that
        # the stack changes no bit of the forces against one stepper per harmonic.
        self._sizes = [q.size for q in poles]
        edges = np.cumsum([0, *self._sizes])
        self._slices = [slice(a, b) for a, b in zip(edges[:-1], edges[1:], strict=True)]
        self._CC = []
        for q, W in zip(poles, weights, strict=True):
            C = np.ascontiguousarray(np.transpose(W, (1, 0, 2)).reshape(m, -1))
            Cp = np.ascontiguousarray(np.transpose(W * q[:, None, None], (1, 0, 2)).reshape(m, -1))
            self._CC.append(np.vstack([C, Cp]))  # displacement and velocity, y = CC x
        self._CCk = [feedthrough_weights(CC, m) for CC in self._CC]  # (2m, m, K_n)
        self._Wsum = [W.sum(axis=0) for W in weights]  # Σ_k W_k: the u term of a velocity
        self._Wsum_stack = np.array(self._Wsum)  # (parts, m, m), added to all parts at once
        self._F0 = np.array([np.vstack([np.zeros((m, m)), Ws]) for Ws in self._Wsum])
        n_parts = np.array(orders, dtype=float)
        n_corr = np.array([n for n, _ in corrections], dtype=float)
        # Modulation orders: the parts' then the corrections'; a velocity adds i n Ω y.
        self._n = np.concatenate([n_parts, n_corr])
        self._double = np.where(self._n == 0, 1.0, 2.0)  # c_0 = 1, c_n = 2 e^{inΩt}
        # The phase is taken as ((i n) Ω) t (the native runtime's order): (i n) Ω is fixed.
        self._phase = 1j * self._n * self.Omega
        self._w = (1j * n_parts * self.Omega)[:, None]
        # Rows of the modulated sums, displacement then velocity terms (see `outputs`), and
        # each harmonic's state term and outputs: filled in place at every point, since a
        # Python step is mostly numpy's per-call cost.
        P = len(self._sizes)
        self._rows = np.empty((self._n.size, 2 * m))
        self._base = np.empty((P, 2 * m), dtype=complex)
        self._yv = np.empty((P, 2 * m), dtype=complex)
        self._cache = DiscretisationCache()
        parts_hold = [(q, CCk) for q, CCk in zip(poles, self._CCk, strict=True)]
        self._anchors = Anchors(parts_hold, derive=derive)
        self.reset()

    # ----------------------------------------------------------------- discretisation
    def _coefficients(self, h: float):
        """``(F, β, E, α, h0)`` of a step ``h`` (s): each harmonic's feedthrough of the
        input at the step's end, ``[Σ W β; Σ W p β + Σ W]`` (parts, 2m, m), the poles'
        coefficients (K,) of `hold.hold_coefficients` and the anchor they were derived
        from (None: exact), each harmonic as `stepper.Stepper` makes it (`hold.Anchors`);
        made once per size."""
        c = self._cache.get(h)
        if c is None:
            c = self._discretisation(*self._anchors.coefficients(h))
            self._cache.remember(h, c)
        return c

    def _discretisation(self, E, alpha, beta, F, h0):
        F[:, self.m :] += self._Wsum_stack
        return (F, beta, E, alpha, h0)

    def _transition(self, h: float):
        """``(E, Γ, new, pending)``: (K, 1) for a step ``h`` after the pending interval,
        ``x ← E x + Γ u`` with ``Γ = α(h) + E β(pending)``, as `stepper.Stepper`, the
        discretisation of ``h`` (`_coefficients`) and the pending one Γ was made with."""
        key = (self._h, h)
        c = self._cache.get(key)
        if c is None or c[-1] is not self._pending:  # Γ of this very pending step
            new = self._coefficients(h)
            _, _, E, alpha, _ = new
            gamma = alpha + (E * self._pending[1] if self._h > 0 else 0.0)
            c = (E[:, None], gamma[:, None], new, self._pending)
            self._cache.remember(key, c)
        return c

    @property
    def cached_discretisations(self) -> int:
        """Number of discretisations kept (at most `stepper.CACHE_SIZE`)."""
        return len(self._cache)

    # ---------------------------------------------------------------------- outputs
    def _update_point(self) -> None:
        """What the point's outputs need besides the forces: each harmonic's state term
        ``CC x`` (parts, 2m), its feedthrough and the modulation factors."""
        for CC, xn, out in zip(self._CC, self._xn, self._base, strict=True):
            np.matmul(CC, xn, out=out)
        self._F = self._pending[0] if self._h > 0 else self._F0
        c = (self._double * np.exp(self._phase * self.t))[:, None]
        P = len(self._sizes)
        self._cp = c[:P]
        # Rows of the modulated sums: the parts' are filled by each `outputs` call, the
        # corrections' (which do not depend on the forces) here.
        self._rows[P:] = (c[P:] * self._yvc).real

    def _set_states(self, x: np.ndarray) -> None:
        """Take ``x`` (K, m) as the stack of states; `step` updates it in place, so each
        harmonic's flattened view (what its ``CC`` multiplies) stays valid."""
        self._x = x
        self._xn = [x[sl].reshape(-1) for sl in self._slices]

    def _set_reference(self, u_ref: np.ndarray) -> None:
        # The corrections act on the constant u_ref: their products are fixed until the
        # next reset, so the outputs only modulate them.
        self.u_ref = u_ref
        m = self.m
        yc = np.array([C @ u_ref for _, C in self._corrections]).reshape(-1, m)
        vc = (1j * self._n[len(self._sizes) :] * self.Omega)[:, None] * yc
        self._yvc = np.hstack([yc, vc])  # displacement and velocity terms, (corrections, 2m)

    # ---------------------------------------------------------------------- protocol
    def reset(self, u0: np.ndarray | None = None) -> None:
        """Zero state, or each harmonic in equilibrium under the constant forces ``u0`` (N);
        time back to 0 (the contacts at their initial positions)."""
        u = np.zeros(self.m) if u0 is None else np.asarray(u0, dtype=float).copy()
        self._set_states(-u[None, :] / self._p[:, None])
        self._u = u
        self._u_prev = u.copy()
        self._h = 0.0  # no pending interval: the state is at the current time
        self._pending = None  # its discretisation (`_coefficients`)
        self._set_reference(u.copy())
        self.t = 0.0
        self._update_point()

    def set_input(self, u: np.ndarray) -> None:
        """Forces (N) at the current communication point."""
        self._u = np.array(u, dtype=float)

    def outputs(self) -> tuple[np.ndarray, np.ndarray]:
        """Rail displacements (m) and velocities (m/s) under the moving contacts."""
        m, P = self.m, len(self._sizes)
        yv = self._yv  # each harmonic's y_n and v_n, (parts, 2m)
        np.matmul(self._F, self._u, out=yv)
        yv += self._base
        y = yv[:, :m]
        rows = self._rows
        rows[:P, :m] = (self._cp * y).real
        rows[:P, m:] = (self._cp * (yv[:, m:] + self._w * y)).real
        s = rows.sum(axis=0)
        return s[:m], s[m:]

    def compliance(self) -> np.ndarray:
        """One-step compliance ∂u/∂F (m/N) at the current point, modulation included."""
        return (self._cp[:, :, None] * self._F[:, : self.m]).real.sum(axis=0)

    def step(self, h: float) -> None:
        """Advance from the current point by ``h`` (s, finite and > 0), or by a kept step
        size within `stepper.STEP_RTOL` of it. Any step is exact for forces linear over
        it: each harmonic is stepped exactly and the modulation is taken at the new point,
        so no sub-step is needed however coarse ``h`` is against the fastener-passing
        period."""
        if not (h > 0 and math.isfinite(h)):
            raise ValueError(f"step size must be finite and > 0 s, got {h!r}")
        kept = self._cache.kept_step(float(h))
        E, gamma, new, _ = self._transition(kept)
        self._x *= E
        self._x += gamma * self._u
        self._u_prev = self._u
        self._h, self._pending = kept, new
        self.t += h  # the host's time: the contacts' positions follow it exactly
        self._update_point()

    # ------------------------------------------------------------------ model file, state
    @classmethod
    def from_model(cls, model: dict, *, derive: bool = True) -> RollingStepper:
        """The stepper of a rolling model file (`model_file.read_model`, schema 2);
        ``derive`` as for `stepper.Stepper`."""
        parts = [(0, model["poles"], model["weights"])]
        parts += [(h["n"], h["poles"], h["weights"]) for h in model.get("harmonics", [])]
        Omega = 2 * np.pi * model["speed_m_per_s"] / model["fastener_spacing_m"]
        return cls(parts, Omega, model.get("corrections", []), derive=derive)

    def get_state(self) -> dict:
        """Complete state, JSON-compatible (for FMU get/set state): per harmonic its
        states, and the forces and pending interval they share."""
        cuts = np.cumsum(self._sizes)[:-1]
        common = {"u": self._u.tolist(), "u_prev": self._u_prev.tolist(), "h": self._h}
        parts = [
            {"x_re": x.real.tolist(), "x_im": x.imag.tolist(), **common}
            for x in np.split(self._x, cuts)
        ]
        h0 = self._pending[-1] if self._h > 0 else None  # `stepper.pending_anchor`
        return {"t": self.t, "u_ref": self.u_ref.tolist(), "parts": parts, "h_anchor": h0}

    def set_state(self, state: dict) -> None:
        """Restore a state from `get_state` exactly; one that does not fit this model
        raises ValueError and changes nothing."""
        try:
            parts = state["parts"]
            if len(parts) != len(self._sizes):
                raise ValueError
            xs = [
                np.asarray(s["x_re"], dtype=float) + 1j * np.asarray(s["x_im"], dtype=float)
                for s in parts
            ]
            u = np.asarray(parts[0]["u"], dtype=float)
            u_prev = np.asarray(parts[0]["u_prev"], dtype=float)
            h = float(parts[0]["h"])
            h0 = pending_anchor(state, h)
            u_ref = np.asarray(state["u_ref"], dtype=float)
            t = float(state["t"])
            same = all(
                s["u"] == parts[0]["u"] and s["u_prev"] == parts[0]["u_prev"] and s["h"] == h
                for s in parts
            )
            shapes = [x.shape for x in xs] == [(k, self.m) for k in self._sizes]
            if not (same and shapes and u.shape == u_prev.shape == u_ref.shape == (self.m,)):
                raise ValueError
        except (KeyError, TypeError, ValueError, IndexError):
            raise ValueError("state does not match this model") from None
        self._set_states(np.concatenate(xs))
        self._u, self._u_prev, self._h, self.t = u, u_prev, h, t
        made = self._cache.restored(
            h, h0, lambda: self._discretisation(*self._anchors.coefficients_from(h, h0))
        )
        self._pending = made if h > 0 else None
        self._set_reference(u_ref)
        self._update_point()
