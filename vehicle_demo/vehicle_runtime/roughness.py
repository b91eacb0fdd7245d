"""Vertical rail roughness profiles ``r(x)`` (m, positive downward: a dip is positive).

numpy-only: this module also runs inside the vehicle FMU. ``x`` is the distance along the
rail (m) at which a wheel stands. The moving-irregularity model pulls the profile through
fixed contacts: wheel 1 sees ``r(v t)``, wheel 2 one wheelbase later ``r(v t − b)``.

* `Sinusoid`: ``A sin(2πx/λ)``.
* `DippedJoint`: a cosine-shaped dip of depth ``d`` and length ``l`` starting at ``x0``.
* `RandomProfile`: a random profile whose one-third-octave band spectrum follows the
  rail roughness limit of ISO 3095:2013 (6.2.5; values below in dB re 1 µm, as tabulated in
  the standard) shifted by ``offset_db``, between ``lambda_min`` and ``lambda_max``.
  Each band holds ``components`` sinusoids at log-spaced wavelengths with equal amplitude
  and seeded random phases, so the band's mean-square value equals the target exactly; the
  profile is sampled at ``λ_min/16`` and interpolated linearly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: ISO 3095:2013 rail roughness limit: wavelength (m) → band level (dB re 1 µm).
ISO3095_LIMIT_DB = {
    0.4: 17.1,
    0.315: 15.0,
    0.25: 13.0,
    0.2: 11.0,
    0.16: 9.0,
    0.125: 7.0,
    0.1: 4.9,
    0.08: 2.9,
    0.063: 0.9,
    0.05: -1.1,
    0.04: -3.2,
    0.0315: -5.0,
    0.025: -5.6,
    0.02: -6.2,
    0.016: -6.8,
    0.0125: -7.4,
    0.01: -8.0,
    0.008: -8.6,
    0.0063: -9.2,
    0.005: -9.8,
    0.004: -10.4,
    0.00315: -11.0,
}


@dataclass(frozen=True)
class Sinusoid:
    amplitude: float  # m
    wavelength: float  # m

    def height(self, x: float, rail: int = 0) -> float:
        return self.amplitude * math.sin(2 * math.pi * x / self.wavelength)

    def shortest_wavelength(self) -> float:
        return self.wavelength


@dataclass(frozen=True)
class DippedJoint:
    depth: float  # m
    length: float  # m
    position: float  # m, start of the dip

    def height(self, x: float, rail: int = 0) -> float:
        s = x - self.position
        if 0.0 <= s <= self.length:
            return 0.5 * self.depth * (1 - math.cos(2 * math.pi * s / self.length))
        return 0.0

    def shortest_wavelength(self) -> float:
        return self.length


#: Samples of a synthesised random profile at most (8 bytes each: 400 MB).
MAX_SAMPLES = 5e7


class _Uniform:
    """A profile given by uniformly spaced samples ``_r`` from ``_x0`` every ``_dx``,
    interpolated linearly (the same arithmetic as the native runtime's table profile).
    ``_r`` is (rails, n): one row for both rails alike, or one per rail (outer, inner)."""

    def _set_samples(self, x0: float, dx: float, r: np.ndarray) -> None:
        object.__setattr__(self, "_x0", float(x0))
        object.__setattr__(self, "_dx", float(dx))
        object.__setattr__(self, "_r", r)
        self._set_views()

    def _set_views(self) -> None:
        # `height` runs a few times per wheel and step inside the vehicle FMU: reading
        # Python floats through a memoryview is several times cheaper than numpy scalar
        # arithmetic, and the IEEE arithmetic is the same, so the heights are identical.
        object.__setattr__(self, "_rows", [memoryview(np.ascontiguousarray(q)) for q in self._r])

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state.pop("_rows", None)  # memoryviews do not pickle; rebuilt on unpickling
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._set_views()

    def height(self, x: float, rail: int = 0) -> float:
        """The roughness (m) at ``x`` (m) on ``rail`` (0 outer, 1 inner)."""
        rows = self._rows
        r = rows[rail if rail < len(rows) else 0]
        u = (x - self._x0) / self._dx
        i = int(u)
        if i < 0 or i >= len(r) - 1:
            raise ValueError(f"position {x:g} m is outside the synthesised roughness profile")
        w = u - i
        return r[i] * (1 - w) + r[i + 1] * w

    def samples(self) -> tuple[float, float, np.ndarray]:
        """The sampled profile `height` interpolates: first position (m), spacing (m) and
        heights (m), (rails, n): one row for both rails, or the outer's and the inner's."""
        return self._x0, self._dx, self._r


@dataclass(frozen=True, eq=False)
class SampledProfile(_Uniform):
    """A profile from samples (a measured one, resampled uniformly by the scenario):
    first position ``x0`` (m), spacing ``dx`` (m), ``heights`` (m, positive downward; of
    the outer rail when ``heights_2``, the inner rail's, is given, else of both rails),
    and the shortest wavelength its content holds (m), which the step must resolve."""

    x0: float
    dx: float
    heights: tuple
    shortest: float
    heights_2: tuple | None = None

    def __post_init__(self) -> None:
        rows = [self.heights] if self.heights_2 is None else [self.heights, self.heights_2]
        r = np.asarray(rows, dtype=float)
        if not (self.dx > 0 and r.ndim == 2 and r.shape[1] >= 2 and np.all(np.isfinite(r))):
            raise ValueError(
                "a sampled profile needs dx > 0 and at least 2 finite heights (the same number "
                "per rail)"
            )
        self._set_samples(self.x0, self.dx, r)

    def shortest_wavelength(self) -> float:
        return self.shortest


@dataclass(frozen=True)
class RandomProfile(_Uniform):
    seed: int
    length: float  # m of track to synthesise (from x = −margin to length)
    offset_db: float = 0.0
    lambda_min: float = 0.00315  # m
    lambda_max: float = 0.4  # m
    components: int = 8
    margin: float = 5.0  # m before x = 0 (the rear wheel starts one wheelbase behind)

    def __post_init__(self) -> None:
        n = (self.length + self.margin) / (self.lambda_min / 16)
        if not n <= MAX_SAMPLES:
            raise ValueError(
                f"lambda_min = {self.lambda_min:g} m over {self.length:g} m of track needs "
                f"{n:.3g} profile samples (16 per lambda_min); at most {MAX_SAMPLES:g}: "
                "raise lambda_min or shorten the run"
            )
        x, r = synthesise(self)
        self._set_samples(x[0], x[1] - x[0], r[None, :])

    def shortest_wavelength(self) -> float:
        return self.lambda_min


def band_levels(bands: list[float], offset_db: float) -> np.ndarray:
    return np.array([ISO3095_LIMIT_DB[b] for b in bands]) + offset_db


def synthesise(p: RandomProfile) -> tuple[np.ndarray, np.ndarray]:
    """Sample positions (m) and heights (m) of a `RandomProfile`."""
    bands = sorted(
        b for b in ISO3095_LIMIT_DB if p.lambda_min <= b * 1.0001 and b <= p.lambda_max * 1.0001
    )
    if not bands:
        raise ValueError("no ISO 3095 band lies between lambda_min and lambda_max")
    rng = np.random.default_rng(p.seed)
    dx = p.lambda_min / 16
    x = np.arange(-p.margin, p.length + dx, dx)
    r = np.zeros_like(x)
    for b, level in zip(bands, band_levels(bands, p.offset_db), strict=True):
        rms = 1e-6 * 10 ** (level / 20)  # m
        lam = b * 10 ** ((np.arange(p.components) + 0.5) / p.components / 10 - 0.05)
        amp = rms * math.sqrt(2.0 / p.components)
        phase = rng.uniform(0, 2 * np.pi, p.components)
        for lj, ph in zip(lam, phase, strict=True):
            r += amp * np.sin(2 * np.pi * x / lj + ph)
    return x, r


def third_octave_spectrum(x: np.ndarray, r: np.ndarray, bands: list[float]) -> np.ndarray:
    """Band levels (dB re 1 µm) of a uniformly sampled profile, by summing its periodogram
    over each third-octave wavelength band (edges ``λ_c·10^{±1/20}``)."""
    n = r.size
    dx = x[1] - x[0]
    R = np.fft.rfft(r * np.hanning(n))
    k = np.fft.rfftfreq(n, dx)  # cycles per metre
    psd = np.abs(R) ** 2 / np.sum(np.hanning(n) ** 2) * 2 / n  # mean-square per bin
    out = []
    for b in bands:
        lo, hi = 1 / (b * 10**0.05), 1 / (b * 10**-0.05)
        ms = psd[(k >= lo) & (k < hi)].sum()
        out.append(10 * np.log10(ms / 1e-12))
    return np.array(out)


def shortest_wavelength(d: dict) -> float | None:
    """The shortest wavelength (m) of a scenario's ``[roughness]`` table, read from the table
    alone (nothing synthesised), or None for a smooth rail; as the profile's
    ``shortest_wavelength`` once built."""
    kind = d.get("type")
    if kind == "sinusoid":
        return float(d["wavelength"])
    if kind == "dipped_joint":
        return float(d["length"])
    if kind == "random":
        return float(d.get("lambda_min", RandomProfile.lambda_min))
    if kind == "samples":
        return float(d["shortest_wavelength"])
    return None


def profile_from_dict(d: dict, track_length: float):
    """Profile from a scenario's ``[roughness]`` table (see the README)."""
    kind = d.get("type")
    if kind == "none":
        return None
    if kind == "sinusoid":
        return Sinusoid(float(d["amplitude"]), float(d["wavelength"]))
    if kind == "dipped_joint":
        return DippedJoint(float(d["depth"]), float(d["length"]), float(d["position"]))
    if kind == "samples":
        second = d.get("heights_2")
        return SampledProfile(
            float(d["x0"]),
            float(d["dx"]),
            tuple(d["heights"]),
            float(d["shortest_wavelength"]),
            None if second is None else tuple(second),
        )
    if kind == "random":
        return RandomProfile(
            seed=int(d["seed"]),
            length=track_length,
            offset_db=float(d.get("offset_db", 0.0)),
            lambda_min=float(d.get("lambda_min", 0.00315)),
            lambda_max=float(d.get("lambda_max", 0.4)),
        )
    raise ValueError(f"roughness.type must be none, sinusoid, dipped_joint or random, got {kind!r}")
