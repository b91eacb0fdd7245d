"""Independent reference: direct finite elements of a long, finite curved rail.

This solver shares no solver code with `beam`/`periodic`: it discretises the same curved
Timoshenko beam (strain definitions of the reading notes, written out again here) with
3-node quadratic elements, puts a fastener at every ``z = jL`` and solves the banded
frequency-domain system directly. On a track with a second layer every support's sleeper
(or, on continuous support, the slab at every node) is an unknown of the system of its
own, two DOFs per plane on the pad and the ballast: nothing is condensed. It exists to
validate the periodic solver and is about two orders of magnitude slower
(``benchmarks/bench_receptance.py``).

The rail is finite: ``spans`` spans either side of the cell holding the load, free ends. The
outer ``absorbing_spans`` spans of each end have a rail loss factor that rises
quadratically to ``eta + absorbing_eta``, so that waves reaching the ends are absorbed
rather than reflected; the interior is the infinite track's physics.

Units and signs as in `receptance`: m/N, Hz, metres from a fastener, ``e^{+iωt}``.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import scipy.linalg
from scipy.linalg import solve_banded

from .params import Track
from .railhead import DIRECTIONS, railhead_vectors
from .supports import check_support_changes

_GAUSS_X = np.array([0.5 - np.sqrt(0.15), 0.5, 0.5 + np.sqrt(0.15)])
_GAUSS_W = np.array([5.0, 8.0, 5.0]) / 18.0


def _shape(xi: float, le: float) -> tuple[np.ndarray, np.ndarray]:
    N = np.array([2 * xi**2 - 3 * xi + 1, 4 * xi - 4 * xi**2, 2 * xi**2 - xi])
    dN = np.array([4 * xi - 3, 4 - 8 * xi, 4 * xi - 1]) / le
    return N, dN


def _plane_model(track: Track, plane: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Constant strain matrix B0, undamped section stiffness C and mass M of a plane.

    Strains ``ε = B0 q + q'``; in-plane ``q = (u_x, φ_y, u_z)``:
    ``(u_x' + u_z/R − φ_y, φ_y', u_z' − u_x/R)``; out-of-plane ``q = (u_y, φ_x, φ_z)``:
    ``(u_y' − φ_x, φ_x' − φ_z/R, φ_z' + φ_x/R)``.
    """
    c = 0.0 if np.isinf(track.R) else 1.0 / track.R
    t = track
    if plane == "inplane":
        B0 = np.array([[0.0, -1.0, c], [0.0, 0.0, 0.0], [-c, 0.0, 0.0]])
        C = np.array([t.kappa_lateral * t.G * t.A, t.E * t.Iy, t.E * t.A])
        M = t.rho * np.array([t.A, t.Iy, t.A])
    else:
        B0 = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -c], [0.0, c, 0.0]])
        C = np.array([t.kappa_vertical * t.G * t.A, t.E * t.Ix, t.G * t.Id])
        M = t.rho * np.array([t.A, t.Ix, t.I0])
    return B0, C, M


def _fastener(track, plane: str) -> tuple[tuple[float, float], tuple[float, float]]:
    """Fastener stiffness and damping on the plane's DOFs 0 and 2: in plane (k_h, k_z),
    (c_h, c_z); out of plane (k_v, k_r), (c_v, c_r). ``track``: a Track, or any object
    with its support fields as attributes (a changed support's)."""
    if plane == "inplane":
        return (track.kh, track.kz), (track.ch, track.cz)
    return (track.kv, track.kr), (track.cv, track.cr)


def _element(B0: np.ndarray, C: np.ndarray, M: np.ndarray, le: float):
    """Undamped element stiffness and consistent mass (9×9), exact 3-point Gauss."""
    Ke = np.zeros((9, 9))
    Me = np.zeros((9, 9))
    for xi, w in zip(_GAUSS_X, _GAUSS_W, strict=True):
        N, dN = _shape(xi, le)
        B = np.zeros((3, 9))
        Nm = np.zeros((3, 9))
        for a in range(3):
            B[:, 3 * a : 3 * a + 3] = B0 * N[a] + np.eye(3) * dN[a]
            Nm[:, 3 * a : 3 * a + 3] = np.eye(3) * N[a]
        Ke += w * le * B.T @ (C[:, None] * B)
        Me += w * le * Nm.T @ (M[:, None] * Nm)
    return Ke, Me


def _layer(track, plane: str, layered: bool) -> tuple[tuple[float, float], ...] | None:
    """Sleeper mass (or inertia), ballast stiffness and damping on the plane's DOFs 0 and 2,
    or None without a second layer (``layered`` false); ``track`` as in `_fastener`."""
    if not layered:
        return None
    if plane == "inplane":
        return (track.ms, track.ms), (track.kbh, track.kbz), (track.cbh, track.cbz)
    return (track.ms, track.Is), (track.kbv, track.kbr), (track.cbv, track.cbr)


def _line_mass(le: float) -> np.ndarray:
    """``∫ N_a N_b dz`` of a quadratic element of length ``le`` (3×3): the consistent
    matrix of a quantity per metre on one DOF."""
    out = np.zeros((3, 3))
    for xi, w in zip(_GAUSS_X, _GAUSS_W, strict=True):
        N, _ = _shape(xi, le)
        out += w * le * np.outer(N, N)
    return out


class _Triplets:
    """Sparse entries of stiffness (complex), mass and damping, packed into band storage."""

    def __init__(self) -> None:
        self.rows: list[np.ndarray] = []
        self.cols: list[np.ndarray] = []
        self.vals = {"k": [], "m": [], "c": []}

    def add(self, rows, cols, *, k=0.0, m=0.0, c=0.0) -> None:
        rows, cols = np.broadcast_arrays(np.asarray(rows), np.asarray(cols))
        self.rows.append(rows.ravel())
        self.cols.append(cols.ravel())
        for key, v in (("k", k), ("m", m), ("c", c)):
            self.vals[key].append(np.broadcast_to(np.asarray(v), rows.shape).ravel())

    def coupling(self, a, b, *, k=0.0, c=0.0) -> None:
        """Spring-dashpots between the DOF sets ``a`` and ``b`` (index arrays (..., n)), with
        (n, n) matrices ``k`` and ``c`` (or scalars): ``[[k, −k], [−k, k]]`` on ``(a, b)``."""
        for r, cc, sign in ((a, a, 1.0), (b, b, 1.0), (a, b, -1.0), (b, a, -1.0)):
            self.add(r[..., :, None], cc[..., None, :], k=sign * k, c=sign * c)

    def banded(self, n: int) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
        """Half bandwidth and the (2·bw + 1, n) band arrays of K, M and C."""
        rows, cols = np.concatenate(self.rows), np.concatenate(self.cols)
        bw = int(np.max(np.abs(rows - cols)))
        out = []
        for key, dtype in (("k", complex), ("m", float), ("c", float)):
            ab = np.zeros((2 * bw + 1, n), dtype=dtype)
            np.add.at(ab, (bw + rows - cols, cols), np.concatenate(self.vals[key]))
            out.append(ab)
        return (bw, *out)


class DirectRail:
    """Banded finite-element model of a long finite rail for one load cell.

    Parameters
    ----------
    track : track parameters (discrete or continuous support, one or two layers).
    spans : spans modelled on each side of the load's cell.
    elements_per_span : quadratic elements per span (nodes every ``L / (2·n)``).
    absorbing_spans : spans at each end with rising damping; 0 disables.
    absorbing_eta : loss factor added at the very ends.
    support_changes : ``{j: {field: value}}`` as in `receptance.receptance`: the support at
        ``z = j·L`` is assembled with these fields (a zero fastener stiffness leaves the
        rail free there, a zero ballast stiffness leaves the sleeper hanging on its pad);
        it must lie in the interior, outside the absorbing zones.

    DOFs: the rail's three per node of each plane (`beam.PLANE_DOFS` order), and after a
    supported node's, on a second layer, the two of its sleeper (or slab), under the rail's
    DOFs 0 and 2. ``dof0[n]`` is node n's first rail DOF, ``sleeper_dof0[n]`` its first
    sleeper DOF (−1 where it has none).
    """

    def __init__(
        self,
        track: Track,
        *,
        spans: int = 120,
        elements_per_span: int = 24,
        absorbing_spans: int = 40,
        absorbing_eta: float = 0.5,
        support_changes: object = None,
    ) -> None:
        if spans < 1 or elements_per_span < 1 or not 0 <= absorbing_spans < spans:
            raise ValueError(
                "need spans >= 1, elements_per_span >= 1, 0 <= absorbing_spans < spans"
            )
        self.track = track
        self.changes = check_support_changes(track, support_changes)
        if self.changes is not None:
            inner = spans - absorbing_spans
            far = [int(j) for j in self.changes.indices if abs(j) >= inner]
            if far:
                raise ValueError(
                    f"support_changes: supports {far} are outside the interior of this "
                    f"finite model (|j| < {inner}); give more spans"
                )
        self.ne = elements_per_span
        self.h = track.L / (2 * elements_per_span)
        n_el = (2 * spans + 1) * elements_per_span
        self.z0 = -spans * track.L
        self.n_nodes = 2 * n_el + 1
        self.nodes = self.z0 + self.h * np.arange(self.n_nodes)
        length = self.nodes[-1] - self.nodes[0]
        # Element loss factors: uniform inside, quadratic ramp in the absorbing zones.
        mid = self.z0 + (np.arange(n_el) + 0.5) * 2 * self.h
        zone = absorbing_spans * track.L
        depth = np.maximum(
            0.0, np.maximum(self.nodes[0] + zone - mid, mid - (self.nodes[-1] - zone))
        )
        ramp = (depth / zone) ** 2 if zone > 0 else np.zeros(n_el)
        self.eta_el = track.eta + absorbing_eta * ramp
        self.length = length
        if track.support == "discrete":
            self.supported = np.flatnonzero(
                np.isclose(np.mod(self.nodes / track.L + 0.5, 1.0) - 0.5, 0.0, atol=1e-9)
            )
        else:
            self.supported = np.arange(self.n_nodes)
        extra = np.zeros(self.n_nodes, dtype=int)
        if track.has_second_layer:
            extra[self.supported] = 2
        size = 3 + extra
        self.dof0 = np.concatenate([[0], np.cumsum(size)[:-1]])
        self.sleeper_dof0 = np.where(extra > 0, self.dof0 + 3, -1)
        self.n_dof = int(size.sum())
        self._planes = {p: self._assemble(p, n_el) for p in ("inplane", "outofplane")}

    def rail_dofs(self, nodes: np.ndarray) -> np.ndarray:
        """Indices (N, 3) of the rail DOFs of ``nodes``."""
        return self.dof0[np.asarray(nodes)][..., None] + np.arange(3)

    def _assemble(self, plane: str, n_el: int):
        """Half bandwidth and band arrays (K complex with the rail's loss factor, M, C)."""
        t = self.track
        B0, C, M = _plane_model(t, plane)
        Ke, Me = _element(B0, C, M, 2 * self.h)
        parts = _Triplets()
        elem = self.rail_dofs(2 * np.arange(n_el)[:, None] + np.arange(3)).reshape(n_el, 9)
        stiff = (1.0 + 1j * self.eta_el)[:, None, None]
        parts.add(elem[:, :, None], elem[:, None, :], k=Ke[None] * stiff, m=Me[None])
        layered = t.has_second_layer
        k_s, c_s = _fastener(t, plane)
        layer = _layer(t, plane, layered)
        if t.support == "discrete":
            rail = self.dof0[self.supported]
            # Per support: the track's values, and a changed support's own.
            values = [(k_s, c_s, layer)] * rail.size
            if self.changes is not None:
                at = np.rint(self.nodes[self.supported] / t.L).astype(int)
                for j, fields in zip(self.changes.indices, self.changes.values(t), strict=True):
                    own = SimpleNamespace(**fields)
                    values[int(np.flatnonzero(at == j)[0])] = (
                        *_fastener(own, plane), _layer(own, plane, layered)
                    )  # fmt: skip
            for col, dof in enumerate((0, 2)):
                r = rail + dof
                k_c = np.array([v[0][col] for v in values])
                c_c = np.array([v[1][col] for v in values])
                if layer is None:
                    parts.add(r, r, k=k_c, c=c_c)
                    continue
                s_ = self.sleeper_dof0[self.supported] + col
                parts.coupling(r[:, None], s_[:, None], k=k_c[:, None, None], c=c_c[:, None, None])
                ms, kb, cb = (np.array([v[2][i][col] for v in values]) for i in range(3))
                parts.add(s_, s_, k=kb, m=ms, c=cb)
        else:
            # Continuous support: consistent (mass-like) matrices of the per-metre values
            # k/L and c/L (and, on a second layer, of the slab's m/L and the isolators'
            # k/L, c/L on the slab's own DOFs at every node).
            F3 = _line_mass(2 * self.h) / t.L
            nodes = 2 * np.arange(n_el)[:, None] + np.arange(3)  # (E, 3)
            for col, dof in enumerate((0, 2)):
                r = self.dof0[nodes] + dof
                if layer is None:
                    parts.add(r[:, :, None], r[:, None, :], k=F3 * k_s[col], c=F3 * c_s[col])
                    continue
                s_ = self.sleeper_dof0[nodes] + col
                parts.coupling(r, s_, k=F3 * k_s[col], c=F3 * c_s[col])
                ms, kb, cb = (v[col] for v in layer)
                parts.add(s_[:, :, None], s_[:, None, :], k=F3 * kb, m=F3 * ms, c=F3 * cb)
        return parts.banded(self.n_dof)

    def node_index(self, z: np.ndarray, name: str) -> np.ndarray:
        """Indices of the nodes at positions ``z``; positions off the mesh raise ValueError."""
        z = np.atleast_1d(np.asarray(z, dtype=float))
        idx = np.rint((z - self.z0) / self.h).astype(int)
        if (
            np.any(idx < 0)
            or np.any(idx >= self.n_nodes)
            or np.any(np.abs(self.nodes[np.clip(idx, 0, self.n_nodes - 1)] - z) > 1e-9)
        ):
            raise ValueError(
                f"{name} must lie on the mesh (multiples of {self.h:g} m within "
                f"[{self.nodes[0]:g}, {self.nodes[-1]:g}] m)"
            )
        return idx

    def receptances(
        self, freqs: np.ndarray, *, load: str, load_z: object, z: object
    ) -> dict[str, np.ndarray]:
        """Vertical and lateral rail-head receptances (m/N) for several load positions.

        Returns ``{"vertical": H, "lateral": H}`` with ``H[f, j, i]`` the response at
        ``z[i]`` to the unit ``load`` force at ``load_z[j]``; one factorisation per
        frequency and plane serves all load positions.
        """
        freqs = np.atleast_1d(np.asarray(freqs, dtype=float))
        src = self.node_index(load_z, "load_z")
        obs = self.node_index(z, "z")
        fl = railhead_vectors(self.track, load)
        out = {d: np.zeros((freqs.size, src.size, obs.size), dtype=complex) for d in DIRECTIONS}
        at_src, at_obs = self.rail_dofs(src), self.rail_dofs(obs)
        for plane in ("inplane", "outofplane"):
            if not np.any(fl[plane]):
                continue
            bw, kb, mb, cb = self._planes[plane]
            rhs = np.zeros((self.n_dof, src.size), dtype=complex)
            for j in range(src.size):
                rhs[at_src[j], j] = fl[plane]
            for i, f in enumerate(freqs):
                w = 2 * np.pi * f
                u = solve_banded(
                    (bw, bw),
                    kb + 1j * w * cb - w**2 * mb,
                    rhs,
                    overwrite_ab=True,
                    check_finite=False,
                )
                nodal = u[at_obs]  # (Z, 3, J)
                for d in DIRECTIONS:
                    fr = railhead_vectors(self.track, d)[plane]
                    out[d][i] += np.einsum("zdj,d->jz", nodal, fr)
        return out

    def receptance(
        self, freqs: np.ndarray, *, load: str, load_z: float, z: object, response: str
    ) -> np.ndarray:
        """Rail-head receptance (m/N), shape (F, Z); same meaning as `receptance.receptance`."""
        return self.receptances(freqs, load=load, load_z=load_z, z=z)[response][:, 0]



def richardson_receptances(
    track: Track,
    freqs: np.ndarray,
    *,
    load: str,
    load_z: object,
    z: object,
    meshes: tuple[int, int] = (16, 24),
    support_changes: object = None,
) -> dict[str, np.ndarray]:
    """`DirectRail.receptances` (m/N, same keys and shapes) with the mesh error removed.

    The quadratic elements' error falls as h⁴, so the receptances ``H_c`` and ``H_f`` of
    ``meshes`` = (coarse, fine) elements per span combine to
    ``(n_f⁴ H_f − n_c⁴ H_c) / (n_f⁴ − n_c⁴)`` (Richardson extrapolation), the reference the
    validation tests compare the periodic solver with. ``support_changes`` as in
    `DirectRail`.
    """
    coarse, fine = (int(n) for n in meshes)
    if not 0 < coarse < fine:
        raise ValueError(
            f"meshes must be (coarse, fine) elements per span, 0 < coarse < fine; got {meshes!r}"
        )
    res = {
        ne: DirectRail(track, elements_per_span=ne, support_changes=support_changes).receptances(
            freqs, load=load, load_z=load_z, z=z
        )
        for ne in (coarse, fine)
    }
    w_f, w_c = fine**4, coarse**4
    return {d: (w_f * res[fine][d] - w_c * res[coarse][d]) / (w_f - w_c) for d in res[fine]}


def cell_floquet_multipliers(
    track: Track, plane: str, freqs: object, *, elements_per_span: int = 24
) -> np.ndarray:
    """Floquet multipliers of one plane from the finite-element cell (Mead's transfer
    approach), an independent check of `periodic.floquet_multipliers`.

    One span of ``elements_per_span`` quadratic elements is condensed, at each frequency,
    to its dynamic stiffness ``S`` between the end nodes a and b. A fastener acts on node a.
    For a wave ``u_j = λ^j u`` at the fasteners, node j's equilibrium is
    ``(S_ba/λ + S_aa + S_bb + K_f + λ S_ab) u = 0``, a quadratic eigenproblem of size 3.
    Returns (F, 3) multipliers with ``|λ| < 1``, largest modulus first.
    """
    if track.support != "discrete":
        raise ValueError("Floquet multipliers need discrete supports")
    layer = _layer(track, plane, track.has_second_layer)
    freqs = np.atleast_1d(np.asarray(freqs, dtype=float))
    ne = int(elements_per_span)
    B0, C, M = _plane_model(track, plane)
    Ke, Me = _element(B0, C, M, track.L / ne)
    n = 3 * (2 * ne + 1)
    K = np.zeros((n, n))
    Mm = np.zeros((n, n))
    for e in range(ne):
        sl = slice(6 * e, 6 * e + 9)
        K[sl, sl] += Ke
        Mm[sl, sl] += Me
    k_s, c_s = _fastener(track, plane)
    ends = np.r_[0:3, n - 3 : n]
    inner = np.arange(3, n - 3)
    out = np.empty((freqs.size, 3), dtype=complex)
    for i, f in enumerate(freqs):
        w = 2 * np.pi * f
        D = K * (1 + 1j * track.eta) - w**2 * Mm
        S = D[np.ix_(ends, ends)] - D[np.ix_(ends, inner)] @ np.linalg.solve(
            D[np.ix_(inner, inner)], D[np.ix_(inner, ends)]
        )
        Saa, Sab, Sba, Sbb = S[:3, :3], S[:3, 3:], S[3:, :3], S[3:, 3:]
        kp = np.array([k_s[0] + 1j * w * c_s[0], k_s[1] + 1j * w * c_s[1]])
        if layer is not None:
            # The sleeper's two DOFs carry no other element: the Schur complement of its
            # block [[k_p, −k_p], [−k_p, k_p + k_b − ω²m]] leaves the rail's support.
            ms, kb, cb = (np.array(v) for v in layer)
            kp = kp - kp * kp / (kp + kb + 1j * w * cb - w**2 * ms)
        mid = Saa + Sbb + np.diag([kp[0], 0.0, kp[1]])
        # λ² S_ab + λ mid + S_ba = 0, linearised as a 6×6 generalised eigenproblem.
        A = np.block([[np.zeros((3, 3)), np.eye(3)], [-Sba, -mid]])
        B = np.block([[np.eye(3), np.zeros((3, 3))], [np.zeros((3, 3)), Sab]])
        lam = scipy.linalg.eigvals(A, B)
        lam = lam[np.abs(lam) < 1.0]
        out[i] = lam[np.argsort(-np.abs(lam))][:3]
    return out

class _MovingPointNewmark:
    """Out-of-plane finite elements of `DirectRail` stepped in time by Newmark's
    average-acceleration scheme, loaded by a vertical rail-head force at a moving point:
    the machinery of `rolling_wheel_history` and `moving_load_history`.

    The rail's hysteretic loss factor (and the absorbing zones' ramp) becomes
    stiffness-proportional viscous damping equal to it at ``reference_frequency`` (Hz);
    the fasteners' dampers are viscous already. Only the out-of-plane model is needed: a
    vertical rail-head force does not load the in-plane one (`railhead.railhead_vectors`).
    The force acts, and the displacement is read, through the quadratic shape functions of
    the element holding the point.
    """

    beta, gamma = 0.25, 0.5

    def __init__(self, track, *, step, reference_frequency, spans, elements_per_span,
                 absorbing_spans, path, support_changes=None):  # fmt: skip
        from scipy.sparse import dia_matrix
        from scipy.sparse.linalg import splu

        if track.support != "discrete":
            raise ValueError("the time-domain finite-element reference needs discrete supports")
        rail = DirectRail(
            track, spans=spans, elements_per_span=elements_per_span,
            absorbing_spans=absorbing_spans, support_changes=support_changes,
        )  # fmt: skip
        zone = (spans - absorbing_spans) * track.L
        if not (-zone < path[0] and path[1] < zone):
            raise ValueError(
                f"the load's path [{path[0]:g}, {path[1]:g}] m must lie inside the "
                f"non-absorbing part of the mesh (|z| < {zone:g} m)"
            )
        self.rail = rail
        bw, kb, mb, cb = rail._planes["outofplane"]
        self.n = n = kb.shape[1]
        offsets = bw - np.arange(2 * bw + 1)

        def band(ab):
            return dia_matrix((ab, offsets), shape=(n, n)).tocsc()

        self.K = band(kb.real)
        self.M = band(mb)
        self.C = band(cb) + band(kb.imag) / (2 * np.pi * reference_frequency)
        self.r = railhead_vectors(track, "vertical")["outofplane"]
        h = self.h = float(step)
        b, g = self.beta, self.gamma
        self.a = (1 / (b * h * h), g / (b * h), 1 / (b * h), 1 / (2 * b) - 1, g / b - 1,
                  h / 2 * (g / b - 2))  # fmt: skip
        self.lu = splu((self.K + self.a[0] * self.M + self.a[1] * self.C).tocsc())
        self.static_lu = splu(self.K)

    def coupling(self, z: float) -> tuple[np.ndarray, np.ndarray]:
        """DOF indices and weights ``b`` of the rail-head vertical displacement at z."""
        rail = self.rail
        e = int(np.clip((z - rail.z0) // (2 * rail.h), 0, (rail.n_nodes - 1) // 2 - 1))
        xi = (z - rail.z0 - 2 * rail.h * e) / (2 * rail.h)
        N, _ = _shape(xi, 2 * rail.h)
        idx = rail.rail_dofs(2 * e + np.arange(3))  # nodes 2e, 2e+1, 2e+2; 3 DOFs each
        return idx.ravel(), (N[:, None] * self.r[None, :]).ravel()

    def history_rhs(self, u, v, acc) -> np.ndarray:
        a0, a1, a2, a3, a4, a5 = self.a
        return self.M @ (a0 * u + a2 * v + a3 * acc) + self.C @ (a1 * u + a4 * v + a5 * acc)

    def advance(self, u, v, acc, u_new):
        """Newmark's velocity and acceleration at the new point."""
        a0, _, a2, a3, _, _ = self.a
        acc_new = a0 * (u_new - u) - a2 * v - a3 * acc
        v_new = v + self.h * ((1 - self.gamma) * acc + self.gamma * acc_new)
        return u_new, v_new, acc_new


def moving_load_history(
    track: Track,
    *,
    speed: float,
    z_start: float,
    duration: float,
    step: float,
    force,
    reference_frequency: float = 100.0,
    spans: int = 60,
    elements_per_span: int = 8,
    absorbing_spans: int = 15,
    support_changes: object = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The rail-head vertical displacement (m) under a vertical force ``force(t)`` (N, a
    function of the time in s, positive down) moving at ``speed`` (m/s) from ``z_start``
    (m), by direct finite elements stepped in time from rest (`_MovingPointNewmark`): the
    time-domain superposition of the moving load, an independent reference for the
    moving-load harmonics. ``support_changes`` as in `DirectRail`. Returns ``(t, u)`` (s,
    m)."""
    fe = _MovingPointNewmark(
        track, step=step, reference_frequency=reference_frequency, spans=spans,
        elements_per_span=elements_per_span, absorbing_spans=absorbing_spans,
        path=(z_start, z_start + speed * duration), support_changes=support_changes,
    )  # fmt: skip
    steps = int(round(duration / fe.h))
    u = np.zeros(fe.n)
    v = np.zeros(fe.n)
    acc = np.zeros(fe.n)
    out = np.zeros(steps + 1)
    for k in range(1, steps + 1):
        tk = k * fe.h
        idx, b = fe.coupling(z_start + speed * tk)
        rhs = fe.history_rhs(u, v, acc)
        rhs[idx] += b * force(tk)
        u, v, acc = fe.advance(u, v, acc, fe.lu.solve(rhs))
        out[k] = b @ u[idx]
    return np.arange(steps + 1) * fe.h, out


def rolling_wheel_history(
    track: Track,
    *,
    speed: float,
    z_start: float,
    duration: float,
    step: float,
    wheel_mass: float,
    contact_stiffness: float,
    static_load: float,
    reference_frequency: float = 100.0,
    spans: int = 60,
    elements_per_span: int = 8,
    absorbing_spans: int = 15,
    support_changes: object = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Time history of the vertical contact force (N, wheel on rail, positive down) of a
    wheel rolling at ``speed`` (m/s) from ``z_start`` (m) over the discretely supported
    rail, by direct finite elements stepped in time: an independent reference for the
    rolling-contact model (it shares no code with `moving`, the fits or the FMUs).

    The wheel is a mass ``wheel_mass`` (kg) pressed down by the constant ``static_load``
    (N: its weight and the sprung load) on a linear contact spring ``contact_stiffness``
    (N/m, a linearised Hertz contact) to the rail-head point above the wheel's position,
    which moves along the elements (quadratic shape functions; the contact force is applied
    through the same functions). Only the out-of-plane model is needed: a vertical rail-head
    force does not load the in-plane one (`railhead.railhead_vectors`). The rail's
    hysteretic loss factor (and the absorbing zones' ramp) becomes stiffness-proportional
    viscous damping equal to it at ``reference_frequency`` (Hz); the fasteners' dampers are
    viscous already. Newmark's average-acceleration scheme (unconditionally stable, no
    numerical damping), the wheel and rail solved together at every step; the start is the
    static equilibrium of the wheel at ``z_start``. ``support_changes`` as in `DirectRail`
    (a failed fastener, a hanging sleeper under the wheel's path). Returns ``(t, F)`` (s,
    N).
    """
    fe = _MovingPointNewmark(
        track, step=step, reference_frequency=reference_frequency, spans=spans,
        elements_per_span=elements_per_span, absorbing_spans=absorbing_spans,
        path=(z_start, z_start + speed * duration), support_changes=support_changes,
    )  # fmt: skip
    a0 = fe.a[0]
    steps = int(round(duration / fe.h))
    # Static start: K u = b W, the wheel on its compressed spring.
    idx, b = fe.coupling(z_start)
    f = np.zeros(fe.n)
    f[idx] = b * static_load
    u = fe.static_lu.solve(f)
    v = np.zeros(fe.n)
    acc = np.zeros(fe.n)
    zw = b @ u[idx] + static_load / contact_stiffness
    zv = za = 0.0
    m_w, k_c = wheel_mass, contact_stiffness
    F = np.empty(steps + 1)
    F[0] = static_load
    for k in range(1, steps + 1):
        idx, b = fe.coupling(z_start + speed * k * fe.h)
        uR = fe.lu.solve(fe.history_rhs(u, v, acc))
        gb = np.zeros(fe.n)
        gb[idx] = b
        g = fe.lu.solve(gb)
        # The wheel's Newmark equation, m a0 z = Rz - F, with the contact law solved
        # together: F = k_c (z - b·u), u = uR + g F.
        Rz = m_w * (a0 * zw + fe.a[2] * zv + fe.a[3] * za) + static_load
        Fk = k_c * (Rz / (m_w * a0) - b @ uR[idx]) / (1 + k_c / (m_w * a0) + k_c * (b @ g[idx]))
        u, v, acc = fe.advance(u, v, acc, uR + g * Fk)
        z_new = (Rz - Fk) / (m_w * a0)
        za_new = a0 * (z_new - zw) - fe.a[2] * zv - fe.a[3] * za
        zv = zv + fe.h * ((1 - fe.gamma) * za + fe.gamma * za_new)
        zw, za = z_new, za_new
        F[k] = Fk
    return np.arange(steps + 1) * fe.h, F
