"""The vehicle co-simulation: ``demo``, ``regress record|check``, ``export-ssp``."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from vehicle_demo import regress
from vehicle_demo.cosim import INTERFACES, run_scenario
from vehicle_demo.master import CosimError, CosimInterrupted
from vehicle_demo.scenario import builtin, from_mapping, load
from vehicle_demo.ssp import export_ssp

from .options import (
    CliError,
    add_cache_option,
    add_runtime_option,
    add_scenario_option,
    output_dir,
    output_file,
    scenario_path,
)


def cmd_demo(args: argparse.Namespace) -> int:
    path = scenario_path(args.scenario) if args.scenario else builtin("default")
    sc = load(path)
    if args.rails is not None and args.rails != sc.rails:
        sc = from_mapping(dict(sc.source, rails=args.rails), source=str(path))
    if args.interface == "me" and (args.runtime != "native" or sc.rails != 1):
        raise CliError(
            "--interface me needs --runtime native (the pythonfmu FMUs are co-simulation "
            f"only) and one rail (the scenario has rails = {sc.rails})"
        )
    try:
        out = args.out if args.out else output_dir(str(Path("results") / sc.name))
    except argparse.ArgumentTypeError as exc:
        raise CliError(str(exc)) from None
    print(
        f"curvetrack demo: scenario {sc.name} ({path}), {sc.duration:g} s at "
        f"{3.6 * sc.speed:.0f} km/h, step {sc.step:g} s, R = {sc.track.R:g} m"
    )
    coupling = "model exchange, one ODE (scipy BDF)" if args.interface == "me" else "co-simulation"
    print(
        f"  building/loading the CurvedTrack and TwoAxleVehicle FMUs ({args.runtime} runtime) "
        f"(cached in {args.cache}); coupling: {coupling} ..."
    )
    t0 = time.perf_counter()
    try:
        s = run_scenario(
            sc,
            out,
            cache=Path(args.cache),
            progress=True,
            runtime=args.runtime,
            interface=args.interface,
        )
    except CosimInterrupted as exc:
        kept = f"results so far in {out}/" if exc.has_results else "nothing computed yet"
        print(f"curvetrack demo: {exc}; {kept}", file=sys.stderr)
        return 130
    except CosimError as exc:
        kept = f"results so far in {out}/" if exc.has_results else "no results"
        raise CliError(f"co-simulation stopped: {exc} ({kept})") from None
    print(
        f"  {coupling} done in {time.perf_counter() - t0:.1f} s; outputs in {out}/: "
        "forces.csv, summary.json, forces.png, force_spectrum.png"
    )
    print(
        f"  static wheel load {s['static_wheel_load_N'] / 1e3:.2f} kN, quasi-static lateral "
        f"load {s['quasi_static_lateral_load_N'] / 1e3:.2f} kN"
    )
    for i, w in s["wheels"].items():
        print(
            f"  wheel {i}: vertical max {w['vertical_max_N'] / 1e3:.2f} kN, min "
            f"{w['vertical_min_N'] / 1e3:.2f} kN, dynamic rms {w['vertical_dynamic_rms_N']:.0f}"
            f" N, dynamic factor {w['dynamic_factor']:.3f}; lateral max "
            f"{w['lateral_max_N'] / 1e3:.2f} kN"
        )
    return 0


def cmd_regress(args: argparse.Namespace) -> int:
    path = scenario_path(args.scenario)
    try:
        if args.action == "record":
            out = regress.record(
                path, args.into, cache=Path(args.cache), runtime=args.runtime, force=args.force
            )
            print(f"wrote reference for {path.stem} into {out}/")
            return 0
        res = regress.check(
            path,
            args.reference,
            cache=Path(args.cache),
            plot_dir=args.plot_dir,
            runtime=args.runtime,
        )
    except CosimError as exc:
        raise CliError(f"co-simulation stopped: {exc}") from None
    print(res.table())
    print(
        f"excitation max deviation: {res.excitation_max_deviation:.3g} m (tolerance "
        f"{res.excitation_tolerance:.3g} m): {'pass' if res.excitation_passed else 'FAIL'}"
    )
    if res.description_difference:
        print(f"FAIL: {res.description_difference}")
    if res.plot:
        print(f"overlay plot: {res.plot}")
    if res.passed:
        print("PASS")
    elif not all(c.passed for c in res.channels):
        print("FAIL: forces outside the tolerance band")
    else:
        print("FAIL")
    return 0 if res.passed else 1


def cmd_export_ssp(args: argparse.Namespace) -> int:
    sc = load(scenario_path(args.scenario))
    out = export_ssp(sc, args.out, cache=Path(args.cache), runtime=args.runtime)
    print(
        f"wrote {out} (scenario {sc.name}: CurvedTrack and TwoAxleVehicle, 8 connections, "
        f"start values for static equilibrium; run {sc.duration:g} s at step {sc.step:g} s)"
    )
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the vehicle commands to the top-level parser's subcommands."""
    dm = sub.add_parser("demo", help="co-simulate the vehicle and the track FMU (a scenario)")
    add_scenario_option(dm, required=False)
    dm.add_argument(
        "--out", default=None, type=output_dir, help="output folder (default results/<name>)"
    )
    add_cache_option(dm)
    add_runtime_option(dm)
    dm.add_argument(
        "--rails",
        type=int,
        choices=(1, 2),
        default=None,
        help="1: outer rail only; 2: both rails with rolling wheelsets "
        "(overrides the scenario's rails field)",
    )
    dm.add_argument(
        "--interface",
        choices=INTERFACES,
        default="cs",
        help="cs: co-simulation, the implicit master (default); me: both FMUs in model "
        "exchange integrated together as one stiff ODE (scipy BDF with the track's exact "
        "directional derivatives; needs --runtime native and one rail)",
    )
    dm.set_defaults(func=cmd_demo)

    rg = sub.add_parser("regress", help="record or check wheel-rail force references")
    rsub = rg.add_subparsers(dest="action", required=True)
    rr = rsub.add_parser("record", help="run a scenario and write its reference folder")
    add_scenario_option(rr)
    rr.add_argument("--into", required=True, type=output_dir, help="reference folder to write")
    rr.add_argument("--force", action="store_true", help="replace an existing reference in --into")
    rc = rsub.add_parser("check", help="re-run a scenario and compare with a reference")
    add_scenario_option(rc)
    rc.add_argument("--reference", required=True, help="reference folder")
    rc.add_argument(
        "--plot-dir",
        default="results/regress",
        type=output_dir,
        help="folder for the overlay plot",
    )
    for p in (rr, rc):
        add_cache_option(p)
        add_runtime_option(p)
        p.set_defaults(func=cmd_regress)

    es = sub.add_parser("export-ssp", help="write the vehicle-track system as an SSP 1.0 file")
    add_scenario_option(es)
    es.add_argument("-o", "--out", default="system.ssp", type=output_file, help="SSP file to write")
    add_cache_option(es)
    add_runtime_option(es)
    es.set_defaults(func=cmd_export_ssp)
