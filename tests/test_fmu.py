"""The CurvedTrack FMU: accuracy against the table, FMI behaviour, interop and bad input."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from fmu_src.accuracy import harmonic_response
from fmu_src.description import TRACK_STEP

CHANNELS = ["vertical_1", "lateral_1", "vertical_2", "lateral_2"]


class Track:
    """A CurvedTrack instance driven through fmpy's low-level FMU2Slave."""

    def __init__(
        self,
        fmu: Path,
        name: str = "track",
        unzip: str | None = None,
        forces=None,
        equilibrium: bool = True,
    ):
        self.md = read_model_description(fmu)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self._own_unzip = unzip is None  # extracted here, so removed by close()
        self.unzip = unzip or extract(fmu)
        self.slave = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=self.unzip,
            modelIdentifier="CurvedTrack",
            instanceName=name,
        )
        self.slave.instantiate(loggingOn=True)
        self.init(forces, equilibrium)
        self.inputs = [self.vr[f"force_{c}"] for c in CHANNELS]
        self.disp = [self.vr[f"disp_{c}"] for c in CHANNELS]
        self.vel = [self.vr[f"vel_{c}"] for c in CHANNELS]
        self.comp = [self.vr[f"compliance_{a}__{b}"] for a in CHANNELS for b in CHANNELS]

    def init(self, forces=None, equilibrium=True):
        s = self.slave
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setBoolean([self.vr["start_in_equilibrium"]], [equilibrium])
        if forces is not None:
            s.setReal([self.vr[f"force_{c}"] for c in CHANNELS], list(forces))
        s.exitInitializationMode()
        self.t = 0.0  # s, the next communication point

    def run(self, forces: np.ndarray, h: float) -> np.ndarray:
        """Protocol: set forces at t_k, read displacements at t_k, doStep(t_k, h)."""
        out = np.empty_like(forces)
        s = self.slave
        t0 = self.t
        for k, u in enumerate(forces):
            s.setReal(self.inputs, u.tolist())
            out[k] = s.getReal(self.disp)
            s.doStep(currentCommunicationPoint=t0 + k * h, communicationStepSize=h)
        self.t = t0 + len(forces) * h
        return out

    def close(self):
        self.slave.terminate()
        self.slave.freeInstance()
        if self._own_unzip:
            shutil.rmtree(self.unzip, ignore_errors=True)


def _table_at(table, f0):
    k = np.argmin(np.abs(table.freqs - f0))
    return table.freqs[k], table.H[k]


_ACCURACY_CASES = {
    "2e-5s-to-2kHz": (2e-5, [20.0, 60.0, 200.0, 555.0, 640.0, 1100.0, 2000.0], 0.02, 2.0),
    "2e-5s-to-4kHz": (2e-5, [3000.0, 4000.0], 0.05, 5.0),
    "1e-4s-to-500Hz": (1e-4, [50.0, 200.0, 500.0], 0.02, None),
    "1e-3s-to-50Hz": (1e-3, [20.0, 50.0], 0.02, None),
}


def _accuracy_params():
    """Every case in both runtimes; the pythonfmu runtime's 2e-5 s cases (36 s of Python
    stepping) run in the slow suite: its outputs equal the native runtime's to 1e-12
    (tests/test_native.py), so the default suite's native cases already bound them."""
    for runtime in ("pythonfmu", "native"):
        for name, case in _ACCURACY_CASES.items():
            slow = runtime == "pythonfmu" and case[0] == 2e-5
            yield pytest.param(
                runtime, *case, id=f"{runtime}-{name}", marks=[pytest.mark.slow] if slow else []
            )


@pytest.mark.parametrize("runtime, h, freqs, amp_tol, deg_tol", list(_accuracy_params()))
def test_harmonic_steady_state_matches_table(
    runtime, request, gb60_table, h, freqs, amp_tol, deg_tol
):
    """The README's harmonic accuracy table, for both runtimes. Point terms (v1←v1,
    l1←l1) within the amplitude/phase tolerances of the issue.
    Transfer and cross terms (to the other contact and the other direction) are judged on
    the scale √(|H_ii||H_jj|), as in the fit criterion, since a transfer term can be much
    smaller than the point terms it couples. Discretisation: the first-order hold
    attenuates a harmonic by ≈ (ωh)²/12 (0.5 % at 2 kHz, 2 % at 4 kHz for h = 2e-5 s; 0.8 %
    at 50 Hz for 1e-3 s) with no phase error; the model adds ≤ 1 %."""
    track_fmu = request.getfixturevalue("track_fmu" if runtime == "pythonfmu" else "native_fmu")
    table, _ = gb60_table
    d = np.abs(np.einsum("fii->fi", table.H))
    for f_target in freqs:
        f0, H = _table_at(table, f_target)
        scale_row = np.sqrt(d[np.argmin(np.abs(table.freqs - f0))])
        for ch in (0, 1):
            got = harmonic_response(track_fmu, ch, f0, h)
            ref = H[:, ch]
            amp = abs(abs(got[ch]) / abs(ref[ch]) - 1)
            assert amp < amp_tol, f"{f0:.0f} Hz point {CHANNELS[ch]}: {100 * amp:.2f} %"
            if deg_tol is not None:
                deg = abs(np.degrees(np.angle(got[ch] / ref[ch])))
                assert deg < deg_tol, f"{f0:.0f} Hz point {CHANNELS[ch]}: {deg:.2f}°"
            for i in range(4):
                if i == ch:
                    continue
                err = abs(got[i] - ref[i]) / (scale_row[i] * scale_row[ch])
                assert err < amp_tol, f"{f0:.0f} Hz {CHANNELS[i]}<-{CHANNELS[ch]}: {err:.3g}"


def test_static_start_and_signs(track_fmu, gb60_table):
    """Start in equilibrium under 50 kN down and 10 kN outward on wheel 1: displacements
    equal static compliance × force (0.5 %), positive for the loaded directions, and stay
    there under constant force."""
    table, _ = gb60_table
    u = np.array([50e3, 10e3, 0.0, 0.0])
    tr = Track(track_fmu, forces=u)
    y = tr.run(np.tile(u, (200, 1)), 2e-5)
    tr.close()
    expected = table.static @ u
    assert np.all(np.abs(y - expected) <= 0.005 * np.abs(expected[:2]).max())
    assert y[0, 0] > 0 and y[0, 1] > 0


def test_compliance_output_is_the_feedthrough(track_fmu):
    """The compliance outputs equal ∂disp/∂force at the same communication point, by finite
    differences with FMU state rollback (after a step, so the pending interval counts)."""
    tr = Track(track_fmu, forces=[50e3, 0, 50e3, 0])
    rng = np.random.default_rng(1)
    tr.run(50e3 + 1e3 * rng.standard_normal((50, 4)), 2e-5)
    s = tr.slave
    base = np.array([50e3, 1e3, 49e3, -2e3])
    s.setReal(tr.inputs, base.tolist())
    C = np.array(s.getReal(tr.comp)).reshape(4, 4)
    y0 = np.array(s.getReal(tr.disp))
    for j in range(4):
        u = base.copy()
        u[j] += 100.0
        s.setReal(tr.inputs, u.tolist())
        fd = (np.array(s.getReal(tr.disp)) - y0) / 100.0
        assert np.allclose(fd, C[:, j], rtol=1e-6, atol=1e-9 * np.abs(C).max())
    assert np.all(np.diag(C) > 0)
    tr.close()


@pytest.fixture(params=["pythonfmu", "native"])
def either_fmu(request):
    """The session's CurvedTrack FMU in each runtime."""
    return request.getfixturevalue("track_fmu" if request.param == "pythonfmu" else "native_fmu")


def test_fmpy_validate_and_fmutool_check(either_fmu):
    """fmpy's validator and fmutool's conformity and semantic checks report nothing."""
    track_fmu = either_fmu
    assert validate_fmu(str(track_fmu)) == []
    exe = Path(sys.executable).parent / "fmutool"
    proc = subprocess.run(
        [str(exe), "-input", str(track_fmu), "-check"], capture_output=True, text=True
    )
    text = proc.stdout + proc.stderr
    assert proc.returncode == 0, text
    assert "compliant with FMI-2.0" in text and "No semantic error" in text
    assert "ERROR" not in text


def test_description_units_and_experiment(either_fmu):
    """Both runtimes: every Real but the pure numbers (the pole count and the track's
    shear and loss factors, described ``[-]``) has the unit its description states,
    declared in UnitDefinitions; the default experiment has the recommended step; the
    build parameters, the track's fields among them, are calculated parameters (no tool
    offers to edit them); the outputs are the 4 + 4 + 16 documented ones."""
    md = read_model_description(either_fmu)
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    assert len(outputs) == 4 + 4 + 16
    declared = {u.name for u in md.unitDefinitions}
    track = [v for v in md.modelVariables if v.name.startswith("track_")]
    assert {v.name for v in track} >= {"track_E", "track_kv", "track_ms", "track_kbv"}
    assert all(v.causality == "calculatedParameter" for v in track)
    for v in md.modelVariables:
        if v.type != "Real" or "[-]" in v.description:
            assert v.type != "Real" or v.unit is None, v.name
            continue
        assert v.unit and f"[{v.unit}]" in v.description, v.name
        assert v.unit in declared
    assert float(md.defaultExperiment.stepSize) == TRACK_STEP
    build = [v for v in md.modelVariables if v.name.endswith("_m") or v.name == "fit_order"]
    assert len(build) == 5 and all(v.causality == "calculatedParameter" for v in build)
    assert md.coSimulation.modelIdentifier == "CurvedTrack"
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate


def test_fit_order_is_an_integer(either_fmu):
    """fit_order, a count, is an Integer calculated parameter in both runtimes (it was a
    Real without a unit): fmi2GetInteger gives the model file's pole count, fmi2GetReal
    refuses its value reference, and fmi2SetInteger is refused (fmi2Error natively; a
    logged refusal and a Discarded next step in pythonfmu) and changes nothing."""
    from fmpy.fmi1 import FMICallException

    from fmu_src.build import read_fmu_model
    from fmu_src.fmi import FmuInstance

    md = read_model_description(either_fmu)
    (var,) = [v for v in md.modelVariables if v.name == "fit_order"]
    assert var.type == "Integer" and var.causality == "calculatedParameter"
    poles = read_fmu_model(either_fmu)["fit_order"]
    assert isinstance(poles, int) and poles > 0
    with FmuInstance(either_fmu, "fit_order") as f:
        s = f.slave
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        assert s.getInteger([var.valueReference]) == [poles]
        try:
            s.setInteger([var.valueReference], [poles + 1])
        except FMICallException:
            pass
        assert "fixed by the build" in f.last_message()
        assert s.getInteger([var.valueReference]) == [poles]
        if "native" in str(either_fmu):
            with pytest.raises(FMICallException):
                s.getReal([var.valueReference])


def test_libcosim_gives_the_same_outputs(either_fmu):
    """libcosim (C++ master on FMI Library) and fmpy, same input sequence and the same
    order of calls (set inputs, doStep, read outputs): outputs agree within 1e-12 (the same
    binary doing the same arithmetic; only the host differs)."""
    track_fmu = either_fmu
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    h, n = 2e-5, 400
    t = np.arange(n) * h
    u = np.column_stack(
        [
            5e4 + 3e3 * np.sin(2 * np.pi * 300 * t),
            1e3 * np.cos(2 * np.pi * 170 * t),
            4.9e4 + 0 * t,
            -500 + 0 * t,
        ]
    )
    ex = CosimExecution.from_step_size(step_size=int(round(h * 1e9)))
    idx = ex.add_local_slave(CosimLocalSlave(fmu_path=str(track_fmu), instance_name="track"))
    man = CosimManipulator.create_override()
    obs = CosimObserver.create_last_value()
    ex.add_manipulator(man)
    ex.add_observer(obs)
    md = read_model_description(track_fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    ins = [vr[f"force_{c}"] for c in CHANNELS]
    outs = [vr[f"disp_{c}"] for c in CHANNELS]
    for r, val in zip(ins, u[0], strict=True):
        ex.real_initial_value(idx, r, float(val))
    y_cosim = []
    for k in range(n):
        man.slave_real_values(idx, ins, u[k].tolist())
        assert ex.step()
        y_cosim.append(obs.last_real_values(idx, outs))
    tr = Track(track_fmu, forces=u[0])
    y_fmpy = []
    for k in range(n):
        tr.slave.setReal(tr.inputs, u[k].tolist())
        tr.slave.doStep(k * h, h)
        y_fmpy.append(tr.slave.getReal(tr.disp))
    tr.close()
    y_cosim, y_fmpy = np.array(y_cosim), np.array(y_fmpy)
    assert np.max(np.abs(y_cosim - y_fmpy)) <= 1e-12 * np.max(np.abs(y_fmpy))


def test_simulate_fmu_with_input_table(track_fmu):
    """fmpy's high-level simulate_fmu with an input table runs and loads the rail."""
    t = np.linspace(0, 0.01, 11)
    signals = np.zeros(t.size, dtype=[("time", float)] + [(f"force_{c}", float) for c in CHANNELS])
    signals["time"] = t
    signals["force_vertical_1"] = 5e4
    res = simulate_fmu(
        str(track_fmu),
        start_time=0.0,
        stop_time=0.01,
        step_size=1e-4,
        input=signals,
        output=["disp_vertical_1", "disp_vertical_2"],
    )
    assert np.all(res["disp_vertical_1"][5:] > 3e-4)


def test_two_instances_are_independent(track_fmu):
    a = Track(track_fmu, name="a", forces=[5e4, 0, 0, 0])
    b = Track(track_fmu, name="b", forces=[0, 0, 0, 0], unzip=a.unzip)
    for k in range(50):
        a.slave.setReal(a.inputs, [5e4 + 1e3 * np.sin(k), 0, 0, 0])
        b.slave.setReal(b.inputs, [0, 0, 0, 0])
        a.slave.doStep(k * 2e-5, 2e-5)
        b.slave.doStep(k * 2e-5, 2e-5)
    assert np.all(np.array(b.slave.getReal(b.disp)) == 0)
    assert a.slave.getReal(a.disp)[0] > 3e-4
    a.close()
    b.close()


def test_reset_and_state_rollback(track_fmu):
    """Reset restores the initial state; get/set FMU state (and its serialised form)
    restores the internal model exactly (bitwise-equal outputs)."""
    rng = np.random.default_rng(0)
    u = 5e4 + 2e3 * rng.standard_normal((300, 4))
    fresh = Track(track_fmu, forces=u[0])
    y_fresh = fresh.run(u[:50], 2e-5)
    fresh.close()
    tr = Track(track_fmu, forces=u[0])
    tr.run(u[:120], 2e-5)
    tr.slave.reset()
    tr.init(u[0])
    assert np.array_equal(tr.run(u[:50], 2e-5), y_fresh)
    state, t_state = tr.slave.getFMUstate(), tr.t
    blob = tr.slave.serializeFMUstate(state)
    y1 = tr.run(u[50:150], 2e-5)
    tr.slave.setFMUstate(state)
    tr.t = t_state
    assert np.array_equal(tr.run(u[50:150], 2e-5), y1)
    tr.slave.setFMUstate(tr.slave.deSerializeFMUstate(blob))
    tr.t = t_state
    assert np.array_equal(tr.run(u[50:150], 2e-5), y1)
    tr.close()


def test_step_size_change_is_rediscretised(track_fmu):
    """Alternating 1e-5/2e-5 s steps track a uniform 1e-5 s run at the common points within
    0.5 % of the response amplitude (both are accurate discretisations of one model)."""
    f0 = 300.0
    t_uni = np.arange(4000) * 1e-5
    a = Track(track_fmu, forces=[5e4, 0, 0, 0])
    u = np.column_stack(
        [5e4 + 1e4 * np.sin(2 * np.pi * f0 * t_uni), 0 * t_uni, 0 * t_uni, 0 * t_uni]
    )
    y_uni = a.run(u, 1e-5)
    a.close()
    b = Track(track_fmu, forces=[5e4, 0, 0, 0])
    t, k, y_var, times = 0.0, 0, [], []
    while t < t_uni[-1] - 2.5e-5:
        h = 1e-5 if k % 2 == 0 else 2e-5
        b.slave.setReal(b.inputs, [5e4 + 1e4 * np.sin(2 * np.pi * f0 * t), 0, 0, 0])
        y_var.append(b.slave.getReal(b.disp)[0])
        times.append(t)
        b.slave.doStep(t, h)
        t += h
        k += 1
    b.close()
    idx = np.rint(np.array(times) / 1e-5).astype(int)
    dyn = y_uni[idx, 0] - y_uni[0, 0]
    assert np.max(np.abs(np.array(y_var) - y_uni[idx, 0])) < 0.005 * np.max(np.abs(dyn))


def test_bad_force_and_step_are_rejected_with_message(track_fmu, capfd):
    """pythonfmu runtime: a non-finite force is refused without an exception through
    pythonfmu (see fmu_src.protocol.guard): the call changes nothing, the logged message names the
    input, and the next doStep returns fmi2Discard until valid forces are set. A step <= 0 and
    setting a build parameter are refused with a message as well."""
    tr = Track(track_fmu, forces=[5e4, 0, 0, 0])
    (y0,) = tr.slave.getReal([tr.disp[0]])
    tr.slave.setReal([tr.vr["force_vertical_1"], tr.vr["force_lateral_2"]], [7e4, float("inf")])
    out = "".join(capfd.readouterr())
    assert "force_lateral_2" in out and "not finite" in out
    assert tr.slave.getReal([tr.disp[0]]) == [y0]  # 7e4 was not applied either
    with pytest.raises(FMICallException, match="discard"):
        tr.slave.doStep(0.0, 2e-5)
    assert "earlier call was refused" in "".join(capfd.readouterr())
    tr.slave.setReal(tr.inputs, [5e4, 0, 0, 0])
    tr.slave.doStep(0.0, 2e-5)
    with pytest.raises(FMICallException, match="discard"):
        tr.slave.doStep(2e-5, 0.0)
    assert "step size" in "".join(capfd.readouterr())
    tr.slave.setReal([tr.vr["radius_m"]], [100.0])
    assert "describes the build" in "".join(capfd.readouterr())
    (radius,) = tr.slave.getReal([tr.vr["radius_m"]])
    assert radius == 300.0
    tr.close()


@pytest.mark.parametrize("damage", ["missing", "edited", "garbage", "not_utf8"])
def test_bad_resource_fails_at_instantiation(track_fmu, tmp_path, damage, capfd):
    """A missing, edited, unparsable or non-UTF-8 model resource makes instantiation fail
    with a message naming the file and the problem (for a byte that is not UTF-8, its
    line)."""
    unzip = tmp_path / "unzipped"
    with zipfile.ZipFile(track_fmu) as zf:
        zf.extractall(unzip)
    res = unzip / "resources" / "curvetrack_model.txt"
    if damage == "missing":
        res.unlink()
        expect = "cannot read resource"
    elif damage == "edited":
        text = res.read_text()
        i = text.index("poles ")
        j = text.index(".", i)  # the first digit after the first pole's decimal point
        res.write_text(text[: j + 1] + ("1" if text[j + 1] != "1" else "2") + text[j + 2 :])
        expect = "checksum mismatch"
    elif damage == "garbage":
        res.write_text("{ not a model file")
        expect = "no crc32 line"
    else:
        lines = res.read_bytes().split(b"\n")
        lines[4] = b"\xff" + lines[4]
        res.write_bytes(b"\n".join(lines))
        expect = "line 5: byte 0xff is not UTF-8 text"
    md = read_model_description(track_fmu)
    slave = FMU2Slave(
        guid=md.guid,
        unzipDirectory=str(unzip),
        modelIdentifier="CurvedTrack",
        instanceName="broken",
    )
    with pytest.raises(Exception, match="Failed to instantiate"):  # noqa: B017 (fmpy raises a bare Exception)
        slave.instantiate(loggingOn=True)
    out = capfd.readouterr()
    assert expect in out.out + out.err
    shutil.rmtree(unzip, ignore_errors=True)


_REFUSAL_STORM = """
import math, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
md = read_model_description(sys.argv[1])
s = FMU2Slave(guid=md.guid, unzipDirectory=extract(sys.argv[1]),
              modelIdentifier=md.coSimulation.modelIdentifier, instanceName="storm")
logged = []
s.instantiate(loggingOn=False)
s.setupExperiment(startTime=0.0)
s.enterInitializationMode()
s.exitInitializationMode()
def rss():
    return int(open("/proc/self/statm").read().split()[1]) * 4096
def storm(n):
    for k in range(n):
        s.setReal([k % 4], [math.nan if k % 2 else float(k)])  # refused, accepted, ...
        if k % 3 == 0:
            try:
                s.doStep(0.0, -1.0)  # refused
            except Exception:
                pass
storm(5000)
r0 = rss()
storm(200000)
print(rss() - r0)
# Leave as a host must: the instance freed before the process ends. One run of the suite
# saw glibc abort at interpreter exit with the instance left alive (pythonfmu's library
# torn down after Python's finalisation); that is not what this test measures.
try:
    s.terminate()
except Exception:
    pass
s.freeInstance()
"""


def test_refusal_messages_are_bounded(track_fmu):
    """2e5 refused calls with varied messages (a bad force, then a good one, a refused
    doStep between) leave the host process's memory where it was (< 1 MB growth): pythonfmu
    keeps every logged message for good (about 240 bytes each, 48 MB here before the
    bound), so an instance logs a repeated refusal once and at most
    `guard.MAX_REFUSAL_MESSAGES` messages in all."""
    import subprocess
    import sys

    res = subprocess.run(
        [sys.executable, "-c", _REFUSAL_STORM, str(track_fmu)], capture_output=True, text=True
    )
    assert res.returncode == 0, res.stderr
    assert int(res.stdout.split()[-1]) < 1_000_000


def test_huge_step_refused_and_long_step_finite(either_fmu):
    """A step of 1e150 s (which overflowed the steppers' coefficients: fmi2OK, then NaN for
    ever) is refused with fmi2Discard and changes nothing: the next 1 ms step gives the
    same outputs as on an instance that never saw it. The largest allowed step, 1e3 s,
    gives finite outputs (the static response: the model is stable and passive). Native
    runtime: after the Discard, fmi2GetBooleanStatus(fmi2Terminated), the call FMI 2.0 names
    for the master, answers fmi2OK and false."""
    import ctypes

    from fmpy.fmi1 import FMICallException

    a, b = Track(either_fmu, "a"), Track(either_fmu, "b")
    try:
        with pytest.raises(FMICallException, match="discard"):
            a.slave.doStep(0.0, 1e150)
        if "native" in str(either_fmu):
            value = ctypes.c_int(7)
            fn = a.slave.dll.fmi2GetBooleanStatus
            fn.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.POINTER(ctypes.c_int)]
            assert fn(a.slave.component, 3, ctypes.byref(value)) == 0  # 3: fmi2Terminated
            assert value.value == 0
        for tr in (a, b):
            tr.slave.setReal(tr.inputs, [6e4, 1e4, 6e4, 1e4])
            tr.slave.doStep(0.0, 1e-3)
        assert a.slave.getReal(a.disp) == b.slave.getReal(b.disp)
        a.slave.doStep(1e-3, 1e3)
        y = a.slave.getReal(a.disp)
        assert all(math.isfinite(v) for v in y) and y[0] > 0
    finally:
        a.close()
        b.close()


def _hostile_states(good: bytes, rng: np.random.Generator, runtime: str):
    """Serialised states an FMU must refuse: random bytes (of the state's length and of
    other lengths), the good state with one byte changed, truncated, extended, and for the
    pythonfmu runtime (JSON) a NaN and a corrupted phase with the digest recomputed."""
    import json

    yield bytes(rng.integers(0, 256, len(good), dtype=np.uint8))
    yield bytes(rng.integers(0, 256, int(rng.integers(1, 2 * len(good))), dtype=np.uint8))
    flipped = bytearray(good)
    i = int(rng.integers(0, len(good)))
    flipped[i] ^= 1 << int(rng.integers(0, 8))
    yield bytes(flipped)
    yield good[: int(rng.integers(0, len(good)))]
    yield good + b"\0"
    if runtime == "pythonfmu":
        from fmu_src.protocol.slave import _digest

        for edit in ("nan", "phase"):
            state = json.loads(good)
            body = state["body"]
            if edit == "nan":
                body["inputs"][0] = float("nan")
            else:
                body["guard"]["phase"] = "flying"
            state["digest"] = _digest(body)
            yield json.dumps(state).encode()


def test_hostile_state_restores_change_nothing(either_fmu):
    """1,000 hostile restores (random bytes, one flipped bit, truncated or extended states,
    NaN or a corrupted phase with a valid digest) into one instance are all refused: the
    native runtime answers fmi2Error, the pythonfmu one logs the refusal and fails the next
    doStep (its only way without crashing the host); then, with valid forces set, the
    instance steps bit-identically to a clean instance. A state checksum (native: CRC-32;
    pythonfmu: SHA-256 of the JSON) and the model's identity travel with every state. A
    state of another instance of the same FMU is accepted (FMI 2.0 allows it; rollback
    across instances needs it)."""
    from fmpy.fmi1 import FMICallException

    runtime = "native" if "native" in str(either_fmu) else "pythonfmu"
    rng = np.random.default_rng(11)
    u = 6e4 + 3e3 * rng.standard_normal((300, 4))
    a, clean, other = (Track(either_fmu, n, forces=u[0]) for n in ("a", "clean", "other"))
    try:
        for tr in (a, clean, other):
            tr.run(u[:100], 2e-5)
        good = bytes(a.slave.serializeFMUstate(a.slave.getFMUstate()))
        refused = 0
        for _ in range(1000):
            for bad in _hostile_states(good, rng, runtime):
                try:
                    a.slave.setFMUstate(a.slave.deSerializeFMUstate(bad))
                except FMICallException:
                    refused += 1
                    continue
                assert runtime == "pythonfmu"  # accepted only to be refused at restore
                with pytest.raises(FMICallException):
                    a.slave.doStep(a.t, 2e-5)
                refused += 1
                if refused >= 1000:
                    break
            if refused >= 1000:
                break
        assert refused >= 1000
        # The storm changed nothing: a steps as the clean instance does.
        assert np.array_equal(a.run(u[100:200], 2e-5), clean.run(u[100:200], 2e-5))
        # Another instance's state (same FMU) is taken: a continues as that instance.
        blob = other.slave.serializeFMUstate(other.slave.getFMUstate())
        a.slave.setFMUstate(a.slave.deSerializeFMUstate(blob))
        a.t = other.t
        assert np.array_equal(a.run(u[100:300], 2e-5), other.run(u[100:300], 2e-5))
    finally:
        for tr in (a, clean, other):
            tr.close()


@pytest.fixture(scope="module")
def vehicle_fmu(tmp_path_factory):
    """The pythonfmu TwoAxleVehicle of the default scenario."""
    from vehicle_demo.fmu import build_vehicle_fmu
    from vehicle_demo.scenario import builtin, load

    return build_vehicle_fmu(load(builtin("default")), tmp_path_factory.mktemp("v") / "V.fmu")


@pytest.mark.parametrize("which", ["track", "vehicle"])
def test_pythonfmu_fmus_refuse_another_builds_guid(track_fmu, vehicle_fmu, tmp_path, which):
    """FMI 2.0 (section 2.1.5) has fmi2Instantiate refuse a GUID other than the FMU's own.
    pythonfmu 0.7's binary ignores the GUID, so each pythonfmu FMU holds the check of
    ``native/pythonfmu_guid.c`` in front of it (`packaging.guid_guard`): another GUID or
    a NULL one gives NULL and, with a logger, a message naming the GUID given and the
    FMU's; the check needs no logger to refuse; the FMU's own GUID instantiates. The check
    exports exactly the fmi2 functions of pythonfmu's binary (nothing else), which it
    keeps beside it."""
    from raw_fmi import instantiate

    from fmu_src.fmi import messages_of

    fmu = track_fmu if which == "track" else vehicle_fmu
    md = read_model_description(str(fmu))
    ident = md.coSimulation.modelIdentifier
    unzip = extract(str(fmu), str(tmp_path / "u"))
    other = "{00000000-0000-0000-0000-000000000000}"
    before = len(messages_of("guid"))
    assert instantiate(fmu, unzip, guid=other, name="guid") is None
    text = " ".join(messages_of("guid")[before:])
    assert f"{other} is not this FMU's" in text
    assert md.guid in text
    before = len(messages_of("guid"))
    assert instantiate(fmu, unzip, guid=None, name="guid") is None
    assert "GUID NULL is not this FMU's" in " ".join(messages_of("guid")[before:])
    assert instantiate(fmu, unzip, guid=md.guid.upper() + "x", name="guid", logger=False) is None
    assert instantiate(fmu, unzip, guid=md.guid, name="guid") is not None
    lib = Path(unzip) / "binaries" / "linux64"

    def exported(path):
        res = subprocess.run(["nm", "-D", "--defined-only", str(path)], capture_output=True,
                             text=True, check=True)  # fmt: skip
        return sorted(line.split()[-1] for line in res.stdout.splitlines() if " T " in line)

    guard, pythonfmu = lib / f"{ident}.so", lib / f"{ident}_pythonfmu.so"
    assert exported(guard) == [n for n in exported(pythonfmu) if n.startswith("fmi2")]
    assert len(exported(guard)) == 34 and all(n.startswith("fmi2") for n in exported(guard))
    assert guard.read_bytes() != pythonfmu.read_bytes()


def _wine() -> str | None:
    """Wine's 64-bit loader: ``wine64`` or ``wine`` on PATH, or where Debian's ``wine64``
    package puts it without a link on PATH."""
    found = shutil.which("wine64") or shutil.which("wine")
    if found is None and Path("/usr/lib/wine/wine64").exists():
        found = "/usr/lib/wine/wine64"
    return found


@pytest.fixture(scope="module")
def windows_host(tmp_path_factory):
    """``tests/native/guid_host_win.c`` cross-compiled for win64 (-Wall -Wextra -pedantic
    -Werror) and a function running it under Wine (a private Wine prefix): ``run(dll,
    guid)`` → its stdout. Needs Debian's ``gcc-mingw-w64-x86-64`` and ``wine64``, which
    `.ci/run` installs; fails (never skips), naming them, where they are missing, as the
    decimal-comma locale test does: a Windows GUID check that no test ran would be
    shipped untested."""
    from fmu_src.native_build import fmi_headers_dir, guid_guard_compiler

    try:
        cc = guid_guard_compiler("win64")
    except RuntimeError as exc:
        raise AssertionError(
            f"{exc} (Debian package gcc-mingw-w64-x86-64: apt-get install gcc-mingw-w64-x86-64)"
        ) from None
    wine = _wine()
    if wine is None:
        raise AssertionError(
            "the win64 GUID check is tested in Wine: no wine64 or wine (Debian package "
            "wine64: apt-get install wine64)"
        )
    d = tmp_path_factory.mktemp("win")
    exe = d / "guid_host_win.exe"
    src = Path(__file__).parent / "native" / "guid_host_win.c"
    cmd = [cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-Werror"]
    subprocess.run(cmd + [f"-I{fmi_headers_dir()}", str(src), "-o", str(exe)], check=True,
                   capture_output=True, text=True)  # fmt: skip
    env = dict(os.environ, WINEPREFIX=str(d / "prefix"), WINEDEBUG="-all")

    def run(dll: Path, guid: str | None) -> str:
        res = subprocess.run([wine, str(exe), str(dll), "NULL" if guid is None else guid],
                             capture_output=True, text=True, env=env, timeout=300)  # fmt: skip
        assert res.returncode == 0, (res.stdout, res.stderr[-2000:])
        return res.stdout

    return run


@pytest.mark.parametrize("which", ["track", "vehicle"])
def test_pythonfmu_fmus_check_the_guid_on_windows(track_fmu, vehicle_fmu, windows_host, tmp_path,
                                                  which):  # fmt: skip
    """The Windows binary of each pythonfmu FMU is the GUID check too
    (``native/pythonfmu_guid.c`` cross-compiled with MinGW-w64, `packaging.guid_guards`),
    with pythonfmu's binary beside it as ``<id>_pythonfmu.dll``: a plain win64 host under
    Wine gets NULL and the message naming both GUIDs for another GUID or a NULL one; for
    the FMU's own GUID the check passes the call on and loads pythonfmu's binary, which
    under Wine (no Windows Python) fails with the loader's error, named. The DLL exports
    exactly the 34 fmi2 functions and needs only KERNEL32 and msvcrt."""
    fmu = track_fmu if which == "track" else vehicle_fmu
    md = read_model_description(str(fmu))
    ident = md.coSimulation.modelIdentifier
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(tmp_path / "u")
    win = tmp_path / "u" / "binaries" / "win64"
    guard, pythonfmu = win / f"{ident}.dll", win / f"{ident}_pythonfmu.dll"
    assert guard.exists() and pythonfmu.exists()
    other = "{00000000-0000-0000-0000-000000000000}"
    out = windows_host(guard, other)
    assert "version: 2.0" in out and "instance: NULL" in out
    assert f"{other} is not this FMU's ({md.guid})" in out
    out = windows_host(guard, None)
    assert "GUID NULL is not this FMU's" in out and "instance: NULL" in out
    out = windows_host(guard, md.guid)
    assert "is not this FMU's" not in out and "instance: NULL" in out
    assert f"cannot load {ident}_pythonfmu.dll (Windows error" in out
    from fmu_src.native_build import guid_guard_compiler

    objdump = guid_guard_compiler("win64").replace("gcc", "objdump")
    dump = subprocess.run([objdump, "-p", str(guard)], capture_output=True, text=True,
                          check=True).stdout  # fmt: skip
    table = dump.split("[Ordinal/Name Pointer] Table")[1].split("\n\n")[0]
    names = [line.split()[-1] for line in table.strip().splitlines()]
    assert len(names) == 34 and all(n.startswith("fmi2") for n in names), names
    dlls = sorted(line.split()[-1].lower() for line in dump.splitlines() if "DLL Name" in line)
    assert dlls == ["kernel32.dll", "msvcrt.dll"]


#: What the child under valgrind runs: what a user's fmpy script does with an FMU, then a
#: normal exit (the interpreter's and the libraries' whole teardown).
_EXIT_CHILD = """
import sys
from fmpy import simulate_fmu
res = simulate_fmu(sys.argv[1], stop_time=1e-4, output_interval=2e-5)
print("simulated to", res["time"][-1], flush=True)
"""


def _errors_at_exit(log: str) -> list[str]:
    """The memory errors valgrind reports in ``log`` that happened during exit (in
    ``exit``'s handlers or ``_dl_fini``, the libraries' destructors), one string each."""
    blocks, current = [], None
    for line in log.splitlines():
        body = line.split("== ", 1)[-1] if line.startswith("==") else ""
        if body.startswith("Invalid ") or body.startswith("Mismatched "):
            current = [body]
            blocks.append(current)
        elif current is not None and body.startswith(" "):
            current.append(body)
        else:
            current = None
    at_exit = ("_dl_fini", "__run_exit_handlers")
    return ["\n".join(b) for b in blocks if any(f in x for x in b for f in at_exit)]


def test_pythonfmu_fmu_leaves_a_host_process_intact_at_exit(vehicle_fmu, tmp_path):
    """pythonfmu 0.7's binary frees its Python-state object twice at exit (its static
    ``std::shared_ptr`` destroyed, then reset again by its library destructor), a write
    into freed memory that glibc caught in this suite's history as "corrupted
    double-linked list" (the process aborted after its work was done, every instance
    freed). The GUID check in front of the binary (``native/pythonfmu_guid.c``) releases
    that object first. valgrind (memcheck) sees the freed access deterministically, at
    every exit, so it is the test: a Python process simulating the FMU with fmpy and
    exiting normally has no memory error during exit; the same process on the FMU with
    pythonfmu's own binary in the check's place (the control) has the freed read in
    ``finalizePythonInterpreter``, so the test would see the bug if it came back. Needs
    Debian's ``valgrind`` (`.ci/run` installs it); fails, naming it, where it is missing."""
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        raise AssertionError("no valgrind (Debian package valgrind: apt-get install valgrind)")
    ident = read_model_description(str(vehicle_fmu)).coSimulation.modelIdentifier
    control = tmp_path / "control.fmu"
    with zipfile.ZipFile(vehicle_fmu) as src, zipfile.ZipFile(control, "w") as dst:
        own = src.read(f"binaries/linux64/{ident}_pythonfmu.so")
        for item in src.infolist():
            data = src.read(item)
            if item.filename == f"binaries/linux64/{ident}.so":
                data = own  # pythonfmu's binary where the check was
            dst.writestr(item, data)
    env = dict(os.environ, PYTHONMALLOC="malloc")  # every Python allocation seen by memcheck
    runs = {}
    for name, fmu in (("ours", vehicle_fmu), ("control", control)):
        log = tmp_path / f"{name}.log"
        cmd = [valgrind, "--error-limit=no", "--num-callers=40", f"--log-file={log}"]
        cmd += [sys.executable, "-c", _EXIT_CHILD, str(fmu)]
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env,
                                text=True)  # fmt: skip
        runs[name] = (proc, log)
    errors = {}
    for name, (proc, log) in runs.items():
        out, err = proc.communicate(timeout=600)
        assert proc.returncode == 0 and "simulated to 0.0001" in out, (name, out, err[-2000:])
        errors[name] = _errors_at_exit(log.read_text())
    assert errors["ours"] == [], errors["ours"][0]
    assert any("finalizePythonInterpreter" in e for e in errors["control"]), errors["control"]


def test_pythonfmu_fmu_reloads_from_its_folder_after_each_free(vehicle_fmu, tmp_path):
    """The GUID check pins itself in memory (for its release at exit, above), so a host
    that frees an instance and unloads the library (fmpy's ``freeInstance`` does both) and
    then loads the FMU again from the same folder gets the same library back: every round
    of load, instantiate, step and free works and gives the same outputs (the same
    arithmetic on the same state)."""
    md = read_model_description(str(vehicle_fmu))
    unzip = extract(str(vehicle_fmu), str(tmp_path / "u"))
    forces = [v.valueReference for v in md.modelVariables if v.name.startswith("force_")]
    rounds = []
    for k in range(3):
        s = FMU2Slave(guid=md.guid, unzipDirectory=unzip, instanceName=f"reload_{k}",
                      modelIdentifier=md.coSimulation.modelIdentifier)  # fmt: skip
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        for i in range(5):
            s.doStep(i * 2e-5, 2e-5)
        rounds.append(s.getReal(forces))
        s.terminate()
        s.freeInstance()
    assert len(forces) == 4 and all(math.isfinite(f) and f != 0.0 for f in rounds[0])
    assert rounds[1] == rounds[0] and rounds[2] == rounds[0]


def test_a_build_after_loading_a_pythonfmu_fmu_still_has_its_binaries(vehicle_fmu, tmp_path):
    """pythonfmu puts a loaded FMU's resources folder first on ``sys.path``, and that
    folder holds a copy of pythonfmu's Python modules without its binaries; a process that
    imports pythonfmu afterwards (a Dask worker inherits the path) gets the copy, whose
    builder wrote FMUs with no binary at all (seen: a two-worker sweep whose vehicle FMUs
    could not be loaded). A build in such a process takes the binaries from the installed
    pythonfmu distribution: the FMU has one for every platform pythonfmu ships, and the
    GUID check in front of the Linux one."""
    unzip = extract(str(vehicle_fmu), str(tmp_path / "u"))
    out = tmp_path / "V.fmu"
    code = (
        "import sys\n"
        f"sys.path.insert(0, {str(Path(unzip) / 'resources')!r})\n"
        "import pythonfmu\n"
        "assert 'resources' in pythonfmu.__file__, pythonfmu.__file__  # the FMU's copy\n"
        "from vehicle_demo.fmu import build_vehicle_fmu\n"
        "from vehicle_demo.scenario import builtin, load\n"
        f"build_vehicle_fmu(load(builtin('default')), {str(out)!r})\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
    names = set(zipfile.ZipFile(out).namelist())
    assert {
        "binaries/linux64/TwoAxleVehicle.so",
        "binaries/linux64/TwoAxleVehicle_pythonfmu.so",
        "binaries/win64/TwoAxleVehicle.dll",
    } <= names
    assert simulate_fmu(str(out), stop_time=1e-3, output_interval=2e-5)["time"][-1] > 0
