"""The receptance table and the CurvedTrack FMU: ``table``, ``build-fmu``, ``check-fmu``."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from curvetrack_core.rational import RationalModel, fit_table
from curvetrack_core.supports import check_support_changes
from curvetrack_core.table import ReceptanceTable, build_table

from .options import (
    CliError,
    add_contacts_option,
    add_out_option,
    add_runtime_option,
    add_support_changes_option,
    add_track_options,
    contacts_from_args,
    parse_speed,
    support_changes_from_args,
    track_from_args,
)


def fit_summary(model: RationalModel) -> str:
    """One line on a fitted model: order, band and worst errors."""
    i = model.info
    return (
        f"rational model: {model.order} poles ({i['complex_pairs']} complex pairs, "
        f"{i['real_poles']} real), fitted {i['f_fit_min_Hz']:g}-{i['f_max_Hz']:g} Hz; "
        f"max error point {100 * i['point_max']:.2f} %, cross/transfer "
        f"{100 * i['cross_max']:.2f} %, static {100 * i['static_error']:.3f} %; "
        f"passive: {i['passive']}"
    )


def cmd_table(args: argparse.Namespace) -> int:
    track = track_from_args(args)
    table = build_table(
        track, contacts_from_args(args.contacts, track),
        support_changes=support_changes_from_args(args),
    )  # fmt: skip
    model = fit_table(table)
    table = table.with_fit(model.to_dict())
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    table.save(out)
    print(f"wrote {out} ({table.freqs.size} frequencies, {table.contacts.size} contacts)")
    print(fit_summary(model))
    if args.csv:
        print(f"wrote {table.to_csv(out.with_suffix('.csv'))}")
    return 0


def cmd_build_fmu(args: argparse.Namespace) -> int:
    from fmu_src.build import build_fmu, build_rolling_fmu

    t0 = time.perf_counter()
    changes = support_changes_from_args(args)
    if args.speed is not None:
        speed = parse_speed(args.speed)
        if args.table is not None:
            raise CliError("--table is a stationary table; with --speed the moving table is built")
        track = track_from_args(args)
        if changes is not None:
            check_support_changes(track, changes, name="--support-changes")
        print(
            f"building the moving table of {track.R:g} m curve at {3.6 * speed:.0f} km/h "
            "and checking its fits between samples (about 1 s per load frequency, 122 "
            "frequencies)"
            + (", then the changed supports' fits (about 20 s)" if changes else "")
            + " ..."
        )
        path = build_rolling_fmu(
            track,
            args.out,
            speed=speed,
            contacts=contacts_from_args(args.contacts, track),
            runtime=args.runtime,
            support_changes=changes,
        )
        print(f"wrote {path} (rolling contacts) in {time.perf_counter() - t0:.1f} s")
        return 0
    if args.table is not None:
        if args.track is not None or args.overrides or args.contacts is not None or changes:
            raise CliError(
                "--table fixes the track, contacts and support changes; do not combine it "
                "with --track, --set, --contacts or --support-changes"
            )
        table = ReceptanceTable.load(args.table)
        track = table.track
    else:
        track = track_from_args(args)
        table = build_table(
            track, contacts_from_args(args.contacts, track), support_changes=changes
        )
    model = RationalModel.from_dict(table.fit) if table.fit else fit_table(table)
    path = build_fmu(track, args.out, table=table.with_fit(model.to_dict()), runtime=args.runtime)
    print(f"wrote {path} in {time.perf_counter() - t0:.1f} s")
    print(fit_summary(model))
    return 0


def cmd_check_fmu(args: argparse.Namespace) -> int:
    from fmu_src.accuracy import check_fmu, check_step
    from fmu_src.build import table_from_fmu
    from fmu_src.fmi import check_fmu_file

    check_step(args.step)  # before the table is recomputed (seconds of work)
    fmu = check_fmu_file(args.fmu)
    table = ReceptanceTable.load(args.table) if args.table is not None else table_from_fmu(fmu)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    worst = check_fmu(fmu, table, out, h=args.step)
    print(f"wrote {out}")
    for ch, w in worst.items():
        print(
            f"  force on {ch}: point amplitude/phase error up to 2 kHz "
            f"{w['amp_pct_to_2kHz']:.2f} % / {w['deg_to_2kHz']:.2f} deg, up to 4 kHz "
            f"{w['amp_pct_to_4kHz']:.2f} % / {w['deg_to_4kHz']:.2f} deg"
        )
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the table and FMU commands to the top-level parser's subcommands."""
    tb = sub.add_parser("table", help="receptance table between contact points, with its fit")
    add_track_options(tb)
    add_contacts_option(tb)
    add_support_changes_option(tb)
    add_out_option(tb, "results/receptance_table.npz", ".npz file")
    tb.add_argument("--csv", action="store_true", help="also export the table as CSV")
    tb.set_defaults(func=cmd_table)

    bf = sub.add_parser("build-fmu", help="build the CurvedTrack FMI 2.0 co-simulation FMU")
    add_track_options(bf)
    add_contacts_option(bf)
    add_support_changes_option(bf)
    bf.add_argument(
        "--table",
        type=Path,
        default=None,
        help="use this receptance table (.npz from 'curvetrack table')",
    )
    add_runtime_option(bf, vehicle=False)
    bf.add_argument(
        "--speed",
        default=None,
        help="contacts roll at this speed (m/s, or e.g. 80km/h): sleeper-passing excitation "
        "from the moving-load harmonics; the contact positions are those at t = 0. Without "
        "it the contacts are fixed (the stationary build)",
    )
    add_out_option(bf, "CurvedTrack.fmu", "FMU file to write")
    bf.set_defaults(func=cmd_build_fmu)

    cf = sub.add_parser("check-fmu", help="harmonic accuracy of a CurvedTrack FMU vs its table")
    cf.add_argument("fmu", help="the .fmu file")
    cf.add_argument(
        "--table",
        type=Path,
        default=None,
        help="table (.npz) to compare with (default: recomputed from the build recorded "
        "in the FMU)",
    )
    cf.add_argument("--step", type=float, default=2e-5, help="communication step, s")
    add_out_option(cf, "results/fmu_accuracy.png", "plot file")
    cf.set_defaults(func=cmd_check_fmu)
