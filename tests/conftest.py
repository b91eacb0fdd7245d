"""Shared fixtures and helpers for the curvetrack test suite."""

from __future__ import annotations

import numpy as np
import pytest

from curvetrack_core import metro_gb60


@pytest.fixture(scope="session")
def gb60():
    """The paper's Table 3 track (R = 300 m, L = 0.6 m)."""
    return metro_gb60()


def sharp_peaks(freqs: np.ndarray, mag: np.ndarray, q_min: float = 20.0) -> np.ndarray:
    """Frequencies of resonance peaks of ``mag`` sharper than quality factor ``q_min``.

    The half-power width is measured on the given grid; a peak whose -3 dB width is below
    ``f_peak / q_min`` counts as sharp.
    """
    from scipy.signal import find_peaks, peak_widths

    idx, _ = find_peaks(mag)
    if idx.size == 0:
        return np.array([])
    widths = peak_widths(mag**2, idx, rel_height=0.5)[0]  # in samples
    logf = np.log(freqs)
    dlog = np.gradient(logf)[idx]
    rel_width = widths * dlog  # ≈ Δf / f
    return freqs[idx[rel_width < 1.0 / q_min]]


def outside_bands(freqs: np.ndarray, centres: np.ndarray, rel: float) -> np.ndarray:
    """Mask of frequencies farther than ``rel`` (relative) from every centre."""
    mask = np.ones(freqs.shape, dtype=bool)
    for c in centres:
        mask &= np.abs(freqs / c - 1.0) > rel
    return mask


@pytest.fixture(scope="session")
def gb60_table(gb60):
    """Receptance table of the Table 3 track at the default contacts (mid-span and 2.5 m
    further), with its fitted rational model, built once per test session."""
    from curvetrack_core.rational import fit_table
    from curvetrack_core.table import build_table
    from fmu_src.build import default_contacts

    table = build_table(gb60, default_contacts(gb60))
    model = fit_table(table)
    return table.with_fit(model.to_dict()), model


@pytest.fixture(scope="session")
def track_fmu(gb60, gb60_table, tmp_path_factory):
    """The CurvedTrack FMU of `gb60_table`, built once per session."""
    from fmu_src.build import build_fmu

    table, _ = gb60_table
    return build_fmu(gb60, tmp_path_factory.mktemp("fmu") / "CurvedTrack.fmu", table=table)


@pytest.fixture(scope="session")
def native_fmu(gb60, gb60_table, tmp_path_factory):
    """The same model as `track_fmu` with the native (C) runtime. The native runtime is part
    of the product, so a machine without a C compiler fails here (with the build's message
    naming $CC) rather than skipping its tests."""
    from fmu_src.build import build_fmu

    table, _ = gb60_table
    return build_fmu(
        gb60, tmp_path_factory.mktemp("native") / "CurvedTrack.fmu", table=table, runtime="native"
    )


@pytest.fixture(scope="session")
def rolling_text(gb60):
    """Model file of the default rolling build for the built-in scenarios' track (Table 3,
    R = 300 m), contacts and speed (22.222 m/s), built once per session (about 70 s)."""
    from fmu_src.build import rolling_model_text
    from vehicle_demo.scenario import builtin, load

    sc = load(builtin("default"))
    assert sc.track == gb60 and sc.contact == "rolling"
    return rolling_model_text(gb60, speed=sc.speed, contacts=sc.contacts)


@pytest.fixture(scope="session")
def rolling_track_fmu(rolling_text, tmp_path_factory):
    """The pythonfmu rolling CurvedTrack of `rolling_text`."""
    from fmu_src.build import package_track

    return package_track(rolling_text, tmp_path_factory.mktemp("rolling") / "Rolling.fmu")


@pytest.fixture(scope="session")
def rolling_native_fmu(rolling_text, tmp_path_factory):
    """The native rolling CurvedTrack of `rolling_text` (same model file)."""
    from fmu_src.build import package_track

    out = tmp_path_factory.mktemp("rolling_native") / "Rolling.fmu"
    return package_track(rolling_text, out, "native")
