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
    feedthrough                           then m lines of m numbers: D (m/N)
    crc32 <8 hex digits>                  CRC-32 (zlib) of every byte before this line

The model is ``H(s) = D + Σ_k W_k/(s − p_k)`` read as ``y = Re Σ_k W_k x_k + D u`` with
``ẋ_k = p_k x_k + u``: a complex pole pair of the fit appears once with ``W = 2R``, a real
pole with ``W = r`` (imaginary parts zero).

Rolling contacts (schema ``curvetrack-model/2``, `rolling_text`): the same records, where
``poles``/``weights`` hold harmonic 0 (all its poles, conjugates explicit, so ``Re`` changes
nothing), plus ``speed_m_per_s <v>``, per kept harmonic n ≥ 1, ``harmonic <n>`` followed
by its ``poles`` and ``weights`` blocks (complex transfer function, `rolling`), and
per computed harmonic n ≥ 0 ``correction <n>`` followed by m lines of m "<re> <im>" pairs:
the quasi-static correction C_n (m/N) applied to the forces the model starts under
(`curvetrack_core.harmonic_fit.static_corrections`). A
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


def model_text(fit: dict, build: dict) -> str:
    """The model file for the fitted model ``fit`` and the build description ``build``
    (``contacts_m``, ``R_m``, ``L_m``, ``track``)."""
    p, W, D = runtime_arrays(fit)
    lines = _header(SCHEMA, D.shape[0], build, int(build["order"]))
    lines += _pole_block(p, W)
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


def _pole_block(p: np.ndarray, W: np.ndarray) -> list[str]:
    m = W.shape[1]
    lines = [f"poles {p.size}"]
    lines += [f"{float(z.real)!r} {float(z.imag)!r}" for z in p]
    lines.append("weights")
    for k in range(p.size):
        for i in range(m):
            lines.append(" ".join(f"{float(w.real)!r} {float(w.imag)!r}" for w in W[k, i]))
    return lines


def sealed(lines: list[str]) -> str:
    """``lines`` as a sealed text file: joined, then the ``crc32`` line of the CRC-32
    (zlib) of every byte before it (read back by ``native/sealed_file.c``)."""
    body = "\n".join(lines) + "\n"
    return body + f"crc32 {zlib.crc32(body.encode('ascii')):08x}\n"


def rolling_text(parts: list, build: dict, speed: float, corrections: list = ()) -> str:
    """The model file of rolling contacts: ``parts`` ``[(n, poles, residues), ...]`` with
    n = 0 first (`rolling`), the build description as for `model_text`, the speed
    (m/s) and the quasi-static ``corrections`` ``[(n, C_n), ...]``."""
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
        lines += [" ".join(f"{float(c.real)!r} {float(c.imag)!r}" for c in row) for row in C]
    return sealed(lines)


def read_model(text: str) -> dict:
    """Parse and verify a model file; returns ``channels`` (m), ``contacts_m``,
    ``radius_m``, ``fastener_spacing_m``, ``fit_order``, ``track`` (dict of strings),
    ``support_changes`` (``{"j": {field: value}}``, empty for the periodic track),
    ``poles`` (K,), ``weights`` (K, m, m) and ``D`` (m, m)."""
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
            elif key == "speed_m_per_s" and lines[0] == ROLLING_SCHEMA:
                out["speed_m_per_s"] = float(rest)
            elif key == "correction" and lines[0] == ROLLING_SCHEMA:
                m = out["channels"]
                vals = np.array([[float(v) for v in next(it).split()] for _ in range(m)])
                C = vals[:, 0::2] + 1j * vals[:, 1::2]
                if C.shape != (m, m):
                    raise ModelError("model file: a correction block is not m x m")
                out.setdefault("corrections", []).append((int(rest), C))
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
    if lines[0] == ROLLING_SCHEMA:
        _check_rolling(out)
    return out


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
