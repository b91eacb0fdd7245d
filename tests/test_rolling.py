"""Rolling contacts in the time domain (fmu_src.track_runtime.rolling): the modulated causal models
reproduce the moving-load harmonics they were fitted to."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from curvetrack_core.harmonic_fit import fit_moving_table
from curvetrack_core.moving import moving_transfer_harmonics
from curvetrack_core.table import build_moving_table
from fmu_src.track_runtime.rolling import RollingStepper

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


def test_constant_force_at_low_speed_follows_the_static_influence(gb60):
    """100 kN rolling at 5 km/h over one fastener span, from equilibrium: the displacement
    under the wheel equals the static point compliance at the wheel's position times the
    force (`static_receptance_matrix`, an independent path: no moving load, no fit) within
    1 % of the mean deflection; largest near mid-span, smallest over a fastener.
    Low speed: dynamic amplification ~ (v/v_crit)² is negligible. The default fit and
    harmonic rule: the influence line has kinks over the fasteners, so its harmonics decay
    only as 1/n² and the rule drops some of them, but the static corrections
    (`static_corrections`) restore every computed harmonic's quasi-static part."""
    from curvetrack_core.harmonic_fit import static_corrections
    from curvetrack_core.receptance import static_receptance_matrix

    v = 5 / 3.6
    z0 = 0.0  # the wheel starts over a fastener
    freqs = np.concatenate([[2.0], np.geomspace(4.0, 400.0, 18)])
    mt = build_moving_table(gb60, [z0], speed=v, freqs=freqs, n_harmonics=6)
    fits = fit_moving_table(mt)
    st = RollingStepper(
        [(n, f.poles, f.residues) for n, f in fits],
        2 * np.pi * v / gb60.L,
        static_corrections(mt, fits),
    )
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


def _synthetic_rolling(rng, m=4):
    """Stable poles and residues for harmonics n = 0, 1, 2, 4 and corrections n = 0..3
    (n = 3 has no model of its own), the scales of a fitted rail model: poles 10 Hz to
    5 kHz, residues ~1e-9 m/N per s."""
    parts = []
    for n, K in ((0, 30), (1, 20), (2, 20), (4, 10)):
        f = np.geomspace(10.0, 5000.0, K) * (1 + 0.1 * rng.random(K))
        poles = 2 * np.pi * f * (-rng.uniform(0.02, 0.3, K) + 1j)
        R = 1e-6 * (rng.standard_normal((K, m, m)) + 1j * rng.standard_normal((K, m, m)))
        parts.append((n, poles, R * np.abs(poles)[:, None, None] * 1e-3))
    corrections = [(n, 1e-9 * (rng.standard_normal((m, m)) + 1j * rng.standard_normal((m, m))))
                   for n in range(4)]  # fmt: skip
    return parts, corrections


class _PerHarmonic:
    """The rolling model written as its module docstring states it, one `Stepper` per
    harmonic (complex output), modulated by 2 e^{inΩt} and summed part by part, then the
    corrections: the reference for the stacked `RollingStepper`."""

    def __init__(self, parts, Omega, corrections):
        from fmu_src.track_runtime.stepper import Stepper

        self.Omega, self.t = Omega, 0.0
        self.parts = [
            (n, Stepper({"poles": p, "weights": R, "D": np.zeros(R.shape[1:])},
                        complex_output=True))
            for n, p, R in parts
        ]  # fmt: skip
        self.corrections = corrections

    def c(self, n):
        return 1.0 if n == 0 else 2.0 * np.exp(1j * n * self.Omega * self.t)

    def reset(self, u0):
        for _, st in self.parts:
            st.reset(u0)
        self.yc = [(n, C @ u0) for n, C in self.corrections]
        self.t = 0.0

    def set_input(self, u):
        for _, st in self.parts:
            st.set_input(u)

    def outputs(self):
        y, v = np.zeros(4), np.zeros(4)
        for n, st in self.parts:
            yn, vn = st.outputs()
            y += (self.c(n) * yn).real
            v += (self.c(n) * (vn + 1j * n * self.Omega * yn)).real
        for n, yc in self.yc:
            y += (self.c(n) * yc).real
            v += (self.c(n) * (1j * n * self.Omega * yc)).real
        return y, v

    def compliance(self):
        C = np.zeros((4, 4))
        for n, st in self.parts:
            C += (self.c(n) * st.compliance()).real
        return C

    def step(self, h):
        for _, st in self.parts:
            st.step(h)
        self.t += h


def test_stacked_harmonics_equal_one_stepper_per_harmonic_bit_for_bit():
    """`RollingStepper` steps every harmonic's poles as one stack (a Python step went from
    about 210 to 60 µs, the pythonfmu co-simulation from 7.7x to 4.6x its overhead floor).
    It keeps each harmonic's own products and the order of the modulated sum, so its
    displacements, velocities and compliance equal those of one `stepper.Stepper` per
    harmonic exactly (array_equal, not a tolerance: the wheel–rail forces of the users'
    regression references are sensitive to the last bit, about 1e-9 N per 1e-16 of
    relative displacement through the Hertz stiffness), over fixed, last-bit and new
    step sizes; its state round-trips exactly, and a state that does not fit is refused
    and changes nothing."""
    rng = np.random.default_rng(7)
    parts, corrections = _synthetic_rolling(rng)
    Omega = 2 * np.pi * V / 0.6
    st, ref = RollingStepper(parts, Omega, corrections), _PerHarmonic(parts, Omega, corrections)
    u0 = np.array([6e4, 1e4, 6e4, 1e4])
    st.reset(u0)
    ref.reset(u0)
    h = 2e-5
    steps = (
        [h] * 50 + [(k + 1) * h - k * h for k in range(50)] + list(h * (1 + 0.3 * rng.random(50)))
    )
    for k, hk in enumerate(steps):
        u = u0 + 3e3 * rng.standard_normal(4)
        st.set_input(u)
        ref.set_input(u)
        for a, b in zip((*st.outputs(), st.compliance()), (*ref.outputs(), ref.compliance()),
                        strict=True):  # fmt: skip
            assert np.array_equal(a, b), k
        st.step(hk)
        ref.step(hk)
    state = st.get_state()
    again = RollingStepper(parts, Omega, corrections)
    again.set_state(state)
    again.set_input(u)
    st.set_input(u)
    assert np.array_equal(again.outputs()[0], st.outputs()[0])
    bad = dict(state, parts=state["parts"][:-1])
    before = st.outputs()
    with pytest.raises(ValueError, match="does not match"):
        st.set_state(bad)
    assert all(np.array_equal(a, b) for a, b in zip(st.outputs(), before, strict=True))


@pytest.fixture(scope="module")
def small_moving_table(gb60):
    """A 13-frequency moving table (2–400 Hz, harmonics up to 3) at 80 km/h: enough for
    the tests of the FMU mechanics, cheap to build (about 10 s)."""
    return build_moving_table(
        gb60,
        CONTACTS,
        speed=V,
        freqs=np.concatenate([[2.0], np.geomspace(4.0, 400.0, 12)]),
        n_harmonics=3,
    )


@pytest.fixture(scope="module")
def rolling_fmus(gb60, small_moving_table, tmp_path_factory):
    """The rolling CurvedTrack of `small_moving_table` in each runtime, built once."""
    from fmu_src.build import build_rolling_fmu

    root = tmp_path_factory.mktemp("rolling_fmus")
    built = {}

    def get(runtime):
        if runtime not in built:
            built[runtime] = build_rolling_fmu(
                gb60, root / f"{runtime}.fmu", speed=V, table=small_moving_table, runtime=runtime
            )
        return built[runtime]

    return get


@pytest.mark.parametrize("runtime", ["pythonfmu", "native"])
def test_rolling_fmu_steps_the_rolling_model(rolling_fmus, runtime):
    """The CurvedTrack built for rolling contacts (model file schema 2), in either runtime,
    gives the displacements, velocities and one-step compliance of `RollingStepper` on the
    same forces to 1e-12 of their scale (the same recursion from the same model file; the
    native runtime sums the dot products in another order, rounding ~1e-15), reports
    travelled_m = v t, declares its speed, and validates."""
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    from curvetrack_core.channels import channel_names
    from fmu_src.build import read_fmu_model
    from fmu_src.fmi import FmuInstance

    fmu = rolling_fmus(runtime)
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
    ch = channel_names(2)
    with FmuInstance(fmu, f"rolling_{runtime}") as f:
        s, vr = f.slave, f.vr
        ins = [vr[f"force_{c}"] for c in ch]
        outs = [vr[f"{q}_{c}"] for q in ("disp", "vel") for c in ch]
        comp = [vr[f"compliance_{a}__{b}"] for a in ch for b in ch]
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setReal(ins, u[0].tolist())
        s.exitInitializationMode()
        for k in range(n):
            s.setReal(ins, u[k].tolist())
            ref.set_input(u[k])
            y = np.array(s.getReal(outs))
            y_ref = np.concatenate(ref.outputs())
            for part in (slice(0, 4), slice(4, 8)):
                scale = np.max(np.abs(y_ref[part]))
                assert np.max(np.abs(y[part] - y_ref[part])) <= 1e-12 * scale, k
            C = np.array(s.getReal(comp))
            C_ref = ref.compliance().ravel()
            assert np.max(np.abs(C - C_ref)) <= 1e-12 * np.max(np.abs(C_ref)), k
            (travelled,) = s.getReal([vr["travelled_m"]])
            assert travelled == pytest.approx(V * k * h, rel=1e-12, abs=1e-15)
            s.doStep(k * h, h)
            ref.step(h)


def test_native_rolling_model_exchange_matches_cosimulation(rolling_fmus):
    """The native rolling build in model exchange (CVode through fmpy, the modulation taken
    at the integrator's time) reproduces its co-simulation displacement under a steady
    vertical load within 0.5 % of the displacement's dynamic range, which here is the
    fastener-passing variation itself (v/L = 37 Hz and its harmonics). The bound is that
    of the stationary model-exchange test (test_native): CVode at rtol 1e-8 against the
    exact recursion, and fmpy's input hold of up to half an output interval."""
    from fmpy import simulate_fmu

    fmu = rolling_fmus("native")
    t = np.linspace(0, 0.06, 6001)
    sig = np.zeros(t.size, dtype=[("time", float), ("force_vertical_1", float)])
    sig["time"], sig["force_vertical_1"] = t, 6e4 + 2e3 * np.sin(2 * np.pi * 20 * t)
    kw = dict(
        stop_time=0.06,
        input=sig,
        output=["disp_vertical_1", "travelled_m"],
        start_values={"start_in_equilibrium": True},
    )
    me = simulate_fmu(
        str(fmu),
        fmi_type="ModelExchange",
        solver="CVode",
        relative_tolerance=1e-8,
        output_interval=1e-5,
        **kw,
    )
    cs = simulate_fmu(str(fmu), fmi_type="CoSimulation", step_size=1e-5, output_interval=1e-5, **kw)
    y_cs = np.interp(me["time"], cs["time"], cs["disp_vertical_1"])
    late = me["time"] > 0.01
    dyn = np.ptp(y_cs[late])
    assert dyn > 0
    assert np.max(np.abs(me["disp_vertical_1"][late] - y_cs[late])) < 5e-3 * dyn
    assert np.allclose(me["travelled_m"], V * me["time"], rtol=1e-9, atol=1e-12)


def test_native_rolling_under_address_and_undefined_sanitizers(rolling_fmus, tmp_path):
    """The plain C host (tests/native/host.c) drives the native rolling build, runtime and
    host compiled with -fsanitize=address,undefined: refused inputs, FMU state and
    serialisation round trips, a second instance and reset, with no sanitizer report."""
    from native_host import SANITIZE, compile_host, run_host, sanitizer_env, unpack

    from fmu_src import native_build

    d, guid = unpack(rolling_fmus("native"), tmp_path / "unzipped")
    lib = native_build.compile_runtime(tmp_path / "rolling_asan.so", extra_flags=SANITIZE)
    exe = compile_host(tmp_path, SANITIZE)
    res = run_host(exe, lib, d, guid, 2000, 500, "exercise", env=sanitizer_env())
    assert res.returncode == 0, res.stderr[-3000:]
    assert "runtime error" not in res.stderr and "AddressSanitizer" not in res.stderr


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


def _hill_lines(sc, track, P: int, N: int) -> np.ndarray:
    """Harmonic balance (Hill) of the linear wheel–contact–track system on a smooth rail:
    the lines F_p (p = −P..P, p ≠ 0; (2P, 4) complex, N) of the periodic contact force, from
    (α_W + α_C)(pΩ) F_p + Σ_m A_{p−m}(mΩ) F_m = 0 with F_0 the static loads. A_n from
    `moving_transfer_harmonics` (n up to N, A_n(−ω) = conj A_{−n}(ω); ω = 0 taken at 2 Hz,
    the quasi-static point of the moving table), α_W and α_C from
    `vehicle.linear_receptances` (linearised Hertz and creep)."""
    from vehicle_demo.vehicle_runtime.vehicle import linear_receptances

    v, L = sc.speed, track.L
    Om = 2 * np.pi * v / L
    res = moving_transfer_harmonics(
        track,
        np.concatenate([[2.0], np.arange(1, P + 1) * v / L]),
        speed=v,
        contacts=sc.contacts,
        n_harmonics=N,
    )
    order = list(res.n)

    def A(k, m):
        if abs(k) > N:
            return np.zeros((4, 4), complex)
        return res.A[m, order.index(k)] if m >= 0 else np.conj(res.A[-m, order.index(-k)])

    ps = [p for p in range(-P, P + 1) if p != 0]
    M = np.zeros((4 * len(ps),) * 2, complex)
    rhs = np.zeros(4 * len(ps), complex)
    F0 = np.array(sc.initial_forces(), dtype=float)
    for i, p in enumerate(ps):
        aW, aC = linear_receptances(sc.vehicle, v, p * Om)
        M[4 * i : 4 * i + 4, 4 * i : 4 * i + 4] += aW + aC
        for j, m in enumerate(ps):
            M[4 * i : 4 * i + 4, 4 * j : 4 * j + 4] += A(p - m, m)
        rhs[4 * i : 4 * i + 4] = -A(p, 0) @ F0
    return np.linalg.solve(M, rhs).reshape(len(ps), 4)


@pytest.mark.slow  # the default rolling build (about 75 s) and a 1 s co-simulation
def test_smooth_rail_force_lines_equal_the_harmonic_balance_solution(tmp_path):
    """Issue 12, validation 5. The smooth_rail scenario (rolling contacts, no roughness) in
    co-simulation of the native FMUs, 1 s: the lines of the periodic contact force at
    p·v/L, p = 1..5 (least squares over the last whole periods after 0.4 s, with a
    quadratic trend for the decaying start transient), against the Hill solution
    `_hill_lines` (P = 6 lines, harmonics to N = 12, independent of the fits and of the
    time stepping). Vertical (normal) forces within 2 % of each line, the issue's bound:
    the fits are within 1 % of the point scale and the quasi-static response to the wheel
    load is exact (`static_corrections`). Lateral creep forces within 5 %: their lines are
    50× smaller than the static lateral load, so the fits' 1 % of the point scale weighs
    more there."""
    from vehicle_demo import cosim, fmu_cache
    from vehicle_demo.scenario import builtin, from_mapping, load

    sc = from_mapping(dict(load(builtin("smooth_rail")).source, duration=1.0))
    track = sc.rail_tracks()[0][1]
    cache = tmp_path / "cache"
    out = cosim.run_fmus(
        sc,
        fmu_cache.track_fmu_for(sc, cache, "native"),
        fmu_cache.vehicle_fmu_for(sc, cache, "native"),
    )
    P = 6
    hill = _hill_lines(sc, track, P, 12)
    t, F = out["time_s"], out["force"]
    Om = 2 * np.pi * sc.speed / track.L
    T = track.L / sc.speed
    sel = t >= t[-1] - int((t[-1] - 0.4) / T) * T
    tt = t[sel] - t[sel].mean()
    lines = np.arange(-10, 11)
    basis = np.column_stack([np.exp(1j * p * Om * t[sel]) for p in lines] + [tt, tt**2])
    for ch, bound in ((0, 0.02), (1, 0.05), (2, 0.02), (3, 0.05)):
        c = np.linalg.lstsq(basis, F[sel, ch].astype(complex), rcond=None)[0]
        assert abs(c[10].real / sc.initial_forces()[ch] - 1) < 1e-4  # mean = static load
        for p in range(1, 6):
            ref = hill[p + P - 1, ch]
            got = c[p + 10]
            assert abs(got - ref) <= bound * abs(ref), (ch, p, got, ref)


class _LinearWheel:
    """A wheel mass on a linear contact spring under a constant load, as a vehicle
    participant of `vehicle_demo.master` (channels vertical_1, lateral_1 of one contact;
    no lateral contact). Stepped like `vehicle_runtime.simulator`: the rail displacement
    extrapolated linearly over the step, classical Runge–Kutta in 4 substeps."""

    def __init__(self, mass: float, stiffness: float, load: float) -> None:
        self.m, self.k, self.W = mass, stiffness, load

    def init(self, rail) -> None:
        self.y = self.y_prev = float(rail[0])
        self.h_prev = 0.0
        self.z, self.v = self.y + self.W / self.k, 0.0

    def evaluate(self, rail):
        self.y = float(rail[0])
        return np.array([self.k * (self.z - self.y), 0.0]), np.array([-self.k, 0.0]), [self.z]

    def set_rail(self, rail) -> None:
        self.y = float(rail[0])

    def step(self, t: float, h: float) -> None:
        slope = (self.y - self.y_prev) / self.h_prev if self.h_prev > 0 else 0.0
        y0 = self.y

        def f(x, tau):
            return np.array([x[1], (self.W - self.k * (x[0] - y0 - slope * tau)) / self.m])

        x, dt = np.array([self.z, self.v]), h / 4
        for q in range(4):
            tau = q * dt
            k1 = f(x, tau)
            k2 = f(x + 0.5 * dt * k1, tau + 0.5 * dt)
            k3 = f(x + 0.5 * dt * k2, tau + 0.5 * dt)
            k4 = f(x + dt * k3, tau + dt)
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.z, self.v = x
        self.y_prev, self.h_prev = y0, h

    def last_message(self) -> str:
        return ""

    def close(self) -> None:
        pass


def rolling_wheel_both_ways(track, v: float, h: float, duration: float):
    """A wheel (710 kg, static load 64.1 kN, linearised Hertz contact 1.22 GN/m) rolling
    at ``v`` (m/s) from 0.3 m for ``duration`` (s) at step ``h`` (s), two independent ways:
    the rolling model (default moving table, checked fits, static corrections) coupled by
    the co-simulation master, and `direct.rolling_wheel_history` (finite elements stepped
    by Newmark's method, starting 10 spans earlier at -5.7 m: the same place in a span).
    Returns ``(t, F_fe, F_model)``: times (s) and the two contact forces (N)."""
    from curvetrack_core.direct import rolling_wheel_history
    from curvetrack_core.harmonic_fit import fit_moving_table_checked, static_corrections
    from fmu_src.build import MIDPOINT_ROUNDS, ROLLING_HARMONICS, default_moving_freqs
    from vehicle_demo import master
    from vehicle_demo.participants import LocalTrack

    m, k, W = 710.0, 1.22e9, 64108.35
    mt = build_moving_table(
        track, [0.3], speed=v, freqs=default_moving_freqs(), n_harmonics=ROLLING_HARMONICS
    )
    mt, fits, _ = fit_moving_table_checked(mt, rounds=MIDPOINT_ROUNDS)
    st = RollingStepper(
        [(n, f.poles, f.residues) for n, f in fits],
        2 * np.pi * v / track.L,
        static_corrections(mt, fits),
    )
    local = LocalTrack.__new__(LocalTrack)
    local.st, local.time_varying = st, True
    sc = SimpleNamespace(
        step=h,
        duration=duration,
        tolerance=1e-3,
        max_iterations=20,
        initial_forces=lambda: [W, 0.0],
    )
    out = master.run(sc, local, _LinearWheel(m, k, W))
    t, F_fe = rolling_wheel_history(
        track, speed=v, z_start=-5.7, duration=duration, step=h, wheel_mass=m,
        contact_stiffness=k, static_load=W,
    )  # fmt: skip
    return t, F_fe, out["force"][:, 0]


@pytest.mark.slow  # two moving tables with their checks and two FE runs: about 5 min
@pytest.mark.parametrize("kmh", [60.0, 80.0])
def test_rolling_wheel_against_finite_elements_stepped_in_time(gb60, kmh):
    """Issue 12, validation 6. A wheel (710 kg, static load 64.1 kN, linearised Hertz
    contact 1.22 GN/m) rolling from mid-span over the Table 3 track for 0.4 s: the rolling
    model (default moving table, checked fits, static corrections) coupled by the
    co-simulation master, against `direct.rolling_wheel_history` (finite elements stepped by
    Newmark's method; shares no code with the moving-load solution, the fits or the
    master). The dynamic part of the contact force after 0.1 s agrees within 3 % rms.

    Both forces are low-passed (8th-order Butterworth, forward–backward) at half the FE
    mesh's node-passing frequency v/Δz (Δz = L/16): a point load crossing quadratic
    elements excites the FE rail at v/Δz and its multiples, an artefact of the mesh that is
    ~250 N at 80 km/h and moves up with a finer mesh. The band kept (300 Hz at 80 km/h)
    holds the fastener-passing lines to 8 v/L. The FE rail's loss factor is viscous at
    100 Hz instead of hysteretic (η = 0.01: a minor damping next to the pads'). At 40 km/h
    the difference is 3.4 %: the lines at 7 and 8 v/L (130 and 150 Hz there, amplified by
    the wheel–track resonance) come from harmonics above the fitted n ≤ 6, which the model
    has in their quasi-static part only (`STATIC_HARMONICS`)."""
    from scipy.signal import butter, sosfiltfilt

    v, h, duration = kmh / 3.6, 2e-5, 0.4
    t, F_fe, F_model = rolling_wheel_both_ways(gb60, v, h, duration)
    sos = butter(8, 0.5 * v / (gb60.L / 16), fs=1 / h, output="sos")
    a = sosfiltfilt(sos, F_fe - F_fe.mean())
    b = sosfiltfilt(sos, F_model - F_model.mean())
    sel = (t >= 0.1) & (t <= duration - 0.02)  # clear of the filter's end effects
    da, db = a[sel] - a[sel].mean(), b[sel] - b[sel].mean()
    rms = np.sqrt(np.mean(da**2))
    assert rms > 100.0  # N: the wheel does feel the fasteners pass
    assert np.sqrt(np.mean((da - db) ** 2)) <= 0.03 * rms


def test_finite_element_wheel_starts_and_stays_in_equilibrium(gb60):
    """`direct.rolling_wheel_history` at a creeping 1 cm/s for 20 ms: the wheel starts in
    static equilibrium and Newmark's scheme keeps it there, so the contact force stays at
    the static load within 1e-4 (the load moves 0.2 mm from an element end, where the
    mesh's rail-head interpolation has a slope kink: a first-order change of ~1e-5; the
    dynamic forces at speed are ~1e-2); a path leaving the mesh is refused."""
    from curvetrack_core.direct import rolling_wheel_history

    kw = dict(wheel_mass=710.0, contact_stiffness=1.22e9, static_load=64108.35, step=2e-5)
    t, F = rolling_wheel_history(gb60, speed=0.01, z_start=0.3, duration=0.02, **kw)
    assert t.size == F.size == 1001
    assert np.max(np.abs(F / 64108.35 - 1)) < 1e-4
    with pytest.raises(ValueError, match="path"):
        rolling_wheel_history(gb60, speed=30.0, z_start=0.3, duration=2.0, **kw)


@pytest.mark.slow  # the rolling build (about 4 min) and 30 s simulated (about 3.5 min)
def test_rolling_default_scenario_30_s_is_stable_with_the_static_mean(tmp_path):
    """Issue 12, validation 7. The default scenario (random roughness at the ISO 3095
    limit, 80 km/h) with rolling contacts, 30 s simulated with the native FMUs: the forces
    stay bounded (no growth: the rms of the dynamic vertical force in the last 5 s within
    20 % of that in the first 5 s after the start, and the wheels never lose contact), and
    the mean vertical and lateral forces equal the static wheel load and the quasi-static
    lateral load within 0.1 % (the vehicle's mean acceleration is zero, so its weight is
    carried on average; the random profile has zero mean)."""
    from vehicle_demo import cosim, fmu_cache
    from vehicle_demo.scenario import builtin, from_mapping, load

    sc = from_mapping(dict(load(builtin("default")).source, contact="rolling", duration=30.0))
    cache = tmp_path / "cache"
    out = cosim.run_fmus(
        sc,
        fmu_cache.track_fmu_for(sc, cache, "native"),
        fmu_cache.vehicle_fmu_for(sc, cache, "native"),
    )
    t, F = out["time_s"], out["force"]
    static = np.array(sc.initial_forces())
    assert np.all(np.isfinite(F))
    for ch in (0, 2):
        assert F[:, ch].min() > 0.0  # in contact throughout
        first = F[(t > 1.0) & (t < 6.0), ch]
        last = F[t > 25.0, ch]
        assert abs(np.std(last) / np.std(first) - 1) < 0.2
    mean = F[t > 1.0].mean(axis=0)
    assert np.all(np.abs(mean / static - 1) < 1e-3), mean / static
