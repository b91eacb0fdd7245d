"""Longer validation studies, excluded from the default suite: run with `make test-slow`
(about 3 minutes on 2 cores)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import outside_bands, sharp_peaks

from curvetrack_core import metro_gb60, receptance
from curvetrack_core.direct import richardson_receptances

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("R", [5.0, 10.0, 30.0, 1000.0])
@pytest.mark.parametrize("load", ["vertical", "lateral"])
def test_dense_direct_comparison_small_radii(R, load):
    """As tests/test_validation_direct.py, on a 400-point grid to 3 kHz and for the small
    radii of the paper's Figs. 12–13 (down to 5 m): mid-span point receptance within 0.5 %
    of the Richardson-extrapolated direct model outside ±2 % bands round sharp peaks."""
    track = metro_gb60(R=R)
    f = np.geomspace(20.0, 3000.0, 400)
    mid = track.L / 2
    ref = richardson_receptances(track, f, load=load, load_z=mid, z=[mid])[load][:, 0, 0]
    H = receptance(track, f, load=load, load_z=mid, z=mid, response=load)[:, 0]
    keep = outside_bands(f, sharp_peaks(f, np.abs(H)), 0.02)
    assert np.max(np.abs(np.abs(H[keep]) / np.abs(ref[keep]) - 1)) < 0.005


@pytest.mark.parametrize("R", [5.0, 15.0, 300.0, np.inf])
def test_dense_kappa_convergence(R):
    """Default κ tolerance against 1e-10 on 1000 frequencies, 10 Hz–5 kHz, all four
    load/response pairs: error < 1e-4 relative (the 0.1 % target with a factor 10)."""
    track = metro_gb60(R=R)
    f = np.geomspace(10.0, 5000.0, 1000)
    mid = track.L / 2
    for load in ("vertical", "lateral"):
        for resp in ("vertical", "lateral"):
            H = receptance(track, f, load=load, load_z=mid, z=mid, response=resp)
            ref = receptance(track, f, load=load, load_z=mid, z=mid, response=resp, rtol=1e-10)
            scale = np.abs(receptance(track, f, load=load, load_z=mid, z=mid, response=load))
            assert np.all(np.abs(H - ref) <= 1e-4 * np.maximum(np.abs(ref), 1e-3 * scale))
