"""Local support changes: a few supports of the periodic track that differ from the others
(a failed or missing fastener, a hanging sleeper, a short stiff or soft zone), solved
exactly as a low-rank update of the periodic solution.

A change names the support ``j`` (the one at ``z = j·L``) and the support fields it gets
instead of the track's: the fastener's ``kv, cv, kh, ch, kz, cz, kr, cr`` and, on a track
with a second layer, the sleeper's and ballast's ``ms, Is, kbv, cbv, ...``. Zero is
allowed: ``kv = cv = 0`` is a failed vertical fastener, ``kbv`` near 0 a hanging sleeper.

The changed support ``d`` adds the force ``f_d = −ΔK_d(ω) Pᵀu(z_d)`` to the periodic
track, with ``ΔK_d`` the change of that support's dynamic stiffness on the plane's two
supported DOFs (`beam.PlaneOperator.support_stiffness`, sleeper included) and ``P`` the
selector of those DOFs. With the periodic transfer ``U`` (`periodic.transfer`), the
displacements at the changed supports solve

    (I + G ΔK) u_D = Pᵀ U(z_D, z') f,      G_de = Pᵀ U(z_d, z_e) P,

a system of 2J equations per plane and frequency for J changed supports, and the response
anywhere is ``U(z, z') f − Σ_d U(z, z_d) P ΔK_d u_d``: the Woodbury identity, exact
whatever the distance between load, response and changes. The periodic track is invariant
under a shift of one spacing, so ``U(z, z_d) = U(z − z_d, 0)`` and ``G_de = Pᵀ U(z_d − z_e,
0) P``: two periodic solves (one with the load, one with a load at a support) give every
term, for any number of changes.

Units: indices are integers (support ``j`` at ``z = j·L`` m); field values SI as in
`params.Track` (N/m, N s/m, N m/rad, N m s/rad, kg, kg m²).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .beam import SUPPORT_DOFS, PlaneOperator, support_parts
from .params import SECOND_LAYER, Track, field_unit, read_toml

#: Fastener fields a change may set.
FASTENER_FIELDS = ("kv", "cv", "kh", "ch", "kz", "cz", "kr", "cr")
#: The most changed supports in one call (a transition zone of 100 supports and more).
MAX_SUPPORT_CHANGES = 200
#: The largest support index |j|: 100 km of track either side of z = 0 at 1 m spacing.
MAX_SUPPORT_INDEX = 100_000
# Fields that must stay > 0 when given: a sleeper without mass or inertia would leave its
# DOF with no equation once its pad and ballast are gone.
_POSITIVE = ("ms", "Is")

_P = np.eye(3)[:, list(SUPPORT_DOFS)]


@dataclass(frozen=True)
class SupportChanges:
    """Validated support changes (`check_support_changes`), by increasing index.

    Attributes
    ----------
    changes : ``((j, ((field, value), ...)), ...)``: the support at ``z = j·L`` and the
        fields it gets (SI values), fields in name order.
    """

    changes: tuple[tuple[int, tuple[tuple[str, float], ...]], ...]

    @property
    def indices(self) -> np.ndarray:
        """Support indices ``j`` (J,), increasing."""
        return np.array([j for j, _ in self.changes], dtype=int)

    def as_dict(self) -> dict[str, dict[str, float]]:
        """``{"j": {field: value}}``: JSON-compatible (and what `check_support_changes`
        takes back)."""
        return {str(j): dict(fields) for j, fields in self.changes}

    def values(self, track: Track) -> list[dict[str, float]]:
        """Every support field of each changed support: the track's, with the change."""
        base = track.as_dict()
        return [base | dict(fields) for _, fields in self.changes]


def _index(key: object, name: str) -> int:
    ok = isinstance(key, numbers.Integral) and not isinstance(key, bool)
    if isinstance(key, str):
        try:
            key, ok = int(key.strip()), True
        except ValueError:
            ok = False
    if not ok or not -MAX_SUPPORT_INDEX <= int(key) <= MAX_SUPPORT_INDEX:
        raise ValueError(
            f"{name}: the support indices must be integers j (the support at z = j·L) from "
            f"{-MAX_SUPPORT_INDEX} to {MAX_SUPPORT_INDEX}, got {key!r}"
        )
    return int(key)


def check_support_changes(
    track: Track, support_changes: object, *, name: str = "support_changes"
) -> SupportChanges | None:
    """``support_changes`` (``{j: {field: value, ...}}``) checked against ``track``; None
    when it is None or empty (the periodic track).

    Refused, naming ``name``, the support and the field: a track with continuous support
    (it has no discrete supports), more than `MAX_SUPPORT_CHANGES` supports, an index that
    is not an integer in ±`MAX_SUPPORT_INDEX`, the same support twice (``3`` and ``"3"``),
    a support with no field, a field that is not a support field (or a second-layer field
    on a track without a second layer), a value that is not a finite real number >= 0,
    and a zero ``ms`` or ``Is``.
    """
    if support_changes is None:
        return None
    if not isinstance(support_changes, Mapping):
        raise ValueError(
            f"{name} must be a mapping {{j: {{field: value}}}} of support indices to changed "
            f"fields, got {type(support_changes).__name__}"
        )
    if not support_changes:
        return None
    if track.support != "discrete":
        raise ValueError(
            f"{name} need discrete supports: a track with support = {track.support!r} has "
            "none to change"
        )
    if len(support_changes) > MAX_SUPPORT_CHANGES:
        raise ValueError(
            f"{name} changes {len(support_changes)} supports; at most {MAX_SUPPORT_CHANGES}"
        )
    allowed = FASTENER_FIELDS + (SECOND_LAYER if track.has_second_layer else ())
    out: dict[int, tuple] = {}
    for key, fields in support_changes.items():
        j = _index(key, name)
        where = f"{name}[{j}]"
        if j in out:
            raise ValueError(f"{where}: support {j} is changed twice")
        if not isinstance(fields, Mapping) or not fields:
            raise ValueError(
                f"{where} must be a non-empty mapping of support fields to values "
                f"(fields: {', '.join(allowed)}), got {fields!r}"
            )
        checked = []
        for field, value in fields.items():
            if field not in allowed:
                why = (
                    " (a second-layer field; this track has no second layer)"
                    if field in SECOND_LAYER
                    else ""
                )
                raise ValueError(
                    f"{where}: {field!r} is not a support field that can change{why}; "
                    f"allowed: {', '.join(allowed)}"
                )
            unit = field_unit(field)
            if not isinstance(value, numbers.Real) or isinstance(value, bool):
                raise ValueError(
                    f"{where}.{field} must be a real number >= 0 ({unit}), got {value!r}"
                )
            v = float(value)
            low_ok = v > 0 if field in _POSITIVE else v >= 0
            if not (math.isfinite(v) and low_ok):
                bound = "> 0" if field in _POSITIVE else ">= 0"
                raise ValueError(f"{where}.{field} = {value!r} {unit}; allowed: finite, {bound}")
            checked.append((field, v))
        out[j] = tuple(sorted(checked))
    return SupportChanges(tuple(sorted(out.items())))


def stiffness_changes(
    op: PlaneOperator, track: Track, changes: SupportChanges, omega: np.ndarray
) -> np.ndarray:
    """``ΔK_d(ω)``: changed minus periodic dynamic stiffness of each changed support on the
    plane's supported DOFs, shape (F, J, 2) (N/m, N·m/rad), at circular frequencies
    ``omega`` (rad/s, complex allowed as in `periodic.transfer`)."""
    base = op.support_stiffness(omega)
    layered = op.m_sleeper is not None
    out = np.empty((np.size(omega), len(changes.changes), 2), dtype=complex)
    for d, values in enumerate(changes.values(track)):
        changed = replace(op, **support_parts(values, op.plane, layered))
        out[:, d] = changed.support_stiffness(omega) - base
    return out


#: A periodic transfer, ``(load_z, z, left, right) -> leftᵀ U(z, load_z) right`` of shape
#: (F, Z, r, c), at fixed frequencies (`periodic.transfer`).
PeriodicTransfer = Callable[[float, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


#: Working memory of one block of frequencies of the 2J × 2J systems (bytes).
_BLOCK_BYTES = 32e6


def support_correction(
    periodic: PeriodicTransfer,
    L: float,
    indices: np.ndarray,
    dK: np.ndarray,
    loads: np.ndarray,
    z: np.ndarray,
    left: np.ndarray,
    right: np.ndarray,
) -> np.ndarray:
    """What the supports ``indices`` (J,) changed by ``dK`` (F, J, 2) (`stiffness_changes`)
    take from the periodic ``leftᵀ U(z, x_s) right`` of one plane, for loads at ``loads``
    (S,) and responses at ``z`` (Z,) (m): ``Σ_d leftᵀ U(z, z_d) P ΔK_d u_d`` of the module
    docstring, shape (F, Z, S, r, c); the changed track's transfer is the periodic one
    minus this. ``periodic`` gives the periodic plane's transfers at the same
    frequencies; ``L`` is the spacing (m).

    One periodic solve with a load at a support gives every term: the response at z to a
    changed support's force (positions ``z − z_d``), the changed supports' displacements
    under the loads (positions ``x_s − z_d``, by reciprocity ``Pᵀ U(z_d, x_s) = (U(x_s,
    z_d) P)ᵀ``) and the changed supports among themselves (their index differences)."""
    F, J = dK.shape[:2]
    S, Z, r, c = loads.size, z.size, left.shape[1], right.shape[1]
    out = np.empty((F, Z, S, r, c), dtype=complex)
    zd = indices * L
    diffs = indices[:, None] - indices[None, :]
    wanted = np.concatenate(
        [(z[:, None] - zd).ravel(), (loads[:, None] - zd).ravel(), diffs.ravel() * L]
    )
    positions, where = np.unique(wanted, return_inverse=True)
    where = where.ravel()
    B = periodic(0.0, positions, np.concatenate([left, right, _P], axis=1), _P)
    at_z, at_loads, at_d = np.split(where, [Z * J, Z * J + S * J])
    block = max(1, int(_BLOCK_BYTES // (16 * (2 * J) * (2 * J + Z * r + S * c))))
    for lo in range(0, F, block):
        fs = slice(lo, min(lo + block, F))
        n = fs.stop - fs.start
        Bf = B[fs]
        # Response at z to a unit force at each changed support: (n, Z, r, 2J).
        C = np.swapaxes(Bf[:, at_z, :r].reshape(n, Z, J, r, 2), 2, 3).reshape(n, Z, r, 2 * J)
        # The changed supports' displacements under each load: (n, 2J, S·c).
        b = Bf[:, at_loads, r : r + c].reshape(n, S, J, c, 2)
        b = np.moveaxis(b, (2, 4, 1, 3), (1, 2, 3, 4)).reshape(n, 2 * J, S * c)
        G = Bf[:, at_d, r + c :].reshape(n, J, J, 2, 2)
        G = np.swapaxes(G, 2, 3).reshape(n, 2 * J, 2 * J)  # rows (d, dof), columns (e, dof)
        dk = dK[fs].reshape(n, 2 * J)
        system = G * dk[:, None, :]
        system[:, np.arange(2 * J), np.arange(2 * J)] += 1.0
        u_d = np.linalg.solve(system, b)
        correction = C @ (dk[:, :, None] * u_d)[:, None]  # (n, Z, r, S·c)
        out[fs] = np.moveaxis(correction.reshape(n, Z, r, S, c), 3, 2)
    return out


def support_changes_from_tables(tables: object, what: str) -> dict[int, dict[str, object]]:
    """``{j: {field: value}}`` from a list of tables ``[{"index": j, field: value, ...}]``
    (a TOML file's ``[[support_change]]`` array, see `read_support_changes`); ValueError
    naming ``what``, the table's number and the problem: not a list of tables, a table
    without an integer ``index``, the same index twice. The fields and values are checked
    against a track by `check_support_changes`."""
    if not isinstance(tables, list) or not all(isinstance(t, Mapping) for t in tables):
        raise ValueError(f"{what}: support_change must be an array of tables ([[support_change]])")
    out: dict[int, dict[str, object]] = {}
    for n, table in enumerate(tables, start=1):
        where = f"{what}: support_change table {n}"
        if "index" not in table:
            raise ValueError(
                f"{where} has no index (the support at z = index·L, an integer from "
                f"{-MAX_SUPPORT_INDEX} to {MAX_SUPPORT_INDEX})"
            )
        j = _index(table["index"], where)
        if j in out:
            raise ValueError(f"{where}: support {j} is already changed by an earlier table")
        out[j] = {k: v for k, v in table.items() if k != "index"}
    return out


def read_support_changes(path: str | Path) -> dict[int, dict[str, object]]:
    """The support changes of a TOML file: ``[[support_change]]`` tables, each with
    ``index = j`` (the support at z = j·L) and the changed fields in SI units, e.g.::

        [[support_change]]   # a failed fastener at z = 0
        index = 0
        kv = 0.0
        cv = 0.0

    ValueError naming the file for a missing, unreadable or malformed file or any other
    top-level key."""
    data = read_toml(path, "support changes file")
    extra = sorted(set(data) - {"support_change"})
    if extra or "support_change" not in data:
        raise ValueError(
            f"support changes file {path} must hold [[support_change]] tables only"
            + (f", not {extra}" if extra else "")
        )
    return support_changes_from_tables(data["support_change"], f"support changes file {path}")


def refuse_support_changes(support_changes: object, what: str) -> None:
    """ValueError if ``support_changes`` is given (not None or empty): ``what`` (decay rates,
    moving-load spectra) is defined for the periodic track only."""
    if support_changes is not None and (
        not isinstance(support_changes, Mapping) or len(support_changes) > 0
    ):
        raise ValueError(
            f"{what} are defined for the periodic track: support_changes cannot be given "
            "(use receptance or receptance_matrix for a track with changed supports)"
        )


__all__ = [
    "FASTENER_FIELDS",
    "MAX_SUPPORT_CHANGES",
    "MAX_SUPPORT_INDEX",
    "SupportChanges",
    "support_correction",
    "check_support_changes",
    "read_support_changes",
    "refuse_support_changes",
    "support_changes_from_tables",
    "stiffness_changes",
]
