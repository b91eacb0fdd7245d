"""Running a scenario end to end: FMUs from the cache, the master, the results.

`run_fmus` co-simulates a scenario on given FMU files; `run_scenario` builds (or reuses)
the FMUs, runs and writes the results. The algorithm is in `master`, the two sides in
`participants`, the FMU cache in `fmu_cache` and the outputs in `results`.
"""

from __future__ import annotations

import math
from pathlib import Path

from curvetrack_core.params import Track
from fmu_src.build import model_track, read_fmu_model

from .fmu_cache import DEFAULT_CACHE, track_fmus_for, vehicle_fmu_for
from .master import CosimError, deferred_interrupt, run
from .participants import FmuTrack, FmuVehicle, TrackGroup
from .results import summary, write_results
from .scenario import Scenario

#: How the two FMUs are coupled: co-simulation (the implicit master) or model exchange.
INTERFACES = ("cs", "me")


def check_track_fmu(sc: Scenario, track: Track, fmu: Path) -> None:
    """ValueError unless the CurvedTrack FMU ``fmu`` was built for ``track`` (one rail of
    ``sc``), the scenario's contact positions and its contact mode (rolling at the
    scenario's speed, or fixed): a track FMU of another build would run without complaint
    and give the forces of another track."""
    model = read_fmu_model(fmu)
    speed = model.get("speed_m_per_s")
    built = f"rolling at {speed:g} m/s" if speed is not None else "fixed contacts"
    wanted = f"rolling at {sc.speed:g} m/s" if sc.contact == "rolling" else "fixed contacts"
    if (speed is None) != (sc.contact != "rolling") or (
        speed is not None and not math.isclose(speed, sc.speed, rel_tol=1e-9)
    ):
        raise ValueError(f"{fmu} was built for {built}, the scenario has {wanted}")
    got = model["contacts_m"]
    if len(got) != len(sc.contacts) or not all(
        math.isclose(a, b, rel_tol=0, abs_tol=1e-9) for a, b in zip(got, sc.contacts, strict=False)
    ):
        raise ValueError(f"{fmu} was built for contacts {got} m, the scenario has {sc.contacts} m")
    if model["support_changes"] != sc.support_changes:
        raise ValueError(
            f"{fmu} was built with the support changes {model['support_changes'] or 'none'}, "
            f"the scenario has {sc.support_changes or 'none'}"
        )
    built_track = model_track(model)
    if built_track != track:
        name = next(k for k, v in track.as_dict().items() if built_track.as_dict()[k] != v)
        raise ValueError(
            f"{fmu} was built for a track with {name} = {built_track.as_dict()[name]}, the "
            f"scenario's rail has {name} = {track.as_dict()[name]}"
        )


def run_fmus(
    sc: Scenario, track_fmu: Path | list[Path], vehicle_fmu: Path, *, progress: bool = False
) -> dict:
    """`master.run` on the given FMUs (closing them afterwards); ``track_fmu`` is one path
    or, with two rails, ``[outer, inner]`` (two instances of CurvedTrack in this process),
    each checked against the scenario first (`check_track_fmu`)."""
    paths = list(track_fmu) if isinstance(track_fmu, (list, tuple)) else [track_fmu]
    rails = sc.rail_tracks()
    if len(paths) != len(rails):
        raise ValueError(f"the scenario has {len(rails)} rail(s), got {len(paths)} track FMU(s)")
    for path, (_, track) in zip(paths, rails, strict=True):
        if not Path(path).exists():
            raise ValueError(f"FMU {path} does not exist")
        check_track_fmu(sc, track, Path(path))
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
    interface: str = "cs",
) -> dict:
    """Build (or reuse) both FMUs, co-simulate, write the outputs; returns the summary.
    ``runtime``: the runtime of both FMUs (`fmu_src.build.RUNTIMES`). ``interface``:
    ``"cs"``, co-simulation by the implicit master (`master.run`), or ``"me"``, both FMUs
    in model exchange integrated together as one ODE (`exchange.run`; native runtime, one
    rail). On an FMU failure the results so far are written and CosimError is raised."""
    if interface not in INTERFACES:
        raise ValueError(f"interface must be one of {INTERFACES}, got {interface!r}")
    if interface == "me" and (runtime != "native" or sc.rails != 1):
        raise ValueError(
            "model exchange (interface me) needs the native runtime (the pythonfmu FMUs are "
            "co-simulation only) and one rail"
        )
    cache = DEFAULT_CACHE if cache is None else Path(cache)
    t_fmus = track_fmus_for(sc, cache, runtime)
    v_fmu = vehicle_fmu_for(sc, cache, runtime)
    try:
        if interface == "me":
            from .exchange import run as run_exchange

            for path, (_, track) in zip(t_fmus, sc.rail_tracks(), strict=True):
                check_track_fmu(sc, track, Path(path))
            res = run_exchange(sc, t_fmus[0], v_fmu, progress=progress)
        else:
            res = run_fmus(sc, t_fmus, v_fmu, progress=progress)
    except CosimError as exc:
        if exc.has_results:
            _write(sc, exc.partial, out_dir, incomplete=str(exc))
        raise
    _write(sc, res, out_dir)
    return summary(sc, res)


def _write(sc: Scenario, res: dict, out_dir: Path, incomplete: str | None = None) -> None:
    """`write_results` with Ctrl-C deferred until the files are written: a second Ctrl-C
    after the one that stopped the run would otherwise leave no file at all."""
    with deferred_interrupt():
        write_results(sc, res, out_dir, incomplete=incomplete)
