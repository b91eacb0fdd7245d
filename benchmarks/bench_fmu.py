"""Benchmark: the CurvedTrack FMU per communication step, and the build time.

Run with ``.venv/bin/python benchmarks/bench_fmu.py``.

1. Build: receptance table + rational fit + FMU packaging for the default two-contact
   Table 3 track (target: under 60 s together).
2. Wall time per step — set the 4 forces, get the 4 displacements, doStep — through fmpy's
   FMU2Slave for (a) CurvedTrack (target: at most 20 µs), (b) a trivial pythonfmu FMU with
   the same interface that does nothing (the overhead floor of pythonfmu + fmpy), and
   (c) the same model stepped in plain Python without an FMU (`fmu_src.stepper`).

Each per-step time is the best of ``--repeat`` runs of ``--steps`` steps.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from pythonfmu.builder import FmuBuilder

from curvetrack_core import metro_gb60
from curvetrack_core.rational import fit_table
from curvetrack_core.table import build_table
from fmu_src.build import build_fmu, default_contacts, read_fmu_model
from fmu_src.stepper import Stepper

HERE = Path(__file__).resolve().parent
CH = [f"{d}_{i}" for i in (1, 2) for d in ("vertical", "lateral")]


def per_step(fmu: Path, identifier: str, steps: int, repeat: int) -> float:
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(
        guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier=identifier, instanceName="bench"
    )
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    ins = [vr[f"force_{c}"] for c in CH]
    outs = [vr[f"disp_{c}"] for c in CH]
    h = 2e-5
    u = (5e4 + 1e3 * np.sin(np.arange(steps) * 0.01)).tolist()
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for k in range(steps):
            s.setReal(ins, [u[k], 0.0, u[k], 0.0])
            s.getReal(outs)
            s.doStep(k * h, h)
        best = min(best, (time.perf_counter() - t0) / steps)
    s.terminate()
    s.freeInstance()
    return best


def plain_python(model: dict, steps: int, repeat: int) -> float:
    st = Stepper(model)
    h = 2e-5
    u = 5e4 + 1e3 * np.sin(np.arange(steps) * 0.01)
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for k in range(steps):
            st.set_input(np.array([u[k], 0.0, u[k], 0.0]))
            st.outputs()
            st.step(h)
        best = min(best, (time.perf_counter() - t0) / steps)
    return best


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=20000)
    p.add_argument("--repeat", type=int, default=3)
    args = p.parse_args()
    track = metro_gb60()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        table = build_table(track, default_contacts(track))
        t1 = time.perf_counter()
        model = fit_table(table)
        t2 = time.perf_counter()
        fmu = build_fmu(track, tmp / "CurvedTrack.fmu", table=table.with_fit(model.to_dict()))
        t3 = time.perf_counter()
        total = t3 - t0
        print(
            f"[1] build: table {t1 - t0:.1f} s ({table.freqs.size} frequencies), fit "
            f"{t2 - t1:.1f} s (order {model.order}), FMU {t3 - t2:.1f} s; total {total:.1f} s"
            f"  (target < 60 s: {'met' if total < 60 else 'NOT met'})"
        )
        floor = FmuBuilder.build_FMU(HERE / "overhead_floor_slave.py", dest=tmp / "Floor.fmu")
        t_fmu = per_step(fmu, "CurvedTrack", args.steps, args.repeat)
        t_floor = per_step(Path(floor), "OverheadFloor", args.steps, args.repeat)
        t_py = plain_python(read_fmu_model(fmu), args.steps, args.repeat)
    print(f"[2] per step (set 4 forces, get 4 displacements, doStep), order {model.order}:")
    print(
        f"    CurvedTrack FMU      {1e6 * t_fmu:6.1f} µs  (target <= 20 µs: "
        f"{'met' if t_fmu <= 20e-6 else 'NOT met'})"
    )
    print(
        f"    trivial FMU (floor)  {1e6 * t_floor:6.1f} µs  -> CurvedTrack = "
        f"{t_fmu / t_floor:.1f}x floor"
    )
    print(
        f"    plain Python model   {1e6 * t_py:6.1f} µs  -> FMU wrapping adds "
        f"{1e6 * (t_fmu - t_py):.1f} µs"
    )


if __name__ == "__main__":
    main()
