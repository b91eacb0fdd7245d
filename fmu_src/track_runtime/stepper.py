"""Exact discrete-time stepping of a pole–residue receptance model (numpy only).

This module runs inside the CurvedTrack FMU, so it depends on nothing but numpy and the
standard library. It steps the model of the FMU's model file (`model_file`, read by
``model_file.read_model``):

    H(s) = D + Σ_k W_k/(s − p_k),   y = Re Σ_k W_k x_k + D u,   ẋ_k = p_k x_k + u(t),

a complex pole pair of the fit entering once with ``W = 2R`` and a real pole with its real
residue. Between communication points the force is
taken to vary linearly (first-order hold), for which the update is exact:

    x(t + h) = e^{ph} x(t) + α(h) u(t) + β(h) u(t + h),
    β = (e^{ph} − 1 − ph)/(p² h),   α = (e^{ph} − 1)/p − β.

Protocol (see `Stepper`): the output at a communication point uses the input set at that
point (direct feedthrough ``∂y/∂u = 2 Re Σ R_p β_p + Σ r_q β_q + D``, the one-step
compliance), so there is no half-step lag. A new step size is discretised once; the last
few sizes are kept. A size near an exactly computed one is derived from it (`hold`).
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from .hold import ANCHOR_RHO, Anchors

#: Discretisations kept (step sizes and step-size pairs): a fixed-step master needs two; a
#: host cycling through up to 16 step sizes (each size and each pair) recomputes none.
#: The native runtime keeps as many (``CT_CACHE`` in ``native/curvetrack_model.h``).
CACHE_SIZE = 32

#: A step within this relative distance of a kept step size is taken as that size: hosts
#: pass steps that differ in the last bits (fmpy's ``(n+1)Δ − nΔ``, up to ~2e-16·n
#: relative), which would otherwise be discretised afresh at every call. The model's time
#: scale then differs from the host's by at most 1e-8 over such a step, far below the fit's
#: accuracy. As ``CT_STEP_RTOL`` in the native runtime.
STEP_RTOL = 1e-8


def feedthrough_weights(CC: np.ndarray, m: int) -> np.ndarray:
    """The output rows ``CC`` (R, K·m), columns (pole k, channel j), as (R, m, K): the
    layout in which ``einsum("ijk,k->ij", ·, β)`` gives a step's feedthrough ``Σ_k W_k β_k``
    (per output row and channel) with the poles contiguous. einsum sums each entry over
    k in order whatever the layout, so the feedthrough is that of the rows as they are,
    to the last bit, in half the time."""
    R = CC.shape[0]
    return np.ascontiguousarray(CC.reshape(R, -1, m).transpose(0, 2, 1))


class DiscretisationCache(dict):
    """Discretisations by step size (float keys) and step-size pair (tuple keys), at most
    `CACHE_SIZE` of them, oldest first out: a variable-step master keeps constant memory."""

    def __init__(self) -> None:
        super().__init__()
        self._steps: list[float] = []  # the float keys in increasing order, for `kept_step`

    def remember(self, key, value) -> None:
        if len(self) >= CACHE_SIZE:
            oldest = next(iter(self))
            del self[oldest]
            if isinstance(oldest, float):
                self._steps.remove(oldest)
        self[key] = value
        if isinstance(key, float):
            bisect.insort(self._steps, key)

    def restored(self, h: float, h0: float | None, make):
        """The discretisation of a restored state's pending step ``h`` (s), as the state's
        run made it: from the anchor ``h0`` (s), or exactly (None), the last item of a
        discretisation. One of ``h`` made otherwise is replaced by ``make()`` (and every
        step-size pair with ``h`` dropped), so that the run goes on to the bit as it
        would have. Nothing for ``h`` = 0 (no pending step)."""
        c = self.get(h)
        if h > 0 and (c is None or c[-1] != h0):
            for key in [k for k in self if k == h or (isinstance(k, tuple) and h in k)]:
                del self[key]
                if key == h:
                    self._steps.remove(h)
            c = make()
            self.remember(h, c)
        return c

    def kept_step(self, h: float) -> float:
        """The kept step size nearest to ``h`` within `STEP_RTOL`, or ``h``."""
        steps = self._steps
        i = bisect.bisect_left(steps, h)
        best, dist = h, STEP_RTOL * h
        for key in steps[max(i - 1, 0) : i + 1]:  # the neighbours: the nearest is one
            if abs(key - h) <= dist:
                best, dist = key, abs(key - h)
        return best


def pending_anchor(state: dict, h: float) -> float | None:
    """The anchor (s) a state's pending step ``h`` (s) was derived from (`hold.Anchors`),
    or None (exact; also for a state saved before derived sizes existed): ValueError if it
    is neither None nor a finite number within `hold.ANCHOR_RHO` of a pending ``h`` > 0
    (from which no series could have reached ``h``)."""
    h0 = state.get("h_anchor")
    if h0 is None:
        return None
    ok = isinstance(h0, (int, float)) and not isinstance(h0, bool) and math.isfinite(h0)
    if not (ok and h0 > 0 and h > 0 and abs(h - h0) <= ANCHOR_RHO * h0):
        raise ValueError("state does not match this model")
    return float(h0)


class Stepper:
    """State and stepping of the time-domain receptance model for ``m`` force channels.

    Use: `reset` (optionally with the initial forces for a static start), then at each
    communication point set the forces and read `displacement`, `velocity` and
    `compliance`, then call `step` with the step to the next point.
    """

    def __init__(self, model: dict, *, complex_output: bool = False, derive: bool = True) -> None:
        """``model``: ``poles`` (K,), ``weights`` (K, m, m), ``D`` (m, m) as read by
        ``model_file.read_model``. ``complex_output``: return ``Σ_k W_k x_k + D u`` itself
        (complex) instead of its real part; the model of one moving-load harmonic is a
        complex transfer function (`fmu_src.track_runtime.rolling`). ``derive``: derive a
        new step size near an exactly computed one from it (`hold.Anchors`); False computes
        every size exactly."""
        p = np.asarray(model["poles"], dtype=complex).reshape(-1)
        W = np.asarray(model["weights"], dtype=complex)
        D = np.asarray(model["D"], dtype=float)
        m = D.shape[0]
        if D.shape != (m, m) or W.shape != (p.size, m, m):
            raise ValueError("model arrays have inconsistent shapes")
        if np.any(p.real >= 0):
            raise ValueError("model has poles with Re p >= 0 (unstable)")
        self.m = m
        self._part = (lambda a: a) if complex_output else np.real
        # State x[k, j]: pole k, force channel j.
        self._p = p
        # y = Re(C · x.ravel()) with C[i, (k, j)] = W_k[i, j].
        self._C = np.ascontiguousarray(np.transpose(W, (1, 0, 2)).reshape(m, -1))
        Cp = np.ascontiguousarray(np.transpose(W * p[:, None, None], (1, 0, 2)).reshape(m, -1))
        self._Csum = self._part(W.sum(axis=0))  # Re Σ_k W_k: the u term of the velocity
        self._CC = np.vstack([self._C, Cp])  # displacement and velocity in one product
        self._CCk = feedthrough_weights(self._CC, m)
        self._F0 = np.vstack([D, self._Csum])  # feedthrough before the first step
        self._D = D
        self._D0 = np.concatenate((np.zeros((m, m)), D))  # a velocity's D/h term is [0; D]/h
        self._cache = DiscretisationCache()
        self._anchors = Anchors([(p, self._CCk)], derive=derive)
        self.reset()

    # ----------------------------------------------------------------- discretisation
    def _coefficients(self, h: float):
        """The discretisation of the step ``h`` (s), kept: ``(E, α, β)`` (K, 1), the
        feedthrough ``F`` and ``Dv`` of its end point, and the anchor it was derived from
        (`hold.Anchors`; None: exact)."""
        c = self._cache.get(h)
        if c is None:
            c = self._discretisation(h, *self._anchors.coefficients(h))
            self._cache.remember(h, c)
        return c

    def _discretisation(self, h: float, E, alpha, beta, F_parts, h0):
        m = self.m
        # Feedthrough of the input at the end of the step, for y and for v.
        # [Σ W β + D; Σ W p β + Σ W + D/h], added in that order.
        F = self._part(F_parts[0]) + self._F0
        Dv = self._D0 / h  # [0; D/h]
        F[m:] += Dv[m:]
        return (E[:, None], alpha[:, None], beta[:, None], F, Dv, h0)

    @property
    def cached_discretisations(self) -> int:
        """Number of discretisations kept (at most CACHE_SIZE, whatever the master does)."""
        return len(self._cache)

    def _update_base(self) -> None:
        """Output terms that do not depend on the input at the current point:
        ``[y; v] = base + F u`` with the feedthrough ``F`` of the pending interval."""
        m = self.m
        base = self._part(self._CC @ self._x.ravel())
        if self._h > 0:
            _, _, _, F, Dv, _ = self._pending
            base[m:] -= Dv[m:] @ self._u_prev
        else:
            F = self._F0
        self._base, self._F = base, F

    # ---------------------------------------------------------------------- protocol
    def reset(self, u0: np.ndarray | None = None) -> None:
        """Zero state, or the static equilibrium under the constant forces ``u0`` (N)."""
        u = np.zeros(self.m) if u0 is None else np.asarray(u0, dtype=float).copy()
        self._x = -u[None, :] / self._p[:, None]
        self._u = u
        self._u_prev = u.copy()
        self._h = 0.0  # no pending interval: the state is at the current time
        self._pending = None  # its discretisation (`_coefficients`)
        self._update_base()

    def set_input(self, u: np.ndarray) -> None:
        """Forces (N) at the current communication point."""
        self._u = np.array(u, dtype=float)

    def outputs(self) -> tuple[np.ndarray, np.ndarray]:
        """Rail displacements (m) and velocities (m/s) at the current point for the forces
        just set. The velocity is ``Re C (p x + u) + D u̇`` with the force slope of the
        current interval (zero before the first step)."""
        yv = self._base + self._F @ self._u
        return yv[: self.m], yv[self.m :]

    def static(self) -> np.ndarray:
        """The model's static compliance ``H(0) = D − Re Σ_k W_k/p_k`` (m/N)."""
        W = self._C.reshape(self.m, -1, self.m)  # (i, k, j)
        return self._D + self._part(np.einsum("ikj,k->ij", W, -1.0 / self._p))

    def affine(self) -> tuple[np.ndarray, np.ndarray]:
        """``(base, F)`` with ``[y; v] = base + F u`` at the current point for any forces
        ``u`` (the loop of changed supports solves through it, `local`)."""
        return self._base, self._F

    def displacement(self) -> np.ndarray:
        """Rail displacements (m) at the current point (see `outputs`)."""
        return self.outputs()[0]

    def velocity(self) -> np.ndarray:
        """Rail velocities (m/s) at the current point (see `outputs`)."""
        return self.outputs()[1]

    def compliance(self) -> np.ndarray:
        """One-step compliance ``∂y/∂u`` (m/N) at the current point (D before any step)."""
        return self._F[: self.m].copy()

    def _transition(self, h: float):
        """``(E, Γ, Dv, F, new, pending)`` for a step h after the pending interval of
        ``self._h``: ``x ← E x + Γ u`` with ``Γ = E β_pending + α``; ``Dv = [0; D/h]``
        acts on ``u_prev``; ``F`` is the feedthrough of the new interval, ``new`` its
        whole discretisation (`_coefficients`), ``pending`` the one Γ was made with. A kept
        Γ is used only with that very pending discretisation (a pending size made again,
        from another anchor, gets its own)."""
        key = (self._h, h)
        c = self._cache.get(key)
        if c is None or c[-1] is not self._pending:  # Γ of this very pending step
            new = self._coefficients(h)
            E, alpha, _, F, Dv, _ = new
            gamma = alpha + (E * self._pending[2] if self._h > 0 else 0.0)
            c = (E, gamma, Dv, F, new, self._pending)
            self._cache.remember(key, c)
        return c

    def step(self, h: float) -> None:
        """Advance from the current point by ``h`` (s, > 0), or by a kept step size within
        `STEP_RTOL` of it."""
        if not (h > 0 and math.isfinite(h)):
            raise ValueError(f"step size must be finite and > 0 s, got {h!r}")
        h = self._cache.kept_step(float(h))
        E, gamma, Dv, F, new, _ = self._transition(h)
        u = self._u
        x = self._x
        x *= E
        x += gamma * u
        self._u_prev = u
        self._h, self._pending = h, new
        self._base = self._part(self._CC @ x.ravel()) - Dv @ u
        self._F = F

    # ------------------------------------------------------------------ state access
    def get_state(self) -> dict:
        """Complete internal state as JSON-compatible lists (for FMU get/set state)."""
        return {
            "x_re": self._x.real.tolist(),
            "x_im": self._x.imag.tolist(),
            "u": self._u.tolist(),
            "u_prev": self._u_prev.tolist(),
            "h": self._h,
            "h_anchor": self._pending[-1] if self._h > 0 else None,
        }

    def set_state(self, state: dict) -> None:
        """Restore a state from `get_state` exactly."""
        x = np.asarray(state["x_re"], dtype=float) + 1j * np.asarray(state["x_im"], dtype=float)
        if x.shape != self._x.shape:
            raise ValueError("state does not match this model")
        h = float(state["h"])
        h0 = pending_anchor(state, h)
        self._x = x
        self._u = np.asarray(state["u"], dtype=float)
        self._u_prev = np.asarray(state["u_prev"], dtype=float)
        self._h = h
        made = self._cache.restored(
            h, h0, lambda: self._discretisation(h, *self._anchors.coefficients_from(h, h0))
        )
        self._pending = made if h > 0 else None
        self._update_base()
