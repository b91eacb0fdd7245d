"""Work done on the workers: one point, and the FMU builds points share (module-level
functions: Dask pickles them by reference)."""

from __future__ import annotations

from pathlib import Path

from .metrics import cosim_metrics, frequency_metrics
from .store import staged


def run_point(
    kind: str, data: dict, folder: str, *, decay: bool = True, fmus: tuple | None = None
) -> dict:
    """Compute one point and write its outputs into ``folder`` (atomically); returns its
    metrics. ``data``: the point's scenario mapping; ``fmus``: ``(track FMU paths,
    vehicle FMU path)`` of a co-simulation point. Errors propagate (the caller records
    them)."""
    from vehicle_demo.scenario import from_mapping

    sc = from_mapping(data, source=f"point {Path(folder).name}")
    if kind == "frequency":
        metrics, files = frequency_metrics(sc.track, decay=decay)
        with staged(Path(folder)) as tmp:
            for name, text in files.items():
                (tmp / name).write_text(text, encoding="utf-8")
        return metrics
    from vehicle_demo import cosim, results

    tracks, vehicle = fmus
    res = cosim.run_fmus(sc, [Path(p) for p in tracks], Path(vehicle))
    with staged(Path(folder)) as tmp:
        results.write_results(sc, res, tmp)
    return cosim_metrics(results.summary(sc, res))


def build_track(data: dict, rail: int, cache: str, runtime: str) -> str:
    """Build (unless cached) the track FMU of rail ``rail`` of the scenario ``data``."""
    from vehicle_demo import fmu_cache
    from vehicle_demo.scenario import from_mapping

    return str(fmu_cache.track_fmu_of_rail(from_mapping(data), rail, Path(cache), runtime))


def build_vehicle(data: dict, cache: str, runtime: str) -> str:
    """Build (unless cached) the vehicle FMU of the scenario ``data``."""
    from vehicle_demo import fmu_cache
    from vehicle_demo.scenario import from_mapping

    return str(fmu_cache.vehicle_fmu_for(from_mapping(data), Path(cache), runtime))


def point_task(kind, data, folder, decay, tracks, vehicle, *built):
    # ``built``: the build tasks' results, passed so that Dask runs this after them.
    return run_point(kind, data, folder, decay=decay, fmus=(tracks, vehicle))
