"""Track decay rates after EN 15461 (paper eq. 44).

The point force is at mid-span, the response is read at the standard's 29 positions from
0 to 66 fastener spacings beyond it (0.5 to 66.5 spacings from a fastener), and each
third-octave band is energy-averaged before the ratio is taken:

    DR = 4.343 / Σ_n ( ⟨|A(x_n)|²⟩ / ⟨|A(x_0)|²⟩ ) Δx_n        (dB/m)

``⟨·⟩`` is the mean over frequencies in the band and ``Δx_n`` the length of track position
n stands for: half the distance to each neighbour (half an interval at the two ends), so
that the sum is the trapezoidal approximation of ``∫ |A(x)|²/|A(x_0)|² dx``. (The paper's
text calls ``Δx_n`` "the distance between x_n and x_0", which would over-weight the far
points; the sum only approximates the integral with the interval lengths.) For one wave
``e^{−βx}`` with ``β`` large enough to decay within the 66 spans, DR → 20·log10(e)·β =
8.686·β.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .arguments import count
from .csvfile import track_lines, write_csv
from .params import Track
from .periodic import DEFAULT_RTOL
from .railhead import check_direction
from .receptance import F_MAX_HZ, F_MIN_HZ, check_freqs, finite_result, mobility
from .supports import refuse_support_changes

#: Measurement positions of EN 15461, in fastener spacings from the excitation point.
EN15461_OFFSETS = np.array(
    [
        0,
        0.25,
        0.5,
        0.75,
        1,
        1.25,
        1.5,
        1.75,
        2,
        2.5,
        3,
        3.5,
        4,
        5,
        6,
        7,
        8,
        10,
        12,
        16,
        20,
        24,
        28,
        32,
        36,
        40,
        48,
        56,
        66,
    ],
    dtype=float,
)


def third_octave_centres(fmin: float = 100.0, fmax: float = 5000.0) -> np.ndarray:
    """Exact base-10 third-octave centre frequencies (IEC 61260-1), Hz, in [fmin, fmax].

    ``f_c = 1000 · 10^{n/10}``; nominal labels are the usual rounded values (100, 125, ...).
    A band is included when its centre is within half a band of the range.
    """
    if not (np.isfinite(fmin) and np.isfinite(fmax) and F_MIN_HZ <= fmin <= fmax <= F_MAX_HZ):
        # The solver's band, checked here: a centre beyond the largest float overflowed
        # (a RuntimeWarning, then "NaN or infinite" bands) before the solver refused it.
        raise ValueError(
            f"band range must satisfy {F_MIN_HZ:g} <= fmin <= fmax <= {F_MAX_HZ:g} Hz, "
            f"got {fmin}, {fmax}"
        )
    # A band is included when its nominal centre lies in the range: half a band of slack
    # keeps 5 kHz (exact centre 5011.9 Hz) in the default 100 Hz–5 kHz.
    n = np.arange(
        np.ceil(10 * np.log10(fmin / 1000.0) - 0.5),
        np.floor(10 * np.log10(fmax / 1000.0) + 0.5) + 1,
    )
    return 1000.0 * 10.0 ** (n / 10.0)


def interval_lengths(x: np.ndarray) -> np.ndarray:
    """Length of track each position stands for (m): half the gaps to its neighbours."""
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or x.size < 2 or np.any(np.diff(x) <= 0):
        raise ValueError("positions must be a strictly increasing 1-D array of >= 2 values")
    gaps = np.diff(x)
    dx = np.zeros_like(x)
    dx[:-1] += gaps / 2
    dx[1:] += gaps / 2
    return dx


def decay_rate_from_levels(x: np.ndarray, power: np.ndarray) -> np.ndarray:
    """Decay rate (dB/m) from band-averaged squared responses.

    ``x``: (N,) positions (m) from the excitation, ``x[0] = 0`` the excitation point.
    ``power``: (..., N) band-averaged ``|A(x_n)|²`` (any consistent unit).
    """
    power = np.asarray(power, dtype=float)
    if np.any(power[..., 0] <= 0):
        raise ValueError("the response at the excitation point must be non-zero")
    ratio = power / power[..., :1]
    return 10.0 * np.log10(np.e) / np.sum(ratio * interval_lengths(x), axis=-1)


@dataclass(frozen=True)
class DecayRates:
    """Decay rates per third-octave band.

    Attributes
    ----------
    centres : (B,) band centre frequencies (Hz).
    rates : (B,) decay rate (dB/m).
    direction : ``"vertical"`` or ``"lateral"``.
    """

    centres: np.ndarray
    rates: np.ndarray
    direction: str

    def to_csv(self, path: str | Path, track: Track) -> Path:
        """Write ``band_centre_Hz, decay_rate_dB_per_m`` with the track in ``#`` lines."""
        comments = [
            f"curvetrack EN 15461 {self.direction} decay rate, force at mid-span",
            "curvetrack units: Hz, dB/m",
            *track_lines(track),
        ]
        return write_csv(
            path,
            comments,
            ["band_centre_Hz", "decay_rate_dB_per_m"],
            np.column_stack([self.centres, self.rates]),
            fmt="%.6e",
        )


def decay_rate(
    track: Track,
    *,
    direction: str,
    bands: object = None,
    points_per_band: int = 32,
    method: str | None = None,
    rtol: float = DEFAULT_RTOL,
    support_changes: object = None,
) -> DecayRates:
    """EN 15461 decay rate of ``track`` (dB/m) for vertical or lateral excitation.

    Parameters
    ----------
    track : track parameters.
    direction : ``"vertical"`` (vertical force and response at A) or ``"lateral"`` (at B).
    bands : third-octave centre frequencies (Hz); default 100 Hz to 5 kHz.
    points_per_band : frequencies per band for the energy average, log-spaced across the
        band (default 32, within 0.05 dB of a 3× finer average; tests/test_decay.py).
    method, rtol : solution method and κ-quadrature tolerance, passed to `receptance`.
    """
    refuse_support_changes(support_changes, "Decay rates")
    check_direction(direction, "direction")
    centres = third_octave_centres() if bands is None else check_freqs(bands, name="bands")
    n = count(points_per_band, "points_per_band", 1, 10_000)
    # Midpoints of n equal log-intervals across each band [f_c 10^-1/20, f_c 10^1/20].
    u = (np.arange(n) + 0.5) / n - 0.5
    freqs = (centres[:, None] * 10.0 ** (u[None, :] / 10.0)).ravel()
    x = EN15461_OFFSETS * track.L
    load_z = 0.5 * track.L
    A = mobility(
        track,
        freqs,
        load=direction,
        load_z=load_z,
        z=load_z + x,
        response=direction,
        method=method,
        rtol=rtol,
    )
    power = (np.abs(A) ** 2).reshape(centres.size, n, x.size).mean(axis=1)
    rates = finite_result(decay_rate_from_levels(x, power), track, "the decay rate")
    return DecayRates(centres=centres, rates=rates, direction=direction)


__all__ = [
    "EN15461_OFFSETS",
    "DecayRates",
    "decay_rate",
    "decay_rate_from_levels",
    "interval_lengths",
    "third_octave_centres",
]
