"""The SSP system file and two independent masters running it."""

from __future__ import annotations

import shutil
import zipfile

import numpy as np
import pytest

from vehicle_demo import cosim, fmu_cache, ssp
from vehicle_demo.scenario import builtin, from_mapping, load

REC = [
    ("vehicle", "force_vertical_1"),
    ("vehicle", "force_vertical_2"),
    ("vehicle", "force_lateral_1"),
    ("vehicle", "force_lateral_2"),
]


@pytest.fixture(scope="module")
def system(tmp_path_factory, track_fmu):
    root = tmp_path_factory.mktemp("ssp")
    sc = from_mapping(
        dict(
            load(builtin("dipped_joint")).source,
            contact="fixed",
            duration=0.1,
            roughness={"type": "dipped_joint", "depth": 0.001, "length": 0.5, "position": 0.5},
        )
    )
    cache = root / "cache"
    cache.mkdir()
    shutil.copy2(track_fmu, fmu_cache.track_fmu_path(sc, cache))
    return sc, ssp.export_ssp(sc, root / "system.ssp", cache=cache)


def test_package_content(system):
    sc, path = system
    comps, conns, starts = ssp.read_ssd(path)
    assert set(comps) == {"track", "vehicle"} and len(conns) == 8
    assert starts["track"]["force_vertical_1"] == pytest.approx(sc.vehicle.static_wheel_load)
    with zipfile.ZipFile(path) as zf:
        assert {
            "SystemStructure.ssd",
            "resources/CurvedTrack.fmu",
            "resources/TwoAxleVehicle.fmu",
        } <= set(zf.namelist())


def test_two_masters_agree(system):
    """Our SSP master and libcosim's SSP loader, both with explicit fixed-step coupling at
    the same step, give the same contact forces within 1 % rms (of the rms dynamic force;
    in practice within 1e-6), starting from static equilibrium (first force = static
    load within 0.1 %)."""
    sc, path = system
    ours = ssp.run_ssp(path, stop_time=sc.duration, step=sc.step, record=REC)
    lib = ssp.run_libcosim(path, stop_time=sc.duration, step=sc.step, record=REC)
    W = sc.vehicle.static_wheel_load
    for key in REC[:2]:
        dyn = np.sqrt(np.mean((ours[key] - W) ** 2))
        assert dyn > 1e3
        assert np.sqrt(np.mean((ours[key] - lib[key]) ** 2)) < 0.01 * dyn
        assert abs(lib[key][0] / W - 1) < 1e-3 and abs(ours[key][0] / W - 1) < 1e-3


def test_native_track_in_the_package_and_the_step_in_the_ssd(system, native_fmu, tmp_path):
    """The export can carry the native CurvedTrack; the SSD states the step, so libcosim
    runs the package without being given one (it used to crash then). Same master, same
    model: the forces equal those of the pythonfmu package run by libcosim within 1e-9
    relative (the two runtimes agree to ~1e-14)."""
    sc, path = system
    assert ssp.ssd_step(path) == sc.step
    cache = tmp_path / "cache"
    cache.mkdir()
    shutil.copy2(native_fmu, fmu_cache.track_fmu_path(sc, cache, "native"))
    shutil.copy2(fmu_cache.vehicle_fmu_for(sc, path.parent / "cache"), cache)
    native = ssp.export_ssp(sc, tmp_path / "native.ssp", cache=cache, runtime="native")
    with zipfile.ZipFile(native) as zf:
        assert any(
            n.startswith("sources/")
            for n in zipfile.ZipFile(zf.open("resources/CurvedTrack.fmu")).namelist()
        )
    lib = ssp.run_libcosim(native, stop_time=sc.duration, record=REC)
    ref = ssp.run_libcosim(path, stop_time=sc.duration, record=REC)
    for key in REC:
        scale = np.max(np.abs(ref[key]))
        assert np.max(np.abs(lib[key] - ref[key])) <= 1e-9 * scale


def test_explicit_coupling_converges_to_the_implicit_master(system, track_fmu, tmp_path):
    """The explicit (SSP) coupling lags the implicit contact solve of `master.run` by one
    step, a first-order error: on the dipped joint the rms difference is about 19 % of the
    rms dynamic force at 2e-5 s and halves with the step (the implicit result itself moves
    by < 0.01 % between these steps). Asserted: < 25 % at 2e-5 s and a ratio of 1.6–2.6
    between 2e-5 s and 1e-5 s."""
    sc, path = system
    with zipfile.ZipFile(path) as zf:
        zf.extract("resources/TwoAxleVehicle.fmu", tmp_path)
    vfmu = tmp_path / "resources" / "TwoAxleVehicle.fmu"
    W = sc.vehicle.static_wheel_load
    rel = []
    for h in (2e-5, 1e-5):
        sch = from_mapping(dict(sc.source, step=h))
        ours = ssp.run_ssp(path, stop_time=sch.duration, step=h, record=REC[:1])
        imp = cosim.run_fmus(sch, track_fmu, vfmu)
        f_imp = imp["force"][1 : ours["time_s"].size + 1, 0]
        dyn = np.sqrt(np.mean((f_imp - W) ** 2))
        rel.append(np.sqrt(np.mean((ours[REC[0]] - f_imp) ** 2)) / dyn)
    assert rel[0] < 0.25
    assert 1.6 < rel[0] / rel[1] < 2.6


def test_missing_fmu_is_named(system, tmp_path):
    _, path = system
    broken = tmp_path / "broken.ssp"
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(broken, "w") as dst:
        for item in src.namelist():
            if item != "resources/TwoAxleVehicle.fmu":
                dst.writestr(item, src.read(item))
    with pytest.raises(ValueError, match="missing FMU 'resources/TwoAxleVehicle.fmu'"):
        ssp.read_ssd(broken)
    with pytest.raises(ValueError, match="missing FMU"):
        ssp.run_libcosim(broken, stop_time=0.001, step=2e-5, record=[])
