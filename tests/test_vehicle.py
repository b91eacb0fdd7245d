"""Vehicle–track co-simulation: physics checks of the wheel–rail forces."""

from __future__ import annotations

import json

import numpy as np
import pytest

from curvetrack_core.receptance import receptance_matrix, static_receptance_matrix
from fmu_src.build import read_fmu_model
from vehicle_demo import cosim, master, participants, results
from vehicle_demo.fmu import build_vehicle_fmu, vehicle_config
from vehicle_demo.native_vehicle import build_native_vehicle_fmu
from vehicle_demo.scenario import builtin, from_mapping, load
from vehicle_demo.vehicle_runtime.roughness import (
    ISO3095_LIMIT_DB,
    RandomProfile,
    synthesise,
    third_octave_spectrum,
)
from vehicle_demo.vehicle_runtime.vehicle import linear_receptances

V = 22.222


def scenario(**changes):
    """The sinusoid scenario with fixed contacts (the session's stationary track FMU): the
    master's physics against linear theory; rolling contacts are tested in test_rolling."""
    data = dict(load(builtin("sinusoid")).source, contact="fixed")
    data.update(changes)
    return from_mapping(data)


@pytest.fixture(scope="module")
def vehicle_fmus(tmp_path_factory):
    """Build vehicle FMUs on demand, one per scenario description."""
    root = tmp_path_factory.mktemp("vehicle")
    cache = {}

    def get(sc, runtime="pythonfmu"):
        key = json.dumps([sc.source, runtime], sort_keys=True, default=str)
        if key not in cache:
            build = build_vehicle_fmu if runtime == "pythonfmu" else build_native_vehicle_fmu
            cache[key] = build(sc, root / f"v{len(cache)}.fmu")
        return cache[key]

    return get


def test_static_equilibrium(track_fmu, vehicle_fmus):
    """Without roughness the contact forces stay at the static wheel load and the
    quasi-static lateral load within 0.1 %, and the rail deflection equals the static
    receptance (curvetrack_core, not the table) times those loads within 0.1 %."""
    sc = scenario(duration=0.05, roughness={"type": "none"})
    res = cosim.run_fmus(sc, track_fmu, vehicle_fmus(sc))
    W, Y = sc.vehicle.static_wheel_load, sc.lateral_load
    F = res["force"]
    assert np.all(np.abs(F[:, [0, 2]] - W) <= 1e-3 * W)
    assert np.all(np.abs(F[:, [1, 3]] - Y) <= 1e-3 * Y)
    S = static_receptance_matrix(sc.track, positions=sc.contacts)
    y_static = S @ np.array([W, Y, W, Y])
    assert np.all(np.abs(res["rail_disp"][:, [0, 2]] - y_static[[0, 2]]) <= 1e-3 * y_static[0])


@pytest.mark.parametrize("f0", [30.0, 150.0, 500.0, 1500.0])
def test_linear_interaction_theory(track_fmu, vehicle_fmus, f0):
    """Micrometre sinusoidal roughness (the Hertz contact stays linear): the steady-state
    force amplitude and phase per wheel match (α_W + α_C + α_R) F = −r within 3 % and 3°,
    with α_R the 4×4 rail receptance from curvetrack_core.receptance. Steady state is
    taken from a least-squares fit of a sinusoid plus a quadratic trend (the slowly
    decaying car-body transient) over the last 0.08 s."""
    lam = V / f0
    sc = scenario(
        duration=0.3, roughness={"type": "sinusoid", "amplitude": 1e-6, "wavelength": lam}
    )
    res = cosim.run_fmus(sc, track_fmu, vehicle_fmus(sc))
    t = res["time_s"]
    sel = t > t[-1] - 0.08
    w = 2 * np.pi * f0
    A = np.column_stack(
        [np.cos(w * t[sel]), np.sin(w * t[sel]), np.ones(sel.sum()), t[sel], t[sel] ** 2]
    )
    got = []
    for ch in (0, 2):
        c = np.linalg.lstsq(A, res["force"][sel, ch], rcond=None)[0]
        got.append(c[0] - 1j * c[1])
    # r(x) = A sin(2πx/λ) at x = v t: complex amplitude −iA for wheel 1; wheel 2 one
    # wheelbase later.
    b = sc.vehicle.wheelbase
    r = np.array([-1j * 1e-6, 0, -1j * 1e-6 * np.exp(-1j * w * b / V), 0])
    aW, aC = linear_receptances(sc.vehicle, V, w)
    aR = receptance_matrix(sc.track, [f0], positions=sc.contacts)[0]
    F = np.linalg.solve(aW + aC + aR, -r)
    for k, ch in enumerate((0, 2)):
        ratio = got[k] / F[ch]
        assert abs(abs(ratio) - 1) < 0.03, f"wheel {k + 1}: amplitude ratio {abs(ratio):.4f}"
        assert abs(np.degrees(np.angle(ratio))) < 3, (
            f"wheel {k + 1}: {np.angle(ratio, deg=True):.2f}°"
        )


def test_monolithic_reference(rolling_track_fmu, vehicle_fmus, tmp_path):
    """The same vehicle and fitted track model (the default rolling contacts) integrated in
    one process without FMUs give the co-simulated forces within 1 % rms of the peak
    dynamic force (dipped joint)."""
    sc = load(builtin("dipped_joint"))
    sc = from_mapping(dict(sc.source, duration=0.2, roughness=dict(sc.roughness, position=1.5)))
    assert sc.contact == "rolling"
    vfmu = vehicle_fmus(sc)
    fmu_res = cosim.run_fmus(sc, rolling_track_fmu, vfmu)
    model = read_fmu_model(rolling_track_fmu)
    local = master.run(
        sc, participants.LocalTrack(model), participants.LocalVehicle(vehicle_config(sc))
    )
    W = sc.vehicle.static_wheel_load
    peak = np.max(np.abs(fmu_res["force"][:, [0, 2]] - W))
    rms = np.sqrt(np.mean((fmu_res["force"] - local["force"]) ** 2))
    assert peak > 0.2 * W
    assert rms < 0.01 * peak


def test_step_convergence_dipped_joint(rolling_track_fmu, vehicle_fmus):
    """Halving the communication step changes the dipped-joint peak force by < 1 %
    (rolling contacts, the default)."""
    base = load(builtin("dipped_joint")).source
    peaks = []
    for h in (2e-5, 1e-5):
        sc = from_mapping(
            dict(base, duration=0.2, step=h, roughness=dict(base["roughness"], position=1.5))
        )
        res = cosim.run_fmus(sc, rolling_track_fmu, vehicle_fmus(sc))
        peaks.append(res["force"][:, [0, 2]].max())
    assert abs(peaks[1] / peaks[0] - 1) < 0.01


def test_loss_of_contact_and_recovery(rolling_track_fmu, vehicle_fmus):
    """A 4 mm dip (rolling contacts, the default): intervals of exactly zero force, never
    a negative force, and the run recovers to the static load."""
    base = load(builtin("dipped_joint")).source
    sc = from_mapping(
        dict(
            base,
            duration=0.35,
            roughness={"type": "dipped_joint", "depth": 0.004, "length": 0.3, "position": 1.0},
        )
    )
    res = cosim.run_fmus(sc, rolling_track_fmu, vehicle_fmus(sc))
    fv = res["force"][:, [0, 2]]
    assert np.all(fv >= 0)
    assert np.any(fv == 0)
    W = sc.vehicle.static_wheel_load
    assert np.all(np.abs(fv[-500:] - W) < 0.05 * W)


def test_random_roughness_follows_iso3095_spectrum():
    """The synthesised profile's one-third-octave levels equal the ISO 3095 limit (+
    offset) within 1 dB in every band, and the profile is reproducible from its seed."""
    p = RandomProfile(seed=7, length=40.0, offset_db=5.0, lambda_min=0.01)
    x, r = synthesise(p)
    bands = [b for b in sorted(ISO3095_LIMIT_DB) if 0.01 <= b <= 0.4]
    levels = third_octave_spectrum(x, r, bands)
    target = np.array([ISO3095_LIMIT_DB[b] for b in bands]) + 5.0
    assert np.all(np.abs(levels - target) < 1.0)
    assert np.array_equal(
        synthesise(RandomProfile(seed=7, length=40.0, offset_db=5.0, lambda_min=0.01))[1], r
    )
    other = synthesise(RandomProfile(seed=8, length=40.0, offset_db=5.0, lambda_min=0.01))[1]
    assert not np.array_equal(other, r)


def test_sampled_profile_heights_are_numpy_interpolation_and_survive_pickling():
    """`height` reads the samples as Python floats (a memoryview: several times cheaper
    inside the vehicle FMU than numpy scalars) with the same IEEE operations, so it equals
    the linear interpolation done in numpy bit for bit; the profile pickles and copies (the
    view is rebuilt), as study points sent to Dask workers need."""
    import copy
    import pickle

    p = RandomProfile(seed=7, length=40.0, lambda_min=0.01)
    x0, dx, r = p.samples()
    xs = np.random.default_rng(3).uniform(0.0, 39.0, 2000)
    u = (xs - x0) / dx
    i = u.astype(int)
    w = u - i
    expected = r[0, i] * (1 - w) + r[0, i + 1] * w
    for q in (p, pickle.loads(pickle.dumps(p)), copy.deepcopy(p)):
        got = np.array([q.height(float(x)) for x in xs])
        assert np.array_equal(got, expected)
        assert isinstance(q.height(1.0), float)


@pytest.mark.parametrize(
    "changes, message",
    [
        (dict(wheels=2), "unknown scenario field"),
        (dict(vehicle={"unsprung_mass": -1.0}), "unsprung_mass"),
        (dict(speed=0.0), "speed"),
        (dict(step=2.3e-4), "tenth of the period"),
        (dict(roughness={"type": "sinusoid", "amplitude": 1e-5}), "roughness"),
        (dict(curve={"cant": 0.12, "superelevation": 1}), "unknown curve field"),
    ],
)
def test_bad_scenarios_rejected_before_running(changes, message):
    data = dict(load(builtin("sinusoid")).source)
    data.update(changes)
    with pytest.raises(ValueError, match=message):
        from_mapping(data)


def test_missing_fmu_and_fmu_failure_keep_results(track_fmu, vehicle_fmus, tmp_path):
    """A missing FMU is named before the run; an FMU error during the run stops it with
    the FMU's logged message and the results so far are kept."""
    sc = scenario(duration=0.05)
    with pytest.raises(ValueError, match="does not exist"):
        cosim.run_fmus(sc, tmp_path / "absent.fmu", vehicle_fmus(sc))
    short = from_mapping(dict(load(builtin("default")).source, duration=0.02, contact="fixed"))
    long = from_mapping(dict(short.source, duration=0.2))
    vfmu = vehicle_fmus(short)  # its roughness profile ends after about 0.07 s
    with pytest.raises(master.CosimError, match="outside the synthesised roughness") as info:
        cosim.run_fmus(long, track_fmu, vfmu)
    partial = info.value.partial
    assert partial is not None and 1000 < len(partial["time_s"]) < 10000
    results.write_results(long, partial, tmp_path / "partial")
    assert (tmp_path / "partial" / "forces.csv").exists()


@pytest.mark.parametrize("runtime", ["pythonfmu", "native"])
def test_vehicle_fmu_validates(vehicle_fmus, runtime):
    """The vehicle FMU (either runtime) passes fmpy's validation; every Real has the unit
    its description states (declared in UnitDefinitions); the default experiment is the
    scenario's; its
    parameters are calculated; it declares state serialisation, and a serialised state
    restores the outputs exactly."""
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    from fmu_src.fmi import FmuInstance

    sc = scenario(duration=0.05)
    fmu = vehicle_fmus(sc, runtime)
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(fmu)
    assert md.coSimulation.modelIdentifier == "TwoAxleVehicle"
    declared = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        assert v.unit in declared and f"[{v.unit}]" in v.description, v.name
    assert float(md.defaultExperiment.stepSize) == sc.step
    assert float(md.defaultExperiment.stopTime) == sc.duration
    params = [v for v in md.modelVariables if v.name.endswith(("_N", "_per_s"))]
    assert len(params) == 3 and all(v.causality == "calculatedParameter" for v in params)
    assert md.coSimulation.canSerializeFMUstate
    with FmuInstance(fmu, "serialise") as f:
        s = f.slave
        rail = [
            f.vr[f"rail_disp_{c}"] for c in ("vertical_1", "lateral_1", "vertical_2", "lateral_2")
        ]
        out = [f.vr["force_vertical_1"], f.vr["force_vertical_2"]]
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setReal(rail, [4e-4, 0.0, 4e-4, 0.0])
        s.exitInitializationMode()
        s.doStep(0.0, sc.step)
        blob = s.serializeFMUstate(s.getFMUstate())
        s.setReal(rail, [4.2e-4, 0.0, 4e-4, 0.0])
        s.doStep(sc.step, sc.step)
        after = s.getReal(out)
        s.setFMUstate(s.deSerializeFMUstate(blob))
        s.setReal(rail, [4.2e-4, 0.0, 4e-4, 0.0])
        s.doStep(sc.step, sc.step)
        assert s.getReal(out) == after


def test_cli_demo_rejects_bad_scenario(tmp_path):
    import subprocess
    import sys

    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nspeed = -3\n')
    proc = subprocess.run(
        [sys.executable, "-m", "curvetrack", "demo", "--scenario", str(bad)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and "speed" in proc.stderr


def test_force_spectrum_reads_line_amplitudes(tmp_path):
    """`results.force_spectrum`: a 300 N line near 37 Hz, placed on a bin of the 0.9 s
    analysed (after the first 0.1 s), reads 300 N within 1 % (Hann window,
    amplitude-corrected; off a bin the window's scalloping would cost up to 15 %), and
    `write_results`
    writes the spectrum plot beside the others, with the n·v/L lines for rolling
    contacts."""
    from vehicle_demo import results

    sc = from_mapping(dict(load(builtin("smooth_rail")).source))
    t = np.arange(50001) * sc.step
    F = np.zeros((t.size, 4))
    n_used = int(np.sum(t >= 0.1))
    f0 = 33 / (n_used * sc.step)  # 33 whole periods: a bin of the analysed record
    F[:, 0] = 64e3 + 300.0 * np.sin(2 * np.pi * f0 * t)
    res = {
        "time_s": t,
        "force": F,
        "rail_disp": np.zeros((t.size, 4)),
        "wheel_disp": np.zeros((t.size, 2)),
        "iterations": np.ones(t.size, dtype=int),
    }
    f, amp = results.force_spectrum(sc, res)
    k = np.argmin(np.abs(f - f0))
    assert amp[k] == pytest.approx(300.0, rel=0.01)
    written = results.write_results(sc, res, tmp_path / "out")
    assert (tmp_path / "out" / "force_spectrum.png") in written
    assert (tmp_path / "out" / "force_spectrum.png").stat().st_size > 1000


def test_track_fmu_of_another_build_is_refused(track_fmu, rolling_track_fmu, vehicle_fmus):
    """`run_fmus` refuses, before any step, a track FMU whose contact mode, speed, contact
    positions or track differ from the scenario's, naming the difference: such an FMU
    would run and give the forces of another system."""
    rolling = from_mapping(dict(load(builtin("sinusoid")).source, duration=0.01))
    fixed = scenario(duration=0.01)
    cases = [
        (rolling, track_fmu, "built for fixed contacts, the scenario has rolling at 22.222"),
        (fixed, rolling_track_fmu, "built for rolling at 22.222 m/s, the scenario has fixed"),
        (from_mapping(dict(rolling.source, speed=20.0)), rolling_track_fmu, "rolling at 20"),
        (scenario(duration=0.01, vehicle={"wheelbase": 2.0}), track_fmu, "contacts"),
        (scenario(duration=0.01, track={"preset": "metro_gb60", "R": 250.0}), track_fmu, "R = "),
        (scenario(duration=0.01, rails=2), track_fmu, "2 rail"),
    ]
    for sc, fmu, message in cases:
        with pytest.raises(ValueError, match=message):
            cosim.run_fmus(sc, fmu, vehicle_fmus(fixed))


def test_positions_have_one_convention_in_track_vehicle_and_roughness(rolling_native_fmu, tmp_path):
    """One convention (README, Positions and direction): the vehicle travels towards +z and
    wheel 1 leads. The rolling track FMU's contact 1 is one wheelbase ahead of contact 2
    (its ``contact_position_i_m``), the default build's contacts likewise, and the
    roughness each wheel sees (``wheel_offsets``: how far behind wheel 1's) is the one at
    that wheel's own track position, ``z − x = contact_position_1_m`` for every wheel, one
    rail or two. Exact: positions are sums of the same numbers."""
    import zipfile

    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave

    from fmu_src.build import DEFAULT_WHEELBASE, default_contacts
    from vehicle_demo.vehicle_runtime.two_rail import TwoRailModel
    from vehicle_demo.vehicle_runtime.vehicle import VehicleModel

    sc = load(builtin("dipped_joint"))
    md = read_model_description(str(rolling_native_fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzip = tmp_path / "track"
    with zipfile.ZipFile(rolling_native_fmu) as zf:
        zf.extractall(unzip)
    fmu = FMU2Slave(
        guid=md.guid, unzipDirectory=str(unzip),
        modelIdentifier=md.coSimulation.modelIdentifier, instanceName="positions",
    )  # fmt: skip
    fmu.instantiate()
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        z = fmu.getReal([vr["contact_position_1_m"], vr["contact_position_2_m"]])
    finally:
        fmu.freeInstance()
    assert list(z) == sc.contacts and z[0] - z[1] == pytest.approx(sc.vehicle.wheelbase, abs=1e-12)
    d = default_contacts(sc.track)
    assert d[0] - d[1] == pytest.approx(DEFAULT_WHEELBASE, abs=1e-12)
    one = VehicleModel(sc.vehicle, sc.speed, sc.lateral_load).wheel_offsets
    two = TwoRailModel(sc.vehicle, sc.speed, sc.lateral_load, sc.rail_distance).wheel_offsets
    for i, offset in enumerate(one):
        assert z[i] + offset == pytest.approx(z[0], abs=1e-12)  # z − x of wheel i
    assert two == one + one  # outer rail's wheels 1, 2, then the inner rail's


def test_dipped_joint_is_met_by_the_leading_wheel_first(rolling_native_fmu, vehicle_fmus):
    """A single dipped joint on the rolling track: wheel 1 (leading) meets it first and
    wheel 2 a wheelbase later. Each wheel's vertical force peaks at the joint, and the
    peaks are a/v apart within 2e-4 s (4 mm of travel: both wheels meet the joint at the
    same rail position, so at the same sleeper phase, and differ only through the car
    body, which wheel 1's impact has set moving), wheel 1's first, after the joint's
    start x_j/v; their heights agree within 5 %."""
    base = load(builtin("dipped_joint")).source
    sc = from_mapping(dict(base, duration=0.3))
    res = cosim.run_fmus(sc, rolling_native_fmu, vehicle_fmus(sc, "native"))
    t, fv = res["time_s"], res["force"][:, [0, 2]]
    W = sc.vehicle.static_wheel_load
    peaks = [int(np.argmax(fv[:, i])) for i in range(2)]
    x0, a, v = sc.roughness["position"], sc.vehicle.wheelbase, sc.speed
    assert x0 / v < t[peaks[0]] < t[peaks[1]]
    assert abs(t[peaks[1]] - t[peaks[0]] - a / v) <= 2e-4
    rise = [fv[p, i] - W for i, p in enumerate(peaks)]
    assert rise[0] > 0.2 * W and abs(rise[1] / rise[0] - 1) < 0.05


def test_state_rate_is_the_equations_of_motion_bit_for_bit():
    """`VehicleModel.rate` (four calls per Runge-Kutta step, written for speed) is the
    module's equations of motion with the Hertz law of `hertz_force`, operation for
    operation: equal to the bit (array_equal, not a tolerance, since a changed rounding
    moves the regression forces of a 1 s run by about 1e-9 N), with the wheel in contact,
    out of contact (no force) and a NaN compression propagating as `hertz_force` does."""
    import math

    from vehicle_demo.vehicle_runtime.vehicle import G_ACC, VehicleModel, VehicleParams, hertz_force

    p = VehicleParams()
    m = VehicleModel(p, 22.222, 1.1e4)
    m.y0 = [1.3e-5, -0.7e-5]
    rng = np.random.default_rng(3)
    a, J, Ms, mw = m.a, m.J, 2 * p.sprung_mass, p.unsprung_mass

    def written_out(x, u, r):
        zc, th, z1, z2, y1, y2, vzc, vth, vz1, vz2, vy1, vy2, c1, c2 = x
        s1 = p.kz * (z1 - zc - a * th) + p.cz * (vz1 - vzc - a * vth)
        s2 = p.kz * (z2 - zc + a * th) + p.cz * (vz2 - vzc + a * vth)
        f1 = hertz_force(m.C_H, z1 - u[0] - r[0])[0]
        f2 = hertz_force(m.C_H, z2 - u[2] - r[1])[0]
        e1 = p.k_lateral_contact * (y1 - u[1] - c1)
        e2 = p.k_lateral_contact * (y2 - u[3] - c2)
        return [
            vzc, vth, vz1, vz2, vy1, vy2,
            G_ACC + (s1 + s2) / Ms,
            a * (s1 - s2) / J,
            G_ACC - (s1 + f1) / mw,
            G_ACC - (s2 + f2) / mw,
            (-p.ky * (y1 - m.y0[0]) - p.cy * vy1 - e1) / mw,
            (-p.ky * (y2 - m.y0[1]) - p.cy * vy2 - e2) / mw,
            e1 / m.c_yc,
            e2 / m.c_yc,
        ]  # fmt: skip

    for case in range(200):
        x = list(rng.normal(0, 1e-3, 14))
        u = list(rng.normal(0, 1e-3, 4))
        r = list(rng.normal(0, 1e-4, 2))
        if case == 0:
            r[0] = math.nan
        got, want = m.rate(x, u, r), written_out(x, u, r)
        assert np.array_equal(got, want, equal_nan=True), case
    assert math.isnan(m.rate([0.0] * 14, [0.0] * 4, [math.nan, 0.0])[8])
