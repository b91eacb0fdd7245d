"""Command ``sweep``: a parameter study (`studies.study_file`) run on Dask
(`studies.execution`)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .options import CliError, output_dir


def _workers(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--workers must be an integer >= 0, got {text!r}"
        ) from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"--workers must be an integer >= 0, got {n}")
    return n


def cmd_sweep(args: argparse.Namespace) -> int:
    from studies.execution import SweepInterrupted, run_sweep
    from studies.study_file import load_study

    study = load_study(args.study)
    try:
        out = args.out if args.out else output_dir(str(Path("results") / study.name))
    except argparse.ArgumentTypeError as exc:
        raise CliError(str(exc)) from None
    where = args.scheduler or (
        "here, one point at a time" if args.workers == 0 else "a local Dask cluster"
    )
    print(
        f"curvetrack sweep: study {study.name} ({study.kind}, {len(study.points())} points) "
        f"on {where}; results in {out}/"
    )
    t0 = time.perf_counter()
    try:
        rep = run_sweep(
            study,
            out,
            workers=args.workers,
            scheduler=args.scheduler,
            retry_failed=args.retry_failed,
            runtime=args.runtime,
        )
    except SweepInterrupted as exc:
        print(f"curvetrack sweep: {exc}", file=sys.stderr)
        return 130
    print(
        f"  {rep.computed} computed, {rep.skipped} done before, {len(rep.failed)} failed, "
        f"in {time.perf_counter() - t0:.1f} s; table {rep.table}"
        + (f" and {rep.parquet}" if rep.parquet else "")
    )
    for path in rep.plots:
        print(f"  plot {path}")
    for index, message in sorted(rep.failed.items()):
        print(f"  point {index} failed: {message}")
    return 1 if rep.failed else 0


def register(sub: argparse._SubParsersAction) -> None:
    from fmu_src.build import RUNTIMES

    sw = sub.add_parser(
        "sweep",
        help="run a parameter study (co-simulation or frequency) on Dask",
        description="Run every point of a study file that has no result yet (re-running "
        "resumes). Exit status 1 if a point failed, 130 on Ctrl-C (the folder is resumable).",
    )
    sw.add_argument("study", help="study file (TOML; see README, Parameter studies)")
    sw.add_argument(
        "--out", type=output_dir, default=None, help="results folder (default results/<study>)"
    )
    sw.add_argument(
        "--workers",
        type=_workers,
        default=None,
        help="local worker processes (default: one per core; 0: run here without Dask)",
    )
    sw.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDR",
        help="an existing Dask scheduler (tcp://host:8786) or its scheduler file (.json)",
    )
    sw.add_argument("--retry-failed", action="store_true", help="compute the failed points again")
    sw.add_argument(
        "--runtime", choices=RUNTIMES, default=None, help="FMU runtime (default: the study's)"
    )
    sw.set_defaults(func=cmd_sweep)
