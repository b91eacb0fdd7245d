"""Study files: a base scenario, axes over its fields, and the points they span.

A study file (TOML)::

    [study]
    name = "radius_speed"        # default: the file's stem; results go to results/<name>/
    kind = "co-simulation"       # or "frequency"
    base = "default"             # built-in scenario name, or a scenario file (relative to here)
    runtime = "native"           # co-simulation: FMU runtime, native (default) or pythonfmu
    zip = [["track.R", "track.kv"]]   # optional: axes taken together, not crossed
    decay = true                 # frequency: EN 15461 decay rates per band (default true)

    [axes]
    "track.R" = [150.0, 300.0, 600.0, inf]          # a list of values
    "track.kv" = {start = 40e6, stop = 120e6, num = 5}   # linear; spacing = "log" for log
    speed = [10.0, 20.0, 30.0]
    "roughness.seed" = {range = 10}                  # 0, 1, ..., 9

    [[plot]]
    metric = "wheel_1.dynamic_factor"
    x = "speed"
    lines = "track.R"            # optional: one line per value of this axis

The points are the product of the axes (in file order), except that the axes of one
``zip`` group advance together (equal lengths). An axis names a field of the base scenario
as it is written in a scenario file: a top-level field (``speed``, ``duration``, ...) or
``table.field`` (``track.R``, ``vehicle.kz``, ``roughness.seed``, ``curve.cant``). A
``frequency`` study computes the track alone, so only ``track.*`` axes exist for it.

Everything about the file's structure (unknown fields, empty axes, wrong value types, axes
that do not exist for the kind, plots over unknown axes or metrics) is refused by
`load_study` before anything runs. Values that are well typed but out of range (a negative
pad stiffness) are the points' business: such a point fails with the parameter's message
and the study goes on.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from curvetrack_core.params import Track, field_unit, read_toml
from fmu_src.build import RUNTIMES
from vehicle_demo.scenario import ROUGHNESS_UNITS, builtin, load
from vehicle_demo.vehicle_runtime.vehicle import VehicleParams

KINDS = ("co-simulation", "frequency")
STUDY_KEYS = {"name", "kind", "base", "runtime", "zip", "decay"}

#: Fields a co-simulation axis may name, with their type (float, int or str) and unit.
_SCENARIO_AXES = {
    "duration": (float, "s"),
    "step": (float, "s"),
    "speed": (float, "m/s"),
    "rails": (int, "-"),
    "contact": (str, "-"),
    "curve.cant": (float, "m"),
    "curve.rail_distance": (float, "m"),
    "roughness.type": (str, "-"),
    "roughness.seed": (int, "-"),
    "solver.tolerance": (float, "N"),
    "solver.max_iterations": (int, "-"),
}
_SCENARIO_AXES.update({f"roughness.{k}": (float, u) for k, u in ROUGHNESS_UNITS.items()})
_TRACK_AXES = {"track.preset": (str, "-"), "track.support": (str, "-"), "track.rail": (str, "-")}
_TRACK_AXES.update(
    {
        f"track.{f.name}": (float, field_unit(f.name))
        for f in dataclasses.fields(Track)
        if f.name not in ("support",)
    }
)
_VEHICLE_AXES = {f"vehicle.{f.name}": (float, "SI") for f in dataclasses.fields(VehicleParams)}


def axis_fields(kind: str) -> dict[str, tuple[type, str]]:
    """Fields an axis of a ``kind`` study may name: field → (value type, unit)."""
    if kind == "frequency":
        return dict(_TRACK_AXES)
    return {**_SCENARIO_AXES, **_TRACK_AXES, **_VEHICLE_AXES}


#: Metrics of each kind, as regular expressions over the result columns (without units).
_METRICS = {
    "co-simulation": [
        r"wheel_\w+\.(dynamic_factor|vertical_max|vertical_min|vertical_dynamic_rms|"
        r"lateral_max|contact_loss_fraction)",
        r"mean_iterations",
    ],
    "frequency": [
        r"mobility_(vertical|lateral)_peak(_frequency)?",
        r"pinned_pinned_frequency",
        r"decay_(vertical|lateral)_[0-9.]+Hz",
    ],
}


@dataclass(frozen=True)
class PlotSpec:
    """A metric against one axis, one line per value of ``lines`` (or a single line)."""

    metric: str
    x: str
    lines: str | None = None


@dataclass(frozen=True)
class Point:
    """One point of a study: its index, the axis values and its folder name."""

    index: int
    values: dict
    key: str

    @property
    def folder(self) -> str:
        return f"p{self.index:04d}-{self.key}"


@dataclass(frozen=True)
class Study:
    """A parsed, validated study (see the module docstring)."""

    name: str
    kind: str
    base: dict
    base_source: str
    runtime: str
    axes: dict
    zip_groups: tuple
    decay: bool
    plots: tuple
    text: str

    def points(self) -> list[Point]:
        """The study's points in order (product of the groups, zip groups advancing
        together), each keyed by a hash of its values."""
        grouped = {name: g for g in self.zip_groups for name in g}
        groups, seen = [], set()
        for name in self.axes:
            if name in seen:
                continue
            members = grouped.get(name, (name,))
            seen.update(members)
            n = len(self.axes[members[0]])
            groups.append([{m: self.axes[m][i] for m in members} for i in range(n)])
        out = []
        for i, combo in enumerate(itertools.product(*groups)):
            values = {k: v for part in combo for k, v in part.items()}
            out.append(Point(i, values, _hash(values)[:10]))
        return out

    def units(self, field: str) -> str:
        """The unit of an axis field (for column headers)."""
        return axis_fields(self.kind)[field][1]

    def fingerprint(self) -> str:
        """Hash of what determines the results: kind, base scenario, runtime, options and
        points (not the plots or the name)."""
        return _hash(
            {
                "kind": self.kind,
                "base": self.base,
                "runtime": self.runtime,
                "decay": self.decay,
                "points": [p.values for p in self.points()],
            }
        )


def _hash(obj) -> str:
    text = json.dumps(obj, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()


def apply(base: dict, values: dict) -> dict:
    """The scenario mapping ``base`` with the axis ``values`` set (``table.field`` keys
    set inside their table)."""
    data = copy.deepcopy(base)
    for field, value in values.items():
        if "." in field:
            table, key = field.split(".", 1)
            data.setdefault(table, {})
            data[table] = dict(data[table], **{key: value})
        else:
            data[field] = value
    return data


#: Values one axis may have, and points a study may have: a study of more is refused
#: before anything is allocated (each point is a co-simulation or a frequency sweep).
MAX_AXIS_VALUES = 10_000
MAX_POINTS = 100_000
#: The keys of an axis's range table (anything else in a table under [axes] is a TOML
#: dotted key: ``track.R = [...]`` is the table ``track = {R = [...]}``).
_RANGE_KEYS = {"range", "start", "stop", "num", "spacing"}


def _flatten_axes(axes_in: dict) -> dict:
    """[axes] with TOML dotted keys (``track.R = [...]``, parsed as ``{"track": {"R": ...}}``)
    turned into the field names they spell (``"track.R"``); quoted keys pass as they are."""
    out = {}
    for key, spec in axes_in.items():
        if isinstance(spec, dict) and spec and not set(spec) & _RANGE_KEYS:
            for sub, value in _flatten_axes(spec).items():
                out[f"{key}.{sub}"] = value
        else:
            out[key] = spec
    return out


def _check_size(axes: dict, groups, where: str) -> None:
    """The number of points (zipped axes counted once) at most `MAX_POINTS`."""
    zipped = {a for g in groups if isinstance(g, list) for a in g if a in axes}
    n = 1
    for name, values in axes.items():
        if name not in zipped:
            n *= len(values)
    for g in groups if isinstance(groups, list) else []:
        if isinstance(g, list) and g and g[0] in axes:
            n *= len(axes[g[0]])
    if n > MAX_POINTS:
        raise ValueError(
            f"{where}: the study has {n:,} points; at most {MAX_POINTS:,} (split it into "
            "several studies)"
        )


def _values(name: str, spec, where: str) -> list:
    if isinstance(spec, list):
        if len(spec) > MAX_AXIS_VALUES:
            raise ValueError(
                f"{where}: axis {name} has {len(spec)} values; at most {MAX_AXIS_VALUES}"
            )
        values = spec
    elif isinstance(spec, dict):
        keys = set(spec)
        if keys == {"range"}:
            r = spec["range"]
            if isinstance(r, bool) or not isinstance(r, int) or not 1 <= r <= MAX_AXIS_VALUES:
                raise ValueError(
                    f"{where}: axis {name}: range must be an integer from 1 to "
                    f"{MAX_AXIS_VALUES}, got {r!r}"
                )
            values = list(range(r))
        elif keys in ({"start", "stop", "num"}, {"start", "stop", "num", "spacing"}):
            start, stop, num = spec["start"], spec["stop"], spec["num"]
            if isinstance(num, bool) or not isinstance(num, int) or not 1 <= num <= MAX_AXIS_VALUES:
                raise ValueError(
                    f"{where}: axis {name}: num must be an integer from 1 to "
                    f"{MAX_AXIS_VALUES}, got {num!r}"
                )
            for k in ("start", "stop"):
                v = spec[k]
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise ValueError(f"{where}: axis {name}: {k} must be a finite number")
            spacing = spec.get("spacing", "linear")
            if spacing == "linear":
                values = np.linspace(start, stop, num).tolist()
            elif spacing == "log":
                if start <= 0 or stop <= 0:
                    raise ValueError(f"{where}: axis {name}: log spacing needs start, stop > 0")
                values = np.geomspace(start, stop, num).tolist()
            else:
                raise ValueError(
                    f"{where}: axis {name}: spacing must be 'linear' or 'log', got {spacing!r}"
                )
        else:
            raise ValueError(
                f"{where}: axis {name}: give a list, {{range = N}} or {{start, stop, num}} "
                f"(optionally spacing = 'log'), got the keys {sorted(keys)}"
            )
    else:
        raise ValueError(f"{where}: axis {name}: give a list or a range table, got {spec!r}")
    if not values:
        raise ValueError(f"{where}: axis {name} is empty")
    return values


def _check_type(name: str, kind: type, value, where: str) -> object:
    if kind is str:
        ok = isinstance(value, str)
    elif kind is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    else:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if not ok:
        what = {str: "a string", int: "an integer", float: "a number"}[kind]
        raise ValueError(f"{where}: axis {name}: every value must be {what}, got {value!r}")
    return float(value) if kind is float else value


def _resolve_base(text: str, study_path: Path) -> Path:
    path = Path(text)
    if not path.suffix and not path.exists():
        return builtin(text)
    return path if path.is_absolute() else study_path.parent / path


def load_study(path: str | Path) -> Study:
    """Read and validate a study file (see the module docstring); ValueError naming the
    file and the problem otherwise."""
    path = Path(path)
    data = read_toml(path, "study file")
    where = str(path)
    unknown = sorted(set(data) - {"study", "axes", "plot"})
    if unknown:
        raise ValueError(f"{where}: unknown section(s) {unknown}; allowed: study, axes, plot")
    head = data.get("study", {})
    if not isinstance(head, dict):
        raise ValueError(f"{where}: [study] must be a table")
    unknown = sorted(set(head) - STUDY_KEYS)
    if unknown:
        raise ValueError(
            f"{where}: unknown [study] field(s) {unknown}; allowed {sorted(STUDY_KEYS)}"
        )
    kind = head.get("kind", "co-simulation")
    if kind not in KINDS:
        raise ValueError(f"{where}: study.kind must be one of {KINDS}, got {kind!r}")
    name = head.get("name", path.stem)
    # A plain folder name under results/: no separators, and not "." or ".." (which wrote
    # the results into the working folder or results/ itself) or a hidden name.
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_-][A-Za-z0-9_.-]*", name):
        raise ValueError(
            f"{where}: study.name must be a plain folder name: letters, digits, '_', '-' or "
            f"'.', not starting with '.', got {name!r}"
        )
    # Native by default: a pythonfmu FMU re-enters Python at every FMI call, and in a Dask
    # worker (a thread beside the worker's own) that GIL traffic made the points about a
    # third slower than in a plain process (measured); the native FMUs do not notice.
    runtime = head.get("runtime", "native")
    if runtime not in RUNTIMES:
        raise ValueError(f"{where}: study.runtime must be one of {RUNTIMES}, got {runtime!r}")
    decay = head.get("decay", True)
    if not isinstance(decay, bool):
        raise ValueError(f"{where}: study.decay must be true or false, got {decay!r}")
    base_text = head.get("base", "default")
    if not isinstance(base_text, str):
        raise ValueError(f"{where}: study.base must be a scenario name or file")
    base_path = _resolve_base(base_text, path)
    base = dict(load(base_path).source)  # a base that does not load is a study error

    axes_in = data.get("axes")
    if not isinstance(axes_in, dict) or not axes_in:
        raise ValueError(f"{where}: [axes] must hold at least one axis")
    allowed = axis_fields(kind)
    axes = {}
    for field, spec in _flatten_axes(axes_in).items():
        if field not in allowed:
            hint = (
                " (a frequency study varies the track only: track.<field>)"
                if (kind == "frequency" and field in axis_fields("co-simulation"))
                else ""
            )
            raise ValueError(f"{where}: axis {field!r} is not a field of a {kind} study{hint}")
        typ = allowed[field][0]
        axes[field] = [_check_type(field, typ, v, where) for v in _values(field, spec, where)]
    _check_size(axes, head.get("zip", []), where)
    groups = head.get("zip", [])
    if not isinstance(groups, list) or not all(
        isinstance(g, list) and g and all(isinstance(a, str) for a in g) for g in groups
    ):
        raise ValueError(f"{where}: study.zip must be a list of lists of axis names")
    used = set()
    for g in groups:
        for a in g:
            if a not in axes:
                raise ValueError(f"{where}: study.zip names {a!r}, which is not an axis")
            if a in used:
                raise ValueError(f"{where}: study.zip names {a!r} twice")
            used.add(a)
        lengths = {a: len(axes[a]) for a in g}
        if len(set(lengths.values())) != 1:
            raise ValueError(f"{where}: zipped axes need equal lengths, got {lengths}")

    plots = []
    raw = data.get("plot", [])
    if not isinstance(raw, list):
        raise ValueError(f"{where}: plots are [[plot]] tables")
    for p in raw:
        if not isinstance(p, dict) or set(p) - {"metric", "x", "lines"} or "metric" not in p:
            raise ValueError(f"{where}: a [[plot]] has metric, x and optionally lines")
        x = p.get("x", next(iter(axes)))
        for role, axis in (("x", x), ("lines", p.get("lines"))):
            if axis is not None and axis not in axes:
                raise ValueError(f"{where}: plot {role} = {axis!r} is not an axis of the study")
        if not any(re.fullmatch(rx, p["metric"]) for rx in _METRICS[kind]):
            raise ValueError(f"{where}: plot metric {p['metric']!r} is not a {kind} metric")
        plots.append(PlotSpec(p["metric"], x, p.get("lines")))
    study = Study(
        name=name,
        kind=kind,
        base=base,
        base_source=str(base_path),
        runtime=runtime,
        axes=axes,
        zip_groups=tuple(tuple(g) for g in groups),
        decay=decay,
        plots=tuple(plots),
        text=path.read_text(encoding="utf-8"),
    )
    return study
