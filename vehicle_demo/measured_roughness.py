"""Measured rail roughness: a scenario's ``[roughness] type = "measured"`` file.

The file is a CSV: ``#`` comment lines anywhere, a header ``x_m,roughness_m`` (both rails
alike) or ``x_m,roughness_1_m,roughness_2_m`` (rail 1, the outer rail, which a one-rail
run models, and rail 2, the inner), then one row per sample: the position along the rail
in the direction of travel (m; 0 where the front wheel starts, the convention of the
built-in profiles: the rear wheel starts one wheelbase behind, at x = −wheelbase) and the
roughness there (m, positive downward, a dip). The positions must be finite and
increasing and cover the run of both wheels, from −wheelbase to speed × duration.

The samples are resampled onto a uniform grid (kept as they are when already uniform) with
the spacing of the closest pair, which both FMU runtimes interpolate linearly (the table
profile of `vehicle_runtime.roughness`), so the profile travels inside the vehicle FMU.
The shortest wavelength the content holds, which the scenario's step must resolve, is
where the cumulative spectrum of the (mean- and trend-free) profile reaches 99.9 % of its
variance.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from curvetrack_core.csvfile import read_text

from .vehicle_runtime.roughness import MAX_SAMPLES

#: The headers a file may have: one profile for both rails, or one per rail.
HEADERS = (["x_m", "roughness_m"], ["x_m", "roughness_1_m", "roughness_2_m"])
#: Share of the profile's variance at wavelengths longer than its "shortest wavelength".
CONTENT = 0.999


def read_profile(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Positions (m), shape (n,), and roughness (m), shape (columns, n): one row for both
    rails or one per rail, of a measured-roughness file; ValueError naming the file and
    the line for anything that is not such a file."""
    text = read_text(path, "measured roughness file")
    rows, header = [], None
    for n, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        cells = [c.strip().strip('"') for c in line.split(",")]
        if header is None:
            if cells not in HEADERS:
                raise ValueError(
                    f"measured roughness file {path}, line {n}: the header must be "
                    f"{' or '.join(','.join(h) for h in HEADERS)} (positions and roughness in "
                    f"m, both rails alike or per rail), got {line!r}"
                )
            header = cells
            continue
        try:
            values = [float(c) for c in cells]
        except ValueError:
            values = []
        if len(values) != len(header):
            raise ValueError(
                f"measured roughness file {path}, line {n}: expected {len(header)} numbers "
                f"({','.join(header)}), got {line!r}"
            )
        if not np.all(np.isfinite(values)):
            raise ValueError(f"measured roughness file {path}, line {n}: a value is not finite")
        if rows and not values[0] > rows[-1][0]:
            raise ValueError(
                f"measured roughness file {path}, line {n}: x_m = {values[0]!r} does not increase"
            )
        rows.append(values)
    if header is None or len(rows) < 2:
        raise ValueError(f"measured roughness file {path} needs the header and at least 2 rows")
    data = np.array(rows)
    return data[:, 0], data[:, 1:].T


def uniform(x: np.ndarray, r: np.ndarray) -> tuple[float, float, np.ndarray]:
    """``(x0, dx, heights)``: the samples ``r`` (columns, n) on a uniform grid (as they are
    if already uniform to 1e-9 of the spacing; else interpolated linearly at the closest
    pair's spacing), heights (columns, m)."""
    steps = np.diff(x)
    dx = float(steps.min())
    if np.all(np.abs(steps - dx) <= 1e-9 * dx):
        return float(x[0]), float(np.mean(steps)), r.copy()
    n = int(np.floor((x[-1] - x[0]) / dx)) + 1
    if n > MAX_SAMPLES:
        raise ValueError(
            f"resampling the measured roughness at its closest spacing {dx:g} m needs {n:.3g} "
            f"samples; at most {MAX_SAMPLES:g}"
        )
    grid = x[0] + dx * np.arange(n)
    return float(x[0]), dx, np.array([np.interp(grid, x, row) for row in r])


def shortest_wavelength(dx: float, heights: np.ndarray) -> float | None:
    """The wavelength (m) below which the profile holds less than 1 − `CONTENT` of its
    variance (mean and linear trend removed), or None for a flat profile."""
    n = heights.size
    t = np.arange(n)
    trend = np.polyval(np.polyfit(t, heights, 1), t) if n > 2 else heights.mean()
    d = heights - trend
    power = np.abs(np.fft.rfft(d)) ** 2
    power[0] = 0.0
    total = power.sum()
    if not total > 0:
        return None
    k = np.fft.rfftfreq(n, dx)  # cycles per metre
    idx = int(np.searchsorted(np.cumsum(power) / total, CONTENT))
    return float(1.0 / k[max(min(idx, k.size - 1), 1)])


def measured_samples(path: Path, start: float, end: float) -> dict:
    """The vehicle FMU's ``samples`` profile of the measured file at ``path``, checked to
    cover ``[start, end]`` (m), with the file's SHA-256."""
    x, r = read_profile(path)
    if x[0] > start or x[-1] < end:
        raise ValueError(
            f"measured roughness file {path} covers x = {x[0]:g} to {x[-1]:g} m; the run needs "
            f"{start:g} to {end:g} m (the rear wheel starts one wheelbase behind x = 0)"
        )
    x0, dx, heights = uniform(x, r)
    shortest = [shortest_wavelength(dx, row) for row in heights]
    shortest = [w for w in shortest if w is not None]
    return {
        "type": "samples",
        "x0": x0,
        "dx": dx,
        "heights": heights[0].tolist(),
        **({"heights_2": heights[1].tolist()} if heights.shape[0] == 2 else {}),
        "shortest_wavelength": min(shortest, default=float("inf")),
        "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
    }
