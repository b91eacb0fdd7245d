"""The FMUs a scenario needs, built once and kept in a cache folder.

Each FMU's file name carries a hash of everything it is built from: the track parameters,
contacts and runtime (or the vehicle configuration), and a fingerprint of the source files
that go into the build (the solver, the fit, the FMU runtimes), so a cached FMU is reused
exactly when it would be rebuilt identically and an upgraded curvetrack never reuses an FMU
built by an older one. FMUs are written atomically (`fmu_src.packaging`), so an
interrupted build never leaves a broken cache entry.
"""

from __future__ import annotations

import functools
import hashlib
import json
import sys
from pathlib import Path

import curvetrack_core
import fmu_src
from curvetrack_core.params import Track
from fmu_src.build import RUNTIMES, build_fmu, build_rolling_fmu
from fmu_src.fmi import check_fmu_file

from .fmu import build_vehicle_fmu, vehicle_config
from .native_vehicle import build_native_vehicle_fmu
from .scenario import Scenario

#: Default cache folder.
DEFAULT_CACHE = Path("results") / "fmu_cache"


def cache_key(payload: dict) -> str:
    """16 hex digits of the SHA-256 of ``payload`` as canonical JSON."""
    text = json.dumps(payload, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@functools.cache
def source_fingerprint() -> str:
    """SHA-256 over the source files FMUs are built from (``curvetrack_core``, ``fmu_src``
    and ``vehicle_demo``: Python and C), in a fixed order."""
    digest = hashlib.sha256()
    roots = [Path(m.__file__).resolve().parent for m in (curvetrack_core, fmu_src)]
    for root in [*roots, Path(__file__).resolve().parent]:
        for path in sorted(p for ext in ("*.py", "*.c", "*.h") for p in root.rglob(ext)):
            digest.update(str(path.relative_to(root.parent)).encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def _track_path(
    track: Track,
    contacts: list[float],
    cache: Path,
    runtime: str,
    speed: float | None,
    support_changes: dict | None = None,
) -> Path:
    if runtime not in RUNTIMES:
        raise ValueError(f"runtime must be one of {', '.join(RUNTIMES)}, got {runtime!r}")
    key = cache_key(
        {
            "track": track.as_dict(),
            **({"support_changes": support_changes} if support_changes else {}),
            "contacts": contacts,
            "runtime": runtime,
            "rolling_speed": speed,
            "sources": source_fingerprint(),
        }
    )
    suffix = ("" if runtime == "pythonfmu" else f"-{runtime}") + ("-rolling" if speed else "")
    return Path(cache) / f"CurvedTrack{suffix}-{key}.fmu"


def _speed(sc: Scenario) -> float | None:
    return sc.speed if sc.contact == "rolling" else None


def _build_track(track: Track, path: Path, sc: Scenario, runtime: str) -> Path:
    if sc.contact == "rolling":
        return build_rolling_fmu(
            track, path, speed=sc.speed, contacts=sc.contacts, runtime=runtime,
            support_changes=sc.support_changes,
        )  # fmt: skip
    return build_fmu(
        track, path, contacts=sc.contacts, runtime=runtime, support_changes=sc.support_changes
    )


def _cached(path: Path, build) -> Path:
    """``path``, built unless the cache holds a sound FMU there; a corrupt one (truncated,
    failing its CRCs) is said so on stderr and rebuilt."""
    if path.exists():
        try:
            check_fmu_file(path)
            return path
        except ValueError as exc:
            print(f"curvetrack: {exc}; rebuilding it", file=sys.stderr)
            path.unlink()
    build(path)
    return path


def track_fmu_path(sc: Scenario, cache: Path, runtime: str = "pythonfmu") -> Path:
    """Where `track_fmu_for` keeps the track FMU of the scenario's (outer) rail."""
    return track_fmu_paths(sc, cache, runtime)[0]


def track_fmu_paths(sc: Scenario, cache: Path, runtime: str = "pythonfmu") -> list[Path]:
    """Where the track FMU of each simulated rail (outer first) is kept in ``cache``."""
    return [
        _track_path(t, sc.contacts, cache, runtime, _speed(sc), sc.support_changes)
        for _, t in sc.rail_tracks()
    ]


def track_fmu_of_rail(sc: Scenario, rail: int, cache: Path, runtime: str = "pythonfmu") -> Path:
    """The CurvedTrack FMU of rail ``rail`` (0 outer, 1 inner) of the scenario, built
    unless the cache holds it."""
    track = sc.rail_tracks()[rail][1]
    path = track_fmu_paths(sc, cache, runtime)[rail]
    return _cached(path, lambda p: _build_track(track, p, sc, runtime))


def track_fmus_for(sc: Scenario, cache: Path, runtime: str = "pythonfmu") -> list[Path]:
    """One CurvedTrack FMU per simulated rail, outer first (built once, cached);
    ``runtime`` as in `fmu_src.build.build_fmu`."""
    return [track_fmu_of_rail(sc, r, cache, runtime) for r in range(len(sc.rail_tracks()))]


def track_fmu_for(sc: Scenario, cache: Path, runtime: str = "pythonfmu") -> Path:
    """The CurvedTrack FMU for the scenario's (outer) rail and contacts (built once, cached)."""
    return track_fmus_for(sc, cache, runtime)[0]


def vehicle_fmu_path(sc: Scenario, cache: Path, runtime: str = "pythonfmu") -> Path:
    """Where `vehicle_fmu_for` keeps the scenario's TwoAxleVehicle FMU."""
    if runtime not in RUNTIMES:
        raise ValueError(f"runtime must be one of {', '.join(RUNTIMES)}, got {runtime!r}")
    key = cache_key(
        {"vehicle": vehicle_config(sc), "runtime": runtime, "sources": source_fingerprint()}
    )
    suffix = "" if runtime == "pythonfmu" else f"-{runtime}"
    return Path(cache) / f"TwoAxleVehicle{suffix}-{key}.fmu"


def vehicle_fmu_for(sc: Scenario, cache: Path, runtime: str = "pythonfmu") -> Path:
    """The TwoAxleVehicle FMU of the scenario (built once, cached), in the pythonfmu
    runtime (`fmu.build_vehicle_fmu`) or the native one
    (`native_vehicle.build_native_vehicle_fmu`)."""
    path = vehicle_fmu_path(sc, cache, runtime)
    build = build_vehicle_fmu if runtime == "pythonfmu" else build_native_vehicle_fmu
    return _cached(path, lambda p: build(sc, p))
