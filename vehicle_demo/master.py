"""Co-simulation master: the implicit contact loop between a vehicle and a track.

Algorithm (fixed communication step h)
--------------------------------------
Initialisation (static equilibrium, no start-up transient): the track FMU starts in
equilibrium under the static wheel loads and the quasi-static lateral loads
(``start_in_equilibrium``); its rail displacements are given to the vehicle FMU, which
places its wheels and car body in static equilibrium on them (Hertz compression under the
wheel load, suspension springs under the car-body share).

At every communication point t_k the algebraic loop force ↔ rail displacement is solved
implicitly. The track is linear at a point: ``y = b + C u`` with C its one-step compliance
output, so one read of its outputs gives ``b``. The vehicle gives the contact forces
``F(y)`` and their derivatives; Newton's method on ``u = F(b + C u)`` with the Jacobian
``I − diag(∂F/∂y) C``, started from the linear extrapolation of the last two points'
forces, stops when the Newton correction is below the tolerance (default 1e-3 N, about
2e-8 of the wheel load; the remaining error is of the order of its square). Both FMUs are
given the converged values, then take the step.

`run` works on two *participants* (`participants.TrackParticipant` and
`participants.VehicleParticipant`), so the identical algorithm runs on the FMUs or in one
process without FMUs (the monolithic reference).
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
import time
from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dgesv

from .participants import TrackGroup, TrackParticipant, VehicleParticipant
from .scenario import Scenario


class CosimError(RuntimeError):
    """A participant failed during the run; ``partial`` holds the results so far."""

    def __init__(self, message: str, partial: dict | None = None):
        super().__init__(message)
        self.partial = partial

    @property
    def has_results(self) -> bool:
        """Whether at least one communication point was computed."""
        return self.partial is not None and len(self.partial["time_s"]) > 0


class CosimInterrupted(CosimError):
    """The run was interrupted (Ctrl-C); ``partial`` holds the results so far."""


@dataclass
class Progress:
    total: int
    enabled: bool
    t0: float = 0.0
    last: float = 0.0

    def __post_init__(self):
        self.t0 = self.last = time.perf_counter()

    def update(self, k: int):
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self.last < 0.5 or now - self.t0 < 2.0:
            return
        self.last = now
        frac = k / self.total
        eta = (now - self.t0) / max(frac, 1e-9) * (1 - frac)
        bar = "#" * int(30 * frac)
        sys.stderr.write(f"\r  [{bar:<30}] {100 * frac:5.1f} %  eta {eta:5.1f} s")
        sys.stderr.flush()

    def close(self):
        if self.enabled and time.perf_counter() - self.t0 >= 2.0:
            sys.stderr.write("\n")


@contextlib.contextmanager
def deferred_interrupt():
    """Turn Ctrl-C (SIGINT) into a flag the loop checks between steps.

    A KeyboardInterrupt raised while Python code runs inside a pythonfmu FMU would pass
    through pythonfmu's C++ layer, which crashes the process; deferring it to the master's
    own code keeps the run, and its partial results, intact. Only the main thread can own
    the handler; elsewhere SIGINT keeps its default behaviour.
    """
    flag = {"set": False}
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def handler(signum, frame):
        flag["set"] = True

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)


def run(
    sc: Scenario,
    track: TrackParticipant | list[TrackParticipant],
    vehicle: VehicleParticipant,
    *,
    progress: bool = False,
) -> dict:
    """Run the co-simulation of ``sc`` on the participants; returns the histories.

    ``track`` is one track participant or, with two rails, a list ``[outer, inner]``.
    Keys: ``time_s`` (N,), ``force`` (N, m) contact forces on the rail (N) in the vehicle's
    channel order (4 per rail, outer rail first), ``rail_disp`` (N, m) and ``wheel_disp``
    (N, m/2) (m), ``iterations`` (N,). On a participant failure a `CosimError` carries the
    histories up to the failing step.
    """
    h = sc.step
    n = int(round(sc.duration / h)) + 1
    u = np.array(sc.initial_forces())
    m = u.size
    if isinstance(track, (list, tuple)):
        track = TrackGroup(list(track))
    out = {
        "time_s": np.arange(n) * h,
        "force": np.zeros((n, m)),
        "rail_disp": np.zeros((n, m)),
        "wheel_disp": np.zeros((n, m // 2)),
        "iterations": np.zeros(n, dtype=int),
    }
    track.init(u)
    y = track.displacement(u)
    vehicle.init(y)
    bar = Progress(n, progress)
    state = {"k": 0}  # the point being computed, for the partial results
    try:
        with deferred_interrupt() as interrupt:
            _loop(sc, track, vehicle, out, u, bar, interrupt, state)
    except KeyboardInterrupt:
        raise CosimInterrupted(
            f"interrupted at t = {state['k'] * h:.6g} s of {sc.duration:g} s",
            truncate(out, state["k"]),
        ) from None
    except CosimError as exc:
        exc.partial = truncate(out, state["k"])
        raise
    except Exception as exc:  # an FMU returned an error status, or a local step failed
        k = state["k"]
        msgs = [m for m in (track.last_message(), vehicle.last_message()) if m]
        raise CosimError(
            f"{exc} at t = {k * h:.6g} s: {'; '.join(msgs) or 'no FMU message'}", truncate(out, k)
        ) from exc
    finally:
        bar.close()
    return out


def _loop(sc, track, vehicle, out: dict, u: np.ndarray, bar, interrupt, state) -> None:
    """The time loop of `run`, filling ``out``; an interrupt request ends it between two
    points with KeyboardInterrupt.

    Written for the per-step cost of a master that drives native FMUs (a few µs of work per
    FMU and step): the participants' methods and the output rows are bound once, the
    Newton Jacobian is inverted by LAPACK's ``dgesv`` called directly (what numpy's ``inv``
    does, at a third of its cost for a 4 × 4 matrix), the matrix-vector products are
    ``ndarray.dot`` (the same BLAS ``dgemv`` as ``@``, bit for bit, at half of ``@``'s
    dispatch cost for 4 × 4), and the track's displacements and compliance come in one
    call (`participants.TrackParticipant.point`).
    """
    h, n, m = sc.step, out["time_s"].size, u.size
    tol, max_iterations = sc.tolerance, sc.max_iterations
    eye = np.eye(m)
    point, evaluate = track.point, vehicle.evaluate
    set_rail, set_forces = vehicle.set_rail, track.set_forces
    step_vehicle, step_track, update = vehicle.step, track.step, bar.update
    forces, rail, wheels, iterations = (
        out["force"],
        out["rail_disp"],
        out["wheel_disp"],
        out["iterations"],
    )
    u_prev = u.copy()
    for k in range(n):
        state["k"] = k
        if interrupt["set"]:
            raise KeyboardInterrupt
        t = k * h
        y, C = point()  # for the forces of the last point
        b = y - C.dot(u)
        # Predictor: linear extrapolation of the forces of the last two points.
        guess = 2 * u - u_prev if k > 1 else u.copy()
        u_prev = u
        u = guess
        Jinv = None
        for it in range(1, max_iterations + 1):
            F, dF, wheel = evaluate(b + C.dot(u))
            if Jinv is None or it > 2:
                # Newton with the Jacobian I − diag(∂F/∂y) C (fresh each step; refreshed
                # again if the iteration is slow).
                _, _, Jinv, info = dgesv(eye - dF[:, None] * C, eye)
                if info != 0:
                    raise CosimError(f"singular contact Jacobian at t = {t:.6g} s")
                # LAPACK returns it column-major; numpy's product with a row-major copy
                # rounds as with numpy's own inverse, so the forces stay bit for bit.
                Jinv = np.ascontiguousarray(Jinv)
            du = Jinv.dot(F - u)
            u = u + du
            if max(map(abs, du.tolist())) <= tol:
                break
        else:
            raise CosimError(
                f"contact loop did not converge at t = {t:.6g} s "
                f"(last correction {np.max(np.abs(du)):.3g} N)"
            )
        y = b + C.dot(u)
        set_rail(y)  # the vehicle steps from the converged rail state
        set_forces(u)  # the track is linear at the point: y = b + C u
        forces[k] = u
        rail[k] = y
        wheels[k] = wheel
        iterations[k] = it
        if k < n - 1:
            step_vehicle(t, h)
            step_track(t, h)
        update(k)


def truncate(out: dict, k: int) -> dict:
    return {key: val[:k] for key, val in out.items()}
