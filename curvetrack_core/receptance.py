"""Receptance and mobility of the curved track at rail-head points (stationary loads).

Units: receptance in m/N, mobility in m/(N·s); frequencies in Hz; positions in metres along
the rail from a fastener (fastener at 0, mid-span at L/2). Time convention ``e^{+iωt}``, so a
point receptance has ``Im H < 0``. Vertical is positive downward and lateral positive outward
(away from the centre of curvature).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .arguments import count, real
from .beam import PLANE_DOFS, PLANES, plane_operator
from .csvfile import track_lines, write_csv
from .params import Track
from .periodic import DEFAULT_RTOL, check_method, floquet_setup, transfer
from .railhead import DIRECTIONS, check_direction, railhead_vectors
from .supports import (
    SupportChanges,
    check_support_changes,
    stiffness_changes,
    support_correction,
)

#: Frequency range of the solver (Hz). Below F_MIN_HZ the free-wave expansion degenerates
#: towards its singularity at 0 Hz (use `static_receptance_matrix`; at F_MIN_HZ the
#: receptance is within 0.01 % of it); above F_MAX_HZ its eigenproblem loses precision (and
#: a beam model of a rail is not meaningful there anyway).
F_MIN_HZ = 1e-3
F_MAX_HZ = 1e6
#: Positions along the track (m from the fastener at z = 0) are taken within ±this: far
#: beyond any transfer of interest (the response 1 km away is below 1e-120 of the point
#: receptance at 2 kHz), and the cell counts of positions near 1e20 m overflow.
MAX_POSITION_M = 1e6


def as_float_array(value: object, name: str, what: str) -> np.ndarray:
    """``value`` as a float array; ValueError naming ``name`` (``what`` it must be). Complex
    and boolean values are refused (numpy would drop the imaginary part with a warning, or
    take True as 1)."""
    try:
        raw = np.asarray(value)
        if raw.dtype.kind in "cbOUS" and raw.dtype.kind != "O":
            raise TypeError
        if raw.dtype.kind == "O" and any(
            isinstance(v, (complex, bool, np.bool_)) for v in np.ravel(raw)
        ):
            raise TypeError
        return np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {what} (real numbers), got {value!r}") from None


def check_freqs(freqs: object, *, name: str = "freqs") -> np.ndarray:
    """Return ``freqs`` as a 1-D float array, or raise ValueError naming the problem.

    Frequencies must be finite and in [F_MIN_HZ, F_MAX_HZ] = [1e-3, 1e6] Hz.
    """
    f = as_float_array(freqs, name, "a frequency or 1-D array of frequencies in Hz")
    allowed = f"allowed: {F_MIN_HZ:g} to {F_MAX_HZ:g} Hz"
    if f.ndim != 1 or f.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D array of frequencies in Hz")
    if not np.all(np.isfinite(f)):
        raise ValueError(f"{name} contains NaN or infinite values; {allowed}")
    if f.min() < F_MIN_HZ or f.max() > F_MAX_HZ:
        raise ValueError(
            f"{name} spans {f.min():g} to {f.max():g} Hz; {allowed} (the static limit is "
            "static_receptance_matrix)"
        )
    return f


def check_positions(z: object, *, name: str) -> np.ndarray:
    """Return positions as a 1-D float array (m); NaN or infinite values raise ValueError."""
    arr = as_float_array(z, name, "a position or 1-D array of positions in m")
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a position or a non-empty 1-D array of positions (m)")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite (m)")
    if np.any(np.abs(arr) > MAX_POSITION_M):
        raise ValueError(
            f"{name} must be within ±{MAX_POSITION_M:g} m of the fastener at z = 0, "
            f"got {arr[np.argmax(np.abs(arr))]:g} m"
        )
    return arr


def check_position(z: object, *, name: str) -> float:
    """One position (m): a number or a one-element array; anything else raises ValueError
    (a list of load positions is not silently reduced to its first element)."""
    arr = check_positions(z, name=name)
    if arr.size != 1:
        raise ValueError(f"{name} must be a single position (m), got {arr.size} values")
    return float(arr[0])


def finite_result(values: np.ndarray, track: Track, what: str) -> np.ndarray:
    """``values`` if all finite; otherwise ValueError: the track is outside the range where
    the periodic solver is well conditioned (NaN is never returned)."""
    if not np.all(np.isfinite(values)):
        raise ValueError(
            f"{what} is not finite for this track: its parameters (E = {track.E:g} Pa, "
            f"L = {track.L:g} m, kv = {track.kv:g} N/m, R = {track.R:g} m, ...) are outside "
            "the range where the periodic solver is well conditioned"
        )
    return values


#: The most lattice harmonics a truncated sum may use (the paper's method): each costs a
#: beam solve per frequency, and 10**7 asked for 43 GiB.
MAX_HARMONICS = 5000


def _check_controls(n_harmonics: int | None, rtol: float, method: str | None = None) -> None:
    if n_harmonics is not None:
        count(n_harmonics, "n_harmonics (None: the exact lattice sum)", 1, MAX_HARMONICS)
    real(rtol, "rtol", 1e-12, 0.1)
    check_method(method, n_harmonics)


def _load_case(freqs, z, load_z, load, n_harmonics, rtol, method):
    """Validated frequencies (Hz), response positions and load position (m), load
    direction; every argument is checked before any work."""
    f = check_freqs(freqs)
    zz = check_positions(z, name="z")
    lz = check_position(load_z, name="load_z")
    check_direction(load, "load")
    _check_controls(n_harmonics, rtol, method)
    return f, zz, lz, load


def _plane_transfer(
    track: Track,
    plane: str,
    omega: np.ndarray,
    loads: np.ndarray,
    z: np.ndarray,
    left: np.ndarray | None,
    right: np.ndarray | None,
    changes: SupportChanges | None,
    **solver: object,
) -> np.ndarray:
    """``leftᵀ U(z, x_s) right`` of one plane for loads at ``loads`` (S,), shape
    (F, Z, S, r, c), on the periodic track or with ``changes`` (`supports`). ``solver``:
    the `periodic.transfer` controls (method, n_harmonics, rtol)."""
    op = plane_operator(track, plane)
    eye = np.eye(3)
    left = eye if left is None else np.asarray(left, dtype=complex).reshape(3, -1)
    right = eye if right is None else np.asarray(right, dtype=complex).reshape(3, -1)
    setup = None
    if not op.continuous and check_method(solver.get("method"), solver.get("n_harmonics")) == (
        "floquet"
    ):
        setup = floquet_setup(op, omega)  # shared by every load position below

    def periodic(x: float, zs: np.ndarray, lt: np.ndarray, rt: np.ndarray) -> np.ndarray:
        return transfer(op, omega, x, zs, left=lt, right=rt, setup=setup, **solver).U

    U = np.stack([periodic(float(x), z, left, right) for x in loads], axis=2)
    dK = None if changes is None else stiffness_changes(op, track, changes, omega)
    if dK is None or not np.any(dK):
        return U  # the periodic track, or changes that leave this plane's supports alone
    return U - support_correction(periodic, op.L, changes.indices, dK, loads, z, left, right)


def plane_transfers(
    track: Track,
    freqs: np.ndarray,
    *,
    load_z: float,
    z: np.ndarray,
    planes: tuple[str, ...] = PLANES,
    left: np.ndarray | None = None,
    right: np.ndarray | None = None,
    n_harmonics: int | None = None,
    method: str | None = None,
    rtol: float = DEFAULT_RTOL,
    changes: SupportChanges | None = None,
) -> dict[str, np.ndarray]:
    """Transfer matrices per plane, ``leftᵀ U right`` of shape (F, Z, r, c), for a load at
    ``load_z`` (full 3×3 centroid matrices when ``left``/``right`` are omitted), with the
    validated support ``changes`` (`supports.check_support_changes`) if any."""
    omega = 2.0 * np.pi * freqs
    return {
        plane: _plane_transfer(
            track,
            plane,
            omega,
            np.array([load_z]),
            z,
            left,
            right,
            changes,
            n_harmonics=n_harmonics,
            method=method,
            rtol=rtol,
        )[:, :, 0]  # fmt: skip
        for plane in planes
    }


def receptance(
    track: Track,
    freqs: object,
    *,
    load: str,
    load_z: float,
    z: object,
    response: str,
    n_harmonics: int | None = None,
    method: str | None = None,
    rtol: float = DEFAULT_RTOL,
    support_changes: Mapping | None = None,
) -> np.ndarray:
    """Rail-head receptance of the infinite curved track, m/N.

    Parameters
    ----------
    track : track parameters.
    freqs : frequencies (Hz), finite and > 0.
    load : ``"vertical"`` (unit downward force at A) or ``"lateral"`` (unit outward force
        at B).
    load_z : load position (m from a fastener); any real value.
    z : response position(s) (m from a fastener); any real values, other cells included.
    response : ``"vertical"`` (displacement at A) or ``"lateral"`` (displacement at B).
    n_harmonics : None (default) sums all Floquet harmonics exactly; an integer N truncates
        to 2N+1 harmonics as in the paper (for comparison; converges as about 1/N; implies
        the κ quadrature).
    method : None or ``"floquet"`` (default): exact, from the residues at the Floquet
        multipliers, no κ quadrature. ``"quadrature"``: the κ integral to ``rtol``, the
        independent check (`periodic.transfer`).
    rtol : tolerance of the κ quadrature when it is used (default 1e-5, giving well under
        0.1 % in |H|).
    support_changes : ``{j: {field: value, ...}}``: the support at ``z = j·L`` gets these
        fastener (and, on a second layer, sleeper and ballast) fields instead of the
        track's, e.g. ``{0: {"kv": 0.0, "cv": 0.0}}`` for a failed vertical fastener at
        z = 0; up to `supports.MAX_SUPPORT_CHANGES` supports, solved exactly
        (`supports`). None (default): the periodic track.

    Returns
    -------
    complex ndarray of shape (len(freqs), len(z)); ``e^{+iωt}`` convention.
    """
    f, zz, lz, load = _load_case(freqs, z, load_z, load, n_harmonics, rtol, method)
    check_direction(response, "response")
    changes = check_support_changes(track, support_changes)
    fl = railhead_vectors(track, load)
    fr = railhead_vectors(track, response)
    planes = tuple(p for p in PLANES if np.any(fl[p]) and np.any(fr[p]))
    H = np.zeros((f.size, zz.size), dtype=complex)
    for p in planes:
        with np.errstate(all="ignore"):  # overflow shows as a non-finite result, refused below
            U = plane_transfers(
                track,
                f,
                load_z=lz,
                z=zz,
                planes=(p,),
                left=fr[p],
                right=fl[p],
                n_harmonics=n_harmonics,
                method=method,
                rtol=rtol,
                changes=changes,
            )[p]
        H += U[..., 0, 0]
    return finite_result(H, track, "the receptance")


def write_receptance_csv(
    path: str | Path,
    track: Track,
    freqs: np.ndarray,
    H: np.ndarray,
    *,
    load: str,
    load_z: float,
    response: str,
    z: float,
    support_changes: Mapping | None = None,
) -> Path:
    """Write one receptance spectrum ``H`` (m/N) at ``freqs`` (Hz) as CSV: frequency,
    real and imaginary part and modulus, with the load case, the track and its support
    changes (when there are any) in ``#`` lines."""
    changes = check_support_changes(track, support_changes)
    comments = [
        f"curvetrack receptance: {response} response at z = {z:g} m to a unit {load} force "
        f"at z = {load_z:g} m",
        "curvetrack units: m/N; time convention exp(+i omega t); vertical positive downward, "
        "lateral positive outward",
        *track_lines(track),
        *(
            []
            if changes is None
            else [f"support_changes: {json.dumps(changes.as_dict(), sort_keys=True)}"]
        ),
    ]
    return write_csv(
        path,
        comments,
        ["frequency_Hz", "re_m_per_N", "im_m_per_N", "abs_m_per_N"],
        np.column_stack([freqs, H.real, H.imag, np.abs(H)]),
    )


def resonance_peaks(freqs: np.ndarray, values: np.ndarray, rel_prominence: float) -> np.ndarray:
    """Frequencies (Hz) of the peaks of ``|values|`` whose prominence is at least
    ``rel_prominence`` times the largest value."""
    from scipy.signal import find_peaks

    mag = np.abs(values)
    idx, _ = find_peaks(mag, prominence=rel_prominence * mag.max())
    return np.asarray(freqs)[idx]


def mobility(track: Track, freqs: object, **kwargs: object) -> np.ndarray:
    """Rail-head mobility ``iω·H`` (m/(N·s)); same arguments as `receptance`."""
    f = check_freqs(freqs)
    return 2j * np.pi * f[:, None] * receptance(track, f, **kwargs)  # type: ignore[arg-type]


def _matrix(
    track: Track,
    omega: np.ndarray,
    positions: np.ndarray,
    method: str | None,
    rtol: float,
    changes: SupportChanges | None = None,
) -> np.ndarray:
    """Rail-head receptance matrix (F, 2n, 2n) at (possibly complex) circular frequencies."""
    n = positions.size
    vec = {d: railhead_vectors(track, d) for d in DIRECTIONS}
    H = np.zeros((omega.size, 2 * n, 2 * n), dtype=complex)
    for plane in PLANES:
        vecs = np.column_stack([vec[d][plane] for d in DIRECTIONS])  # (3, 2)
        U = _plane_transfer(
            track, plane, omega, positions, positions, vecs, vecs, changes,
            method=method, rtol=rtol,
        )  # fmt: skip
        # (F, i, j, a, b) → rows (i, a), columns (j, b)
        H += np.swapaxes(U, 2, 3).reshape(omega.size, 2 * n, 2 * n)
    return H


def receptance_matrix(
    track: Track,
    freqs: object,
    *,
    positions: object,
    method: str | None = None,
    rtol: float = DEFAULT_RTOL,
    support_changes: Mapping | None = None,
) -> np.ndarray:
    """Full rail-head receptance matrix between rail-head points at ``positions`` (m/N).

    Returns (len(freqs), 2n, 2n), rows (responses) and columns (unit forces) ordered
    ``[vertical_1, lateral_1, vertical_2, lateral_2, ...]``: vertical at A (downward),
    lateral at B (outward). Point, transfer and vertical/lateral cross terms included.
    ``method``, ``rtol`` and ``support_changes`` as in `receptance`.
    """
    f = check_freqs(freqs)
    z = check_positions(positions, name="positions")
    _check_controls(None, rtol, method)
    changes = check_support_changes(track, support_changes)
    with np.errstate(all="ignore"):
        H = _matrix(track, 2 * np.pi * f, z, method, rtol, changes)
    return finite_result(H, track, "the receptance matrix")


def static_sigma(track: Track) -> float:
    """The Laplace-axis point σ (rad/s) of `static_receptance_matrix`: 2π·1, or 2π times a
    hundredth of the second layer's lowest frequency (`Track.layer_frequency`) if lower."""
    return float(2 * np.pi * min(1.0, track.layer_frequency / 100.0))


def static_receptance_matrix(
    track: Track,
    *,
    positions: object,
    method: str | None = None,
    rtol: float = 1e-7,
    support_changes: Mapping | None = None,
) -> np.ndarray:
    """Static compliance matrix (m/N) between rail-head points, ordered as
    `receptance_matrix`.

    The Floquet solution needs ``ω ≠ 0``; it is evaluated on the Laplace axis at
    ``s = σ`` and ``2σ`` (where every wave is evanescent and the loss factor plays no part)
    and extrapolated to ``s = 0``, which removes the O(σ) damping term; the O(σ²) remainder
    is (σ/ω₀)² of the result, ω₀ the lowest resonance. σ = 2π·1 rad/s (1e-6 for ω₀ ≥ 2π·100
    Hz), lowered on a second layer to a hundredth of the sleeper's (or slab's) lowest
    frequency on the ballast alone, √(k_b/m_s), which bounds its resonances from below
    (`static_sigma`): 1e-4 for a 12 Hz floating slab. ``method`` and ``support_changes``
    as in `receptance`; ``rtol`` applies to the quadrature only. A change that removes a
    support's stiffness altogether is fine: the rail still rests on its neighbours.
    """
    z = check_positions(positions, name="positions")
    _check_controls(None, rtol, method)
    changes = check_support_changes(track, support_changes)
    sigma = static_sigma(track)
    with np.errstate(all="ignore"):
        H = _matrix(track, np.array([-1j * sigma, -2j * sigma]), z, method, rtol, changes)
    return finite_result((2 * H[0] - H[1]).real, track, "the static compliance")


@dataclass(frozen=True)
class CentroidResponse:
    """All six centroid DOFs along the rail for a unit rail-head force.

    Arrays are complex, shape (F, Z): ``ux`` (m/N, toward the centre of curvature), ``uy``
    (m/N, downward), ``uz`` (m/N, along the rail), ``phix``, ``phiy`` (rad/N, section
    rotations of vertical and lateral bending), ``phiz`` (rad/N, twist). See `beam` for the
    axes.
    """

    freqs: np.ndarray
    z: np.ndarray
    ux: np.ndarray
    phiy: np.ndarray
    uz: np.ndarray
    uy: np.ndarray
    phix: np.ndarray
    phiz: np.ndarray


def centroid_response(
    track: Track,
    freqs: object,
    *,
    load: str,
    load_z: float,
    z: object,
    n_harmonics: int | None = None,
    method: str | None = None,
    rtol: float = DEFAULT_RTOL,
    support_changes: Mapping | None = None,
) -> CentroidResponse:
    """Response of the six centroid DOFs to a unit rail-head force (arguments, support
    changes included, as in `receptance`)."""
    f, zz, lz, load = _load_case(freqs, z, load_z, load, n_harmonics, rtol, method)
    changes = check_support_changes(track, support_changes)
    fl = railhead_vectors(track, load)
    values = {}
    for plane in PLANES:
        if np.any(fl[plane]):
            U = plane_transfers(
                track,
                f,
                load_z=lz,
                z=zz,
                planes=(plane,),
                right=fl[plane],
                n_harmonics=n_harmonics,
                method=method,
                rtol=rtol,
                changes=changes,
            )[plane]
            resp = U[..., 0]
        else:
            resp = np.zeros((f.size, zz.size, 3), dtype=complex)
        for i, name in enumerate(PLANE_DOFS[plane]):
            values[name] = finite_result(resp[..., i], track, f"the centroid response {name}")
    return CentroidResponse(freqs=f, z=zz, **values)


__all__ = [
    "CentroidResponse",
    "centroid_response",
    "check_freqs",
    "mobility",
    "receptance",
    "receptance_matrix",
    "resonance_peaks",
    "static_receptance_matrix",
    "write_receptance_csv",
]
