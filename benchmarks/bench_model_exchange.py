"""Benchmark: model exchange against co-simulation, in one run.

Run with ``.venv/bin/python benchmarks/bench_model_exchange.py``.

1. The native stationary CurvedTrack (default scenario's track, fixed contacts) under a
   300 Hz force on contact 1 (6e4 N ± 5e3 N), 0.02 s, output every 2e-5 s, through
   ``fmpy.simulate_fmu``: co-simulation (the baseline) against model exchange with fmpy's
   CVode (dense Jacobian by finite differences; fmpy uses neither the directional
   derivatives nor the dependencies) at rtol 1e-4 (interleaved with the co-simulation,
   best of ``--repeat``) and 1e-6 (once), with the deviation from the co-simulation
   (fmpy holds the input constant over each output interval in model exchange, which
   alone costs about 1 % of the range at 300 Hz).
2. The vehicle–track pair on the dipped joint (fixed contacts, 0.4 s, native FMUs): the
   implicit co-simulation master (the baseline) against `vehicle_demo.exchange.run` (one
   ODE, scipy BDF on the factored Jacobian), and against the same integration with a dense
   LU of the whole Jacobian (what the factored form saves).

Times are best of ``--repeat`` for [1] and of 2 for [2] (the rtol 1e-6 run and the dense
LU: one run each).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from fmpy import read_model_description, simulate_fmu

sys.path.insert(0, str(Path(__file__).resolve().parent))
from timing import best_of, best_of_interleaved  # noqa: E402

from vehicle_demo import cosim, exchange  # noqa: E402
from vehicle_demo.fmu_cache import DEFAULT_CACHE, track_fmu_for, vehicle_fmu_for  # noqa: E402
from vehicle_demo.scenario import builtin, from_mapping, load  # noqa: E402


def _force_signal(stop: float) -> np.ndarray:
    t = np.arange(0.0, stop + 1e-4, 1e-4)
    names = ["force_vertical_1", "force_lateral_1", "force_vertical_2", "force_lateral_2"]
    sig = np.zeros(t.size, dtype=[("time", float)] + [(n, float) for n in names])
    sig["time"] = t
    sig["force_vertical_1"] = 6e4 + 5e3 * np.sin(2 * np.pi * 300 * t)
    return sig


def track_alone(fmu: Path, repeat: int) -> None:
    stop, sig = 0.02, _force_signal(0.02)
    common = dict(stop_time=stop, output_interval=2e-5, input=sig, output=["disp_vertical_1"])
    runs = {"cs": lambda: simulate_fmu(str(fmu), **common)}
    for rtol in (1e-4, 1e-6):
        runs[rtol] = lambda r=rtol: simulate_fmu(
            str(fmu), fmi_type="ModelExchange", solver="CVode", relative_tolerance=r, **common
        )
    # rtol 1e-6 takes ~15x longer than 1e-4: measured once, after the interleaved pairs
    slow = runs.pop(1e-6)
    times = best_of_interleaved(runs, repeat)
    times[1e-6] = best_of(slow, 1)
    t_cs, cs = times["cs"]
    y_cs = cs["disp_vertical_1"]
    n_x = read_model_description(str(fmu)).numberOfContinuousStates
    print(f"[1] track alone ({n_x} states), 300 Hz force, {stop} s: co-simulation {t_cs:.3f} s")
    for rtol in (1e-4, 1e-6):
        t_me, me = times[rtol]
        dev = np.max(np.abs(me["disp_vertical_1"] - y_cs)) / np.ptp(y_cs)
        print(
            f"    model exchange, fmpy CVode rtol {rtol:g}: {t_me:.3f} s = "
            f"{t_me / t_cs:.1f}x co-simulation; max deviation {100 * dev:.2f} % of the range"
        )


def pair(repeat: int) -> None:
    sc = from_mapping(dict(load(builtin("dipped_joint")).source, contact="fixed"))
    track = track_fmu_for(sc, DEFAULT_CACHE, "native")
    vehicle = vehicle_fmu_for(sc, DEFAULT_CACHE, "native")
    t_cs, ref = best_of(lambda: cosim.run_fmus(sc, track, vehicle), repeat)
    t_me, me = best_of(lambda: exchange.run(sc, track, vehicle), repeat)
    f_ref, f_me = ref["force"][:, 0], me["force"][:, 0]
    dev = np.sqrt(np.mean((f_me - f_ref) ** 2)) / np.std(f_ref)
    print(f"[2] dipped joint, fixed contacts, {sc.duration} s: implicit master {t_cs:.2f} s")
    print(
        f"    model exchange, one ODE (StructuredBDF): {t_me:.2f} s = {t_me / t_cs:.1f}x; "
        f"{me['rhs_evaluations']} right-hand sides, {me['jacobians']} Jacobians, "
        f"{me['factorisations']} factorisations; rms deviation {100 * dev:.3f} % of the "
        "dynamic force"
    )
    t_dense, _ = best_of(lambda: exchange.run(sc, track, vehicle, method="BDF-dense"), 1)
    print(f"    the same with a dense LU of the Jacobian: {t_dense:.2f} s ({t_dense / t_me:.1f}x)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    sc = from_mapping(dict(load(builtin("default")).source, contact="fixed"))
    track_alone(track_fmu_for(sc, DEFAULT_CACHE, "native"), args.repeat)
    pair(2)


if __name__ == "__main__":
    main()
