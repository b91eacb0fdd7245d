"""Rolling contacts over changed supports (issue 23, item 2): the fits of
`curvetrack_core.support_fit`, the runtime `fmu_src.track_runtime.local`, and the
co-simulation over a failed fastener against the direct finite-element model."""

from __future__ import annotations

import copy
from types import SimpleNamespace

import numpy as np
import pytest

from curvetrack_core.presets import metro_gb60
from curvetrack_core.receptance import receptance_matrix, static_receptance_matrix
from curvetrack_core.supports import check_support_changes

FAILED = {0: {"kv": 0.0, "cv": 0.0}}
SPEED = 25.0  # m/s
W = 64108.35  # N, the static wheel load of tests/test_rolling.py's wheel


@pytest.fixture(scope="module")
def gb60():
    return metro_gb60(R=300.0)


@pytest.fixture(scope="module")
def failed_model(gb60):
    """A rolling model file of one contact starting over a failed fastener (z = 0), and
    its text (about 45 s: the moving table and the changed supports' fits)."""
    from fmu_src.build import rolling_model_text
    from fmu_src.track_runtime.model_file import read_model

    text = rolling_model_text(gb60, speed=SPEED, contacts=[0.0], support_changes=FAILED)
    return read_model(text), text


@pytest.mark.slow  # the loop test below covers the same algebra for several supports
def test_fitted_pieces_give_the_changed_receptance(gb60):
    """The moving ↔ fixed fit, the fixed ↔ fixed fit and the exact ΔK, combined as the
    runtime combines them (``H − h ΔK h/(1 + G ΔK)``), give the changed track's point
    receptance of `receptance_matrix` (the Woodbury solution, validated against finite
    elements in tests/test_support_changes.py) within 1 %: the fits' own criterion
    (`support_fit.DEFAULT_TOL`, against the scale √(|H_dd||H_cc|)), at the support, a
    quarter and half a span from it and 1 m away, 30 Hz to 2 kHz."""
    from curvetrack_core.support_fit import support_model

    sm = support_model(gb60, check_support_changes(gb60, FAILED))
    f = np.array([30.0, 60.0, 100.0, 200.0, 500.0, 1000.0, 2000.0])
    s = 2j * np.pi * f
    d = sm.dynamics
    dK = d.a0[0] + d.a1[0] * s
    G = sm.receptance.frequency_response(f)[:, 0, 0]
    T = sm.transfer(f)
    for x in (0.0, 0.15, 0.3, 1.0):
        Hp = receptance_matrix(gb60, f, positions=[x])[:, 0, 0]
        Hc = receptance_matrix(gb60, f, positions=[x], support_changes=FAILED)[:, 0, 0]
        h = T[:, 0, 0, np.argmin(np.abs(sm.transfer.xi - x))]
        model = Hp - h * dK * h / (1 + G * dK)
        assert np.max(np.abs(model - Hc) / np.abs(Hc)) < 0.01, x
        assert np.max(np.abs(Hc - Hp) / np.abs(Hp)) > 0.1  # the change matters here


def test_static_start_is_the_changed_static_compliance(gb60, failed_model):
    """Started in equilibrium under the wheel load over the failed fastener, the rail
    deflection is the changed track's static compliance times the load within 0.1 % (the
    fits impose the static value; the periodic rolling part's static corrections are
    exact), where the periodic track's is 44 % less."""
    from fmu_src.track_runtime.local import track_stepper

    st = track_stepper(failed_model[0])
    F = np.array([W, 0.0])
    st.reset(F)
    st.set_input(F)
    y = st.outputs()[0]
    changed = static_receptance_matrix(gb60, positions=[0.0], support_changes=FAILED) @ F
    periodic = static_receptance_matrix(gb60, positions=[0.0]) @ F
    assert abs(y[0] / changed[0] - 1) < 1e-3
    assert periodic[0] < 0.6 * changed[0]
    assert st.support_forces() == pytest.approx([0.0], abs=1e-9)  # a failed fastener


def test_compliance_is_the_derivative_of_the_outputs(failed_model):
    """The one-step compliance the runtime reports (the changed supports' loop included)
    is the derivative of its displacement outputs in the forces just set: the outputs are
    affine in the forces, so a finite difference of 1 kN agrees to rounding (1e-6)."""
    from fmu_src.track_runtime.local import track_stepper

    st = track_stepper(failed_model[0])
    F = np.array([W, 2000.0])
    st.reset(F)
    for _ in range(7):
        st.set_input(F)
        st.step(2e-5)
    st.set_input(F)
    y0, C = st.outputs()[0].copy(), st.compliance()
    assert C[0, 0] > st.rolling.compliance()[0, 0] * 1.01  # the change adds compliance
    for j in range(2):
        st.set_input(F + 1000.0 * np.eye(2)[j])
        dy = (st.outputs()[0] - y0) / 1000.0
        assert np.allclose(dy, C[:, j], rtol=1e-6, atol=1e-9 * abs(C).max())


def test_model_file_and_state_round_trip(failed_model):
    """The changed supports' block of the model file reads back to the numbers written
    (the writer uses round-trip float formatting), the slave's state restores exactly
    (the next outputs are bit-identical), a state that does not fit is refused and changes
    nothing, and a corrupted block is refused."""
    from fmu_src.track_runtime.local import track_stepper
    from fmu_src.track_runtime.model_file import ModelError, read_model, sealed

    model, text = failed_model
    again = read_model(text)["changed_supports"]
    sup = model["changed_supports"]
    assert np.array_equal(again["transfer_weights"], sup["transfer_weights"])
    assert again["channels"] == sup["channels"] == [{"j": 0, "kind": 0, "name": "vertical"}]
    st = track_stepper(model)
    F = np.array([W, 0.0])
    st.reset(F)
    for _ in range(5):
        st.set_input(F)
        st.step(2e-5)
    state = copy.deepcopy(st.get_state())
    st.set_input(F * 1.1)
    st.step(3e-5)
    st.set_input(F)
    expect = st.outputs()
    st.set_state(state)
    st.set_input(F * 1.1)
    st.step(3e-5)
    st.set_input(F)
    assert all(np.array_equal(a, b) for a, b in zip(st.outputs(), expect, strict=True))
    with pytest.raises(ValueError, match="state does not match"):
        st.set_state({k: v for k, v in state.items() if k != "A"})
    bad = copy.deepcopy(state)
    bad["G"]["x_re"] = bad["G"]["x_re"][:-1]  # the last part restored is the one refused
    before = st.get_state()
    with pytest.raises(ValueError, match="state does not match"):
        st.set_state(bad)
    assert st.get_state() == before  # a refused restore changes nothing
    split = copy.deepcopy(state)  # A and C step together: one pending interval
    split["C"]["beta_re"][0] += 1e-9
    with pytest.raises(ValueError, match="state does not match"):
        st.set_state(split)
    assert st.get_state() == before
    body = text.rpartition("crc32 ")[0].splitlines()
    at = next(i for i, ln in enumerate(body) if ln.startswith("support_channel "))
    body[at] = body[at].replace(" vertical ", " vertical 1.0 ")
    with pytest.raises(ModelError, match="support_channel"):
        read_model(sealed(body))


def test_window_rows_are_the_grid_interpolated_through_a_whole_pass(failed_model):
    """The transfer weights ``R_k(t)`` that the runtime gathers (once per cell entered,
    `local.SupportedRollingStepper._window`) and their rates ``v ∂R_k/∂x`` equal a direct
    linear interpolation of the fit's grid (``np.interp`` per pole, zero outside the
    window) at every point of a pass of one contact through the whole window: entering,
    crossing every cell, leaving. The step, 1/√3 of a cell's crossing time, puts the
    points anywhere in the cells (the rates, which jump at a grid point, are compared
    away from one). Tolerance 1e-12 of the largest weight or rate: the same
    interpolation with other roundings (ξ in seconds of travel, the slope per cell)."""
    from fmu_src.track_runtime.local import track_stepper

    model, _ = failed_model
    sup = model["changed_supports"]
    (xi0, dxi), Wg = sup["grid"], sup["transfer_weights"][:, 0]  # (K, 2 directions, X)
    X = Wg.shape[-1]
    start = xi0 - 3.0 * dxi  # the changed DOF is at z = 0
    passing = copy.deepcopy(model)
    passing["contacts_m"] = [start]
    st = track_stepper(passing)
    st.reset(np.array([W, 0.0]))
    per_cell = 3.0**0.5  # steps
    h = dxi / SPEED / per_cell
    grid = xi0 + dxi * np.arange(X)
    slope = np.diff(Wg, axis=-1) / dxi
    scale = np.abs(Wg).max()
    K = Wg.shape[0]
    n_steps = int((X + 6) * per_cell)
    seen = set()
    for _ in range(n_steps):
        xi = start + SPEED * st.t
        inside = xi0 <= xi < grid[-1]
        if inside:
            seen.add(int((xi - xi0) // dxi))
        q = (xi - xi0) / dxi
        cell = min(max(int(np.floor(q)), 0), X - 2)
        at_grid_point = abs(q - round(q)) < 1e-6
        for d in range(2):  # channel 0 vertical, 1 lateral (one contact, one DOF)
            expect = np.array(
                [np.interp(xi, grid, Wg[k, d].real) + 1j * np.interp(xi, grid, Wg[k, d].imag)
                 for k in range(K)]
            ) if inside else np.zeros(K)  # fmt: skip
            rate = SPEED * slope[:, d, cell] if inside else np.zeros(K)
            assert np.max(np.abs(st._Q[d, :K] - expect)) < 1e-12 * scale, (xi, d)
            if not at_grid_point:
                assert np.max(np.abs(st._Q[2 + d, :K] - rate)) < 1e-12 * scale * SPEED / dxi
        st.set_input(np.array([W, 0.0]))
        st.step(h)
    assert start + SPEED * st.t > grid[-1] + dxi  # the contact has left the window
    assert len(seen) > 0.55 * X  # and stood in most cells on its way


def _run(model, duration, h=2e-5):
    """The rolling model ``model`` under tests/test_rolling.py's linear wheel (710 kg on
    1.22 GN/m under 64.1 kN) through the co-simulation master: the contact force (N)."""
    from test_rolling import _LinearWheel

    from fmu_src.track_runtime.local import track_stepper
    from vehicle_demo import master
    from vehicle_demo.participants import LocalTrack

    local = LocalTrack.__new__(LocalTrack)
    local.st, local.time_varying = track_stepper(model), True
    sc = SimpleNamespace(
        step=h, duration=duration, tolerance=1e-3, max_iterations=20,
        initial_forces=lambda: [W, 0.0],
    )  # fmt: skip
    out = master.run(sc, local, _LinearWheel(710.0, 1.22e9, W))
    return out["time_s"], out["force"][:, 0]


def test_far_change_leaves_the_forces_periodic(failed_model):
    """Issue 23, validation 4: the failed fastener 100 supports ahead (60 m, far outside
    the 8 m window) and a short run (20 ms): the contact force equals the periodic
    rolling model's to 1e-9 N. The fits are shift-invariant, so the same model file with
    the support index moved is that track; its internal channels are never driven."""
    model = copy.deepcopy(failed_model[0])
    model["changed_supports"]["channels"][0]["j"] = 100
    periodic = {k: v for k, v in failed_model[0].items() if k != "changed_supports"}
    _, F_far = _run(model, 0.02)
    _, F_periodic = _run(periodic, 0.02)
    assert np.max(np.abs(F_far - F_periodic)) <= 1e-9
    near = failed_model[0]
    _, F_near = _run(near, 0.02)
    assert np.max(np.abs(F_near - F_periodic)) > 100.0  # the change itself is felt


def test_native_rolling_fmu_equals_the_python_runtime(failed_model, tmp_path):
    """The native CurvedTrack FMU of the same model file (C runtime,
    ``native/curvetrack_model.c``), driven through fmpy with varying forces and a state
    saved and restored midway, at a fixed step and at a step that changes at some calls:
    the displacements, velocities, compliance and support force equal the Python runtime's
    to 1e-10 of their scale (the same recursion; the C sums in another order, ~1e-15 per
    step). Built for co-simulation only: the description has no
    ModelExchange and no directional derivatives, and the runtime refuses both."""
    from fmpy import read_model_description

    from fmu_src.build import package_track
    from fmu_src.fmi import FmuInstance
    from fmu_src.track_runtime.local import track_stepper

    model, text = failed_model
    fmu = package_track(text, tmp_path / "R.fmu", "native")
    md = read_model_description(str(fmu))
    assert md.modelExchange is None and not md.coSimulation.providesDirectionalDerivative
    n = 60
    k = np.arange(n)
    forces = np.column_stack([W + 900.0 * np.sin(k * 0.21), 3e3 + 400.0 * np.cos(k * 0.17)])
    # A fixed step, and one that changes at some calls and comes back (the runtimes keep
    # the coefficients of the last step: a stale one would show here).
    patterns = {"fixed": np.full(n, 2e-5), "changing": 2e-5 * (1.0 + 0.5 * (k % 7 == 3))}
    names = ["disp_vertical_1", "disp_lateral_1", "vel_vertical_1", "vel_lateral_1"]
    names += [f"compliance_{a}__{b}" for a in ("vertical_1", "lateral_1")
              for b in ("vertical_1", "lateral_1")]  # fmt: skip
    names.append("support_force_1_N")
    for pattern, steps in patterns.items():
        times = np.concatenate([[0.0], np.cumsum(steps)])
        st = track_stepper(model)
        st.reset(forces[0])
        expect = []
        for u, h in zip(forces, steps, strict=True):
            st.set_input(u)
            y, v = st.outputs()
            expect.append(np.concatenate([y, v, st.compliance().ravel(), st.support_forces()]))
            st.step(h)
        expect = np.array(expect)
        with FmuInstance(fmu, "native-failed") as f:
            s, vr = f.slave, f.vr
            ins = [vr["force_vertical_1"], vr["force_lateral_1"]]
            outs = [vr[x] for x in names]
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
            s.setReal(ins, forces[0].tolist())
            s.exitInitializationMode()
            got, saved = [], None
            for j, u in enumerate(forces):
                if j == n // 2:
                    saved = s.getFMUstate()
                s.setReal(ins, u.tolist())
                got.append(s.getReal(outs))
                s.doStep(currentCommunicationPoint=times[j], communicationStepSize=steps[j])
            s.setFMUstate(saved)  # back to the middle: the second half again
            again = []
            for j, u in enumerate(forces[n // 2 :], start=n // 2):
                s.setReal(ins, u.tolist())
                again.append(s.getReal(outs))
                s.doStep(currentCommunicationPoint=times[j], communicationStepSize=steps[j])
            s.freeFMUstate(saved)
            with pytest.raises(Exception):  # noqa: B017 (fmpy raises a bare Exception)
                s.getDirectionalDerivative([outs[0]], [ins[0]], [1.0])
        got = np.array(got)
        scale = np.maximum(np.max(np.abs(expect), axis=0), 1e-300)
        assert np.max(np.abs(got[:, :-1] - expect[:, :-1]) / scale[:-1]) < 1e-10, pattern
        assert np.allclose(got[:, -1], 0.0, atol=1e-6)  # a failed fastener carries nothing
        assert np.array_equal(np.array(again), got[n // 2 :]), pattern


@pytest.mark.slow  # two rolling builds, two co-simulations and two FE runs: about 4 min
def test_failed_fastener_against_finite_elements_stepped_in_time(gb60):
    """Issue 23, validation 4: a wheel (710 kg, 64.1 kN, contact 1.22 GN/m) on a smooth
    rail at 25 m/s rolls over a failed fastener (kv = cv = 0) 8.1 m ahead of its start,
    0.45 s. The force change the defect causes (with minus without) from the rolling
    model with the changed support as an internal channel, through the co-simulation
    master, against `direct.rolling_wheel_history` with the same fastener removed (finite
    elements stepped by Newmark's method; no code in common with the fits): within 5 % of
    its peak (about 1.8 kN), both low-passed as in tests/test_rolling.py at half the FE
    mesh's node-passing frequency v/(L/16) (333 Hz here), where the FE rail's artefacts
    and its viscous stand-in for the loss factor differ from the model; measured 2 % at a
    500 Hz cut-off."""
    from scipy.signal import butter, sosfiltfilt

    from curvetrack_core.direct import rolling_wheel_history
    from fmu_src.build import rolling_model_text
    from fmu_src.track_runtime.model_file import read_model

    duration, h, j = 0.45, 2e-5, 14
    forces = {}
    for label, changes in (("periodic", None), ("failed", {j: FAILED[0]})):
        text = rolling_model_text(gb60, speed=SPEED, contacts=[0.3], support_changes=changes)
        t, forces[label] = _run(read_model(text), duration, h)
        # The FE run starts 10 spans earlier (the same place in a span), so the same
        # fastener is 10 indices lower.
        fe_changes = None if changes is None else {j - 10: FAILED[0]}
        _, forces["fe_" + label] = rolling_wheel_history(
            gb60, speed=SPEED, z_start=-5.7, duration=duration, step=h, wheel_mass=710.0,
            contact_stiffness=1.22e9, static_load=W, support_changes=fe_changes,
        )  # fmt: skip
    sos = butter(8, 0.5 * SPEED / (gb60.L / 16), fs=1 / h, output="sos")
    model = sosfiltfilt(sos, forces["failed"] - forces["periodic"])
    fe = sosfiltfilt(sos, forces["fe_failed"] - forces["fe_periodic"])
    peak = np.abs(fe).max()
    assert peak > 1000.0  # N: the failed fastener is felt
    assert abs(t[np.argmax(np.abs(model))] - t[np.argmax(np.abs(fe))]) < 2e-3
    assert np.max(np.abs(model - fe)) <= 0.05 * peak


def test_pythonfmu_rolling_fmu_over_a_failed_fastener(failed_model, tmp_path):
    """The pythonfmu CurvedTrack FMU of the same model file: it declares the changed
    support's force output (`support_force_1_N`, with its unit) and, driven through fmpy
    with varying forces, gives the runtime's displacements and support force exactly
    (1e-12 relative: the same code in the FMU), the support force zero (a failed fastener
    carries nothing) and the rail deflection over it the changed track's."""
    from fmu_src.build import package_track
    from fmu_src.fmi import FmuInstance
    from fmu_src.track_runtime.local import track_stepper

    model, text = failed_model
    fmu = package_track(text, tmp_path / "R.fmu", "pythonfmu")
    h, n = 2e-5, 40
    forces = np.column_stack([W + 500.0 * np.sin(np.arange(n) * 0.3), np.full(n, 3e3)])
    st = track_stepper(model)
    st.reset(forces[0])
    expect = []
    for u in forces:
        st.set_input(u)
        expect.append(np.concatenate([st.outputs()[0], st.support_forces()]))
        st.step(h)
    with FmuInstance(fmu, "failed") as f:
        var = {v.name: v for v in f.md.modelVariables}
        assert var["support_force_1_N"].unit == "N"
        assert var["support_force_1_N"].causality == "output"
        s, vr = f.slave, f.vr
        ins = [vr["force_vertical_1"], vr["force_lateral_1"]]
        outs = [vr["disp_vertical_1"], vr["disp_lateral_1"], vr["support_force_1_N"]]
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setReal(ins, forces[0].tolist())
        s.exitInitializationMode()
        got = []
        for k, u in enumerate(forces):
            s.setReal(ins, u.tolist())
            got.append(s.getReal(outs))
            s.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
    got, expect = np.array(got), np.array(expect)
    assert np.allclose(got[:, :2], expect[:, :2], rtol=1e-12, atol=0)
    assert np.allclose(got[:, 2], 0.0, atol=1e-6)


@pytest.mark.parametrize(
    "preset_name, changes",
    [
        ("metro_gb60", {3: {"kv": 0.0, "cv": 0.0}, 4: {"kh": 2e8, "kr": 1e5}}),
        ("ballasted_60e1", {0: {"kbv": 1e3}, 2: {"kv": 1e9, "ms": 300.0, "kbh": 5e7}}),
    ],
)
def test_change_dynamics_are_the_support_stiffness_change(preset_name, changes):
    """`support_fit.support_dynamics` realises ΔK(s) = a0 + a1 s + Σ g/(s − q) exactly:
    on every changed DOF it equals `supports.stiffness_changes` (the frequency-domain
    solver's ΔK, `beam.PlaneOperator.support_stiffness`) to 1e-9 of the larger of the
    old and new stiffness, from 1 Hz to 5 kHz and at 0, a fastener and, on a second layer,
    a sleeper with its two poles (the partial fractions of the series chain); the new
    support's own stiffness likewise. Only the DOFs whose fields change are channels."""
    from curvetrack_core.beam import plane_operator
    from curvetrack_core.presets import preset
    from curvetrack_core.support_fit import support_channels, support_dynamics
    from curvetrack_core.supports import stiffness_changes

    track = preset(preset_name, R=300.0)
    ch = check_support_changes(track, changes)
    channels = support_channels(track, ch)
    dyn = support_dynamics(track, ch, channels)
    f = np.concatenate([[0.0], np.geomspace(1.0, 5000.0, 200)])
    s = 2j * np.pi * f

    def realised(a0, a1, poles, W, i):
        out = a0[i] + a1[i] * s
        for q, w in zip(poles, W[:, i, i], strict=True):
            out = out + (
                w / (s - q) if q.imag == 0 else w / 2 / (s - q) + np.conj(w) / 2 / (s - np.conj(q))
            )
        return out

    order = [j for j, _ in ch.changes]
    for plane in ("inplane", "outofplane"):
        op = plane_operator(track, plane)
        exact = stiffness_changes(op, track, ch, 2 * np.pi * f + 0j)  # (F, J, 2)
        base = op.support_stiffness(2 * np.pi * f + 0j)
        for i, c in enumerate(channels):
            if c.plane != plane:
                continue
            dK = exact[:, order.index(c.j), c.dof]
            scale = np.maximum(np.abs(base[:, c.dof]), np.abs(base[:, c.dof] + dK))
            got = realised(dyn.a0, dyn.a1, dyn.poles, dyn.W, i)
            assert np.max(np.abs(got - dK) / scale) < 1e-9, (plane, c)
            own = realised(dyn.new_a0, dyn.new_a1, dyn.new_poles, dyn.new_W, i)
            assert np.max(np.abs(own - (base[:, c.dof] + dK)) / scale) < 1e-9, (plane, c)
        untouched = [
            (order.index(j), d) for j in order for d in (0, 1)
            if not any(c.j == j and c.plane == plane and c.dof == d for c in channels)
        ]  # fmt: skip
        for jd, d in untouched:
            assert np.all(exact[:, jd, d] == 0)  # a DOF left out changes nothing


@pytest.mark.parametrize("preset_name", ["metro_gb60", "ballasted_60e1"])
def test_the_window_drops_less_than_the_fit_tolerance(preset_name):
    """The default window (`support_fit.DEFAULT_WINDOW`, 8 m): a contact at or beyond its
    edge neither drives nor feels the changed support. What that drops, the change of the
    contact's own receptance (changed minus periodic, exact), is below the fits' accuracy
    criterion (`support_fit.DEFAULT_TOL`, 1 % of the contact's point receptance) at every
    frequency of the rolling band (20 Hz to 3 kHz) for a failed fastener on the soft-pad
    metro track (measured 0.8 % at 8 m) and the ballasted track (0.5 %); at 4 m, well
    inside, it is not (2–3 %), so the window is not wider than it needs to be."""
    from curvetrack_core.presets import preset
    from curvetrack_core.support_fit import DEFAULT_TOL, DEFAULT_WINDOW

    track = preset(preset_name, R=300.0)
    f = np.geomspace(20.0, 3000.0, 300)
    xs = [4.0, DEFAULT_WINDOW, DEFAULT_WINDOW + 2.0, -DEFAULT_WINDOW]
    Hp = receptance_matrix(track, f, positions=xs)
    Hc = receptance_matrix(track, f, positions=xs, support_changes=FAILED)
    rel = [np.max(np.abs(Hc - Hp)[:, 2 * k, 2 * k] / np.abs(Hp[:, 2 * k, 2 * k])) for k in range(4)]
    assert rel[0] > 2 * DEFAULT_TOL
    assert max(rel[1:]) < DEFAULT_TOL


@pytest.mark.slow  # a convergence study of the grid: a fit and two transfer evaluations
def test_grid_interpolation_is_within_the_fit_tolerance(gb60):
    """Between grid points the runtime interpolates the residues linearly
    (`support_fit.GRID_PER_SPACING` = 48 points per spacing): at the midpoints of the grid
    within 2 m of the support, both rail-head directions, the interpolated model is within
    the fits' criterion (1 % of √(|H_dd||H_cc|)) of the exact transfer at every fitted
    frequency (measured 0.75 %, near 3 kHz); at half the density it is not (2.8 %), so the
    default is needed."""
    from curvetrack_core.support_fit import (
        DEFAULT_TOL,
        fit_freqs,
        fit_support_transfer,
        transfer_data,
    )  # fmt: skip

    kinds = [("outofplane", 0)]
    fit = fit_support_transfer(gb60, kinds)
    f = fit_freqs(gb60)
    near = np.flatnonzero(np.abs(fit.xi) <= 2.0)
    H = fit(f)[..., near]  # (F, 1, 2, X) on the grid

    def worst(stride):
        mids = 0.5 * (fit.xi[near][:-stride] + fit.xi[near][stride:])
        exact, _, scale = transfer_data(gb60, kinds, mids, f)
        interp = 0.5 * (H[..., :-stride] + H[..., stride:])
        err = np.abs(interp - exact)[:, 0] / scale[:, 0, :, None]
        return float(err.max())

    assert worst(1) < DEFAULT_TOL
    assert worst(2) > DEFAULT_TOL


@pytest.mark.parametrize(
    "preset_name, changes",
    [
        pytest.param(
            "metro_gb60", {j: {"kv": 4 * 6e7} for j in (-1, 0, 1)},  # a stiff zone
            marks=pytest.mark.slow,  # the ballasted case below has every path in it
        ),
        ("ballasted_60e1", {0: {"kbv": 1e3}, 1: {"kh": 0.0, "ch": 0.0}}),  # hanging, lateral
    ],
)  # fmt: skip
def test_fitted_loop_gives_the_changed_receptance_matrix(preset_name, changes):
    """The whole changed-support model as the runtime closes it, in the frequency domain
    for a contact standing at x: ``H_c = H_p − h_xᵀ ΔK (I + G ΔK)⁻¹ h_x`` with h the
    moving ↔ fixed fit at ξ = x − z_d for every changed DOF, G the fixed ↔ fixed fit and
    ΔK its exact realisation. Several supports, both planes, a sleeper's poles: vertical
    and lateral point terms within 2 % of `receptance_matrix` with the same changes, and
    the vertical–lateral cross term within 2 % of √(|H_vv||H_ll|) (twice the fits' 1 %:
    three fitted factors), 30 Hz to 2 kHz, at 0.15 m and 1.35 m."""
    from curvetrack_core.presets import preset
    from curvetrack_core.support_fit import support_model

    track = preset(preset_name, R=300.0)
    sm = support_model(track, check_support_changes(track, changes))
    f = np.geomspace(30.0, 2000.0, 60)
    s = 2j * np.pi * f
    d = sm.dynamics
    dK = d.a0[None, :] + d.a1[None, :] * s[:, None]
    for q, w in zip(d.poles, d.W, strict=True):
        w = np.diag(w)
        add = (
            w / (s[:, None] - q)
            if q.imag == 0
            else (w / 2 / (s[:, None] - q) + np.conj(w) / 2 / (s[:, None] - np.conj(q)))
        )
        dK = dK + add
    G = sm.receptance.frequency_response(f)
    T = sm.transfer(f)  # (F, kinds, 2, X)
    n = len(sm.channels)
    for x in (0.15, 1.35):
        Hp = receptance_matrix(track, f, positions=[x])
        Hc = receptance_matrix(track, f, positions=[x], support_changes=changes)
        h = np.empty((f.size, n, 2), dtype=complex)
        for i, c in enumerate(sm.channels):
            k = np.argmin(np.abs(sm.transfer.xi - (x - c.j * track.L)))
            h[:, i] = T[:, c.kind, :, k]
        loop = np.linalg.solve(np.eye(n) + G * dK[:, None, :], dK[:, :, None] * h)
        model = Hp - np.swapaxes(h, 1, 2) @ loop
        scale = np.sqrt(np.abs(Hc[:, 0, 0]) * np.abs(Hc[:, 1, 1]))
        for a, b in ((0, 0), (1, 1), (0, 1)):
            ref = np.abs(Hc[:, a, b]) if a == b else scale
            assert np.max(np.abs(model[:, a, b] - Hc[:, a, b]) / ref) < 0.02, (x, a, b)
        assert np.max(np.abs(Hc - Hp)[:, 0, 0] / np.abs(Hp[:, 0, 0])) > 0.02  # it matters


def test_failed_fastener_scenario_rolls_over_its_change():
    """The built-in ``failed_fastener`` scenario: rolling contacts on one rail over the
    fastener 8 supports ahead of wheel 1's start (z = 7.2 m on the 0.6 m spacing, wheel 1
    starting at L/2 + wheelbase = 2.8 m), kv = cv = 0; the same change on two rails is
    refused naming the limit, and rolling contacts with changes are accepted."""
    from vehicle_demo.scenario import builtin, first_support_behind, from_mapping, load

    sc = load(builtin("failed_fastener"))
    assert sc.contact == "rolling" and sc.rails == 1
    assert sc.support_changes == {"12": {"cv": 0.0, "kv": 0.0}}
    assert first_support_behind(sc.track, sc.vehicle) + 8 == 12
    assert 12 * sc.track.L - sc.contacts[0] == pytest.approx(4.4)
    with pytest.raises(ValueError, match="support_change needs rails = 1"):
        from_mapping(dict(sc.source, rails=2))


@pytest.mark.slow  # a two-contact rolling build (about 50 s) and a sanitizer build
def test_native_supports_under_address_and_undefined_sanitizers(gb60, tmp_path):
    """The native runtime over a failed fastener between the default two contacts, host
    and runtime built with -fsanitize=address,undefined (`tests/native/host.c`'s exercise:
    bad inputs, state round trips, a second instance, 2000 steps): no sanitizer report,
    and the plain build's outputs are finite."""
    from native_host import SANITIZE, compile_host, run_host, sanitizer_env, unpack

    from fmu_src import native_build
    from fmu_src.build import package_track, rolling_model_text

    failed = {4: FAILED[0]}  # z = 2.4 m, 0.4 m behind wheel 1's start
    text = rolling_model_text(gb60, speed=SPEED, support_changes=failed)
    fmu = package_track(text, tmp_path / "R.fmu", "native")
    unzipped, guid = unpack(fmu, tmp_path / "unzipped")
    exe = compile_host(tmp_path, SANITIZE)
    lib = native_build.compile_runtime(tmp_path / "CurvedTrack_asan.so", extra_flags=SANITIZE)
    res = run_host(exe, lib, unzipped, guid, 2000, 500, "exercise", env=sanitizer_env())
    assert res.returncode == 0, res.stderr[-3000:]
    assert "runtime error" not in res.stderr and "AddressSanitizer" not in res.stderr
    plat, ext = native_build.platform_dir()
    (tmp_path / "plain").mkdir()
    plain = compile_host(tmp_path / "plain")
    res = run_host(plain, unzipped / "binaries" / plat / f"CurvedTrack{ext}", unzipped, guid,
                   2000, 100)  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert np.all(np.isfinite(np.loadtxt(res.stdout.splitlines())))
