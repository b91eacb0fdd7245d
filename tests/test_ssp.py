"""The SSP system file and two independent masters running it."""

from __future__ import annotations

import shutil
import tempfile
import zipfile
from pathlib import Path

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
    rel = _explicit_lag(sc, path, track_fmu, tmp_path, ssp.run_ssp)
    assert rel[0] < 0.25
    assert 1.6 < rel[0] / rel[1] < 2.6


def _explicit_lag(sc, path, track_fmu, tmp_path, master) -> list[float]:
    """rms difference of wheel 1's vertical force between the explicit ``master`` running
    the package and the implicit `master.run` on ``track_fmu`` and the package's vehicle,
    relative to the rms dynamic force, at 2e-5 s and 1e-5 s."""
    with zipfile.ZipFile(path) as zf:
        zf.extract("resources/TwoAxleVehicle.fmu", tmp_path)
    vfmu = tmp_path / "resources" / "TwoAxleVehicle.fmu"
    W = sc.vehicle.static_wheel_load
    rel = []
    for h in (2e-5, 1e-5):
        sch = from_mapping(dict(sc.source, step=h))
        explicit = master(path, stop_time=sch.duration, step=h, record=REC[:1])
        imp = cosim.run_fmus(sch, track_fmu, vfmu)
        f_imp = imp["force"][1 : explicit["time_s"].size + 1, 0]
        dyn = np.sqrt(np.mean((f_imp - W) ** 2))
        rel.append(np.sqrt(np.mean((explicit[REC[0]] - f_imp) ** 2)) / dyn)
    return rel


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


@pytest.fixture(scope="module")
def native_system(system, native_fmu, tmp_path_factory):
    """The `system` scenario exported with the native track and the native vehicle."""
    from vehicle_demo.native_vehicle import build_native_vehicle_fmu

    sc, _ = system
    root = tmp_path_factory.mktemp("native_ssp")
    cache = root / "cache"
    cache.mkdir()
    shutil.copy2(native_fmu, fmu_cache.track_fmu_path(sc, cache, "native"))
    build_native_vehicle_fmu(sc, fmu_cache.vehicle_fmu_path(sc, cache, "native"))
    return sc, ssp.export_ssp(sc, root / "native.ssp", cache=cache, runtime="native")


def test_ecos_runs_the_native_pair_and_converges_to_the_implicit_master(
    native_system, native_fmu, tmp_path
):
    """Ecos (a third independent master, NTNU's C++ engine through ecospy) runs the SSP
    package of the native track and vehicle. Its fixed-step explicit coupling has the
    first-order lag of the other explicit masters: against our implicit master the rms
    difference of wheel 1's vertical force is 18 % of the rms dynamic force at 2e-5 s and
    halves with the step (libcosim: 19 %; the schemes order their exchanges differently).
    Asserted as for libcosim: < 25 % at 2e-5 s and a ratio of 1.6-2.6 to 1e-5 s."""
    sc, path = native_system
    rel = _explicit_lag(sc, path, native_fmu, tmp_path, ssp.run_ecos)
    assert rel[0] < 0.25
    assert 1.6 < rel[0] / rel[1] < 2.6


@pytest.mark.parametrize("which", ["track", "vehicle"])
def test_ecos_drives_each_native_fmu_as_fmpy_does(native_system, which):
    """One native FMU alone in Ecos and in fmpy, the same inputs set before each step
    (track: varying forces; vehicle: varying rail displacements) and the outputs read after
    it: equal within 1e-12 of their scale (the same binary doing the same arithmetic; only
    the host differs). The step is the SSD's, 2e-5 s, and 1e-3 s (a host's coarse step)."""
    from ecospy import EcosSimulation, EcosSimulationStructure

    from fmu_src.fmi import FmuInstance

    sc, path = native_system
    name = {"track": "CurvedTrack", "vehicle": "TwoAxleVehicle"}[which]
    ins = [f"force_{c}" if which == "track" else f"rail_disp_{c}" for c in ssp.CH]
    outs = [f"disp_{c}" if which == "track" else f"force_{c}" for c in ssp.CH]
    _, _, starts = ssp.read_ssd(path)
    u0 = np.array([starts[which][k] for k in ins])
    with tempfile.TemporaryDirectory() as tmp:
        with zipfile.ZipFile(path) as zf:
            fmu = Path(zf.extract(f"resources/{name}.fmu", tmp))
        for h in (2e-5, 1e-3):
            n = 200
            u = u0 * (1 + 0.05 * np.sin(0.1 * np.arange(n)))[:, None]
            with EcosSimulationStructure() as ss:
                ss.add_model(which, str(fmu))
                with EcosSimulation(structure=ss, step_size=h) as sim:
                    for k, v in zip(ins, u0, strict=True):
                        sim.set_real(f"{which}::{k}", float(v))
                    assert sim.init()
                    got = []
                    for k in range(n):
                        for var, v in zip(ins, u[k], strict=True):
                            sim.set_real(f"{which}::{var}", float(v))
                        sim.step()
                        got.append([sim.get_real(f"{which}::{o}") for o in outs])
            with FmuInstance(fmu, which) as f:
                s = f.slave
                s.setupExperiment(startTime=0.0)
                s.enterInitializationMode()
                s.setReal([f.vr[k] for k in ins], u0.tolist())
                s.exitInitializationMode()
                ref = []
                for k in range(n):
                    s.setReal([f.vr[k2] for k2 in ins], u[k].tolist())
                    s.doStep(k * h, h)
                    ref.append(s.getReal([f.vr[o] for o in outs]))
            got, ref = np.array(got), np.array(ref)
            assert np.max(np.abs(got - ref)) <= 1e-12 * np.max(np.abs(ref)), h


def test_failed_export_leaves_no_package(system, tmp_path, monkeypatch):
    """An export that fails while writing (here: adding the second FMU raises ENOSPC, a
    full disk) leaves neither a package under the target name nor its staging file, and
    the error names the target; a package that existed before is kept as it was."""
    import errno

    sc, path = system
    target = tmp_path / "out.ssp"
    target.write_bytes(b"old package")
    calls = {"n": 0}
    original = zipfile.ZipFile.write

    def failing(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise OSError(errno.ENOSPC, "No space left on device")
        return original(self, *args, **kwargs)

    monkeypatch.setattr(zipfile.ZipFile, "write", failing)
    with pytest.raises(OSError, match="cannot write .*out.ssp"):
        ssp.export_ssp(sc, target, cache=path.parent / "cache")
    assert target.read_bytes() == b"old package"
    assert [p.name for p in tmp_path.iterdir()] == ["out.ssp"]
