"""Beam operator and its free waves, checked against definitions and direct sums."""

from __future__ import annotations

import numpy as np
import pytest

from curvetrack_core.beam import PLANES, free_green, free_waves, plane_operator
from curvetrack_core.periodic import lattice_green, lattice_green_harmonics

OMEGA = 2 * np.pi * np.array([50.0, 700.0, 3000.0])


@pytest.mark.parametrize("plane", PLANES)
@pytest.mark.parametrize("R", [np.inf, 300.0, 5.0])
def test_undamped_operator_is_hermitian(gb60, plane, R):
    """With no damping, D(k, ω) is Hermitian for real k (energy form of eqs. 1-6).

    The rail loss factor is set to 1e-300, i.e. zero in double precision; fastener damping
    only enters with continuous support, which is also checked undamped.
    """
    for support in ("discrete", "continuous"):
        t = gb60.replace(R=R, eta=1e-300, cv=0.0, ch=0.0, cz=0.0, cr=0.0, support=support)
        op = plane_operator(t, plane)
        k = np.linspace(-40, 40, 41)[None, :].repeat(OMEGA.size, 0)
        D = op.D(k, OMEGA)
        assert np.allclose(D, np.conj(np.swapaxes(D, -1, -2)), rtol=0, atol=1e-9 * np.abs(D).max())


@pytest.mark.parametrize("plane", PLANES)
def test_transpose_symmetry(gb60, plane):
    """D(−k) = D(k)ᵀ for any k (reciprocity of the curved beam, damped or not)."""
    op = plane_operator(gb60.replace(R=7.0), plane)
    k = (np.linspace(-30, 30, 13) + 0.7j)[None, :].repeat(OMEGA.size, 0)
    assert np.allclose(op.D(-k, OMEGA), np.swapaxes(op.D(k, OMEGA), -1, -2), rtol=1e-13, atol=0)


@pytest.mark.parametrize("plane", PLANES)
def test_free_waves_are_roots(gb60, plane):
    """Each free wavenumber makes D singular and decays for z > 0."""
    op = plane_operator(gb60.replace(R=20.0), plane)
    w = free_waves(op, OMEGA)
    assert np.all(w.q.imag > 0)
    D = op.D(w.q, OMEGA)
    s = np.linalg.svd(D, compute_uv=False)
    assert np.all(s[..., -1] / s[..., 0] < 1e-10)


def _companion_roots(op, omega):
    """The free wavenumbers as eigenvalues of the 6×6 linearisation of the quadratic
    eigenproblem ``(k² D2 + k D1 + D0/d) x = 0`` (an independent route to `free_waves`'
    closed-form cubic)."""
    d = op.damping(omega)
    D2inv = np.linalg.inv(op.D2)
    comp = np.zeros((omega.size, 6, 6), dtype=complex)
    comp[:, :3, 3:] = np.eye(3)
    comp[:, 3:, :3] = -D2inv @ (op.D0(omega) / d[:, None, None])
    comp[:, 3:, 3:] = -D2inv @ op.D1
    k = np.linalg.eigvals(comp)
    return np.sort_complex(np.where(k.imag > 0, k, np.nan + 0j))


@pytest.mark.parametrize("plane", PLANES)
@pytest.mark.parametrize("changes", [{}, {"R": 8.0}, {"R": np.inf}, {"support": "continuous"}])
def test_free_waves_match_the_linearised_eigenproblem(gb60, plane, changes):
    """The closed-form roots of the cubic in k² agree with the eigenvalues of the 6×6
    linearisation from 10 Hz to 10 kHz to 1e-8 relative. Both are double-precision
    solutions of the same root problem: the bound is the eigensolver's accuracy for the
    small bending roots next to roots 100× larger (cond ~ 1e4 × 1e-16 per root, with
    margin), and their residuals are checked separately in test_free_waves_are_roots."""
    op = plane_operator(gb60.replace(**changes), plane)
    omega = 2 * np.pi * np.geomspace(10.0, 1e4, 200)
    q = free_waves(op, omega).q
    ref = _companion_roots(op, omega)
    ref = ref[~np.isnan(ref)].reshape(omega.size, 3)
    got = np.sort_complex(q)
    assert np.all(np.abs(got - ref) <= 1e-8 * np.abs(ref))


@pytest.mark.parametrize("plane", PLANES)
def test_inverse_from_partial_fractions(gb60, plane):
    """``D(k)⁻¹ = Σ_p [R_p/(k − q_p) − R_pᵀ/(k + q_p)]`` (what `periodic.moving_pairs` uses
    in place of 3×3 inversions) equals numpy's inverse for real and complex k up to
    |k| = 300 rad/m within 1e-7 of ‖D⁻¹‖: the terms are ~1/k each and cancel to ~1/k², so
    about log10(300·|q|) digits are lost at the largest k."""
    op = plane_operator(gb60, plane)
    w = free_waves(op, OMEGA)
    k = np.concatenate([np.linspace(-300, 300, 61), np.linspace(-20, 20, 9) + 0.3j])
    k = k[None, :].repeat(OMEGA.size, 0)
    R, q = w.residue[:, None], w.q[:, None, :, None, None]
    kk = k[:, :, None, None, None]
    pf = np.sum(R / (kk - q) - np.swapaxes(R, -1, -2) / (kk + q), axis=2)
    ref = np.linalg.inv(op.D(k, OMEGA))
    norm = np.abs(ref).max(axis=(-1, -2), keepdims=True)
    assert np.all(np.abs(pf - ref) <= 1e-7 * norm)


@pytest.mark.parametrize("plane", PLANES)
def test_free_green_matches_fourier_integral(gb60, plane):
    """Residue sum g(x) equals (1/2π)∫ D(k)⁻¹ e^{ikx} dk by direct quadrature.

    The integrand decays as 1/k², so |k| ≤ 4000 rad/m truncates at about 1e-5 of the
    result; 4e6 trapezoid points resolve it. Tolerance 1e-4 relative to max|g|.
    """
    t = gb60.replace(R=10.0, eta=0.05)
    op = plane_operator(t, plane)
    om = OMEGA[1:2]
    w = free_waves(op, om)
    x = np.array([0.37, -0.37])
    g = free_green(w, x)[0]
    k = np.linspace(-4000.0, 4000.0, 4_000_001)
    dk = k[1] - k[0]
    ref = np.zeros((2, 3, 3), dtype=complex)
    for chunk in np.array_split(np.arange(k.size), 40):
        kc = k[chunk]
        Dinv = np.linalg.inv(op.D(kc[None, :], om))[0]
        for i, xi in enumerate(x):
            ref[i] += np.einsum("k,kij->ij", np.exp(1j * kc * xi), Dinv) * dk
    ref /= 2 * np.pi
    assert np.abs(g - ref).max() < 1e-4 * np.abs(ref).max()


@pytest.mark.parametrize("plane", PLANES)
def test_closed_form_lattice_sum_is_limit_of_harmonic_sum(gb60, plane):
    """The exact lattice sum is the N → ∞ limit of the paper's 2N+1-harmonic sum.

    Each entry is compared on its own scale sqrt(|G_ii(0)| |G_jj(0)|), since the entries
    mix units. The truncated sum converges as about 1/N (Timoshenko kink, reading notes):
    at every position the error must fall at least 3× from N = 100 to N = 400. At a = 0
    the error has a smooth expansion in 1/N, so Richardson extrapolation removing the 1/N
    and 1/N² terms, (G_100 − 6 G_200 + 8 G_400)/3, must match the closed form to 1e-6
    while the truncation error itself is 1e-4 to 1e-2 (rotation entries converge slowest).
    """
    op = plane_operator(gb60.replace(R=30.0), plane)
    w = free_waves(op, OMEGA)
    lam = np.exp(1j * np.array([0.1, 1.3, 2.9]))[None, :].repeat(OMEGA.size, 0)
    a = np.array([0.0, 0.13, 0.3, 0.59])
    G = lattice_green(w, gb60.L, a, lam)
    d = np.abs(np.einsum("fkii->fki", G[:, :, 0]))[:, :, None, :]
    scale = np.sqrt(d[..., :, None] * d[..., None, :])  # (F, K, 1, 3, 3)
    GN = {N: lattice_green_harmonics(op, OMEGA, a, lam, N) for N in (100, 200, 400)}
    err = {N: (np.abs(GN[N] - G) / scale).max(axis=(0, 1, 3, 4)) for N in GN}
    assert np.all(err[400] < err[100] / 3.0)
    extrapolated = (GN[100] - 6 * GN[200] + 8 * GN[400]) / 3
    assert (np.abs(extrapolated - G) / scale)[:, :, 0].max() < 1e-6
