"""The model file of the CurvedTrack FMU, read by both runtimes (Python and native C).

Standard library and numpy only: this module runs inside the pythonfmu FMU, and the C
runtime (``native/curvetrack_model.c``) parses the same text. Schema
``curvetrack-model/1``, ASCII, one record per line, numbers in shortest round-trip form::

    curvetrack-model/1
    channels <m>                          force/displacement channels (2 per contact)
    contacts <z_1> ... <z_n>              contact positions, m from a fastener
    radius_m <R>                          1e300 for a straight track
    fastener_spacing_m <L>
    fit_order <number of poles>
    track <field> <value>                 one line per Track field (the build; not read
                                          by the runtimes)
    support_change <j> <field> <value>    per changed field of a changed support (the
                                          support at z = j·L; the table the model was
                                          fitted to; for the record, like track)
    poles <K>                             then K lines "<re> <im>" (rad/s)
    weights                               then K·m lines: for pole k, row i: "<re> <im>"
                                          for each column j of W_k[i, j]
    state_basis                           then per pole k a line "<r_k>" (0..m) and r_k
                                          lines of m "<re> <im>" pairs: the rows of Q_k
                                          (`state_basis`; optional, for model exchange)
    feedthrough                           then m lines of m numbers: D (m/N)
    crc32 <8 hex digits>                  CRC-32 (zlib) of every byte before this line

The model is ``H(s) = D + Σ_k W_k/(s − p_k)`` read as ``y = Re Σ_k W_k x_k + D u`` with
``ẋ_k = p_k x_k + u``: a complex pole pair of the fit appears once with ``W = 2R``, a real
pole with ``W = r`` (imaginary parts zero).

Model exchange realises pole k with the ``r_k`` states ``z_k = Q_k x_k`` instead of the
m of ``x_k``: ``ż_k = p_k z_k + Q_k u`` and ``y = Re Σ_k W_k Q_kᴴ z_k``. Q_k's orthonormal
rows are W_k's leading right singular vectors, as many as the outputs need
(`state_basis`); co-simulation steps the full ``x_k``.

Rolling contacts (schema ``curvetrack-model/2``, `rolling_text`): the same records, where
``poles``/``weights`` hold harmonic 0 (all its poles, conjugates explicit, so ``Re`` changes
nothing), plus ``speed_m_per_s <v>``, per kept harmonic n ≥ 1, ``harmonic <n>`` followed
by its ``poles`` and ``weights`` blocks (complex transfer function, `rolling`), and
per computed harmonic n ≥ 0 ``correction <n>`` followed by m lines of m "<re> <im>" pairs:
the quasi-static correction C_n (m/N) applied to the forces the model starts under
(`curvetrack_core.harmonic_fit.static_corrections`). Rolling contacts over changed
supports add the ``changed_supports`` block of `supports_lines` (`local`). A
runtime that knows only schema 1 refuses such a file by its first line.

A file that fails its checksum, is truncated or has inconsistent counts is refused with
`ModelError` naming the problem.
"""

from __future__ import annotations

import math
import zlib

import numpy as np

SCHEMA = "curvetrack-model/1"
ROLLING_SCHEMA = "curvetrack-model/2"


class ModelError(ValueError):
    """The model file is missing, malformed or fails its checksum."""


def runtime_arrays(fit: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Poles ``p`` (K,), weights ``W`` (K, m, m) and ``D`` (m, m) of a fitted model in the
    dict form of `curvetrack_core.rational.RationalModel.to_dict`."""
    m = len(fit["channels"])
    pc = np.asarray(fit["poles"], dtype=float).reshape(-1, 2)
    rc = np.asarray(fit["residues"], dtype=float).reshape(-1, m, m, 2)
    q = np.asarray(fit["real_poles"], dtype=float).reshape(-1)
    r = np.asarray(fit["real_residues"], dtype=float).reshape(-1, m, m)
    p = np.concatenate([pc[:, 0] + 1j * pc[:, 1], q.astype(complex)])
    W = np.concatenate([2 * (rc[..., 0] + 1j * rc[..., 1]), r.astype(complex)])
    return p, W, np.asarray(fit["D"], dtype=float).reshape(m, m)


#: Default `state_basis` tolerances: the model-exchange realisation's largest deviation
#: from the fit over frequency, as a fraction of the fit's point scale (0.3 %: a third of
#: the fit's own 1 % criterion), and at zero frequency, as a fraction of the largest static
#: compliance. The static one is tighter because wheel loads are static preloads ~10x the
#: dynamic forces: 1e-4 of the static deflection is then ~1e-3 of a dynamic response.
#: Fewer states matter to hosts whose solvers build the Jacobian by finite differences (a
#: right-hand side per state) and factor it densely, as fmpy's CVode does.
STATE_BASIS_TOL = 3e-3
STATE_BASIS_STATIC_TOL = 1e-4
#: Orthonormality the readers require of a state basis (|Q Qᴴ - I| elementwise).
BASIS_ORTHONORMAL = 1e-9


def transfer(p: np.ndarray, W: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``H(iω)`` (n_ω, m, m) of ``y = Re Σ W_k x_k``, ``ẋ_k = p_k x_k + u`` (complex poles
    once, real poles with real W), at ω (rad/s)."""
    s = 1j * np.asarray(w, dtype=float)[:, None]
    cplx = p.imag != 0
    H = 0.5 * np.einsum("kij,fk->fij", W[cplx], 1.0 / (s - p[cplx]))
    H += 0.5 * np.einsum("kij,fk->fij", W[cplx].conj(), 1.0 / (s - p[cplx].conj()))
    return H + np.einsum("kij,fk->fij", W[~cplx].real, 1.0 / (s - p[~cplx].real))


def basis_grid(p: np.ndarray) -> np.ndarray:
    """The frequencies (rad/s) `state_basis` checks: 0, every pole's |Im p|, and 400
    log-spaced from 1e-2 min |p| to 2 max |p|."""
    a = np.abs(p)
    return np.concatenate([[0.0], np.abs(p.imag), np.geomspace(1e-2 * a.min(), 2 * a.max(), 400)])


def state_basis(
    p: np.ndarray,
    W: np.ndarray,
    tol: float = STATE_BASIS_TOL,
    static_tol: float = STATE_BASIS_STATIC_TOL,
) -> list[np.ndarray]:
    """Per pole k of a stationary model (``poles`` (K,), ``weights`` (K, m, m) as in the
    model file), the rows Q_k (r_k, m) of W_k's right singular vectors that model exchange
    keeps: the realisation ``y = Re Σ W_k Q_kᴴ z_k`` stays within ``tol`` × the full
    model's point scale (max |H_ii|) on `basis_grid` and within ``static_tol`` × its
    largest static compliance at zero frequency.

    A singular direction σ v of W_k adds the rank-one term σ u vᴴ/(s − p_k) to the
    receptance (m/N): at most σ/|Re p_k| in frequency (σ/|p_k| for a real pole) and σ/|p_k|
    statically. The directions are tried in the order of those bounds over their
    tolerances, smallest first, and each is dropped if the dropped terms' sum still meets
    both tolerances. The model is the fit, so a direction whose whole effect is far below
    the fit's own error (1 % of the point scale) is a state the fit does not need. Real
    poles get real rows. ``tol`` and ``static_tol`` 0 keep every direction.
    """
    p = np.asarray(p, dtype=complex)
    W = np.asarray(W, dtype=complex)
    for name, v in (("tol", tol), ("static_tol", static_tol)):
        if not (np.isfinite(v) and 0 <= v < 1):
            raise ValueError(f"{name} must be in [0, 1), got {v!r}")
    K, m, _ = W.shape
    cplx = p.imag != 0
    w = basis_grid(p)
    H = transfer(p, W, w)
    limit = tol * np.abs(H[:, np.arange(m), np.arange(m)]).max()
    static_limit = static_tol * np.abs(H[0]).max()
    rows, order = [], []
    for k in range(K):
        _, sv, Vh = np.linalg.svd(W[k] if cplx[k] else W[k].real)
        rows.append(Vh)
        peak = 1.0 / abs(p[k].real) if cplx[k] else 1.0 / abs(p[k])
        for j in range(m):
            ratio = max(peak / max(limit, 1e-300), 1.0 / (abs(p[k]) * max(static_limit, 1e-300)))
            order.append((float(sv[j] * ratio), k, j))
    order.sort()
    dropped = np.zeros_like(H)
    keep = np.ones((K, m), dtype=bool)
    for _, k, j in order:
        v = rows[k][j]
        trial = dropped + transfer(p[k : k + 1], (W[k] @ np.outer(v.conj(), v))[None], w)
        if np.abs(trial).max() <= limit and np.abs(trial[0]).max() <= static_limit:
            dropped = trial
            keep[k, j] = False
    return [rows[k][keep[k]] for k in range(K)]


def _basis_lines(Q: list[np.ndarray]) -> list[str]:
    """A ``state_basis`` record: per pole its rank, then its rows."""
    lines = ["state_basis"]
    for q in Q:
        lines.append(str(len(q)))
        lines += _rows(q) if len(q) else []
    return lines


def model_text(fit: dict, build: dict) -> str:
    """The model file for the fitted model ``fit`` and the build description ``build``
    (``contacts_m``, ``R_m``, ``L_m``, ``track``), with the model-exchange state basis of
    the default tolerances (`state_basis`)."""
    p, W, D = runtime_arrays(fit)
    lines = _header(SCHEMA, D.shape[0], build, int(build["order"]))
    lines += _pole_block(p, W)
    lines += _basis_lines(state_basis(p, W))
    lines.append("feedthrough")
    lines += [" ".join(repr(float(v)) for v in row) for row in D]
    return sealed(lines)


def _header(schema: str, m: int, build: dict, order: int) -> list[str]:
    """Schema, channels, contacts, radius, spacing, order and track lines."""
    lines = [
        schema,
        f"channels {m}",
        "contacts " + " ".join(repr(float(z)) for z in build["contacts_m"]),
        f"radius_m {float(build['R_m'])!r}",
        f"fastener_spacing_m {float(build['L_m'])!r}",
        f"fit_order {order}",
    ]
    lines += [
        f"track {k} {v}" if isinstance(v, str) else f"track {k} {float(v)!r}"
        for k, v in build["track"].items()
    ]
    return lines + [
        f"support_change {int(j)} {name} {float(v)!r}"
        for j, fields in (build.get("support_changes") or {}).items()
        for name, v in fields.items()
    ]


def _rows(a: np.ndarray) -> list[str]:
    """A complex array as lines of "<re> <im>" pairs, one line per last-axis row."""
    a = np.asarray(a, dtype=complex)
    return [
        " ".join(f"{float(v.real)!r} {float(v.imag)!r}" for v in row)
        for row in a.reshape(-1, a.shape[-1])
    ]


def _pole_lines(p: np.ndarray) -> list[str]:
    """A ``poles`` record and its lines "<re> <im>"."""
    p = np.asarray(p, dtype=complex).reshape(-1)
    return [f"poles {p.size}"] + _rows(p[:, None])


def _pole_block(p: np.ndarray, W: np.ndarray) -> list[str]:
    """A ``poles`` record and its ``weights`` (K, m, m), a line per pole and row."""
    return _pole_lines(p) + ["weights"] + _rows(W)


def sealed(lines: list[str]) -> str:
    """``lines`` as a sealed text file: joined, then the ``crc32`` line of the CRC-32
    (zlib) of every byte before it (read back by ``native/sealed_file.c``)."""
    body = "\n".join(lines) + "\n"
    return body + f"crc32 {zlib.crc32(body.encode('ascii')):08x}\n"


def rolling_text(
    parts: list, build: dict, speed: float, corrections: list = (), supports: dict | None = None
) -> str:
    """The model file of rolling contacts: ``parts`` ``[(n, poles, residues), ...]`` with
    n = 0 first (`rolling`), the build description as for `model_text`, the speed
    (m/s), the quasi-static ``corrections`` ``[(n, C_n), ...]`` and the changed supports'
    model (`supports_lines`; None for the periodic track)."""
    if not parts or parts[0][0] != 0:
        raise ValueError("parts must start with harmonic 0")
    m = np.asarray(parts[0][2]).shape[1]
    lines = _header(ROLLING_SCHEMA, m, build, sum(int(np.size(p)) for _, p, _ in parts))
    lines.append(f"speed_m_per_s {float(speed)!r}")
    lines += _pole_block(np.asarray(parts[0][1]), np.asarray(parts[0][2]))
    lines.append("feedthrough")
    lines += [" ".join("0.0" for _ in range(m)) for _ in range(m)]
    for n, poles, residues in parts[1:]:
        lines.append(f"harmonic {int(n)}")
        lines += _pole_block(np.asarray(poles), np.asarray(residues))
    for n, C in corrections:
        lines.append(f"correction {int(n)}")
        lines += _rows(C)
    if supports:
        lines += supports_lines(supports)
    return sealed(lines)


def _numbers(line: str, n: int) -> np.ndarray:
    vals = np.array([float(v) for v in line.split()])
    if vals.size != 2 * n:
        raise ModelError(f"model file: a changed-supports row has {vals.size} numbers, not {2 * n}")
    return vals[0::2] + 1j * vals[1::2]


def supports_lines(sup: dict) -> list[str]:
    """The changed supports' block of a rolling model file (`local`)::

        changed_supports <n> <kinds> <X> <xi0> <dxi>   n changed DOFs, the fit's grid (m)
        support_channel <j> <kind> <name> <a0> <a1> <new_a0> <new_a1>     n lines
        poles <K>, K lines; then K·kinds·2 lines of X pairs: the moving ↔ fixed weights
        poles, weights, feedthrough of the fixed ↔ fixed receptance (n × n), as above
        poles, weights of ΔK's sleeper part; poles, weights of the new supports' (n × n)

    ``sup``: ``channels`` [{j, kind, name}], ``grid`` (xi0, dxi), ``transfer_poles`` (K,),
    ``transfer_weights`` (K, kinds, 2, X), ``receptance`` {poles, weights, D} and
    ``dynamics`` {a0, a1, new_a0, new_a1, poles, W, new_poles, new_W}."""
    W = np.asarray(sup["transfer_weights"])
    K, kinds, _, X = W.shape
    ch, dyn = sup["channels"], sup["dynamics"]
    xi0, dxi = sup["grid"]
    lines = [f"changed_supports {len(ch)} {kinds} {X} {float(xi0)!r} {float(dxi)!r}"]
    for i, c in enumerate(ch):
        nums = " ".join(repr(float(dyn[k][i])) for k in ("a0", "a1", "new_a0", "new_a1"))
        lines.append(f"support_channel {int(c['j'])} {int(c['kind'])} {c['name']} {nums}")
    lines += _pole_lines(sup["transfer_poles"])
    lines += _rows(W)
    rec = sup["receptance"]
    lines += _pole_block(np.asarray(rec["poles"]), np.asarray(rec["weights"]))
    lines += _rows(np.asarray(rec["D"], dtype=complex))
    lines += _pole_block(np.asarray(dyn["poles"]), np.asarray(dyn["W"]))
    lines += _pole_block(np.asarray(dyn["new_poles"]), np.asarray(dyn["new_W"]))
    return lines


def _read_poles(it, n: int | None) -> tuple[np.ndarray, np.ndarray | None]:
    """A "poles K" block (and its "weights" block of (K, n, n) when ``n`` is given)."""
    key, _, rest = next(it).partition(" ")
    if key != "poles":
        raise ModelError(f"model file: changed supports: expected a poles record, got {key!r}")
    K = int(rest)
    p = np.array([complex(*map(float, next(it).split())) for _ in range(K)]).reshape(K)
    if n is None:
        return p, None
    if next(it) != "weights":
        raise ModelError("model file: changed supports: expected a weights record")
    W = np.array([_numbers(next(it), n) for _ in range(K * n)]).reshape(K, n, n)
    return p, W


def _read_supports(rest: str, it) -> dict:
    """The block of `supports_lines` after its first record's ``rest``."""
    n, kinds, X, xi0, dxi = rest.split()
    n, kinds, X = int(n), int(kinds), int(X)
    ch, dyn = [], {k: [] for k in ("a0", "a1", "new_a0", "new_a1")}
    for _ in range(n):
        key, j, kind, name, *nums = next(it).split()
        if key != "support_channel" or len(nums) != 4 or not 0 <= int(kind) < kinds:
            raise ModelError("model file: malformed support_channel record")
        ch.append({"j": int(j), "kind": int(kind), "name": name})
        for k, v in zip(("a0", "a1", "new_a0", "new_a1"), nums, strict=True):
            dyn[k].append(float(v))
    p, _ = _read_poles(it, None)
    W = np.array([_numbers(next(it), X) for _ in range(p.size * kinds * 2)])
    out = {
        "channels": ch,
        "grid": (float(xi0), float(dxi)),
        "transfer_poles": p,
        "transfer_weights": W.reshape(p.size, kinds, 2, X),
    }
    rp, rW = _read_poles(it, n)
    D = np.array([_numbers(next(it), n) for _ in range(n)]).real.reshape(n, n)
    out["receptance"] = {"poles": rp, "weights": rW, "D": D}
    dyn = {k: np.array(v) for k, v in dyn.items()}
    dyn["poles"], dyn["W"] = _read_poles(it, n)
    dyn["new_poles"], dyn["new_W"] = _read_poles(it, n)
    out["dynamics"] = dyn
    arrays = [out["transfer_poles"], out["transfer_weights"], rp, rW, D, *dyn.values()]
    if not all(np.all(np.isfinite(a)) for a in arrays):
        raise ModelError("model file: the changed supports' model is not finite")
    poles = [out["transfer_poles"], rp, dyn["poles"], dyn["new_poles"]]
    if any(np.any(q.real >= 0) for q in poles) or not float(dxi) > 0:
        raise ModelError("model file: the changed supports' model is not stable")
    return out


def read_model(text: str) -> dict:
    """Parse and verify a model file; returns ``channels`` (m), ``contacts_m``,
    ``radius_m``, ``fastener_spacing_m``, ``fit_order``, ``track`` (dict of strings),
    ``support_changes`` (``{"j": {field: value}}``, empty for the periodic track),
    ``poles`` (K,), ``weights`` (K, m, m), ``D`` (m, m) and, when the file has one,
    ``state_basis`` (K arrays (r_k, m))."""
    head, sep, tail = text.rpartition("crc32 ")
    if not sep or not head.endswith("\n"):
        raise ModelError("model file has no crc32 line (truncated?)")
    try:
        crc = int(tail.strip(), 16)
    except ValueError:
        raise ModelError("model file's crc32 line is malformed") from None
    if zlib.crc32(head.encode("ascii", errors="replace")) != crc:
        raise ModelError("model checksum mismatch: the resource file is corrupted or edited")
    lines = head.splitlines()
    if not lines or lines[0] not in (SCHEMA, ROLLING_SCHEMA):
        raise ModelError(f"model schema must be {SCHEMA!r} or {ROLLING_SCHEMA!r}")
    out: dict = {"track": {}, "support_changes": {}}
    harmonic = None  # the harmonic whose blocks follow (rolling files)
    it = iter(lines[1:])
    try:
        for line in it:
            key, _, rest = line.partition(" ")
            if key == "channels":
                out["channels"] = int(rest)
            elif key == "contacts":
                out["contacts_m"] = [float(v) for v in rest.split()]
            elif key in ("radius_m", "fastener_spacing_m"):
                out[key] = float(rest)
            elif key == "fit_order":
                out[key] = int(rest)
            elif key == "track":
                name, _, value = rest.partition(" ")
                out["track"][name] = value
            elif key == "support_change":
                j, name, value = rest.split(" ")
                out["support_changes"].setdefault(str(int(j)), {})[name] = float(value)
            elif key == "poles":
                K = int(rest)
                rows = [next(it).split() for _ in range(K)]
                poles = np.array([float(a) + 1j * float(b) for a, b in rows])
                if harmonic is None:
                    out["poles"] = poles
                else:
                    harmonic["poles"] = poles
            elif key == "weights":
                m = out["channels"]
                K = (out["poles"] if harmonic is None else harmonic["poles"]).size
                vals = np.array([[float(v) for v in next(it).split()] for _ in range(K * m)])
                W = (vals[:, 0::2] + 1j * vals[:, 1::2]).reshape(K, m, m)
                if harmonic is None:
                    out["weights"] = W
                else:
                    harmonic["weights"] = W
            elif key == "state_basis":
                m = out["channels"]
                target = out if harmonic is None else harmonic
                if "weights" not in target or "state_basis" in target:
                    raise ModelError(
                        "model file: a state_basis record before its weights, or twice"
                    )
                basis = []
                for _ in range(target["poles"].size):
                    r = int(next(it))
                    if not 0 <= r <= m:
                        raise ModelError(f"model file: a state basis rank {r} is not in 0..{m}")
                    vals = np.array(
                        [[float(v) for v in next(it).split()] for _ in range(r)], dtype=float
                    ).reshape(r, 2 * m)
                    basis.append(vals[:, 0::2] + 1j * vals[:, 1::2])
                target["state_basis"] = basis
            elif key == "speed_m_per_s" and lines[0] == ROLLING_SCHEMA:
                out["speed_m_per_s"] = float(rest)
            elif key == "correction" and lines[0] == ROLLING_SCHEMA:
                m = out["channels"]
                vals = np.array([[float(v) for v in next(it).split()] for _ in range(m)])
                C = vals[:, 0::2] + 1j * vals[:, 1::2]
                if C.shape != (m, m):
                    raise ModelError("model file: a correction block is not m x m")
                out.setdefault("corrections", []).append((int(rest), C))
            elif key == "changed_supports" and lines[0] == ROLLING_SCHEMA:
                out["changed_supports"] = _read_supports(rest, it)
            elif key == "harmonic" and lines[0] == ROLLING_SCHEMA:
                harmonic = {"n": int(rest)}
                out.setdefault("harmonics", []).append(harmonic)
            elif key == "feedthrough":
                m = out["channels"]
                out["D"] = np.array([[float(v) for v in next(it).split()] for _ in range(m)])
            else:
                raise ModelError(f"model file: unknown record {key!r}")
    except (StopIteration, ValueError, KeyError) as exc:
        if isinstance(exc, ModelError):
            raise
        raise ModelError(f"model file is malformed: {exc!r}") from None
    for key in ("channels", "contacts_m", "poles", "weights", "D"):
        if key not in out:
            raise ModelError(f"model file lacks the {key!r} record")
    m, p, W, D = out["channels"], out["poles"], out["weights"], out["D"]
    if 2 * len(out["contacts_m"]) != m or W.shape != (p.size, m, m) or D.shape != (m, m):
        raise ModelError("model arrays have inconsistent shapes")
    if not all(np.all(np.isfinite(a)) for a in (p, W, D)):
        raise ModelError("model contains NaN or infinite values")
    if np.any(p.real >= 0):
        raise ModelError("model has poles with Re p >= 0 (unstable)")
    if not math.isfinite(out.get("radius_m", 0.0)):
        raise ModelError("model radius is not finite")
    for part in [out] + out.get("harmonics", []):
        if "state_basis" in part:
            _check_basis(part["poles"], part["state_basis"])
    if lines[0] == ROLLING_SCHEMA:
        _check_rolling(out)
    return out


def _check_basis(p: np.ndarray, Q: list[np.ndarray]) -> None:
    """A state basis as the readers require it: finite orthonormal rows, real for a real
    pole (its state is real)."""
    for k, q in enumerate(Q):
        if not np.all(np.isfinite(q)):
            raise ModelError(f"model file: the state basis of pole {k + 1} is not finite")
        if np.abs(q @ q.conj().T - np.eye(len(q))).max(initial=0.0) > BASIS_ORTHONORMAL:
            raise ModelError(f"model file: the state basis of pole {k + 1} is not orthonormal")
        if p[k].imag == 0 and np.any(q.imag != 0):
            raise ModelError(f"model file: the state basis of real pole {k + 1} is not real")


def track_parameters(model: dict) -> list[tuple[str, float]]:
    """The numeric, finite ``track`` records of a model file (`read_model`), in file order:
    the build's Track fields that both runtimes declare as calculated parameters
    ``track_<field>`` (the C runtime reads the same records by the same rule)."""
    out = []
    for name, text in model["track"].items():
        try:
            value = float(text)
        except ValueError:
            continue  # a text field (support)
        if math.isfinite(value):
            out.append((name, value))
    return out


def _check_rolling(out: dict) -> None:
    v = out.get("speed_m_per_s")
    if v is None or not (math.isfinite(v) and v > 0):
        raise ModelError("rolling model file needs a finite speed_m_per_s > 0")
    m = out["channels"]
    orders = []
    for h in out.get("harmonics", []):
        p, W = h.get("poles"), h.get("weights")
        if p is None or W is None or W.shape != (p.size, m, m):
            raise ModelError(f"harmonic {h['n']} has no or inconsistent poles/weights")
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(W))) or np.any(p.real >= 0):
            raise ModelError(f"harmonic {h['n']} is not finite and stable")
        orders.append(h["n"])
    if len(set(orders)) != len(orders) or any(n < 1 for n in orders):
        raise ModelError(f"harmonic orders must be distinct and >= 1, got {orders}")
