"""Wheel–rail force regression references in the FMI cross-check layout.

A reference folder for scenario ``<Name>`` holds

* ``<Name>_ref.csv`` — the outputs: ``time`` (s) and the contact forces of the wheels on the
  rail ``force_vertical_1, force_lateral_1, force_vertical_2, force_lateral_2`` (N, vertical
  positive downward, lateral positive outward), sampled every `OUTPUT_INTERVAL`;
* ``<Name>_in.csv`` — the excitation: ``time`` and the roughness under each wheel
  ``roughness_1, roughness_2`` (m, positive downward);
* ``<Name>_ref.opt`` — ``StartTime, StopTime, StepSize, RelTol``;
* ``<Name>.toml`` (the scenario as run), ``track.toml`` and ``vehicle.json`` (the track and
  vehicle parameters it used).

`check` first requires the reference to describe the run it is compared with: its scenario,
track and vehicle files must equal the scenario being checked field by field (a
difference fails naming the field), before anything is simulated. It then re-runs the
scenario and compares every force channel at the reference times inside the band
``|F − F_ref| ≤ ABS_TOL + REL_TOL·|F_ref|``, and the recorded excitation with the run's
within `EXCITATION_TOL` (the 9 significant digits it is written with). The runs are deterministic
(seeded roughness, deterministic fit and fixed step), so a re-run on the same platform
agrees to about 1e-9 N; the band (0.5 N plus 1e-5 relative, i.e. under 1.5 N on a 64 kN
wheel) leaves room for rounding differences across platforms and library versions, while
a physical change — e.g. a fastener stiffness 20 % higher — moves the forces by tens to
hundreds of newtons.
"""

from __future__ import annotations

import json
import math
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from curvetrack_core.channels import rail_channel_names, wheel_names
from curvetrack_core.csvfile import read_text
from curvetrack_core.params import read_toml

from .cosim import run_fmus
from .fmu_cache import DEFAULT_CACHE, track_fmus_for, vehicle_fmu_for
from .scenario import Scenario, load

OUTPUT_INTERVAL = 1e-4  # s
ABS_TOL = 0.5  # N
REL_TOL = 1e-5
#: Relative to the largest roughness of the run (plus 1e-15 m for a smooth rail): the
#: excitation is written with 9 significant digits, so a faithful file is within 5e-10.
EXCITATION_TOL = 1e-8


def channels(sc: Scenario) -> tuple[list[str], list[str]]:
    """Force and excitation column names of a scenario's reference (two rails: the names
    carry the rail, ``force_outer_vertical_1``, ``roughness_inner_2``, ...)."""
    forces = [f"force_{c}" for c in rail_channel_names(sc.rails)]
    return forces, [f"roughness_{w}" for w in wheel_names(sc.rails)]


def _decimation(sc: Scenario) -> int:
    return max(1, int(round(OUTPUT_INTERVAL / sc.step)))


def excitation(sc: Scenario, t: np.ndarray) -> np.ndarray:
    """Roughness under each wheel at times ``t`` (m), shape (T, wheels): wheels 1 and 2 of
    the outer rail, then of the inner rail (each rail its own profile when a measured
    file gives one per rail)."""
    n = 2 * sc.rails
    prof = sc.profile()
    if prof is None:
        return np.zeros((t.size, n))
    b = sc.vehicle.wheelbase
    x = sc.speed * t
    return np.array(
        [[prof.height(xi - o, rail) for rail in range(sc.rails) for o in (0.0, b)] for xi in x]
    )


def _simulate(sc: Scenario, cache: Path, runtime: str) -> dict:
    return run_fmus(sc, track_fmus_for(sc, cache, runtime), vehicle_fmu_for(sc, cache, runtime))


def _write_csv(path: Path, names: list[str], t: np.ndarray, data: np.ndarray) -> None:
    with path.open("w", encoding="utf-8") as fh:
        fh.write(",".join(["time"] + [f'"{n}"' for n in names]) + "\n")
        np.savetxt(fh, np.column_stack([t, data]), delimiter=",", fmt="%.9g")


def _read_text(path: Path) -> str:
    """A reference file's text; ValueError naming the file if it is missing, unreadable or
    not UTF-8."""
    return read_text(path, "reference file", missing="is missing")


def _read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    lines = _read_text(path).splitlines()
    header = [h.strip().strip('"') for h in (lines[0] if lines else "").strip().split(",")]
    rows = sum(1 for line in lines[1:] if line.strip())
    if rows < 2:
        raise ValueError(f"reference file {path} has {rows} data row(s); at least 2")
    try:
        data = np.loadtxt(lines[1:], delimiter=",", ndmin=2)
    except ValueError as exc:
        raise ValueError(f"reference file {path} is not a numeric CSV: {exc}") from None
    if data.shape[1] != len(header):
        raise ValueError(
            f"reference file {path}: {len(header)} columns in the header but "
            f"{data.shape[1]} in the data"
        )
    if data.shape[0] < 2:
        raise ValueError(f"reference file {path} has {data.shape[0]} data row(s); at least 2")
    if not np.all(np.isfinite(data)):
        row, col = np.argwhere(~np.isfinite(data))[0]
        raise ValueError(
            f"reference file {path}: non-finite value in column {header[col]!r} at data row "
            f"{row + 1}"
        )
    if np.any(np.diff(data[:, 0]) <= 0):
        raise ValueError(f"reference file {path}: the time column is not increasing")
    return header, data


def _read_opt(path: Path) -> dict:
    opt = {}
    for n, line in enumerate(_read_text(path).splitlines(), start=1):
        if line.strip():
            key, _, value = line.partition(",")
            try:
                opt[key.strip()] = float(value)
            except ValueError:
                raise ValueError(
                    f"reference file {path}, line {n}: {key.strip()} = {value.strip()!r} is "
                    "not a number"
                ) from None
            if not math.isfinite(opt[key.strip()]):
                raise ValueError(f"reference file {path}, line {n}: {key.strip()} is not finite")
    for key in ("StartTime", "StopTime", "StepSize", "RelTol"):
        if key not in opt:
            raise ValueError(f"reference file {path} lacks {key}")
    return opt


def record(
    scenario_path: str | Path,
    into: str | Path,
    *,
    cache: Path | None = None,
    runtime: str = "pythonfmu",
    force: bool = False,
) -> Path:
    """Run the scenario (both FMUs in runtime ``runtime``) and write its reference folder;
    returns the folder. A folder that already holds files is refused unless ``force``."""
    scenario_path = Path(scenario_path)
    sc = load(scenario_path)
    cache = DEFAULT_CACHE if cache is None else Path(cache)
    into = _usable_target(Path(into), force)
    measured = _measured_file(sc, scenario_path)
    res = _simulate(sc, cache, runtime)
    # Written into a staging folder beside `into` and swapped in at the end, so an
    # interrupted or failed record never leaves a half-written reference.
    final = into
    into = final.with_name(f".{final.name}.{os.getpid()}.part")
    shutil.rmtree(into, ignore_errors=True)
    into.mkdir(parents=True)
    d = _decimation(sc)
    t = res["time_s"][::d]
    forces, inputs = channels(sc)
    _write_csv(into / f"{sc.name}_ref.csv", forces, t, res["force"][::d])
    _write_csv(into / f"{sc.name}_in.csv", inputs, t, excitation(sc, t))
    (into / f"{sc.name}_ref.opt").write_text(
        f"StartTime, 0.0\nStopTime, {sc.duration!r}\nStepSize, {sc.step!r}\nRelTol, {REL_TOL!r}\n",
        encoding="utf-8",
    )
    (into / f"{sc.name}.toml").write_text(
        scenario_path.read_text(encoding="utf-8"), encoding="utf-8"
    )
    if measured is not None:
        # Beside the scenario copy at the same relative path, so the reference's scenario
        # reads it (its SHA-256 is part of the scenario the check compares).
        source, relative = measured
        (into / relative).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(source, into / relative)
    sc.track.save(into / "track.toml")
    (into / "vehicle.json").write_text(
        json.dumps(sc.vehicle.as_dict(), indent=2) + "\n", encoding="utf-8"
    )
    if final.exists():
        old = final.with_name(f".{final.name}.{os.getpid()}.old")
        os.replace(final, old)
        os.replace(into, final)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(into, final)
    return final


def _measured_file(sc: Scenario, scenario_path: Path) -> tuple[Path, Path] | None:
    """(the file, its path relative to the scenario) of a measured roughness, which a
    reference carries; ValueError, before anything is simulated, if the path is absolute
    or leaves the scenario's folder (the reference could not carry it)."""
    if sc.roughness.get("type") != "measured":
        return None
    from .scenario import measured_path

    relative = Path(sc.roughness["file"])
    if relative.is_absolute() or ".." in relative.parts:
        raise ValueError(
            f"roughness.file = {sc.roughness['file']!r}: a reference carries its measured "
            "roughness beside the scenario, so the path must be relative and inside the "
            "scenario's folder"
        )
    return measured_path(str(relative), str(scenario_path)), relative


def _usable_target(into: Path, force: bool) -> Path:
    """``into`` made absolute, if `record` can write a reference there; ValueError naming
    the folder otherwise, before anything is simulated. The reference is staged beside the
    folder and swapped in, so the folder must not be the working folder or hold it, and
    its parent must be writable."""
    into = into.absolute()
    resolved = into.resolve()
    if into.exists() and not into.is_dir():
        raise ValueError(f"reference folder {into} is a file")
    if resolved == Path(resolved.anchor) or Path.cwd().resolve().is_relative_to(resolved):
        raise ValueError(
            f"reference folder {into} is the working folder or holds it; name a folder of "
            "its own (e.g. references/<name>), which record replaces as a whole"
        )
    if into.is_dir() and any(into.iterdir()) and not force:
        raise ValueError(
            f"reference folder {into} is not empty; pass --force (force=True) to replace it"
        )
    parent = resolved.parent
    while not parent.exists():
        parent = parent.parent
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ValueError(f"reference folder {into}: {parent} is not writable")
    return into


def _first_difference(ref, run, prefix: str = "") -> str | None:
    """The first field (dotted path) in which two dataclasses or mappings differ, with both
    values, or None."""
    import dataclasses

    if dataclasses.is_dataclass(ref) and type(ref) is type(run):
        names = [f.name for f in dataclasses.fields(ref) if f.name != "source"]
        pairs = [(n, getattr(ref, n), getattr(run, n)) for n in names]
    elif isinstance(ref, dict) and isinstance(run, dict):
        pairs = [(k, ref.get(k), run.get(k)) for k in sorted(set(ref) | set(run), key=str)]
    else:
        return None if ref == run else f"{prefix or 'value'}: reference {ref!r}, run {run!r}"
    for name, a, b in pairs:
        why = _first_difference(a, b, f"{prefix}{name}" if not prefix else f"{prefix}.{name}")
        if why is not None:
            return why
    return None


def _description_difference(sc: Scenario, ref_dir: Path) -> str | None:
    """Where the reference's scenario, track and vehicle files differ from the run's: the
    file and the first field that differs, or None. A file that cannot be read or parsed
    raises ValueError naming it."""
    from curvetrack_core.params import Track

    from .scenario import from_mapping
    from .vehicle_runtime.vehicle import VehicleParams

    path = ref_dir / f"{sc.name}.toml"
    _read_text(path)
    recorded = from_mapping(read_toml(path, "reference scenario file"), source=str(path))
    track_file = ref_dir / "track.toml"
    _read_text(track_file)
    try:
        track = Track.load(track_file)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"reference file {track_file} is invalid: {exc}") from None
    vehicle_file = ref_dir / "vehicle.json"
    try:
        vehicle = VehicleParams(**json.loads(_read_text(vehicle_file)))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"reference file {vehicle_file} is invalid: {exc}") from None
    for file, ref, run in (
        (path, recorded, sc),
        (track_file, track, sc.track),
        (vehicle_file, vehicle, sc.vehicle),
    ):
        why = _first_difference(ref, run)
        if why is not None:
            return (
                f"the reference does not describe this run: {file.name} differs in {why} "
                "(record the reference again if the change is intended)"
            )
    return None


@dataclass(frozen=True)
class ChannelResult:
    name: str
    max_deviation: float  # N
    at_time: float  # s
    band_at_max: float  # N
    passed: bool


@dataclass(frozen=True)
class CheckResult:
    channels: list[ChannelResult]
    excitation_max_deviation: float  # m
    excitation_tolerance: float  # m
    plot: Path | None
    #: Where the reference's scenario, track or vehicle file differs from the run's, if
    #: anywhere (the check then fails whatever the forces).
    description_difference: str | None = None

    @property
    def excitation_passed(self) -> bool:
        return self.excitation_max_deviation <= self.excitation_tolerance

    @property
    def passed(self) -> bool:
        return (
            self.description_difference is None
            and self.excitation_passed
            and all(c.passed for c in self.channels)
        )

    def table(self) -> str:
        lines = [f"{'channel':<18} {'max |dev| (N)':>14} {'at t (s)':>10} {'band (N)':>10}  result"]
        for c in self.channels:
            lines.append(
                f"{c.name:<18} {c.max_deviation:14.4g} {c.at_time:10.5f} "
                f"{c.band_at_max:10.4g}  {'pass' if c.passed else 'FAIL'}"
            )
        return "\n".join(lines)


def check(
    scenario_path: str | Path,
    reference: str | Path,
    *,
    cache: Path | None = None,
    plot_dir: str | Path | None = None,
    runtime: str = "pythonfmu",
) -> CheckResult:
    """Re-run the scenario and compare it with the reference folder.

    The folder is validated first: missing files, channels that differ from the expected
    ones, or a different step, start or stop time raise ValueError with the problem named.
    """
    sc = load(scenario_path)
    ref_dir = Path(reference)
    if not ref_dir.is_dir():
        raise ValueError(f"reference folder {ref_dir} does not exist")
    opt = _read_opt(ref_dir / f"{sc.name}_ref.opt")
    if not math.isclose(opt["StepSize"], sc.step, rel_tol=1e-12):
        raise ValueError(
            f"reference step {opt['StepSize']:g} s differs from the scenario's {sc.step:g} s"
        )
    if opt["StartTime"] != 0.0 or not math.isclose(opt["StopTime"], sc.duration, rel_tol=1e-12):
        raise ValueError(
            f"reference covers {opt['StartTime']:g}-{opt['StopTime']:g} s, the "
            f"scenario 0-{sc.duration:g} s"
        )
    forces, inputs = channels(sc)
    names, ref = _read_csv(ref_dir / f"{sc.name}_ref.csv")
    if names != ["time"] + forces:
        raise ValueError(f"reference channels {names[1:]} do not match the expected {forces}")
    in_names, ref_in = _read_csv(ref_dir / f"{sc.name}_in.csv")
    if in_names != ["time"] + inputs:
        raise ValueError(f"reference inputs {in_names[1:]} do not match the expected {inputs}")
    if ref_in.shape[0] != ref.shape[0] or np.any(ref_in[:, 0] != ref[:, 0]):
        raise ValueError(
            f"reference files {sc.name}_in.csv ({ref_in.shape[0]} rows) and {sc.name}_ref.csv "
            f"({ref.shape[0]} rows) in {ref_dir} do not share their time column"
        )
    difference = _description_difference(sc, ref_dir)
    cache = DEFAULT_CACHE if cache is None else Path(cache)
    res = _simulate(sc, cache, runtime)
    d = _decimation(sc)
    t = res["time_s"][::d]
    if t.size != ref.shape[0] or np.max(np.abs(t - ref[:, 0])) > 1e-9:
        raise ValueError(
            f"reference has {ref.shape[0]} samples at different times from the "
            f"run's {t.size} (output interval {OUTPUT_INTERVAL:g} s)"
        )
    new = res["force"][::d]
    chans = []
    for j, name in enumerate(forces):
        dev = np.abs(new[:, j] - ref[:, j + 1])
        band = ABS_TOL + REL_TOL * np.abs(ref[:, j + 1])
        k = int(np.argmax(dev))
        chans.append(
            ChannelResult(
                name, float(dev[k]), float(t[k]), float(band[k]), bool(np.all(dev <= band))
            )
        )
    run_in = excitation(sc, t)
    exc_dev = float(np.max(np.abs(run_in - ref_in[:, 1:])))
    exc_tol = EXCITATION_TOL * float(np.max(np.abs(run_in))) + 1e-15
    plot = None
    if plot_dir is not None:
        plot = _overlay(
            t, ref[:, 1:], new, forces, Path(plot_dir) / f"{sc.name}_check.png", sc.name
        )
    return CheckResult(chans, exc_dev, exc_tol, plot, difference)


def _overlay(t, ref, new, names: list[str], path: Path, name: str) -> Path:
    """Per channel: the two force histories (left) and the deviation ``F − F_ref`` inside
    its tolerance band (right), so a failing channel stands out at a glance."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    n = len(names)
    fig, axes = plt.subplots(n, 2, figsize=(13, 2.2 * n), sharex=True, squeeze=False)
    for j in range(n):
        ax, dx = axes[j]
        ax.plot(t, ref[:, j] / 1e3, "k-", lw=1.2, label="reference")
        ax.plot(t, new[:, j] / 1e3, "r--", lw=0.8, label="new run")
        ax.set_ylabel(f"{names[j]} (kN)", fontsize=8)
        dev = new[:, j] - ref[:, j]
        band = ABS_TOL + REL_TOL * np.abs(ref[:, j])
        bad = np.abs(dev) > band
        dx.fill_between(t, -band, band, color="tab:green", alpha=0.25, lw=0, label="band")
        dx.plot(t, dev, "b-", lw=0.7, label="F − F_ref")
        if bad.any():
            dx.plot(t[bad], dev[bad], "r.", ms=2, label="outside the band")
        verdict = "FAIL" if bad.any() else "pass"
        dx.set_title(f"{names[j]}: max |dev| {np.max(np.abs(dev)):.3g} N, {verdict}", fontsize=8)
        dx.set_ylabel("deviation (N)", fontsize=8)
        for a in (ax, dx):
            a.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    axes[0, 1].legend(fontsize=8)
    axes[0, 0].set_title(f"Regression check, scenario {name}", fontsize=10)
    axes[-1, 0].set_xlabel("time (s)")
    axes[-1, 1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
