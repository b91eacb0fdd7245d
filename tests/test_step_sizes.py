"""Any communication step a host may choose, up to 1 s, in every FMU: fmpy's
``simulate_fmu`` at output intervals from 2e-5 s to 1e-2 s (and 1 s), stationary and
rolling track, pythonfmu and native, and the vehicle."""

from __future__ import annotations

import re

import numpy as np
import pytest
from fmpy import simulate_fmu

from vehicle_demo.fmu import build_vehicle_fmu
from vehicle_demo.native_vehicle import build_native_vehicle_fmu
from vehicle_demo.scenario import builtin, from_mapping, load

#: Output intervals (s) fmpy is asked for; each is also the communication step.
INTERVALS = (2e-5, 1e-4, 1e-3, 1e-2)

TRACKS = ["track_fmu", "native_fmu", "rolling_track_fmu", "rolling_native_fmu"]


def _held_force(stop: float) -> np.ndarray:
    """fmpy input signal: constant forces (N) on contact 1 from t = 0 (set during
    initialisation too), so that the input is held exactly whatever the step."""
    sig = np.zeros(
        2, dtype=[("time", float), ("force_vertical_1", float), ("force_lateral_1", float)]
    )
    sig["time"] = [0.0, stop]
    sig["force_vertical_1"] = 6e4
    sig["force_lateral_1"] = 1e4
    return sig


def _track_run(fmu, h: float, stop: float) -> tuple[np.ndarray, np.ndarray]:
    out = ["disp_vertical_1", "disp_lateral_1", "disp_vertical_2"]
    r = simulate_fmu(
        str(fmu),
        stop_time=stop,
        output_interval=h,
        input=_held_force(stop),
        start_values={"start_in_equilibrium": False},
        output=out,
    )
    return r["time"], np.column_stack([r[name] for name in out])


def _at(t: np.ndarray, y: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Rows of ``y`` at the recorded times nearest to ``points`` (each a recorded time)."""
    k = np.array([np.argmin(np.abs(t - p)) for p in points])
    assert np.allclose(t[k], points, rtol=0, atol=1e-9)
    return y[k]


@pytest.mark.parametrize("which", TRACKS)
def test_track_fmus_take_any_step_exactly(which, request):
    """Under a force switched on at t = 0 from rest (`start_in_equilibrium = false`), the
    rail's transient (stationary) and its fastener-passing modulation (rolling) at the
    points t = 0.01, ..., 0.05 s are the same whether fmpy steps at 2e-5, 1e-4, 1e-3 or
    1e-2 s, within 1e-9 of the largest displacement. The bound: each part of the model is
    stepped exactly for a force linear over the step (a held force is), and the rolling
    modulation is evaluated at the point itself, so the step changes only the rounding,
    about 1e-13 after 2500 steps; no step is discarded (the rolling FMU used to refuse any
    step above 1/(10 N f_p), 6.8e-4 s here)."""
    fmu = request.getfixturevalue(which)
    stop = 0.05
    points = np.arange(1, 6) * 0.01
    runs = {h: _at(*_track_run(fmu, h, stop), points) for h in INTERVALS}
    ref = runs[INTERVALS[0]]
    scale = np.max(np.abs(ref))
    assert scale > 0
    for h, got in runs.items():
        assert np.max(np.abs(got - ref)) <= 1e-9 * scale, h


@pytest.mark.parametrize("which", TRACKS)
def test_track_fmus_take_one_second_steps(which, request):
    """Steps of 1 s (the longest a host is promised) run, and give at t = 1 s and 2 s the
    displacements of a run at 1e-2 s within 1e-9 of their size (same reason as above)."""
    fmu = request.getfixturevalue(which)
    points = np.array([1.0, 2.0])
    coarse = _at(*_track_run(fmu, 1.0, 2.0), points)
    fine = _at(*_track_run(fmu, 1e-2, 2.0), points)
    assert np.all(np.isfinite(coarse))
    assert np.max(np.abs(coarse - fine)) <= 1e-9 * np.max(np.abs(fine))


@pytest.fixture(scope="module")
def vehicles(tmp_path_factory):
    """Vehicle FMUs (pythonfmu, native) of the sinusoid scenario with fixed contacts: a
    20 µm, 50 mm corrugation at 80 km/h (444 Hz under the wheels)."""
    sc = from_mapping(dict(load(builtin("sinusoid")).source, contact="fixed"))
    root = tmp_path_factory.mktemp("step_vehicles")
    return {
        "pythonfmu": build_vehicle_fmu(sc, root / "py.fmu"),
        "native": build_native_vehicle_fmu(sc, root / "c.fmu"),
    }


@pytest.mark.parametrize("runtime", ["pythonfmu", "native"])
def test_vehicle_fmus_take_any_step(vehicles, runtime):
    """On a rigid rail (rail displacements left at 0), the vehicle's vertical contact force
    of wheel 1 at 1e-4, 1e-3 and 1e-2 s stays within 0.1 %, 2 % and 2 % of its dynamic
    amplitude (rms) of the 2e-5 s run (measured 0.01 %, 1.0 %, 0.8 %); a 1 s step runs.
    The vehicle takes ⌈h·|λ|max⌉ Runge–Kutta substeps, |λ|max its fastest rate
    (2,800 1/s here), so the substep is stable whatever the step; what remains is RK4's
    error at up to one substep per 1/|λ|max, a few substeps per period of the 444 Hz
    excitation (before, the substeps were fixed at the build's step, and a 1e-2 s step
    went unstable)."""
    fmu = vehicles[runtime]
    runs = {}
    for h in INTERVALS:
        r = simulate_fmu(str(fmu), stop_time=0.1, output_interval=h, output=["force_vertical_1"])
        runs[h] = (r["time"], r["force_vertical_1"])
    t0, f0 = runs[INTERVALS[0]]
    amplitude = np.std(f0)
    assert amplitude > 1e3  # the excitation is there: ~23 kN rms
    for h, bound in zip(INTERVALS[1:], (1e-3, 2e-2, 2e-2), strict=True):
        t, f = runs[h]
        assert np.max(np.abs(f - np.interp(t, t0, f0))) <= bound * amplitude, h
    r = simulate_fmu(str(fmu), stop_time=2.0, output_interval=1.0, output=["force_vertical_1"])
    assert np.all(np.isfinite(r["force_vertical_1"]))


def test_cosimulation_accuracy_per_step(native_fmu, tmp_path):
    """The README's co-simulation table: the dipped joint (1 mm over 0.5 m at 80 km/h,
    fixed contacts, native FMUs, our implicit master) at 1e-4 s and 2e-4 s against 2e-5 s:
    the rms difference of wheel 1's vertical force within 2 % and 8 % of its rms dynamic
    part (measured 1.3 % and 5.4 %; the P1 peak, of ~1 ms, is what a coarser step smears),
    and the scenario refuses a step above 1/(20 f_H) = 2.4e-4 s, at which the result stops
    being usable (at 1e-3 s the forces were off by twice their dynamic amplitude)."""
    from vehicle_demo import cosim
    from vehicle_demo.scenario import max_contact_step

    base = dict(load(builtin("dipped_joint")).source, contact="fixed")
    runs = {}
    for h in (2e-5, 1e-4, 2e-4):
        sc = from_mapping(dict(base, step=h))
        vehicle = build_native_vehicle_fmu(sc, tmp_path / f"v{h:g}.fmu")
        res = cosim.run_fmus(sc, native_fmu, vehicle)
        runs[h] = (res["time_s"], res["force"][:, 0])
    t0, f0 = runs[2e-5]
    dyn = np.std(f0)
    for h, bound in ((1e-4, 0.02), (2e-4, 0.08)):
        t, f = runs[h]
        assert np.sqrt(np.mean((f - np.interp(t, t0, f0)) ** 2)) <= bound * dyn, h
    sc = from_mapping(base)
    assert 2e-4 < max_contact_step(sc.vehicle) < 1e-3
    with pytest.raises(ValueError, match="does not resolve the wheel-rail contact"):
        from_mapping(dict(base, step=1e-3))


def test_hold_coefficients_of_a_new_size_are_the_whole_array_formula_bit_for_bit():
    """A new step size sums the small-|ph| series only at the poles that need it, in
    Python numbers (a new size at every call cost 6.4x a fixed step in the Python runtime;
    the series at all poles was most of it). The coefficients must be those of the
    whole-array form (both branches everywhere, then chosen) to the last bit: a wheel–rail
    force moves by about 1e-9 N per 1e-16 of relative displacement, and users keep force
    histories as regression references. Checked over |z| from 1e-9 to 10 (both sides of
    the 1e-2 threshold, any phase) and array lengths from 1 to 500."""
    from fmu_src.track_runtime import hold

    def horner(coefficients, z):
        a, b = z.real, z.imag
        r, i = np.full(z.shape, coefficients[0]), np.zeros(z.shape)
        for c in coefficients[1:]:
            r, i = r * a - i * b + c, r * b + i * a
        return r + 1j * i

    def whole_array(z):
        small = np.abs(z) < 1e-2
        zs = np.where(small, 1.0, z)
        em1 = np.expm1(zs)
        phi1 = np.where(small, horner(hold._PHI1_SERIES, z), em1 / zs)
        phi2 = np.where(small, horner(hold._PHI2_SERIES, z), (em1 - zs) / zs**2)
        return phi1, phi2

    rng = np.random.default_rng(11)
    for n in (1, 2, 5, 72, 224, 500):
        for _ in range(40):
            z = 10 ** rng.uniform(-9, 1, n) * np.exp(1j * rng.uniform(0, 2 * np.pi, n))
            for got, want in zip(hold._phi(z), whole_array(z), strict=True):
                assert np.array_equal(got, want), n


def test_feedthrough_of_a_step_is_the_per_row_sum_bit_for_bit():
    """The feedthrough of a new step size is taken with the poles contiguous
    (`stepper.feedthrough_weights`, half the time of the (row, pole, channel) layout) and
    for displacement and velocity in one sum. Each entry must still be the sum over the
    poles in order of the (row, pole, channel) form, ``Re Σ_k W_k β_k + D`` and
    ``Re Σ_k W_k p_k β_k + Re Σ_k W_k + D/h``, to the last bit, for the reason of the test
    above (forces of regression references). Random 4-channel model, 72 poles, several
    step sizes."""
    from fmu_src.track_runtime.hold import hold_coefficients
    from fmu_src.track_runtime.stepper import Stepper

    rng = np.random.default_rng(5)
    K, m = 72, 4
    p = -(10 ** rng.uniform(1, 4, K)) + 1j * 10 ** rng.uniform(1, 5, K)
    W = rng.standard_normal((K, m, m)) + 1j * rng.standard_normal((K, m, m))
    D = rng.standard_normal((m, m)) * 1e-10
    st = Stepper({"poles": p, "weights": W, "D": D})
    C = np.transpose(W, (1, 0, 2))  # (i, k, j)
    Cp = np.transpose(W * p[:, None, None], (1, 0, 2))
    for h in (2e-5, 3.3e-5, 1e-3, 0.7):
        beta = hold_coefficients(p, h)[2]
        want = np.concatenate(
            (
                np.real(np.einsum("ikj,k->ij", C, beta)) + D,
                np.real(np.einsum("ikj,k->ij", Cp, beta)) + np.real(W.sum(axis=0)) + D / h,
            )
        )
        assert np.array_equal(st._coefficients(h)[3], want), h


def test_derived_step_sizes_are_exact_to_1e_13_restore_to_the_bit_and_stay_bounded():
    """A new step size within hold.ANCHOR_RHO (1/64) of an exactly computed one is derived
    from it (`hold.Anchors`, as the native runtime does): a variable-step host then pays
    about 2x a fixed step instead of 4x. Checked on a random 4-channel model with 72 poles
    (|p h| up to about 30 at h = 2e-5 s, so that both the series and the exactly computed
    stiff poles are used), over 300 steps of h (1 + 0.25 sin 0.7k):
    - the displacements stay within 1e-13 of the largest one of a run that computes every
      size exactly (the bound the native derivation is held to; each coefficient is within
      1.5e-15 of its exact value, `tests/test_hold.py`);
    - a state saved with a derived size pending names its anchor, so another instance
      restoring it makes that size from the same anchor and gives the same displacements to
      the bit (forces of regression references move by 1e-9 N per 1e-16); a state that
      does not name one (saved by an earlier runtime) is computed exactly; a bad name (not
      a number, or farther than ANCHOR_RHO from the pending size) is refused;
    - at most hold.ANCHORS anchors and CACHE_SIZE discretisations are kept."""
    from fmu_src.track_runtime import hold
    from fmu_src.track_runtime.stepper import CACHE_SIZE, Stepper

    rng = np.random.default_rng(9)
    K, m = 72, 4
    p = -(10 ** rng.uniform(1, 5.5, K)) + 1j * 10 ** rng.uniform(1, 6.2, K)
    W = rng.standard_normal((K, m, m)) + 1j * rng.standard_normal((K, m, m))
    model = {"poles": p, "weights": W, "D": rng.standard_normal((m, m)) * 1e-10}
    assert np.abs(p * 2e-5).max() > hold.DERIVE_Z  # both kinds of pole are exercised
    derived, exact = Stepper(model), Stepper(model, derive=False)
    u0 = np.array([5e4, 1e3, 5e4, 1e3])
    for st in (derived, exact):
        st.reset(u0)
    hs = 2e-5 * (1 + 0.25 * np.sin(0.7 * np.arange(300)))
    ys, ye, saved = [], [], None
    for k, h in enumerate(hs):
        u = u0 + 2e3 * rng.standard_normal(4)
        for st, out in ((derived, ys), (exact, ye)):
            st.set_input(u)
            out.append(st.outputs()[0])
        if k == 150:
            saved, u_saved, y_saved = derived.get_state(), u, ys[-1]
        derived.step(float(h))
        exact.step(float(h))
    ys, ye = np.array(ys), np.array(ye)
    assert np.abs(ys - ye).max() <= 1e-13 * np.abs(ye).max()
    assert not np.array_equal(ys, ye)  # sizes were derived, not computed exactly
    assert saved["h_anchor"] is not None
    other = Stepper(model)
    other.set_state(saved)
    other.set_input(u_saved)
    assert np.array_equal(other.outputs()[0], y_saved)
    old = Stepper(model)
    old.set_state({k: v for k, v in saved.items() if k != "h_anchor"})  # exact pending
    old.set_input(u_saved)
    assert np.abs(old.outputs()[0] - y_saved).max() <= 1e-13 * np.abs(ye).max()
    for bad in ("2e-5", -1.0, float("nan"), True, 1.0, saved["h"] * 1.1):  # 1.0: beyond reach
        with pytest.raises(ValueError, match="does not match"):
            Stepper(model).set_state(dict(saved, h_anchor=bad))
    for h in 2e-5 * 10 ** rng.uniform(-1, 1, 300):
        derived.set_input(u0)
        derived.step(float(h))
    kept = derived._anchors
    assert len(kept._anchors) <= hold.ANCHORS
    assert kept._steps == sorted(kept._anchors)  # each anchor once, in order
    assert derived.cached_discretisations <= CACHE_SIZE
    # The same reach and number of anchors as the native runtime's.
    from fmu_src.native_build import NATIVE

    header = (NATIVE / "curvetrack_model.h").read_text()
    rho = re.search(r"#define CT_ANCHOR_RHO \(1\.0 / (\d+)\)", header).group(1)
    assert 1.0 / int(rho) == hold.ANCHOR_RHO
    assert int(re.search(r"#define CT_CACHE (\d+)", header).group(1)) == hold.ANCHORS
