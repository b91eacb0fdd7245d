"""Measured rail roughness (``[roughness] type = "measured"``): the file format, its
checks, the co-simulation and regression references."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from vehicle_demo import cosim, fmu_cache, regress
from vehicle_demo.native_vehicle import build_native_vehicle_fmu
from vehicle_demo.scenario import builtin, from_mapping, load

AMPLITUDE, WAVELENGTH = 2e-5, 0.05  # m: the built-in sinusoid scenario's


def _sinusoid_scenario(**changes):
    return from_mapping(dict(load(builtin("sinusoid")).source, contact="fixed", **changes))


def _write_profile(path, x, r, header="x_m,roughness_m"):
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(f"# a profile for the tests\n{header}\n")
        np.savetxt(fh, np.column_stack([x, r]), delimiter=",", fmt="%.17g")
    return path


def _measured(tmp_path, sc, x, r, name="profile.csv"):
    """The scenario ``sc`` with its roughness read from a file of (x, r), the scenario file
    written beside it (so that the relative path resolves there)."""
    _write_profile(tmp_path / name, x, r)
    data = dict(sc.source, roughness={"type": "measured", "file": name})
    scen = tmp_path / "measured.toml"
    scen.write_text("# written by the test; the mapping is given directly\n")
    return from_mapping(data, source=str(scen))


def test_measured_sinusoid_gives_the_sinusoid_scenarios_forces(native_fmu, tmp_path):
    """A measured file holding the built-in sinusoid (20 µm, 50 mm), sampled every 0.5 mm
    over the run of both wheels, gives the sinusoid scenario's contact forces (native FMUs,
    fixed contacts, 0.1 s) within 1 % of the force's dynamic amplitude (rms): the only
    difference is the linear interpolation between samples, (π dx/λ)²/2 = 0.05 % of the
    roughness amplitude, carried through the contact's dynamics."""
    sc = _sinusoid_scenario(duration=0.1)
    x = np.arange(-sc.vehicle.wheelbase - 0.5, sc.speed * sc.duration + 0.5, 5e-4)
    scm = _measured(tmp_path, sc, x, AMPLITUDE * np.sin(2 * np.pi * x / WAVELENGTH))
    assert scm.roughness["type"] == "measured" and len(scm.roughness["sha256"]) == 64
    assert 0.03 < scm.profile().shortest_wavelength() <= WAVELENGTH
    ref = cosim.run_fmus(sc, native_fmu, build_native_vehicle_fmu(sc, tmp_path / "a.fmu"))
    got = cosim.run_fmus(scm, native_fmu, build_native_vehicle_fmu(scm, tmp_path / "b.fmu"))
    f_ref, f_got = ref["force"][:, 0], got["force"][:, 0]
    dyn = np.std(f_ref)
    assert dyn > 1e3
    assert np.max(np.abs(f_got - f_ref)) <= 0.01 * dyn


@pytest.mark.parametrize(
    "case, message",
    [
        ("missing", "does not exist"),
        ("no header", "the header must be x_m,roughness_m"),
        ("not increasing", "does not increase"),
        ("NaN", "not finite"),
        ("short", "covers x ="),
        ("too fine for the step", "tenth of the period of the shortest roughness wavelength"),
        ("a rail's value missing", r"line 5: expected 3 numbers \(x_m,roughness_1_m,"),
    ],
)
def test_bad_measured_files_are_refused_naming_them(tmp_path, case, message):
    """A measured roughness file that is missing, has no header, positions that do not
    increase, a NaN, does not cover the run of both wheels (from one wheelbase behind
    x = 0), holds content the step cannot resolve (a 2 mm corrugation at 80 km/h and
    2e-5 s) or a row without one rail's value is refused when the scenario is read, naming
    the file (and the line)."""
    sc = _sinusoid_scenario(duration=0.1)
    x = np.arange(-3.0, sc.speed * sc.duration + 0.5, 5e-4)
    r = AMPLITUDE * np.sin(2 * np.pi * x / WAVELENGTH)
    path = tmp_path / "profile.csv"
    if case == "no header":
        np.savetxt(path, np.column_stack([x, r]), delimiter=",")
    elif case == "not increasing":
        _write_profile(path, np.concatenate([x[:10], x[5:]]), np.concatenate([r[:10], r[5:]]))
    elif case == "NaN":
        r[7] = np.nan
        _write_profile(path, x, r)
    elif case == "short":
        _write_profile(path, x[x >= 0], r[x >= 0])
    elif case == "too fine for the step":
        _write_profile(path, x, AMPLITUDE * np.sin(2 * np.pi * x / 0.002))
    elif case == "a rail's value missing":
        _write_profile(path, x, np.column_stack([r, r]), "x_m,roughness_1_m,roughness_2_m")
        lines = path.read_text().splitlines()
        lines[4] = lines[4].rsplit(",", 1)[0]
        path.write_text("\n".join(lines) + "\n")
    data = dict(sc.source, roughness={"type": "measured", "file": "profile.csv"})
    scen = tmp_path / "measured.toml"
    scen.write_text("#\n")
    with pytest.raises(ValueError, match=message) as info:
        from_mapping(data, source=str(scen))
    assert "profile.csv" in str(info.value)


def test_reference_carries_the_measured_file_and_its_checksum(native_fmu, tmp_path):
    """`regress record` of a scenario with a measured roughness copies the file into the
    reference beside the scenario; `check` passes, and fails naming roughness.sha256 once
    the reference's copy of the file is edited (the scenario the reference describes is no
    longer the run's). A file outside the scenario's folder is refused before anything is
    simulated."""
    sc = _sinusoid_scenario(duration=0.05)
    x = np.arange(-3.0, sc.speed * sc.duration + 0.5, 5e-4)
    _write_profile(tmp_path / "profile.csv", x, AMPLITUDE * np.sin(2 * np.pi * x / WAVELENGTH))
    text = builtin("sinusoid").read_text().replace('contact = "rolling"', 'contact = "fixed"')
    text = text.replace("duration = 0.3", "duration = 0.05")
    head, _, _ = text.partition("[roughness]")
    scen = tmp_path / "sinusoid.toml"
    scen.write_text(head + '[roughness]\ntype = "measured"\nfile = "profile.csv"\n')
    measured = load(scen)
    cache = tmp_path / "cache"
    cache.mkdir()
    shutil.copy2(native_fmu, fmu_cache.track_fmu_path(measured, cache, "native"))
    ref = regress.record(scen, tmp_path / "ref", cache=cache, runtime="native")
    assert (ref / "profile.csv").read_bytes() == (tmp_path / "profile.csv").read_bytes()
    assert regress.check(scen, ref, cache=cache, runtime="native").passed
    (ref / "profile.csv").write_text((ref / "profile.csv").read_text().replace("e-05", "e-06", 1))
    res = regress.check(scen, ref, cache=cache, runtime="native")
    assert not res.passed and "roughness.sha256" in res.description_difference
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    other = outside / "s.toml"
    other.write_text(head + '[roughness]\ntype = "measured"\nfile = "../profile.csv"\n')
    with pytest.raises(ValueError, match="inside the scenario's folder"):
        regress.record(other, tmp_path / "ref2", cache=cache, runtime="native")


def _write_rails(path, x, outer, inner):
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("x_m,roughness_1_m,roughness_2_m\n")
        np.savetxt(fh, np.column_stack([x, outer, inner]), delimiter=",", fmt="%.17g")


def test_a_profile_per_rail_rolls_under_its_own_rail(tmp_path):
    """A file with ``roughness_1_m`` (outer rail) and ``roughness_2_m`` (inner) on the
    two-rail vehicle, straight track without cant (no quasi-static lateral load, so the
    vehicle and track are mirror-symmetric about the track centre line):

    * each wheel sees its own rail's profile (the reference's excitation, exact);
    * swapping the two columns swaps the outer and inner forces, within 1e-6 of the
      dynamic force (mirror symmetry; what is left is the master's convergence, 1e-9
      relative per step);
    * the native and the pythonfmu vehicle give the same forces within 1e-6 N (the same
      arithmetic in C and Python);
    * a one-column file equals a two-column file holding the same profile twice, exactly.
    """
    base = dict(
        load(builtin("sinusoid")).source,
        contact="fixed",
        rails=2,
        duration=0.04,
        track={"preset": "metro_gb60", "R": float("inf")},
        curve={"cant": 0.0, "rail_distance": 1.5},
    )
    sc = from_mapping(base)
    x = np.arange(-sc.vehicle.wheelbase - 0.5, sc.speed * sc.duration + 0.5, 5e-4)
    p = AMPLITUDE * np.sin(2 * np.pi * x / WAVELENGTH)
    q = 0.6 * AMPLITUDE * np.sin(2 * np.pi * x / 0.08 + 1.0)
    scen = tmp_path / "rails.toml"
    scen.write_text("#\n")
    runs = {}
    for name, (outer, inner) in {"pq": (p, q), "qp": (q, p), "pp": (p, p)}.items():
        _write_rails(tmp_path / f"{name}.csv", x, outer, inner)
        runs[name] = from_mapping(
            dict(base, roughness={"type": "measured", "file": f"{name}.csv"}), source=str(scen)
        )
    _write_profile(tmp_path / "p.csv", x, p)
    runs["p"] = from_mapping(
        dict(base, roughness={"type": "measured", "file": "p.csv"}), source=str(scen)
    )
    cache = tmp_path / "cache"
    tracks = fmu_cache.track_fmus_for(sc, cache, "native")

    def forces(s, runtime="native"):
        return cosim.run_fmus(s, tracks, fmu_cache.vehicle_fmu_for(s, cache, runtime))["force"]

    t = np.arange(0.0, 0.04, 1e-3)
    e = regress.excitation(runs["pq"], t)
    b = sc.vehicle.wheelbase
    v = sc.speed
    for col, (prof, back) in enumerate([(p, 0), (p, b), (q, 0), (q, b)]):
        assert np.allclose(e[:, col], np.interp(v * t - back, x, prof), rtol=0, atol=1e-15)
    pq, qp = forces(runs["pq"]), forces(runs["qp"])
    dyn = np.std(pq[:, 0])
    assert dyn > 1e3 and np.std(pq[:, 4]) < 0.9 * dyn  # the rails' forces differ
    assert np.max(np.abs(pq[:, :4] - qp[:, 4:])) <= 1e-6 * dyn
    assert np.max(np.abs(pq[:, 4:] - qp[:, :4])) <= 1e-6 * dyn
    assert np.max(np.abs(forces(runs["pq"], "pythonfmu") - pq)) <= 1e-6
    assert np.array_equal(forces(runs["pp"]), forces(runs["p"]))
