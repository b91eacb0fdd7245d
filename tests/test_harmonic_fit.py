"""The rational fit of the moving-load harmonics (non-Hermitian, signed frequencies) and the
moving table's harmonic rule."""

from __future__ import annotations

import numpy as np
import pytest

from curvetrack_core.harmonic_fit import HarmonicModel, fit_harmonic
from curvetrack_core.table import build_moving_table


def test_fit_recovers_a_known_non_hermitian_model():
    """Six complex poles without conjugate partners and random complex 2×2 residues,
    sampled on ±1 kHz: vector fitting at the true order returns the poles to 1e-9 relative
    and the response to 1e-9 of its peak (an exact model is in the fit's class)."""
    rng = np.random.default_rng(0)
    w0 = 2 * np.pi * np.array([-700, -300, -50, 120, 400, 900.0])
    p = -0.05 * np.abs(w0) - 5 + 1j * w0
    R = (rng.standard_normal((6, 2, 2)) + 1j * rng.standard_normal((6, 2, 2))) * 1e-6
    true = HarmonicModel(p, R, {})
    om = 2 * np.pi * np.linspace(-1000, 1000, 401)
    H = true(om)
    peak = np.abs(H).max()
    fit = fit_harmonic(om, H, np.full(H.shape, peak), orders=(6, 8))
    assert fit.info["order"] == 6
    assert np.max(np.abs(np.sort_complex(fit.poles) - np.sort_complex(p)) / np.abs(p)) < 1e-9
    assert np.max(np.abs(fit(om) - H)) < 1e-9 * peak
    assert np.all(fit.poles.real < 0)


@pytest.fixture(scope="module")
def moving_table(gb60):
    """Two contacts 2.5 m apart at 80 km/h, 16 load frequencies 5–800 Hz, harmonics ±4."""
    return build_moving_table(
        gb60, [0.3, 2.8], speed=80 / 3.6, freqs=np.geomspace(5.0, 800.0, 16), n_harmonics=4
    )


def test_harmonic_rule_and_fit_of_the_kept_harmonics(moving_table):
    """The rule keeps the harmonics whose peak is at least 0.5 % of the A_0 peak (on this
    track at 80 km/h: n = 1 and 2) and drops the rest; every kept harmonic is fitted on ±ω
    within 1 % of the point scale √(|A0_aa||A0_bb|) (the stationary table's criterion) by
    a stable model."""
    mt = moving_table
    kept = mt.kept_harmonics()
    assert kept and kept == sorted(kept) and 4 not in kept
    peak0 = np.abs(mt.harmonic(0)).max()
    for n in range(1, 5):
        peak = max(np.abs(mt.harmonic(n)).max(), np.abs(mt.harmonic(-n)).max())
        assert (peak >= 0.005 * peak0) == (n in kept)
    for n in kept:
        omega, H, scale = mt.signed(n)
        assert omega.size == 2 * mt.freqs.size and np.all(np.diff(omega) > 0)
        fit = fit_harmonic(omega, H, scale)
        assert fit.info["max_error"] <= 0.01, (n, fit.info)
        assert np.all(fit.poles.real < 0)


def test_midpoint_check_integrates_each_midpoint_once(moving_table, monkeypatch):
    """The check between samples (`fit_moving_table_checked`) integrates the exact harmonics
    at a midpoint only once over all its rounds: the next round reuses every midpoint whose
    neighbours are unchanged. The samples it adds are those exact values. Each is checked
    against a fresh evaluation at that frequency (1e-12: the adaptive κ quadrature
    converges each frequency on its own, whatever else is in the batch)."""
    import curvetrack_core.moving as moving
    from curvetrack_core.harmonic_fit import fit_moving_table_checked

    asked: list[float] = []
    exact = moving.moving_transfer_harmonics

    def counting(track, freqs, **kw):
        asked.extend(np.asarray(freqs).tolist())
        return exact(track, freqs, **kw)

    monkeypatch.setattr(moving, "moving_transfer_harmonics", counting)
    table, _, info = fit_moving_table_checked(moving_table, tol=1e-4, rounds=1)
    assert info["rounds"] >= 1 and info["added_Hz"]
    assert len(asked) == len(set(asked))
    f = table.freqs
    final_mid = np.sqrt(f[1:] * f[:-1])
    assert set(final_mid.tolist()) <= set(asked)
    added = np.array(info["added_Hz"][:2])
    fresh = exact(
        table.track, added, speed=table.speed, contacts=table.contacts,
        n_harmonics=int(table.n.max()),
    )  # fmt: skip
    rows = np.searchsorted(f, added)
    assert np.allclose(table.A[rows], fresh.A, rtol=0, atol=1e-12 * np.abs(fresh.A).max())
