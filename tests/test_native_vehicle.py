"""The native (C) TwoAxleVehicle FMU: the same numbers as the pythonfmu vehicle, a plain C
host and the sanitizers, bad input and FMU state, and the all-native co-simulation."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from native_host import SANITIZE, compile_host, run_host, sanitizer_env, unpack

from curvetrack_core.channels import rail_channel_names
from fmu_src import native_build
from fmu_src.fmi import FmuInstance
from vehicle_demo import cosim
from vehicle_demo.fmu import build_vehicle_fmu
from vehicle_demo.native_vehicle import VEHICLE_RUNTIME, build_native_vehicle_fmu
from vehicle_demo.scenario import builtin, from_mapping, load

#: Every roughness type, and the vehicle on both rails.
SCENARIOS = {
    "random": ("default", {}),
    "sinusoid": ("sinusoid", {}),
    "dipped_joint": ("dipped_joint", {}),
    "smooth": ("smooth_rail", {}),
    "two_rails": ("default", {"rails": 2}),
}


def _scenario(name, **changes):
    base, extra = SCENARIOS[name]
    data = dict(load(builtin(base)).source)
    data.update(extra, **changes)
    return from_mapping(data)


@pytest.fixture(scope="module")
def vehicle_pair(tmp_path_factory):
    """(pythonfmu FMU, native FMU) of a scenario name, built once per module."""
    root = tmp_path_factory.mktemp("vehicles")
    built = {}

    def get(name):
        if name not in built:
            sc = _scenario(name)
            built[name] = (
                build_vehicle_fmu(sc, root / f"{name}_py.fmu"),
                build_native_vehicle_fmu(sc, root / f"{name}_c.fmu"),
            )
        return built[name]

    return get


def _inputs(k: int, n: int) -> list[float]:
    """The host's input signal (tests/native/host.c) at step k, scale 1e-9: rail
    displacements (m) of ``n`` channels (the pattern repeats per rail)."""
    u = []
    for _rail in range(n // 4):
        for i in range(2):
            u += [
                1e-9 * (6e4 + 5e3 * math.sin(0.01 * k * (i + 1))),
                1e-9 * (1e4 + 1e3 * math.cos(0.013 * k * (i + 1))),
            ]
    return u


def _drive(fmu, n: int, steps: int, h: float = 2e-5) -> np.ndarray:
    """Every output of the vehicle FMU driven open-loop by `_inputs`, one row per step."""
    chans = rail_channel_names(n // 4)
    with FmuInstance(fmu, "drive", logging=False) as f:
        s, vr = f.slave, f.vr
        ins = [vr[f"rail_disp_{c}"] for c in chans]
        outs = [v.valueReference for v in f.md.modelVariables if v.causality == "output"]
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setReal(ins, [6e-5, 1.1e-5] * (n // 2))
        s.exitInitializationMode()
        rows = []
        for k in range(steps):
            s.setReal(ins, _inputs(k, n))
            rows.append(s.getReal(outs))
            s.doStep(k * h, h)
    return np.array(rows)


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_native_vehicle_equals_python_vehicle(vehicle_pair, name):
    """Driven by the same rail displacements, every output (forces, their derivatives,
    wheel displacements, roughness) of the native vehicle equals the pythonfmu vehicle's to
    1e-12 of its scale, for every roughness type and on both rails. The C code performs the
    Python code's floating-point operations in the same order (compiled with
    -ffp-contract=off, so no fused multiply-adds), and the random roughness is shipped as
    the very samples the Python profile interpolates; 1e-12 leaves room only for a libm that
    rounds sin/pow differently in the last bit."""
    py, c = vehicle_pair(name)
    n = 8 if name == "two_rails" else 4
    a, b = _drive(py, n, 3000), _drive(c, n, 3000)
    scale = np.maximum(np.abs(a).max(axis=0), 1e-30)
    assert np.max(np.abs(a - b) / scale) <= 1e-12
    assert np.ptp(a[:, 0]) > 1.0  # the forces do vary: the comparison is not trivial


def test_plain_c_host_equals_python_vehicle(vehicle_pair, tmp_path):
    """The plain C host (libc/libdl only) runs the native vehicle for 20000 steps, exits 0,
    and its contact forces equal the pythonfmu vehicle's for the same inputs to 1e-12 of
    their scale (same operations, see above)."""
    py, c = vehicle_pair("random")
    d, guid = unpack(c, tmp_path / "unzipped")
    plat, ext = native_build.platform_dir()
    lib = d / "binaries" / plat / f"TwoAxleVehicle{ext}"
    steps, every = 20_000, 500
    res = run_host(compile_host(tmp_path), lib, d, guid, steps, every, "run", "1e-9")
    assert res.returncode == 0, res.stderr
    got = np.loadtxt(res.stdout.splitlines())
    ref = _drive(py, 4, steps)[::every, :4]
    assert got.shape == (steps // every, 5)
    scale = np.abs(ref).max(axis=0)
    assert np.max(np.abs(got[:, 1:] - ref) / scale) <= 1e-12


def test_host_under_address_and_undefined_sanitizers(vehicle_pair, tmp_path):
    """Host and vehicle runtime built with -fsanitize=address,undefined: refused inputs,
    FMU state round trips, a second instance and reset run with no sanitizer report."""
    _, c = vehicle_pair("two_rails")
    d, guid = unpack(c, tmp_path / "unzipped")
    lib = native_build.compile_runtime(
        tmp_path / "v_asan.so", VEHICLE_RUNTIME, extra_flags=SANITIZE
    )
    exe = compile_host(tmp_path, SANITIZE)
    res = run_host(exe, lib, d, guid, 2000, 500, "exercise", "1e-9", env=sanitizer_env())
    assert res.returncode == 0, res.stderr[-3000:]
    assert "runtime error" not in res.stderr and "AddressSanitizer" not in res.stderr


def test_bad_input_state_and_end_of_profile(vehicle_pair):
    """Through fmpy: a NaN rail displacement is refused with a message naming the input and
    changes nothing; h <= 0 is discarded; a set FMU state restores the outputs exactly;
    stepping past the end of the synthesised roughness is refused with the reason and
    leaves the instance as it was."""
    from fmpy.fmi1 import FMICallException

    _, fmu = vehicle_pair("random")
    with FmuInstance(fmu, "native_vehicle_bad") as f:
        s, vr = f.slave, f.vr
        ins = [vr[f"rail_disp_{c}"] for c in rail_channel_names(1)]
        force = [vr["force_vertical_1"], vr["force_lateral_2"]]
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setReal(ins, [6e-5, 1e-5, 6e-5, 1e-5])
        s.exitInitializationMode()
        s.doStep(0.0, 2e-5)
        before = s.getReal(force)
        for _ in range(5):
            with pytest.raises(FMICallException):
                s.setReal(ins, [6.1e-5, float("nan"), 6e-5, 1e-5])
            with pytest.raises(FMICallException):
                s.setReal([vr["speed_m_per_s"]], [10.0])
            with pytest.raises(FMICallException):
                s.doStep(2e-5, 0.0)
        assert "rail_disp_lateral_1" in " ".join(f.messages)
        assert s.getReal(force) == before
        state = s.getFMUstate()
        s.setReal(ins, [6.5e-5, 1e-5, 6e-5, 1e-5])
        s.doStep(2e-5, 2e-5)
        moved = s.getReal(force)
        s.setFMUstate(state)
        assert s.getReal(force) == before
        s.setReal(ins, [6.5e-5, 1e-5, 6e-5, 1e-5])
        s.doStep(2e-5, 2e-5)
        assert s.getReal(force) == moved
        s.freeFMUstate(state)
        # One step of 10 s runs the wheels off the synthesised profile.
        with pytest.raises(FMICallException):
            s.doStep(4e-5, 10.0)
        assert "outside the synthesised roughness profile" in f.last_message()
        assert s.getReal(force) == moved
        s.doStep(4e-5, 2e-5)  # still usable


def test_vehicle_model_exchange_matches_cosimulation(vehicle_pair):
    """The native vehicle in model exchange (its 14 states integrated by fmpy's CVode at
    rtol 1e-8, the roughness taken at the integrator's time) on a rigid rail under the
    444 Hz corrugation gives wheel 1's vertical force of its co-simulation (Runge–Kutta at
    2e-5 s, 1 substep) within 0.5 % of the force's dynamic amplitude (rms): both are
    accurate integrations of one ODE; what differs is RK4's error at |λ h| ≈ 0.06 and
    CVode's tolerance. The model exchange description lists the states and derivatives."""
    from fmpy import read_model_description, simulate_fmu

    _, fmu = vehicle_pair("sinusoid")
    md = read_model_description(fmu)
    assert md.modelExchange is not None and len(md.derivatives) == 14
    out = ["force_vertical_1"]
    cs = simulate_fmu(str(fmu), stop_time=0.05, output_interval=2e-5, output=out)
    me = simulate_fmu(
        str(fmu),
        fmi_type="ModelExchange",
        solver="CVode",
        relative_tolerance=1e-8,
        stop_time=0.05,
        output_interval=2e-5,
        output=out,
    )
    f_cs, f_me = cs["force_vertical_1"], me["force_vertical_1"]
    n = min(f_cs.size, f_me.size)
    dyn = np.std(f_cs)
    assert dyn > 1e3
    assert np.sqrt(np.mean((f_me[:n] - f_cs[:n]) ** 2)) <= 5e-3 * dyn


def test_all_native_cosimulation_equals_pythonfmu(
    rolling_track_fmu, rolling_native_fmu, vehicle_pair
):
    """What ``curvetrack demo --runtime native`` runs on the default rolling contacts
    (native track and vehicle) gives the contact forces of the pythonfmu FMUs within 1e-9
    of the static wheel load: the vehicles agree exactly (above) and the track runtimes to
    1e-12 relative (test_native, test_rolling), which the contact loop carries into the
    forces."""
    sc = dataclasses.replace(_scenario("sinusoid"), duration=0.02)
    assert sc.contact == "rolling"
    py_v, c_v = vehicle_pair("sinusoid")
    a = cosim.run_fmus(sc, rolling_track_fmu, py_v)
    b = cosim.run_fmus(sc, rolling_native_fmu, c_v)
    assert np.max(np.abs(a["force"] - b["force"])) <= 1e-9 * sc.vehicle.static_wheel_load
    assert np.array_equal(a["iterations"], b["iterations"])


def _exported(lib) -> set[str]:
    import subprocess

    out = subprocess.run(
        ["nm", "-D", "--defined-only", str(lib)], check=True, capture_output=True, text=True
    ).stdout
    return {line.split()[-1] for line in out.splitlines() if line.split()[1:2] == ["T"]}


def test_native_binaries_export_only_fmi2_functions(vehicle_pair, native_fmu, tmp_path):
    """Both native binaries export exactly the FMI 2.0 functions (`nm -D`): their internal
    functions (the shared plumbing's fm_* and sf_*, the models' ct_* and vm_*) stay
    private, so a host cannot bind one FMU's internals into the other."""
    for fmu in (vehicle_pair("random")[1], native_fmu):
        lib = next(unpack(fmu, tmp_path / fmu.stem)[0].rglob("*.so"))
        names = _exported(lib)
        assert names and all(n.startswith("fmi2") for n in names), sorted(names)
        assert {"fmi2Instantiate", "fmi2DoStep", "fmi2GetReal"} <= names


def test_track_loaded_rtld_global_does_not_capture_the_vehicle(vehicle_pair, native_fmu, tmp_path):
    """A host that loads the native track's binary with RTLD_GLOBAL and then the native
    vehicle (as some C hosts do) gets a working vehicle: with the internals exported the
    vehicle's calls bound to the track's functions and its instantiation failed reading the
    track's resource. Run in a child process so that the global binding cannot leak into
    the test process."""
    import subprocess
    import sys
    import textwrap

    track_dir, _ = unpack(native_fmu, tmp_path / "track")
    vehicle_dir, _ = unpack(vehicle_pair("random")[1], tmp_path / "vehicle")
    code = textwrap.dedent(
        f"""
        import ctypes
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Slave
        lib = next(__import__("pathlib").Path({str(track_dir)!r}).rglob("*.so"))
        ctypes.CDLL(str(lib), mode=ctypes.RTLD_GLOBAL)
        md = read_model_description({str(vehicle_dir)!r})
        s = FMU2Slave(guid=md.guid, unzipDirectory={str(vehicle_dir)!r},
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="v")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        s.doStep(0.0, 2e-5)
        print("ok", s.getReal([4])[0])
        s.terminate()
        s.freeInstance()
        """
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0 and res.stdout.startswith("ok"), res.stdout + res.stderr
