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
    poles <K>                             then K lines "<re> <im>" (rad/s)
    weights                               then K·m lines: for pole k, row i: "<re> <im>"
                                          for each column j of W_k[i, j]
    feedthrough                           then m lines of m numbers: D (m/N)
    crc32 <8 hex digits>                  CRC-32 (zlib) of every byte before this line

The model is ``H(s) = D + Σ_k W_k/(s − p_k)`` read as ``y = Re Σ_k W_k x_k + D u`` with
``ẋ_k = p_k x_k + u``: a complex pole pair of the fit appears once with ``W = 2R``, a real
pole with ``W = r`` (imaginary parts zero). A file that fails its checksum, is truncated
or has inconsistent counts is refused with `ModelError` naming the problem.
"""

from __future__ import annotations

import math
import zlib

import numpy as np

SCHEMA = "curvetrack-model/1"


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
    m = D.shape[0]
    lines = [
        SCHEMA,
        f"channels {m}",
        "contacts " + " ".join(repr(float(z)) for z in build["contacts_m"]),
        f"radius_m {float(build['R_m'])!r}",
        f"fastener_spacing_m {float(build['L_m'])!r}",
        f"fit_order {int(build['order'])}",
    ]
    lines += [
        f"track {k} {v}" if isinstance(v, str) else f"track {k} {float(v)!r}"
        for k, v in build["track"].items()
    ]
    lines.append(f"poles {p.size}")
    lines += [f"{float(z.real)!r} {float(z.imag)!r}" for z in p]
    lines.append("weights")
    for k in range(p.size):
        for i in range(m):
            lines.append(" ".join(f"{float(w.real)!r} {float(w.imag)!r}" for w in W[k, i]))
    lines.append("feedthrough")
    lines += [" ".join(repr(float(v)) for v in row) for row in D]
    body = "\n".join(lines) + "\n"
    return body + f"crc32 {zlib.crc32(body.encode('ascii')):08x}\n"


def read_model(text: str) -> dict:
    """Parse and verify a model file; returns ``channels`` (m), ``contacts_m``,
    ``radius_m``, ``fastener_spacing_m``, ``fit_order``, ``track`` (dict of strings),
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
    if not lines or lines[0] != SCHEMA:
        raise ModelError(f"model schema must be {SCHEMA!r}")
    out: dict = {"track": {}}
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
            elif key == "poles":
                K = int(rest)
                rows = [next(it).split() for _ in range(K)]
                out["poles"] = np.array([float(a) + 1j * float(b) for a, b in rows])
            elif key == "weights":
                m, K = out["channels"], out["poles"].size
                vals = np.array([[float(v) for v in next(it).split()] for _ in range(K * m)])
                out["weights"] = (vals[:, 0::2] + 1j * vals[:, 1::2]).reshape(K, m, m)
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
    return out
