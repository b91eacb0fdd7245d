"""Truncation controls and the two ways of taking the Brillouin-zone average.

The lattice sum over Floquet harmonics is exact (no N truncation; tests/test_beam.py shows
the paper's truncated sum converging to it as 1/N). The default method then takes the κ
average exactly, as the residues at the Floquet multipliers (`periodic.floquet_transfer`),
and has no truncation left. The κ quadrature is kept as the independent check. Its number
of κ points per Brillouin zone is chosen adaptively, by doubling until two estimates agree
to ``rtol``. The trapezoidal rule converges geometrically on this periodic integrand, so its
final error is far below ``rtol``. These tests measure it against a 1e-10 reference, and
measure the residues against a quadrature converged to 1e-11.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from curvetrack_core import kostovasilis, metro_gb60, receptance
from curvetrack_core.beam import plane_operator
from curvetrack_core.periodic import DEFAULT_M_MAX, transfer

F = np.geomspace(10.0, 5000.0, 300)


@pytest.mark.parametrize(
    "track",
    [metro_gb60(), metro_gb60(R=20.0), metro_gb60(R=np.inf), kostovasilis()],
    ids=["gb60-R300", "gb60-R20", "gb60-straight", "kostovasilis"],
)
@pytest.mark.parametrize(
    "load, response", [("vertical", "vertical"), ("lateral", "lateral"), ("vertical", "lateral")]
)
def test_default_kappa_quadrature_error_below_0p01_percent(track, load, response):
    """Default rtol (1e-5) against rtol = 1e-10: |ΔH| < 1e-4 |H| (ten times inside the
    0.1 % target), at mid-span, above a fastener and 4 spans away."""
    L = track.L
    z = [L / 2, 0.0, L / 2 + 4 * L]
    if np.isinf(track.R) and load != response:  # no coupling: exactly zero at any rtol
        H = receptance(track, F, load=load, load_z=L / 2, z=z, response=response)
        assert np.all(H == 0)
        return
    kw = dict(load=load, load_z=L / 2, z=z, response=response, method="quadrature")
    H = receptance(track, F, **kw)
    ref = receptance(track, F, **kw, rtol=1e-10)
    assert np.max(np.abs(H - ref) / np.abs(ref)) < 1e-4


def test_error_falls_with_tolerance(gb60):
    """Tightening rtol 1e-2 → 1e-3 → 1e-5 lowers the worst error monotonically and uses
    more κ points: the control does what it says."""
    op = plane_operator(gb60, "inplane")
    om = 2 * np.pi * F
    ref = transfer(op, om, 0.3, np.array([0.3]), method="quadrature", rtol=1e-10).U
    errs, points = [], []
    for rtol in (1e-2, 1e-3, 1e-5):
        res = transfer(op, om, 0.3, np.array([0.3]), method="quadrature", rtol=rtol)
        errs.append(np.max(np.abs(res.U - ref)[..., 0, 0] / np.abs(ref[..., 0, 0])))
        points.append(res.kappa_points.sum())
    assert errs[0] > errs[1] > errs[2]
    assert points[0] < points[1] < points[2]
    assert errs[2] < 1e-5


def test_unconverged_quadrature_warns(gb60):
    """A κ-point cap too small for the tolerance is reported, never silent."""
    op = plane_operator(gb60, "outofplane")
    with pytest.warns(RuntimeWarning, match="did not reach"):
        transfer(
            op,
            2 * np.pi * np.array([1100.0]),
            0.3,
            np.array([0.3]),
            method="quadrature",
            rtol=1e-12,
            m_max=64,
        )


@pytest.mark.parametrize(
    "track",
    [
        metro_gb60(),
        metro_gb60(R=np.inf),
        metro_gb60(R=8.0, L=1.0),
        metro_gb60(L=0.3, kv=400e6, kh=200e6, kz=200e6, kr=2e6),
        kostovasilis(),
    ],
    ids=["gb60-R300", "gb60-straight", "R8-L1", "stiff-L0.3", "kostovasilis"],
)
@pytest.mark.parametrize("plane", ["inplane", "outofplane"])
def test_floquet_residues_equal_the_converged_quadrature(track, plane):
    """The default Floquet-residue solution against the κ quadrature at rtol = 1e-9. The
    full 3×3 centroid transfer matrices are compared at 5 Hz to 20 kHz, for loads on a
    fastener, at mid-span and two cells away, and responses on both sides of the load and
    in other cells. Both are exact evaluations of the same contour integral, and the
    quadrature converges geometrically, far below its stopping tolerance. So they may
    differ only by rounding. The bound is 1e-9 of the largest entry at that frequency from
    50 Hz up (at most 4e-11 seen). Below 50 Hz the near-static waves make both evaluations
    lose digits (the quadrature cannot reach rtol = 1e-11 there), and the bound is 1e-7
    (at most 4e-9 seen). A frequency where the quadrature hit its κ-point cap is held to
    1e-5, the quadrature's default tolerance."""
    op = plane_operator(track, plane)
    f = np.geomspace(5.0, 20000.0, 40)
    L = track.L
    z = np.array([-3.3 * L, -L, 0.0, 0.2 * L, L / 2, 0.9 * L, 2.5 * L, 7.1 * L])
    for load_z in (0.0, L / 2, -2.2 * L):
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # the cap, handled below
            ref = transfer(op, 2 * np.pi * f, load_z, z, method="quadrature", rtol=1e-9)
        got = transfer(op, 2 * np.pi * f, load_z, z)
        assert got.kappa_points.sum() == 0
        scale = np.abs(ref.U).max(axis=(1, 2, 3))
        err = np.abs(got.U - ref.U).max(axis=(1, 2, 3)) / scale
        converged = ref.kappa_points < DEFAULT_M_MAX
        assert converged.mean() > 0.9
        assert err[converged & (f >= 50.0)].max() < 1e-9, (load_z, err.max())
        assert err[converged].max() < 1e-7, (load_z, err.max())
        assert err.max() < 1e-5
