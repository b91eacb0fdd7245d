"""Rolling contacts in the time domain (fmu_src.rolling): the modulated causal models
reproduce the moving-load harmonics they were fitted to."""

from __future__ import annotations

import numpy as np
import pytest

from curvetrack_core.harmonic_fit import fit_moving_table
from curvetrack_core.moving import moving_transfer_harmonics
from curvetrack_core.table import build_moving_table
from fmu_src.rolling import RollingStepper

V = 80 / 3.6
CONTACTS = [0.3, 2.8]


@pytest.fixture(scope="module")
def rolling(gb60):
    """A moving table 2–600 Hz (28 frequencies) of two contacts at 80 km/h, its fits and
    the rolling stepper."""
    freqs = np.concatenate([[2.0, 3.0], np.geomspace(4.0, 600.0, 26)])
    mt = build_moving_table(gb60, CONTACTS, speed=V, freqs=freqs, n_harmonics=4)
    fits = fit_moving_table(mt)
    parts = [(n, f.poles, f.residues) for n, f in fits]
    return mt, fits, RollingStepper(parts, Omega=2 * np.pi * V / gb60.L)


@pytest.mark.slow  # a 28-frequency moving table: about 35 s
def test_harmonic_force_gives_the_harmonic_lines(gb60, rolling):
    """A force cos(ωt) on vertical_1 at 150 Hz (not a table frequency), stepped at
    h = 2e-5 s: the displacement's lines at ω + nΩ (least squares on the steady state)
    equal ½ A_n(ω) of `moving_transfer_harmonics` computed there, for the point
    (vertical_1) and the transfer (vertical_2) channel: within 2 % of the point scale
    √(|A0_aa||A0_bb|) (fit 1 %, interpolation between table points and the hold's
    (ωh)²/12 = 1e-4 inside it), and within 2° in phase for n = 0."""
    mt, fits, st = rolling
    f0 = 150.0
    ref = moving_transfer_harmonics(gb60, [f0], speed=V, contacts=CONTACTS, n_harmonics=4)
    kept = [n for n, _ in fits]
    h = 2e-5
    t = np.arange(int(0.4 / h)) * h
    w = 2 * np.pi * f0
    st.reset(np.zeros(4))
    y = np.empty((t.size, 4))
    for k, tk in enumerate(t):
        st.set_input(np.array([np.cos(w * tk), 0.0, 0.0, 0.0]))
        y[k] = st.outputs()[0]
        st.step(h)
    late = t > 0.2
    lines = sorted({n for n in kept} | {-n for n in kept})
    freqs = [w + n * st.Omega for n in lines]
    basis = np.column_stack(
        [np.exp(1j * f * t[late]) for f in freqs] + [np.exp(-1j * f * t[late]) for f in freqs]
    )
    d = np.abs(np.einsum("faa->fa", ref.A[:, ref.n == 0][:, 0]))[0]
    for a in (0, 2):
        c = np.linalg.lstsq(basis, y[late, a].astype(complex), rcond=None)[0][: len(lines)]
        scale = np.sqrt(d[a] * d[0])
        for n, cn in zip(lines, c, strict=True):
            A = ref.A[0, ref.n == n, a, 0][0]
            assert abs(2 * cn - A) < 0.02 * scale, (a, n, abs(2 * cn - A) / scale)
            if n == 0 and a == 0:
                assert abs(np.degrees(np.angle(2 * cn / A))) < 2.0


# The quasi-static influence line has kinks over the fasteners, so its harmonics decay only
# as 1/n²: 1 % needs n up to 6 and the n = 0 fit within 0.3 % at 0 Hz.
TOL_STATIC, THRESHOLD_STATIC = 0.003, 1e-4


def test_constant_force_at_low_speed_follows_the_static_influence(gb60):
    """100 kN rolling at 5 km/h over one fastener span, from equilibrium: the displacement
    under the wheel equals the static point compliance at the wheel's position times the
    force (`static_receptance_matrix`, an independent path: no moving load, no fit) within
    1 % of the mean deflection; largest near mid-span, smallest over a fastener.
    Low speed: dynamic amplification ~ (v/v_crit)² is negligible."""
    from curvetrack_core.receptance import static_receptance_matrix

    v = 5 / 3.6
    z0 = 0.0  # the wheel starts over a fastener
    freqs = np.concatenate([[2.0], np.geomspace(4.0, 400.0, 18)])
    mt = build_moving_table(gb60, [z0], speed=v, freqs=freqs, n_harmonics=6)
    fits = fit_moving_table(mt, tol=TOL_STATIC, threshold=THRESHOLD_STATIC)
    st = RollingStepper([(n, f.poles, f.residues) for n, f in fits], 2 * np.pi * v / gb60.L)
    F0 = np.array([1e5, 0.0])
    st.reset(F0)
    h = 2e-4
    T = gb60.L / v
    n_steps = int(round(T / h))
    y = np.empty(n_steps + 1)
    for k in range(n_steps + 1):
        st.set_input(F0)
        y[k] = st.outputs()[0][0]
        st.step(h)
    zs = z0 + v * h * np.arange(0, n_steps + 1, n_steps // 24)
    static = np.array([static_receptance_matrix(gb60, positions=[z])[0, 0] for z in zs]) * F0[0]
    got = y[:: n_steps // 24][: zs.size]
    assert np.max(np.abs(got - static)) < 0.01 * static.mean()
    assert abs(zs[np.argmax(got)] - gb60.L / 2) <= gb60.L / 12
    assert min(abs(zs[np.argmin(got)] - z0), abs(zs[np.argmin(got)] - z0 - gb60.L)) <= gb60.L / 12


def test_rolling_fmu_steps_the_rolling_model(gb60, tmp_path):
    """The pythonfmu CurvedTrack built for rolling contacts (model file schema 2) gives the
    outputs of `RollingStepper` on the same forces to 1e-12 (the same arithmetic behind
    the FMI layer), reports travelled_m = v t, declares its speed, and validates."""
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    from fmu_src.build import build_rolling_fmu, read_fmu_model
    from fmu_src.fmi import FmuInstance

    mt = build_moving_table(
        gb60,
        CONTACTS,
        speed=V,
        freqs=np.concatenate([[2.0], np.geomspace(4.0, 400.0, 12)]),
        n_harmonics=3,
    )
    fmu = build_rolling_fmu(gb60, tmp_path / "Rolling.fmu", speed=V, table=mt)
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(fmu)
    speed = next(v for v in md.modelVariables if v.name == "speed_m_per_s")
    assert speed.causality == "calculatedParameter" and speed.unit == "m/s"
    ref = RollingStepper.from_model(read_fmu_model(fmu))
    h, n = 2e-5, 2000
    rng = np.random.default_rng(3)
    u = 6e4 + 2e3 * rng.standard_normal((n, 4))
    u[:, 1::2] = 1e4 + 5e2 * rng.standard_normal((n, 2))
    ref.reset(u[0])
    with FmuInstance(fmu, "rolling") as f:
        s, vr = f.slave, f.vr
        ins = [vr[f"force_{c}"] for c in ("vertical_1", "lateral_1", "vertical_2", "lateral_2")]
        outs = [vr[f"disp_{c}"] for c in ("vertical_1", "lateral_1", "vertical_2", "lateral_2")]
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setReal(ins, u[0].tolist())
        s.exitInitializationMode()
        for k in range(n):
            s.setReal(ins, u[k].tolist())
            ref.set_input(u[k])
            y = np.array(s.getReal(outs))
            y_ref = ref.outputs()[0]
            assert np.max(np.abs(y - y_ref)) <= 1e-12 * np.max(np.abs(y_ref)), k
            (travelled,) = s.getReal([vr["travelled_m"]])
            assert travelled == pytest.approx(V * k * h, rel=1e-12, abs=1e-15)
            s.doStep(k * h, h)
            ref.step(h)


def test_smooth_rail_cosimulation_shows_fastener_passing(gb60, tmp_path):
    """The shipped smooth_rail scenario (rolling contacts, no roughness), shortened to
    0.25 s, co-simulated with a rolling track FMU built from a 13-frequency moving table:
    the vertical contact force oscillates at the fastener-passing frequency v/L (the
    largest line of its spectrum, within the 4 Hz resolution) and its mean
    is the static wheel load within 0.5 % (the vehicle's mean force balances its weight;
    the start transient is part of the window)."""
    import shutil

    from fmu_src.build import build_rolling_fmu
    from vehicle_demo import cosim, fmu_cache
    from vehicle_demo.scenario import builtin, from_mapping, load

    sc = from_mapping(dict(load(builtin("smooth_rail")).source, duration=0.25))
    assert sc.contact == "rolling"
    mt = build_moving_table(
        gb60,
        sc.contacts,
        speed=sc.speed,
        freqs=np.concatenate([[2.0], np.geomspace(4.0, 400.0, 12)]),
        n_harmonics=3,
    )
    cache = tmp_path / "cache"
    cache.mkdir()
    built = build_rolling_fmu(gb60, tmp_path / "Rolling.fmu", speed=sc.speed, table=mt)
    shutil.copy2(built, fmu_cache.track_fmu_path(sc, cache))
    res = cosim.run_fmus(
        sc, fmu_cache.track_fmu_path(sc, cache), fmu_cache.vehicle_fmu_for(sc, cache)
    )
    t, F = res["time_s"], res["force"][:, 0]
    W = sc.vehicle.static_wheel_load
    assert abs(F.mean() / W - 1) < 5e-3
    spec = np.abs(np.fft.rfft(F - F.mean()))
    f = np.fft.rfftfreq(F.size, sc.step)
    fp = sc.speed / gb60.L
    assert abs(f[np.argmax(spec[1:]) + 1] - fp) <= 1.0 / (t[-1] - t[0]) + 1e-9
    assert np.ptp(F[t > 0.05]) > 10.0  # N: the wheel feels the fasteners pass
