"""Causal, stable rational fit of a non-Hermitian transfer function (the moving-load
harmonics n ≠ 0).

A harmonic transfer function of rolling contacts, ``ĥ_n(ω) = A_n(ω)`` (m/N), has a complex
impulse response: ``ĥ_n(−ω) = conj(A_{−n}(ω)) ≠ conj(ĥ_n(ω))``. It is therefore fitted on
negative and positive frequencies with general complex poles (no conjugate pairing):

    ĥ(ω) = Σ_k R_k / (iω − p_k),   Re p_k < 0,   R_k complex (m × m),

whose impulse response ``h(t) = Σ_k R_k e^{p_k t}`` (t ≥ 0) is causal and stable, and which
the first-order-hold recursion of the FMU steps exactly. There is no direct term (the
receptance tends to zero at high frequency, as for the stationary fit of `rational`).

Fitting: relaxed vector fitting (Gustavsen & Semlyen 1999; Gustavsen 2006) with common
poles for all entries, unstable poles reflected into the left half plane, then residues by
linear least squares. Each entry is weighted by ``1/scale`` where ``scale`` is the point
scale of the stationary part, ``√(|A0_aa||A0_bb|)``, so the accuracy criterion is the one of
the stationary table: ``|fit − A_n| ≤ tol·scale`` at every fitted frequency. The order is
raised until it holds. Deterministic (fixed initial poles).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class HarmonicModel:
    """``ĥ(ω) = Σ_k R_k/(iω − p_k)`` (m/N): ``poles`` (K,) in 1/s, ``residues`` (K, m, m) in
    m/(N·s); ``info`` holds the fit's errors (relative to the point scale) and order."""

    poles: np.ndarray
    residues: np.ndarray
    info: dict

    def __call__(self, omega: np.ndarray) -> np.ndarray:
        """The model at circular frequencies ``omega`` (rad/s, any sign): (W, m, m)."""
        s = 1j * np.asarray(omega, dtype=float)
        return np.einsum("wk,kab->wab", 1.0 / (s[:, None] - self.poles[None, :]), self.residues)


def _initial_poles(w_min: float, w_max: float, n: int) -> np.ndarray:
    # Spread over the whole (signed) band, lightly damped, as for the stationary fit.
    im = np.linspace(w_min, w_max, n)
    return -np.maximum(np.abs(im), 0.02 * max(abs(w_min), abs(w_max))) / 100.0 + 1j * im


def _relocate(s: np.ndarray, Hw: np.ndarray, w: np.ndarray, poles: np.ndarray) -> np.ndarray:
    """One vector-fitting pole relocation; ``Hw`` (W, E) data, ``w`` (W, E) weights."""
    Phi = 1.0 / (s[:, None] - poles[None, :])  # (W, K)
    K = poles.size
    rows, rhs = [], []
    for e in range(Hw.shape[1]):
        # Unknowns: residues of the entry (K), σ's residues c (K, shared); relaxed: σ has
        # a free constant d too (K + 1 shared unknowns), fixed by the mean condition below.
        A = np.hstack(
            [
                w[:, e, None] * Phi,
                -(w[:, e] * Hw[:, e])[:, None] * np.hstack([Phi, np.ones((s.size, 1))]),
            ]
        )
        R = np.linalg.qr(A, mode="r")
        rows.append(R[K:, K:])
        rhs.append(np.zeros(R.shape[0] - K, dtype=complex))
    # Relaxation (Gustavsen 2006): Re Σ_w (Σ_k c_k Φ_k + d) = W avoids the trivial solution.
    relax = np.concatenate([Phi.sum(axis=0), [s.size]]) * np.sqrt(Hw.shape[1]) / s.size
    M = np.vstack(rows + [relax[None, :]])
    b = np.concatenate(rhs + [[np.sqrt(Hw.shape[1])]])
    cd = np.linalg.lstsq(M, b, rcond=None)[0]
    c, d = cd[:K], cd[K]
    if abs(d) < 1e-8:
        d = 1e-8
    # Zeros of σ(s) = d + Σ c_k/(s − p_k): eigenvalues of diag(p) − 1 cᵀ/d.
    new = np.linalg.eigvals(np.diag(poles) - np.outer(np.ones(K), c) / d)
    return np.where(new.real > 0, -new.real + 1j * new.imag, new)


def _residues(s: np.ndarray, Hw: np.ndarray, w: np.ndarray, poles: np.ndarray) -> np.ndarray:
    Phi = 1.0 / (s[:, None] - poles[None, :])
    return np.stack(
        [
            np.linalg.lstsq(w[:, e, None] * Phi, w[:, e] * Hw[:, e], rcond=None)[0]
            for e in range(Hw.shape[1])
        ],
        axis=1,
    )  # (K, E)


def fit_harmonic(
    omega: np.ndarray,
    H: np.ndarray,
    scale: np.ndarray,
    *,
    tol: float = 0.01,
    orders: tuple[int, ...] = (8, 12, 16, 24, 32, 48, 64, 96),
    iterations: int = 8,
    static: np.ndarray | None = None,
) -> HarmonicModel:
    """Fit ``H`` (W, m, m) at the signed circular frequencies ``omega`` (rad/s).

    ``scale`` (W, m, m): the accuracy scale of each entry (m/N); the lowest order in
    ``orders`` whose fit is within ``tol·scale`` everywhere is returned (the last one, with
    its errors in ``info``, if none is). ``static`` (m, m), if given, is the value at
    ω = 0, imposed as a heavily weighted equation (as `rational` imposes H(0)).
    """
    omega = np.asarray(omega, dtype=float)
    H = np.asarray(H, dtype=complex)
    if omega.ndim != 1 or H.shape[0] != omega.size or H.shape[1] != H.shape[2]:
        raise ValueError("H must have shape (len(omega), m, m)")
    if not (np.all(np.isfinite(omega)) and np.all(np.isfinite(H))):
        raise ValueError("omega and H must be finite")
    m = H.shape[1]
    scale = np.asarray(scale, dtype=float).reshape(omega.size, m, m)
    if static is not None:
        # ω = 0 as one more data point, weighted as 100 points (the table's constraint).
        at = np.searchsorted(omega, 0.0)
        omega = np.insert(omega, at, 0.0)
        H = np.insert(H, at, np.asarray(static, dtype=complex)[None], axis=0)
        scale = np.insert(scale, at, scale[max(at - 1, 0)][None] / 100.0, axis=0)
    s = 1j * omega
    Hw = H.reshape(omega.size, m * m)
    w = 1.0 / scale.reshape(omega.size, m * m)
    best = None
    usable = [k for k in orders if 2 * k + 1 <= omega.size] or [min(orders)]
    for order in usable:
        poles = _initial_poles(omega.min(), omega.max(), order)
        for _ in range(iterations):
            poles = _relocate(s, Hw, w, poles)
        R = _residues(s, Hw, w, poles)
        model = HarmonicModel(poles, R.reshape(order, m, m), {})
        err = np.abs(model(omega) - H) / scale
        if static is not None:
            err[at] /= 100.0  # judged on the point scale like every other point
        info = {"order": order, "max_error": float(err.max()), "tol": tol}
        best = HarmonicModel(poles, R.reshape(order, m, m), info)
        if info["max_error"] <= tol:
            break
    return best


def static_value(model: HarmonicModel) -> np.ndarray:
    """The model at ω = 0, ``−Σ_k R_k / p_k`` (m, m), m/N."""
    return -np.sum(model.residues / model.poles[:, None, None], axis=0)


def static_corrections(table, fits: list, quasi_static=None) -> list:
    """``[(n, C_n), ...]`` for every order n >= 0 of ``table`` (and of ``quasi_static``):
    the quasi-static harmonic (the table's lowest frequency; the real part for n = 0)
    minus the static value of the fit of n (zero for a harmonic the fits do not keep),
    (m, m) complex, m/N. ``quasi_static``, a `moving.MovingHarmonics` at the table's lowest
    frequency with more orders than the table, supplies the orders beyond it: one
    frequency is cheap, and the quasi-static influence line, kinked over the fasteners,
    has harmonics that decay only as 1/n².

    A rolling model adds ``Re Σ_n c_n(t) C_n u_ref`` (``c_0 = 1``, ``c_n = 2 e^{inΩt}``)
    for the constant forces ``u_ref`` it starts in equilibrium under: its response to
    them is then the table's quasi-static response exactly, every computed harmonic
    included, while the fits carry only the force variations. The static wheel load is
    thousands of times the force variations it causes, so a fit error of 1 % of the point
    scale on it would swamp the small lines at the higher multiples of v/L.
    """
    fitted = dict(fits)
    exact_of = {int(n): table.harmonic(int(n))[0] for n in table.n[table.n >= 0]}
    if quasi_static is not None:
        if not np.isclose(quasi_static.freqs[0], table.freqs[0]):
            raise ValueError("quasi_static must be at the table's lowest frequency")
        for k, n in enumerate(quasi_static.n):
            if n >= 0 and int(n) not in exact_of:
                exact_of[int(n)] = quasi_static.A[0, k]
    out = []
    for n in sorted(exact_of):
        exact = exact_of[n]
        if n == 0:
            exact = exact.real
        C = exact - (static_value(fitted[int(n)]) if int(n) in fitted else 0.0)
        out.append((int(n), np.asarray(C, dtype=complex)))
    return out


def fit_moving_table(table, *, tol: float = 0.01, threshold: float | None = None) -> list:
    """``[(n, HarmonicModel), ...]`` for n = 0 and every harmonic the table keeps
    (`table.MovingTable.kept_harmonics`), each fitted on ±ω within ``tol`` of the point
    scale. n = 0 is fitted the same way (its data are Hermitian, so its poles come in
    conjugate pairs up to rounding and a model stepping it takes the real part)."""
    kept = table.kept_harmonics() if threshold is None else table.kept_harmonics(threshold)
    out = []
    for n in [0, *kept]:
        omega, H, scale = table.signed(n)
        static = table.harmonic(n)[0]
        if n == 0:
            static = static.real  # the constant-loss-factor Im part is not static
        # The table's lowest frequency stands for ω = 0 (it must be quasi-static: a few Hz).
        out.append((n, fit_harmonic(omega, H, scale, tol=tol, static=static)))
    return out


def fit_moving_table_checked(table, *, tol: float = 0.01, rounds: int = 3):
    """`fit_moving_table`, checked between the table's samples: each fit is compared with
    `moving.moving_transfer_harmonics` at the geometric midpoints of neighbouring table
    frequencies; the midpoints where a fit misses ``tol`` of the point scale join the table
    and everything is refitted, up to ``rounds`` times. Returns ``(table, fits, info)``
    with ``info`` holding the rounds made, the midpoint frequencies added and the largest
    midpoint error of the last check.

    A moving table has a few samples per octave (each costs a κ integral), and vector
    fitting can place a lightly damped pole between two samples, where it meets every
    sample and is wrong by orders of magnitude in between; in a co-simulation that shows
    as a wheel–rail loop that grows. Checking at the midpoints catches such poles at the
    cost of the midpoint evaluations."""
    from .moving import moving_transfer_harmonics
    from .table import MovingTable

    added: list[float] = []
    worst = np.inf
    # Exact harmonics at midpoints already evaluated. A refit adds samples only where the
    # check failed, so most midpoints of the next round are the same numbers (the same
    # neighbours give the same float) and are not integrated again.
    known: dict[float, np.ndarray] = {}
    orders = table.n
    for done in range(rounds + 1):
        fits = fit_moving_table(table, tol=tol)
        f = table.freqs
        mid = np.sqrt(f[1:] * f[:-1])[f[:-1] > 0]
        new = np.array([x for x in mid if float(x) not in known])
        if new.size:
            res = moving_transfer_harmonics(
                table.track,
                new,
                speed=table.speed,
                contacts=table.contacts,
                n_harmonics=int(table.n.max()),
            )
            known.update(zip(new.tolist(), res.A, strict=True))
            orders = res.n
        check = MovingTable(
            freqs=mid, n=orders, A=np.stack([known[float(x)] for x in mid]),
            track=table.track, contacts=table.contacts, speed=table.speed,
        )  # fmt: skip
        scale = check.point_scale()
        err = np.zeros(mid.size)
        w = 2 * np.pi * mid
        for n, model in fits:
            e_pos = np.abs(model(w) - check.harmonic(n)) / scale
            e_neg = np.abs(model(-w) - np.conj(check.harmonic(-n))) / scale
            err = np.maximum(err, np.maximum(e_pos, e_neg).max(axis=(1, 2)))
        worst = float(err.max())
        bad = err > tol
        if not np.any(bad) or done == rounds:
            break
        added += mid[bad].tolist()
        order = np.argsort(np.concatenate([table.freqs, mid[bad]]))
        table = MovingTable(
            freqs=np.concatenate([table.freqs, mid[bad]])[order],
            n=table.n,
            A=np.concatenate([table.A, check.A[bad]])[order],
            track=table.track,
            contacts=table.contacts,
            speed=table.speed,
        )
    info = {"rounds": done, "added_Hz": added, "midpoint_max_error": worst}
    return table, fits, info
