"""The FMUs a scenario needs, built once and kept in a cache folder.

Each FMU's file name carries a hash of everything it is built from (track parameters and
contacts; the vehicle configuration), so a cached FMU is reused exactly when it would be
rebuilt identically. FMUs are written atomically (`fmu_src.packaging`), so an
interrupted build never leaves a broken cache entry.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from curvetrack_core.params import Track
from fmu_src.build import build_fmu

from .fmu import build_vehicle_fmu, vehicle_config
from .scenario import Scenario

#: Default cache folder.
DEFAULT_CACHE = Path("results") / "fmu_cache"


def cache_key(payload: dict) -> str:
    """16 hex digits of the SHA-256 of ``payload`` as canonical JSON."""
    text = json.dumps(payload, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _track_path(track: Track, contacts: list[float], cache: Path) -> Path:
    key = cache_key({"track": track.as_dict(), "contacts": contacts, "v": 1})
    return Path(cache) / f"CurvedTrack-{key}.fmu"


def _cached(path: Path, build) -> Path:
    if not path.exists():
        build(path)
    return path


def track_fmu_path(sc: Scenario, cache: Path) -> Path:
    """Where `track_fmu_for` keeps the track FMU of the scenario's (outer) rail."""
    return _track_path(sc.rail_tracks()[0][1], sc.contacts, cache)


def track_fmus_for(sc: Scenario, cache: Path) -> list[Path]:
    """One CurvedTrack FMU per simulated rail, outer first (built once, cached)."""
    return [
        _cached(
            _track_path(t, sc.contacts, cache), lambda p, t=t: build_fmu(t, p, contacts=sc.contacts)
        )
        for _, t in sc.rail_tracks()
    ]


def track_fmu_for(sc: Scenario, cache: Path) -> Path:
    """The CurvedTrack FMU for the scenario's (outer) rail and contacts (built once, cached)."""
    return track_fmus_for(sc, cache)[0]


def vehicle_fmu_for(sc: Scenario, cache: Path) -> Path:
    """The TwoAxleVehicle FMU of the scenario (built once, cached)."""
    path = Path(cache) / f"TwoAxleVehicle-{cache_key(vehicle_config(sc))}.fmu"
    return _cached(path, lambda p: build_vehicle_fmu(sc, p))
