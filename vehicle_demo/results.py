"""Results of a co-simulation run: the summary figures and the files written.

``forces.csv`` (time and, per wheel, the vertical and lateral contact force on the rail,
the rail and the wheel vertical displacement; N and m), ``summary.json`` (`summary`) and
``forces.png``. Vertical positive downward, lateral positive outward.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from curvetrack_core.channels import rail_channel_names, wheel_names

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


def write_results(sc: Scenario, res: dict, out_dir: Path) -> list[Path]:
    """forces.csv, summary.json and forces.png in ``out_dir``."""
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
    csv = out_dir / "forces.csv"
    with csv.open("w", encoding="utf-8") as fh:
        fh.write(
            f"# curvetrack co-simulation, scenario {sc.name}: wheel-rail contact forces on "
            "the rail (vertical positive downward, lateral positive outward)\n"
        )
        fh.write(",".join(cols) + "\n")
        np.savetxt(fh, np.column_stack(data), delimiter=",", fmt="%.9e")
    js = out_dir / "summary.json"
    js.write_text(json.dumps(summary(sc, res), indent=2) + "\n", encoding="utf-8")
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
    png = out_dir / "forces.png"
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return [csv, js, png]
