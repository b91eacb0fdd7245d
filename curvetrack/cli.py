"""Command-line interface of curvetrack: track responses, the FMU, the vehicle co-simulation.

Every command takes the track as a preset with overrides (``--preset metro_gb60 --set
R=20``) or a TOML file (``--track FILE``). Errors in the input end the program with exit
status 2 and a one-line message naming the problem.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from . import fmu_commands, study_commands, track_commands, vehicle_commands
from .options import CliError


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="curvetrack", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    for group in (track_commands, fmu_commands, vehicle_commands, study_commands):
        group.register(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (CliError, ValueError) as exc:
        print(f"curvetrack: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # e.g. a disk that fills up while writing
        where = f" ({exc.filename})" if exc.filename else ""
        print(f"curvetrack: error: {exc.strerror or exc}{where}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("curvetrack: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
