"""The README figure of the front wheel's vertical force over a failed fastener.

Run after ``curvetrack demo --scenario smooth_rail`` and ``curvetrack demo --scenario
failed_fastener`` (their forces in ``results/``):

    .venv/bin/python docs/plot_failed_fastener.py [results folder] [output png]
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def main() -> None:
    results = Path(sys.argv[1] if len(sys.argv) > 1 else "results")
    out = Path(sys.argv[2] if len(sys.argv) > 2 else "docs/failed_fastener_force.png")
    fig, ax = plt.subplots(figsize=(8, 3.6))
    for name, label in (("smooth_rail", "periodic track"), ("failed_fastener", "failed fastener")):
        data = np.genfromtxt(
            results / name / "forces.csv", delimiter=",", names=True, skip_header=1
        )
        ax.plot(data["time_s"], data["force_vertical_1_N"] / 1e3, lw=0.9, label=label)
    ax.axvline(4.4 / 22.222, color="0.5", ls=":", lw=0.8)
    ax.text(4.4 / 22.222, ax.get_ylim()[1], " wheel 1 over the failed fastener", va="top",
            fontsize=8, color="0.3")  # fmt: skip
    ax.set_xlabel("time (s)")
    ax.set_ylabel("vertical force, wheel 1 (kN)")
    ax.set_title("80 km/h on a smooth rail, metro track R = 300 m", fontsize=10)
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
