"""Periodic solver against an independent direct finite-element model of a long rail.

`curvetrack_core.direct` discretises the same curved Timoshenko beam with quadratic
elements on 241 spans (absorbing ends) and solves it directly; it shares no solver code
with the Floquet method. Its mesh error falls as h⁴, so the reference is the Richardson
extrapolation of 16 and 24 elements per span, which removes that term; the remaining
reference error is below 0.1 % over 20 Hz–3 kHz (0.9 % → 0.28 % from 24 to 32 elements at
the worst transfer dip). The periodic solver must agree within 0.5 % in |H| outside ±2 %
bands around sharp resonance peaks (where a 0.1 % frequency shift alone changes |H| by
more than that), and the sharp peak frequencies within 1 %.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import outside_bands, sharp_peaks

from curvetrack_core import ballasted_60e1, kostovasilis, metro_gb60, receptance
from curvetrack_core.beam import plane_operator
from curvetrack_core.direct import DirectRail, cell_floquet_multipliers, richardson_receptances
from curvetrack_core.periodic import floquet_multipliers

FREQS = np.geomspace(20.0, 3000.0, 120)
TOL = 0.005
# The default suite checks the paper's radius; the straight limit and the tightest curve
# (about 26 s each: two direct models per load) run in the slow suite, and the Floquet
# multipliers below check every curvature cheaply.
RADII = [
    pytest.param(np.inf, marks=pytest.mark.slow),
    300.0,
    pytest.param(20.0, marks=pytest.mark.slow),
]


@pytest.fixture(scope="module", params=RADII, ids=lambda r: f"R={r:g}")
def reference(request, gb60):
    track = gb60.replace(R=request.param)
    L = track.L
    loads = [L / 2, 0.0]
    zs = [L / 2, 0.0, L / 2 + 4 * L]
    fe = {
        load: richardson_receptances(track, FREQS, load=load, load_z=loads, z=zs)
        for load in ("vertical", "lateral")
    }
    return track, loads, zs, fe


CASES = [
    # (load index, response index): mid-span point, mid-span → fastener, mid-span → 4 spans
    # away, and the point receptance above a fastener.
    (0, 0),
    (0, 1),
    (0, 2),
    (1, 1),
]


@pytest.mark.parametrize("load", ["vertical", "lateral"])
@pytest.mark.parametrize("response", ["vertical", "lateral"])
def test_receptance_matches_direct_model(reference, load, response):
    track, loads, zs, fe = reference
    if np.isinf(track.R) and load != response:
        # Straight track: the planes and the twist decouple, in both models.
        for j, i in CASES:
            H = receptance(track, FREQS, load=load, load_z=loads[j], z=zs[i], response=response)
            assert np.all(H == 0) and np.all(fe[load][response][:, j, i] == 0)
        return
    for j, i in CASES:
        H = receptance(track, FREQS, load=load, load_z=loads[j], z=zs[i], response=response)[:, 0]
        Href = fe[load][response][:, j, i]
        peaks = sharp_peaks(FREQS, np.abs(H))
        keep = outside_bands(FREQS, peaks, 0.02)
        err = np.abs(np.abs(H[keep]) / np.abs(Href[keep]) - 1.0)
        where = FREQS[keep][np.argmax(err)]
        assert err.max() < TOL, (
            f"load {load} at {loads[j]} m, {response} at {zs[i]} m: "
            f"{100 * err.max():.3f} % at {where:.0f} Hz"
        )


@pytest.mark.parametrize("load, response", [("vertical", "vertical"), ("lateral", "lateral")])
def test_peak_frequencies_match_direct_model(reference, load, response):
    """Sharp peaks of the point receptance at mid-span lie within 1 % of the direct model's.

    Peaks are located on a fine local grid (0.05 % steps) around each coarse peak.
    """
    track, loads, zs, fe = reference
    H = receptance(track, FREQS, load=load, load_z=loads[0], z=zs[0], response=response)[:, 0]
    peaks = sharp_peaks(FREQS, np.abs(H))
    assert peaks.size >= 1
    for fp in peaks:
        fine = fp * (1 + np.linspace(-0.03, 0.03, 121))
        Hp = receptance(track, fine, load=load, load_z=loads[0], z=zs[0], response=response)
        rail = DirectRail(track, elements_per_span=24)
        Hd = rail.receptance(fine, load=load, load_z=loads[0], z=[zs[0]], response=response)
        fp_p = fine[np.argmax(np.abs(Hp[:, 0]))]
        fp_d = fine[np.argmax(np.abs(Hd[:, 0]))]
        assert abs(fp_p / fp_d - 1) < 0.01, f"peak {fp_p:.1f} Hz vs direct {fp_d:.1f} Hz"


@pytest.mark.parametrize(
    "track",
    [metro_gb60(), metro_gb60(R=15.0), kostovasilis(), ballasted_60e1(R=150.0)],
    ids=["gb60", "gb60-R15", "kostovasilis", "ballasted-R150"],
)
@pytest.mark.parametrize("plane", ["inplane", "outofplane"])
def test_floquet_multipliers_match_the_finite_element_cell(track, plane):
    """The Floquet multipliers that the default solver takes its residues at (from the
    lattice sums' determinant) against Mead's cell method on the finite-element span
    (`direct.cell_floquet_multipliers`; on the ballasted track the sleeper's DOFs are
    eliminated by their own Schur complement), 5 Hz to 5 kHz. They share no code. The
    finite-element error falls as h⁴: from 32 to 64 elements per span it must drop at
    least 8-fold (16 in theory), towards our multipliers. The Richardson extrapolation of
    the two must then lie within 1e-4 of them (at most 6e-5 seen)."""
    f = np.geomspace(5.0, 5000.0, 25)
    ours = floquet_multipliers(plane_operator(track, plane), 2 * np.pi * f)

    def cell(ne):
        lam = cell_floquet_multipliers(track, plane, f, elements_per_span=ne)
        nearest = np.abs(ours[:, :, None] - lam[:, None, :]).argmin(axis=2)
        return np.take_along_axis(lam, nearest, axis=1)

    coarse, fine = cell(32), cell(64)
    e_coarse, e_fine = np.abs(coarse - ours).max(), np.abs(fine - ours).max()
    assert e_fine < e_coarse / 8
    assert np.abs((16 * fine - coarse) / 15 - ours).max() < 1e-4
    assert np.all(np.abs(ours) < 1.0)


@pytest.mark.parametrize("meshes", [(24, 16), (0, 24), (16, 16)])
def test_richardson_meshes_are_checked(gb60, meshes):
    """The extrapolation needs a coarse and a finer mesh: anything else is refused naming
    ``meshes`` and the rule, before a direct model is built."""
    with pytest.raises(ValueError, match=r"meshes must be \(coarse, fine\).*0 < coarse < fine"):
        richardson_receptances(gb60, [100.0], load="vertical", load_z=0.3, z=[0.3], meshes=meshes)
