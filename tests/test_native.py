"""The native (C) CurvedTrack FMU: compilation, a plain C host, sanitizers, fmpy in
co-simulation and model exchange, equality with the pythonfmu runtime."""

from __future__ import annotations

import subprocess
import zipfile

import numpy as np
import pytest
from native_host import CC, SANITIZE, compile_host, run_host, sanitizer_env

from fmu_src import native_build
from fmu_src.build import read_fmu_model
from fmu_src.description import TRACK_STEP
from vehicle_demo import native_vehicle


@pytest.fixture(scope="module")
def unzipped(native_fmu, tmp_path_factory):
    d = tmp_path_factory.mktemp("native_unzipped")
    with zipfile.ZipFile(native_fmu) as zf:
        zf.extractall(d)
    return d


def _guid(native_fmu):
    from fmpy import read_model_description

    return read_model_description(str(native_fmu)).guid


def test_sources_compile_warning_free(tmp_path):
    """The runtimes (track and vehicle, with the shared plumbing) are C99 and compile with
    -Wall -Wextra -pedantic -Werror."""
    runtimes = [native_build.TRACK_RUNTIME, native_vehicle.VEHICLE_RUNTIME]
    sources = {s for r in runtimes for s in r.all_sources}
    includes = {f"-I{h.parent}" for r in runtimes for h in r.all_headers}
    for src in sorted(sources):
        subprocess.run(
            [
                CC,
                "-std=c99",
                "-Wall",
                "-Wextra",
                "-pedantic",
                "-Werror",
                "-c",
                f"-I{native_build.fmi_headers_dir()}",
                *sorted(includes),
                str(src),
                "-o",
                str(tmp_path / "x.o"),
            ],
            check=True,
        )


def test_fmu_layout_and_validation(native_fmu):
    """Sources, binary and model file are in the FMU, no CSV; fmpy validate is silent; the
    description has units, a default experiment and calculated build parameters."""
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    names = zipfile.ZipFile(native_fmu).namelist()
    assert {f"sources/{s.name}" for s in native_build.TRACK_RUNTIME.all_sources} <= set(names)
    assert "resources/curvetrack_model.txt" in names
    assert not any(n.endswith(".csv") for n in names)
    assert any(n.startswith("binaries/") for n in names)
    assert validate_fmu(str(native_fmu)) == []
    md = read_model_description(str(native_fmu))
    assert md.modelExchange is not None and md.coSimulation is not None
    assert float(md.defaultExperiment.stepSize) == TRACK_STEP
    reals = [v for v in md.modelVariables if v.type == "Real" and "[-]" not in v.description]
    assert all(v.unit for v in reals)
    assert {u.name for u in md.unitDefinitions} >= {"N", "m", "m/s", "m/N"}
    params = [v for v in md.modelVariables if v.name in ("radius_m", "fastener_spacing_m")]
    assert all(v.causality == "calculatedParameter" for v in params)


def _python_reference(track_fmu, steps, every):
    """The pythonfmu FMU driven with the host's force sequence; disp every ``every``."""
    from curvetrack_core.channels import channel_names
    from fmu_src.fmi import FmuInstance

    ch = channel_names(2)
    with FmuInstance(track_fmu, "reference", logging=False) as f:
        s, vr = f.slave, f.vr
        ins = [vr[f"force_{c}"] for c in ch]
        outs = [vr[f"disp_{c}"] for c in ch]
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setReal(ins, [6e4, 1.1e4, 6e4, 1.1e4])
        s.exitInitializationMode()
        rows = []
        h = 2e-5
        for k in range(steps):
            u = []
            for i in range(2):
                u += [
                    6e4 + 5e3 * np.sin(0.01 * k * (i + 1)),
                    1e4 + 1e3 * np.cos(0.013 * k * (i + 1)),
                ]
            s.setReal(ins, u)
            y = s.getReal(outs)
            if k % every == 0:
                rows.append([k, *y])
            s.doStep(k * h, h)
    return np.array(rows)


def test_plain_c_host_equals_python_runtime(native_fmu, unzipped, track_fmu, tmp_path):
    """A C host with only libc/libdl runs 1e5 steps, exits 0, and its displacements equal
    those of the pythonfmu FMU for the same inputs to 1e-12 of their scale: both runtimes
    evaluate the same recursion from the same model file; only the summation order of the
    output dot products differs (rounding ~1e-15 per step, not accumulating: the state
    update is identical)."""
    exe = compile_host(tmp_path)
    plat, ext = native_build.platform_dir()
    lib = unzipped / "binaries" / plat / f"CurvedTrack{ext}"
    steps, every = 100_000, 1000
    res = run_host(exe, lib, unzipped, _guid(native_fmu), steps, every)
    assert res.returncode == 0, res.stderr
    got = np.loadtxt(res.stdout.splitlines())
    ref = _python_reference(track_fmu, steps, every)
    assert got.shape == ref.shape == (steps // every, 5)
    scale = np.max(np.abs(ref[:, 1:]), axis=0)
    assert np.max(np.abs(got[:, 1:] - ref[:, 1:]) / scale) < 1e-12


def test_steps_differing_in_the_last_bits_are_the_fixed_step(native_fmu, unzipped, tmp_path):
    """The C host stepping at (k+1)h - kh (what fmpy passes: h in the last bits, up to
    ~2e-16 k relative) prints the same displacements, bit for bit, as at h: a step within
    CT_STEP_RTOL (1e-8) of a kept size is that size, so these steps are neither
    rediscretised at every call (they were: 12x the fixed-step cost) nor different from
    the fixed-step run. Nine sizes in turn and a new size at every call run too."""
    exe = compile_host(tmp_path)
    plat, ext = native_build.platform_dir()
    lib = unzipped / "binaries" / plat / f"CurvedTrack{ext}"
    out = {}
    for pattern in ("fixed", "jitter", "cycle9", "vary"):
        res = run_host(exe, lib, unzipped, _guid(native_fmu), 20_000, 1000, "run", 1, pattern)
        assert res.returncode == 0, res.stderr
        out[pattern] = res.stdout
    assert out["jitter"] == out["fixed"]
    for pattern in ("cycle9", "vary"):
        assert np.all(np.isfinite(np.loadtxt(out[pattern].splitlines())))


def _exact_reference(fmu, steps: int, every: int, step_of) -> np.ndarray:
    """The host's force sequence (tests/native/host.c) on the Python runtime of the same
    model file, discretising every step size afresh with the exact hold formulas
    (``derive=False``); the displacements every ``every`` steps."""
    import math

    from fmu_src.track_runtime.local import track_stepper

    st = track_stepper(read_fmu_model(fmu), derive=False)
    st.reset(np.array([6e4, 1.1e4, 6e4, 1.1e4]))
    rows = []
    for k in range(steps):
        u = []
        for i in (1, 2):
            u += [6e4 + 5e3 * math.sin(0.01 * k * i), 1e4 + 1e3 * math.cos(0.013 * k * i)]
        st.set_input(np.array(u))
        if k % every == 0:
            rows.append([k, *st.outputs()[0]])
        st.step(step_of(k))
    return np.array(rows)


def _step_factor(pattern: str, k: int) -> float:
    """``step_factor`` of tests/native/host.c (the same libm, the same operations)."""
    import math

    if pattern == "near":
        sign = 1.0 if (k // 28) % 2 == 0 else -1.0
        return 1.0 + sign * (3e-7, 3e-6, 1e-4, 3e-3)[k % 4] * float((k // 4) % 7 + 1) / 7.0
    if pattern == "wide":
        return math.exp(2.0 * math.sin(0.003 * k) + 0.5 * math.sin(0.7 * k))
    return 1.0 + 0.25 * math.sin(0.7 * k)


@pytest.mark.parametrize("pattern", ["vary", "near", "wide"])
@pytest.mark.parametrize("which", ["native_fmu", "rolling_native_fmu"])
def test_a_new_step_size_at_every_call_is_the_exact_discretisation(which, pattern, request,
                                                                   tmp_path):  # fmt: skip
    """A host asking for a new step size at every call: vary, h (1 + 0.25 sin 0.7k); near,
    sizes within 4e-8 to 3e-3 of h (the series of a derived size from its first term only
    to its sixth), none within CT_STEP_RTOL = 1e-8 of another (such a step is taken as the
    kept size, and which sizes are kept differs between the runtimes: 1e-10 of the
    displacements where sizes coincide so); wide, sizes over a factor 150 (more exactly
    computed sizes than the runtime keeps: the least recently used go). The native runtime
    derives each new size within CT_ANCHOR_RHO of an exactly computed one from it (a
    Taylor series truncated below 2^-56 of the coefficients, ``native/curvetrack_hold.c``,
    checked against exact arithmetic in tests/test_hold.py) instead of five transcendental
    functions per pole and a feedthrough sum per output entry. Its displacements over 4000
    such steps equal those of the Python runtime computing every size exactly (its own
    derivation off), within 1e-13 of their scale, stationary and rolling (4e-15 to 7e-15 measured; a
    formula error such as a dropped term of the series shows as 4e-6): the coefficients
    agree to a few ulp, and the two runtimes' output sums differ in order only (the bound
    of `test_plain_c_host_equals_python_runtime`)."""
    fmu = request.getfixturevalue(which)
    d = tmp_path / "unzipped"
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(d)
    exe = compile_host(tmp_path)
    plat, ext = native_build.platform_dir()
    lib = d / "binaries" / plat / f"CurvedTrack{ext}"
    steps, every = 4000, 40
    res = run_host(exe, lib, d, _guid(fmu), steps, every, "run", 1, pattern)
    assert res.returncode == 0, res.stderr
    got = np.loadtxt(res.stdout.splitlines())
    ref = _exact_reference(fmu, steps, every, lambda k: TRACK_STEP * _step_factor(pattern, k))
    assert got.shape == ref.shape == (steps // every, 5)
    scale = np.max(np.abs(ref[:, 1:]), axis=0)
    assert np.max(np.abs(got[:, 1:] - ref[:, 1:]) / scale) < 1e-13


def test_host_under_address_and_undefined_sanitizers(native_fmu, unzipped, tmp_path):
    """Host and runtime built with -fsanitize=address,undefined: bad inputs, state
    round trips, a second instance and a model-exchange instance (200 Euler steps through
    the continuous-state calls with the state basis, directional derivatives, an FMU state
    round trip, a co-simulation state refused) run with no sanitizer report; so do 3000
    steps of a new size at every call, close to kept sizes and over a factor 150 (derived
    sizes, each stiff pole's own series, exactly computed sizes evicted least recently
    used first once all CT_CACHE slots are full)."""
    from fmpy import read_model_description

    exe = compile_host(tmp_path, SANITIZE)
    lib = native_build.compile_runtime(tmp_path / "CurvedTrack_asan.so", extra_flags=SANITIZE)
    env = sanitizer_env()
    guid = _guid(native_fmu)
    nx = read_model_description(str(native_fmu)).numberOfContinuousStates
    for args in (("exercise", 1, "fixed", nx), *(("run", 1, p) for p in ("vary", "near", "wide"))):
        res = run_host(exe, lib, unzipped, guid, 2000 if args[0] == "exercise" else 3000, 500,
                       *args, env=env)  # fmt: skip
        assert res.returncode == 0, res.stderr[-3000:]
        assert "runtime error" not in res.stderr and "AddressSanitizer" not in res.stderr


def test_guid_check_in_a_plain_c_host_under_sanitizers(track_fmu, tmp_path):
    """The GUID check in front of pythonfmu's binary in the pythonfmu FMUs
    (``native/pythonfmu_guid.c``) is C99 like the runtimes (-Wall -Wextra -pedantic
    -Werror), and in the plain C host, both built with AddressSanitizer and UBSan, it fails
    safe with a message and no sanitizer report: another GUID is refused; the FMU's own
    GUID loads pythonfmu's binary, which a process without the Python runtime cannot load
    (pythonfmu's binary needs libpython's symbols from its host, with or without the
    check), refused with the loader's message rather than a crash; a missing pythonfmu
    binary is named; compiled without a GUID it refuses every instance."""
    from native_host import unpack

    for defines in (['-DCT_EXPECTED_GUID="x"', '-DCT_TARGET_FILE="y"'], []):
        subprocess.run(
            [CC, "-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-c", *defines,
             f"-I{native_build.fmi_headers_dir()}", str(native_build.GUID_GUARD_SOURCE),
             "-o", str(tmp_path / "guard.o")],
            check=True,
        )  # fmt: skip
    unpacked, guid = unpack(track_fmu, tmp_path / "u")
    lib = unpacked / "binaries" / "linux64" / "CurvedTrack.so"
    target = lib.with_name("CurvedTrack_pythonfmu.so")
    assert target.is_file()
    native_build.compile_guid_guard(lib, guid=guid, target_file=target.name, extra_flags=SANITIZE)
    exe = compile_host(tmp_path, SANITIZE)
    env = sanitizer_env()

    def host(g):
        res = run_host(exe, lib, unpacked, g, 10, 5, env=env)
        assert "runtime error" not in res.stderr and "AddressSanitizer" not in res.stderr
        assert res.returncode == 1 and "check failed" in res.stderr, res.stderr[-2000:]
        return res.stderr

    assert f"GUID {{bad}} is not this FMU's ({guid})" in host("{bad}")
    assert f"cannot load {target}" in host(guid) and "undefined symbol" in host(guid)
    target.unlink()
    assert f"cannot load {target}" in host(guid)
    # Compiled without a GUID (CT_EXPECTED_GUID undefined), it refuses every instance.
    subprocess.run(
        [CC, *native_build.CFLAGS, *SANITIZE, f"-I{native_build.fmi_headers_dir()}",
         str(native_build.GUID_GUARD_SOURCE), "-o", str(lib), "-ldl", "-lpthread"],
        check=True,
    )  # fmt: skip
    assert "compiled without the FMU's GUID" in host(guid)


def test_fmpy_cosimulation_and_bad_input(native_fmu):
    """Through fmpy: a NaN force gives fmi2Error with a message naming the input, h <= 0
    gives fmi2Discard, and the instance keeps stepping with the previous forces."""
    from fmpy.fmi1 import FMICallException

    from fmu_src.fmi import FmuInstance

    with FmuInstance(native_fmu, "native_bad") as f:
        s, vr = f.slave, f.vr
        ins = [vr["force_vertical_1"], vr["force_lateral_1"]]
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setReal(ins, [6e4, 1e4])
        s.exitInitializationMode()
        (y0,) = s.getReal([vr["disp_vertical_1"]])
        for _ in range(5):
            with pytest.raises(FMICallException):
                s.setReal(ins, [7e4, float("nan")])
            with pytest.raises(FMICallException):
                s.doStep(0.0, 0.0)
        assert "force_lateral_1" in " ".join(f.messages)
        assert "step size" in f.last_message()
        (y1,) = s.getReal([vr["disp_vertical_1"]])
        assert y1 == y0  # the refused 7e4 was not applied
        s.doStep(0.0, 2e-5)


def test_model_exchange_matches_cosimulation(native_fmu):
    """Model exchange integrated by CVode through fmpy with an input table reproduces the
    co-simulation displacement within 0.5 % of its dynamic range (a 60 Hz force; CVode at
    rtol 1e-6, with the states' nominals 1e4 N/|p| as absolute scales, against the exact
    FOH recursion at 1e-5 s). fmpy's loops shift the input by
    up to half an output interval (ME holds it over each 1e-5 s interval): 2π·60·5e-6 =
    0.2 % of the amplitude."""
    from fmpy import simulate_fmu

    t = np.linspace(0, 0.025, 2501)
    f = 6e4 + 5e3 * np.sin(2 * np.pi * 60 * t)
    sig = np.zeros(t.size, dtype=[("time", float), ("force_vertical_1", float)])
    sig["time"], sig["force_vertical_1"] = t, f
    kw = dict(
        stop_time=0.025,
        input=sig,
        output=["disp_vertical_1"],
        start_values={"start_in_equilibrium": True},
    )
    me = simulate_fmu(
        str(native_fmu),
        fmi_type="ModelExchange",
        solver="CVode",
        relative_tolerance=1e-6,
        output_interval=1e-5,
        **kw,
    )
    cs = simulate_fmu(
        str(native_fmu), fmi_type="CoSimulation", step_size=1e-5, output_interval=1e-5, **kw
    )
    y_cs = np.interp(me["time"], cs["time"], cs["disp_vertical_1"])
    late = me["time"] > 0.005
    dyn = np.ptp(y_cs[late])
    assert dyn > 0
    assert np.max(np.abs(me["disp_vertical_1"][late] - y_cs[late])) < 5e-3 * dyn


def test_direct_term_zero_and_compliance_positive(gb60_table):
    """The fit has no direct term (D = 0) and the one-step compliance is positive definite
    for every step size from 1 ns to 1 s: the response of a passive rail to a force ramp
    over one step is positive."""
    from fmu_src.track_runtime.model_file import model_text, read_model
    from fmu_src.track_runtime.stepper import Stepper

    _, model = gb60_table
    assert np.all(model.D == 0.0)
    build = {"contacts_m": [0.3, 2.8], "R_m": 300.0, "L_m": 0.6, "order": model.order, "track": {}}
    st = Stepper(read_model(model_text(model.to_dict(), build)))
    for h in np.geomspace(1e-9, 1.0, 19):
        st.reset()
        st.step(float(h))
        C = st.compliance()
        assert np.linalg.eigvalsh(0.5 * (C + C.T)).min() > 0, h


def test_model_file_is_shared(native_fmu, track_fmu):
    """Both runtimes carry the same model file format for the same build."""
    a, b = read_fmu_model(native_fmu), read_fmu_model(track_fmu)
    assert np.array_equal(a["poles"], b["poles"]) and np.array_equal(a["weights"], b["weights"])


_FMPY_CHILD = """
import locale, sys
locale.setlocale(locale.LC_ALL, "")
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
md = read_model_description(sys.argv[1])
s = FMU2Slave(guid=md.guid, unzipDirectory=sys.argv[1],
              modelIdentifier=md.coSimulation.modelIdentifier, instanceName="locale")
s.instantiate()
s.setupExperiment(startTime=0.0)
s.enterInitializationMode()
s.setReal([0, 1, 2, 3], [6e4, 1e4, 6e4, 1e4])
s.exitInitializationMode()
for k in range(200):
    s.setReal([0, 1, 2, 3], [6e4 + 5e3 * (k % 7), 1e4, 6e4, 1e4 - 3e2 * (k % 5)])
    print(locale.localeconv()["decimal_point"], *map(repr, s.getReal([4, 5, 6, 7])))
    s.doStep(k * 2e-5, 2e-5)
"""


@pytest.mark.parametrize("kind", ["stationary", "rolling"])
def test_decimal_comma_locale(kind, request, tmp_path):
    """In a process whose locale writes numbers with a decimal comma (LC_ALL=de_DE.UTF-8,
    applied by setlocale(LC_ALL, "")), the native FMU instantiates and gives bit-identical
    outputs, in the plain C host and in fmpy: the model file's numbers are read as written
    ('.'), whatever the locale (`sf_strtod`). The runs check that the locale was in force
    (the host prints, and Python reports, a decimal comma), so the test cannot pass by
    running in the C locale."""
    import subprocess
    import sys

    from native_host import decimal_comma_env, unpack

    fmu = request.getfixturevalue("native_fmu" if kind == "stationary" else "rolling_native_fmu")
    de = decimal_comma_env(tmp_path)
    c_locale = dict(de, LC_ALL="C")
    unpacked, guid = unpack(fmu, tmp_path / "unzipped")
    plat, ext = native_build.platform_dir()
    lib = unpacked / "binaries" / plat / f"CurvedTrack{ext}"
    exe = compile_host(tmp_path)
    ref = run_host(exe, lib, unpacked, guid, 2000, 100, env=c_locale)
    got = run_host(exe, lib, unpacked, guid, 2000, 100, env=de)
    assert ref.returncode == 0, ref.stderr
    assert got.returncode == 0, got.stderr
    assert "," in got.stdout and "," not in ref.stdout  # the German run printed commas
    assert got.stdout.replace(",", ".") == ref.stdout
    runs = {}
    for name, env in (("C", c_locale), ("de", de)):
        res = subprocess.run(
            [sys.executable, "-c", _FMPY_CHILD, str(unpacked)],
            env=env,
            capture_output=True,
            text=True,
        )
        assert res.returncode == 0, res.stderr
        runs[name] = res.stdout.splitlines()
    assert all(line.startswith(",") for line in runs["de"])
    assert [line[1:] for line in runs["de"]] == [line[1:] for line in runs["C"]]
