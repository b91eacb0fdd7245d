"""Scenarios: TOML files describing one vehicle–track co-simulation run.

Every field, its unit and default is listed in `FIELDS` (and in the README). Unknown
fields and non-physical values raise ValueError before anything runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from curvetrack_core.params import Track, read_toml
from curvetrack_core.presets import preset
from curvetrack_core.supports import (
    MAX_SUPPORT_CHANGES,
    MAX_SUPPORT_INDEX,
    check_support_changes,
)

from .vehicle_runtime.roughness import profile_from_dict, shortest_wavelength
from .vehicle_runtime.vehicle import VehicleParams, quasi_static_lateral

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"

#: Top-level fields: name → (unit, default, description).
FIELDS = {
    "name": ("", None, "scenario name; results go to results/<name>/"),
    "duration": ("s", 1.0, "simulated time"),
    "step": ("s", 2e-5, "fixed communication step"),
    "speed": ("m/s", 80 / 3.6, "vehicle speed"),
    "rails": ("", 1, "1: the outer rail only; 2: both rails, wheelsets roll"),
    "contact": (
        "",
        "rolling",
        "rolling: the contacts roll over the fasteners (sleeper-passing excitation; the "
        "track FMU is a rolling build for the scenario's speed); fixed: contacts at fixed "
        "track positions, the roughness pulled through them",
    ),
    "track": ("", {}, "table: preset (name) and any Track field overrides"),
    "curve": ("", {}, "table: cant (m, 0.12), rail_distance (m, 1.5)"),
    "vehicle": ("", {}, "table: overrides of the VehicleParams fields"),
    "roughness": (
        "",
        {"type": "none"},
        "table: type none|sinusoid|dipped_joint|random and its fields",
    ),
    "solver": ("", {}, "table: tolerance (N, 1e-3), max_iterations (20)"),
    "support_change": (
        "",
        [],
        "array of tables: ahead (the k-th support ahead of wheel 1's starting position, in "
        "the direction of travel) and the support's changed fields (SI); fixed contacts, "
        "one rail",
    ),
}
CONTACTS = ("fixed", "rolling")
ROUGHNESS_FIELDS = {
    "none": set(),
    "sinusoid": {"amplitude", "wavelength"},
    "dipped_joint": {"depth", "length", "position"},
    "random": {"seed", "offset_db", "lambda_min", "lambda_max"},
    "measured": {"file"},
}


@dataclass(frozen=True)
class Scenario:
    name: str
    duration: float
    step: float
    speed: float
    track: Track
    cant: float
    rail_distance: float
    vehicle: VehicleParams
    roughness: dict
    tolerance: float = 1e-3
    max_iterations: int = 20
    rails: int = 1
    contact: str = "rolling"
    source: dict = field(default_factory=dict)
    #: A measured roughness (``roughness.type = "measured"``): its samples as the vehicle
    #: FMU carries them (`measured_roughness.measured_samples`); the file's SHA-256 is in
    #: ``roughness``.
    measured: dict | None = field(default=None, compare=False, repr=False)
    #: ``[[support_change]]`` tables as support changes of the track,
    #: ``{"j": {field: value}}`` for the support at z = j·L (`curvetrack_core.supports`);
    #: empty for the periodic track.
    support_changes: dict = field(default_factory=dict)

    def rail_tracks(self) -> list[tuple[str, Track]]:
        """(rail name, track) per simulated rail: the outer rail of radius R + s/2 and, with
        two rails, the inner rail of radius R − s/2 (s the rail-centre distance); one rail
        uses the track as given."""
        if self.rails == 1:
            return [("outer", self.track)]
        R = self.track.R
        half = self.rail_distance / 2
        if math.isinf(R):
            return [("outer", self.track), ("inner", self.track)]
        return [
            ("outer", self.track.replace(R=R + half)),
            ("inner", self.track.replace(R=R - half)),
        ]

    def initial_forces(self) -> list[float]:
        """Static contact forces per channel (N): wheel load (plus/minus the quasi-static
        load transfer with two rails) and the lateral load on the outer rail."""
        W, Y = self.vehicle.static_wheel_load, self.lateral_load
        if self.rails == 1:
            return [W, Y, W, Y]
        dQ = load_transfer(Y, self.rail_distance)
        return [W + dQ, Y, W + dQ, Y, W - dQ, 0.0, W - dQ, 0.0]

    @property
    def contacts(self) -> list[float]:
        """Contact positions at t = 0 (m from a fastener) in wheel order: wheel 1, the front
        (leading) wheel, one wheelbase ahead of wheel 2, which is at mid-span. The vehicle
        travels towards +z, and the roughness position x (0 where wheel 1 starts) is the
        track's z = contacts[0] + x for every wheel (README, Positions and direction)."""
        return [self.track.L / 2 + self.vehicle.wheelbase, self.track.L / 2]

    @property
    def lateral_load(self) -> float:
        return quasi_static_lateral(
            self.vehicle, self.speed, self.track.R, self.cant, self.rail_distance
        )

    @property
    def track_length(self) -> float:
        return self.speed * self.duration + 1.0

    def profile(self):
        return profile_from_dict(self.fmu_roughness(), self.track_length)

    def fmu_roughness(self) -> dict:
        """The ``[roughness]`` table as the vehicle FMU's configuration holds it: the
        scenario's own, or for a measured file its samples."""
        return self.measured if self.measured is not None else self.roughness


#: Centre-of-gravity height above the rails used for the quasi-static load transfer (m).
H_CG = 1.5


def load_transfer(lateral_load: float, rail_distance: float) -> float:
    """Quasi-static vertical load transfer per wheel to the outer rail (N):
    ``ΔQ = Y_axle h_cg / s`` with the axle's unbalanced lateral force ``Y_axle`` acting at the
    centre-of-gravity height ``h_cg`` (1.5 m) and the rail-centre distance ``s``."""
    return lateral_load * H_CG / rail_distance


#: Longest run accepted (communication steps): the master keeps the whole history in memory
#: (about 100 bytes per step with one rail, 180 with two), so this bounds it to ~4 GB.
MAX_STEPS = 20_000_000
#: Fewest communication steps in a run.
MIN_STEPS = 10


def _number(name: str, value: object, unit: str) -> float:
    """A finite real number (bools and strings refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"scenario field {name} must be a number ({unit}), got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"scenario field {name} = {value!r} must be finite ({unit})")
    return v


def _positive(name: str, value: object, unit: str) -> float:
    v = _number(name, value, unit)
    if not v > 0:
        raise ValueError(f"scenario field {name} = {value!r} must be > 0 {unit}")
    return v


def _table(data: dict, name: str, source: str) -> dict:
    value = data.get(name, FIELDS[name][1])
    if not isinstance(value, dict):
        raise ValueError(f"{source}: scenario field {name} must be a table, got {value!r}")
    return dict(value)


#: Units of the numeric roughness fields (all must be finite; see `profile_from_dict`).
ROUGHNESS_UNITS = {
    "amplitude": "m",
    "wavelength": "m",
    "depth": "m",
    "length": "m",
    "position": "m",
    "offset_db": "dB",
    "lambda_min": "m",
    "lambda_max": "m",
}
#: Accepted ranges of those fields (a 50 mm roughness or dip is far outside the linear
#: contact the vehicle model is for; wavelengths beyond 100 m are not roughness).
ROUGHNESS_RANGES = {
    "amplitude": (0.0, 0.05),
    "wavelength": (0.0, 100.0),
    "depth": (0.0, 0.05),
    "length": (0.0, 100.0),
    "position": (-1e6, 1e6),
    "offset_db": (-60.0, 60.0),
    "lambda_min": (0.0, 100.0),
    "lambda_max": (0.0, 100.0),
}
POSITIVE_ROUGHNESS = {"wavelength", "length", "lambda_min", "lambda_max"}


def from_mapping(data: dict, *, source: str = "<mapping>") -> Scenario:
    """Validate and build a scenario from a parsed TOML mapping."""
    unknown = sorted(set(data) - set(FIELDS))
    if unknown:
        raise ValueError(f"{source}: unknown scenario field(s) {unknown}; known: {sorted(FIELDS)}")
    if "name" not in data or not isinstance(data["name"], str) or not data["name"].strip():
        raise ValueError(f"{source}: scenario field name (a non-empty string) is required")
    name = data["name"]
    if any(c in name for c in "/\\") or name.startswith("."):
        raise ValueError(f"{source}: name {name!r} must be a plain folder name")
    duration = _positive("duration", data.get("duration", FIELDS["duration"][1]), "s")
    step = _positive("step", data.get("step", FIELDS["step"][1]), "s")
    speed = _positive("speed", data.get("speed", FIELDS["speed"][1]), "m/s")
    n_steps = duration / step
    if n_steps < MIN_STEPS:
        raise ValueError(
            f"{source}: duration = {duration:g} s is only {n_steps:.3g} steps of {step:g} s; "
            f"a run needs at least {MIN_STEPS} steps (duration >= {MIN_STEPS * step:g} s)"
        )
    if n_steps > MAX_STEPS:
        raise ValueError(
            f"{source}: duration = {duration:g} s at step = {step:g} s is {n_steps:.3g} steps; "
            f"at most {MAX_STEPS:.3g} steps are accepted (the results are kept in memory, "
            f"about {180 * n_steps / 1e9:.3g} GB here): shorten duration or split the run"
        )
    tr = _table(data, "track", source)
    name_ = tr.pop("preset", "metro_gb60")
    if not isinstance(name_, str):
        raise ValueError(f"{source}: track.preset must be a preset name, got {name_!r}")
    try:
        track = preset(name_, **tr)
    except ValueError as exc:
        raise ValueError(f"{source}: track: {exc}") from None
    curve = _table(data, "curve", source)
    bad = sorted(set(curve) - {"cant", "rail_distance"})
    if bad:
        raise ValueError(f"{source}: unknown curve field(s) {bad}; known: cant, rail_distance")
    cant = _number("curve.cant", curve.get("cant", 0.12), "m")
    if not (0 <= cant < 0.3):
        raise ValueError(f"{source}: curve.cant = {cant} m; allowed 0 <= cant < 0.3 m")
    rail_distance = _positive("curve.rail_distance", curve.get("rail_distance", 1.5), "m")
    veh = _table(data, "vehicle", source)
    known = set(VehicleParams.__dataclass_fields__)
    bad = sorted(set(veh) - known)
    if bad:
        raise ValueError(f"{source}: unknown vehicle field(s) {bad}; known: {sorted(known)}")
    try:
        vehicle = VehicleParams(**veh)
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None
    rough = _table(data, "roughness", source)
    kind = rough.get("type")
    if kind not in ROUGHNESS_FIELDS:
        raise ValueError(f"{source}: roughness.type must be one of {sorted(ROUGHNESS_FIELDS)}")
    bad = sorted(set(rough) - ROUGHNESS_FIELDS[kind] - {"type"})
    if bad:
        raise ValueError(f"{source}: unknown roughness field(s) {bad} for type {kind}")
    missing = sorted(
        ROUGHNESS_FIELDS[kind] - set(rough) - {"offset_db", "lambda_min", "lambda_max"}
    )
    if missing:
        raise ValueError(f"{source}: roughness type {kind} needs the field(s) {missing}")
    for key, value in rough.items():
        if key in ROUGHNESS_UNITS:
            v = _number(f"roughness.{key}", value, ROUGHNESS_UNITS[key])
            low, high = ROUGHNESS_RANGES[key]
            if not low <= v <= high or (key in POSITIVE_ROUGHNESS and v == 0):
                raise ValueError(
                    f"{source}: roughness.{key} = {v:g} {ROUGHNESS_UNITS[key]}; allowed "
                    f"{'0 <' if key in POSITIVE_ROUGHNESS else f'{low:g} <='} {key} <= {high:g}"
                )
    if kind == "random" and rough.get("lambda_min", 0.00315) >= rough.get("lambda_max", 0.4):
        raise ValueError(f"{source}: roughness.lambda_min must be below roughness.lambda_max")
    if "seed" in rough and (isinstance(rough["seed"], bool) or not isinstance(rough["seed"], int)):
        raise ValueError(f"{source}: roughness.seed must be an integer, got {rough['seed']!r}")
    measured = None
    if kind == "measured":
        measured, rough = _measured(rough, source, vehicle, speed, duration)
    solver = _table(data, "solver", source)
    bad = sorted(set(solver) - {"tolerance", "max_iterations"})
    if bad:
        raise ValueError(f"{source}: unknown solver field(s) {bad}")
    max_iter = solver.get("max_iterations", 20)
    if isinstance(max_iter, bool) or not isinstance(max_iter, int) or not 1 <= max_iter <= 1000:
        raise ValueError(
            f"{source}: solver.max_iterations must be an integer from 1 to 1000, got {max_iter!r}"
        )
    rails = data.get("rails", 1)
    if not isinstance(rails, int) or isinstance(rails, bool) or rails not in (1, 2):
        raise ValueError(f"{source}: rails must be 1 or 2, got {rails!r}")
    contact = data.get("contact", FIELDS["contact"][1])
    if contact not in CONTACTS:
        raise ValueError(f"{source}: contact must be one of {CONTACTS}, got {contact!r}")
    changes = _support_changes(data.get("support_change", []), track, vehicle, source)
    if changes and rails != 1:
        raise ValueError(
            f"{source}: support_change needs rails = 1 for now (the two-rail track does not "
            "carry support changes yet)"
        )
    sc = Scenario(
        name=name,
        duration=duration,
        step=step,
        speed=speed,
        track=track,
        cant=cant,
        rail_distance=rail_distance,
        vehicle=vehicle,
        roughness=rough,
        tolerance=_positive("solver.tolerance", solver.get("tolerance", 1e-3), "N"),
        max_iterations=max_iter,
        rails=rails,
        contact=contact,
        source=data,
        measured=measured,
        support_changes=changes,
    )
    contact_limit = max_contact_step(vehicle)
    if step > contact_limit:
        # Measured on the dipped joint (README, Step size): 1.3 % rms of the dynamic force
        # at 1e-4 s, 5 % at 2e-4 s; at 1e-3 s the implicit master still converges but the
        # forces are wrong by twice their dynamic amplitude.
        raise ValueError(
            f"{source}: step = {step:g} s does not resolve the wheel-rail contact: the "
            f"wheel on its Hertz spring oscillates at {1 / (20 * contact_limit):.3g} Hz; use "
            f"step <= 1/(20 f_H) = {contact_limit:.3g} s"
        )
    try:
        # The step rule first, from the table alone: a random profile is synthesised at
        # 16 samples per shortest wavelength, and a tiny one would ask for gigabytes.
        shortest = shortest_wavelength(measured if measured is not None else rough)
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{source}: roughness: {exc}") from None
    if shortest is not None:
        period = shortest / speed
        if not step <= period / 10:
            of = f" of the measured file {rough['file']}" if measured is not None else ""
            raise ValueError(
                f"{source}: step = {step:g} s is larger than a tenth of the period of the "
                f"shortest roughness wavelength{of} ({period:g} s at {speed:g} m/s); use "
                f"step <= {period / 10:.3g} s"
            )
    try:
        sc.profile()
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{source}: roughness: {exc}") from None
    if contact == "rolling":
        _check_rolling(sc, source)
    else:
        _check_speed(sc, source)
    return sc


def first_support_behind(track: Track, vehicle: VehicleParams) -> int:
    """Index j of the support at or behind wheel 1's starting position (z = j·L m): the
    scenario's ``[[support_change]]`` ``ahead = k`` is the support j + k."""
    return math.floor((track.L / 2 + vehicle.wheelbase) / track.L + 1e-12)


def _support_changes(tables: object, track: Track, vehicle: VehicleParams, source: str) -> dict:
    """The ``[[support_change]]`` tables as ``{"j": {field: value}}``, each checked by
    `curvetrack_core.supports.check_support_changes` naming the table; the same support
    twice is refused."""
    if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
        raise ValueError(
            f"{source}: support_change must be an array of tables ([[support_change]])"
        )
    base = first_support_behind(track, vehicle)
    out: dict = {}
    for n, table in enumerate(tables, start=1):
        where = f"{source}: support_change table {n}"
        k = table.get("ahead")
        if isinstance(k, bool) or not isinstance(k, int) or not abs(k) <= MAX_SUPPORT_INDEX:
            raise ValueError(
                f"{where}: ahead must be an integer from {-MAX_SUPPORT_INDEX} to "
                f"{MAX_SUPPORT_INDEX} (the k-th support ahead of wheel 1's start), got {k!r}"
            )
        fields = {key: v for key, v in table.items() if key != "ahead"}
        checked = check_support_changes(track, {base + k: fields}, name=f"{where} (ahead = {k})")
        if checked is None:
            raise ValueError(f"{where} (ahead = {k}) changes no field")
        ((j, values),) = checked.as_dict().items()
        if j in out:
            raise ValueError(f"{where}: the support ahead = {k} is already changed")
        out[j] = values
    if len(out) > MAX_SUPPORT_CHANGES:
        raise ValueError(
            f"{source}: {len(out)} support_change tables; at most {MAX_SUPPORT_CHANGES}"
        )
    return out


def measured_path(file: str, source: str) -> Path:
    """Where a measured roughness ``file`` of the scenario read from ``source`` is: a
    relative path is relative to the scenario file's folder (to the working folder for a
    scenario not read from a file)."""
    path = Path(file)
    if path.is_absolute():
        return path
    src = Path(source)
    return (src.parent if src.is_file() else Path.cwd()) / path


def _measured(rough: dict, source: str, vehicle, speed: float, duration: float):
    """(samples, roughness table with the file's SHA-256) of a measured roughness."""
    from .measured_roughness import measured_samples

    file = rough["file"]
    if not isinstance(file, str) or not file:
        raise ValueError(f"{source}: roughness.file must be a file name, got {file!r}")
    try:
        samples = measured_samples(
            measured_path(file, source), -vehicle.wheelbase, speed * duration
        )
    except ValueError as exc:
        raise ValueError(f"{source}: roughness: {exc}") from None
    return samples, {"type": "measured", "file": file, "sha256": samples["sha256"]}


def _check_speed(sc: Scenario, source: str) -> None:
    """Fixed contacts: the speed at most 0.8 × the lowest free-wave phase speed of each
    rail's track, as for rolling contacts. Above it a moving load excites free waves and
    the vehicle's quasi-static lateral load and roughness rates are absurd (1e5 m/s ran to
    a 4.4e11 N lateral load before the contact loop failed)."""
    from curvetrack_core.moving import lowest_phase_speed

    for _, track in sc.rail_tracks():
        limit = 0.8 * lowest_phase_speed(track)
        if sc.speed > limit:
            raise ValueError(
                f"{source}: speed = {sc.speed:g} m/s is above 0.8 x the lowest free-wave "
                f"phase speed of the track ({limit:.4g} m/s); allowed: 0 < speed <= "
                f"{limit:.4g} m/s"
            )


def _check_rolling(sc: Scenario, source: str) -> None:
    """Rolling contacts: the speed within the range of a rolling build on each rail's
    track, and a step that resolves the modulation of every harmonic the build may keep
    (the FMU refuses a coarser step at run time)."""
    from curvetrack_core.moving import check_rolling_speed
    from fmu_src.build import ROLLING_HARMONICS, default_moving_freqs

    for _, track in sc.rail_tracks():
        try:
            check_rolling_speed(track, sc.speed, float(default_moving_freqs()[-1]))
        except ValueError as exc:
            raise ValueError(f"{source}: contact = rolling: {exc}") from None
    limit = sc.track.L / (10 * ROLLING_HARMONICS * sc.speed)
    if sc.step > limit:
        raise ValueError(
            f"{source}: contact = rolling: step = {sc.step:g} s is too coarse for the "
            f"fastener-passing modulation; allowed: step <= 1/(10 N v/L) = {limit:.3g} s "
            f"(N = {ROLLING_HARMONICS} harmonics)"
        )


def max_contact_step(vehicle: VehicleParams) -> float:
    """The longest co-simulation step (s) that resolves the wheel–rail contact:
    1/(20 f_H), f_H = √(k_H/m_w)/2π the wheel's frequency on its linearised Hertz spring
    (209 Hz, so 2.4e-4 s, for the default vehicle)."""
    f_h = math.sqrt(vehicle.linear_contact_stiffness() / vehicle.unsprung_mass) / (2 * math.pi)
    return 1.0 / (20.0 * f_h)


def load(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file."""
    return from_mapping(read_toml(path, "scenario file"), source=str(path))


def builtin_names() -> list[str]:
    """Names of the shipped scenarios (the TOML files in `SCENARIO_DIR`), sorted."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def builtin(name: str) -> Path:
    """Path of a shipped scenario (one of `builtin_names`)."""
    path = SCENARIO_DIR / f"{name}.toml"
    if not path.exists():
        raise ValueError(f"no built-in scenario {name!r}; available: {builtin_names()}")
    return path
