"""Bad input, one row per case: the library raises ValueError naming the parameter, the
CLI exits with status 2 and a one-line message naming the option or field, before any
long work. Cases that already behaved are kept so that they stay that way."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from curvetrack.cli import main
from curvetrack_core import metro_gb60
from curvetrack_core.decay import decay_rate
from curvetrack_core.moving import moving_history
from curvetrack_core.params import Track
from curvetrack_core.receptance import receptance, receptance_matrix
from curvetrack_core.table import build_moving_table
from vehicle_demo import regress
from vehicle_demo.scenario import builtin, from_mapping, load

T = metro_gb60()


def _receptance(**kw):
    args = dict(freqs=[100.0], z=0.3, load_z=0.3, load="vertical", response="vertical")
    return receptance(T, **(args | kw))


API_CASES = [
    ("f below the solver range", lambda: _receptance(freqs=[1e-5]), "freqs"),
    ("f above the solver range", lambda: _receptance(freqs=[1e8]), "freqs"),
    ("f = 0", lambda: _receptance(freqs=[0.0]), "freqs"),
    ("f NaN", lambda: _receptance(freqs=[np.nan]), "freqs"),
    ("f not a number", lambda: _receptance(freqs=["x"]), "freqs"),
    ("two load positions", lambda: _receptance(load_z=[0.1, 0.2]), "load_z"),
    ("load position inf", lambda: _receptance(load_z=np.inf), "load_z"),
    ("direction", lambda: _receptance(load="up"), "load"),
    (
        "two observation points",
        lambda: moving_history(
            T,
            f_load=0.0,
            speed=20.0,
            load="vertical",
            response="vertical",
            z_obs=[0, 1],
            t=[0.0],
        ),
        "z_obs",
    ),
    ("unknown preset override", lambda: metro_gb60(foo=1), "foo"),
    ("unknown replace field", lambda: T.replace(foo=1), "foo"),
    ("string value", lambda: metro_gb60(E="2e11"), "Track.E"),
    ("bool value", lambda: metro_gb60(L=True), "Track.L"),
    ("negative spacing", lambda: metro_gb60(L=-0.6), "Track.L"),
    (
        "matrix positions NaN",
        lambda: receptance_matrix(T, [100.0], positions=[np.nan]),
        "positions",
    ),
    (
        "rolling speed above 0.8 x the critical speed",
        lambda: build_moving_table(T, [0.3], speed=400.0, freqs=[2.0, 5.0], n_harmonics=2),
        "speed",
    ),
    (
        "rolling: v/L above the table's top frequency",
        lambda: build_moving_table(T, [0.3], speed=30.0, freqs=[2.0, 40.0], n_harmonics=2),
        "speed",
    ),
    (
        "rolling: negative harmonics",
        lambda: build_moving_table(T, [0.3], speed=20.0, freqs=[2.0, 50.0], n_harmonics=-1),
        "n_harmonics",
    ),
]


@pytest.mark.parametrize("what, call, names", API_CASES, ids=[c[0] for c in API_CASES])
def test_api_refuses_with_the_parameter_named(what, call, names):
    """Each call raises ValueError whose message names the parameter (no TypeError, no
    NaN, no silent use of a first element)."""
    with pytest.raises(ValueError, match=names):
        call()


def test_numpy_scalars_are_accepted():
    """np.float32 / np.int64 values are real numbers: accepted and stored as float."""
    t = metro_gb60(E=np.float32(2.1e11), L=np.int64(1))
    assert isinstance(t.E, float) and t.L == 1.0


@pytest.mark.parametrize("content", [b"\xff\xfe E = 1", None], ids=["not-utf8", "directory"])
def test_track_load_refuses_unreadable_files(tmp_path, content):
    path = tmp_path / "track.toml"
    if content is None:
        path.mkdir()
        expect = "directory"
    else:
        path.write_bytes(content)
        expect = "UTF-8"
    with pytest.raises(ValueError, match=expect):
        Track.load(path)


@pytest.mark.parametrize(
    "changes",
    [dict(L=1000.0), dict(E=1.0), dict(kv=1e15), dict(eta=1e-9), dict(R=1.0)],
    ids=["L=1000", "E=1", "kv=1e15", "eta=1e-9", "R=1"],
)
def test_extreme_valid_tracks_give_finite_results_or_refuse(changes):
    """Extreme but valid tracks: receptance, matrix and decay rate are finite, or a
    ValueError says the track is outside the solver's range; never NaN."""
    t = T.replace(**changes)
    for call in (
        lambda: receptance(
            t, [50.0, 1000.0], z=0.1, load_z=0.1, load="vertical", response="vertical"
        ),
        lambda: receptance_matrix(t, [200.0], positions=[0.1]),
        lambda: decay_rate(t, direction="lateral", bands=[500.0], points_per_band=1).rates,
    ):
        try:
            out = call()
        except ValueError as exc:
            assert "Track" in str(exc) or "track" in str(exc)
        else:
            assert np.all(np.isfinite(out))


SCENARIO_CASES = [
    (
        "NaN roughness amplitude",
        dict(roughness={"type": "sinusoid", "amplitude": float("nan"), "wavelength": 0.05}),
        "roughness.amplitude",
    ),
    (
        "string roughness amplitude",
        dict(roughness={"type": "sinusoid", "amplitude": "big", "wavelength": 0.05}),
        "roughness.amplitude",
    ),
    (
        "missing roughness field",
        dict(roughness={"type": "sinusoid", "amplitude": 1e-5}),
        "wavelength",
    ),
    (
        "zero wavelength",
        dict(roughness={"type": "sinusoid", "amplitude": 1e-5, "wavelength": 0.0}),
        "roughness.wavelength",
    ),
    ("step larger than the duration", dict(step=1.0, duration=0.5), "duration"),
    ("huge duration", dict(duration=1e6), "duration"),
    ("max_iterations = 0", dict(solver={"max_iterations": 0}), "max_iterations"),
    ("max_iterations not an integer", dict(solver={"max_iterations": 2.5}), "max_iterations"),
    ("unknown track key", dict(track={"preset": "metro_gb60", "foo": 1}), "foo"),
    ("track not a table", dict(track=5), "track"),
    ("unknown preset", dict(track={"preset": "nope"}), "preset"),
    ("cant a string", dict(curve={"cant": "high"}), "curve.cant"),
    ("negative speed", dict(speed=-3.0), "speed"),
    ("rails = 3", dict(rails=3), "rails"),
    ("rails = 2.0 (a float)", dict(rails=2.0), "rails must be 1 or 2"),
    (
        "random roughness, lambda_min = 1e-7 m (refused before 8.5 GiB are synthesised)",
        dict(roughness={"type": "random", "seed": 1, "lambda_min": 1e-7}),
        "tenth of the period of the shortest roughness wavelength",
    ),
    ("unknown field", dict(colour="red"), "colour"),
    (
        "rolling: step too coarse",
        dict(contact="rolling", speed=100.0, step=2e-4, roughness={"type": "none"}),
        "step = 0.0002 s is too coarse for the fastener-passing",
    ),
    (
        "step does not resolve the contact",
        dict(contact="fixed", step=1e-3, roughness={"type": "none"}),
        "step = 0.001 s does not resolve the wheel-rail contact",
    ),
    (
        "rolling: speed above 0.8 x the critical speed",
        dict(contact="rolling", speed=450.0, roughness={"type": "none"}),
        "speed = 450 m/s is above 0.8 x the lowest free-wave phase speed",
    ),
    (
        "fixed: speed above 0.8 x the critical speed",
        dict(contact="fixed", speed=1e5, roughness={"type": "none"}),
        "speed = 100000 m/s is above 0.8 x the lowest free-wave phase speed",
    ),
]


@pytest.mark.parametrize("what, changes, names", SCENARIO_CASES, ids=[c[0] for c in SCENARIO_CASES])
def test_scenario_fields_are_validated_before_anything_runs(what, changes, names):
    base = dict(load(builtin("sinusoid")).source)
    with pytest.raises(ValueError, match=names):
        from_mapping(base | changes)


def _cli(*args):
    return main(list(args))


def test_cli_outputs_checked_before_work(tmp_path, capsys):
    """-o pointing at a folder, under a file, or into an unwritable folder; demo --out at an
    existing file: exit 2 with the path named, before any computation."""
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    cases = [
        (["receptance", "-o", str(tmp_path)], "folder"),
        (["receptance", "-o", str(a_file / "out.csv")], "is a file"),
        (["demo", "--out", str(a_file)], "is a file"),
        (["build-fmu", "-o", str(tmp_path)], "folder"),
        (["export-ssp", "--scenario", "sinusoid", "-o", str(tmp_path)], "folder"),
    ]
    if os.geteuid() != 0:  # root can write anywhere
        locked = tmp_path / "locked"
        locked.mkdir()
        locked.chmod(0o500)
        cases.append((["receptance", "-o", str(locked / "r.csv")], "not writable"))
    for argv, expect in cases:
        with pytest.raises(SystemExit) as info:
            _cli(*argv)
        assert info.value.code == 2, argv
        assert expect in capsys.readouterr().err, argv


@pytest.mark.parametrize("command", ["receptance", "decay"])
@pytest.mark.parametrize("bounds", [("10", "inf"), ("nan", "100"), ("100", "10")])
def test_cli_frequency_range_refused_before_any_numpy_work(tmp_path, capsys, command, bounds):
    """A non-finite or reversed --fmin/--fmax: exit 2 naming the range, before numpy sees
    it (an infinite --fmax used to reach np.geomspace and leak a RuntimeWarning)."""
    import warnings

    argv = [command, "--fmin", bounds[0], "--fmax", bounds[1]]
    argv += ["-o", str(tmp_path / "out.csv")] if command == "receptance" else []
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert _cli(*argv) == 2
    assert "fmin <= fmax < inf" in capsys.readouterr().err


@pytest.mark.parametrize("span", ["0", "-1", "nan", "inf", "1e"])
def test_moving_history_span_is_validated(tmp_path, capsys, span):
    """moving --t-span that is not a finite time > 0: exit 2 naming the option and the
    range, before any work (an infinite or NaN span reached np.linspace, leaked a
    RuntimeWarning and was refused as "times" without naming the option; zero and
    negative spans were taken silently)."""
    import warnings

    with warnings.catch_warnings(), pytest.raises(SystemExit) as info:
        warnings.simplefilter("error")
        _cli("moving", "--t-span", span, "-o", str(tmp_path / "mv"))
    assert info.value.code == 2
    assert "--t-span must be a finite number > 0 s" in capsys.readouterr().err
    assert not (tmp_path / "mv").exists()


@pytest.mark.parametrize("fmax", ["1.7976931348623157e308", "2e6"])
@pytest.mark.parametrize(
    "command, message",
    [("receptance", "--fmin..--fmax spans 1 to"), ("decay", "band range must satisfy 0.001")],
)
def test_frequency_range_beyond_the_band_is_refused_without_a_warning(
    tmp_path, capsys, fmax, command, message
):
    """--fmax beyond the solver's band (up to the largest float), receptance and decay:
    exit 2 naming the range and the band, with no RuntimeWarning. The property test of the
    CLI found numpy's geomspace overflowing in its power before the range check refused
    the grid; decay's third-octave centres overflowed likewise and were then refused as
    "NaN or infinite" bands."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        status = _cli(command, "--fmin", "1", "--fmax", fmax, "-o", str(tmp_path / "r.csv"))
    assert status == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "r.csv").exists()


@pytest.mark.parametrize("step", ["0", "-1", "1", "nan"])
def test_check_fmu_step_is_validated(track_fmu, step, capsys):
    """check-fmu --step outside 1e-7..1e-4 s: exit 2 naming the step (it used to divide by
    zero or report a meaningless 100 %)."""
    assert _cli("check-fmu", str(track_fmu), "--step", step) == 2
    assert "step" in capsys.readouterr().err


@pytest.fixture(scope="module")
def reference_copy(tmp_path_factory):
    src = regress.Path(regress.__file__).resolve().parent / "references" / "sinusoid"
    return src


def _damaged(tmp_path, src, name, edit):
    ref = tmp_path / "ref"
    shutil.copytree(src, ref)
    path = ref / name
    path.write_text(edit(path.read_text(encoding="utf-8")), encoding="utf-8")
    return ref


def _replace_first_time(text):
    lines = text.splitlines(keepends=True)
    first = lines[1].split(",", 1)
    lines[1] = "nan," + first[1]
    return "".join(lines)


REFERENCE_CASES = [
    ("NaN in the time column", "sinusoid_ref.csv", _replace_first_time, "non-finite"),
    ("one-row inputs", "sinusoid_in.csv", lambda t: "".join(t.splitlines(True)[:2]), "row"),
    ("49-row inputs", "sinusoid_in.csv", lambda t: "".join(t.splitlines(True)[:50]), "time column"),
    (
        "bad .opt value",
        "sinusoid_ref.opt",
        lambda t: t.replace("StepSize, ", "StepSize, x"),
        "sinusoid_ref.opt",
    ),
]


@pytest.mark.parametrize(
    "what, name, edit, expect", REFERENCE_CASES, ids=[c[0] for c in REFERENCE_CASES]
)
def test_damaged_reference_is_refused_before_running(
    what, name, edit, expect, reference_copy, tmp_path
):
    """A damaged reference folder is refused with the file named, before the (long) run:
    cache=None would build FMUs, so reaching the run would take minutes, not milliseconds."""
    ref = _damaged(tmp_path, reference_copy, name, edit)
    with pytest.raises(ValueError, match=expect):
        regress.check(builtin("sinusoid"), ref, cache=tmp_path / "no_cache")
    assert not (tmp_path / "no_cache").exists()


def test_record_refuses_an_existing_reference(tmp_path, reference_copy):
    """regress record --into a folder holding a reference refuses without --force (and
    without running)."""
    into = tmp_path / "ref"
    shutil.copytree(reference_copy, into)
    before = sorted(p.name for p in into.iterdir())
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "curvetrack",
            "regress",
            "record",
            "--scenario",
            "sinusoid",
            "--into",
            str(into),
            "--cache",
            str(tmp_path / "no_cache"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2 and "--force" in proc.stderr
    assert sorted(p.name for p in into.iterdir()) == before
    assert not (tmp_path / "no_cache").exists()


def test_refusal_storm_then_clean_cosimulation(rolling_track_fmu, rolling_native_fmu, tmp_path):
    """One process refuses thousands of bad FMU calls of every kind (NaN/inf inputs,
    outputs and build parameters set, unknown value references, bad steps and times, calls
    out of sequence, double close) in 10 fresh instances of each FMU (both runtimes of the
    track, rolling contacts as in every built-in scenario, and of the vehicle), then
    co-simulates: the forces equal a clean run made
    before, exactly for the pythonfmu FMUs (same arithmetic) and within 1e-6 N for the
    native ones (the runtimes agree to 1e-12 relative of ~60 kN). Run in a child process
    so that a crash fails this test only."""
    from vehicle_demo import fmu_cache

    sc = load(builtin("sinusoid"))
    vehicle = fmu_cache.vehicle_fmu_for(sc, tmp_path)
    native_vehicle = fmu_cache.vehicle_fmu_for(sc, tmp_path, "native")
    script = os.path.join(os.path.dirname(__file__), "refusal_storm.py")
    proc = subprocess.run(
        [
            sys.executable,
            script,
            *map(str, (rolling_track_fmu, vehicle, rolling_native_fmu, native_vehicle)),
        ],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    import json

    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["refused"] >= 4 * 10 * 10 * 14
    python_diff, native_diff = result["max_force_difference_N"]
    assert python_diff == 0.0
    assert native_diff < 1e-6


def _seeded_cache(tmp_path, track_fmu, scenario_file):
    from vehicle_demo import fmu_cache

    cache = tmp_path / "cache"
    cache.mkdir()
    shutil.copy2(track_fmu, fmu_cache.track_fmu_path(load(scenario_file), cache))
    return cache


def _demo_command(scenario, cache, out):
    return [sys.executable, "-m", "curvetrack", "demo", "--scenario", str(scenario)] + [
        "--cache",
        str(cache),
        "--out",
        str(out),
    ]


SHORT = """name = "short"
duration = {duration}
speed = 22.222
[roughness]
type = "sinusoid"
amplitude = 2e-5
wavelength = 0.05
"""


def test_demo_leaves_nothing_in_the_temp_folder(tmp_path, rolling_track_fmu):
    """A demo run extracts FMUs into the temp folder and removes them when done."""
    scenario = tmp_path / "short.toml"
    scenario.write_text(SHORT.format(duration=0.002))
    cache = _seeded_cache(tmp_path, rolling_track_fmu, scenario)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    proc = subprocess.run(
        _demo_command(scenario, cache, tmp_path / "out"),
        capture_output=True,
        text=True,
        timeout=300,
        env=os.environ | {"TMPDIR": str(tmp)},
    )
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "out" / "forces.csv").exists()
    assert list(tmp.iterdir()) == []


@pytest.mark.parametrize("interrupts", [1, 2], ids=["one Ctrl-C", "two Ctrl-C 0.3 s apart"])
def test_ctrl_c_keeps_the_results_so_far(interrupts, tmp_path, rolling_track_fmu):
    """SIGINT during a long demo, once or twice 0.3 s apart (the second used to arrive while
    the outputs were being written and leave no file at all): exit status 130, a one-line
    message (no traceback), forces.csv holding the communication points computed before
    the interrupt under a "# PARTIAL" header line, and summary.json saying the run is
    incomplete, where it stopped (the last time in forces.csv) and why; it used to give
    the scenario's duration with nothing marking the run as partial."""
    import json
    import signal
    import time

    scenario = tmp_path / "long.toml"
    scenario.write_text(SHORT.format(duration=5.0))
    cache = _seeded_cache(tmp_path, rolling_track_fmu, scenario)
    out = tmp_path / "out"
    proc = subprocess.Popen(
        _demo_command(scenario, cache, out),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    # The progress bar (on stderr, "\r  [###   ]  12.0 %", after 2 s of stepping) shows the
    # run is under way.
    seen = ""
    while proc.poll() is None and "%" not in seen:
        seen += proc.stderr.read(1)
    time.sleep(1.0)
    for k in range(interrupts):
        if k:
            time.sleep(0.3)
        proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted at t =" in seen + err and "Traceback" not in err
    lines = (out / "forces.csv").read_text().splitlines()
    rows = [r for r in lines if r[:1].isdigit()]
    assert 100 < len(rows) < 5.0 / 2e-5
    assert any(r.startswith("# PARTIAL: the run stopped at t =") for r in lines)
    info = json.loads((out / "summary.json").read_text())
    assert info["complete"] is False and "interrupted" in info["incomplete_reason"]
    assert info["time_reached_s"] == pytest.approx(float(rows[-1].split(",")[0]), abs=1e-9)
    assert info["duration_s"] == 5.0


def test_complete_run_and_failed_run_are_marked(tmp_path):
    """`write_results` marks a complete run ``"complete": true`` and a run stopped by a
    failure (here the contact loop) ``false`` with the reason and the time reached, with a
    PARTIAL line in forces.csv; every file is written through a temporary name (none left
    behind)."""
    import json

    from vehicle_demo.results import write_results
    from vehicle_demo.scenario import builtin, load

    sc = load(builtin("smooth_rail"))
    n = 50
    res = {
        "time_s": np.arange(n) * sc.step,
        "force": np.tile([6.4e4, 1e4, 6.4e4, 1e4], (n, 1)),
        "rail_disp": np.zeros((n, 4)),
        "wheel_disp": np.zeros((n, 2)),
        "iterations": np.ones(n, dtype=int),
    }
    write_results(sc, res, tmp_path / "done")
    assert json.loads((tmp_path / "done" / "summary.json").read_text())["complete"] is True
    assert "PARTIAL" not in (tmp_path / "done" / "forces.csv").read_text()
    why = "contact loop did not converge at t = 0.00098 s"
    write_results(sc, res, tmp_path / "failed", incomplete=why)
    info = json.loads((tmp_path / "failed" / "summary.json").read_text())
    assert info["complete"] is False and info["incomplete_reason"] == why
    assert info["time_reached_s"] == pytest.approx((n - 1) * sc.step)
    assert why in (tmp_path / "failed" / "forces.csv").read_text()
    for folder in ("done", "failed"):
        assert sorted(p.name for p in (tmp_path / folder).iterdir()) == [
            "force_spectrum.png",
            "forces.csv",
            "forces.png",
            "summary.json",
        ]


def test_full_disk_leaves_no_truncated_output_and_names_the_file(tmp_path):
    """A write that fails half-way (a full disk: here a file-size limit in a subprocess,
    RLIMIT_FSIZE, which makes writes past 64 kB fail with EFBIG) leaves no truncated
    forces.csv under its final name (it used to: the one output not written through a
    temporary file) and the error names the file."""
    script = f"""
import resource, signal, sys
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (65536, 65536))
import numpy as np
from pathlib import Path
from vehicle_demo.results import write_results
from vehicle_demo.scenario import builtin, load
sc = load(builtin("smooth_rail"))
n = 20000
res = {{"time_s": np.arange(n) * sc.step, "force": np.ones((n, 4)), "rail_disp": np.zeros((n, 4)),
       "wheel_disp": np.zeros((n, 2)), "iterations": np.ones(n, dtype=int)}}
try:
    write_results(sc, res, Path({str(tmp_path / "out")!r}))
except OSError as exc:
    print("ERROR", exc.filename, exc.strerror)
"""
    proc = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120
    )
    assert "ERROR" in proc.stdout, proc.stdout + proc.stderr
    assert "forces.csv" in proc.stdout and "cannot write" in proc.stdout
    assert not (tmp_path / "out" / "forces.csv").exists()
    assert [p.name for p in (tmp_path / "out").iterdir() if p.name.endswith(".part")] == []


# FMU refusals: (case, call on an initialised instance at t = 0, native status, pythonfmu
# status). "error"/"discard": the call itself returns that status; "then-discard": the call
# returns OK with an error-level message and the next doStep returns fmi2Discard (pythonfmu
# cannot return fmi2Error without crashing the host; see fmu_src.protocol.guard).
NAN = float("nan")
FMU_CASES = [
    (
        "NaN force",
        lambda s, vr: s.setReal([vr["force_vertical_1"]], [NAN]),
        "error",
        "then-discard",
    ),
    (
        "inf among good forces",
        lambda s, vr: s.setReal(
            [vr["force_vertical_1"], vr["force_lateral_1"]], [7e4, float("inf")]
        ),
        "error",
        "then-discard",
    ),
    (
        "set an output",
        lambda s, vr: s.setReal([vr["disp_vertical_1"]], [0.0]),
        "error",
        "then-discard",
    ),
    (
        "set a build parameter",
        lambda s, vr: s.setReal([vr["radius_m"]], [5.0]),
        "error",
        "then-discard",
    ),
    ("unknown valueReference", lambda s, vr: s.setReal([99999], [1.0]), "error", "then-discard"),
    (
        "start_in_equilibrium after init",
        lambda s, vr: s.setBoolean([vr["start_in_equilibrium"]], [False]),
        "error",
        "then-discard",
    ),
    ("h = 0", lambda s, vr: s.doStep(0.0, 0.0), "discard", "discard"),
    ("h = 5e-324", lambda s, vr: s.doStep(0.0, 5e-324), "discard", "discard"),
    ("h NaN", lambda s, vr: s.doStep(0.0, NAN), "discard", "discard"),
    ("time backwards", lambda s, vr: s.doStep(-1e-3, 2e-5), "error", "discard"),
    ("time NaN", lambda s, vr: s.doStep(NAN, 2e-5), "error", "discard"),
]
STATUS = {"discard": 2, "error": 3}


@pytest.mark.parametrize("runtime", ["native", "pythonfmu"])
@pytest.mark.parametrize("case, call, native, python", FMU_CASES, ids=[c[0] for c in FMU_CASES])
def test_fmu_refusal_status_and_nothing_changed(request, runtime, case, call, native, python):
    """Each bad call gets the documented status and a logged message, changes nothing
    (same displacement before and after), and the instance then steps normally."""
    from fmpy.fmi1 import FMICallException

    from fmu_src.fmi import FmuInstance

    fmu = request.getfixturevalue("native_fmu" if runtime == "native" else "track_fmu")
    expect = native if runtime == "native" else python
    with FmuInstance(fmu, "refusal") as f:
        s, vr = f.slave, f.vr
        forces = [vr[f"force_{c}"] for c in ("vertical_1", "lateral_1", "vertical_2", "lateral_2")]
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setReal(forces, [6e4, 1e4, 6e4, 1e4])
        s.exitInitializationMode()
        before = s.getReal([vr["disp_vertical_1"], vr["disp_lateral_1"]])
        n_messages = len(f.messages)
        if expect == "then-discard":
            call(s, vr)
            with pytest.raises(FMICallException) as info:
                s.doStep(0.0, 2e-5)
            assert info.value.status == STATUS["discard"]
        else:
            with pytest.raises(FMICallException) as info:
                call(s, vr)
            assert info.value.status == STATUS[expect]
        assert len(f.messages) > n_messages  # the reason was logged
        assert s.getReal([vr["disp_vertical_1"], vr["disp_lateral_1"]]) == before
        s.setReal(forces, [6e4, 1e4, 6e4, 1e4])
        s.doStep(0.0, 2e-5)
        assert all(math.isfinite(v) for v in s.getReal([vr["disp_vertical_1"]]))


@pytest.mark.parametrize("runtime", ["native", "pythonfmu"])
def test_fmu_calls_out_of_sequence(request, runtime):
    """doStep before initialisation and after terminate are refused (fmi2Error native,
    fmi2Discard pythonfmu); freeing twice through our wrapper is harmless."""
    from fmpy.fmi1 import FMICallException

    from fmu_src.fmi import FmuInstance

    fmu = request.getfixturevalue("native_fmu" if runtime == "native" else "track_fmu")
    status = STATUS["error" if runtime == "native" else "discard"]
    f = FmuInstance(fmu, "sequence")
    s = f.slave
    with pytest.raises(FMICallException) as info:
        s.doStep(0.0, 2e-5)
    assert info.value.status == status
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.doStep(0.0, 2e-5)
    s.terminate()
    with pytest.raises(FMICallException) as info:
        s.doStep(2e-5, 2e-5)
    assert info.value.status == status
    f.close()
    f.close()


def test_variable_step_master_keeps_constant_memory(gb60_table):
    """1000 distinct step sizes: the stepper keeps at most CACHE_SIZE discretisations (it
    used to keep every size: 237 MiB for 40,000 sizes), and the state stays finite."""
    from fmu_src.build import build_description
    from fmu_src.track_runtime.model_file import model_text, read_model
    from fmu_src.track_runtime.stepper import CACHE_SIZE, Stepper

    table, model = gb60_table
    st = Stepper(read_model(model_text(model.to_dict(), build_description(table, model))))
    st.reset(np.array([6e4, 1e4, 6e4, 1e4]))
    rng = np.random.default_rng(1)
    for h in 1e-5 * (1 + rng.random(1000)):
        st.set_input(np.array([6e4, 1e4, 6e4, 1e4]))
        st.step(float(h))
        assert st.cached_discretisations <= CACHE_SIZE
    assert np.all(np.isfinite(st.outputs()[0]))


@pytest.mark.parametrize(
    "argv, expect",
    [
        (["build-fmu", "--speed", "80km/h", "--table", "t.npz"], "--table"),
        (["build-fmu", "--speed", "-5"], "speed"),
        (["build-fmu", "--speed", "fast"], "speed"),
    ],
    ids=["with-table", "negative", "not-a-number"],
)
def test_rolling_build_options_are_checked_first(argv, expect, tmp_path, capsys):
    """build-fmu --speed refuses what it cannot build before the (minutes-long) moving
    table: exit 2 naming the option."""
    assert _cli(*argv, "-o", str(tmp_path / "r.fmu")) == 2
    assert expect in capsys.readouterr().err


def test_contact_limit_is_checked_before_any_work(gb60):
    """33 contacts (66 channels, beyond the native runtime's 64) are refused by the build
    at once, naming the limit, for fixed and rolling contacts: they used to build for
    minutes and give an FMU that failed every instantiation. The limit is the C runtime's
    own (read from ``native/curvetrack_model.h``), and the Track fields fit its track
    records."""
    import re
    import time

    from curvetrack_core.fields import TRACK_FIELDS
    from fmu_src.build import MAX_CONTACTS, build_fmu, rolling_model_text
    from fmu_src.native_build import NATIVE

    header = (NATIVE / "curvetrack_model.h").read_text(encoding="utf-8")
    channels = int(re.search(r"#define CT_MAX_CHANNELS (\d+)", header).group(1))
    records = int(re.search(r"#define CT_MAX_TRACK (\d+)", header).group(1))
    assert 2 * MAX_CONTACTS == channels and len(TRACK_FIELDS) <= records
    contacts = [0.3 + 0.6 * i for i in range(MAX_CONTACTS + 1)]
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=f"1 to {MAX_CONTACTS} contacts"):
        build_fmu(gb60, "/nonexistent/never.fmu", contacts=contacts)
    with pytest.raises(ValueError, match=f"1 to {MAX_CONTACTS} contacts"):
        rolling_model_text(gb60, speed=20.0, contacts=contacts)
    assert time.perf_counter() - t0 < 1.0


def test_steps_differing_in_the_last_bits_reuse_one_discretisation(gb60_table):
    """The steps fmpy passes, (k+1)h - kh (h in the last bits), are the fixed step h: the
    Python stepper keeps three discretisations (the size, and the transitions from the
    start and from a step of that size) over 5000 steps,
    where it used to discretise at every call (rolling pythonfmu: 16 ms a step), and its
    outputs equal the fixed-step run bit for bit. The tolerance is the native runtime's
    (the same constant in its header)."""
    import re

    from fmu_src.build import build_description
    from fmu_src.native_build import NATIVE
    from fmu_src.track_runtime.model_file import model_text, read_model
    from fmu_src.track_runtime.stepper import STEP_RTOL, Stepper

    header = (NATIVE / "curvetrack_model.h").read_text(encoding="utf-8")
    assert float(re.search(r"#define CT_STEP_RTOL (\S+)", header).group(1)) == STEP_RTOL
    table, model = gb60_table
    text = model_text(model.to_dict(), build_description(table, model))
    h, n = 2e-5, 5000
    runs = []
    for steps in ([h] * n, [(k + 1) * h - k * h for k in range(n)]):
        st = Stepper(read_model(text))
        st.reset(np.array([6e4, 1e4, 6e4, 1e4]))
        y = []
        for k, hk in enumerate(steps):
            st.set_input(np.array([6e4 + 5e3 * np.sin(0.01 * k), 1e4, 6e4, 1e4]))
            y.append(st.outputs()[0])
            st.step(hk)
        assert st.cached_discretisations <= 3
        runs.append(np.array(y))
    assert len({(k + 1) * h - k * h for k in range(n)}) > 1  # the steps do differ
    assert np.array_equal(runs[0], runs[1])


def test_cycling_step_sizes_are_not_recomputed(gb60_table):
    """A host cycling through 9 step sizes (which thrashed the 8-slot cache: 15.6 µs per
    step against 1.7 µs) keeps every discretisation after the first cycle, in the Python
    stepper; the native runtime keeps as many (the same constant in its header)."""
    import re

    from fmu_src.build import build_description
    from fmu_src.native_build import NATIVE
    from fmu_src.track_runtime.model_file import model_text, read_model
    from fmu_src.track_runtime.stepper import CACHE_SIZE, Stepper

    header = (NATIVE / "curvetrack_model.h").read_text(encoding="utf-8")
    assert int(re.search(r"#define CT_CACHE (\d+)", header).group(1)) == CACHE_SIZE
    table, model = gb60_table
    st = Stepper(read_model(model_text(model.to_dict(), build_description(table, model))))
    st.reset(np.array([6e4, 1e4, 6e4, 1e4]))
    sizes = [1e-5 * (1 + 0.1 * k) for k in range(9)]
    computed = []
    original = st._coefficients.__func__

    def counting(self, h):
        if h not in self._cache:
            computed.append(h)
        return original(self, h)

    st._coefficients = counting.__get__(st)
    for cycle in range(3):
        for h in sizes:
            st.set_input(np.array([6e4, 1e4, 6e4, 1e4]))
            st.step(h)
        if cycle == 0:
            first = len(computed)
    assert first > 0 and len(computed) == first  # nothing recomputed after the first cycle


def test_corrupt_fmus_are_named_and_cached_ones_rebuilt(tmp_path, capsys):
    """`check-fmu` of a file that is not a zip, and any FMU opened for a run that is
    truncated, are refused naming the file (they used to give BadZipFile tracebacks); a
    truncated FMU in the cache is said to be corrupt on stderr and rebuilt, and the run
    goes on with the rebuilt one."""
    from fmu_src.fmi import FmuInstance, check_fmu_file
    from vehicle_demo import fmu_cache
    from vehicle_demo.scenario import builtin, from_mapping, load

    junk = tmp_path / "notzip.fmu"
    junk.write_text("not a zip")
    assert main(["check-fmu", str(junk), "-o", str(tmp_path / "a.png")]) == 2
    assert "notzip.fmu is not a complete zip archive" in capsys.readouterr().err
    sc = from_mapping(dict(load(builtin("smooth_rail")).source, contact="fixed"))
    cache = tmp_path / "cache"
    cache.mkdir()
    good = fmu_cache.vehicle_fmu_for(sc, cache)
    data = good.read_bytes()
    good.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="TwoAxleVehicle.*not a complete zip archive"):
        FmuInstance(good, "truncated")
    again = fmu_cache.vehicle_fmu_for(sc, cache)
    assert again == good and check_fmu_file(again) == again
    assert "rebuilding it" in capsys.readouterr().err


def test_random_profile_size_is_bounded_before_synthesis():
    """A random roughness profile that would need more than MAX_SAMPLES samples (16 per
    lambda_min over the track length) is refused with the count and the limit before any
    array is allocated."""
    import time

    from vehicle_demo.vehicle_runtime.roughness import MAX_SAMPLES, RandomProfile

    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=r"profile samples.*at most 5e\+07"):
        RandomProfile(seed=1, length=1e6, lambda_min=1e-3)
    assert time.perf_counter() - t0 < 0.1 and MAX_SAMPLES == 5e7


BAD_VALUES = [math.inf, math.nan, None, [3], "3", True, 2.5, 10**7]


def _api_calls():
    """(argument, call taking the bad value) for the public functions' size and tolerance
    arguments."""
    from curvetrack_core.decay import decay_rate
    from curvetrack_core.moving import history_grid, moving_transfer_harmonics
    from curvetrack_core.receptance import receptance

    t = metro_gb60()
    rec = dict(load="vertical", load_z=0.3, z=0.3, response="vertical")
    mth = dict(speed=20.0, contacts=[0.3])
    return [
        ("n_harmonics", lambda v: receptance(t, [100.0], n_harmonics=v, **rec)),
        ("rtol", lambda v: receptance(t, [100.0], rtol=v, **rec)),
        ("points_per_band", lambda v: decay_rate(t, direction="vertical", points_per_band=v)),
        ("n_freq", lambda v: history_grid(t, 100.0, 20.0, n_freq=v)),
        ("kappa_max", lambda v: history_grid(t, 100.0, 20.0, kappa_max=v)),
        ("n_harmonics", lambda v: moving_transfer_harmonics(t, [100.0], n_harmonics=v, **mth)),
        ("rtol", lambda v: moving_transfer_harmonics(t, [100.0], n_harmonics=1, rtol=v, **mth)),
        (
            "kappa_max",
            lambda v: moving_transfer_harmonics(t, [100.0], n_harmonics=1, kappa_max=v, **mth),
        ),
    ]


@pytest.mark.parametrize("index", range(8))
@pytest.mark.parametrize("value", BAD_VALUES, ids=[repr(v) for v in BAD_VALUES])
def test_api_arguments_are_checked_naming_them(index, value):
    """Size and tolerance arguments given inf, NaN, None, a list, a string, a bool, a
    non-integral number or a size that would exhaust memory raise ValueError naming the
    argument and its range, at once (they raised OverflowError, TypeError, a ValueError
    naming nothing, or MemoryError after trying to allocate 43 GiB). For rtol, 2.5 and
    10**7 are out of range too (at most 0.1); for kappa_max, 10**7 rad/m (at most 1e6)."""
    import time

    name, call = _api_calls()[index]
    if value is None and name == "n_harmonics" and index == 0:
        return  # receptance: n_harmonics=None is the exact lattice sum, its default
    if name == "kappa_max" and (value is None or value == 2.5):
        return  # None: the default wavenumber range; 2.5 rad/m is a valid one
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=name):
        call(value)
    assert time.perf_counter() - t0 < 5.0


@pytest.mark.parametrize(
    "value",
    [np.array([100.0 + 1j]), 100j, [True, False]],
    ids=["complex array", "complex", "bools"],
)
def test_complex_and_boolean_frequencies_and_speeds_are_refused(value):
    """Complex frequencies used to be cast to real with numpy's ComplexWarning only, and
    speed=True was taken as 1 m/s; both are refused naming the argument."""
    from curvetrack_core.moving import check_speed
    from curvetrack_core.receptance import receptance

    with pytest.raises(ValueError, match="freqs"):
        receptance(metro_gb60(), value, load="vertical", load_z=0.3, z=0.3, response="vertical")
    with pytest.raises(ValueError, match="speed"):
        check_speed(True)
