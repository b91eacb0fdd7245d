"""Model exchange of the vehicle–track pair as one ODE (`vehicle_demo.exchange`,
``curvetrack demo --interface me``) against the implicit co-simulation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import csc_matrix

from vehicle_demo import cosim, exchange
from vehicle_demo.native_vehicle import build_native_vehicle_fmu
from vehicle_demo.scenario import builtin, from_mapping, load


def _joint(contact: str):
    """The dipped joint (1 mm over 0.5 m) met 0.5 m after the start, 0.1 s at 80 km/h."""
    return from_mapping(
        dict(
            load(builtin("dipped_joint")).source,
            contact=contact,
            duration=0.1,
            roughness={"type": "dipped_joint", "depth": 0.001, "length": 0.5, "position": 0.5},
        )
    )


@pytest.mark.parametrize("contact", ["fixed", "rolling"])
def test_model_exchange_matches_the_implicit_cosimulation(contact, request, tmp_path):
    """Both native FMUs in model exchange, integrated together by scipy's BDF (on the
    factored Jacobian, the track's blocks from its exact directional derivatives) at the
    default rtol 1e-4, give wheel 1's vertical force of the implicit co-simulation at
    2e-5 s within 1 % rms of its dynamic part (the issue's bound; measured 0.08 % fixed,
    0.1 % rolling: the co-simulation's own first-order-hold error of the forces). The
    solver reports its work, and ``iterations`` is zero (no contact loop)."""
    track = request.getfixturevalue("native_fmu" if contact == "fixed" else "rolling_native_fmu")
    sc = _joint(contact)
    vehicle = build_native_vehicle_fmu(sc, tmp_path / "v.fmu")
    ref = cosim.run_fmus(sc, track, vehicle)
    me = exchange.run(sc, track, vehicle)
    assert me["time_s"].shape == ref["time_s"].shape
    f_ref, f_me = ref["force"][:, 0], me["force"][:, 0]
    dyn = np.std(f_ref)
    assert dyn > 1e3  # the joint is met
    assert np.sqrt(np.mean((f_me - f_ref) ** 2)) <= 0.01 * dyn
    assert me["factorisations"] > 0 and me["rhs_evaluations"] > 0
    assert not me["iterations"].any()


def test_factored_solve_equals_the_dense_solve():
    """`CoupledJacobian`'s solve with I − cJ (modal blocks in closed form, the low-rank
    coupling by the push-through identity) equals numpy's dense solve of the assembled
    matrix within 1e-10 relative, for a random system of the track's structure (2×2 and
    1×1 blocks, 4 force channels, 14 vehicle states), at a stiff and a mild c."""
    rng = np.random.default_rng(11)
    nT, nV = 30, 14
    A = np.zeros((nT, nT))
    for i in range(0, 28, 2):
        s, w = -rng.uniform(10, 1e4), rng.uniform(10, 1e4)
        A[i : i + 2, i : i + 2] = [[s, -w], [w, s]]
    A[28, 28], A[29, 29] = -50.0, -3e3
    B = np.zeros((nT, 4))
    B[np.arange(nT), rng.integers(0, 4, nT)] = 1.0
    C = rng.standard_normal((4, nT)) * 1e-6
    fx = rng.standard_normal((nV, nV)) * 100 - 500 * np.eye(nV)
    fy, Fx, Fy = (rng.standard_normal(s) * 1e3 for s in ((nV, 4), (4, nV), (4, 4)))
    J = exchange.CoupledJacobian(csc_matrix(A), csc_matrix(B), C, fx, fy, Fx, Fy)
    dense = J.dense()
    b = rng.standard_normal(nT + nV)
    for c in (1e-2, 1e-5):
        got = (np.identity(nT + nV) - c * J).factor().solve(b)
        want = np.linalg.solve(np.eye(nT + nV) - c * dense, b)
        assert np.allclose(got, want, rtol=1e-10, atol=1e-10 * np.max(np.abs(want)))


def test_interface_me_needs_the_native_runtime_and_one_rail(tmp_path, capsys):
    """``demo --interface me`` with the pythonfmu runtime (co-simulation only) or with two
    rails is refused before anything is built: exit 2 naming the option."""
    from curvetrack.cli import main

    assert main(["demo", "--interface", "me", "--out", str(tmp_path / "a")]) == 2
    assert "--interface me needs --runtime native" in capsys.readouterr().err
    args = ["demo", "--interface", "me", "--runtime", "native", "--rails", "2"]
    assert main([*args, "--out", str(tmp_path / "b")]) == 2
    assert "one rail" in capsys.readouterr().err
    with pytest.raises(ValueError, match="rtol"):
        exchange.run(_joint("fixed"), tmp_path / "t.fmu", tmp_path / "v.fmu", rtol=1.0)


def test_the_pair_starts_in_equilibrium(native_fmu, tmp_path):
    """Before the joint (the rail smooth for 0.5 m) the coupled ODE starts at rest: the
    vehicle is set on the rail where the track's model-exchange states put it under the
    static loads. Bounds: the track's state rates (N) within 1e-12 of the largest force
    (each rate is p z + q u with |p z| ≈ |q u| ≤ |F|: rounding, 2e-15 seen), the
    vehicle's within 1e-9 of their nominals per second, the contact forces the static
    loads to 1e-9. The vehicle set on the exact static deflection instead, which the
    track's state basis reproduces within 1e-4 of the static compliance, started with
    contact forces 370 N off and track rates of 430 N."""
    sc = _joint("fixed")
    vehicle = build_native_vehicle_fmu(sc, tmp_path / "v.fmu")
    system = exchange._System(sc, native_fmu, vehicle)
    try:
        X0 = system.x0()
        rate = system.rhs(0.0, X0)
        _, F, _ = system.outputs(0.0, X0)
        W, Y = sc.vehicle.static_wheel_load, sc.lateral_load
        nT = system.nT
        assert np.abs(rate[:nT]).max() <= 1e-12 * max(W, Y)
        assert np.all(np.abs(rate[nT:]) <= 1e-9 * system.nominals()[nT:])
        assert np.allclose(F, [W, Y, W, Y], rtol=1e-9, atol=0)
    finally:
        system.close()
