"""Causal, stable, reciprocal and passive rational model of a receptance table.

The model (m/N, Laplace variable ``s = iω``) is

    H(s) = D + Σ_p [ R_p/(s − p) + R̄_p/(s − p̄) ] + Σ_q r_q/(s − q),

with common poles for all channels: complex poles ``p`` (``Im p > 0``; their conjugates are
implied) and real poles ``q``, all with ``Re < 0`` (stability). Residues are symmetric
matrices (reciprocity); coefficients are real in the conjugate-pair form, so the impulse
response is real (causality). ``D`` is a documented constant compliance: the part of the
receptance that the poles inside the table's range do not carry, acting instantaneously.
It is symmetric but need not be definite (the mobility ``iωD`` is lossless either way).

Fitting (`fit_table`):

1. Data: the table above ``f_fit_min`` (constant-loss-factor damping is non-causal, so the
   lowest frequencies are not fitted) and the static compliance ``H(0)``, which is imposed
   as a heavily weighted equation. Each entry is weighted by ``1/√(|H_ii||H_jj|)``, so
   point and cross terms are fitted to the same relative accuracy as the acceptance
   criterion.
2. Poles: relaxed vector fitting (Gustavsen & Semlyen 1999; Gustavsen 2006) with common
   poles, unstable poles reflected into the left half plane.
3. Residues: linear least squares with the poles fixed.
4. Passivity is *enforced*, not only checked: the Hermitian part of the mobility
   ``G(ω) = Re(iω H(iω))`` must be positive semidefinite for all ω. Violations are found on
   a dense grid from 0 to 10× the table's top frequency (each local minimum of the
   smallest eigenvalue refined between grid points) and at ω → ∞, and the residues are
   perturbed by the least-squares-smallest change (in the weighted data norm) that lifts
   every negative eigenvalue to a small positive margin (residue perturbation, Gustavsen &
   Semlyen 2001), keeping ``H(0)`` fixed; repeated until no violation remains.
5. The order (number of complex pole pairs) is raised until the accuracy criterion holds:
   point terms within ``tol`` of ``|H|`` and cross/transfer terms within ``tol`` of
   ``√(|H_ii||H_jj|)`` at every fitted table frequency.

The procedure is deterministic (fixed initial poles, no random numbers).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lstsq, solve_triangular

MODEL_SCHEMA = "curvetrack-rational/1"

#: Lowest fitted frequency (Hz). Below it the hysteretic (constant-phase) rail damping is
#: not representable causally; the static compliance is imposed instead.
DEFAULT_F_FIT_MIN = 20.0
#: Accuracy criterion (relative, see module docstring).
DEFAULT_TOL = 0.01
#: First order tried (complex pole pairs) and the step of the order search. The Table 3
#: track at two contacts needs 70 pairs (60 give 1.4 %); each order below the one that
#: meets the criterion costs a whole failed fit, while 10 pairs more than needed cost
#: nothing measurable in a step.
DEFAULT_START_PAIRS = 70
#: First order tried when the fit starts below `DEFAULT_F_FIT_MIN` (a soft second layer,
#: `table.lowest_frequency`). The floating-slab preset meets the criterion at 40 pairs
#: (0.95 %; 30 give 2.0 %), while at 70 and 80 the passivity enforcement diverges, so a
#: search from `DEFAULT_START_PAIRS` would fail.
LOW_START_PAIRS = 40
ORDER_STEP = 10
#: Vector-fitting pole relocations per order: the accuracy no longer improves after 3–5
#: (measured on the default table: 0.84 % after 3, 0.74 % after 5, 0.82 % after 10).
DEFAULT_ITERATIONS = 5
#: About this many table frequencies are used to relocate the poles (every k-th, plus
#: every resonance peak of a point term); residues, passivity and the accuracy check use
#: all of them. The table is sampled at 1000 points per decade for the check between
#: resonances, far more than locating ~70 pole pairs needs.
RELOCATION_POINTS = 500


@dataclass(frozen=True)
class RationalModel:
    """Pole–residue model; see the module docstring. Arrays:

    poles (P,) complex with Im > 0; residues (P, m, m) complex symmetric;
    real_poles (Q,) float < 0; real_residues (Q, m, m) float symmetric; D (m, m) float.
    """

    poles: np.ndarray
    residues: np.ndarray
    real_poles: np.ndarray
    real_residues: np.ndarray
    D: np.ndarray
    channels: tuple[str, ...]
    info: dict

    @property
    def order(self) -> int:
        """Number of poles (each complex pair counts two)."""
        return 2 * self.poles.size + self.real_poles.size

    def __call__(self, s: np.ndarray) -> np.ndarray:
        """``H(s)`` (m/N) at Laplace values ``s`` (array), shape (S, m, m)."""
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        out = np.broadcast_to(self.D, (s.size,) + self.D.shape).astype(complex)
        a = 1.0 / (s[:, None] - self.poles[None, :])
        b = 1.0 / (s[:, None] - np.conj(self.poles)[None, :])
        out = out + np.einsum("sp,pij->sij", a, self.residues)
        out = out + np.einsum("sp,pij->sij", b, np.conj(self.residues))
        if self.real_poles.size:
            c = 1.0 / (s[:, None] - self.real_poles[None, :])
            out = out + np.einsum("sp,pij->sij", c, self.real_residues)
        return out

    def frequency_response(self, freqs: np.ndarray) -> np.ndarray:
        """``H(i 2π f)`` (m/N), shape (F, m, m)."""
        return self(2j * np.pi * np.asarray(freqs, dtype=float))

    def static(self) -> np.ndarray:
        """``H(0)`` (m/N)."""
        return self(np.zeros(1))[0].real

    def to_dict(self, extra: dict | None = None) -> dict:
        """JSON-compatible description (the format stored in tables and FMU resources).

        ``extra`` entries (e.g. the build parameters of an FMU) are added before the
        checksum ``sha256`` (SHA-256 of the canonical JSON of everything else) is taken.
        """

        def cplx(a):
            return np.stack([np.real(a), np.imag(a)], axis=-1).tolist()

        body = {
            "schema": MODEL_SCHEMA,
            "units": {"H": "m/N", "poles": "1/s"},
            "form": "H(s) = D + sum_p [R_p/(s-p) + conj(R_p)/(s-conj(p))] + sum_q r_q/(s-q)",
            "channels": list(self.channels),
            "poles": cplx(self.poles),
            "residues": cplx(self.residues),
            "real_poles": self.real_poles.tolist(),
            "real_residues": self.real_residues.tolist(),
            "D": self.D.tolist(),
            "info": self.info,
        }
        body.update(extra or {})
        body["sha256"] = _digest(body)
        return body

    @classmethod
    def from_dict(cls, data: dict) -> RationalModel:
        """Inverse of `to_dict`; a wrong schema or checksum raises ValueError."""
        if data.get("schema") != MODEL_SCHEMA:
            raise ValueError(f"model schema {data.get('schema')!r}, expected {MODEL_SCHEMA!r}")
        body = {k: v for k, v in data.items() if k != "sha256"}
        if _digest(body) != data.get("sha256"):
            raise ValueError("model checksum mismatch (file corrupted or edited)")

        def cplx(a):
            a = np.asarray(a, dtype=float)
            return a[..., 0] + 1j * a[..., 1]

        m = len(data["channels"])
        return cls(
            poles=cplx(data["poles"]).reshape(-1),
            residues=cplx(data["residues"]).reshape(-1, m, m),
            real_poles=np.asarray(data["real_poles"], dtype=float).reshape(-1),
            real_residues=np.asarray(data["real_residues"], dtype=float).reshape(-1, m, m),
            D=np.asarray(data["D"], dtype=float).reshape(m, m),
            channels=tuple(data["channels"]),
            info=data.get("info", {}),
        )


def _digest(body: dict) -> str:
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


# --------------------------------------------------------------------------- basis


def _basis(s: np.ndarray, poles: np.ndarray, real_poles: np.ndarray) -> np.ndarray:
    """Real-coefficient basis at ``s``: per complex pole the pair
    ``1/(s−p) + 1/(s−p̄)`` and ``i/(s−p) − i/(s−p̄)``, per real pole ``1/(s−q)``, then 1."""
    a = 1.0 / (s[:, None] - poles[None, :])
    b = 1.0 / (s[:, None] - np.conj(poles)[None, :])
    cols = [a + b, 1j * (a - b)]
    pair = np.stack(cols, axis=-1).reshape(s.size, -1)
    parts = [pair]
    if real_poles.size:
        parts.append(1.0 / (s[:, None] - real_poles[None, :]))
    parts.append(np.ones((s.size, 1)))
    return np.concatenate(parts, axis=1)


def _unpack(coef: np.ndarray, n_c: int, n_r: int):
    """Coefficient vector(s) (..., 2n_c + n_r + 1) → complex residues, real residues, d."""
    pair = coef[..., : 2 * n_c]
    res = pair[..., 0::2] + 1j * pair[..., 1::2]
    real = coef[..., 2 * n_c : 2 * n_c + n_r]
    return res, real, coef[..., -1]


def _stack(A: np.ndarray) -> np.ndarray:
    return np.concatenate([A.real, A.imag], axis=0)


def _split_poles(z: np.ndarray, tol: float = 1e-9):
    z = np.where(z.real > 0, -np.conj(z), z)  # reflect unstable poles
    is_real = np.abs(z.imag) <= tol * np.abs(z)
    complex_ = z[(~is_real) & (z.imag > 0)]
    return np.sort_complex(complex_), np.sort(z[is_real].real)


def _relocate(s, Hw, w, poles, real_poles):
    """One relaxed vector-fitting iteration; returns the new (complex, real) poles."""
    Phi = _basis(s, poles, real_poles)  # (K, nb)
    nb = Phi.shape[1]
    rows = []
    for e in range(Hw.shape[1]):
        A = np.concatenate([w[:, e, None] * Phi, -Hw[:, e, None] * Phi], axis=1)
        R = np.linalg.qr(_stack(A), mode="r")
        rows.append(R[nb : 2 * nb, nb:])
    # Relaxation: Re Σ_k σ(s_k) = K, weighted like one data row block.
    scale = np.linalg.norm(np.concatenate(rows)) / (s.size * np.sqrt(Hw.shape[1]))
    norm_row = scale * np.real(Phi).sum(axis=0)
    A = np.vstack(rows + [norm_row[None, :]])
    b = np.zeros(A.shape[0])
    b[-1] = scale * s.size
    x = np.linalg.lstsq(A, b, rcond=None)[0]
    c, d = x[:-1], x[-1]
    if abs(d) < 1e-8 * max(1.0, np.abs(c).max()):
        d = 1e-8 * max(1.0, np.abs(c).max()) * (1 if d >= 0 else -1)
    # State-space realisation of the basis without the constant, then zeros of σ(s).
    n_c, n_r = poles.size, real_poles.size
    n = 2 * n_c + n_r
    Lam = np.zeros((n, n))
    B = np.zeros(n)
    for k, p in enumerate(poles):
        i = 2 * k
        Lam[i : i + 2, i : i + 2] = [[p.real, p.imag], [-p.imag, p.real]]
        B[i] = 2.0
    for k, q in enumerate(real_poles):
        i = 2 * n_c + k
        Lam[i, i] = q
        B[i] = 1.0
    zeros = np.linalg.eigvals(Lam - np.outer(B, c[:n]) / d)
    return _split_poles(zeros)


def relocation_subset(H: np.ndarray, n: int = RELOCATION_POINTS) -> np.ndarray:
    """Indices of the frequencies the poles are relocated on: every k-th of the (W, m, m)
    data ``H`` so that about ``n`` remain, the first and last, and every local maximum of a
    point term's magnitude (a resonance must not fall between the kept samples)."""
    W = H.shape[0]
    keep = np.zeros(W, dtype=bool)
    keep[:: max(1, W // n)] = True
    keep[[0, -1]] = True
    mag = np.abs(np.einsum("kii->ki", H))
    peak = (mag[1:-1] > mag[:-2]) & (mag[1:-1] >= mag[2:])
    keep[1:-1] |= peak.any(axis=1)
    return np.flatnonzero(keep)


def _initial_poles(w_min: float, w_max: float, n_pairs: int) -> np.ndarray:
    # Linearly spaced starting poles: the resonances of a supported rail crowd at high
    # frequency (pinned-pinned orders), where log spacing starves the fit of poles.
    im = np.linspace(w_min, w_max, n_pairs)
    return -im / 100.0 + 1j * im


def _entries(m: int) -> list[tuple[int, int]]:
    return [(i, j) for i in range(m) for j in range(i, m)]


def _weights(H: np.ndarray) -> np.ndarray:
    d = np.abs(np.einsum("kii->ki", H))
    m = H.shape[1]
    return np.stack([1.0 / np.sqrt(d[:, i] * d[:, j]) for i, j in _entries(m)], axis=1)


def _solve_residues(s, Hw, w, poles, real_poles, static, static_weight):
    """Least-squares coefficients per entry (E, nb) with H(0) imposed by heavy weighting.

    The constant (direct term D) is held at zero: the rail-head receptance tends to zero
    at high frequency (as ω^{-3/2} for a beam), so any constant is a fitting artefact, and
    a negative one would make the one-step compliance negative for small steps."""
    Phi = _basis(s, poles, real_poles)[:, :-1]
    Phi0 = _basis(np.zeros(1), poles, real_poles).real[:, :-1]
    coefs, factors = [], []
    for e in range(Hw.shape[1]):
        A = np.vstack([_stack(w[:, e, None] * Phi), static_weight[e] * Phi0])
        b = np.concatenate([_stack(Hw[:, e]), [static_weight[e] * static[e]]])
        # QR rather than an SVD-based lstsq (3× faster here, and the basis is well
        # conditioned once the poles are distinct); R is the weighted data norm that
        # the passivity enforcement keeps the perturbation small in.
        Q, R = np.linalg.qr(A)
        coefs.append(solve_triangular(R, Q.T @ b))
        factors.append(R)
    return np.pad(np.array(coefs), ((0, 0), (0, 1))), factors  # D = 0


def _assemble(coefs, poles, real_poles, m, channels, info) -> RationalModel:
    res, real, d = _unpack(coefs, poles.size, real_poles.size)
    R = np.zeros((poles.size, m, m), dtype=complex)
    Rr = np.zeros((real_poles.size, m, m))
    D = np.zeros((m, m))
    for e, (i, j) in enumerate(_entries(m)):
        R[:, i, j] = R[:, j, i] = res[e]
        Rr[:, i, j] = Rr[:, j, i] = real[e]
        D[i, j] = D[j, i] = d[e]
    return RationalModel(poles, R, real_poles, Rr, D, tuple(channels), info)


def passivity_grid(f_max: float, n: int = 6000) -> np.ndarray:
    """Circular frequencies (rad/s) where passivity is checked: 0 (as 1e-3 Hz) to 10 f_max."""
    return 2 * np.pi * np.concatenate([np.geomspace(1e-3, 10 * f_max, n)])


def mobility_hermitian_eigs(model: RationalModel, omega: np.ndarray) -> np.ndarray:
    """Eigenvalues of ``Re(iω H(iω))`` (m/(N·s)), shape (W, m), ascending; a last row for
    ω → ∞ (``Σ 2 Re R_p + Σ r_q``) is appended."""
    G = np.real(1j * omega[:, None, None] * model(1j * omega))
    G_inf = 2 * np.real(model.residues).sum(axis=0) + model.real_residues.sum(axis=0)
    G = np.concatenate([G, G_inf[None]], axis=0)
    return np.linalg.eigvalsh(0.5 * (G + np.swapaxes(G, 1, 2)))


def _smallest_eig(model: RationalModel, omega: np.ndarray) -> np.ndarray:
    """Smallest eigenvalue of ``Re(iω H(iω))`` at each ``omega`` (rad/s), finite ω only."""
    G = np.real(1j * omega[:, None, None] * model(1j * omega))
    return np.linalg.eigvalsh(0.5 * (G + np.swapaxes(G, 1, 2)))[:, 0]


def _minima_between_grid_points(model: RationalModel, omega: np.ndarray, lmin: np.ndarray):
    """Refine every interior local minimum of the smallest eigenvalue on the grid ``omega``
    by golden-section search between its neighbours (all brackets at once); returns the
    refined circular frequencies and eigenvalues. A sharp dip between two grid points (a
    lightly damped fitted pole above the table) is found this way and not missed."""
    i = np.flatnonzero((lmin[1:-1] <= lmin[:-2]) & (lmin[1:-1] <= lmin[2:])) + 1
    a, b = omega[i - 1].copy(), omega[i + 1].copy()
    g = 0.5 * (np.sqrt(5.0) - 1.0)
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = _smallest_eig(model, c), _smallest_eig(model, d)
    # 40 reductions by 0.618 shrink a bracket by 4e-9 of its width: far below any
    # physical damping bandwidth.
    for _ in range(40):
        left = fc < fd
        b = np.where(left, d, b)
        a = np.where(left, a, c)
        d_new = np.where(left, c, a + g * (b - a))
        c_new = np.where(left, b - g * (b - a), d)
        fd_new = np.where(left, fc, np.nan)
        fc_new = np.where(left, np.nan, fd)
        todo_c, todo_d = np.isnan(fc_new), np.isnan(fd_new)
        if todo_c.any():
            fc_new[todo_c] = _smallest_eig(model, c_new[todo_c])
        if todo_d.any():
            fd_new[todo_d] = _smallest_eig(model, d_new[todo_d])
        c, d, fc, fd = c_new, d_new, fc_new, fd_new
    x = np.where(fc < fd, c, d)
    return x, np.minimum(fc, fd)


def _enforce_passivity(
    coefs, Rfac, poles, real_poles, m, f_max, static_weight, max_iter: int = 200
):
    """Residue perturbation until ``Re(iω H)`` is PSD on the grid, between its points (each
    local minimum refined, `_minima_between_grid_points`) and at infinity; the change is
    the smallest in the weighted data norm whose triangular factors per entry are ``Rfac``
    (from `_solve_residues`). Returns at the first passive round, so a fit that is passive
    from the start is not touched; ``max_iter`` rounds bound the work of a fit that cannot
    be made passive (the caller then tries the next order)."""
    entries = _entries(m)
    omega = passivity_grid(f_max)
    # The direct term stays zero (`_solve_residues`): perturb the residues only.
    Phi0 = _basis(np.zeros(1), poles, real_poles).real[:, :-1]
    nb = Phi0.shape[1]
    n_c, n_r = poles.size, real_poles.size
    g_inf = np.zeros(nb)
    g_inf[0 : 2 * n_c : 2] = 2.0  # 2 Re R_p
    g_inf[2 * n_c : 2 * n_c + n_r] = 1.0
    for _ in range(max_iter):
        model = _assemble(coefs, poles, real_poles, m, [str(i) for i in range(m)], {})
        G = np.real(1j * omega[:, None, None] * model(1j * omega))
        G_inf = 2 * np.real(model.residues).sum(axis=0) + model.real_residues.sum(axis=0)
        G = np.concatenate([G, G_inf[None]])
        if not np.all(np.isfinite(G)):
            return coefs, False  # diverged, as below
        lam, vec = np.linalg.eigh(0.5 * (G + np.swapaxes(G, 1, 2)))
        scale = np.abs(lam).max()
        bad = lam[:, 0] < 0
        if not np.any(bad):
            x, lx = _minima_between_grid_points(model, omega, lam[:-1, 0])
            if np.all(lx >= 0):
                return coefs, True
            # Violations between grid points join the grid for the next rounds.
            omega = np.union1d(omega, x[lx < 0])
            continue
        # Violation points: local minima of the smallest eigenvalue where it is negative.
        lmin = lam[:, 0]
        idx = [
            i
            for i in np.flatnonzero(bad)
            if (i == 0 or lmin[i] <= lmin[i - 1]) and (i == lmin.size - 1 or lmin[i] <= lmin[i + 1])
        ]
        rows, rhs = [], []
        for i in idx:
            g_row = (
                g_inf
                if i == omega.size
                else np.real(
                    1j * omega[i] * _basis(np.array([1j * omega[i]]), poles, real_poles)[0, :-1]
                )
            )
            for k in range(m):
                if lam[i, k] >= 0:
                    break
                u = vec[i, :, k]
                row = np.zeros(len(entries) * nb)
                for e, (a, b) in enumerate(entries):
                    f = u[a] * u[b] * (1.0 if a == b else 2.0)
                    row[e * nb : (e + 1) * nb] = f * g_row
                rows.append(row)
                rhs.append(-lam[i, k] + 1e-4 * scale)
        B = np.array(rows)
        bvec = np.array(rhs)
        # Static compliance must not move: ΔH_e(0) = 0.
        S = np.zeros((len(entries), len(entries) * nb))
        for e in range(len(entries)):
            S[e, e * nb : (e + 1) * nb] = Phi0[0] * static_weight[e]
        blk = np.zeros((len(entries) * nb, len(entries) * nb))
        for e in range(len(entries)):
            blk[e * nb : (e + 1) * nb, e * nb : (e + 1) * nb] = Rfac[e]
        mu = 1e3 * np.linalg.norm(blk) / max(np.linalg.norm(B), 1e-300)
        with np.errstate(over="ignore", invalid="ignore"):
            A = np.vstack([blk, mu * B, S])
            b = np.concatenate([np.zeros(blk.shape[0]), mu * bvec, np.zeros(len(entries))])
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
            # The perturbations diverged (poles that small residue changes cannot make
            # passive): this order fails with its last finite residues, and the caller
            # tries the next order.
            return coefs, False
        dx = lstsq(A, b, lapack_driver="gelsy", check_finite=False)[0]
        coefs = coefs + np.pad(dx.reshape(len(entries), nb), ((0, 0), (0, 1)))
    return coefs, False


def fit_errors(model: RationalModel, freqs: np.ndarray, H: np.ndarray) -> dict:
    """Worst relative errors: point terms against |H_ii|, cross/transfer terms against
    √(|H_ii||H_jj|); also the frequency where each occurs."""
    Hf = model.frequency_response(freqs)
    d = np.abs(np.einsum("kii->ki", H))
    scale = np.sqrt(d[:, :, None] * d[:, None, :])
    err = np.abs(Hf - H) / scale
    m = H.shape[1]
    diag = np.eye(m, dtype=bool)
    e_pt = err[:, diag]
    e_x = err[:, ~diag] if m > 1 else np.zeros((freqs.size, 1))
    return {
        "point_max": float(e_pt.max()),
        "point_max_at_Hz": float(freqs[np.argmax(e_pt.max(axis=1))]),
        "cross_max": float(e_x.max()),
        "cross_max_at_Hz": float(freqs[np.argmax(e_x.max(axis=1))]),
    }


def fit_rational(
    freqs: np.ndarray,
    H: np.ndarray,
    static: np.ndarray,
    *,
    channels: list[str] | tuple[str, ...],
    f_fit_min: float = DEFAULT_F_FIT_MIN,
    tol: float = DEFAULT_TOL,
    n_pairs: int | None = None,
    start_pairs: int = DEFAULT_START_PAIRS,
    max_pairs: int = 120,
    iterations: int = DEFAULT_ITERATIONS,
    relocation_points: int | None = RELOCATION_POINTS,
) -> RationalModel:
    """Fit a passive rational model to ``H`` (F, m, m) at ``freqs`` (Hz) with ``H(0) =
    static``. With ``n_pairs`` given the order is fixed; otherwise it starts at
    ``start_pairs`` complex pole pairs and grows by `ORDER_STEP` until `fit_errors` meets
    ``tol`` (ValueError if ``max_pairs`` is not enough). The poles are relocated on about
    ``relocation_points`` of the frequencies (`relocation_subset`; None: all of them), the
    residues and the accuracy check on all."""
    freqs = np.asarray(freqs, dtype=float)
    sel = freqs >= f_fit_min
    if sel.sum() < 10:
        raise ValueError(f"fewer than 10 table frequencies above f_fit_min = {f_fit_min} Hz")
    f, Hs = freqs[sel], H[sel]
    m = H.shape[1]
    s = 2j * np.pi * f
    entries = _entries(m)
    w = _weights(Hs)
    Hw = np.stack([w[:, e] * Hs[:, i, j] for e, (i, j) in enumerate(entries)], axis=1)
    st = np.array([static[i, j] for i, j in entries])
    d0 = np.abs(np.diag(static))
    static_weight = np.array([1e3 / np.sqrt(d0[i] * d0[j]) for i, j in entries])
    orders = (
        [n_pairs] if n_pairs is not None else list(range(start_pairs, max_pairs + 1, ORDER_STEP))
    )
    sub = (
        np.arange(f.size) if relocation_points is None else relocation_subset(Hs, relocation_points)
    )
    best = None
    for n in orders:
        poles = _initial_poles(2 * np.pi * f[0], 2 * np.pi * f[-1], n)
        real_poles = np.zeros(0)
        for _ in range(iterations):
            poles, real_poles = _relocate(s[sub], Hw[sub], w[sub], poles, real_poles)
        coefs, Rfac = _solve_residues(s, Hw, w, poles, real_poles, st, static_weight)
        coefs, passive = _enforce_passivity(coefs, Rfac, poles, real_poles, m, f[-1], static_weight)
        info = {
            "f_fit_min_Hz": float(f_fit_min),
            "f_max_Hz": float(f[-1]),
            "initial_pairs": int(n),
            "complex_pairs": int(poles.size),
            "real_poles": int(real_poles.size),
            "passive": bool(passive),
            "tol": tol,
        }
        model = _assemble(coefs, poles, real_poles, m, channels, info)
        errs = fit_errors(model, f, Hs)
        info.update(errs)
        info["order"] = model.order
        info["static_error"] = float(
            np.max(np.abs(model.static() - static)) / np.max(np.abs(np.diag(static)))
        )
        best = model
        if passive and errs["point_max"] <= tol and errs["cross_max"] <= tol:
            return model
    if n_pairs is not None:
        return best
    raise ValueError(
        f"no passive rational model within tol = {tol} up to {max_pairs} pole pairs "
        f"(last: point {best.info['point_max']:.3g}, cross {best.info['cross_max']:.3g})"
    )


def fit_table(table, **kwargs) -> RationalModel:
    """Fit `fit_rational` to a `table.ReceptanceTable` (keyword arguments passed on).

    ``f_fit_min`` defaults to the table's track's `table.lowest_frequency` (20 Hz unless a
    second layer resonates lower: a floating slab's 12 Hz resonance must be fitted); the
    order search then starts at `LOW_START_PAIRS`."""
    from .table import lowest_frequency

    kwargs.setdefault("f_fit_min", lowest_frequency(table.track))
    if kwargs["f_fit_min"] < DEFAULT_F_FIT_MIN:
        kwargs.setdefault("start_pairs", LOW_START_PAIRS)
    return fit_rational(table.freqs, table.H, table.static, channels=table.channels, **kwargs)
