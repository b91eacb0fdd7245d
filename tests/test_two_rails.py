"""Both rails: a rolling two-axle vehicle on two CurvedTrack FMU instances."""

from __future__ import annotations

import numpy as np
import pytest

from vehicle_demo import cosim, fmu_cache, results
from vehicle_demo.fmu import build_vehicle_fmu
from vehicle_demo.scenario import builtin, from_mapping, load, load_transfer


def _scenario(**changes):
    data = dict(load(builtin("sinusoid")).source, rails=2, contact="fixed")
    data.update(changes)
    return from_mapping(data)


def test_rail_radii_and_initial_loads():
    sc = _scenario(duration=0.01)
    (n_out, t_out), (n_in, t_in) = sc.rail_tracks()
    assert (n_out, n_in) == ("outer", "inner")
    assert t_out.R == pytest.approx(300.0 + 0.75) and t_in.R == pytest.approx(300.0 - 0.75)
    F = sc.initial_forces()
    dQ = load_transfer(sc.lateral_load, sc.rail_distance)
    assert F[0] == pytest.approx(sc.vehicle.static_wheel_load + dQ) and F[5] == 0.0


def test_straight_symmetric_gives_equal_rail_forces(tmp_path):
    """R → ∞ without cant and the same roughness on both rails: the outer and inner rails
    carry the same forces (within 1e-4 of the dynamic amplitude; the two track instances
    are identical and the vehicle is symmetric)."""
    sc = _scenario(
        duration=0.05,
        track={"preset": "metro_gb60", "R": float("inf")},
        curve={"cant": 0.0, "rail_distance": 1.5},
    )
    assert sc.lateral_load == 0.0
    cache = tmp_path / "cache"
    tracks = fmu_cache.track_fmus_for(sc, cache)
    res = cosim.run_fmus(sc, tracks, build_vehicle_fmu(sc, tmp_path / "v.fmu"))
    F = res["force"]
    amp = np.max(np.abs(F[:, 0] - sc.vehicle.static_wheel_load))
    assert amp > 1e3
    assert np.max(np.abs(F[:, :4] - F[:, 4:])) < 1e-4 * amp


def test_cant_deficiency_raises_outer_load(tmp_path):
    """Without roughness, in the 300 m curve at 80 km/h with 120 mm cant, the outer wheels
    carry W + ΔQ and the inner W − ΔQ with ΔQ = Y_axle h_cg / s, Y_axle = 2 W a_u / g
    (within 0.5 %), the outer rail also carrying the quasi-static lateral load. (The
    load transfer comes from the vehicle; each rail has its own track FMU, R ± s/2.)"""
    sc = _scenario(duration=0.05, roughness={"type": "none"})
    tracks = fmu_cache.track_fmus_for(sc, tmp_path / "cache")
    res = cosim.run_fmus(sc, tracks, build_vehicle_fmu(sc, tmp_path / "v.fmu"))
    W = sc.vehicle.static_wheel_load
    dQ = load_transfer(sc.lateral_load, sc.rail_distance)
    assert dQ > 0.1 * W
    F = res["force"]
    assert np.all(np.abs(F[:, [0, 2]] - (W + dQ)) < 0.005 * dQ)
    assert np.all(np.abs(F[:, [4, 6]] - (W - dQ)) < 0.005 * dQ)
    assert np.all(np.abs(F[:, [1, 3]] - sc.lateral_load) < 1e-3 * sc.lateral_load)
    results.write_results(sc, res, tmp_path / "out")
    header = (tmp_path / "out" / "forces.csv").read_text().splitlines()[1]
    assert "force_outer_vertical_1_N" in header and "force_inner_lateral_2_N" in header
