"""Track responses: ``receptance``, ``decay``, ``moving``, ``demo-mobility``."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from curvetrack_core.decay import decay_rate, third_octave_centres
from curvetrack_core.periodic import METHODS
from curvetrack_core.receptance import receptance, resonance_peaks, write_receptance_csv

from .options import (
    CliError,
    add_direction_options,
    add_out_option,
    add_plot_option,
    add_support_changes_option,
    add_track_options,
    check_freq_range,
    count,
    freq_grid,
    output_dir,
    parse_speed,
    position,
    positive,
    support_changes_from_args,
    track_from_args,
)


def _parent(path: str) -> Path:
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    return out


def cmd_receptance(args: argparse.Namespace) -> int:
    track = track_from_args(args)
    f = freq_grid(args)
    load_z = position(args.load_z, track)
    z = load_z if args.z is None else position(args.z, track)
    changes = support_changes_from_args(args)
    H = receptance(
        track, f, load=args.load, load_z=load_z, z=z, response=args.response,
        method=args.method, support_changes=changes,
    )[:, 0]  # fmt: skip
    out = write_receptance_csv(
        _parent(args.out), track, f, H, load=args.load, load_z=load_z, response=args.response,
        z=z, support_changes=changes,
    )  # fmt: skip
    print(f"wrote {out} ({f.size} frequencies)")
    if args.plot:
        from curvetrack_core.plots import plot_spectrum

        curves = {f"z = {z:g} m": H}
        if changes is not None:
            # The periodic track beside the changed one: what the change does.
            periodic = receptance(
                track, f, load=args.load, load_z=load_z, z=z, response=args.response,
                method=args.method,
            )[:, 0]  # fmt: skip
            curves = {f"z = {z:g} m, periodic track": periodic,
                      f"z = {z:g} m, supports changed ({args.support_changes})": H}  # fmt: skip
        png = plot_spectrum(
            f,
            curves,
            out.with_suffix(".png"),
            ylabel="Receptance (dB re 1 m/N)",
            title=f"{args.response} / {args.load} force, R = {track.R:g} m",
        )
        print(f"wrote {png}")
    return 0


def cmd_decay(args: argparse.Namespace) -> int:
    track = track_from_args(args)
    check_freq_range(args, "band range")
    d = decay_rate(
        track,
        direction=args.direction,
        bands=third_octave_centres(args.fmin, args.fmax),
        method=args.method,
    )
    out = d.to_csv(_parent(args.out), track)
    print(f"wrote {out} ({d.centres.size} bands)")
    if args.plot:
        from curvetrack_core.plots import plot_decay

        title = f"{args.direction} decay rate, R = {track.R:g} m"
        print(f"wrote {plot_decay(d, out.with_suffix('.png'), title=title)}")
    return 0


def cmd_moving(args: argparse.Namespace) -> int:
    from curvetrack_core.moving import moving_history

    track = track_from_args(args)
    v = parse_speed(args.speed)
    z_obs = position(args.z_obs, track)
    half = args.t_span / 2 if args.t_span is not None else max(0.25, 6.0 / v)
    t = z_obs / v + np.linspace(-half, half, args.n_time)
    h = moving_history(
        track,
        f_load=args.f_load,
        speed=v,
        load=args.load,
        response=args.response,
        z_obs=z_obs,
        t=t,
        n_freq=args.n_freq,
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    spec, hist = h.to_csv(out, track)
    print(f"wrote {spec} and {hist}")
    print(f"max velocity amplitude: {h.max_velocity_amplitude:.4e} m/(N s)")
    if args.plot:
        from curvetrack_core.plots import plot_moving_figures

        for p in plot_moving_figures(track, out, f_load=args.f_load, speed=v, z_obs=z_obs):
            print(f"wrote {p}")
    return 0


def cmd_demo_mobility(args: argparse.Namespace) -> int:
    from curvetrack_core.plots import (
        plot_fig7,
        plot_fig12_13,
        plot_fig14,
        plot_mobility_comparison,
    )
    from curvetrack_core.presets import preset

    track = track_from_args(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    f = np.geomspace(10, 5000, 2000)
    L = track.L
    mid = receptance(track, f, load="vertical", load_z=L / 2, z=L / 2, response="vertical")[:, 0]
    lat = receptance(track, f, load="lateral", load_z=L / 2, z=L / 2, response="lateral")[:, 0]
    others = {}
    for name in args.compare:
        try:
            others[name] = preset(name)
        except ValueError as exc:
            raise CliError(f"--compare: {exc}") from None
    paths = [
        plot_fig7(track, out / "fig7_mobility.png"),
        plot_fig12_13(track, out / "fig12_13_radius.png"),
        plot_fig14(track, out / "fig14_decay.png"),
    ]
    if others:
        label = str(args.track) if args.track is not None else args.preset
        paths.append(
            plot_mobility_comparison({label: track, **others}, out / "mobility_comparison.png")
        )
    pv = resonance_peaks(f, 2j * np.pi * f * mid, 0.1)
    pl = resonance_peaks(f, 2j * np.pi * f * lat, 0.05)
    lines = [
        f"track: preset/track R = {track.R:g} m, L = {L:g} m, support = {track.support}",
        "vertical point mobility at mid-span, peaks (Hz): " + ", ".join(f"{x:.0f}" for x in pv),
        "lateral point mobility at mid-span, peaks (Hz): " + ", ".join(f"{x:.0f}" for x in pl),
        f"figures: {', '.join(p.name for p in paths)}",
        f"wall time: {time.perf_counter() - t0:.1f} s",
    ]
    (out / "summary.txt").write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"curvetrack mobility demo -> {out}/")
    for line in lines:
        print("  " + line)
    return 0


def _add_method_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--method",
        choices=METHODS,
        default="floquet",
        help="periodic solver: residues at the Floquet multipliers (floquet, exact, the "
        "default) or the κ quadrature to rtol 1e-5 (quadrature, the independent check)",
    )


def register(sub: argparse._SubParsersAction) -> None:
    """Add the track-response commands to the top-level parser's subcommands."""
    r = sub.add_parser("receptance", help="rail-head receptance spectrum to CSV")
    add_track_options(r)
    add_direction_options(r, "load", "response")
    r.add_argument(
        "--load-z",
        default="mid-span",
        help="load position: metres from a fastener, 'mid-span' or 'fastener'",
    )
    r.add_argument("--z", default=None, help="response position (default: the load position)")
    r.add_argument("--fmin", type=float, default=10.0, help="lowest frequency, Hz (default 10)")
    r.add_argument("--fmax", type=float, default=5000.0, help="highest frequency, Hz")
    r.add_argument(
        "--n",
        type=count("--n", 2, 200_000),
        default=1000,
        help="number of log-spaced frequencies (2 to 200000)",
    )
    _add_method_option(r)
    add_support_changes_option(r)
    add_out_option(r, "results/receptance.csv", "CSV file to write")
    add_plot_option(r)
    r.set_defaults(func=cmd_receptance)

    d = sub.add_parser("decay", help="EN 15461 decay rates to CSV")
    add_track_options(d)
    add_direction_options(d, "direction")
    d.add_argument("--fmin", type=float, default=100.0, help="lowest band centre, Hz")
    d.add_argument("--fmax", type=float, default=5000.0, help="highest band centre, Hz")
    _add_method_option(d)
    add_out_option(d, "results/decay.csv", "CSV file to write")
    add_plot_option(d)
    d.set_defaults(func=cmd_decay)

    mv = sub.add_parser("moving", help="response to a moving harmonic load (spectrum, history)")
    add_track_options(mv)
    add_direction_options(mv, "load", "response")
    mv.add_argument("--f-load", type=float, default=200.0, help="load frequency, Hz (>= 0)")
    mv.add_argument("--speed", default="100km/h", help="load speed in m/s, or e.g. 100km/h")
    mv.add_argument(
        "--z-obs",
        default="mid-span",
        help="observation point: metres from a fastener, 'mid-span' or 'fastener'",
    )
    mv.add_argument(
        "--n-freq",
        type=count("--n-freq", 8, 2**20),
        default=4096,
        help="frequency points of the spectrum (8 to 1048576)",
    )
    mv.add_argument(
        "--n-time",
        type=count("--n-time", 2, 1_000_000),
        default=2001,
        help="time points of the history (2 to 1000000)",
    )
    mv.add_argument(
        "--t-span",
        type=positive("--t-span", "s"),
        default=None,
        help="length of the history, s, centred on the passage (default 12 m/v)",
    )
    add_out_option(mv, "results/moving", "output folder", folder=True)
    add_plot_option(mv, "also draw the paper's Figs. 15-21")
    mv.set_defaults(func=cmd_moving)

    m = sub.add_parser("demo-mobility", help="the paper's Figs. 7, 12-14 for a track")
    add_track_options(m)
    m.add_argument("--out", default="results/mobility", type=output_dir, help="output folder")
    m.add_argument(
        "--compare",
        action="append",
        default=[],
        metavar="PRESET",
        help="also draw the point mobility against this preset's (mobility_comparison.png; "
        "repeatable), e.g. --preset ballasted_60e1 --compare metro_gb60",
    )
    m.set_defaults(func=cmd_demo_mobility)
