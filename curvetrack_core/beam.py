"""Curved Timoshenko beam operator in the wavenumber domain, and its free waves.

The rail is a curved Timoshenko beam (reading notes, "One consistent model"). Each plane has
three centroid degrees of freedom ``q``:

* in-plane (``"inplane"``): ``q = (u_x, φ_y, u_z)``, strains
  ``γ_x = u_x' + u_z/R − φ_y``, ``κ_y = φ_y'``, ``ε_z = u_z' − u_x/R``;
* out-of-plane (``"outofplane"``): ``q = (u_y, φ_x, φ_z)``, strains
  ``γ_y = u_y' − φ_x``, ``κ_x = φ_x' − φ_z/R``, ``τ_z = φ_z' + φ_x/R``.

Here ``x`` points toward the centre of curvature, ``y`` downward and ``z`` along the rail;
``φ_x`` and ``φ_y`` are the section rotations of vertical and lateral bending (equal to the
slopes ``u_y'`` and ``u_x'`` in the Euler–Bernoulli limit) and ``φ_z`` is the twist.

Writing the strains as ``ε = B0 q + B1 q'`` with ``B1 = I``, the energy density
``½ ε^H C ε − ½ ω² q^H M q`` gives, for ``q ∝ e^{ikz}``, the dynamic stiffness

    D(k, ω) = d(ω) (K0 + k D1 + k² D2) − ω² M [+ foundation],
    D2 = C,  D1 = i (B0ᵀ C − C B0),  K0 = B0ᵀ C B0,  d(ω) = 1 + iη sign(ω).

For real ``k`` and no damping ``D`` is Hermitian, and ``D(−k) = D(k)ᵀ`` always, so
``det D`` is a cubic in ``k²``. Its three roots with ``Im k > 0`` are the free waves; the
free-beam Green's function is a sum of their residues (`free_green`).

Units: D in N/m² per unit generalised displacement (N/m² for translations, N/rad for
rotations, N·m/rad for moments on rotations); k in rad/m; ω in rad/s.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .params import Track

PLANES = ("inplane", "outofplane")
# Degrees of freedom of each plane, in matrix order.
PLANE_DOFS = {"inplane": ("ux", "phiy", "uz"), "outofplane": ("uy", "phix", "phiz")}
# Indices (within the plane's q) of the DOFs the fastener acts on: (u_x, u_z) in plane and
# (u_y, φ_z) out of plane. Both planes use positions 0 and 2.
SUPPORT_DOFS = (0, 2)


@dataclass(frozen=True)
class PlaneOperator:
    """Pieces of one plane's dynamic stiffness ``D(k, ω)``.

    ``D(k, ω) = d(ω) (K0 + k D1 + k² D2) − ω² M [+ foundation]`` with the hysteretic factor
    ``d(ω) = 1 + iη·sign(ω)``: the sign keeps ``D(k, −ω) = conj D(k, ω)`` for real k, so
    that two-sided spectra (moving loads) belong to real time histories.

    Attributes
    ----------
    plane : ``"inplane"`` or ``"outofplane"``.
    D2, D1, K0 : (3, 3) undamped stiffness arrays (D2 = C real diagonal, D1 Hermitian).
    eta : rail loss factor.
    M : (3,) mass and rotary inertia per metre (kg/m, kg·m).
    k_support, c_support : (2,) stiffness and damping of the fastener on the DOFs
        `SUPPORT_DOFS` (N/m or N·m/rad; N·s/m or N·m·s/rad), per fastener.
    continuous : whether the supports are smeared into a foundation of value ``k/L`` per metre.
    L : fastener spacing (m).
    m_sleeper : (2,) sleeper mass or rotary inertia moved by the two supported DOFs (kg,
        kg·m²), per support; None without a second layer.
    k_base, c_base : (2,) ballast stiffness and damping under the sleeper on those DOFs, or
        None without a second layer.
    """

    plane: str
    D2: np.ndarray
    D1: np.ndarray
    K0: np.ndarray
    eta: float
    M: np.ndarray
    k_support: np.ndarray
    c_support: np.ndarray
    continuous: bool
    L: float
    m_sleeper: np.ndarray | None = None
    k_base: np.ndarray | None = None
    c_base: np.ndarray | None = None

    def damping(self, omega: np.ndarray) -> np.ndarray:
        """Hysteretic factor ``1 + iη·sign(Re ω)`` of the rail stiffness, shape (F,).

        On the imaginary axis (``ω = −iσ``, used for the static limit) the factor is 1: a
        loss factor describes harmonic motion only.
        """
        return 1.0 + 1j * self.eta * np.sign(np.real(np.asarray(omega)))

    def support_stiffness(self, omega: np.ndarray) -> np.ndarray:
        """Dynamic stiffness of one support on the supported DOFs, shape (F, 2).

        The fastener alone: ``k_p = k + iωc``. On a second layer the fastener holds a rigid
        sleeper of mass (or inertia) ``m`` on the ballast ``k_b = k_b + iωc_b``; eliminating
        the sleeper's equation ``(k_p + k_b − ω²m) u_s = k_p u`` exactly gives the force
        ``k_p (k_b − ω²m)/(k_p + k_b − ω²m) · u`` on the rail, analytic in ω (complex
        ``ω = −iσ`` for the Laplace domain). It tends to the series springs
        ``k_p k_b/(k_p + k_b)`` as ω → 0 and to ``k_p`` (sleeper at rest) as ω → ∞, and it is
        passive: the chain of passive parts is.
        """
        omega = np.asarray(omega)
        w = omega[:, None]
        kp = self.k_support[None, :] + 1j * w * self.c_support[None, :]
        if self.m_sleeper is None:
            return kp
        kb = self.k_base[None, :] + 1j * w * self.c_base[None, :] - w**2 * self.m_sleeper
        return kp * kb / (kp + kb)

    def D0(self, omega: np.ndarray) -> np.ndarray:
        """Wavenumber-independent part of ``D`` at each ω, shape (F, 3, 3).

        ω may be complex: ``ω = −iσ`` evaluates the Laplace-domain stiffness at ``s = σ``.
        """
        omega = np.asarray(omega)
        D0 = (
            self.damping(omega)[:, None, None] * self.K0[None, :, :]
            - (omega**2)[:, None, None] * np.diag(self.M)[None, :, :]
        )
        if self.continuous:
            kf = self.support_stiffness(omega) / self.L
            for col, dof in enumerate(SUPPORT_DOFS):
                D0[:, dof, dof] += kf[:, col]
        return D0

    def D(self, k: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """Dynamic stiffness at wavenumbers ``k`` (shape (F, ...)) and ω (F,): (F, ..., 3, 3)."""
        k = np.asarray(k)
        extra = (1,) * (k.ndim - 1)
        D0 = self.D0(omega).reshape(-1, *extra, 3, 3)
        d = self.damping(omega).reshape(-1, *extra, 1, 1)
        kk = k[..., None, None]
        return D0 + d * (kk * self.D1 + kk**2 * self.D2)


#: The support fields acting on each plane's supported DOFs `SUPPORT_DOFS`, in order:
#: fastener stiffness, fastener damping, and on a second layer the sleeper's mass (or
#: inertia), the ballast's stiffness and damping.
SUPPORT_FIELDS = {
    "inplane": (("kh", "kz"), ("ch", "cz"), ("ms", "ms"), ("kbh", "kbz"), ("cbh", "cbz")),
    "outofplane": (("kv", "kr"), ("cv", "cr"), ("ms", "Is"), ("kbv", "kbr"), ("cbv", "cbr")),
}


def support_parts(values: Mapping[str, float], plane: str, layered: bool) -> dict:
    """The support arguments of `PlaneOperator` (``k_support``, ``c_support`` and, when
    ``layered``, ``m_sleeper``, ``k_base``, ``c_base``) from support field values by name
    (`SUPPORT_FIELDS`; a Track's, or one changed support's)."""
    names = ("k_support", "c_support", "m_sleeper", "k_base", "c_base")[: 5 if layered else 2]
    rows = SUPPORT_FIELDS[plane][: len(names)]
    return {
        n: np.array([float(values[f]) for f in row]) for n, row in zip(names, rows, strict=True)
    }


def plane_operator(track: Track, plane: str) -> PlaneOperator:
    """Build the dynamic-stiffness pieces of ``plane`` for ``track``."""
    c = track.curvature
    E, G = track.E, track.G
    if plane == "inplane":
        C = np.diag([track.kappa_lateral * G * track.A, E * track.Iy, E * track.A])
        B0 = np.array([[0.0, -1.0, c], [0.0, 0.0, 0.0], [-c, 0.0, 0.0]])
        M = track.rho * np.array([track.A, track.Iy, track.A])
    elif plane == "outofplane":
        C = np.diag([track.kappa_vertical * G * track.A, E * track.Ix, G * track.Id])
        B0 = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -c], [0.0, c, 0.0]])
        M = track.rho * np.array([track.A, track.Ix, track.I0])
    else:
        raise ValueError(f"plane must be one of {PLANES}, got {plane!r}")
    return PlaneOperator(
        plane=plane,
        D2=C.astype(complex),
        D1=1j * (B0.T @ C - C @ B0),
        K0=(B0.T @ C @ B0).astype(complex),
        eta=track.eta,
        M=M,
        continuous=track.support == "continuous",
        L=track.L,
        **support_parts(track.as_dict(), plane, track.has_second_layer),
    )


@dataclass(frozen=True)
class FreeWaves:
    """Free waves of one plane at a set of frequencies.

    Attributes
    ----------
    omega : (F,) circular frequencies (rad/s).
    q : (F, 3) wavenumbers with ``Im q > 0`` (rad/m); ``e^{iqz}`` decays for ``z > 0``.
    residue : (F, 3, 3, 3) residue matrices ``R_p = adj D(q_p) / det'D(q_p)`` indexed
        ``[f, p, i, j]``. The free-beam Green's function is
        ``g(x) = i Σ_p R_p e^{i q_p x}`` for ``x ≥ 0`` and ``i Σ_p R_pᵀ e^{i q_p |x|}`` for
        ``x < 0``.
    """

    omega: np.ndarray
    q: np.ndarray
    residue: np.ndarray


def _adjugate3(a: np.ndarray) -> np.ndarray:
    """Adjugate of stacked 3×3 matrices (exact cofactors, no inversion)."""
    adj = np.empty_like(a)
    adj[..., 0, 0] = a[..., 1, 1] * a[..., 2, 2] - a[..., 1, 2] * a[..., 2, 1]
    adj[..., 0, 1] = a[..., 0, 2] * a[..., 2, 1] - a[..., 0, 1] * a[..., 2, 2]
    adj[..., 0, 2] = a[..., 0, 1] * a[..., 1, 2] - a[..., 0, 2] * a[..., 1, 1]
    adj[..., 1, 0] = a[..., 1, 2] * a[..., 2, 0] - a[..., 1, 0] * a[..., 2, 2]
    adj[..., 1, 1] = a[..., 0, 0] * a[..., 2, 2] - a[..., 0, 2] * a[..., 2, 0]
    adj[..., 1, 2] = a[..., 0, 2] * a[..., 1, 0] - a[..., 0, 0] * a[..., 1, 2]
    adj[..., 2, 0] = a[..., 1, 0] * a[..., 2, 1] - a[..., 1, 1] * a[..., 2, 0]
    adj[..., 2, 1] = a[..., 0, 1] * a[..., 2, 0] - a[..., 0, 0] * a[..., 2, 1]
    adj[..., 2, 2] = a[..., 0, 0] * a[..., 1, 1] - a[..., 0, 1] * a[..., 1, 0]
    return adj


def _even_det_coefficients(B0: np.ndarray, B1: np.ndarray) -> tuple[np.ndarray, ...]:
    """``(a, b, c)`` with ``det(B0 + k B1 + k² I) = s³ + a s² + b s + c``, ``s = k²``, for
    stacked ``B0`` (F, 3, 3) and a constant ``B1`` (3, 3) with ``B1ᵀ = −B1``.

    The determinant is multilinear in the columns, so it is the sum over the 27 ways of
    taking column j from ``B0``, ``B1`` or ``I`` of that mixed determinant times ``k`` to
    the number of ``B1`` columns plus twice the number of ``I`` columns. It is even in k
    (``D(−k) = D(k)ᵀ``), so the odd powers cancel and are not formed."""
    F = B0.shape[0]
    mats = (B0, np.broadcast_to(B1, (F, 3, 3)), np.broadcast_to(np.eye(3), (F, 3, 3)))
    coef = {0: 0.0, 2: 0.0, 4: 0.0}
    for i0 in range(3):
        for i1 in range(3):
            for i2 in range(3):
                power = i0 + i1 + i2  # column from B1 adds 1, from I adds 2
                if power % 2 or power == 6:
                    continue
                a, b, c = mats[i0][:, :, 0], mats[i1][:, :, 1], mats[i2][:, :, 2]
                coef[power] = coef[power] + (
                    a[:, 0] * (b[:, 1] * c[:, 2] - b[:, 2] * c[:, 1])
                    - a[:, 1] * (b[:, 0] * c[:, 2] - b[:, 2] * c[:, 0])
                    + a[:, 2] * (b[:, 0] * c[:, 1] - b[:, 1] * c[:, 0])
                )
    return coef[4], coef[2], coef[0]


def cubic_roots(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The three roots (F, 3) of ``s³ + a s² + b s + c`` (complex coefficients).

    The root of largest modulus is taken from Cardano's formula (accurate in relative
    terms) and polished by Newton steps; the other two follow from the deflated quadratic
    written without cancellation (``s₂s₃ = −c/s₁``, ``s₂ + s₃ = (b + c/s₁)/s₁``), which
    keeps the small bending roots accurate beside a shear root many orders larger; all
    three are then polished on the cubic."""
    a, b, c = (np.asarray(x, dtype=complex) for x in (a, b, c))
    p = b - a * a / 3.0
    q = 2.0 * a**3 / 27.0 - a * b / 3.0 + c
    disc = np.sqrt(q * q / 4.0 + p**3 / 27.0)
    u3 = np.where(np.abs(-q / 2 + disc) >= np.abs(-q / 2 - disc), -q / 2 + disc, -q / 2 - disc)
    u = u3 ** (1.0 / 3.0)
    w = np.exp(2j * np.pi / 3.0) ** np.arange(3)
    uk = u[:, None] * w[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(uk != 0, uk - p[:, None] / (3.0 * uk), 0.0)
    cand = t - a[:, None] / 3.0
    s1 = np.take_along_axis(cand, np.argmax(np.abs(cand), axis=1)[:, None], axis=1)[:, 0]

    def newton(s: np.ndarray) -> np.ndarray:
        # Two Newton steps on the cubic, for roots stacked along the last axis.
        A, B, C = (x.reshape(x.shape + (1,) * (s.ndim - 1)) for x in (a, b, c))
        for _ in range(2):
            f = ((s + A) * s + B) * s + C
            df = (3.0 * s + 2.0 * A) * s + B
            with np.errstate(divide="ignore", invalid="ignore"):
                s = s - np.where(df != 0, f / df, 0.0)
        return s

    s1 = newton(s1)
    with np.errstate(divide="ignore", invalid="ignore"):
        prod = np.where(s1 != 0, -c / s1, 0.0)
        total = np.where(s1 != 0, (b - prod) / s1, -a)
    root = np.sqrt(total * total - 4.0 * prod)
    big = np.where(np.abs(total + root) >= np.abs(total - root), total + root, total - root) / 2
    with np.errstate(divide="ignore", invalid="ignore"):
        small = np.where(big != 0, prod / big, 0.0)
    return newton(np.stack([s1, big, small], axis=1))


def free_waves(op: PlaneOperator, omega: np.ndarray) -> FreeWaves:
    """Wavenumbers and residues of the free waves of ``op`` at circular frequencies ``omega``.

    ``det D(k)`` is a cubic in ``k²`` (``D(−k) = D(k)ᵀ``); its coefficients are formed
    exactly from the 3×3 pieces (`_even_det_coefficients`, with the DOFs scaled by
    ``1/√C_ii`` so that ``D2`` is the identity) and its roots taken in closed form
    (`cubic_roots`). This is some 50× faster than the eigenvalues of the 6×6 linearised
    quadratic eigenproblem, to which the tests compare it. Damping (``eta > 0``) keeps every
    root off the real axis; a root within 1e-12 of it raises ValueError.
    """
    omega = np.asarray(omega)
    F = omega.size
    d = op.damping(omega)
    D0 = op.D0(omega) / d[:, None, None]
    # Scale the DOFs by 1/sqrt(C_ii) so that D2 becomes the identity: the coefficients
    # then have the size of sqrt(κGA/EI) powers rather than κGA/EI ones, which keeps the
    # small (bending) roots accurate next to the large shear roots.
    sc = 1.0 / np.sqrt(np.diag(op.D2).real)
    B0 = (sc[:, None] * sc[None, :])[None] * D0
    B1 = sc[:, None] * op.D1 * sc[None, :]
    s_roots = cubic_roots(*_even_det_coefficients(B0.reshape(F, 3, 3), B1))
    k = np.sqrt(s_roots)
    # Of each pair ±k keep the root that decays for z > 0.
    q = np.where(k.imag < 0, -k, k)
    q = np.take_along_axis(q, np.argsort(-q.imag, axis=1), axis=1)  # most evanescent first
    scale = np.abs(q).max(axis=1, keepdims=True)
    if np.any(q.imag <= 1e-12 * scale) or not np.all(np.isfinite(q)):
        bad = omega[np.any(~(q.imag > 1e-12 * scale), axis=1)] / (2 * np.pi)
        raise ValueError(
            f"free wave on the real axis at f = {bad[:3]} Hz: the rail loss factor eta must "
            "be > 0, the frequency > 0 and the section parameters of physical size"
        )
    s = q**2
    det2 = np.prod(np.diag(op.D2)) * d**3
    # det D(k) = d³ det(D2) Π_j (k² − s_j)  ⇒  det'D(q_p) = d³ det(D2) 2 q_p Π_{j≠p} (s_p − s_j).
    ddet = np.empty_like(q)
    for p in range(3):
        others = [j for j in range(3) if j != p]
        ddet[:, p] = (
            det2 * 2.0 * q[:, p] * (s[:, p] - s[:, others[0]]) * (s[:, p] - s[:, others[1]])
        )
    Dq = op.D(q, omega)  # (F, 3, 3, 3)
    residue = _adjugate3(Dq) / ddet[:, :, None, None]
    return FreeWaves(omega=omega, q=q, residue=residue)


def free_green(waves: FreeWaves, x: np.ndarray) -> np.ndarray:
    """Free-beam Green's function ``g(x)`` (m/N, rad/N, ...): response at ``x`` to a unit
    generalised force at 0. Shape (F, X, 3, 3); rows are responses, columns loads."""
    x = np.asarray(x, dtype=float)
    ex = np.exp(1j * waves.q[:, None, :] * np.abs(x)[None, :, None])  # (F, X, p)
    pos = 1j * np.einsum("fxp,fpij->fxij", ex, waves.residue)
    neg = 1j * np.einsum("fxp,fpji->fxij", ex, waves.residue)
    return np.where((x >= 0)[None, :, None, None], pos, neg)
