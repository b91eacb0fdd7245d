"""Receptance tables: the frequency response between wheel–rail contact points, on disk.

A `ReceptanceTable` holds the full rail-head receptance matrix ``H(f)`` (m/N) between n
contact points, rows and columns ordered ``[vertical_1, lateral_1, vertical_2, ...]``
(vertical at A positive downward, lateral at B positive outward), the static compliance
``H(0)``, the track parameters and the contact positions. It can carry a fitted
time-domain model (`rational`) as a JSON-compatible dict.

File format (``.npz``, written by `ReceptanceTable.save`)
----------------------------------------------------------
A NumPy ``.npz`` archive with the arrays

* ``freqs_Hz`` (F,) float64,
* ``H_m_per_N`` (F, 2n, 2n) complex128,
* ``static_m_per_N`` (2n, 2n) float64,
* ``contacts_m`` (n,) float64,

and ``metadata``, a UTF-8 JSON string with ``schema`` (``"curvetrack-table/1"``),
``units``, ``channels`` (channel names in order), ``track`` (the Track fields),
``fit`` (the fitted model or null), ``support_changes`` (``{"j": {field: value}}``, the
supports that differ from the track's, `supports`; absent for the periodic track) and
``sha256``: the SHA-256 of the four arrays' bytes (in the order above, C order,
little-endian) followed by the canonical JSON of ``fit`` and, when there are any, of
``support_changes``.
`load` checks the schema, the shapes and the checksum and raises ValueError on any
mismatch, so a truncated or edited file is never used silently.
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .arguments import count
from .channels import channel_names
from .csvfile import csv_text, track_lines, write_atomic
from .params import Track
from .receptance import check_freqs, check_positions, receptance_matrix, static_receptance_matrix
from .supports import check_support_changes, refuse_support_changes

SCHEMA = "curvetrack-table/1"
UNITS = {"freqs": "Hz", "H": "m/N", "static": "m/N", "contacts": "m"}

#: Default table grid: 20 Hz to 6 kHz, 1000 points per decade (0.23 % steps). The lower
#: limit is the rational fit's lowest fitted frequency (`rational.DEFAULT_F_FIT_MIN`).
DEFAULT_FMIN = 20.0
DEFAULT_FMAX = 6000.0
DEFAULT_POINTS_PER_DECADE = 1000


def lowest_frequency(track: Track) -> float:
    """The default table's (and fit's) lowest frequency for ``track`` (Hz): 20 Hz, or half
    its second layer's lowest frequency (`Track.layer_frequency`) where that is lower, so
    that a floating slab's resonance near 12 Hz is in the table and fitted with the half
    octave below it (the ballasted preset's 71 Hz ballast frequency leaves 20 Hz)."""
    return min(DEFAULT_FMIN, track.layer_frequency / 2.0)


def default_freqs(
    fmin: float = DEFAULT_FMIN,
    fmax: float = DEFAULT_FMAX,
    points_per_decade: int = DEFAULT_POINTS_PER_DECADE,
) -> np.ndarray:
    """Log-spaced table frequencies (Hz).

    `build_table` refines this grid around the resonance peaks.
    """
    ends = check_freqs([fmin, fmax], name="table range")  # in the solver's band, finite
    if not ends[0] < ends[1]:
        raise ValueError(f"table range must satisfy fmin < fmax Hz, got {fmin}, {fmax}")
    per_decade = count(points_per_decade, "points_per_decade", 1, 10_000)
    n = int(np.ceil(per_decade * np.log10(fmax / fmin))) + 1
    return np.geomspace(fmin, fmax, n)


@dataclass(frozen=True)
class ReceptanceTable:
    """Receptance matrix between contact points (see the module docstring for layout)."""

    freqs: np.ndarray
    H: np.ndarray
    static: np.ndarray
    track: Track
    contacts: np.ndarray
    fit: dict | None = None
    support_changes: dict | None = None
    schema: str = SCHEMA
    units: dict = field(default_factory=lambda: dict(UNITS))

    @property
    def channels(self) -> list[str]:
        return channel_names(self.contacts.size)

    def checksum(self) -> str:
        """SHA-256 of the arrays and the fit, as stored in the file."""
        h = hashlib.sha256()
        for arr, dtype in (
            (self.freqs, "<f8"),
            (self.H, "<c16"),
            (self.static, "<f8"),
            (self.contacts, "<f8"),
        ):
            h.update(np.ascontiguousarray(arr, dtype=dtype).tobytes())
        h.update(json.dumps(self.fit, sort_keys=True).encode())
        if self.support_changes:
            h.update(json.dumps(self.support_changes, sort_keys=True).encode())
        return h.hexdigest()

    def with_fit(self, fit: dict) -> ReceptanceTable:
        """Copy of the table carrying the fitted model ``fit``."""
        return replace(self, fit=fit)

    def save(self, path: str | Path) -> Path:
        """Write the table (``.npz``, format in the module docstring) atomically (a
        temporary file, then a rename); returns the path."""
        path = Path(path)
        meta = {
            "schema": self.schema,
            "units": self.units,
            "channels": self.channels,
            "track": self.track.as_dict(),
            "fit": self.fit,
            **({"support_changes": self.support_changes} if self.support_changes else {}),
            "sha256": self.checksum(),
        }
        buf = io.BytesIO()
        np.savez(
            buf,
            freqs_Hz=self.freqs,
            H_m_per_N=self.H,
            static_m_per_N=self.static,
            contacts_m=self.contacts,
            metadata=np.array(json.dumps(meta)),
        )
        return write_atomic(path, buf.getvalue())

    @classmethod
    def load(cls, path: str | Path) -> ReceptanceTable:
        """Read a table written by `save`; a corrupted or mismatched file raises ValueError."""
        path = Path(path)
        if not path.exists():
            raise ValueError(f"receptance table {path} does not exist")
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {
                    k: data[k]
                    for k in ("freqs_Hz", "H_m_per_N", "static_m_per_N", "contacts_m", "metadata")
                }
        except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError) as exc:
            raise ValueError(
                f"receptance table {path} is unreadable or incomplete: {exc}"
            ) from None
        try:
            meta = json.loads(str(arrays["metadata"]))
        except json.JSONDecodeError as exc:
            raise ValueError(
                f"receptance table {path}: metadata is not valid JSON ({exc})"
            ) from None
        if meta.get("schema") != SCHEMA:
            raise ValueError(
                f"receptance table {path} has schema {meta.get('schema')!r}, expected {SCHEMA!r}"
            )
        f, H, S, c = (arrays[k] for k in ("freqs_Hz", "H_m_per_N", "static_m_per_N", "contacts_m"))
        m = 2 * c.size
        if f.ndim != 1 or H.shape != (f.size, m, m) or S.shape != (m, m):
            raise ValueError(
                f"receptance table {path}: array shapes {f.shape}, {H.shape}, {S.shape} do not "
                f"match {c.size} contacts"
            )
        table = cls(
            freqs=f,
            H=H,
            static=S,
            track=Track.from_mapping(meta["track"]),
            contacts=c,
            fit=meta.get("fit"),
            support_changes=meta.get("support_changes"),
        )
        if table.checksum() != meta.get("sha256"):
            raise ValueError(
                f"receptance table {path}: checksum mismatch (file corrupted or edited)"
            )
        if meta.get("channels") != table.channels:
            raise ValueError(f"receptance table {path}: channel list does not match the contacts")
        return table

    def to_csv_text(self) -> str:
        """The table as CSV text: ``frequency_Hz`` then the real and imaginary part (m/N)
        of every matrix entry ``H_<response>__<load>``, with the track and contacts in
        ``#`` lines. The first data row is the static compliance at 0 Hz."""
        names = self.channels
        cols = ["frequency_Hz"]
        for r in names:
            for c in names:
                cols += [f"H_{r}__{c}_re_m_per_N", f"H_{r}__{c}_im_m_per_N"]
        m = len(names)
        rows = np.empty((self.freqs.size + 1, 1 + 2 * m * m))
        rows[0, 0] = 0.0
        rows[0, 1::2] = self.static.ravel()
        rows[0, 2::2] = 0.0
        rows[1:, 0] = self.freqs
        rows[1:, 1::2] = self.H.real.reshape(self.freqs.size, -1)
        rows[1:, 2::2] = self.H.imag.reshape(self.freqs.size, -1)
        comments = [
            "curvetrack receptance table; rows: responses, columns: unit forces",
            "contacts_m: " + ", ".join(f"{z:g}" for z in self.contacts),
            *track_lines(self.track),
            *(
                [f"support_changes: {json.dumps(self.support_changes, sort_keys=True)}"]
                if self.support_changes
                else []
            ),
        ]
        return csv_text(comments, cols, rows, fmt="%.12e")

    def to_csv(self, path: str | Path) -> Path:
        """Write `to_csv_text` to ``path``; returns the path."""
        return write_atomic(path, self.to_csv_text())


def _refine_at_peaks(
    track: Track,
    z: np.ndarray,
    f: np.ndarray,
    H: np.ndarray,
    method: str | None,
    support_changes: dict | None = None,
    span: int = 4,
    factor: int = 4,
):
    """Add points around every peak of a point receptance: the ``span`` intervals either
    side of it get ``factor`` times the density."""
    from scipy.signal import find_peaks

    idx = set()
    for i in range(H.shape[1]):
        for k in find_peaks(np.abs(H[:, i, i]))[0]:
            idx.update(range(max(k - span, 0), min(k + span, f.size - 1)))
    if not idx:
        return f, H
    lo = np.array(sorted(idx))
    frac = np.arange(1, factor) / factor
    new = (f[lo, None] * (f[lo + 1, None] / f[lo, None]) ** frac[None, :]).ravel()
    H_new = receptance_matrix(
        track, new, positions=z, method=method, support_changes=support_changes
    )
    f_all = np.concatenate([f, new])
    order = np.argsort(f_all)
    return f_all[order], np.concatenate([H, H_new])[order]


def build_table(
    track: Track,
    contacts: object,
    freqs: object = None,
    *,
    method: str | None = None,
    support_changes: object = None,
) -> ReceptanceTable:
    """Receptance table between the contact points ``contacts`` (m from a fastener).

    ``freqs`` (Hz) defaults to `default_freqs` (20 Hz–6 kHz, 0.23 % steps; from
    `lowest_frequency` on a second layer with resonances below 40 Hz), refined to 4×
    the density over four steps either side of every peak of the point receptances, so the
    sharpest resonance is resolved (linear interpolation within 1 %, tests/test_table.py).
    Given ``freqs`` are used as they are. The static compliance comes from
    `receptance.static_receptance_matrix`. ``method`` is the periodic solver's method
    (`receptance.receptance`; default the exact Floquet residues). ``support_changes``
    (``{j: {field: value}}``, `supports`): supports that differ from the track's, kept in
    the table (and its checksum).
    """
    z = check_positions(contacts, name="contacts")
    changes = check_support_changes(track, support_changes)
    given = None if changes is None else changes.as_dict()
    if np.unique(z).size != z.size:
        raise ValueError("contacts must be distinct positions")
    f = default_freqs(lowest_frequency(track)) if freqs is None else check_freqs(freqs)
    if np.any(np.diff(f) <= 0):
        raise ValueError("freqs must be strictly increasing")
    H = receptance_matrix(track, f, positions=z, method=method, support_changes=given)
    if freqs is None:
        f, H = _refine_at_peaks(track, z, f, H, method, given)
    # Reciprocity holds to rounding (to rtol with the quadrature); the symmetric part gives
    # the fit an exactly reciprocal table.
    H = 0.5 * (H + np.swapaxes(H, 1, 2))
    S = static_receptance_matrix(track, positions=z, method=method, support_changes=given)
    S = 0.5 * (S + S.T)
    return ReceptanceTable(freqs=f, H=H, static=S, track=track, contacts=z, support_changes=given)


#: Harmonics whose peak is below this fraction of the A_0 peak are dropped (issue rule).
HARMONIC_THRESHOLD = 0.005


@dataclass(frozen=True)
class MovingTable:
    """Harmonic transfer of contacts rolling together at ``speed`` (m/s), sampled at load
    frequencies ``freqs`` (Hz, >= 0): ``A[f, k, a, b]`` for the harmonic orders ``n[k]``
    (m/N, `moving.moving_transfer_harmonics`), channels ordered as `ReceptanceTable`."""

    freqs: np.ndarray
    n: np.ndarray
    A: np.ndarray
    track: Track
    contacts: np.ndarray
    speed: float

    def harmonic(self, n: int) -> np.ndarray:
        """``A_n`` at the table frequencies, (F, m, m)."""
        k = np.flatnonzero(self.n == n)
        if k.size == 0:
            raise ValueError(f"harmonic {n} is not in the table (orders {self.n.tolist()})")
        return self.A[:, k[0]]

    def point_scale(self) -> np.ndarray:
        """``√(|A0_aa| |A0_bb|)`` (F, m, m): the accuracy scale of every entry (m/N)."""
        d = np.abs(np.einsum("faa->fa", self.harmonic(0)))
        return np.sqrt(d[:, :, None] * d[:, None, :])

    def signed(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(ω, ĥ_n(ω), scale)`` on negative and positive frequencies (rad/s), with
        ``ĥ_n(−ω) = conj(A_{−n}(ω))``: the data a causal fit of harmonic n needs."""
        w = 2 * np.pi * self.freqs
        pos = self.freqs > 0
        neg = np.conj(self.harmonic(-n))[pos][::-1]
        omega = np.concatenate([-w[pos][::-1], w])
        H = np.concatenate([neg, self.harmonic(n)])
        scale = np.concatenate([self.point_scale()[pos][::-1], self.point_scale()])
        return omega, H, scale

    def kept_harmonics(self, threshold: float = HARMONIC_THRESHOLD) -> list[int]:
        """Orders n >= 1 whose peak ``max |A_{±n}|`` is at least ``threshold`` times the
        peak of ``|A_0|``: the harmonics a rolling model keeps (n and −n together)."""
        peak0 = np.max(np.abs(self.harmonic(0)))
        return [
            int(n)
            for n in self.n[self.n > 0]
            if max(np.max(np.abs(self.harmonic(n))), np.max(np.abs(self.harmonic(-n))))
            >= threshold * peak0
        ]


def build_moving_table(
    track: Track,
    contacts: object,
    *,
    speed: float,
    freqs: object,
    n_harmonics: int,
    support_changes: object = None,
) -> MovingTable:
    """The moving table of ``contacts`` (m from a fastener at t = 0) rolling at ``speed``
    (m/s; checked by `moving.check_rolling_speed`), at load frequencies ``freqs`` (Hz,
    >= 0, increasing; include 0 Hz for the constant part of a wheel load). Defined for
    the periodic track: ``support_changes`` are refused."""
    refuse_support_changes(support_changes, "Moving tables")
    from .moving import check_rolling_speed, moving_transfer_harmonics

    f = np.atleast_1d(np.asarray(freqs, dtype=float))
    if f.ndim != 1 or f.size < 2 or np.any(np.diff(f) <= 0):
        raise ValueError("freqs must be at least two increasing frequencies (Hz)")
    check_rolling_speed(track, speed, float(f[-1]))
    res = moving_transfer_harmonics(
        track, f, speed=speed, contacts=contacts, n_harmonics=n_harmonics
    )
    return MovingTable(
        freqs=res.freqs, n=res.n, A=res.A, track=track, contacts=res.contacts, speed=res.speed
    )
