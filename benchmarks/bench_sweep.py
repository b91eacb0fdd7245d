"""Benchmark: parameter studies on Dask (`curvetrack sweep`, issue 13's targets).

Run with ``.venv/bin/python benchmarks/bench_sweep.py``.

In one run:

1. An 8-point co-simulation study (the sinusoid scenario, rolling contacts, 0.5 s each,
   roughness amplitude × wavelength, native FMUs) on 2 local workers against the same
   points one by one in this process without Dask (target: at least 1.7x faster on the
   2-core machine). The FMUs are built before timing and copied into both results
   folders, so both runs time the co-simulations only.
2. The per-point overhead of a frequency study (8 tracks, mobility and decay rates) on a
   one-worker Dask cluster (`studies.cluster.connect(1)`, as ``--workers 1`` starts it) against the
   plain loop (target: below 5 %). The cluster is started and the imports are done on the
   worker before timing: both are paid once per study, not per point.
"""

from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path

from studies.cluster import connect
from studies.execution import run_sweep
from studies.store import read_table
from studies.study_file import apply, load_study
from studies.tasks import build_track, build_vehicle

COSIM = """[study]
kind = "co-simulation"
base = "{base}"
runtime = "native"

[axes]
"roughness.amplitude" = [1e-5, 2e-5, 3e-5, 4e-5]
"roughness.wavelength" = [0.05, 0.08]
"""

FREQUENCY = """[study]
kind = "frequency"

[axes]
"track.R" = [150.0, 300.0, 600.0, inf]
"track.kv" = [40e6, 120e6]
"""


def main() -> None:
    from vehicle_demo.scenario import builtin

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        # [2] first, on an idle machine: the co-simulation part starts and stops clusters.
        (tmp / "freq.toml").write_text(FREQUENCY)
        fstudy = load_study(tmp / "freq.toml")
        t0 = time.perf_counter()
        run_sweep(fstudy, tmp / "loop", workers=0, progress=False)
        t_loop = time.perf_counter() - t0
        client, cluster = connect(1)  # as `curvetrack sweep --workers 1` starts it
        try:
            # Imports are paid once per worker, before the first point: not per point.
            client.run(lambda: __import__("studies.tasks") and __import__("curvetrack_core"))
            t0 = time.perf_counter()
            run_sweep(
                fstudy, tmp / "one_worker", scheduler=cluster.scheduler_address, progress=False
            )
            t_one = time.perf_counter() - t0
        finally:
            client.close()
            cluster.close()
        over = t_one / t_loop - 1
        n = len(fstudy.points())
        print(
            f"[2] {n}-point frequency study: plain loop {t_loop:.1f} s ({t_loop / n:.2f} s per "
            f"point), one Dask worker {t_one:.1f} s -> overhead {100 * over:+.1f} % per point "
            f"(target < 5 %: {'met' if over < 0.05 else 'NOT met'})"
        )
        base = tmp / "base.toml"
        base.write_text(builtin("sinusoid").read_text().replace("duration = 0.3", "duration = 0.5"))
        (tmp / "cosim.toml").write_text(COSIM.format(base=base))
        study = load_study(tmp / "cosim.toml")
        warm = tmp / "warm_cache"
        t0 = time.perf_counter()
        for p in study.points():
            data = apply(study.base, p.values)
            build_track(data, 0, str(warm), study.runtime)
            build_vehicle(data, str(warm), study.runtime)
        t_build = time.perf_counter() - t0
        for name in ("serial", "dask"):
            shutil.copytree(warm, tmp / name / "fmu_cache")
        t0 = time.perf_counter()
        serial = run_sweep(study, tmp / "serial", workers=0, progress=False)
        t_serial = time.perf_counter() - t0
        t0 = time.perf_counter()
        dask = run_sweep(study, tmp / "dask", workers=2, progress=False)
        t_dask = time.perf_counter() - t0
        same = [r["wheel_1.dynamic_factor [-]"] for r in read_table(serial.table)] == [
            r["wheel_1.dynamic_factor [-]"] for r in read_table(dask.table)
        ]
        speedup = t_serial / t_dask
        print(
            f"[1] 8-point co-simulation study (0.5 s each, native FMUs; FMUs built before timing "
            f"in "
            f"{t_build:.0f} s): serial {t_serial:.1f} s, 2 Dask workers {t_dask:.1f} s (cluster "
            f"start-up included) -> {speedup:.2f}x (target >= 1.7x: "
            f"{'met' if speedup >= 1.7 else 'NOT met'}); identical rows: {same}"
        )


if __name__ == "__main__":
    main()
