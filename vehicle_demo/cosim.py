"""Running a scenario end to end: FMUs from the cache, the master, the results.

`run_fmus` co-simulates a scenario on given FMU files; `run_scenario` builds (or reuses)
the FMUs, runs and writes the results. The algorithm is in `master`, the two sides in
`participants`, the FMU cache in `fmu_cache` and the outputs in `results`.
"""

from __future__ import annotations

from pathlib import Path

from .fmu_cache import DEFAULT_CACHE, track_fmus_for, vehicle_fmu_for
from .master import CosimError, run
from .participants import FmuTrack, FmuVehicle, TrackGroup
from .results import summary, write_results
from .scenario import Scenario


def run_fmus(
    sc: Scenario, track_fmu: Path | list[Path], vehicle_fmu: Path, *, progress: bool = False
) -> dict:
    """`master.run` on the given FMUs (closing them afterwards); ``track_fmu`` is one path
    or, with two rails, ``[outer, inner]`` (two instances of CurvedTrack in this process)."""
    opened = []
    try:
        if isinstance(track_fmu, (list, tuple)):
            for j, p in enumerate(track_fmu):
                opened.append(FmuTrack(p, name=f"track_{j}"))
            track = TrackGroup(list(opened))
        else:
            track = FmuTrack(track_fmu)
            opened.append(track)
        vehicle = FmuVehicle(vehicle_fmu)
        opened.append(vehicle)
        return run(sc, track, vehicle, progress=progress)
    finally:
        for p in opened:
            p.close()


def run_scenario(
    sc: Scenario,
    out_dir: Path,
    *,
    cache: Path | None = None,
    progress: bool = True,
    runtime: str = "pythonfmu",
) -> dict:
    """Build (or reuse) both FMUs, co-simulate, write the outputs; returns the summary.
    ``runtime``: the runtime of both FMUs (`fmu_src.build.RUNTIMES`). On an FMU failure the
    results so far are written and CosimError is raised."""
    cache = DEFAULT_CACHE if cache is None else Path(cache)
    t_fmus = track_fmus_for(sc, cache, runtime)
    v_fmu = vehicle_fmu_for(sc, cache, runtime)
    try:
        res = run_fmus(sc, t_fmus, v_fmu, progress=progress)
    except CosimError as exc:
        if exc.has_results:
            write_results(sc, exc.partial, out_dir)
        raise
    write_results(sc, res, out_dir)
    return summary(sc, res)
