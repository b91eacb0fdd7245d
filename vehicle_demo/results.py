"""Results of a co-simulation run: the summary figures and the files written.

``forces.csv`` (time and, per wheel, the vertical and lateral contact force on the rail,
the rail and the wheel vertical displacement; N and m), ``summary.json`` (`summary`),
``forces.png`` and ``force_spectrum.png`` (`force_spectrum`, the fastener-passing lines
marked for rolling contacts). Vertical positive downward, lateral positive outward.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from curvetrack_core.channels import rail_channel_names, wheel_names
from curvetrack_core.csvfile import write_atomic, write_csv

from .scenario import Scenario


def summary(sc: Scenario, res: dict) -> dict:
    """Static load, max, min, rms and dynamic factor per wheel (forces in N)."""
    W = sc.vehicle.static_wheel_load
    out = {
        "scenario": sc.name,
        "rails": sc.rails,
        "static_wheel_load_N": W,
        "quasi_static_lateral_load_N": sc.lateral_load,
        "step_s": sc.step,
        "duration_s": sc.duration,
        "speed_m_per_s": sc.speed,
        "wheels": {},
    }
    for w, key in enumerate(wheel_names(sc.rails)):
        fv = res["force"][:, 2 * w]
        fl = res["force"][:, 2 * w + 1]
        out["wheels"][key] = {
            "vertical_max_N": float(fv.max()),
            "vertical_min_N": float(fv.min()),
            "vertical_rms_N": float(np.sqrt(np.mean(fv**2))),
            "vertical_dynamic_rms_N": float(np.std(fv)),
            "dynamic_factor": float(fv.max() / W),
            "lateral_max_N": float(fl.max()),
            "lateral_min_N": float(fl.min()),
            "lateral_rms_N": float(np.sqrt(np.mean(fl**2))),
            "contact_loss_fraction": float(np.mean(fv <= 0.0)),
        }
    out["mean_iterations"] = float(np.mean(res["iterations"])) if res["iterations"].size else 0.0
    return out


def force_spectrum(sc: Scenario, res: dict) -> tuple[np.ndarray, np.ndarray]:
    """One-sided amplitude spectrum (N) of the dynamic vertical force of wheel 1 after the
    first 0.1 s (Hann window, amplitude-corrected, so a line of amplitude a reads a) and
    its frequencies (Hz)."""
    t, F = res["time_s"], res["force"][:, 0]
    sel = t >= min(0.1, 0.5 * t[-1])
    x = F[sel] - F[sel].mean()
    win = np.hanning(x.size)
    amp = 2 * np.abs(np.fft.rfft(x * win)) / win.sum()
    return np.fft.rfftfreq(x.size, sc.step), amp


def _plot_spectrum(sc: Scenario, res: dict, path: Path, plt) -> Path:
    f, amp = force_spectrum(sc, res)
    fig, ax = plt.subplots(figsize=(10, 4))
    keep = (f >= 5.0) & (f <= min(2000.0, 0.25 / sc.step))
    ax.loglog(f[keep], np.maximum(amp[keep], 1e-3), lw=0.7, label="vertical force, wheel 1")
    if sc.contact == "rolling":
        fp = sc.speed / sc.track.L
        for n in range(1, 11):
            ax.axvline(n * fp, color="C3", lw=0.8, ls=":", alpha=0.8)
        ax.plot([], [], color="C3", ls=":", label=f"n·v/L, n = 1…10 (v/L = {fp:.1f} Hz)")
        if sc.roughness.get("type") == "sinusoid":
            fr = sc.speed / float(sc.roughness["wavelength"])
            for n in (-2, -1, 1, 2):
                ax.axvline(fr + n * fp, color="C2", lw=0.6, ls="--", alpha=0.7)
            ax.axvline(fr, color="C2", lw=1.0)
            ax.plot([], [], color="C2", ls="--", label=f"roughness line {fr:.0f} Hz ± n·v/L")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("amplitude (N)")
    ax.set_title(f"Vertical contact force spectrum, scenario {sc.name} ({sc.contact} contacts)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save_figure(fig, path, plt)


def _save_figure(fig, path: Path, plt) -> Path:
    """Save a figure atomically (rendered in memory, then `write_atomic`)."""
    buf = io.BytesIO()
    fig.savefig(buf, dpi=110, format="png")
    plt.close(fig)
    return write_atomic(path, buf.getvalue())


def write_results(
    sc: Scenario, res: dict, out_dir: Path, *, incomplete: str | None = None
) -> list[Path]:
    """forces.csv, summary.json, forces.png and force_spectrum.png (with the lines at
    n·v/L marked for rolling contacts) in ``out_dir``, each written atomically.

    ``incomplete``: why the run stopped before the scenario's duration (an interrupt, a
    failure); the outputs then hold the results so far and say so: ``summary.json`` has
    ``"complete": false``, the time reached and the reason, and ``forces.csv`` a ``#
    PARTIAL`` header line. A complete run has ``"complete": true``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    cols = ["time_s"]
    data = [res["time_s"]]
    names = rail_channel_names(sc.rails)
    for w in range(len(names) // 2):
        vert, lat = names[2 * w], names[2 * w + 1]
        cols += [f"force_{vert}_N", f"force_{lat}_N", f"rail_disp_{vert}_m", f"wheel_disp_{vert}_m"]
        data += [
            res["force"][:, 2 * w],
            res["force"][:, 2 * w + 1],
            res["rail_disp"][:, 2 * w],
            res["wheel_disp"][:, w],
        ]
    reached = float(res["time_s"][-1]) if res["time_s"].size else 0.0
    comments = [
        f"curvetrack co-simulation, scenario {sc.name}: wheel-rail contact forces on the rail "
        "(vertical positive downward, lateral positive outward)"
    ]
    if incomplete is not None:
        comments.append(
            f"PARTIAL: the run stopped at t = {reached:.6g} s of {sc.duration:g} s: {incomplete}"
        )
    csv = write_csv(out_dir / "forces.csv", comments, cols, np.column_stack(data), fmt="%.9e")
    info = summary(sc, res)
    info["complete"] = incomplete is None
    info["time_reached_s"] = reached
    if incomplete is not None:
        info["incomplete_reason"] = incomplete
    js = write_atomic(out_dir / "summary.json", json.dumps(info, indent=2) + "\n")
    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for w, key in enumerate(wheel_names(sc.rails)):
        axes[0].plot(res["time_s"], res["force"][:, 2 * w] / 1e3, lw=0.7, label=f"wheel {key}")
        axes[1].plot(res["time_s"], res["force"][:, 2 * w + 1] / 1e3, lw=0.7, label=f"wheel {key}")
    axes[0].set_ylabel("vertical force (kN)")
    axes[1].set_ylabel("lateral force (kN)")
    axes[1].set_xlabel("time (s)")
    for a in axes:
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8)
    axes[0].set_title(f"Wheel-rail forces, scenario {sc.name}", fontsize=10)
    fig.tight_layout()
    png = _save_figure(fig, out_dir / "forces.png", plt)
    spectrum = _plot_spectrum(sc, res, out_dir / "force_spectrum.png", plt)
    return [csv, js, png, spectrum]
