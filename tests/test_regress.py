"""Regression references of wheel–rail forces: shipped references, sensitivity, bad folders."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from vehicle_demo import fmu_cache, regress
from vehicle_demo.scenario import builtin, builtin_names, load

REFS = Path(regress.__file__).resolve().parent / "references"
#: Half the check's band on a 64 kN wheel (N): the bound for rounding-only differences.
HALF_BAND = 0.5 * (regress.ABS_TOL + regress.REL_TOL * 64e3)


@pytest.fixture(scope="module")
def cache(tmp_path_factory, rolling_track_fmu, rolling_native_fmu):
    """FMU cache seeded with the session's rolling track FMUs of both runtimes (the track,
    contacts and speed of every shipped scenario), so only the vehicle FMUs are built
    here."""
    root = tmp_path_factory.mktemp("fmu_cache")
    sc = load(builtin("sinusoid"))
    shutil.copy2(rolling_track_fmu, fmu_cache.track_fmu_path(sc, root))
    shutil.copy2(rolling_native_fmu, fmu_cache.track_fmu_path(sc, root, "native"))
    return root


@pytest.mark.parametrize(
    "name, runtime",
    [
        ("sinusoid", "pythonfmu"),
        ("dipped_joint", "native"),
        ("default", "native"),
        ("smooth_rail", "native"),
        # Their own rolling track FMUs (a ballasted track; a failed fastener): about a
        # minute of build each.
        pytest.param("ballasted", "native", marks=pytest.mark.slow),
        pytest.param("failed_fastener", "native", marks=pytest.mark.slow),
    ],
)
def test_shipped_references_pass(name, runtime, cache, tmp_path):
    """Re-running each shipped scenario reproduces its shipped reference inside the band
    (deterministic runs: deviations are at the 9-digit rounding of the CSV), in either
    runtime: the references were recorded with the pythonfmu FMUs, and the native ones
    give the same forces to 1e-9 relative (tests/test_native*.py), far inside the band.
    The longer scenarios run natively (the 1 s default scenario takes 26 s in pythonfmu).
    Every built-in scenario ships a reference (`test_every_builtin_scenario_has_a_reference`)."""
    res = regress.check(builtin(name), REFS / name, cache=cache, plot_dir=tmp_path, runtime=runtime)
    assert res.passed, res.table()
    assert res.excitation_max_deviation < 1e-12
    # Recorded with a multithreaded OpenBLAS: 2 and 4 threads give the same forces (to
    # 5e-4 N, measured), one thread another n = 0 fit (0.38 N, the single-thread test).
    limit = 0.01 if _blas_threads() > 1 else HALF_BAND
    assert all(c.max_deviation < limit for c in res.channels), res.table()
    assert res.plot is not None and res.plot.exists()


def _blas_threads() -> int:
    """Threads OpenBLAS runs with in this process: its environment variables, else the
    processors the process may use."""
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
        value = os.environ.get(var, "").strip()
        if value.isdigit() and int(value) > 0:
            return int(value)
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


def test_every_builtin_scenario_has_a_reference():
    """Each built-in scenario ships a reference folder whose scenario copy is the built-in
    file itself, so the references in the package are the ones users compare against."""
    names = builtin_names()
    assert len(names) >= 6
    for name in names:
        folder = REFS / name
        assert (folder / f"{name}_ref.csv").is_file(), name
        assert (folder / f"{name}.toml").read_bytes() == builtin(name).read_bytes(), name


def test_stiffer_fastener_fails_the_check(cache, tmp_path):
    """A fastener stiffness 20 % higher moves the forces out of the band: `check` reports
    FAIL and the CLI exits non-zero with the per-channel table. The sinusoid scenario runs
    with fixed contacts here, against a reference recorded in the same way: the stationary
    track FMU of each track builds in seconds, where a rolling one takes over a minute, and
    the check compares forces whatever the contact mode; the FMUs are native, as
    recording and checking use the same runtime either way."""
    base = builtin("sinusoid").read_text()
    assert 'contact = "rolling"' in base
    base = base.replace('contact = "rolling"', 'contact = "fixed"')
    (tmp_path / "base").mkdir()
    (tmp_path / "base" / "sinusoid.toml").write_text(base)
    native = dict(cache=cache, runtime="native")
    ref = regress.record(tmp_path / "base" / "sinusoid.toml", tmp_path / "ref", **native)
    assert regress.check(tmp_path / "base" / "sinusoid.toml", ref, **native).passed
    scen = tmp_path / "sinusoid.toml"
    scen.write_text(base.replace("R = 300.0", "R = 300.0\nkv = 72e6"))
    res = regress.check(scen, ref, **native)
    assert not res.passed
    assert max(c.max_deviation for c in res.channels if "vertical" in c.name) > 50.0
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "curvetrack",
            "regress",
            "check",
            "--scenario",
            str(scen),
            "--reference",
            str(ref),
            "--cache",
            str(cache),
            "--runtime",
            "native",
            "--plot-dir",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 1 and "FAIL" in proc.stdout and "force_vertical_1" in proc.stdout


@pytest.mark.slow  # a rolling build and a co-simulation in a fresh process: about 2 min
def test_a_single_threaded_blas_build_stays_inside_the_band(tmp_path):
    """The rolling track built afresh with a single-threaded OpenBLAS (a machine with other
    cores or another BLAS rounds the fit's least-squares sums differently) still passes
    the shipped sinusoid reference, recorded with the multithreaded default: the band is
    there for such differences. Measured: up to 0.38 N on the vertical forces, where the
    band is 1.1 N (0.5 N + 1e-5 of 64 kN). The deviation must stay under half the band, so
    that a build grown more sensitive to rounding shows here before users' checks fail."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    out = tmp_path / "check"
    code = (
        "import json, sys; from pathlib import Path; from vehicle_demo import regress; "
        "from vehicle_demo.scenario import builtin; "
        f"r = regress.check(builtin('sinusoid'), Path({str(REFS / 'sinusoid')!r}), "
        f"cache=Path({str(tmp_path / 'cache')!r}), plot_dir=Path({str(out)!r}), "
        "runtime='native'); "
        "print(json.dumps([r.passed, max(c.max_deviation for c in r.channels)]))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=1200
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    passed, worst = json.loads(proc.stdout.strip().splitlines()[-1])
    assert passed and worst < HALF_BAND, worst


def _copy(tmp_path):
    dst = tmp_path / "ref"
    shutil.copytree(REFS / "sinusoid", dst)
    return dst


def test_bad_reference_folders_are_reported(tmp_path, cache):
    """Missing files, mismatched channels and a different step give clear errors; nothing
    is ever reported as a pass."""
    scen = builtin("sinusoid")
    ref = _copy(tmp_path)
    (ref / "sinusoid_in.csv").unlink()
    with pytest.raises(ValueError, match="sinusoid_in.csv is missing"):
        regress.check(scen, ref, cache=cache)
    ref = _copy(tmp_path / "b")
    csv = ref / "sinusoid_ref.csv"
    csv.write_text(csv.read_text().replace('"force_lateral_2"', '"force_axial_2"', 1))
    with pytest.raises(ValueError, match="do not match"):
        regress.check(scen, ref, cache=cache)
    ref = _copy(tmp_path / "c")
    opt = ref / "sinusoid_ref.opt"
    opt.write_text(opt.read_text().replace("StepSize, 2e-05", "StepSize, 1e-05"))
    with pytest.raises(ValueError, match="differs from the scenario"):
        regress.check(scen, ref, cache=cache)
    with pytest.raises(ValueError, match="does not exist"):
        regress.check(scen, tmp_path / "nothing", cache=cache)


@pytest.mark.parametrize(
    "edit, field",
    [
        (("track.toml", "kv = ", "kv = 1.2e8 # "), "track.toml differs in kv"),
        (("vehicle.json", '"unsprung_mass": 710.0', '"unsprung_mass": 800.0'), "unsprung_mass"),
        (("sinusoid.toml", "amplitude = 2e-5", "amplitude = 3e-5"), "roughness.amplitude"),
    ],
    ids=["track kv", "vehicle mass", "scenario amplitude"],
)
def test_edited_reference_description_fails_naming_the_field(edit, field, tmp_path, cache):
    """A reference whose track, vehicle or scenario file was edited no longer describes the
    run it is checked against: the check fails (it used to pass: these files were only
    checked to exist) and names the file and the field, and the CLI exits 1, even though
    the forces themselves still match the re-run."""
    ref = _copy(tmp_path)
    name, old, new = edit
    path = ref / name
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))
    res = regress.check(builtin("sinusoid"), ref, cache=cache, runtime="native")
    assert not res.passed
    assert res.description_difference is not None and field in res.description_difference
    assert all(c.passed for c in res.channels)


def test_altered_excitation_fails_the_check(tmp_path, cache):
    """A reference whose recorded roughness input was zeroed fails the check (it used to
    print "excitation max deviation: 3.44e-05 m" and pass): the recorded excitation must
    equal the run's within EXCITATION_TOL of its largest value (1e-8; the file's 9
    significant digits round to 5e-10)."""
    ref = _copy(tmp_path)
    path = ref / "sinusoid_in.csv"
    lines = path.read_text().splitlines()
    zeroed = [lines[0]] + [ln.split(",")[0] + ",0,0" for ln in lines[1:]]
    path.write_text("\n".join(zeroed) + "\n")
    res = regress.check(builtin("sinusoid"), ref, cache=cache, runtime="native")
    assert not res.excitation_passed and not res.passed
    assert res.excitation_max_deviation > 1e-5
    assert all(c.passed for c in res.channels)


def test_unreadable_reference_files_are_named(tmp_path, cache):
    """A reference file replaced by binary garbage gives an error naming the file (it used
    to be "'utf-8' codec can't decode ..." alone), before anything is simulated."""
    for name in ("sinusoid_ref.csv", "sinusoid_ref.opt", "track.toml", "vehicle.json"):
        ref = _copy(tmp_path / name)
        (ref / name).write_bytes(bytes(range(128, 256)) * 4)
        with pytest.raises(ValueError, match=rf"{name}.*(not UTF-8|invalid|not valid)"):
            regress.check(builtin("sinusoid"), ref, cache=cache)


def test_record_refuses_an_unusable_folder_before_simulating(tmp_path, monkeypatch):
    """`record --into .` (the working folder, which the staged swap would replace) is
    refused at once naming the folder, with and without --force (it used to simulate the
    whole run and then fail with "PosixPath('.') has an empty name"); so is a folder
    whose parent cannot be written. No simulation is started."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "keep.txt").write_text("x")

    def never(*args, **kwargs):
        raise AssertionError("simulated before refusing the target")

    monkeypatch.setattr(regress, "_simulate", never)
    for force in (False, True):
        with pytest.raises(ValueError, match="working folder"):
            regress.record(builtin("sinusoid"), ".", force=force)
    with pytest.raises(ValueError, match="working folder"):
        regress.record(builtin("sinusoid"), tmp_path.parent, force=True)
    # A parent without write permission (as os.access reports it: root may write anyway).
    monkeypatch.setattr(regress.os, "access", lambda path, mode: False)
    with pytest.raises(ValueError, match="not writable"):
        regress.record(builtin("sinusoid"), tmp_path / "new" / "ref")
    assert (tmp_path / "keep.txt").read_text() == "x"
