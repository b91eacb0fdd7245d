"""The first-order hold's coefficients of a step: exact, and derived near an exact one.

For a pole p (1/s) and a step h (s), with z = ph (module docstring of `stepper`):

    E = e^z,   β = h φ₂(z),   α = h φ₁(z) − β,   φ₁ = (e^z − 1)/z,   φ₂ = (e^z − 1 − z)/z².

`hold_coefficients` computes them for an array of poles. A host that changes its step at
every call (a variable-step master) would pay that at every step, so a new size h within
`ANCHOR_RHO` of an exactly computed one h0 (an *anchor*) is instead derived from h0 by
Taylor series in the relative change δ = (h − h0)/h0 (`Anchors`): one matrix-vector
product per part of the model gives E, α, β and the step's feedthrough together. The
native runtime does the same (``native/curvetrack_hold.c``, ``CT_ANCHOR_RHO``); the
coefficients of a derived size are within 1e-15 of the exact ones in both, not equal to
them to the bit. A fixed-step run never derives, so its results are those of the exact
formulas to the bit.

Numpy only: this module runs inside the CurvedTrack FMU.
"""

from __future__ import annotations

import bisect
import math

import numpy as np

#: |z| below which `_phi` sums its series. The native runtime's `phi12` uses the same
#: threshold and series, so both runtimes give the same coefficients.
_SERIES_Z = 1e-2


#: The series' coefficients 1/(n+1)! (φ₁) and 1/(n+2)! (φ₂), highest power first: eight
#: terms leave at most |z|⁸/9! < 3e-22 of either below ``_SERIES_Z`` (four terms left up
#: to 8e-11 at |z| = 1e-2; `tests/test_hold.py` checks against exact arithmetic). As
#: ``phi12`` in the native runtime.
_PHI1_SERIES = tuple(1 / math.factorial(n + 1) for n in range(7, -1, -1))
_PHI2_SERIES = tuple(1 / math.factorial(n + 2) for n in range(7, -1, -1))


def _series(w: complex) -> tuple[complex, complex]:
    """φ₁ and φ₂ by their series (Horner, `_PHI1_SERIES`, `_PHI2_SERIES`) in real
    arithmetic on the real and imaginary parts, the operations of ``phi12`` in the native
    runtime. Real operations, not complex ones: numpy's complex product may be fused
    (differ in the last bit from Python's), its real products and sums are not, so these
    sums equal numpy's on arrays to the bit (`tests/test_step_sizes.py` checks it)."""
    a, b = w.real, w.imag
    r1, i1, r2, i2 = _PHI1_SERIES[0], 0.0, _PHI2_SERIES[0], 0.0
    for c1, c2 in zip(_PHI1_SERIES[1:], _PHI2_SERIES[1:], strict=True):
        r1, i1 = r1 * a - i1 * b + c1, r1 * b + i1 * a
        r2, i2 = r2 * a - i2 * b + c2, r2 * b + i2 * a
    return complex(r1, i1), complex(r2, i2)


def _phi(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(e^z − 1)/z`` and ``(e^z − 1 − z)/z²`` without cancellation for small |z|.

    A new step size costs one call of this. The series is summed only at the poles that
    need it (at h = 2e-5 s, one of the default track's 72) and as Python numbers, cheaper
    than array operations on a few elements; the result is that of evaluating both
    branches on the whole array and choosing, to the last bit, so that the forces of a
    run do not depend on which path computed its coefficients."""
    small = (np.abs(z) < _SERIES_Z).nonzero()[0]
    if small.size:
        series = [_series(w) for w in z[small].tolist()]
        z = z.copy()
        z[small] = 1.0  # no division by a tiny z; these entries are the series'
    em1 = np.expm1(z)
    phi1 = em1 / z
    phi2 = (em1 - z) / z**2
    if small.size:
        phi1[small], phi2[small] = zip(*series, strict=True)
    return phi1, phi2


def hold_coefficients(p: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(E, α, β)`` (each like ``p``) of the first-order-hold step ``h`` (s) for poles
    ``p`` (1/s): ``x(t + h) = E x(t) + α u(t) + β u(t + h)`` (module docstring)."""
    z = p * h
    phi1, phi2 = _phi(z)
    beta = h * phi2
    return np.exp(z), h * phi1 - beta, beta


#: A new step size within this relative distance of an anchor (an exactly computed size)
#: is derived from it (`Anchors`); as ``CT_ANCHOR_RHO`` in the native runtime.
ANCHOR_RHO = 1 / 64

#: Anchors kept, the least recently used out; as ``CT_CACHE`` natively. A host cycling
#: through sizes spread by up to (1 + ANCHOR_RHO)^32 ≈ 1.6 about one size keeps them all.
ANCHORS = 32

#: Poles with |p h0| above this at an anchor are computed exactly at every derived size
#: (`hold_coefficients` on those poles only); the others by the series, where
#: |p h0 δ| ≤ DERIVE_Z · ANCHOR_RHO = 1/4.
DERIVE_Z = 16.0

#: Powers δ⁰ … δ¹³ summed. The series of e^{z0 δ} leaves (1/4)¹⁴/14! · e^{1/4} < 5e-20 of
#: E, and the factor 1/(1 + δ) of β (below) ANCHOR_RHO¹⁴ < 2e-25: both far below the
#: 2^-56 ≈ 1.4e-17 of a double's rounding (`tests/test_hold.py` checks the derived
#: coefficients against exact arithmetic).
DERIVE_TERMS = 14

_POWERS = np.arange(DERIVE_TERMS, dtype=float)


def hold_series(p: np.ndarray, h0: float, E0, alpha0, beta0, terms: int = DERIVE_TERMS):
    """Taylor coefficients in δ of ``(E, α, β)`` at the step h = h0 (1 + δ), for poles
    ``p`` (1/s), the step ``h0`` (s) and its coefficients ``E0, alpha0, beta0`` (K,)
    (`hold_coefficients`): three arrays (terms, K), row n the coefficient of δⁿ
    (dimensionless, s, s). Each pole's coefficients depend on that pole only, column by
    column, whatever the other poles.

    With z0 = p h0, e^{z0 (1+δ)} = e^{z0} Σ (z0 δ)ⁿ/n!, so E's coefficients are
    eₙ = E0 z0ⁿ/n!. (e^z − 1)/p = α + β has (α0 + β0, e₁/p, e₂/p, …). g = e^z − 1 − z has
    (z0² φ₂(z0), z0 (e^{z0} − 1), e₂, …), so G = g/(p z0) has (β0, α0 + β0, e₂/(p z0), …),
    and β = g/(p² h) = G/(1 + δ) gives bₙ = Gₙ − bₙ₋₁ = (−1)ⁿ Σ_{j≤n} (−1)ʲ Gⱼ. No term
    is a difference of nearly equal numbers, and the first ones are the anchor's own
    coefficients: a derived size inherits their rounding, no more."""
    z0 = p * h0
    e = np.empty((terms, p.size), dtype=complex)
    e[0] = E0
    e[1:] = z0 / np.arange(1.0, terms)[:, None]
    e = np.cumprod(e, axis=0)  # E0 z0ⁿ/n!
    first = alpha0 + beta0  # (e^{z0} − 1)/p
    g = e / (p * z0)
    g[0] = beta0
    g[1] = first
    sign = np.where(np.arange(terms) % 2, -1.0, 1.0)[:, None]
    b = sign * np.cumsum(sign * g, axis=0)
    a = e / p
    a[0] = first
    a -= b
    return e, a, b


class _Anchor:
    """The Taylor tables of one anchor h0 for a model of parts ``[(p_n, CCk_n)]``: poles
    (K_n,) and feedthrough weights (2m, m, K_n) (`stepper.feedthrough_weights`), from the
    exact coefficients ``exact = (E, α, β)`` of h0 (all parts' poles, stacked)."""

    def __init__(self, parts, h0: float, exact) -> None:
        self.h0 = h0
        two_m, m = parts[0][1].shape[:2]
        self._F_shape = (len(parts), two_m, m)
        self._tables, self._stiff = [], []
        iE, iA, iB, iF = [], [], [], []
        row = 0  # complex rows of the output so far
        # The series of every pole at once: each pole's column depends on that pole only,
        # so a part's table is the same as for a model of that part alone.
        e_all, a_all, b_all = hold_series(np.concatenate([p for p, _ in parts]), h0, *exact)
        first = 0  # the part's first pole, stacked
        for n, (p, CCk) in enumerate(parts):
            K = p.size
            stiff = (np.abs(p * h0) > DERIVE_Z).nonzero()[0]
            e, a, b = (c[:, first : first + K].copy() for c in (e_all, a_all, b_all))
            for c in (e, a, b):
                c[:, stiff] = 0.0  # computed exactly at each size instead
            F = (CCk.reshape(-1, K) @ np.ascontiguousarray(b.T)).T  # Σ W β per power
            X = np.concatenate((e, a, b, F), axis=1)  # (terms, rows): power, coefficient
            # Real and imaginary parts as adjacent columns: one real product gives the
            # values, read back as complex numbers. Powers as rows: the product sums over
            # them with the coefficients vectorised, 2x faster than the transposed layout.
            R = np.ascontiguousarray(X).view(float)
            self._tables.append((R, 2 * row, 2 * (row + X.shape[1])))
            if stiff.size:
                self._stiff.append(
                    (n, first + stiff, p[stiff], np.ascontiguousarray(CCk[:, :, stiff]))
                )
            for dest, start in ((iE, 0), (iA, K), (iB, 2 * K)):
                dest.extend(range(row + start, row + start + K))
            iF.extend(range(row + 3 * K, row + X.shape[1]))
            row += X.shape[1]
            first += K
        self._rows = 2 * row
        if len(parts) == 1:  # one part: its rows in order, read as views
            K = parts[0][0].size
            self._index = (slice(0, K), slice(K, 2 * K), slice(2 * K, 3 * K), slice(3 * K, row))
        else:
            self._index = tuple(np.array(i) for i in (iE, iA, iB, iF))

    def at(self, h: float):
        """``(E, α, β, F)`` at the step ``h`` (s) near h0: the coefficients (K,) of every
        part, stacked, and the parts' feedthroughs Σ_k W_k β_k (parts, 2m, m), complex.

        Each part is one product of its own table, so a part gives the same numbers to
        the bit whether the model has other parts or not (`rolling` stacks them)."""
        powers = ((h - self.h0) / self.h0) ** _POWERS  # h − h0 is exact (Sterbenz)
        y = np.empty(self._rows)
        for R, a, b in self._tables:
            np.dot(powers, R, out=y[a:b])
        y = y.view(complex)
        iE, iA, iB, iF = self._index
        E, alpha, beta, F = y[iE], y[iA], y[iB], y[iF].reshape(self._F_shape)
        for n, rows, ps, CCs in self._stiff:
            E[rows], alpha[rows], beta[rows] = hold_coefficients(ps, h)
            F[n] += np.einsum("ijk,k->ij", CCs, beta[rows])
        return E, alpha, beta, F


class Anchors:
    """The coefficients of a model's step sizes: exact, or derived from the nearest anchor
    (an exactly computed size; at most `ANCHORS` of them, the least recently used out).

    ``parts``: ``[(p_n, CCk_n)]``, poles (K_n,) and feedthrough weights (2m, m, K_n) of
    each part of the model (one for `stepper.Stepper`, one per harmonic for `rolling`).
    ``derive`` False computes every size exactly (a reference to compare with).
    A size computed exactly becomes an anchor; its tables are built when a size is first
    derived from it, so a host whose sizes are never near each other pays nothing for
    them. A derived size never becomes an anchor: every size is one series away from an
    exact one. Which anchor a size came from is part of what `coefficients` returns, so
    that a restored state can have its pending step's coefficients made again to the bit
    (`coefficients_from`).
    """

    def __init__(self, parts, *, derive: bool = True) -> None:
        self._parts = parts
        self._derive = derive
        self._p = np.concatenate([p for p, _ in parts])
        edges = np.cumsum([0, *(p.size for p, _ in parts)])
        self._slices = [slice(a, b) for a, b in zip(edges[:-1], edges[1:], strict=True)]
        two_m, m = parts[0][1].shape[:2]
        self._F_shape = (len(parts), two_m, m)
        self._steps: list[float] = []  # anchor sizes, increasing
        # Least recently used first; an anchor's exact (E, α, β) until its tables are built.
        self._anchors: dict[float, _Anchor | tuple] = {}

    def coefficients(self, h: float):
        """``(E, α, β, F, h0)`` of the step ``h`` (s): the coefficients (K,) of all parts'
        poles, stacked, each part's feedthrough Σ_k W_k β_k (parts, 2m, m), complex, and
        the anchor h0 (s) they were derived from, or None when computed exactly (when no
        anchor is within `ANCHOR_RHO` of ``h``)."""
        return self.coefficients_from(h, self._nearest(h) if self._derive else None)

    def coefficients_from(self, h: float, h0: float | None):
        """As `coefficients`, derived from the anchor ``h0`` (s; computed exactly first if
        it is not kept), or exact for ``h0`` None or equal to ``h``."""
        if h0 is None or h0 == h:
            E, alpha, beta = hold_coefficients(self._p, h)
            F = np.empty(self._F_shape, dtype=complex)
            for Fn, (_, CCk), sl in zip(F, self._parts, self._slices, strict=True):
                np.einsum("ijk,k->ij", CCk, beta[sl], out=Fn)  # Σ W β; Σ W p β
            self._add(h, self._anchors.get(h, (E, alpha, beta)))  # a built table kept
            return E, alpha, beta, F, None
        return (*self._anchor(h0).at(h), h0)

    def _nearest(self, h: float) -> float | None:
        """The anchor nearest to ``h`` within `ANCHOR_RHO`, or None (also when ``h`` is an
        anchor itself: it is then computed exactly again, to the same bits)."""
        steps = self._steps
        i = bisect.bisect_left(steps, h)
        best, dist = None, math.inf
        for h0 in steps[max(i - 1, 0) : i + 1]:  # the neighbours: the nearest is one
            d = abs(h - h0)
            if 0 < d <= ANCHOR_RHO * h0 and d < dist:
                best, dist = h0, d
        return best

    def _anchor(self, h0: float) -> _Anchor:
        """The anchor ``h0`` with its tables, now the most recently used."""
        anchor = self._anchors.get(h0)
        if anchor is None:  # not kept (a restored state's): computed exactly again
            anchor = hold_coefficients(self._p, h0)
        if not isinstance(anchor, _Anchor):
            anchor = _Anchor(self._parts, h0, anchor)
        self._add(h0, anchor)
        return anchor

    def _add(self, h: float, anchor) -> None:
        """Keep ``anchor`` (its exact coefficients or its `_Anchor`) as the anchor ``h``,
        the most recently used, in place of any other of ``h``."""
        if h in self._anchors:
            del self._anchors[h]  # put back below, last: the most recently used
        else:
            if len(self._anchors) >= ANCHORS:
                oldest = next(iter(self._anchors))
                del self._anchors[oldest]
                self._steps.remove(oldest)
            bisect.insort(self._steps, h)
        self._anchors[h] = anchor
