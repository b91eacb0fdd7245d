"""Metrics of one study point: a track's mobility and decay rates (frequency studies) and
the flat wheel–rail force figures of a co-simulation summary, with their units."""

from __future__ import annotations

import csv
import io
import math

import numpy as np

from curvetrack_core.params import Track

#: Frequencies of the point mobility in a frequency study (Hz).
MOBILITY_FREQS = np.geomspace(20.0, 5000.0, 600)


def unit_of(metric: str) -> str:
    """SI unit of the metric ``metric`` (as in the results table's headers)."""
    if metric.startswith("decay_"):
        return "dB/m"
    if metric.endswith("_frequency"):
        return "Hz"
    if metric.startswith("mobility_"):
        return "m/(N s)"
    if metric.split(".")[-1] in ("vertical_max", "vertical_min", "vertical_dynamic_rms",
                                 "lateral_max"):  # fmt: skip
        return "N"
    return "-"


def frequency_metrics(track: Track, *, decay: bool = True) -> tuple[dict, dict[str, str]]:
    """Metrics of one track and its output files (name → CSV text).

    Vertical and lateral point mobility at mid-span (m/(N·s), 20 Hz–5 kHz, 600 log-spaced
    frequencies): peak magnitude and its frequency; the pinned–pinned frequency, the
    largest vertical peak between 0.5 and 1.5 times the Euler–Bernoulli pinned–pinned
    frequency of a span ``(π/L)² √(EI/ρA) / 2π`` (Hz); with ``decay``, the EN 15461 decay
    rates per third-octave band (dB/m)."""
    from curvetrack_core import decay_rate, mobility

    mid = track.L / 2
    f = MOBILITY_FREQS
    metrics: dict = {}
    cols = {"frequency [Hz]": f}
    for d in ("vertical", "lateral"):
        Y = mobility(track, f, load=d, load_z=mid, z=mid, response=d)[:, 0]
        mag = np.abs(Y)
        k = int(np.argmax(mag))
        metrics[f"mobility_{d}_peak"] = float(mag[k])
        metrics[f"mobility_{d}_peak_frequency"] = _peak_frequency(f, mag, k)
        cols[f"mobility_{d}_real [m/(N s)]"] = Y.real
        cols[f"mobility_{d}_imag [m/(N s)]"] = Y.imag
        if d == "vertical":
            f_eb = (math.pi / track.L) ** 2 * math.sqrt(track.E * track.Ix / (track.rho * track.A))
            f_eb /= 2 * math.pi
            band = (f >= 0.5 * f_eb) & (f <= 1.5 * f_eb)
            k = int(np.flatnonzero(band)[np.argmax(mag[band])]) if np.any(band) else -1
            metrics["pinned_pinned_frequency"] = (
                _peak_frequency(f, mag, k) if k >= 0 else float("nan")
            )
    files = {"mobility.csv": csv_text(cols)}
    if decay:
        rates = {}
        for d in ("vertical", "lateral"):
            res = decay_rate(track, direction=d)
            rates[d] = res
            for c, r in zip(res.centres, res.rates, strict=True):
                metrics[f"decay_{d}_{c:.0f}Hz"] = float(r)
        files["decay.csv"] = csv_text(
            {
                "band_centre [Hz]": rates["vertical"].centres,
                "decay_vertical [dB/m]": rates["vertical"].rates,
                "decay_lateral [dB/m]": rates["lateral"].rates,
            }
        )
    return metrics, files


def _peak_frequency(f: np.ndarray, mag: np.ndarray, k: int) -> float:
    """Frequency of the peak at sample ``k``, refined by a parabola through the three
    samples around it in (log f, log |Y|): the grid spacing (1.2 %) would otherwise
    quantise it."""
    if k <= 0 or k >= f.size - 1:
        return float(f[k])
    x, y = np.log(f[k - 1 : k + 2]), np.log(mag[k - 1 : k + 2])
    denom = y[0] - 2 * y[1] + y[2]
    if denom >= 0:
        return float(f[k])
    shift = 0.5 * (y[0] - y[2]) / denom  # in samples, within ±0.5 at a true maximum
    return float(np.exp(x[1] + shift * 0.5 * (x[2] - x[0])))


def csv_text(cols: dict) -> str:
    """CSV text of the columns ``cols`` (header → values), numbers written exactly."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for row in zip(*cols.values(), strict=True):
        w.writerow([repr(float(x)) for x in row])
    return buf.getvalue()


def cosim_metrics(summary: dict) -> dict:
    """Flat metrics of a co-simulation `vehicle_demo.results.summary`."""
    out = {}
    for wheel, vals in summary["wheels"].items():
        for key in ("dynamic_factor", "contact_loss_fraction"):
            out[f"wheel_{wheel}.{key}"] = vals[key]
        for key in ("vertical_max", "vertical_min", "vertical_dynamic_rms", "lateral_max"):
            out[f"wheel_{wheel}.{key}"] = vals[f"{key}_N"]
    out["mean_iterations"] = summary["mean_iterations"]
    return out
