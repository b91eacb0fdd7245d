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
compliance includes it: ``C(t) = Re F_0 + 2 Re Σ e^{inΩt} F_n``. The ``C_n`` terms make
the response to the constant forces ``u_ref`` the model was reset under (the static wheel
loads) the table's quasi-static response exactly
(`curvetrack_core.harmonic_fit.static_corrections`); the fits then carry only the force
variations.

Numpy only, like `stepper`: it is meant to run inside an FMU.
"""

from __future__ import annotations

import numpy as np

from .stepper import Stepper


class RollingStepper:
    """The rolling-contact model for ``m`` force channels.

    ``parts``: ``(n, poles (K,), residues (K, m, m))`` for n = 0 and each kept n ≥ 1;
    ``Omega``: the fastener-passing circular frequency 2πv/L (rad/s); ``corrections``:
    ``[(n, C_n (m, m)), ...]`` for n >= 0 (module docstring). Protocol as
    `stepper.Stepper`: reset, then at each point set the forces, read the outputs, step.
    """

    def __init__(
        self,
        parts: list[tuple[int, np.ndarray, np.ndarray]],
        Omega: float,
        corrections: list | None = None,
    ) -> None:
        orders = [int(n) for n, _, _ in parts]
        if 0 not in orders or len(set(orders)) != len(orders) or min(orders) < 0:
            raise ValueError(f"parts must hold n = 0 once and distinct n >= 1, got {orders}")
        if not (np.isfinite(Omega) and Omega > 0):
            raise ValueError(f"Omega must be finite and > 0 rad/s, got {Omega!r}")
        self.Omega = float(Omega)
        self._parts = []
        for n, poles, residues in parts:
            R = np.asarray(residues, dtype=complex)
            model = {"poles": poles, "weights": R, "D": np.zeros(R.shape[1:])}
            self._parts.append((int(n), Stepper(model, complex_output=True)))
        self.m = self._parts[0][1].m
        self._corrections = [(int(n), np.asarray(C, dtype=complex)) for n, C in corrections or []]
        if any(n < 0 or C.shape != (self.m, self.m) for n, C in self._corrections):
            raise ValueError("corrections must be (n >= 0, (m, m) array) pairs")
        self._set_reference(np.zeros(self.m))
        self.t = 0.0

    def _set_reference(self, u_ref: np.ndarray) -> None:
        # The corrections act on the constant u_ref: their products are fixed until the
        # next reset, so the outputs only modulate them.
        self.u_ref = u_ref
        self._yc = [(n, C @ u_ref) for n, C in self._corrections]

    def _factors(self) -> list[complex]:
        return [
            1.0 if n == 0 else 2.0 * np.exp(1j * n * self.Omega * self.t) for n, _ in self._parts
        ]

    def reset(self, u0: np.ndarray | None = None) -> None:
        """Zero state, or each harmonic in equilibrium under the constant forces ``u0`` (N);
        time back to 0 (the contacts at their initial positions)."""
        for _, st in self._parts:
            st.reset(u0)
        self._set_reference(np.zeros(self.m) if u0 is None else np.asarray(u0, dtype=float).copy())
        self.t = 0.0

    def set_input(self, u: np.ndarray) -> None:
        """Forces (N) at the current communication point."""
        for _, st in self._parts:
            st.set_input(u)

    def outputs(self) -> tuple[np.ndarray, np.ndarray]:
        """Rail displacements (m) and velocities (m/s) under the moving contacts."""
        y = np.zeros(self.m)
        v = np.zeros(self.m)
        for (n, st), c in zip(self._parts, self._factors(), strict=True):
            yn, vn = st.outputs()
            y += (c * yn).real
            v += (c * (vn + 1j * n * self.Omega * yn)).real
        for n, yc in self._yc:
            c = 1.0 if n == 0 else 2.0 * np.exp(1j * n * self.Omega * self.t)
            y += (c * yc).real
            v += (c * (1j * n * self.Omega * yc)).real
        return y, v

    def compliance(self) -> np.ndarray:
        """One-step compliance ∂u/∂F (m/N) at the current point, modulation included."""
        C = np.zeros((self.m, self.m))
        for (_, st), c in zip(self._parts, self._factors(), strict=True):
            C += (c * st.compliance()).real
        return C

    def step(self, h: float) -> None:
        """Advance from the current point by ``h`` (s, finite and > 0; checked by the
        caller). Any step is exact for forces linear over it: each part is stepped exactly
        and the modulation is taken at the new point, so no sub-step is needed however
        coarse ``h`` is against the fastener-passing period."""
        for _, st in self._parts:
            st.step(h)
        self.t += h

    # ------------------------------------------------------------------ model file, state
    @classmethod
    def from_model(cls, model: dict) -> RollingStepper:
        """The stepper of a rolling model file (`model_file.read_model`, schema 2)."""
        parts = [(0, model["poles"], model["weights"])]
        parts += [(h["n"], h["poles"], h["weights"]) for h in model.get("harmonics", [])]
        Omega = 2 * np.pi * model["speed_m_per_s"] / model["fastener_spacing_m"]
        return cls(parts, Omega, model.get("corrections", []))

    def get_state(self) -> dict:
        """Complete state, JSON-compatible (for FMU get/set state)."""
        return {
            "t": self.t,
            "u_ref": self.u_ref.tolist(),
            "parts": [st.get_state() for _, st in self._parts],
        }

    def set_state(self, state: dict) -> None:
        """Restore a state from `get_state` exactly."""
        if len(state["parts"]) != len(self._parts):
            raise ValueError("state does not match this model")
        u_ref = np.asarray(state["u_ref"], dtype=float)
        if u_ref.shape != (self.m,):
            raise ValueError("state does not match this model")
        for (_, st), s in zip(self._parts, state["parts"], strict=True):
            st.set_state(s)
        self._set_reference(u_ref)
        self.t = float(state["t"])
