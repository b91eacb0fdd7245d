"""Periodic-structure (Floquet) solution for a rail on fasteners at ``z = jL``.

A unit generalised force ``f`` at ``z'`` is written as an integral over the Brillouin zone of
combs of loads ``Σ_n f δ(z − z' − nL) e^{iκnL}``. Each comb drives a quasi-periodic response
``u_κ(z + L) = λ u_κ(z)`` with ``λ = e^{iκL}``, which the paper expands in the 2N+1 Floquet
harmonics ``e^{i(κ + 2πm/L)z}`` (Sections 2.3–2.4). Galerkin projection gives, for every m,

    L D(k_m) C_m + K_f Σ_n C_n = e^{−i k_m z'} f,     k_m = κ + 2πm/L,

where ``K_f`` is the rank-2 fastener stiffness. Eliminating the harmonics with the
Sherman–Morrison–Woodbury identity leaves a 2×2 system in the rail displacement at the
fastener, and the response is

    u_κ(z) = G(z − z') f − G(z) P K (I + Pᵀ G(0) P K)⁻¹ Pᵀ G(−z') f,

with the lattice sum ``G(a; κ) = (1/L) Σ_m D(k_m)⁻¹ e^{i k_m a}`` and ``P`` selecting the
supported DOFs. With ``n_harmonics=None`` (the default) the lattice sum is evaluated exactly,
for all harmonics at once, from the residues of the free waves (`beam.free_waves`): this is
the closed-form sum of the slowly converging Timoshenko tail. With ``n_harmonics=N`` it is
truncated to ``|m| ≤ N`` exactly as in the paper, which converges only as about 1/N.

The physical response is the Brillouin-zone average ``u(z) = (L/2π) ∫ u_κ(z) dκ``, a contour
integral ``(1/2πi) ∮ u_λ(z) dλ/λ`` on ``|λ| = 1``. Two ways of taking it are provided:

* ``method="floquet"`` (the default, no quadrature). ``u_λ`` is a rational function of λ.
  Its poles are the free-wave multipliers ``μ_p = e^{i q_p L}``, the roots of
  ``det(I + G(0; λ)K) = 0`` and λ = 0. The roots inside the unit circle are the Floquet
  multipliers ``Λ_w`` of the three waves that decay to the right. On the source-free side
  ``z ≥ z'`` the field decays to +∞ and is a pure combination of those three Floquet waves.
  So the residues at ``μ_p`` and at 0 cancel, and the average is exactly the sum of the three
  residues at ``Λ_w`` (`floquet_transfer`). For ``z < z'`` the same holds outside the circle,
  at ``1/Λ_w``. The multipliers come from a cubic in ``t = (λ + 1/λ)/2``, refined by Newton
  steps on the determinant itself (`floquet_multipliers`). This is Mead's wave description of
  the periodic structure, evaluated through the closed-form lattice sums.
* ``method="quadrature"``: the trapezoidal rule on ``λ_j = e^{2πij/M}``. It converges
  geometrically, at a rate set by the attenuation per cell of the least attenuated Floquet
  wave. M is doubled (reusing every earlier point) until two successive estimates agree to
  ``rtol``. This is the paper's κ integral. It is kept as an independent check of the
  residues and for the truncated harmonic sums (``n_harmonics``), which are not rational in λ.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .beam import SUPPORT_DOFS, FreeWaves, PlaneOperator, cubic_roots, free_green, free_waves

SUP = list(SUPPORT_DOFS)
_P = np.eye(3)[:, SUP]  # selects the supported DOFs

#: Default relative tolerance of the κ quadrature (between successive doublings of M).
DEFAULT_RTOL = 1e-5
#: Responses smaller than this fraction of the point response at the load are converged in
#: absolute rather than relative terms (far transfer points decay by many orders).
DEFAULT_FLOOR = 1e-4
#: First and largest number of κ points per Brillouin zone.
DEFAULT_M0 = 16
DEFAULT_M_MAX = 1 << 15


@dataclass(frozen=True)
class PlaneTransfer:
    """Centroid transfer matrices of one plane.

    Attributes
    ----------
    U : (F, Z, r, c) complex; ``U[f, i, a, b]`` is response ``a`` (column ``a`` of ``left``)
        at ``z[i]`` to load ``b`` (column ``b`` of ``right``), e.g. m/N, rad/N, rad/(N·m).
    kappa_points : (F,) number of κ points used per Brillouin zone (0 when no quadrature was
        needed: the Floquet residues, or continuous support).
    """

    U: np.ndarray
    kappa_points: np.ndarray


def _sandwich(left: np.ndarray, R: np.ndarray, right: np.ndarray) -> np.ndarray:
    """``leftᵀ · R · right`` for stacked ``R`` (..., 3, 3), as two flat matrix products (far
    faster than numpy's stacked 3×3 products)."""
    lead = R.shape[:-2]
    Rr = (R.reshape(-1, 3) @ right).reshape(*lead, 3, right.shape[1])
    out = np.swapaxes(Rr, -1, -2).reshape(-1, 3) @ left  # (..., c, r)
    return np.swapaxes(out.reshape(*lead, right.shape[1], left.shape[1]), -1, -2)


def _project(R: np.ndarray, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, ...]:
    """Residues seen through ``leftᵀ · R_p · right`` and ``leftᵀ · R_pᵀ · right``."""
    return _sandwich(left, R, right), np.swapaxes(_sandwich(right, R, left), -1, -2)


def lattice_green(
    waves: FreeWaves,
    L: float,
    a: np.ndarray,
    lam: np.ndarray,
    left: np.ndarray | None = None,
    right: np.ndarray | None = None,
) -> np.ndarray:
    """Exact lattice sum ``G(a; κ)`` for ``0 ≤ a < L``, all harmonics included.

    ``G(a) = Σ_n g(a − nL) λⁿ``, summed in closed form as geometric series of the free-wave
    residues. ``a``: (A,) positions (m); ``lam``: (F, K) values of ``e^{iκL}``; ``left``
    (3, r) and ``right`` (3, c) project the result to ``leftᵀ G right`` (identity when
    omitted). Returns (F, K, A, r, c).
    """
    eye = np.eye(3)
    left = eye if left is None else left
    right = eye if right is None else right
    q = waves.q
    F, K = lam.shape
    Rp, RpT = _project(waves.residue, left, right)
    r, c = Rp.shape[-2:]
    mu = np.exp(1j * q * L)  # (F, p), |mu| < 1
    alpha = 1.0 / (1.0 - mu[:, None, :] / lam[:, :, None])  # (F, K, p)
    beta = mu[:, None, :] * lam[:, :, None] / (1.0 - mu[:, None, :] * lam[:, :, None])
    e_pos = np.exp(1j * q[:, None, :] * a[None, :, None])  # (F, A, p)
    e_neg = np.exp(-1j * q[:, None, :] * a[None, :, None])
    A = a.size
    xp = (alpha[:, :, None, :] * e_pos[:, None, :, :]).reshape(F, K * A, 3)
    xn = (beta[:, :, None, :] * e_neg[:, None, :, :]).reshape(F, K * A, 3)
    out = xp @ Rp.reshape(F, 3, r * c) + xn @ RpT.reshape(F, 3, r * c)
    return 1j * out.reshape(F, K, A, r, c)


def lattice_green_harmonics(
    op: PlaneOperator,
    omega: np.ndarray,
    a: np.ndarray,
    lam: np.ndarray,
    n_harmonics: int,
    left: np.ndarray | None = None,
    right: np.ndarray | None = None,
) -> np.ndarray:
    """Lattice sum truncated to the harmonics ``|m| ≤ n_harmonics`` (the paper's method).

    Same arguments and shape as `lattice_green`; ``κ`` is taken as ``arg(λ)/L``.
    """
    eye = np.eye(3)
    left = eye if left is None else left
    right = eye if right is None else right
    L = op.L
    kappa = np.angle(lam) / L  # (F, K)
    m = np.arange(-n_harmonics, n_harmonics + 1)
    k = kappa[:, :, None] + 2.0 * np.pi * m[None, None, :] / L  # (F, K, H)
    Dinv = np.linalg.inv(op.D(k, omega))  # (F, K, H, 3, 3)
    Dinv = np.einsum("ir,fkhij,jc->fkhrc", left, Dinv, right)
    phase = np.exp(1j * k[:, :, None, :] * a[None, None, :, None])  # (F, K, A, H)
    return np.einsum("fkah,fkhrc->fkarc", phase, Dinv) / L


def _split(z: np.ndarray, L: float) -> tuple[np.ndarray, np.ndarray]:
    """Write ``z = n L + a`` with integer n and ``0 ≤ a < L`` (to within rounding)."""
    n = np.floor(z / L + 1e-12)
    a = z - n * L
    a = np.where(a < 0, 0.0, a)
    return n.astype(int), a


@dataclass(frozen=True)
class _SupportTerms:
    """The lattice sum at the fastener as six rank-one terms, ``G_0(λ) = Σ_m c_m(λ) E_m``.

    ``E_m`` is ``i PᵀR_pP`` (m = p) or its transpose (m = 3 + p), with the weights
    ``c_p = λ/(λ − μ_p)`` and ``c_{3+p} = μ_pλ/(1 − μ_pλ)`` (`lattice_green`). Only the
    weights depend on λ. Everything else is formed once per frequency.

    Attributes
    ----------
    mu : (F, 3) free-wave multipliers ``e^{i q_p L}``.
    X : (F, 6, 4) the terms times the fastener stiffness, ``E_m K``, each flattened.
    trace : (F, 6) ``tr X_m``.
    cross : (F, 6, 6) ``tr(adj(X_m) X_n)``, zero on the diagonal (``2 det X_m = 0``).
    """

    mu: np.ndarray
    X: np.ndarray
    trace: np.ndarray
    cross: np.ndarray


def _support_terms(waves: FreeWaves, L: float, ks: np.ndarray) -> _SupportTerms:
    """`_SupportTerms` of the free waves ``waves`` with fastener stiffness ``ks`` (F, 2)."""
    R = waves.residue[:, :, SUP][:, :, :, SUP]  # (F, p, 2, 2)
    X = 1j * np.concatenate([R, np.swapaxes(R, -1, -2)], axis=1) * ks[:, None, None, :]
    flat = np.ascontiguousarray(X.reshape(-1, 6, 4))  # entries 00, 01, 10, 11
    # tr(adj(X_m) X_n) = m11 n00 + m00 n11 − m01 n10 − m10 n01, as one product.
    cross = (flat[:, :, [3, 0, 1, 2]] * np.array([1, 1, -1, -1])) @ np.swapaxes(
        flat[:, :, [0, 3, 2, 1]], 1, 2
    )
    cross[:, np.arange(6), np.arange(6)] = 0.0  # exactly, for rank-one terms
    return _SupportTerms(np.exp(1j * waves.q * L), flat, flat[..., 0] + flat[..., 3], cross)


def _support_determinant(
    terms: _SupportTerms, lam: np.ndarray, *, adjugate: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """``det A``, ``d(det A)/dλ`` and ``adj A`` (None unless ``adjugate``) of
    ``A(λ) = I + G_0(λ) K`` at ``lam`` (F, K), anywhere off the free-wave poles. Shapes
    (F, K), (F, K), (F, K, 2, 2).

    Near a free-wave multiplier ``μ_p`` the entries of ``A`` grow like ``1/(λ − μ_p)``.
    ``det A`` keeps only a simple pole there, because the pole's residue is rank one, so
    multiplying out the entries would cancel two large products. The determinant is instead
    expanded in the rank-one terms ``c_m X_m``. For 2×2 matrices with ``det X_m = 0``,
    ``det(I + Σ c_m X_m) = 1 + Σ_m c_m tr X_m + Σ_{m<n} c_m c_n tr(adj(X_m) X_n)``. No
    product of two weights with the same pole appears in it.
    """
    mu = terms.mu[:, None, :]  # (F, 1, p)
    lk = lam[:, :, None]
    u, v = 1.0 / (lk - mu), 1.0 / (1.0 - mu * lk)
    c = np.concatenate([lk * u, mu * lk * v], axis=2)  # (F, K, 6)
    dc = np.concatenate([-mu * u * u, mu * v * v], axis=2)
    K = lam.shape[1]
    both = np.concatenate([c, dc], axis=1)  # (F, 2K, 6)
    lin = (both @ terms.trace[:, :, None])[..., 0]  # (F, 2K)
    cc = c @ terms.cross  # (F, K, 6)
    quad = np.einsum("fkm,fkm->fk", both, np.concatenate([0.5 * cc, cc], axis=1))
    det = 1.0 + lin[:, :K] + quad[:, :K]
    ddet = lin[:, K:] + quad[:, K:]
    if not adjugate:
        return det, ddet, None
    GK = (c @ terms.X).reshape(lam.shape + (2, 2))  # G_0 K = A − I
    adj = np.empty_like(GK)
    adj[..., 0, 0], adj[..., 1, 1] = 1.0 + GK[..., 1, 1], 1.0 + GK[..., 0, 0]
    adj[..., 0, 1], adj[..., 1, 0] = -GK[..., 0, 1], -GK[..., 1, 0]
    return det, ddet, adj


#: Newton steps on ``det(I + G_0 K)`` after the cubic's roots (one reaches rounding level;
#: tests/test_convergence.py).
FLOQUET_NEWTON_STEPS = 1


def floquet_multipliers(
    op: PlaneOperator, omega: np.ndarray, waves: FreeWaves | None = None
) -> np.ndarray:
    """Floquet multipliers ``Λ_w = e^{iκ_w L}`` of the three waves of one plane of the
    fastened rail that decay towards +z, at circular frequencies ``omega`` (rad/s).

    Returns (F, 3) complex with ``|Λ_w| < 1``, least attenuated first: a wave loses
    ``−20 log10 |Λ_w|`` dB per fastener spacing. The waves decaying towards −z have ``1/Λ_w``.

    ``det(I + G_0(λ) K)`` is unchanged by ``λ → 1/λ`` (reciprocity, ``G_0(1/λ) = G_0(λ)ᵀ``).
    So it is a rational function of ``t = (λ + 1/λ)/2`` whose poles are the free waves'
    ``t_p = cos(q_p L)``. It tends to 1 as ``t → ∞``. Its numerator
    ``P(t) = det(I + G_0 K) · Π_p (1 + μ_p² − 2 μ_p t)`` is therefore a cubic with leading
    coefficient ``Π_p (−2 μ_p)``. Its other three coefficients are interpolated at Chebyshev
    nodes on the unit circle. The cubic's roots give ``Λ = 1/(t ± √(t² − 1))`` (the larger
    denominator, free of cancellation). Newton steps on the determinant itself then remove
    the interpolation's rounding. Continuous support has no Floquet waves (ValueError).
    """
    if op.continuous:
        raise ValueError("continuous support has no Floquet waves (the free waves apply)")
    omega = np.asarray(omega)
    waves = free_waves(op, omega) if waves is None else waves
    terms = _support_terms(waves, op.L, op.support_stiffness(omega))
    return _multipliers(terms, omega)


def _multipliers(terms: _SupportTerms, omega: np.ndarray) -> np.ndarray:
    """The Floquet multipliers of `floquet_multipliers` from the support terms."""
    mu = terms.mu
    theta = np.pi * (np.arange(3) + 0.5) / 3.0
    t = np.cos(theta)
    samples = np.broadcast_to(np.exp(1j * theta), (mu.shape[0], 3))
    det, _, _ = _support_determinant(terms, samples, adjugate=False)
    poles = np.prod(1.0 + mu[:, None, :] ** 2 - 2.0 * mu[:, None, :] * t[None, :, None], axis=2)
    lead = np.prod(-2.0 * mu, axis=1)
    lower = np.linalg.solve(np.vander(t, 3), (det * poles - lead[:, None] * t**3).T).T
    roots = cubic_roots(*(lower / lead[:, None]).T)
    s = np.sqrt(roots * roots - 1.0)
    big = np.where(np.abs(roots + s) >= np.abs(roots - s), roots + s, roots - s)
    lam = 1.0 / big
    for _ in range(FLOQUET_NEWTON_STEPS):
        det, ddet, _ = _support_determinant(terms, lam, adjugate=False)
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = lam - np.where(ddet != 0, det / ddet, 0.0)
    lam = np.take_along_axis(lam, np.argsort(-np.abs(lam), axis=1), axis=1)
    ok = np.all(np.isfinite(lam) & (np.abs(lam) < 1.0), axis=1)
    if not np.all(ok):
        bad = np.asarray(omega)[~ok] / (2 * np.pi)
        raise ValueError(
            f"no decaying Floquet waves at f = {np.round(bad[:3], 3)} Hz: the track is "
            "outside the range where the periodic solver is well conditioned"
        )
    return lam


@dataclass(frozen=True)
class FloquetSetup:
    """What `floquet_transfer` needs at a set of frequencies whatever the load and response
    positions: the free waves, the support stiffness (F, 2), and for each side of the load
    (ahead, behind) the multipliers (F, 3), the sign of the residues and ``det'A``, ``adj A``
    at them. One setup serves any number of load positions (`floquet_setup`)."""

    omega: np.ndarray
    waves: FreeWaves
    ks: np.ndarray
    sides: tuple


def floquet_setup(op: PlaneOperator, omega: np.ndarray) -> FloquetSetup:
    """The `FloquetSetup` of plane ``op`` at circular frequencies ``omega`` (rad/s)."""
    omega = np.asarray(omega)
    waves = free_waves(op, omega)
    ks = op.support_stiffness(omega)
    terms = _support_terms(waves, op.L, ks)
    lam_in = _multipliers(terms, omega)
    sides = []
    for lam, sign in ((lam_in, 1.0), (1.0 / lam_in, -1.0)):
        _, ddet, adj = _support_determinant(terms, lam)
        sides.append((lam, sign, ddet, adj))
    return FloquetSetup(omega, waves, ks, tuple(sides))


def floquet_transfer(
    op: PlaneOperator,
    omega: np.ndarray,
    load_z: float,
    z: np.ndarray,
    left: np.ndarray,
    right: np.ndarray,
    setup: FloquetSetup | None = None,
) -> np.ndarray:
    """``leftᵀ U(z, load_z) right`` of the discretely supported plane from the residues at its
    Floquet multipliers, with no κ quadrature (module docstring). Shape (F, Z, r, c).
    ``setup``: `floquet_setup` of the same ``op`` and ``omega``, to reuse across loads.

    With ``A(λ) = I + G_0(λ) K`` the only λ-dependence of the κ integrand that has a pole at
    ``Λ_w`` is ``A⁻¹ ≈ adj A(Λ_w) / (det'A(Λ_w) (λ − Λ_w))``. So, for ``z ≥ z'``,

        U(z) = −Σ_w G(z; Λ_w) P K adj A(Λ_w) Pᵀ G(−z'; Λ_w) / (Λ_w det'A(Λ_w)),

    with ``G(x; λ) = Σ_n g(x − nL) λⁿ`` the lattice sums. For ``z < z'`` it is the same with
    ``1/Λ_w`` and the opposite sign (those residues lie outside the circle).
    """
    omega = np.asarray(omega)
    setup = floquet_setup(op, omega) if setup is None else setup
    waves, ks = setup.waves, setup.ks
    n_src, a_src = _split(np.array([-load_z]), op.L)
    n_z, a_z = _split(z, op.L)
    ahead = z - load_z >= 0.0
    U = np.zeros((omega.size, z.size, left.shape[1], right.shape[1]), dtype=complex)
    for side, (lam, sign, ddet, adj) in zip((ahead, ~ahead), setup.sides, strict=True):
        if not np.any(side):
            continue
        G_z = lattice_green(waves, op.L, a_z[side], lam, left, _P)  # (F, 3, Z, r, 2)
        G_s = lattice_green(waves, op.L, a_src, lam, _P, right)[:, :, 0]  # (F, 3, 2, c)
        src = (ks[:, None, :, None] * adj) @ G_s / (lam * ddet)[:, :, None, None]
        # λ^(n_z + n_src) is the phase between the response and load cells; its exponent is
        # ≥ −1 ahead of the load and ≤ 0 behind it, so it never overflows.
        power = lam[:, :, None] ** (n_z[side] + n_src[0])[None, None, :]  # (F, 3, Z)
        residues = (G_z @ src[:, :, None]) * power[..., None, None]
        U[:, side] = -sign * residues.sum(axis=1)
    return U


GreenFunction = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def _solve_chunk(
    gfun: GreenFunction,
    ks: np.ndarray,
    lam: np.ndarray,
    z: np.ndarray,
    load_z: float,
    L: float,
    left: np.ndarray,
    right: np.ndarray,
) -> np.ndarray:
    """``leftᵀ u_κ(z) right`` at the κ points ``lam`` (F, K) for all z: (F, K, Z, r, c)."""
    P = _P
    n_src, a_src = _split(np.array([-load_z]), L)
    n_z, a_z = _split(z, L)
    n_d, a_d = _split(z - load_z, L)
    lam_e = lam[:, :, None, None, None]
    G_d = gfun(a_d, lam, left, right) * lam_e ** n_d[None, None, :, None, None]
    G_z = gfun(a_z, lam, left, P) * lam_e ** n_z[None, None, :, None, None]
    G_s = gfun(a_src, lam, P, right)[:, :, 0] * lam[:, :, None, None] ** n_src[0]
    G_0 = gfun(np.zeros(1), lam, P, P)[:, :, 0]  # (F, K, 2, 2)
    WG = _woodbury(G_0, ks[:, None, :]) @ G_s  # (F, K, 2, c)
    return G_d - G_z @ WG[:, :, None]


def transfer(
    op: PlaneOperator,
    omega: np.ndarray,
    load_z: float,
    z: np.ndarray,
    *,
    left: np.ndarray | None = None,
    right: np.ndarray | None = None,
    method: str | None = None,
    n_harmonics: int | None = None,
    rtol: float = DEFAULT_RTOL,
    floor: float = DEFAULT_FLOOR,
    m0: int = DEFAULT_M0,
    m_max: int = DEFAULT_M_MAX,
    chunk_bytes: float = 32e6,
    setup: FloquetSetup | None = None,
) -> PlaneTransfer:
    """Transfer matrices of one plane of the infinite track, ``leftᵀ U(z, load_z) right``.

    Parameters
    ----------
    op : plane operator (`beam.plane_operator`).
    omega : (F,) circular frequencies, rad/s, non-zero; ``ω = −iσ`` (σ > 0) gives the
        Laplace-domain response at ``s = σ``.
    load_z : position of the unit generalised force (m from a fastener).
    z : (Z,) response positions (m).
    left, right : (3, r) response and (3, c) load vectors on the plane's DOFs; identity
        (the full centroid matrix) when omitted.
    method : ``"floquet"`` (the default unless ``n_harmonics`` is given): exact, from the
        residues at the Floquet multipliers (`floquet_transfer`). ``"quadrature"``: the κ
        integral by the trapezoidal rule, to ``rtol`` (the paper's method; an independent
        check, and the only way to use ``n_harmonics``).
    n_harmonics : None for the exact lattice sum (default), or N to truncate it to 2N+1
        Floquet harmonics as in the paper (needs the quadrature).
    rtol : quadrature only: relative tolerance between successive κ-point doublings (default
        1e-5; the geometric convergence makes the final error far smaller, see
        tests/test_convergence.py).
    floor : quadrature only: an entry smaller than ``floor`` times the largest requested
        entry of its row and column at that frequency is converged to ``rtol·floor`` of that
        entry (default 1e-4), so far transfer points, decayed by many orders, do not drive
        the cost.
    m0, m_max : quadrature only: first and largest number of κ points per Brillouin zone.
    chunk_bytes : quadrature only: working-memory budget per vectorised block (bytes).
    setup : Floquet residues only: `floquet_setup` of the same ``op`` and ``omega``, shared
        by several calls with other load positions.

    Continuous support needs no κ integral: the response is the free Green's function of
    the beam on its foundation.
    """
    omega = np.asarray(omega)
    z = np.asarray(z, dtype=float)
    eye = np.eye(3)
    left = eye if left is None else np.asarray(left, dtype=complex).reshape(3, -1)
    right = eye if right is None else np.asarray(right, dtype=complex).reshape(3, -1)
    F, Z, r, c = omega.size, z.size, left.shape[1], right.shape[1]
    method = check_method(method, n_harmonics)
    if op.continuous:
        g = free_green(free_waves(op, omega), z - load_z)
        U = np.einsum("ir,fzij,jc->fzrc", left, g, right)
        return PlaneTransfer(U, np.zeros(F, dtype=int))
    if method == "floquet":
        U = floquet_transfer(op, omega, load_z, z, left, right, setup)
        return PlaneTransfer(U, np.zeros(F, dtype=int))

    ks_all = op.support_stiffness(omega)
    waves_all = free_waves(op, omega) if n_harmonics is None else None
    U = np.zeros((F, Z, r, c), dtype=complex)
    used = np.zeros(F, dtype=int)
    # Bytes per (frequency, κ point), temporaries included.
    per_point = 16.0 * (Z * (r * c + 2 * r + 6) + 12) * 4
    if n_harmonics is not None:
        per_point *= 2 * n_harmonics + 1

    active = np.arange(F)
    sums = np.zeros((F, Z, r, c), dtype=complex)
    M = m0
    new_index = np.arange(M)  # κ points added at this level, on the grid of M points
    prev = None
    while True:
        lam_new = np.exp(2j * np.pi * new_index / M)
        K = lam_new.size
        step = max(1, int(chunk_bytes // (per_point * K)))
        for start in range(0, active.size, step):
            idx = active[start : start + step]
            lam = np.broadcast_to(lam_new, (idx.size, K))
            if waves_all is not None:
                w = FreeWaves(omega[idx], waves_all.q[idx], waves_all.residue[idx])

                def gfun(a, lam_, lt, rt, w=w):
                    return lattice_green(w, op.L, a, lam_, lt, rt)
            else:

                def gfun(a, lam_, lt, rt, idx=idx):
                    return lattice_green_harmonics(op, omega[idx], a, lam_, n_harmonics, lt, rt)

            u = _solve_chunk(gfun, ks_all[idx], lam, z, load_z, op.L, left, right)
            sums[idx] += u.sum(axis=1)
        est = sums[active] / M
        if prev is not None:
            mag = np.abs(est)
            scale = floor * np.maximum(
                mag.max(axis=(1, 3), keepdims=True), mag.max(axis=(1, 2), keepdims=True)
            )
            ok = np.all(np.abs(est - prev) <= rtol * np.maximum(mag, scale), axis=(1, 2, 3))
            done = active[ok]
            U[done] = est[ok]
            used[done] = M
            active, est = active[~ok], est[~ok]
            if active.size == 0:
                break
            if 2 * M > m_max:
                U[active] = est
                used[active] = M
                warnings.warn(
                    f"κ quadrature did not reach rtol={rtol} with {M} points at "
                    f"f = {np.round(omega[active][:5] / (2 * np.pi), 2)} Hz",
                    RuntimeWarning,
                    stacklevel=2,
                )
                break
        prev = est
        new_index = 2 * np.arange(M) + 1
        M *= 2
    return PlaneTransfer(U, used)


METHODS = ("floquet", "quadrature")


def check_method(method: str | None, n_harmonics: int | None = None) -> str:
    """The solution method for ``method`` (None: ``"floquet"``, or ``"quadrature"`` when
    ``n_harmonics`` truncates the lattice sum); ValueError for anything else."""
    if method is None:
        return "floquet" if n_harmonics is None else "quadrature"
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS} or None, got {method!r}")
    if method == "floquet" and n_harmonics is not None:
        raise ValueError(
            "n_harmonics truncates the lattice sum, which only the κ quadrature can integrate: "
            "use method='quadrature' (or None)"
        )
    return method


def _woodbury(G_0: np.ndarray, ks: np.ndarray) -> np.ndarray:
    """``K (I + G0 K)⁻¹`` for stacked 2×2 ``G_0`` (..., 2, 2) and diagonal ``K`` (..., 2)."""
    a11 = 1.0 + G_0[..., 0, 0] * ks[..., 0]
    a12 = G_0[..., 0, 1] * ks[..., 1]
    a21 = G_0[..., 1, 0] * ks[..., 0]
    a22 = 1.0 + G_0[..., 1, 1] * ks[..., 1]
    det = a11 * a22 - a12 * a21
    W = np.empty(G_0.shape, dtype=complex)
    W[..., 0, 0] = ks[..., 0] * a22 / det
    W[..., 0, 1] = -ks[..., 0] * a12 / det
    W[..., 1, 0] = -ks[..., 1] * a21 / det
    W[..., 1, 1] = ks[..., 1] * a11 / det
    return W


def moving_transfer(
    op: PlaneOperator,
    omega: np.ndarray,
    kappa: np.ndarray,
    z: np.ndarray,
    *,
    left: np.ndarray | None = None,
    right: np.ndarray | None = None,
) -> np.ndarray:
    """Response at fixed points to a load moving along the rail (paper Section 5, eq. 41).

    A force ``f e^{iω_F t}`` at ``z = vt`` has the time transform ``(1/v) e^{−iκz} f`` with
    ``κ = (ω − ω_F)/v``. Its response is quasi-periodic with Bloch wavenumber ``−κ``:

        v·û(z, ω) = e^{−iκz} D(−κ)⁻¹ f − G(z; −κ) P K (I + Pᵀ G(0; −κ) P K)⁻¹ Pᵀ D(−κ)⁻¹ f,

    one Woodbury solve per (ω, κ) pair and no κ integral. ``omega`` and ``kappa``: (F,)
    paired values (rad/s, rad/m); ``z``: (Z,) positions (m). Returns ``leftᵀ (v·û) right``,
    shape (F, Z, r, c), in m/N (divide by v for m·s/N).
    """
    omega = np.asarray(omega, dtype=float)
    kappa = np.asarray(kappa, dtype=float)
    z = np.asarray(z, dtype=float)
    eye = np.eye(3)
    left = eye if left is None else np.asarray(left, dtype=complex).reshape(3, -1)
    right = eye if right is None else np.asarray(right, dtype=complex).reshape(3, -1)
    Dinv = np.linalg.inv(op.D(-kappa[:, None], omega)[:, 0])  # (F, 3, 3)
    phase = np.exp(-1j * kappa[:, None] * z[None, :])  # (F, Z)
    direct = phase[:, :, None, None] * (left.T @ Dinv @ right)[:, None]
    if op.continuous:
        return direct
    P = _P
    waves = free_waves(op, omega)
    lam = np.exp(-1j * kappa * op.L)[:, None]  # (F, 1)
    n_z, a_z = _split(z, op.L)
    G_z = lattice_green(waves, op.L, a_z, lam, left, P)[:, 0]  # (F, Z, r, 2)
    G_z = G_z * (lam[:, :, None, None] ** n_z[None, :, None, None])
    G_0 = lattice_green(waves, op.L, np.zeros(1), lam, P, P)[:, 0, 0]  # (F, 2, 2)
    W = _woodbury(G_0, op.support_stiffness(omega))
    src = W @ (P.T @ Dinv @ right)  # (F, 2, c)
    return direct - G_z @ src[:, None]


def moving_pairs(
    op: PlaneOperator,
    omega: np.ndarray,
    kappa: np.ndarray,
    harmonics: np.ndarray,
    pairs: np.ndarray,
    *,
    left: np.ndarray,
    right: np.ndarray,
) -> np.ndarray:
    """κ-integrand of the response at points moving with a load, per sleeper-passing
    harmonic, for several (load position z0, response offset d) pairs.

    With ``Ω = 2πv/L`` the load-point response is ``e^{iω_F t} Σ_k A_k e^{ikΩt}`` and
    ``A_k = (1/2π) ∫ F_k(κ) dκ`` over the real line, where (``k_k = −κ + 2πk/L``)

        F_k(κ) = δ_k0 D(−κ)⁻¹ − (1/L) e^{2πik z0/L} D(k_k)⁻¹ P K (I + Pᵀ G(0) P K)⁻¹ Pᵀ D(−κ)⁻¹,

    all at ``ω = ω_F + vκ``. With an offset d the response is taken at the point that
    moves ``d`` ahead of the load (another wheel of the same vehicle): the field at
    ``z_L(t) + d`` multiplies the integrand by ``e^{−iκd}`` and the phase becomes
    ``e^{2πik(z0 + d)/L}``.

    Everything but two phase factors is common to the pairs (the free waves, the Woodbury
    solve, the harmonic inverses), so it is computed once. ``pairs``: (P, 2) rows ``(z0,
    d)`` in m. Returns ``leftᵀ F_k right`` of shape (F, P, K, r, c).
    """
    omega = np.asarray(omega, dtype=float)
    kappa = np.asarray(kappa, dtype=float)
    harmonics = np.asarray(harmonics)
    pairs = np.asarray(pairs, dtype=float).reshape(-1, 2)
    z0, d = pairs[:, 0], pairs[:, 1]
    # Every inverse of D is taken from the partial fractions of the free waves,
    # D(k)⁻¹ = Σ_p [R_p/(k − q_p) − R_pᵀ/(k + q_p)] (`beam.free_waves`): one set of
    # residues per ω serves the direct term and all the harmonics, where a 3×3 inversion
    # per harmonic cost most of the moving table.
    waves = free_waves(op, omega)
    q, R = waves.q, waves.residue  # (F, 3), (F, 3, 3, 3)
    F, r, c = omega.size, left.shape[1], right.shape[1]
    k0 = -kappa[:, None]
    # D(−κ)⁻¹ right, (F, 3, c): the six partial fractions in one product.
    Rr = np.concatenate(_project(R, np.eye(3), right), axis=1).reshape(F, 6, 3 * c)
    weights = np.concatenate([1.0 / (k0 - q), -1.0 / (k0 + q)], axis=1)[:, None, :]
    Dinv_right = (weights @ Rr).reshape(F, 3, c)
    shift = np.exp(-1j * kappa[:, None] * d[None, :])  # (F, P)
    direct = left.T @ Dinv_right  # (F, r, c)
    zero = int(np.flatnonzero(harmonics == 0)[0]) if np.any(harmonics == 0) else None
    if op.continuous:
        F_k = np.zeros(
            (omega.size, pairs.shape[0], harmonics.size, left.shape[1], right.shape[1]),
            dtype=complex,
        )
    else:
        lam = np.exp(-1j * kappa * op.L)[:, None]
        G_0 = lattice_green(waves, op.L, np.zeros(1), lam, _P, _P)[:, 0, 0]
        W = _woodbury(G_0, op.support_stiffness(omega))
        src = W @ Dinv_right[:, SUP]  # (F, 2, c)
        k_h = -kappa[:, None, None] + 2 * np.pi * harmonics[None, :, None] / op.L  # (F, K, 1)
        # leftᵀ D(k_h)⁻¹ P src / L as one product over the six partial fractions.
        fractions = np.concatenate([1.0 / (k_h - q[:, None]), -1.0 / (k_h + q[:, None])], axis=2)
        LR = np.concatenate(_project(R, left, _P), axis=1)  # leftᵀ R_p P, leftᵀ R_pᵀ P
        # (F, 6, r, 2) @ (F, 2, c) as its two terms.
        parts = LR[..., 0, None] * src[:, None, None, 0] + LR[..., 1, None] * src[:, None, None, 1]
        term = (fractions @ parts.reshape(-1, 6, r * c)).reshape(-1, harmonics.size, r, c) / op.L
        phase = np.exp(2j * np.pi * harmonics[None, :] * (z0 + d)[:, None] / op.L)  # (P, K)
        factor = -phase[None] * shift[:, :, None]  # (F, P, K)
        F_k = factor[..., None, None] * term[:, None]
    if zero is not None:
        F_k[:, :, zero] += direct[:, None] * shift[:, :, None, None]
    return F_k
