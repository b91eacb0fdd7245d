"""The model-exchange realisation's state basis (`model_file.state_basis`): per pole only
the singular directions of its weight that the outputs need, within stated tolerances of
the fit, in the model file, the native runtime and the modelDescription."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from test_model_exchange import _Instance

from fmu_src.build import read_fmu_model
from fmu_src.track_runtime.model_file import (
    STATE_BASIS_STATIC_TOL,
    STATE_BASIS_TOL,
    ModelError,
    read_model,
    sealed,
    state_basis,
    transfer,
)

CH = ("vertical_1", "lateral_1", "vertical_2", "lateral_2")


def _reduced(p: np.ndarray, W: np.ndarray, Q: list[np.ndarray]) -> np.ndarray:
    """The weights of the realisation ``Re Σ W_k Q_kᴴ z_k``: W_k Q_kᴴ Q_k."""
    return np.array([W[k] @ (Q[k].conj().T @ Q[k]) for k in range(p.size)])


def _errors(p, W, Q) -> tuple[float, float]:
    """(largest |H_full − H_reduced| over a dense grid of 20,000 frequencies from 0.01 Hz
    to 2 max|p| / point scale, the same at zero frequency / largest static compliance)."""
    w = np.concatenate([[0.0], np.geomspace(2 * np.pi * 1e-2, 2 * np.abs(p).max(), 20_000)])
    H, Hr = transfer(p, W, w), transfer(p, _reduced(p, W, Q), w)
    m = W.shape[1]
    E = np.abs(H - Hr)
    return E.max() / np.abs(H[:, range(m), range(m)]).max(), E[0].max() / np.abs(H[0]).max()


def _states(p, Q) -> int:
    return sum(len(q) * (2 if pk.imag != 0 else 1) for pk, q in zip(p, Q, strict=True))


def test_default_state_basis_meets_its_tolerances_between_its_check_frequencies(native_fmu):
    """The default fit's basis as built into the FMU: on a grid 50x denser than the one
    `state_basis` checks (which passes through every pole's frequency, where each
    dropped term peaks, so the error between its points cannot rise far above it), the
    realisation is within 1.2 × ``STATE_BASIS_TOL`` of the point scale (the fit's own
    criterion is 1 %), and statically within ``STATE_BASIS_STATIC_TOL`` of the largest
    static compliance (zero frequency is a checked point: exactly the tolerance). It
    needs fewer states than one per pole and channel: the basis is worth having."""
    md = read_fmu_model(native_fmu)
    p, W, Q = md["poles"], md["weights"], md["state_basis"]
    dyn, static = _errors(p, W, Q)
    assert dyn <= 1.2 * STATE_BASIS_TOL
    assert static <= STATE_BASIS_STATIC_TOL
    full = _states(p, [np.eye(4)] * p.size)
    assert _states(p, Q) < 0.75 * full


def test_state_basis_converges_to_the_full_realisation(native_fmu):
    """Convergence of the truncation on the default fit (the model file's weights are the
    full fit's): tolerances 1e-2, 1e-3, 1e-4, 1e-5 (the static one scaled alike) and 0
    keep more states as they fall, and each realised error is within 1.2 × its tolerance
    (the dense grid's margin, as above); at 0 every direction is kept (4 per pole) and the
    realisation is the fit to rounding (1e-12: a change of basis by unitary factors)."""
    md = read_fmu_model(native_fmu)
    p, W = md["poles"], md["weights"]
    ratio = STATE_BASIS_STATIC_TOL / STATE_BASIS_TOL
    counts = []
    for tol in (1e-2, 1e-3, 1e-4, 1e-5, 0.0):
        Q = state_basis(p, W, tol=tol, static_tol=tol * ratio)
        dyn, static = _errors(p, W, Q)
        counts.append(_states(p, Q))
        if tol:
            assert dyn <= 1.2 * tol and static <= tol * ratio
        else:
            assert dyn <= 1e-12 and static <= 1e-12
            assert all(len(q) == 4 for q in Q)
    assert counts == sorted(counts) and counts[0] < counts[-1]


def test_bad_state_basis_arguments_are_refused():
    """Tolerances outside [0, 1) or not finite are refused naming the argument."""
    p = np.array([-10 + 100j])
    W = np.ones((1, 2, 2), dtype=complex)
    for kw in ({"tol": -1e-3}, {"tol": 1.0}, {"static_tol": float("nan")}):
        with pytest.raises(ValueError, match=next(iter(kw))):
            state_basis(p, W, **kw)


def _basis_edit(text: str, how: str) -> str:
    """The model file ``text`` with its state basis edited by ``how``, resealed."""
    body = text.rstrip("\n").split("\n")[:-1]
    at = body.index("state_basis")
    r0 = int(body[at + 1])
    row = at + 2  # pole 1's first row
    if how == "rank-too-high":
        body[at + 1] = "5"
    elif how == "not-orthonormal":
        nums = [float(v) * 1.001 for v in body[row].split()]
        body[row] = " ".join(repr(v) for v in nums)
    elif how == "real-pole-complex-row":
        # the first real pole with a state: an imaginary part in its first row
        k = at + 1
        for pk in read_model(text)["poles"]:
            if pk.imag == 0 and int(body[k]) > 0:
                break
            k += 1 + int(body[k])
        nums = body[k + 1].split()
        nums[1] = "1e-3"
        body[k + 1] = " ".join(nums)
    elif how == "before-weights":
        block_end = at + 1
        for _ in range(read_model(text)["poles"].size):
            block_end += 1 + int(body[block_end])
        block = body[at:block_end]
        del body[at:block_end]
        w = body.index("weights")
        body[w:w] = block
    elif how == "row-missing":
        del body[row + r0 - 1]
    return sealed(body)


BAD_BASES = ["rank-too-high", "not-orthonormal", "real-pole-complex-row", "before-weights"]


@pytest.mark.parametrize("how", BAD_BASES + ["row-missing"])
def test_bad_state_basis_in_a_model_file_is_refused_by_the_python_reader(native_fmu, how):
    """A model file whose state basis has a rank above m, a row 0.1 % off unit length
    (beyond the 1e-9 orthonormality the readers require: x = Qᴴ z is then not the state
    the derivatives advance), an imaginary part for a real pole (whose state is real),
    comes before its weights or lacks a row, resealed with a valid CRC-32, is refused
    with `ModelError`."""
    import zipfile

    text = zipfile.ZipFile(native_fmu).read("resources/curvetrack_model.txt").decode("ascii")
    with pytest.raises(ModelError):
        read_model(_basis_edit(text, how))


def test_model_exchange_starts_at_the_static_deflection(native_fmu):
    """Started in equilibrium under wheel loads (60 kN vertical, 10 kN lateral per wheel),
    model exchange's displacement is the co-simulation's (the full fit's static
    deflection) within the static tolerance's bound, ``STATE_BASIS_STATIC_TOL`` × the
    largest static compliance × Σ|F|; its derivatives are zero (the reduced states' own
    equilibrium, to rounding of terms of size |p z| ~ |F|: 1e-9 × 60 kN)."""
    forces = (6e4, 1e4, 6e4, 1e4)
    md = read_fmu_model(native_fmu)
    H0 = transfer(md["poles"], md["weights"], np.array([0.0]))[0]
    me, cs = _Instance(native_fmu, "me", forces), _Instance(native_fmu, "cs", forces)
    try:
        y_me, y_cs = np.array(me.fmu.getReal(me.disp)), np.array(cs.fmu.getReal(cs.disp))
        bound = STATE_BASIS_STATIC_TOL * np.abs(H0).max() * sum(forces)
        assert np.abs(y_me - y_cs).max() <= bound
        assert np.abs(y_me - H0.real @ np.array(forces)).max() <= bound
        dx = np.array(me.fmu.getReal(me.ders))
        assert np.abs(dx).max() <= 1e-9 * max(forces)
    finally:
        me.close()
        cs.close()


def test_declared_derivative_dependencies_are_the_jacobian_pattern(native_fmu):
    """Each state derivative's `<Derivatives>` dependencies are exactly the states and
    forces its exact Jacobian row (directional derivatives, the model being linear) has
    nonzero entries for: its own state, its partner part, and the forces its basis row
    weights. Zero is exact here: an entry not in the pattern is a product with a zero
    seed, not a rounding."""
    f = _Instance(native_fmu, "me")
    try:
        known = f.states + f.forces
        J = np.array([f.fmu.getDirectionalDerivative(f.ders, [k], [1.0]) for k in known]).T
        for i, d in enumerate(f.md.derivatives):
            declared = {dep.valueReference for dep in d.dependencies}
            nonzero = {known[j] for j in np.flatnonzero(J[i])}
            assert declared == nonzero, d.variable.name
    finally:
        f.close()


def test_a_state_of_the_other_interface_is_refused_and_changes_nothing(native_fmu):
    """fmi2SetFMUstate with a co-simulation instance's state in a model-exchange instance
    (and the other way round) is refused with fmi2Error: model exchange keeps the
    state-basis states z beside the full x, which a co-simulation step does not advance.
    The refused instance's outputs and states are bit-identical afterwards; a state of the
    same interface (another instance) is still accepted."""
    me, cs = _Instance(native_fmu, "me"), _Instance(native_fmu, "cs")
    try:
        cs.fmu.doStep(0.0, 1e-3)
        x_before = np.array(me.fmu.getReal(me.states))
        y_before = me.fmu.getReal(me.disp)
        for target, source in ((me, cs), (cs, me)):
            state = source.fmu.getFMUstate()
            with pytest.raises(FMICallException):
                target.fmu.setFMUstate(state)
            source.fmu.freeFMUstate(state)
        x_after = np.array(me.fmu.getReal(me.states))
        assert np.array_equal(x_after, x_before) and me.fmu.getReal(me.disp) == y_before
        state = me.fmu.getFMUstate()
        me.fmu.setFMUstate(state)
        me.fmu.freeFMUstate(state)
    finally:
        me.close()
        cs.close()
