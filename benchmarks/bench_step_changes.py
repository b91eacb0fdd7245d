"""Benchmark: the cost of a communication step that changes at every call.

Run with ``.venv/bin/python benchmarks/bench_step_changes.py``.

The CurvedTrack FMUs of the default scenario (stationary: fixed contacts; rolling:
80 km/h), built through the FMU cache, per step (set 4 forces, get 4 displacements,
doStep):

- ``native``: the native FMU in the plain C host of the tests (``tests/native/host.c``
  with ``-O2``; the step sizes computed before the timed loop);
- ``python``: the same model stepped by the Python runtime alone
  (`fmu_src.track_runtime`, what the pythonfmu FMUs run);
- ``pythonfmu``: the pythonfmu FMU through fmpy's ``FMU2Slave`` calls, what a master
  pays for it (pythonfmu's and fmpy's per-call cost included).

Step patterns around h = 2e-5 s:

- ``fixed``: h at every call (the baseline);
- ``jitter``: ``(k+1)h − kh``, what fmpy passes: equal to h but in the last bits;
- ``cycle9``: nine sizes in turn;
- ``vary``: ``h (1 + 0.25 sin 0.7k)``, a new size at every call.

Issue 21 asks for at most 2× fixed for each. The native runtime derives a new size from
the nearest exactly computed one (``CT_ANCHOR_RHO`` in ``native/curvetrack_model.h``,
the series in ``native/curvetrack_hold.c``); the Python runtime computes every size
exactly. Each time is the best of ``--repeat`` runs, the patterns taking turns within
each repeat.
"""

from __future__ import annotations

import argparse
import math
import re
import shutil
import subprocess
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np
from fmpy import read_model_description

from fmu_src import native_build
from fmu_src.build import read_fmu_model
from fmu_src.track_runtime.rolling import RollingStepper
from fmu_src.track_runtime.stepper import Stepper
from vehicle_demo.fmu_cache import DEFAULT_CACHE, track_fmu_for
from vehicle_demo.scenario import builtin, from_mapping, load

HERE = Path(__file__).resolve().parent
HOST = HERE.parent / "tests" / "native" / "host.c"
PATTERNS = ("fixed", "jitter", "cycle9", "vary")
H = 2e-5


def steps_of(pattern: str, n: int) -> list[float]:
    """The step sizes (s) of ``pattern``, as tests/native/host.c computes them."""
    k = np.arange(n)
    if pattern == "fixed":
        return [H] * n
    if pattern == "jitter":
        return [float((i + 1) * H - i * H) for i in range(n)]
    if pattern == "cycle9":
        return list(H * (1.0 + 0.1 * (k % 9)))
    return list(H * (1.0 + 0.25 * np.sin(0.7 * k)))


def c_host_step(fmu: Path, tmp: Path, pattern: str, steps: int) -> float:
    """Seconds per step of the native FMU in the plain C host, one run."""
    exe = tmp / "host"
    if not exe.exists():
        subprocess.run(
            ["cc", "-std=c99", "-O2", f"-I{native_build.fmi_headers_dir()}", str(HOST)]
            + ["-o", str(exe), "-ldl", "-lm"],
            check=True,
        )
    unzip = tmp / fmu.stem
    if not unzip.exists():
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall(unzip)
    plat, ext = native_build.platform_dir()
    lib = unzip / "binaries" / plat / f"{native_build.MODEL_IDENTIFIER}{ext}"
    guid = read_model_description(fmu).guid
    out = subprocess.run(
        [str(exe), str(lib), (unzip / "resources").as_uri(), guid, str(steps)]
        + [str(steps + 1), "time", "1", pattern],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return float(re.search(r"step_s (\S+)", out).group(1))


def python_step(model: dict, pattern: str, steps: int) -> float:
    """Seconds per step (set forces, outputs, step) of the Python runtime, one run."""
    hs = steps_of(pattern, steps)
    u = 5e4 + 1e3 * np.sin(np.arange(steps) * 0.01)
    st = RollingStepper.from_model(model) if "harmonics" in model else Stepper(model)
    st.reset(np.array([5e4, 0.0, 5e4, 0.0]))
    t0 = time.perf_counter()
    for k in range(steps):
        st.set_input(np.array([u[k], 0.0, u[k], 0.0]))
        st.outputs()
        st.step(hs[k])
    return (time.perf_counter() - t0) / steps


def pythonfmu_step(fmu: Path, pattern: str, steps: int) -> float:
    """Seconds per step (setReal of 4 forces, getReal of 4 displacements, doStep) of the
    pythonfmu FMU through fmpy, one run."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    ins = [vr[f"force_{d}_{i}"] for i in (1, 2) for d in ("vertical", "lateral")]
    outs = [vr[f"disp_{d}_{i}"] for i in (1, 2) for d in ("vertical", "lateral")]
    unzipped = extract(str(fmu))
    try:
        slave = FMU2Slave(
            guid=md.guid,
            unzipDirectory=unzipped,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName="bench",
        )
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.exitInitializationMode()
        hs = steps_of(pattern, steps)
        u = 5e4 + 1e3 * np.sin(np.arange(steps) * 0.01)
        t = 0.0
        t0 = time.perf_counter()
        for k in range(steps):
            slave.setReal(ins, [float(u[k]), 0.0, float(u[k]), 0.0])
            slave.getReal(outs)
            slave.doStep(t, hs[k])
            t += hs[k]
        dt = (time.perf_counter() - t0) / steps
        slave.terminate()
        slave.freeInstance()
    finally:
        shutil.rmtree(unzipped, ignore_errors=True)
    return dt


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=20000, help="steps per native run")
    ap.add_argument("--python-steps", type=int, default=400, help="steps per Python run")
    ap.add_argument("--fmu-steps", type=int, default=1500, help="steps per pythonfmu run")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    sc = load(builtin("default"))
    scenarios = {"stationary": from_mapping(dict(sc.source, contact="fixed")), "rolling": sc}
    with tempfile.TemporaryDirectory(prefix="curvetrack_bench_") as tmp:
        for name, scenario in scenarios.items():
            fmu = track_fmu_for(scenario, DEFAULT_CACHE, "native")
            py_fmu = track_fmu_for(scenario, DEFAULT_CACHE, "pythonfmu")
            model = read_fmu_model(fmu)
            # The patterns take turns within each repeat: a slow spell of this machine
            # (±30 % between runs) then costs every pattern alike rather than one ratio.
            c = dict.fromkeys(PATTERNS, math.inf)
            py = dict.fromkeys(PATTERNS, math.inf)
            pf = dict.fromkeys(PATTERNS, math.inf)
            for _ in range(args.repeat):
                for p in PATTERNS:
                    c[p] = min(c[p], c_host_step(fmu, Path(tmp), p, args.steps))
                    py[p] = min(py[p], python_step(model, p, args.python_steps))
                    pf[p] = min(pf[p], pythonfmu_step(py_fmu, p, args.fmu_steps))
            for p in PATTERNS:
                print(
                    f"{name:10s} {p:7s} native {1e6 * c[p]:7.2f} µs ({c[p] / c['fixed']:4.2f}x)"
                    f"   python {1e6 * py[p]:6.1f} µs ({py[p] / py['fixed']:4.2f}x)"
                    f"   pythonfmu {1e6 * pf[p]:6.1f} µs ({pf[p] / pf['fixed']:4.2f}x)"
                )


if __name__ == "__main__":
    main()
