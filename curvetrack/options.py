"""Options and argument parsing shared by the command groups.

Every parsing helper raises `CliError` (or ValueError from the library) with a one-line
message naming the option and the allowed values; `cli.main` prints it and exits with
status 2.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

import numpy as np

from curvetrack_core.params import Track, parse_override
from curvetrack_core.presets import PRESETS, preset
from curvetrack_core.rails import rail_names, rail_section
from curvetrack_core.receptance import check_freqs
from fmu_src.build import default_contacts
from vehicle_demo.fmu_cache import DEFAULT_CACHE
from vehicle_demo.scenario import builtin, builtin_names


class CliError(Exception):
    """An input problem reported to the user as one line."""


def add_track_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("track")
    g.add_argument(
        "--preset",
        default="metro_gb60",
        help=f"parameter preset ({', '.join(sorted(PRESETS))}); default metro_gb60",
    )
    g.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="K=V",
        help="override a Track field, e.g. --set R=20 (repeatable)",
    )
    g.add_argument("--track", type=Path, help="TOML file of Track fields (replaces --preset)")
    g.add_argument(
        "--rail",
        default=None,
        help=f"standard rail section ({', '.join(rail_names())}) replacing the preset's or "
        "the file's rail; --set fields win over it",
    )


def track_from_args(args: argparse.Namespace) -> Track:
    """Track from ``--track`` or ``--preset``, with ``--rail`` and then the ``--set``
    overrides applied."""
    overrides = dict(parse_override(s) for s in args.overrides)
    try:
        section = {} if args.rail is None else rail_section(args.rail)
    except ValueError as exc:
        raise CliError(f"--rail: {exc}") from None
    if args.track is not None:
        base = Track.load(args.track)
        changes = section | overrides
        return base.replace(**changes) if changes else base
    return preset(args.preset, **(section | overrides))


def count(option: str, low: int, high: int):
    """An argparse type: an integer from ``low`` to ``high`` (a size, bounded before anything
    is allocated), refused naming ``option`` and the range."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{option} must be an integer from {low} to {high}, got {text!r}"
            ) from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(
                f"{option} must be an integer from {low} to {high}, got {value}"
            )
        return value

    return parse


def positive(option: str, unit: str):
    """An argparse type: a finite number > 0 (in ``unit``), refused naming ``option``."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and value > 0):
            raise argparse.ArgumentTypeError(
                f"{option} must be a finite number > 0 {unit}, got {text!r}"
            )
        return value

    return parse


def add_contacts_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--contacts",
        default=None,
        help="contact positions, m from a fastener, comma-separated "
        "in wheel order, the front (leading) wheel first; the vehicle travels towards +z "
        "(default: L/2 + 2.5 and L/2, the rear wheel at mid-span)",
    )


def contacts_from_args(text: str | None, track: Track) -> list[float]:
    """Contact positions (m) from ``--contacts``, or `fmu_src.build.default_contacts`."""
    if text is None:
        return default_contacts(track)
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise CliError(f"--contacts {text!r} must be comma-separated positions in m") from None
    if not values:
        raise CliError("--contacts needs at least one position")
    return values


def add_support_changes_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--support-changes",
        default=None,
        metavar="FILE",
        help="TOML file of [[support_change]] tables (index = j for the support at z = j·L, "
        "and the changed fastener or sleeper fields, SI): failed fasteners, stiff zones, "
        "hanging sleepers",
    )


def support_changes_from_args(args: argparse.Namespace) -> dict | None:
    """The ``--support-changes`` file's changes (`curvetrack_core.supports`), or None."""
    from curvetrack_core.supports import read_support_changes

    path = getattr(args, "support_changes", None)
    return None if path is None else read_support_changes(path)


def add_direction_options(p: argparse.ArgumentParser, *names: str) -> None:
    """``--load`` / ``--response`` / ``--direction`` choosing vertical (A) or lateral (B)."""
    from curvetrack_core.channels import DIRECTIONS

    for name in names:
        p.add_argument(f"--{name}", choices=DIRECTIONS, default="vertical")


def _writable_parent(path: Path) -> None:
    """The nearest existing ancestor of ``path`` must be a writable folder."""
    parent = path.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise argparse.ArgumentTypeError(f"{path}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"{path}: folder {parent} is not writable")


def output_file(text: str) -> Path:
    """An output file path, checked before any work: not a folder, under a writable folder
    (missing folders are created when the file is written)."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{path} is a folder; give a file name")
    if path.exists() and not os.access(path, os.W_OK):
        raise argparse.ArgumentTypeError(f"{path} exists and is not writable")
    _writable_parent(path)
    return path


def output_dir(text: str) -> Path:
    """An output folder path, checked before any work: not an existing file, under a
    writable folder."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{path} is a file; give a folder")
    if path.is_dir():
        if not os.access(path, os.W_OK | os.X_OK):
            raise argparse.ArgumentTypeError(f"folder {path} is not writable")
    else:
        _writable_parent(path)
    return path


def add_out_option(p: argparse.ArgumentParser, default: str, what: str, *, folder=False) -> None:
    """``-o/--out``: a file (or, with ``folder``, a folder) checked before any work."""
    p.add_argument(
        "-o",
        "--out",
        default=default,
        type=output_dir if folder else output_file,
        help=f"{what} (default {default})",
    )


def add_plot_option(p: argparse.ArgumentParser, what: str = "also write a PNG beside the CSV"):
    p.add_argument("--plot", action="store_true", help=what)


def add_cache_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--cache", default=str(DEFAULT_CACHE), help="folder for built FMUs")


def add_runtime_option(p: argparse.ArgumentParser, *, vehicle: bool = True) -> None:
    """``--runtime``: which FMU runtime to build (`fmu_src.build.RUNTIMES`); with
    ``vehicle`` the help says that the vehicle FMU follows it."""
    from fmu_src.build import RUNTIMES

    also = (
        "; the TwoAxleVehicle FMU is built in the same runtime (native: C, co-simulation)"
        if vehicle
        else ""
    )
    p.add_argument(
        "--runtime",
        choices=RUNTIMES,
        default=RUNTIMES[0],
        help="CurvedTrack runtime: pythonfmu (co-simulation, Python on the target; default) "
        "or native (C sources and a binary, co-simulation and model exchange; needs a C "
        f"compiler to build){also}",
    )


def add_scenario_option(p: argparse.ArgumentParser, *, required: bool = True) -> None:
    p.add_argument(
        "--scenario",
        required=required,
        default=None,
        help=f"scenario TOML file, or a built-in name ({', '.join(builtin_names())})",
    )


def position(text: str, track: Track) -> float:
    """A position in metres, or ``mid-span`` / ``fastener``."""
    if text == "mid-span":
        return track.L / 2
    if text == "fastener":
        return 0.0
    try:
        value = float(text)
    except ValueError:
        raise CliError(
            f"position {text!r} must be a number (m), 'mid-span' or 'fastener'"
        ) from None
    if not math.isfinite(value):
        raise CliError(f"position {text!r} must be finite")
    return value


def check_freq_range(args: argparse.Namespace, what: str) -> None:
    """``--fmin``/``--fmax`` (Hz) finite, positive and in order, checked before numpy sees
    them; CliError naming ``what`` otherwise."""
    if not (0 < args.fmin <= args.fmax < math.inf):
        raise CliError(
            f"{what} must satisfy 0 < fmin <= fmax < inf Hz, got {args.fmin}..{args.fmax}"
        )


def freq_grid(args: argparse.Namespace) -> np.ndarray:
    """``--n`` log-spaced frequencies from ``--fmin`` to ``--fmax`` (Hz)."""
    if args.n < 1:
        raise CliError(f"--n must be >= 1, got {args.n}")
    check_freq_range(args, "frequency range")
    # The ends in the allowed band before numpy spaces them: geomspace up to the largest
    # float overflows in its power and warns before the range check could refuse it.
    check_freqs(np.array([args.fmin, args.fmax]), name="--fmin..--fmax")
    return check_freqs(np.geomspace(args.fmin, args.fmax, args.n))


def parse_speed(text: str) -> float:
    """Speed in m/s from ``27.8``, ``27.8m/s`` or ``100km/h``."""
    t = text.strip().lower().replace(" ", "")
    scale = 1.0
    for suffix, factor in (("km/h", 1 / 3.6), ("kmh", 1 / 3.6), ("m/s", 1.0)):
        if t.endswith(suffix):
            t, scale = t[: -len(suffix)], factor
            break
    try:
        value = float(t) * scale
    except ValueError:
        raise CliError(f"speed {text!r} must be a number in m/s or end in km/h") from None
    if not (math.isfinite(value) and value > 0):
        raise CliError(f"speed {text!r} must be finite and > 0")
    return value


def scenario_path(text: str) -> Path:
    """A scenario file, or the path of the built-in scenario of that name."""
    path = Path(text)
    if not path.exists() and not path.suffix:
        return builtin(text)
    return path
