"""Model exchange: the track and vehicle FMUs integrated together as one ODE.

This is what a Modelica tool does with imported model-exchange FMUs. The state is
``X = [x_T, x_V]``, the track's and the vehicle's continuous states, and

    x_T' = f_T(x_T, F),   y = C_T(t) x_T        (the track: linear, no direct feedthrough)
    x_V' = f_V(t, x_V, y),   F = F_V(t, x_V, y) (the vehicle: Hertz contact, roughness at t)

with the rail displacements ``y`` wired to the vehicle and the contact forces ``F`` to the
track. The track has no feedthrough (D = 0, checked), so there is no algebraic loop. A
stiff variable-step solver (scipy's BDF by default) integrates X with the Jacobian

    [[A_T + B_T F_y C_T, B_T F_x],
     [f_V,y C_T,         f_V,x  ]],

where A_T, B_T and C_T come from the track's exact directional derivatives (A_T and B_T once;
C_T at the Jacobian's time for rolling contacts, whose outputs are modulated), F_y is the
vehicle's ``dforce`` output and the vehicle's other blocks are central differences of its
14 states (it provides no directional derivatives; its equations are nonlinear).

`run` returns the histories of `master.run` at the scenario's step (``iterations`` is 0:
there is no contact loop).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.integrate import BDF
from scipy.linalg import lu_factor, lu_solve
from scipy.sparse import bmat, csc_matrix, identity
from scipy.sparse.linalg import splu

from curvetrack_core.channels import channel_names
from fmu_src.fmi import FmuInstance

from .master import CosimError, CosimInterrupted, Progress, deferred_interrupt, truncate
from .scenario import Scenario, max_contact_step
from .ssp import initial_values

CH = channel_names(2)


class CoupledJacobian:
    """The Jacobian of the coupled ODE in factored form (module docstring):

        J = P_J + U G V^T,   P_J = blockdiag(A_T, f_V,x),   U = blockdiag(B_T, I),
        G = [[F_y, F_x], [f_V,y, 0]],   V^T = blockdiag(C_T, I),

    A_T and B_T sparse (the track's modal structure: a 2×2 block per complex pole and
    channel, one entry per state), C_T dense (4 rows). ``c * J`` and ``I - c J`` are what
    the BDF solver forms; `factor` solves with ``I − cJ`` by the push-through identity
    ``(P − cUGV^T)^{-1} = P^{-1} + c P^{-1} U (I − c G V^T P^{-1} U)^{-1} G V^T P^{-1}``,
    P = I − c P_J (a sparse LU, block diagonal) and a dense system of 4 + n_V unknowns,
    instead of a dense LU of the whole n × n matrix."""

    __array_ufunc__ = None  # `c * J` with a numpy scalar c defers to __rmul__

    def __init__(self, A, B, C, fx, fy, Fx, Fy) -> None:
        self.A, self.B, self.C = A, B, C
        self.fx, self.fy, self.Fx, self.Fy = fx, fy, Fx, Fy
        self.nT, self.nV = A.shape[0], fx.shape[0]
        self.shape = (self.nT + self.nV,) * 2
        self.blocks = _pair_blocks(A)

    def dense(self) -> np.ndarray:
        """The Jacobian as a dense matrix (for tests and diagnosis)."""
        nT = self.nT
        J = np.empty(self.shape)
        J[:nT, :nT] = self.A.toarray() + self.B @ (self.Fy @ self.C)
        J[:nT, nT:] = self.B @ self.Fx
        J[nT:, :nT] = self.fy @ self.C
        J[nT:, nT:] = self.fx
        return J

    def __rmul__(self, c) -> _Scaled:
        return _Scaled(float(c), self)


class _Scaled:
    """``c J``, waiting to be subtracted from the identity."""

    __array_ufunc__ = None

    def __init__(self, c: float, J: CoupledJacobian) -> None:
        self.c, self.J = c, J

    def __rsub__(self, identity) -> _Shifted:
        return _Shifted(self.c, self.J)


class _Shifted:
    """``I − c J``, to be factored."""

    def __init__(self, c: float, J: CoupledJacobian) -> None:
        self.c, self.J = c, J

    def factor(self) -> _Factors:
        return _Factors(self.c, self.J)


class _Factors:
    """The factorisation of ``I − c J`` (see `CoupledJacobian`)."""

    def __init__(self, c: float, J: CoupledJacobian) -> None:
        nT, nV = J.nT, J.nV
        P = bmat(
            [
                [identity(nT, format="csc") - c * J.A, None],
                [None, csc_matrix(np.eye(nV) - c * J.fx)],
            ],
            format="csc",
        )
        self.P = _BlockInverse(P, J.blocks) if J.blocks is not None else splu(P)
        self.c, self.J = c, J
        U = np.zeros((nT + nV, 4 + nV))
        U[:nT, :4] = J.B.toarray()
        U[nT:, 4:] = np.eye(nV)
        self.PU = self.P.solve(U)
        self.G = np.block([[J.Fy, J.Fx], [J.fy, np.zeros((nV, nV))]])
        S = np.eye(4 + nV) - c * self.G @ self._Vt(self.PU)
        self.S = lu_factor(S)

    def _Vt(self, z: np.ndarray) -> np.ndarray:
        nT = self.J.nT
        return np.concatenate([self.J.C @ z[:nT], z[nT:]])

    def solve(self, b: np.ndarray) -> np.ndarray:
        z = self.P.solve(b)
        w = lu_solve(self.S, self.G @ self._Vt(z))
        return z + self.c * (self.PU @ w)


def _pair_blocks(A) -> np.ndarray | None:
    """The track's modal blocks: an (n_pairs, 2) array of state index pairs if A_T couples
    states in pairs and singletons only (a complex pole's real and imaginary parts; a
    singleton is paired with itself), else None."""
    from scipy.sparse.csgraph import connected_components

    n, labels = connected_components(A, directed=False)
    members = [[] for _ in range(n)]
    for i, lab in enumerate(labels):
        members[lab].append(i)
    if any(len(m) > 2 for m in members):
        return None
    return np.array([m if len(m) == 2 else m * 2 for m in members])


class _BlockInverse:
    """Solves with P = blockdiag(I − c A_T, I − c f_V,x) whose track part has 1×1 and 2×2
    blocks only: the track part inverted in closed form, the vehicle's block by a dense LU
    (what splu would do, without its per-solve overhead)."""

    def __init__(self, P, blocks: np.ndarray) -> None:
        P = P.tocsr()
        i, j = blocks[:, 0], blocks[:, 1]
        single = i == j
        a, b = np.asarray(P[i, i]).ravel(), np.asarray(P[i, j]).ravel()
        cc, d = np.asarray(P[j, i]).ravel(), np.asarray(P[j, j]).ravel()
        b = np.where(single, 0.0, b)
        cc = np.where(single, 0.0, cc)
        det = a * d - b * cc
        self.i, self.j, self.single = i, j, single
        self.inv = (d / det, -b / det, -cc / det, a / det)
        self.nT = int(blocks.max()) + 1
        self.V = lu_factor(P[self.nT :, self.nT :].toarray())

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        out = np.empty_like(rhs)
        i, j = self.i, self.j
        p, q, r, s = (x[:, None] if rhs.ndim == 2 else x for x in self.inv)
        bi, bj = rhs[i], rhs[j]
        xi = p * bi + q * bj
        xj = r * bi + s * bj
        out[j] = xj
        out[i] = xi  # a singleton (i == j) takes xi = b_i / a
        out[self.nT :] = lu_solve(self.V, rhs[self.nT :])
        return out


class _Identity:
    """The BDF solver's identity ``I`` (it only ever forms ``I − c J``)."""

    def __sub__(self, scaled: _Scaled) -> _Shifted:
        return _Shifted(scaled.c, scaled.J)


class StructuredBDF(BDF):
    """scipy's BDF with the Jacobian kept in the factored form of `CoupledJacobian`: its
    linear systems are solved through the sparse modal structure and the low-rank
    coupling, so a factorisation costs O(n) instead of a dense O(n³) LU. The method is
    scipy's own (same orders, error control and Newton iteration); only the linear algebra
    differs. Relies on BDF forming ``self.lu(self.I - c * J)`` and
    ``self.solve_lu(LU, b)`` (scipy >= 1.4; a test integrates against the dense form)."""

    def __init__(self, fun, t0, y0, t_bound, **options) -> None:
        super().__init__(fun, t0, y0, t_bound, **options)
        self.I = _Identity()
        self.lu = self._factor
        self.solve_lu = lambda LU, b: LU.solve(b)

    def _factor(self, A: _Shifted) -> _Factors:
        self.nlu += 1
        return A.factor()

    def _validate_jac(self, jac, sparsity):
        if not callable(jac):
            raise ValueError("StructuredBDF needs jac: a callable returning a CoupledJacobian")
        J = jac(self.t, self.y)
        self.njev += 1
        if not isinstance(J, CoupledJacobian) or J.shape != (self.n, self.n):
            raise ValueError(f"jac must return a CoupledJacobian of shape {(self.n, self.n)}")

        def wrapped(t, y):
            self.njev += 1
            return jac(t, y)

        return wrapped, J


class DenseBDF(StructuredBDF):
    """The same method with a dense LU of the assembled ``I − cJ`` (O(n³) a factorisation):
    the baseline `StructuredBDF` is measured against (benchmarks/bench_model_exchange.py)."""

    def _factor(self, A: _Shifted) -> _DenseLU:
        self.nlu += 1
        return _DenseLU(lu_factor(np.eye(A.J.shape[0]) - A.c * A.J.dense(), overwrite_a=True))


class _DenseLU:
    def __init__(self, LU) -> None:
        self.LU = LU

    def solve(self, b: np.ndarray) -> np.ndarray:
        return lu_solve(self.LU, b)


class _MEModel:
    """One model-exchange instance after initialisation, in continuous-time mode."""

    def __init__(self, fmu: Path, name: str, start: dict[str, float]) -> None:
        self.inst = FmuInstance(fmu, name, interface="me")
        self.fmu, self.vr = self.inst.slave, self.inst.vr
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.setReal([self.vr[k] for k in start], list(start.values()))
        self.fmu.exitInitializationMode()
        self.fmu.enterEventMode()
        self.fmu.newDiscreteStates()
        self.fmu.enterContinuousTimeMode()
        self.states = [d.variable.derivative.valueReference for d in self.inst.md.derivatives]
        self.ders = [d.variable.valueReference for d in self.inst.md.derivatives]
        self.n = len(self.states)
        # Buffers shared with the FMU through ctypes views made once (not at every call).
        self._x = np.zeros(self.n)
        self._dx = np.zeros(self.n)
        self._px = np.ctypeslib.as_ctypes(self._x)
        self._pdx = np.ctypeslib.as_ctypes(self._dx)

    def get_x(self) -> np.ndarray:
        self.fmu.getContinuousStates(self._px, self.n)
        return self._x.copy()

    def set_x(self, x: np.ndarray) -> None:
        self._x[:] = x
        self.fmu.setContinuousStates(self._px, self.n)

    def derivatives(self) -> np.ndarray:
        self.fmu.getDerivatives(self._pdx, self.n)
        return self._dx.copy()

    def nominals(self) -> np.ndarray:
        out = np.zeros(self.n)
        self.fmu.getNominalsOfContinuousStates(np.ctypeslib.as_ctypes(out), self.n)
        return out

    def close(self) -> None:
        self.inst.close()


class _System:
    """The coupled ODE of a track and a vehicle in model exchange (module docstring)."""

    def __init__(self, sc: Scenario, track_fmu: Path, vehicle_fmu: Path) -> None:
        starts = initial_values(sc)
        self.track = _MEModel(track_fmu, "track_me", starts["track"])
        self.disp = [self.track.vr[f"disp_{c}"] for c in CH]
        # The vehicle starts on the rail where the track's model-exchange states put it
        # under the static loads, as the initialisation of one connected system does: the
        # track's state basis reproduces the static deflection of `initial_values` only
        # within its static tolerance (1e-4 of the static compliance), and a wheel set on
        # the exact deflection would start the pair off equilibrium, ringing for the
        # whole run.
        rail = self.track.fmu.getReal(self.disp)
        start_v = {f"rail_disp_{c}": float(y) for c, y in zip(CH, rail, strict=True)}
        try:
            self.vehicle = _MEModel(vehicle_fmu, "vehicle_me", start_v)
        except BaseException:
            self.track.close()
            raise
        t, v = self.track, self.vehicle
        self.forces = [t.vr[f"force_{c}"] for c in CH]
        self.rail = [v.vr[f"rail_disp_{c}"] for c in CH]
        self.contact = [v.vr[f"force_{c}"] for c in CH]
        self.dcontact = [v.vr[f"dforce_{c}_ddisp"] for c in CH]
        self.wheel = [v.vr[f"wheel_disp_vertical_{i}"] for i in (1, 2)]
        self.nT, self.nV = t.n, v.n
        D = self._track_matrix(self.disp, self.forces, 0.0)
        if np.any(D != 0.0):
            raise ValueError(
                "the track FMU has a direct feedthrough of the forces to the displacements "
                f"(max {np.max(np.abs(D)):.3g} m/N); the model-exchange coupling needs D = 0"
            )
        # A_T and B_T do not depend on time (the modulation is in the outputs only).
        AB = self._track_matrix(t.ders, t.states + self.forces, 0.0)
        self._A_sparse = csc_matrix(AB[:, : self.nT])
        self._B_sparse = csc_matrix(AB[:, self.nT :])
        # C_T: constant for fixed contacts, modulated (at the Jacobian's time) for rolling.
        self.rolling = "travelled_m" in t.vr
        self._C = (0.0, self._track_matrix(self.disp, t.states, 0.0))

    def _track_matrix(self, unknowns: list[int], knowns: list[int], t: float) -> np.ndarray:
        """d unknowns / d knowns of the track at time t, column by column (exact)."""
        self.track.fmu.setTime(t)
        out = np.zeros((len(unknowns), len(knowns)))
        for j, k in enumerate(knowns):
            out[:, j] = self.track.fmu.getDirectionalDerivative(unknowns, [k], [1.0])
        return out

    def x0(self) -> np.ndarray:
        return np.concatenate([self.track.get_x(), self.vehicle.get_x()])

    def nominals(self) -> np.ndarray:
        return np.concatenate([self.track.nominals(), self.vehicle.nominals()])

    def _set(self, t: float, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Set time and states; wire y to the vehicle and F to the track; return (y, F)."""
        tr, ve = self.track, self.vehicle
        tr.fmu.setTime(t)
        ve.fmu.setTime(t)
        tr.set_x(X[: self.nT])
        ve.set_x(X[self.nT :])
        y = np.array(tr.fmu.getReal(self.disp))
        ve.fmu.setReal(self.rail, y.tolist())
        F = np.array(ve.fmu.getReal(self.contact))
        tr.fmu.setReal(self.forces, F.tolist())
        return y, F

    def rhs(self, t: float, X: np.ndarray) -> np.ndarray:
        self._set(t, X)
        return np.concatenate([self.track.derivatives(), self.vehicle.derivatives()])

    def outputs(self, t: float, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rail displacements, contact forces and wheel displacements at (t, X)."""
        y, F = self._set(t, X)
        return y, F, np.array(self.vehicle.fmu.getReal(self.wheel))

    def _vehicle_part(self, t: float, xV: np.ndarray, y: np.ndarray) -> np.ndarray:
        """[f_V; F_V] of the vehicle alone at states xV and rail displacements y."""
        ve = self.vehicle
        ve.fmu.setTime(t)
        ve.set_x(xV)
        ve.fmu.setReal(self.rail, y.tolist())
        return np.concatenate([ve.derivatives(), ve.fmu.getReal(self.contact)])

    def jac(self, t: float, X: np.ndarray) -> CoupledJacobian:
        nT, nV = self.nT, self.nV
        if self.rolling and self._C[0] != t:
            self._C = (t, self._track_matrix(self.disp, self.track.states, t))
        C = self._C[1]
        xV = X[nT:]
        y = C @ X[:nT]
        # The vehicle's blocks by central differences, steps scaled by the nominals.
        scale = self.vehicle.nominals()
        G = np.zeros((nV + 4, nV + 4))
        for j in range(nV + 4):
            h = 1e-6 * (scale[j] if j < nV else 1e-3)
            dx, dy = np.zeros(nV), np.zeros(4)
            (dx if j < nV else dy)[j if j < nV else j - nV] = h
            G[:, j] = (
                self._vehicle_part(t, xV + dx, y + dy) - self._vehicle_part(t, xV - dx, y - dy)
            ) / (2 * h)
        return CoupledJacobian(
            self._A_sparse, self._B_sparse, C, G[:nV, :nV], G[:nV, nV:], G[nV:, :nV], G[nV:, nV:]
        )

    def close(self) -> None:
        self.track.close()
        self.vehicle.close()


def max_step(sc: Scenario) -> float:
    """The longest step (s) the solver may take: what the scenario's step must resolve
    (`scenario.from_mapping`): the wheel on its contact spring and a tenth of the period of
    the shortest roughness wavelength. Without it a variable-step solver, seeing a smooth
    solution before a dipped joint, grows its step past the dip and never sees it."""
    limit = max_contact_step(sc.vehicle)
    profile = sc.profile()
    if profile is not None:
        limit = min(limit, profile.shortest_wavelength() / sc.speed / 10)
    return limit


def run(
    sc: Scenario,
    track_fmu: Path,
    vehicle_fmu: Path,
    *,
    rtol: float = 1e-4,
    method: str = "BDF",
    progress: bool = False,
) -> dict:
    """Integrate the track and vehicle model-exchange FMUs of scenario ``sc`` together
    (module docstring); returns the histories of `master.run` sampled at the scenario's
    step and the solver's counts (``rhs_evaluations``, ``jacobians``, ``factorisations``).

    ``method``: ``"BDF"``, scipy's BDF on the factored Jacobian (`StructuredBDF`), or
    ``"BDF-dense"``, the same with dense LUs (`DenseBDF`). ``rtol``: relative tolerance;
    the absolute one is rtol times each state's nominal. At the default 1e-4 the dipped
    joint's forces are within 0.08 % rms of the dynamic force of the implicit
    co-simulation, as at 1e-6. Steps are at most `max_step`. One rail only (two rails need
    two track FMUs in the ODE). Ctrl-C or a failure raise `CosimInterrupted` or
    `CosimError` with the histories up to the last sampled point, as `master.run`."""
    if sc.rails != 1:
        raise ValueError("model exchange runs one rail (rails = 1); use co-simulation for two")
    if not (isinstance(rtol, float) and 1e-12 <= rtol <= 1e-2):
        raise ValueError(f"rtol must be a float in [1e-12, 1e-2], got {rtol!r}")
    solvers = {"BDF": StructuredBDF, "BDF-dense": DenseBDF}
    if method not in solvers:
        raise ValueError(f"method must be one of {sorted(solvers)}, got {method!r}")
    n = int(round(sc.duration / sc.step)) + 1
    times = np.arange(n) * sc.step
    out = {
        "time_s": times,
        "force": np.zeros((n, 4)),
        "rail_disp": np.zeros((n, 4)),
        "wheel_disp": np.zeros((n, 2)),
        "iterations": np.zeros(n, dtype=int),
    }
    system = _System(sc, Path(track_fmu), Path(vehicle_fmu))
    bar = Progress(n, progress)
    k = 0  # the next output point

    def sample(t: float, X: np.ndarray) -> None:
        nonlocal k
        y, F, w = system.outputs(t, X)
        out["rail_disp"][k], out["force"][k], out["wheel_disp"][k] = y, F, w
        k += 1

    try:
        solver = solvers[method](
            system.rhs,
            0.0,
            system.x0(),
            times[-1],
            jac=system.jac,
            max_step=max_step(sc),
            rtol=rtol,
            atol=rtol * system.nominals(),
        )
        sample(0.0, solver.y)
        with deferred_interrupt() as interrupt:
            while k < n:
                if interrupt["set"]:
                    raise KeyboardInterrupt
                message = solver.step()
                if solver.status == "failed":
                    raise CosimError(f"the {method} integration failed: {message}")
                dense = solver.dense_output()
                while k < n and times[k] <= solver.t:
                    sample(times[k], dense(times[k]))
                bar.update(k)
    except KeyboardInterrupt:
        raise CosimInterrupted(
            f"interrupted at t = {times[max(k - 1, 0)]:.6g} s of {sc.duration:g} s",
            truncate(out, k),
        ) from None
    except CosimError as exc:
        exc.partial = truncate(out, k)
        raise
    except Exception as exc:  # an FMU returned an error status
        msgs = [m for m in (system.track.inst.last_message(), system.vehicle.inst.last_message())]
        raise CosimError(
            f"{exc} at t = {times[max(k - 1, 0)]:.6g} s: {'; '.join(msgs)}", truncate(out, k)
        ) from exc
    finally:
        bar.close()
        system.close()
    out["rhs_evaluations"] = int(solver.nfev)
    out["jacobians"] = int(solver.njev)
    out["factorisations"] = int(solver.nlu)
    return out
