"""Benchmark: receptance with changed supports (`curvetrack_core.supports`) against the
periodic receptance in the same run.

Run with ``.venv/bin/python benchmarks/bench_support_changes.py`` (or ``make bench``).

1. The point receptance over 2000 log-spaced frequencies, 10 Hz–5 kHz, at a fastener of
   the ballasted track, curved (R = 300 m): periodic, one failed fastener under the load
   (target: within 2× the periodic), a five-support stiff zone, and a 100-support
   transition zone.
2. The receptance matrix between two contacts 2.5 m apart (what `build_table` evaluates),
   periodic and with one failed fastener.

The update costs one extra periodic solve (a load at a support, responses at the
shifted positions and at the index differences) plus a 2J × 2J solve per frequency and
plane, J the number of changed supports. Each time is the best of ``--repeat`` runs.
"""

from __future__ import annotations

import argparse

import numpy as np
from timing import best_of

from curvetrack_core import ballasted_60e1, receptance, receptance_matrix
from curvetrack_core.supports import FASTENER_FIELDS


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    track = ballasted_60e1().replace(R=300.0)
    f = np.geomspace(10.0, 5000.0, 2000)
    failed = dict.fromkeys(FASTENER_FIELDS, 0.0)
    cases = {
        "periodic": None,
        "1 failed fastener": {0: failed},
        "5-support stiff zone": {j: {"kv": 4 * track.kv} for j in range(-2, 3)},
        "100-support transition": {
            j: {"kv": 2 * track.kv, "kbv": 2 * track.kbv} for j in range(100)
        },
    }
    print(f"point receptance, {f.size} frequencies, ballasted track R = 300 m")
    base = None
    for name, changes in cases.items():
        dt, _ = best_of(
            lambda c=changes: receptance(
                track, f, load="vertical", load_z=0.0, z=[0.0], response="vertical",
                support_changes=c,
            ),
            args.repeat,
        )  # fmt: skip
        base = dt if base is None else base
        print(f"  {name:24s} {1e3 * dt:8.1f} ms  {dt / base:5.2f}× periodic")
    print(f"receptance matrix, 2 contacts, {f.size} frequencies")
    base = None
    for name in ("periodic", "1 failed fastener"):
        dt, _ = best_of(
            lambda c=cases[name]: receptance_matrix(
                track, f, positions=[0.0, 2.5], support_changes=c
            ),
            max(1, args.repeat // 2),
        )
        base = dt if base is None else base
        print(f"  {name:24s} {1e3 * dt:8.1f} ms  {dt / base:5.2f}× periodic")


if __name__ == "__main__":
    main()
