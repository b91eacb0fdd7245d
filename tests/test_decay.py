"""EN 15461 decay rates."""

from __future__ import annotations

import numpy as np
import pytest

from curvetrack_core import decay_rate, third_octave_centres
from curvetrack_core.decay import EN15461_OFFSETS, decay_rate_from_levels, interval_lengths


def test_standard_positions():
    """29 positions from the excitation out to 66 spans (0.5 to 66.5 spans from a
    fastener when the force is at mid-span)."""
    assert EN15461_OFFSETS.size == 29
    assert EN15461_OFFSETS[0] == 0 and EN15461_OFFSETS[-1] == 66
    assert np.all(np.diff(EN15461_OFFSETS) > 0)


def test_interval_lengths_sum_to_span():
    x = EN15461_OFFSETS * 0.6
    dx = interval_lengths(x)
    assert np.isclose(dx.sum(), x[-1] - x[0])


@pytest.mark.parametrize(
    "rate_db_per_m, tol", [(0.5, 0.01), (1.0, 0.01), (2.0, 0.01), (5.0, 0.01), (10.0, 0.02)]
)
def test_single_wave_gives_8p686_beta(rate_db_per_m, tol):
    """A single wave |A| ∝ e^{−βx} has DR = 8.686 β. The standard's sum is a trapezoidal
    rule on a grid that widens with distance: below 1 % error for 0.5–5 dB/m (the coarse
    far grid), 2 % at 10 dB/m, where the near grid of 0.15 m alone gives (2βΔx)²/12 ≈ 1 %.
    The finite 40 m range adds e^{−2β·39.6} < 1e-2 at 0.5 dB/m."""
    beta = rate_db_per_m / (20 * np.log10(np.e))
    x = EN15461_OFFSETS * 0.6
    power = np.exp(-2 * beta * x)
    dr = decay_rate_from_levels(x, power)
    assert dr == pytest.approx(8.686 * beta, rel=tol)


def test_single_wave_rejects_zero_excitation():
    with pytest.raises(ValueError, match="excitation point"):
        decay_rate_from_levels(np.array([0.0, 1.0]), np.array([0.0, 1.0]))


def test_third_octave_centres():
    c = third_octave_centres()
    assert c.size == 18 and c[0] == pytest.approx(100.0) and c[-1] == pytest.approx(5011.87, 1e-5)
    assert np.allclose(np.diff(np.log10(c)), 0.1)
    with pytest.raises(ValueError, match="fmin"):
        third_octave_centres(0.0, 100.0)
    with pytest.raises(ValueError, match=r"fmax <= 1e\+06 Hz"):
        third_octave_centres(100.0, 1.7976931348623157e308)


@pytest.mark.parametrize("direction", ["vertical", "lateral"])
def test_band_average_converged(gb60, direction):
    """The default 32 points per band are within 0.05 dB of a 96-point band average."""
    d = decay_rate(gb60, direction=direction)
    ref = decay_rate(gb60, direction=direction, points_per_band=96)
    assert np.max(np.abs(10 * np.log10(d.rates / ref.rates))) < 0.05


@pytest.mark.parametrize("direction", ["vertical", "lateral"])
def test_decay_rate_physics(gb60, direction):
    """Positive rates; R = 300 m is virtually identical to straight track (paper, Fig. 14:
    within 2 %); the pinned-pinned band at 1 kHz has the lowest vertical decay."""
    d = decay_rate(gb60, direction=direction)
    s = decay_rate(gb60.replace(R=np.inf), direction=direction)
    assert np.all(d.rates > 0)
    assert np.allclose(d.rates, s.rates, rtol=0.02)
    if direction == "vertical":
        assert d.centres[np.argmin(d.rates)] == pytest.approx(1000.0)


def test_decay_rate_bad_input(gb60):
    with pytest.raises(ValueError, match="direction"):
        decay_rate(gb60, direction="axial")
    with pytest.raises(ValueError, match="points_per_band"):
        decay_rate(gb60, direction="vertical", points_per_band=0)
    with pytest.raises(ValueError, match="bands spans .* allowed"):
        decay_rate(gb60, direction="vertical", bands=[-100.0])
