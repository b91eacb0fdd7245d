"""Benchmark: the CurvedTrack FMU per communication step, and the build time.

Run with ``.venv/bin/python benchmarks/bench_fmu.py``.

1. Build: receptance table + rational fit + FMU packaging for the default two-contact
   Table 3 track (target: under 8 s together). The baselines in the same run are the
   table by κ quadrature (the earlier solver) and the fit with the earlier settings (order
   search from 40 pole pairs, 10 relocations on every table frequency). The ballasted
   track (`ballasted_60e1`, sleepers on ballast) builds the same way (target: under 8 s).
2. Wall time per step — set the 4 forces, get the 4 displacements, doStep — through fmpy's
   FMU2Slave for (a) the pythonfmu CurvedTrack, (b) a trivial pythonfmu FMU with the same
   interface that does nothing (the overhead floor of pythonfmu + fmpy), (c) the native
   CurvedTrack (target: at most 1.5x (d)), (d) the native runtime with a one-pole model
   (the overhead floor of a native FMU + fmpy), and (e) the model stepped in plain Python
   without an FMU (`fmu_src.track_runtime.stepper`).
3. The native CurvedTrack in the plain C host of the tests (``tests/native/host.c``,
   compiled here with ``-O2``): fmi2Instantiate + fmi2FreeInstance (target: at most 5 ms)
   and one step (target: at most 1 µs).

Each per-step time is the best of ``--repeat`` runs of ``--steps`` steps.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from pythonfmu.builder import FmuBuilder

from curvetrack_core import ballasted_60e1, metro_gb60
from curvetrack_core.rational import fit_table
from curvetrack_core.table import build_table
from fmu_src import native_build
from fmu_src.build import build_description, build_fmu, default_contacts, read_fmu_model
from fmu_src.track_runtime.model_file import model_text
from fmu_src.track_runtime.stepper import Stepper

HERE = Path(__file__).resolve().parent
HOST = HERE.parent / "tests" / "native" / "host.c"
CH = [f"{d}_{i}" for i in (1, 2) for d in ("vertical", "lateral")]


def per_step(fmu: Path, identifier: str, steps: int, repeat: int) -> float:
    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzip = extract(fmu, tempfile.mkdtemp(prefix="curvetrack_bench_"))
    s = FMU2Slave(
        guid=md.guid, unzipDirectory=unzip, modelIdentifier=identifier, instanceName="bench"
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
    for r in range(repeat):
        t_start = r * steps * h  # communication time runs on across repeats
        t0 = time.perf_counter()
        for k in range(steps):
            s.setReal(ins, [u[k], 0.0, u[k], 0.0])
            s.getReal(outs)
            s.doStep(t_start + k * h, h)
        best = min(best, (time.perf_counter() - t0) / steps)
    s.terminate()
    s.freeInstance()
    shutil.rmtree(unzip, ignore_errors=True)
    return best


def native_floor(table, model, out: Path) -> Path:
    """The native runtime with a one-pole model of the same channels: the per-call cost of
    a native FMU through fmpy with (almost) no model work."""
    m = len(model.channels)
    fit = {
        "channels": list(model.channels),
        "poles": [],
        "residues": [],
        "real_poles": [-1000.0],
        "real_residues": [[[1e-9 * (i == j) for j in range(m)] for i in range(m)]],
        "D": [[0.0] * m for _ in range(m)],
    }
    build = build_description(table, model) | {"order": 1}
    return native_build.build_native_fmu(model_text(fit, build), out)


def c_host(fmu: Path, tmp: Path, steps: int, repeat: int) -> tuple[float, float]:
    """(fmi2Instantiate s, s per step) of the native FMU in the plain C host, best of
    ``repeat`` runs."""
    exe = tmp / "host"
    subprocess.run(
        ["cc", "-std=c99", "-O2", f"-I{native_build.fmi_headers_dir()}", str(HOST), "-o", str(exe)]
        + ["-ldl", "-lm"],
        check=True,
    )
    unzip = tmp / "native_unzipped"
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(unzip)
    plat, ext = native_build.platform_dir()
    lib = unzip / "binaries" / plat / f"{native_build.MODEL_IDENTIFIER}{ext}"
    guid = read_model_description(fmu).guid
    inst, step = np.inf, np.inf
    for _ in range(repeat):
        out = subprocess.run(
            [str(exe), str(lib), (unzip / "resources").as_uri(), guid, str(steps)]
            + [str(steps + 1), "time"],
            check=True,
            capture_output=True,
            text=True,
        ).stdout
        inst = min(inst, float(re.search(r"instantiate_s (\S+)", out).group(1)))
        step = min(step, float(re.search(r"step_s (\S+)", out).group(1)))
    return inst, step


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
        t4 = time.perf_counter()
        old = fit_table(table, start_pairs=40, iterations=10, relocation_points=None)
        t_old = time.perf_counter() - t4
        t5 = time.perf_counter()
        old_table = build_table(track, default_contacts(track), method="quadrature")
        t_old_table = time.perf_counter() - t5
        diff = np.abs(old_table.H - table.H).max() / np.abs(table.H).max()
        print(
            f"[1] build: table {t1 - t0:.1f} s ({table.freqs.size} frequencies), fit "
            f"{t2 - t1:.1f} s (order {model.order}), FMU {t3 - t2:.1f} s; total {total:.1f} s"
            f"  (target < 8 s: {'met' if total < 8 else 'NOT met'})"
        )
        print(
            f"    earlier paths, same run: the table by κ quadrature {t_old_table:.1f} s"
            f" ({t_old_table / (t1 - t0):.1f}x; max difference {diff:.0e} of the largest"
            f" entry), the fit with the earlier settings {t_old:.1f} s (order {old.order},"
            f" {t_old / (t2 - t1):.1f}x); old build total about"
            f" {t_old_table + t_old + t3 - t2:.1f} s"
        )
        ballasted = ballasted_60e1()
        t6 = time.perf_counter()
        b_table = build_table(ballasted, default_contacts(ballasted))
        t7 = time.perf_counter()
        b_model = fit_table(b_table)
        t8 = time.perf_counter()
        build_fmu(ballasted, tmp / "Ballasted.fmu", table=b_table.with_fit(b_model.to_dict()))
        t9 = time.perf_counter()
        print(
            f"    ballasted track (sleepers on ballast): table {t7 - t6:.1f} s, fit "
            f"{t8 - t7:.1f} s (order {b_model.order}), FMU {t9 - t8:.1f} s; total "
            f"{t9 - t6:.1f} s (target < 8 s: {'met' if t9 - t6 < 8 else 'NOT met'})"
        )
        floor = FmuBuilder.build_FMU(HERE / "overhead_floor_slave.py", dest=tmp / "Floor.fmu")
        native = build_fmu(
            track,
            tmp / "native" / "CurvedTrack.fmu",
            table=table.with_fit(model.to_dict()),
            runtime="native",
        )
        nfloor = native_floor(table, model, tmp / "floor" / "CurvedTrack.fmu")
        t_fmu = per_step(fmu, "CurvedTrack", args.steps, args.repeat)
        t_floor = per_step(Path(floor), "OverheadFloor", args.steps, args.repeat)
        t_nat = per_step(native, "CurvedTrack", args.steps, args.repeat)
        t_nfloor = per_step(nfloor, "CurvedTrack", args.steps, args.repeat)
        t_py = plain_python(read_fmu_model(fmu), args.steps, args.repeat)
        t_inst, t_host = c_host(native, tmp, 10 * args.steps, args.repeat)
    print(
        "[2] per step through fmpy (set 4 forces, get 4 displacements, doStep), "
        f"order {model.order}:"
    )
    print(f"    (a) CurvedTrack, pythonfmu runtime  {1e6 * t_fmu:6.1f} µs")
    print(
        f"    (b) trivial pythonfmu FMU (floor)   {1e6 * t_floor:6.1f} µs  -> (a) = "
        f"{t_fmu / t_floor:.1f}x floor"
    )
    print(
        f"    (c) CurvedTrack, native runtime     {1e6 * t_nat:6.1f} µs  -> (a)/(c) = "
        f"{t_fmu / t_nat:.1f}x"
    )
    print(
        f"    (d) native, one-pole model (floor)  {1e6 * t_nfloor:6.1f} µs  -> (c) = "
        f"{t_nat / t_nfloor:.2f}x floor (target <= 1.5x: "
        f"{'met' if t_nat <= 1.5 * t_nfloor else 'NOT met'})"
    )
    print(
        f"    (e) plain Python model              {1e6 * t_py:6.1f} µs  -> pythonfmu wrapping "
        f"adds {1e6 * (t_fmu - t_py):.1f} µs"
    )
    print("[3] native CurvedTrack in the plain C host (tests/native/host.c, -O2):")
    print(
        f"    fmi2Instantiate {1e3 * t_inst:6.2f} ms (target <= 5 ms: "
        f"{'met' if t_inst <= 5e-3 else 'NOT met'})"
    )
    print(
        f"    one step        {1e6 * t_host:6.2f} µs (target <= 1 µs: "
        f"{'met' if t_host <= 1e-6 else 'NOT met'})"
    )


if __name__ == "__main__":
    main()
