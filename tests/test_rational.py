"""The causal, stable, reciprocal, passive rational model fitted to the receptance table."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from curvetrack_core.rational import (
    RationalModel,
    _enforce_passivity,
    fit_errors,
    fit_table,
    mobility_hermitian_eigs,
)

TOL = 0.01


def test_accuracy_meets_criterion(gb60_table):
    """Point terms within 1 % of |H|, cross and transfer terms within 1 % of √(|H_ii||H_jj|),
    at every table frequency (issue acceptance criterion); the order is reported."""
    table, model = gb60_table
    err = fit_errors(model, table.freqs, table.H)
    assert err["point_max"] <= TOL and err["cross_max"] <= TOL
    assert model.info["order"] == model.order > 0
    assert model.info["point_max"] == pytest.approx(err["point_max"])


def test_static_compliance(gb60_table):
    """H_fit(0) matches the static compliance within 0.5 % (of each point term)."""
    table, model = gb60_table
    d = np.sqrt(np.abs(np.diag(table.static)))
    assert np.all(np.abs(model.static() - table.static) <= 0.005 * np.outer(d, d))


def test_stable_reciprocal_and_real(gb60_table):
    """Every pole has Re p < 0; residues and D are symmetric; H(s̄) = conj H(s), i.e. the
    impulse response is real."""
    _, model = gb60_table
    assert np.all(model.poles.real < 0) and np.all(model.real_poles < 0)
    assert np.allclose(model.residues, np.swapaxes(model.residues, 1, 2))
    assert np.allclose(model.real_residues, np.swapaxes(model.real_residues, 1, 2))
    assert np.allclose(model.D, model.D.T)
    s = np.array([3.0 + 700j, -1.0 + 12000j, 50.0 + 3.0j])
    assert np.allclose(model(np.conj(s)), np.conj(model(s)), rtol=1e-12, atol=0)


def test_passive_on_dense_grid(gb60_table):
    """Re(iω H(iω)) is positive semidefinite from 0 to 10× the table's top frequency and at
    ω → ∞, on a grid independent of the one used for enforcement (linear, 40 000 points,
    plus a log grid from 0.01 Hz). Tolerance: 1e-12 of the largest eigenvalue (rounding)."""
    table, model = gb60_table
    fmax = 10 * table.freqs[-1]
    w = (
        2
        * np.pi
        * np.concatenate([np.linspace(0.0, fmax, 40001)[1:], np.geomspace(0.01, fmax, 5000)])
    )
    lam = mobility_hermitian_eigs(model, w)
    assert lam[:, 0].min() >= -1e-12 * lam.max()


def test_passivity_is_enforced_not_only_tested(gb60_table):
    """A deliberately non-passive perturbation of the fitted residues is repaired by the
    enforcement step, and the repaired model is still within the accuracy criterion."""
    import curvetrack_core.rational as r

    table, model = gb60_table
    sel = table.freqs >= model.info["f_fit_min_Hz"]
    f, H = table.freqs[sel], table.H[sel]
    m = H.shape[1]
    ent = r._entries(m)
    s = 2j * np.pi * f
    w = r._weights(H)
    d0 = np.abs(np.diag(table.static))
    sw = np.array([1e3 / np.sqrt(d0[i] * d0[j]) for i, j in ent])
    nc, nr = model.poles.size, model.real_poles.size
    coefs = np.zeros((len(ent), 2 * nc + nr + 1))
    for e, (i, j) in enumerate(ent):
        coefs[e, 0 : 2 * nc : 2] = model.residues[:, i, j].real
        coefs[e, 1 : 2 * nc : 2] = model.residues[:, i, j].imag
        coefs[e, 2 * nc : 2 * nc + nr] = model.real_residues[:, i, j]
        coefs[e, -1] = model.D[i, j]
    bad = coefs.copy()
    bad[0, 0 : 2 * nc : 2] *= -0.5  # flip part of the vertical point residues
    broken = r._assemble(bad, model.poles, model.real_poles, m, model.channels, {})
    assert mobility_hermitian_eigs(broken, r.passivity_grid(f[-1]))[:, 0].min() < 0
    Phi = r._basis(s, model.poles, model.real_poles)[:, :-1]
    Rfac = [np.linalg.qr(r._stack(w[:, e, None] * Phi), mode="r") for e in range(len(ent))]
    fixed, ok = _enforce_passivity(coefs, Rfac, model.poles, model.real_poles, m, f[-1], sw)
    repaired = r._assemble(fixed, model.poles, model.real_poles, m, model.channels, {})
    assert ok
    assert mobility_hermitian_eigs(repaired, r.passivity_grid(f[-1]))[:, 0].min() >= 0


def test_fit_is_deterministic_and_round_trips(gb60_table):
    """Refitting gives identical coefficients; to_dict/from_dict is exact; a tampered dict
    is refused."""
    table, model = gb60_table
    again = fit_table(dataclasses.replace(table, fit=None), n_pairs=model.info["initial_pairs"])
    assert again.order == model.order
    assert np.array_equal(again.poles, model.poles)
    assert np.array_equal(again.residues, model.residues)
    back = RationalModel.from_dict(model.to_dict())
    assert np.array_equal(back.poles, model.poles) and np.array_equal(back.D, model.D)
    d = model.to_dict()
    d["residues"][0][0][0][0] *= 1.01
    with pytest.raises(ValueError, match="checksum"):
        RationalModel.from_dict(d)


def test_order_convergence(gb60_table):
    """Accuracy improves with order: 40 pole pairs miss the criterion, the default meets it
    (the search starts at `DEFAULT_START_PAIRS` and steps by 10)."""
    table, model = gb60_table
    low = fit_table(dataclasses.replace(table, fit=None), n_pairs=40)
    e_low = fit_errors(low, table.freqs, table.H)
    assert max(e_low["point_max"], e_low["cross_max"]) > TOL
    assert max(model.info["point_max"], model.info["cross_max"]) <= TOL


def test_relocation_subset_and_iterations_are_converged(gb60_table):
    """The default fit relocates its poles 5 times on about 600 of the 2947 table
    frequencies. At the same order, 10 relocations on every frequency give a model that
    differs from it by less than the 1 % criterion (of √|H_ii H_jj|) at every table
    frequency, and both meet the criterion: the truncation does not cost accuracy."""
    from curvetrack_core.rational import relocation_subset

    table, model = gb60_table
    sel = table.freqs >= model.info["f_fit_min_Hz"]
    assert relocation_subset(table.H[sel]).size < 0.3 * sel.sum()
    full = fit_table(
        dataclasses.replace(table, fit=None),
        n_pairs=model.info["initial_pairs"],
        iterations=10,
        relocation_points=None,
    )
    for m in (model, full):
        e = fit_errors(m, table.freqs[sel], table.H[sel])
        assert max(e["point_max"], e["cross_max"]) <= TOL
    f, H = table.freqs[sel], table.H[sel]
    d = np.abs(np.einsum("kii->ki", H))
    scale = np.sqrt(d[:, :, None] * d[:, None, :])
    diff = np.abs(model.frequency_response(f) - full.frequency_response(f)) / scale
    assert diff.max() < TOL


def test_passivity_check_finds_a_dip_between_grid_points():
    """A violation narrower than the passivity grid's spacing is found by refining the
    grid's local minima (`_minima_between_grid_points`), not missed. The model: a real pole
    with a positive residue (mobility r ω²/(ω² + q²) > 0 everywhere) plus a pole pair of
    half-bandwidth σ = 1e-3 rad/s and residue iA, so Re(iωH) ≈ −ω0 A/σ at its centre ω0, put
    midway between two grid points (there the grid sees only ≈ ω0 A σ/δ², far below the
    positive background). Golden-section refinement must land within a few σ of ω0 with a
    negative eigenvalue."""
    from curvetrack_core.rational import _minima_between_grid_points, passivity_grid

    omega = passivity_grid(2000.0)
    k = np.searchsorted(omega, 2 * np.pi * 700.0)
    w0 = 0.5 * (omega[k] + omega[k + 1])
    sigma, amp = 1e-3, 1e-3
    model = RationalModel(
        poles=np.array([-sigma + 1j * w0]),
        residues=np.array([[[1j * amp]]]),  # iω0·iA/(σ + i(ω − ω0)) ≈ −ω0 A/σ at ω0
        real_poles=np.array([-2 * np.pi * 10.0]),
        real_residues=np.array([[[1.0]]]),
        D=np.zeros((1, 1)),
        channels=("0",),
        info={},
    )
    lam = mobility_hermitian_eigs(model, omega)[:-1, 0]
    assert lam.min() > 0  # the grid alone sees a passive model
    x, lx = _minima_between_grid_points(model, omega, lam)
    j = np.argmin(lx)
    assert lx[j] < -0.1 * w0 * amp / sigma
    assert abs(x[j] - w0) < 5 * sigma
    assert mobility_hermitian_eigs(model, x[j : j + 1])[0, 0] < 0
