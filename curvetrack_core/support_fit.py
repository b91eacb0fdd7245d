"""Changed supports under rolling contacts: the causal fits that carry them in the time
domain (the FMU's internal channels at fixed positions).

The changed track is the periodic one plus, at each changed support DOF ``i`` (support
``z_d = j·L``, one of its plane's two supported DOFs, `beam.SUPPORT_DOFS`), the force
``f_i = −ΔK_i(s) u_i`` (`supports`): an internal channel at a fixed position. A time
model needs four pieces, each fitted or realised here and stepped by the FMU runtime
(`fmu_src.track_runtime.local`):

* **moving ↔ fixed**: ``H(z_d, x; ω)``, the support DOF's displacement under a unit
  rail-head force at ``x`` (vertical or lateral) on the periodic track. It depends on
  ``ξ = x − z_d`` only (shift invariance) and equals the rail-head displacement at ``x``
  under a unit force at the support DOF (reciprocity), so one fit serves both directions:
  ``H(ξ; s) = Re Σ_k r_k(ξ)/(s − p_k)`` with poles common to every ξ (each DOF kind its
  own) on a grid of step
  L/`GRID_PER_SPACING` over ``|ξ| <= window`` (`fit_support_transfer`). Between grid
  points the runtime interpolates ``r_k`` linearly: the grid holds every support and the
  support itself, where H has its kinks (the reactions are point forces).
* **fixed ↔ fixed**: ``G_ie(ω)``, the periodic receptance between the changed DOFs,
  a symmetric passive table fitted by `rational.fit_rational` (`fit_support_receptance`).
* **the change itself**: ``ΔK_i(s) = a0 + a1 s + Σ g/(s − q)``, exact: a fastener is
  ``k + cs``; on a second layer the sleeper adds two poles per support state, those of
  ``m s² + (c + c_b)s + k + k_b`` (`support_dynamics`).
* the loop closed at every step by the runtime.

Window: beyond ``|ξ| = window`` a contact neither drives nor feels the changed supports;
the residues are tapered to zero over the last `TAPER` of it, so that a contact entering
the window starts no transient. On the soft-pad metro track the transfer 8 m away is 2.5 %
of the largest (at 1.1 kHz; 0.8 % below 300 Hz) and enters the contacts' forces squared or
times the changed support's reaction; tests/test_rolling_supports.py shows the forces'
convergence in the window.

Units: positions m; frequencies Hz; poles 1/s; residues of H m/(N·s); ΔK N/m (N·m/rad).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .beam import PLANES, SUPPORT_DOFS, SUPPORT_FIELDS, plane_operator
from .params import Track
from .periodic import floquet_setup, transfer
from .railhead import railhead_vectors
from .rational import (
    RationalModel,
    _basis,
    _initial_poles,
    _relocate,
    _stack,
    fit_rational,
)
from .receptance import static_sigma
from .supports import SupportChanges
from .table import lowest_frequency

#: Grid points of ``ξ`` per support spacing: linear interpolation of the residues between
#: them is within 0.75 % of the scale up to 3 kHz on the metro track's 0.6 m spacing (fit
#: error included; 2.8 % at 24 points), tests/test_rolling_supports.py.
GRID_PER_SPACING = 48
#: Default half-width of the window around each changed support (m), and its taper (m).
DEFAULT_WINDOW = 8.0
TAPER = 2.0
#: Fit band (Hz): up to the rolling model's top frequency; frequencies per decade.
DEFAULT_F_MAX = 3000.0
POINTS_PER_DECADE = 320
#: Fit accuracy (relative to √(|H_dd||H_cc|), as a table's cross terms) and the orders
#: tried (complex pole pairs): the metro track's window of 8 m meets 0.3 % at 30 pairs.
DEFAULT_TOL = 0.01
START_PAIRS = 30
MAX_PAIRS = 90
#: Every this-many grid points relocate the poles (the residues use all of them).
RELOCATION_STRIDE = 12

#: Names of the two supported DOFs of each plane (`beam.SUPPORT_DOFS`): in plane the
#: centroid's lateral ``u_x`` (towards the centre) and axial ``u_z``; out of plane the
#: vertical ``u_y`` (downward) and the twist ``φ_z``.
DOF_NAMES = {"inplane": ("lateral", "axial"), "outofplane": ("vertical", "twist")}
#: Rail-head channel types of a contact, in the order of `channels.channel_names`.
CONTACT_TYPES = ("vertical", "lateral")
_P = np.eye(3)[:, list(SUPPORT_DOFS)]


@dataclass(frozen=True)
class SupportChannel:
    """One changed support DOF: support ``j`` (at ``z = j·L``), ``plane`` and ``dof`` (0 or
    1 of `beam.SUPPORT_DOFS`); ``kind`` numbers its (plane, dof) among the model's."""

    j: int
    plane: str
    dof: int
    kind: int

    @property
    def name(self) -> str:
        return DOF_NAMES[self.plane][self.dof]


def support_channels(track: Track, changes: SupportChanges) -> list[SupportChannel]:
    """The DOFs the changes touch: for each changed support (by index), each plane and DOF
    whose fields (`beam.SUPPORT_FIELDS`) differ from the track's; a plane's sleeper mass
    counts for both of its DOFs."""
    layered = track.has_second_layer
    base = track.as_dict()
    picked = []
    for (j, _), values in zip(changes.changes, changes.values(track), strict=True):
        for plane in PLANES:
            rows = SUPPORT_FIELDS[plane][: 5 if layered else 2]
            for dof in (0, 1):
                if any(float(values[row[dof]]) != float(base[row[dof]]) for row in rows):
                    picked.append((j, plane, dof))
    kinds = _kinds(picked)
    return [SupportChannel(j, p, d, kinds.index((p, d))) for j, p, d in picked]


def _kinds(picked) -> list[tuple[str, int]]:
    return sorted({(p, d) for _, p, d in picked}, key=lambda k: (PLANES.index(k[0]), k[1]))


def channel_kinds(channels: list[SupportChannel]) -> list[tuple[str, int]]:
    """``(plane, dof)`` of each kind number of ``channels``."""
    return _kinds([(c.j, c.plane, c.dof) for c in channels])


def fit_freqs(track: Track, f_max: float = DEFAULT_F_MAX) -> np.ndarray:
    """The frequencies the support fits are made on (Hz): `table.lowest_frequency` to
    ``f_max``, `POINTS_PER_DECADE` per decade."""
    f0 = lowest_frequency(track)
    return np.geomspace(f0, f_max, int(np.ceil(POINTS_PER_DECADE * np.log10(f_max / f0))) + 1)


def _static(op, positions, left, right, track):
    # The Laplace-axis extrapolation of `receptance.static_receptance_matrix`.
    sigma = static_sigma(track)
    U = transfer(op, np.array([-1j * sigma, -2j * sigma]), 0.0, positions, left=left, right=right)
    return (2 * U.U[0] - U.U[1]).real


@dataclass(frozen=True)
class SupportTransfer:
    """``H(ξ; s) = Re Σ_k W[k, kind, c, x]/(s − p_k)`` on the grid ``xi`` (m): the support
    DOF kind's displacement under a unit rail-head force of type c (`CONTACT_TYPES`) at
    ``ξ`` from the support (m/N), and by reciprocity the rail-head displacement under a
    unit force on the support DOF. A complex pair enters once with ``W = 2R``, a real pole
    with its residue. ``info``: the fit's worst error and order."""

    poles: np.ndarray
    W: np.ndarray
    xi: np.ndarray
    info: dict

    def __call__(self, freqs: np.ndarray) -> np.ndarray:
        """The model at ``freqs`` (Hz) on the grid: (F, kinds, 2, X) (m/N)."""
        s = 2j * np.pi * np.asarray(freqs, dtype=float)
        a = 1.0 / (s[:, None] - self.poles[None, :])
        b = 1.0 / (s[:, None] - np.conj(self.poles)[None, :])
        real = self.poles.imag == 0
        H = np.einsum("fk,kcax->fcax", np.where(real, a, a / 2), self.W)
        H += np.einsum("fk,kcax->fcax", np.where(real, 0, b / 2), np.conj(self.W))
        return H


def transfer_data(
    track: Track, kinds: list[tuple[str, int]], xi: np.ndarray, freqs: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``H`` (F, kinds, 2, X) of `SupportTransfer` from the periodic solver, its static
    value (kinds, 2, X) and the scale (F, kinds, 2) ``√(|H_dd||H_cc|)`` of the support
    DOF's and the rail-head point receptances at the support (m/N)."""
    w = 2 * np.pi * freqs
    H = np.zeros((freqs.size, len(kinds), 2, xi.size), dtype=complex)
    static = np.zeros((len(kinds), 2, xi.size))
    scale = np.ones((freqs.size, len(kinds), 2))
    for plane in PLANES:
        mine = [n for n, (p, _) in enumerate(kinds) if p == plane]
        if not mine:
            continue
        op = plane_operator(track, plane)
        heads = np.stack([railhead_vectors(track, c)[plane] for c in CONTACT_TYPES], axis=1)
        setup = floquet_setup(op, w)
        U = transfer(op, w, 0.0, xi, left=heads, right=_P, setup=setup).U  # (F, X, 2c, 2dof)
        at0 = np.zeros(1)
        Hd = transfer(op, w, 0.0, at0, left=_P, right=_P, setup=setup).U[:, 0]
        Hc = transfer(op, w, 0.0, at0, left=heads, right=heads, setup=setup).U[:, 0]
        S = _static(op, xi, heads, _P, track)
        for n in mine:
            dof = kinds[n][1]
            H[:, n] = np.moveaxis(U[:, :, :, dof], 1, 2)
            static[n] = S[:, :, dof].T
            scale[:, n] = np.sqrt(
                np.abs(Hd[:, dof, dof])[:, None] * np.abs(np.einsum("fcc->fc", Hc))
            )
    return H, static, scale


def taper(xi: np.ndarray, window: float) -> np.ndarray:
    """The window's weights at ``xi`` (m): 1 within ``window − TAPER`` (or half the
    window when it is shorter), a cosine ramp to 0 at ``window``."""
    edge = window - min(TAPER, window / 2)
    r = np.clip((np.abs(xi) - edge) / (window - edge), 0.0, 1.0)
    return 0.5 * (1 + np.cos(np.pi * r))


def fit_support_transfer(
    track: Track,
    kinds: list[tuple[str, int]],
    *,
    window: float = DEFAULT_WINDOW,
    f_max: float = DEFAULT_F_MAX,
    tol: float = DEFAULT_TOL,
) -> SupportTransfer:
    """The moving ↔ fixed fit (module docstring) for the support DOF ``kinds``: for each
    kind, poles common to the grid of ``|ξ| <= window`` (m) and both rail-head directions
    (`_fit_kind`); the kinds' pole sets side by side, each kind's weights zero on the
    others' poles. Vector
    fitting on every `RELOCATION_STRIDE`-th grid point, residues by least squares on all
    with the static value imposed; the order grows from `START_PAIRS` until every grid
    point is within ``tol`` of the scale at every fitted frequency above `lowest_frequency`
    (ValueError if `MAX_PAIRS` is not enough). The tapered residues are returned."""
    if not (np.isfinite(window) and track.L <= window <= 100.0):
        raise ValueError(
            f"window must be from the spacing L = {track.L:g} m to 100 m, got {window!r}"
        )
    dx = track.L / GRID_PER_SPACING
    n = int(np.ceil(window / dx))
    xi = np.arange(-n, n + 1) * dx
    freqs = fit_freqs(track, f_max)
    H, static, scale = transfer_data(track, kinds, xi, freqs)
    s = 2j * np.pi * freqs
    tap = taper(xi, window)
    # Each kind its own poles (one kind's fit is smaller and needs fewer of them); the
    # runtime sums over all poles, a kind's weights zero on the others'.
    blocks, errors, orders = [], [], []
    for k in range(len(kinds)):
        types = [c for c in range(2) if np.any(static[k, c])]
        poles, coef, err = _fit_kind(s, H[:, k, types], static[k, types], scale[:, k, types], tol)
        W = np.zeros((poles.size, len(kinds), 2, xi.size), dtype=complex)
        W[:, k, types] = coef * tap
        blocks.append((poles, W))
        errors.append(err)
        orders.append(poles.size)
    info = {"max_error": max(errors), "poles_per_kind": orders, "window_m": float(window),
            "f_max_Hz": float(freqs[-1])}  # fmt: skip
    return SupportTransfer(
        np.concatenate([p for p, _ in blocks]), np.concatenate([W for _, W in blocks]), xi, info
    )


def _fit_kind(
    s: np.ndarray, H: np.ndarray, static: np.ndarray, scale: np.ndarray, tol: float
) -> tuple[np.ndarray, np.ndarray, float]:
    """One support DOF kind's fit: ``H`` (F, T, X) for T rail-head directions, ``static``
    (T, X), ``scale`` (F, T). Returns the poles (K,: complex pairs once, then real), the
    weights (K, T, X) (``W = 2R`` for a pair) and the worst error against the scale."""
    T, X = H.shape[1:]
    data = H.reshape(H.shape[0], T * X)
    wgt = np.repeat(1 / scale, X, axis=1)
    st = static.reshape(-1)
    every = np.arange(0, X, RELOCATION_STRIDE)
    sub = np.concatenate([every + e * X for e in range(T)])
    st_weight = 1e3 / np.abs(st).max()
    for pairs in range(START_PAIRS, MAX_PAIRS + 1, 10):
        poles, real = _initial_poles(s[0].imag, s[-1].imag, pairs), np.zeros(0)
        for _ in range(5):
            poles, real = _relocate(s, (data * wgt)[:, sub], wgt[:, sub], poles, real)
        Phi = _basis(s, poles, real)[:, :-1]
        Phi0 = _basis(np.zeros(1), poles, real).real[:, :-1]
        # One least-squares problem per direction: the weight depends on the frequency
        # only, so every grid point shares the factorisation.
        coef = np.empty((Phi.shape[1], data.shape[1]))
        for e in range(T):
            cs = slice(e * X, (e + 1) * X)
            w = wgt[:, cs.start]
            A = np.vstack([_stack(w[:, None] * Phi), st_weight * Phi0])
            b = np.vstack([_stack(w[:, None] * data[:, cs]), st_weight * st[None, cs]])
            coef[:, cs] = np.linalg.lstsq(A, b, rcond=None)[0]
        err = float(np.max(np.abs(Phi @ coef - data) * wgt))
        if err <= tol:
            break
    else:
        raise ValueError(
            f"changed supports: no fit of the support transfer within tol = {tol} up to "
            f"{MAX_PAIRS} pole pairs (last {err:.3g}); a shorter window may help"
        )
    nc = poles.size
    W = np.concatenate([2 * (coef[0 : 2 * nc : 2] + 1j * coef[1 : 2 * nc : 2]), coef[2 * nc :]])
    return np.concatenate([poles, real.astype(complex)]), W.reshape(-1, T, X), err


def fit_support_receptance(
    track: Track, channels: list[SupportChannel], *, f_max: float = DEFAULT_F_MAX
) -> RationalModel:
    """The fixed ↔ fixed fit: the periodic receptance between the changed DOFs (m/N or
    rad/N·m), symmetric and passive (`rational.fit_rational`, its accuracy criterion)."""
    freqs = fit_freqs(track, f_max)
    w = 2 * np.pi * freqs
    m = len(channels)
    H = np.zeros((freqs.size, m, m), dtype=complex)
    static = np.zeros((m, m))
    for plane in PLANES:
        idx = [i for i, c in enumerate(channels) if c.plane == plane]
        if not idx:
            continue
        op = plane_operator(track, plane)
        js = np.array([channels[i].j for i in idx])
        diffs = np.unique(js[:, None] - js[None, :])
        U = transfer(op, w, 0.0, diffs * track.L, left=_P, right=_P).U  # (F, D, 2, 2)
        S = _static(op, diffs * track.L, _P, _P, track)
        for a in idx:
            for b in idx:
                # Response at support a to a force at support b: U(z_a − z_b, 0).
                n = np.searchsorted(diffs, channels[a].j - channels[b].j)
                H[:, a, b] = U[:, n, channels[a].dof, channels[b].dof]
                static[a, b] = S[n, channels[a].dof, channels[b].dof]
    H = 0.5 * (H + np.swapaxes(H, 1, 2))  # reciprocity, to rounding
    static = 0.5 * (static + static.T)
    names = [f"support_{c.j}_{c.name}" for c in channels]
    return fit_rational(
        freqs, H, static, channels=names, f_fit_min=freqs[0], start_pairs=START_PAIRS,
        max_pairs=MAX_PAIRS,
    )  # fmt: skip


def _element(values: dict, plane: str, dof: int, layered: bool):
    """``(a0, a1, poles, residues)`` of one support DOF's dynamic stiffness
    ``K(s) = a0 + a1 s + Σ g/(s − q)`` (`beam.PlaneOperator.support_stiffness`): the
    fastener ``k + cs``; with a sleeper ``m`` on ``k_b + c_b s``, ``K = k_p − k_p²/Q``,
    ``Q = m s² + (c + c_b)s + k + k_b``, whose division leaves ``c²/m`` and two poles."""
    rows = SUPPORT_FIELDS[plane]
    k, c = float(values[rows[0][dof]]), float(values[rows[1][dof]])
    if not layered:
        return k, c, np.zeros(0, complex), np.zeros(0, complex)
    m, kb, cb = (float(values[rows[i][dof]]) for i in (2, 3, 4))
    n1 = 2 * k * c - c * c * (c + cb) / m
    n0 = k * k - c * c * (k + kb) / m
    q = np.roots([m, c + cb, k + kb]).astype(complex)
    if np.any(q.real >= 0) or abs(q[0] - q[1]) <= 1e-9 * abs(q[0]):
        raise ValueError(
            f"changed supports: the sleeper of a changed support ({plane} DOF {dof}) needs "
            "damping (c + c_b > 0) and distinct poles to be stepped in time"
        )
    g = (n1 * q + n0) / (m * (q - q[::-1]))
    return k - c * c / m, c, q, -g


@dataclass(frozen=True)
class SupportDynamics:
    """``ΔK_i(s) = a0_i + a1_i s + Re Σ_k W[k, i]/(s − q_k)`` for each changed DOF, diagonal
    (N/m or N·m/rad; a complex pair once with ``W = 2g``), and the changed support's own
    stiffness ``K_i(s)`` in the same form (``new_*``), which gives the force in it."""

    a0: np.ndarray
    a1: np.ndarray
    poles: np.ndarray
    W: np.ndarray
    new_a0: np.ndarray
    new_a1: np.ndarray
    new_poles: np.ndarray
    new_W: np.ndarray


def _pack(parts: list, m: int) -> tuple[np.ndarray, np.ndarray]:
    # [(channel, poles, residues)] -> poles (K,) and diagonal weights (K, m, m), one pole
    # of each complex pair with twice its residue.
    poles, W = [], []
    for i, q, g in parts:
        for qk, gk in zip(q, g, strict=True):
            if qk.imag < 0:
                continue
            w = np.zeros((m, m), complex)
            w[i, i] = gk if qk.imag == 0 else 2 * gk
            poles.append(qk)
            W.append(w)
    return np.array(poles, complex), np.array(W, complex).reshape(len(W), m, m)


def support_dynamics(
    track: Track, changes: SupportChanges, channels: list[SupportChannel]
) -> SupportDynamics:
    """The exact ΔK and K of each changed DOF (`SupportDynamics`)."""
    layered = track.has_second_layer
    base = track.as_dict()
    by_j = dict(zip([j for j, _ in changes.changes], changes.values(track), strict=True))
    old = [_element(base, c.plane, c.dof, layered) for c in channels]
    new = [_element(by_j[c.j], c.plane, c.dof, layered) for c in channels]
    m = len(channels)
    diff = [(i, new[i][2], new[i][3]) for i in range(m)] + [
        (i, old[i][2], -old[i][3]) for i in range(m)
    ]
    poles, W = _pack(diff, m)
    new_poles, new_W = _pack([(i, new[i][2], new[i][3]) for i in range(m)], m)
    return SupportDynamics(
        np.array([n[0] - o[0] for n, o in zip(new, old, strict=True)]),
        np.array([n[1] - o[1] for n, o in zip(new, old, strict=True)]),
        poles, W, np.array([n[0] for n in new]), np.array([n[1] for n in new]),
        new_poles, new_W,
    )  # fmt: skip


@dataclass(frozen=True)
class SupportModel:
    """Everything the rolling runtime needs for the changed supports (module docstring):
    the changed DOFs, the moving ↔ fixed fit, the fixed ↔ fixed fit and the exact ΔK."""

    channels: list[SupportChannel]
    kinds: list[tuple[str, int]]
    transfer: SupportTransfer
    receptance: RationalModel
    dynamics: SupportDynamics


def support_model(
    track: Track,
    changes: SupportChanges,
    *,
    window: float = DEFAULT_WINDOW,
    f_max: float = DEFAULT_F_MAX,
) -> SupportModel:
    """The `SupportModel` of ``changes`` on ``track`` (validated, `supports`). ValueError
    if no DOF changes (every field as the track's) or a fit fails."""
    channels = support_channels(track, changes)
    if not channels:
        raise ValueError(
            "support_changes: every changed field equals the track's; nothing to model"
        )
    kinds = channel_kinds(channels)
    return SupportModel(
        channels,
        kinds,
        fit_support_transfer(track, kinds, window=window, f_max=f_max),
        fit_support_receptance(track, channels, f_max=f_max),
        support_dynamics(track, changes, channels),
    )


__all__ = [
    "CONTACT_TYPES",
    "DEFAULT_WINDOW",
    "SupportChannel",
    "SupportDynamics",
    "SupportModel",
    "SupportTransfer",
    "channel_kinds",
    "fit_support_receptance",
    "fit_support_transfer",
    "support_channels",
    "support_dynamics",
    "support_model",
    "taper",
    "transfer_data",
]
