"""Model exchange of the native CurvedTrack: exact directional derivatives, state nominals,
and refusals that change nothing."""

from __future__ import annotations

import shutil
import tempfile

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model, FMU2Slave

from fmu_src.build import read_fmu_model

KINDS = {"stationary": "native_fmu", "rolling": "rolling_native_fmu"}
CH = ("vertical_1", "lateral_1", "vertical_2", "lateral_2")


class _Instance:
    """A native CurvedTrack instance (model exchange or co-simulation) after
    initialisation under the static forces, in continuous-time (ME) or step (CS) mode."""

    def __init__(self, fmu, interface: str, forces=(6e4, 1e4, 6e4, 1e4)):
        self.md = read_model_description(fmu)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.unzip = extract(fmu, tempfile.mkdtemp(prefix="curvetrack_me_"))
        cls = FMU2Model if interface == "me" else FMU2Slave
        self.fmu = cls(
            guid=self.md.guid,
            unzipDirectory=self.unzip,
            modelIdentifier="CurvedTrack",
            instanceName=interface,
        )
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.forces = [self.vr[f"force_{c}"] for c in CH]
        self.fmu.setReal(self.forces, list(forces))
        self.fmu.exitInitializationMode()
        self.states = [d.variable.derivative.valueReference for d in self.md.derivatives]
        self.ders = [d.variable.valueReference for d in self.md.derivatives]
        self.disp = [self.vr[f"disp_{c}"] for c in CH]
        self.vel = [self.vr[f"vel_{c}"] for c in CH]
        if interface == "me":
            self.fmu.enterContinuousTimeMode()

    def set_states(self, x: np.ndarray) -> None:
        x = np.ascontiguousarray(x, dtype=float)
        self.fmu.setContinuousStates(np.ctypeslib.as_ctypes(x), x.size)

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.unzip, ignore_errors=True)


def _realisation(model: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C) of the stationary model file as the README states the realisation: per
    pole k and row q_j of its state basis Q_k (the identity's rows when the file has none)
    the state z = z_re + i z_im (z_re only for a real pole) with dz/dt = p z + q_j u, and
    displacement = Re Σ W_k Q_kᴴ z_k. Built from the model file alone, independently of
    the C code."""
    p = np.asarray(model["poles"])
    W = np.asarray(model["weights"])
    m = W.shape[1]
    Q = model.get("state_basis") or [np.eye(m)] * p.size
    B_rows, C_cols = [], []
    blocks = []
    for k in range(p.size):
        WQ = W[k] @ Q[k].conj().T
        for j in range(len(Q[k])):
            i0 = len(B_rows)
            B_rows.append(Q[k][j].real)
            C_cols.append(WQ[:, j].real)
            if p[k].imag != 0:
                B_rows.append(Q[k][j].imag)
                C_cols.append(-WQ[:, j].imag)
                blocks.append((i0, np.array([[p[k].real, -p[k].imag], [p[k].imag, p[k].real]])))
            else:
                blocks.append((i0, np.array([[p[k].real]])))
    n = len(B_rows)
    A = np.zeros((n, n))
    for i0, blk in blocks:
        A[i0 : i0 + len(blk), i0 : i0 + len(blk)] = blk
    return A, np.array(B_rows), np.array(C_cols).T


def test_directional_derivatives_are_the_realisation(native_fmu):
    """Model exchange, stationary: fmi2GetDirectionalDerivative gives exactly the
    realisation's matrices (built from the model file in Python, not from the C code):
    d der / d x = A, d der / d force = B, d disp / d x = C, d disp / d force = D = 0, for
    20 random seeds over all states and forces, within 1e-13 of each product's scale
    (rounding of a few hundred terms). The call changes nothing: the outputs and
    derivatives after it are bit-identical to those before."""
    A, B, C = _realisation(read_fmu_model(native_fmu))
    f = _Instance(native_fmu, "me")
    try:
        assert len(f.states) == A.shape[0]
        rng = np.random.default_rng(3)
        x = rng.standard_normal(len(f.states)) * 10
        f.set_states(x)
        before = f.fmu.getReal(f.disp + f.vel + f.ders)
        for _ in range(20):
            dx = rng.standard_normal(len(f.states))
            du = rng.standard_normal(4) * 1e3
            got = np.array(
                f.fmu.getDirectionalDerivative(
                    f.ders + f.disp, f.states + f.forces, list(dx) + list(du)
                )
            )
            want = np.concatenate([A @ dx + B @ du, C @ dx])
            scale = np.concatenate(
                [np.abs(A) @ np.abs(dx) + np.abs(B) @ np.abs(du), np.abs(C) @ np.abs(dx)]
            )
            assert np.all(np.abs(got - want) <= 1e-13 * scale + 1e-300)
        assert f.fmu.getReal(f.disp + f.vel + f.ders) == before
    finally:
        f.close()


@pytest.mark.parametrize("kind", list(KINDS))
def test_directional_derivatives_are_linear_increments(kind, request):
    """Stationary and rolling (whose outputs are modulated at the integrator's time and
    carry the quasi-static corrections, constant terms a difference quotient would keep):
    the directional derivative of the outputs and derivatives equals the increment of the
    model's own outputs between states x and x + d and forces u and u + e, within 1e-9 of
    the increment's size (the increment is a difference of large numbers: ~1e-12 relative
    rounding of outputs of 1e3 times its size)."""
    fmu = request.getfixturevalue(KINDS[kind])
    f = _Instance(fmu, "me")
    try:
        f.fmu.setTime(0.0123)
        rng = np.random.default_rng(5)
        x0 = np.array(f.fmu.getReal(f.states))
        u0 = np.array(f.fmu.getReal(f.forces))
        d = rng.standard_normal(len(x0)) * (1e-3 * np.abs(x0) + 1e-3)
        e = rng.standard_normal(4) * 10.0
        unknowns = f.disp + f.vel + f.ders
        y0 = np.array(f.fmu.getReal(unknowns))
        f.set_states(x0 + d)
        f.fmu.setReal(f.forces, list(u0 + e))
        y1 = np.array(f.fmu.getReal(unknowns))
        f.set_states(x0)
        f.fmu.setReal(f.forces, list(u0))
        got = np.array(
            f.fmu.getDirectionalDerivative(unknowns, f.states + f.forces, list(d) + list(e))
        )
        inc = y1 - y0
        scale = np.maximum(np.abs(inc), 1e-3 * np.max(np.abs(inc)))
        assert np.all(np.abs(got - inc) <= 1e-9 * scale + 1e-12 * np.abs(y0))
    finally:
        f.close()


def test_cosimulation_directional_derivative_is_the_compliance(native_fmu):
    """Co-simulation: d disp / d force is the one-step compliance the FMU outputs (the
    feedthrough of the forces just set), bit for bit; d vel / d force is the increment of
    the velocity outputs for a force increment within 1e-9."""
    f = _Instance(native_fmu, "cs")
    try:
        f.fmu.doStep(0.0, 2e-5)
        comp = [f.vr[f"compliance_{a}__{b}"] for a in CH for b in CH]
        C = np.array(f.fmu.getReal(comp)).reshape(4, 4)
        for j in range(4):
            got = f.fmu.getDirectionalDerivative(f.disp, [f.forces[j]], [1.0])
            assert got == C[:, j].tolist()
        u0 = np.array(f.fmu.getReal(f.forces))
        v0 = np.array(f.fmu.getReal(f.vel))
        e = np.array([100.0, -50.0, 20.0, 10.0])
        f.fmu.setReal(f.forces, list(u0 + e))
        inc = np.array(f.fmu.getReal(f.vel)) - v0
        f.fmu.setReal(f.forces, list(u0))
        got = np.array(f.fmu.getDirectionalDerivative(f.vel, f.forces, list(e)))
        assert np.all(np.abs(got - inc) <= 1e-9 * np.max(np.abs(inc)))
    finally:
        f.close()


@pytest.mark.parametrize(
    "case",
    ["unknown known", "parameter unknown", "state known in co-simulation", "NaN seed"],
)
def test_bad_directional_derivative_calls_are_refused(native_fmu, case):
    """A known that is neither a force nor (model exchange) a state, an unknown that is
    neither an output nor a derivative, a state as a known in co-simulation or a NaN seed:
    fmi2Error with a message naming it, and the instance unchanged."""
    f = _Instance(native_fmu, "cs" if "co-simulation" in case else "me")
    try:
        unknowns, knowns, seeds = f.disp, [f.forces[0]], [1.0]
        if case == "unknown known":
            knowns = [f.vr["radius_m"]]
        elif case == "parameter unknown":
            unknowns = [f.vr["radius_m"]]
        elif case == "state known in co-simulation":
            knowns = [f.states[0]]
        else:
            seeds = [float("nan")]
        before = f.fmu.getReal(f.disp + f.vel)
        with pytest.raises(FMICallException):
            f.fmu.getDirectionalDerivative(unknowns, knowns, seeds)
        assert f.fmu.getReal(f.disp + f.vel) == before
    finally:
        f.close()


def test_state_nominals_are_force_integrals(native_fmu):
    """fmi2GetNominalsOfContinuousStates: 1e4 N / |p| for the states of pole p (a 10 kN
    force held), which is what a variable-step solver scales its absolute tolerance by
    (the states span 0.1 to 1e3 N s); they were all 1."""
    model = read_fmu_model(native_fmu)
    p = np.asarray(model["poles"])
    ranks = [len(q) for q in model.get("state_basis") or [np.eye(4)] * p.size]
    want = []
    for pk, r in zip(p, ranks, strict=True):
        want += [1e4 / abs(pk)] * (r * (2 if pk.imag != 0 else 1))
    f = _Instance(native_fmu, "me")
    try:
        got = np.zeros(len(want))
        f.fmu.getNominalsOfContinuousStates(np.ctypeslib.as_ctypes(got), got.size)
        assert np.allclose(got, want, rtol=1e-15, atol=0)
    finally:
        f.close()
