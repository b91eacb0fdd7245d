"""Harmonic accuracy of a CurvedTrack FMU against its receptance table.

`harmonic_response` drives one force channel of the FMU with ``cos(2π f t)`` through
fmpy's low-level FMU2Slave (set forces, read displacements, doStep), and extracts the
steady-state complex amplitude of every displacement by least squares over the last
0.1 s. `check_fmu` sweeps frequencies and writes a comparison plot.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from curvetrack_core.channels import channel_names

from .fmi import FmuInstance


def harmonic_response(
    fmu: str | Path, channel: int, f0: float, h: float, T: float = 0.5, unzip: str | None = None
) -> np.ndarray:
    """Steady-state displacement amplitudes (m/N, complex, e^{+iωt}) of all channels for a
    unit force ``cos(2π f0 t)`` on ``channel``; the FMU starts in equilibrium."""
    inst = FmuInstance(fmu, "harmonic", unzip_dir=unzip, logging=False)
    try:
        vr = inst.vr
        n_ch = sum(1 for v in inst.md.modelVariables if v.name.startswith("force_"))
        names = channel_names(n_ch // 2)
        ins = [vr[f"force_{c}"] for c in names]
        outs = [vr[f"disp_{c}"] for c in names]
        s = inst.slave
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        u0 = [0.0] * n_ch
        u0[channel] = 1.0
        s.setReal(ins, u0)
        s.exitInitializationMode()
        n = int(round(T / h))
        t = np.arange(n) * h
        force = np.cos(2 * np.pi * f0 * t)
        y = np.empty((n, n_ch))
        u = [0.0] * n_ch
        for k in range(n):
            u[channel] = force[k]
            s.setReal(ins, u)
            y[k] = s.getReal(outs)
            s.doStep(k * h, h)
    finally:
        inst.close()
    sel = t > T - 0.1
    A = np.column_stack([np.cos(2 * np.pi * f0 * t[sel]), np.sin(2 * np.pi * f0 * t[sel])])
    c = np.linalg.lstsq(A, y[sel], rcond=None)[0]
    return c[0] - 1j * c[1]


#: Steps accepted by the harmonic check (s): 1e-4 s still resolves 2 kHz with 5 points per
#: period; below 1e-7 s a 0.5 s run is over 5 million steps.
STEP_RANGE = (1e-7, 1e-4)


def check_step(h: float) -> float:
    """``h`` if it is a communication step the harmonic check accepts, else ValueError."""
    lo, hi = STEP_RANGE
    if isinstance(h, bool) or not isinstance(h, (int, float)) or not lo <= h <= hi:
        raise ValueError(f"step h = {h!r} s; allowed {lo:g} <= h <= {hi:g} s")
    return float(h)


def check_fmu(
    fmu: str | Path, table, out_png: str | Path, *, h: float = 2e-5, freqs: np.ndarray | None = None
) -> dict:
    """Compare the FMU's harmonic response with ``table`` (a ReceptanceTable) for loads on
    the channels of contact 1; write a plot; return the worst errors per band. ``h``: the
    communication step (s), 1e-7 to 1e-4 s (the check reaches 2 kHz)."""
    check_step(h)
    import shutil
    import tempfile

    from fmpy import extract

    fmu = str(fmu)
    unzip = extract(fmu, tempfile.mkdtemp(prefix="curvetrack_fmu_"))
    try:
        return _check(fmu, table, out_png, h, freqs, unzip)
    finally:
        shutil.rmtree(unzip, ignore_errors=True)


def _check(fmu: str, table, out_png, h: float, freqs, unzip: str) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    targets = np.geomspace(20, 4000, 24) if freqs is None else np.asarray(freqs, dtype=float)
    idx = np.unique([np.argmin(np.abs(table.freqs - f)) for f in targets])
    f = table.freqs[idx]
    fig, axes = plt.subplots(3, 2, figsize=(12, 9), sharex=True)
    worst = {}
    names = channel_names(table.contacts.size)
    for col, ch in enumerate((0, 1)):
        got = np.array([harmonic_response(fmu, ch, fi, h, unzip=unzip) for fi in f])
        ref = table.H[idx, :, ch]
        fine = table.freqs
        ax = axes[0, col]
        for i in range(len(names)):
            (line,) = ax.loglog(fine, np.abs(table.H[:, i, ch]), lw=0.8, label=f"table {names[i]}")
            ax.loglog(f, np.abs(got[:, i]), "o", ms=3, color=line.get_color())
        ax.set_title(f"force on {names[ch]} (lines: table, dots: FMU, h = {h:g} s)", fontsize=9)
        ax.set_ylabel("|H| (m/N)")
        ax.legend(fontsize=7)
        amp = 100 * (np.abs(got[:, ch]) / np.abs(ref[:, ch]) - 1)
        deg = np.degrees(np.angle(got[:, ch] / ref[:, ch]))
        axes[1, col].semilogx(f, amp, "o-")
        axes[1, col].set_ylabel("point amplitude error (%)")
        axes[2, col].semilogx(f, deg, "o-")
        axes[2, col].set_ylabel("point phase error (°)")
        axes[2, col].set_xlabel("Frequency (Hz)")
        for a in axes[1:, col]:
            a.grid(True, which="both", alpha=0.3)
        band = f <= 2000
        worst[names[ch]] = {
            "amp_pct_to_2kHz": float(np.max(np.abs(amp[band]))),
            "deg_to_2kHz": float(np.max(np.abs(deg[band]))),
            "amp_pct_to_4kHz": float(np.max(np.abs(amp))),
            "deg_to_4kHz": float(np.max(np.abs(deg))),
        }
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)
    plt.close(fig)
    return worst
