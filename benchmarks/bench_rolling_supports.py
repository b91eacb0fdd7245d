"""Benchmark: the rolling track model over a changed support against the periodic rolling
model, in the same run.

Run with ``.venv/bin/python benchmarks/bench_rolling_supports.py`` (or ``make bench``).

The default two contacts (wheelbase 2.5 m) rolling at 80 km/h on the metro track, R =
300 m, periodic and with one failed fastener (kv = cv = 0) 8 supports ahead:

1. the build of the model file (`fmu_src.build.rolling_model_text`: the moving table and
   its fits; with the change also the changed supports' fits), once each;
2. a communication step of the runtime (`fmu_src.track_runtime.local.track_stepper`: set
   the forces, read displacements, velocities and the compliance, step 20 µs), the best
   of ``--repeat`` runs of ``--steps`` steps, the contacts within the change's window;
3. the same step of the FMU in each runtime through fmpy (set the forces, read the
   displacements and the compliance, doStep).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from timing import best_of

from curvetrack_core import metro_gb60
from fmu_src.build import default_contacts, package_track, rolling_model_text
from fmu_src.fmi import FmuInstance
from fmu_src.track_runtime.local import track_stepper
from fmu_src.track_runtime.model_file import read_model


def _steps(model: dict, n: int) -> None:
    st = track_stepper(model)
    F = np.array([64e3, 5e3, 64e3, 5e3])
    st.reset(F)
    for _ in range(n):
        st.set_input(F)
        st.outputs()
        st.compliance()
        st.step(2e-5)


def _fmu_steps(fmu, n: int) -> None:
    with FmuInstance(fmu, "bench") as f:
        s, vr = f.slave, f.vr
        names = ["vertical_1", "lateral_1", "vertical_2", "lateral_2"]
        ins = [vr[f"force_{c}"] for c in names]
        outs = [vr[f"disp_{c}"] for c in names]
        outs += [vr[f"compliance_{a}__{b}"] for a in names for b in names]
        F = [64e3, 5e3, 64e3, 5e3]
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setReal(ins, F)
        s.exitInitializationMode()
        for k in range(n):
            s.setReal(ins, F)
            s.getReal(outs)
            s.doStep(currentCommunicationPoint=k * 2e-5, communicationStepSize=2e-5)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--steps", type=int, default=5000)
    args = ap.parse_args()
    track = metro_gb60(R=300.0)
    speed = 22.222
    j = int(np.floor(default_contacts(track)[0] / track.L)) + 8
    models, builds, texts = {}, {}, {}
    for name, changes in (("periodic", None), ("1 failed fastener", {j: {"kv": 0.0, "cv": 0.0}})):
        t0 = time.perf_counter()
        texts[name] = rolling_model_text(track, speed=speed, support_changes=changes)
        builds[name] = time.perf_counter() - t0
        models[name] = read_model(texts[name])
    base = builds["periodic"]
    print("rolling build (model file), metro track R = 300 m, 80 km/h, 2 contacts")
    for name, dt in builds.items():
        print(f"  {name:20s} {dt:7.1f} s  {dt / base:5.2f}× periodic")
    print(f"rolling step, best of {args.repeat} runs of {args.steps} steps")
    base = None
    for name, model in models.items():
        dt, _ = best_of(lambda m=model: _steps(m, args.steps), args.repeat)
        per = dt / args.steps
        base = per if base is None else base
        print(f"  {name:20s} {1e6 * per:7.1f} µs/step  {per / base:5.2f}× periodic")
    for runtime in ("pythonfmu", "native"):
        print(f"{runtime} FMU step through fmpy, best of {args.repeat} runs of {args.steps} steps")
        base = None
        with tempfile.TemporaryDirectory() as tmp:
            for name, text in texts.items():
                fmu = package_track(text, Path(tmp) / f"{len(name)}.fmu", runtime)
                dt, _ = best_of(lambda f=fmu: _fmu_steps(f, args.steps), args.repeat)
                per = dt / args.steps
                base = per if base is None else base
                print(f"  {name:20s} {1e6 * per:7.1f} µs/step  {per / base:5.2f}× periodic")


if __name__ == "__main__":
    main()
