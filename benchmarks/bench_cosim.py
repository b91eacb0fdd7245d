"""Benchmark: the default co-simulation scenario, wall seconds per simulated second.

Run with ``.venv/bin/python benchmarks/bench_cosim.py``.

In one run, at the default step (2e-5 s) and for the default scenario (1 s, 80 km/h,
random roughness):

1. the co-simulation of the CurvedTrack and TwoAxleVehicle FMUs through fmpy (target: the
   1 s scenario in under 10 s on 2 cores, and at most 3× the overhead floor);
2. the overhead floor: the same master driving two trivial pythonfmu FMUs with the same
   interfaces that do no work (the vehicle's constant forces converge in one contact
   iteration); [2b] the same with the trivial vehicle's forces missed by the master's
   predictor, so that it makes the real pair's calls (two iterations a step);
3. the monolithic reference: the same master on the same models in one process, no FMUs;
4. the co-simulation of the native CurvedTrack and native TwoAxleVehicle (what ``curvetrack
   demo --runtime native`` runs; target: under half the time of [1]);
5. the native CurvedTrack with the pythonfmu vehicle: what the Python vehicle costs;
6. libcosim (a C++ master, through libcosimpy) running the SSP export of the same two
   native FMUs (`vehicle_demo.ssp`, its explicit coupling) for the same 1 s, against which
   our implicit master with the native FMUs [4] must stay within 2×;
7. the models' own work: [3] less [7a], the same master on two in-process participants
   that do no work (two contact iterations a step, as [1]). This is what the Python track
   and vehicle models cost with no FMU around them at all; against the floor [2] it says
   how much of [1]'s 3× budget the models' arithmetic alone already takes.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
from pythonfmu.builder import FmuBuilder

from fmu_src.build import read_fmu_model
from vehicle_demo import cosim, fmu_cache, master, participants, ssp
from vehicle_demo.fmu import vehicle_config
from vehicle_demo.scenario import builtin, load

HERE = Path(__file__).resolve().parent


def _floor_run(sc, track: Path, vehicle: Path, misses: bool = False) -> dict:
    """The master on the two empty FMUs: not CurvedTrack builds, so `cosim.run_fmus`
    (which checks the track FMU against the scenario) would refuse them. ``misses``: the
    vehicle's forces change so that the contact loop takes two iterations a step."""
    t, v = participants.FmuTrack(track), participants.FmuVehicle(vehicle)
    v.slave.setBoolean([v.vr["predictor_misses"]], [misses])
    try:
        return master.run(sc, t, v)
    finally:
        t.close()
        v.close()


class _IdleTrack:
    """An in-process track participant that does no work: a constant point."""

    time_varying = True

    def __init__(self, m: int) -> None:
        self._y, self._C = np.zeros(m), 1e-11 * np.eye(m)

    def init(self, forces) -> None:
        pass

    def displacement(self, forces):
        return self._y.copy()

    def set_forces(self, forces) -> None:
        pass

    def point(self):
        return self._y, self._C

    def step(self, t: float, h: float) -> None:
        pass

    def last_message(self) -> str:
        return ""


class _IdleVehicle:
    """An in-process vehicle participant that does no work; its first force alternates by
    1 N from step to step, which the master's predictor misses (two iterations a step, as
    the real pair and [2b])."""

    def __init__(self, loads) -> None:
        self._F, self._dF = np.array(loads, dtype=float), np.zeros(len(loads))
        self._wheel, self._steps = [0.0] * (len(loads) // 2), 0

    def init(self, rail) -> None:
        pass

    def evaluate(self, rail):
        return self._F, self._dF, self._wheel

    def set_rail(self, rail) -> None:
        pass

    def step(self, t: float, h: float) -> None:
        self._steps += 1
        self._F = self._F.copy()
        self._F[0] += 1.0 if self._steps % 2 else -1.0

    def last_message(self) -> str:
        return ""


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def _libcosim_seconds(package: Path, stop_time: float) -> float:
    """Wall time of libcosim simulating ``package`` to ``stop_time`` (s), loading excluded."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(str(package))
    t0 = time.perf_counter()
    if not ex.simulate_until(int(round(stop_time * 1e9))):
        raise RuntimeError("libcosim failed")
    return time.perf_counter() - t0


def main() -> None:
    sc = load(builtin("default"))
    cache = Path("results") / "fmu_cache"
    t_fmu, v_fmu = fmu_cache.track_fmu_for(sc, cache), fmu_cache.vehicle_fmu_for(sc, cache)
    n_fmu = fmu_cache.track_fmu_for(sc, cache, "native")
    nv_fmu = fmu_cache.vehicle_fmu_for(sc, cache, "native")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        ft = FmuBuilder.build_FMU(HERE / "overhead_floor_track.py", dest=tmp / "FloorTrack.fmu")
        fv = FmuBuilder.build_FMU(HERE / "overhead_floor_vehicle.py", dest=tmp / "FloorVehicle.fmu")
        model = read_fmu_model(t_fmu)
        # [1] and [2] alternate, so that a slow spell of the machine weighs on both.
        pairs = [
            (timed(lambda: cosim.run_fmus(sc, t_fmu, v_fmu)),
             timed(lambda: _floor_run(sc, Path(ft), Path(fv))))
            for _ in range(3)
        ]  # fmt: skip
        t_co, res = min((p[0] for p in pairs), key=lambda r: r[0])
        t_floor, res_f = min((p[1] for p in pairs), key=lambda r: r[0])
        t_floor2, res_f2 = min(
            (timed(lambda: _floor_run(sc, Path(ft), Path(fv), misses=True)) for _ in range(3)),
            key=lambda r: r[0],
        )
        t_nat, res_n = min(
            (timed(lambda: cosim.run_fmus(sc, n_fmu, nv_fmu)) for _ in range(3)),
            key=lambda r: r[0],
        )
        package = ssp.export_ssp(sc, tmp / "default.ssp", cache=cache, runtime="native")
        t_lc = min(_libcosim_seconds(package, sc.duration) for _ in range(3))
        t_mix, res_x = timed(lambda: cosim.run_fmus(sc, n_fmu, v_fmu))
        t_mono, res_m = min(
            (
                timed(
                    lambda: master.run(
                        sc,
                        participants.LocalTrack(model),
                        participants.LocalVehicle(vehicle_config(sc)),
                    )
                )
                for _ in range(3)
            ),
            key=lambda r: r[0],
        )
        loads = sc.initial_forces()
        t_idle, res_i = min(
            (
                timed(lambda: master.run(sc, _IdleTrack(len(loads)), _IdleVehicle(loads)))
                for _ in range(3)
            ),
            key=lambda r: r[0],
        )
    per = 1.0 / sc.duration
    print(
        f"default scenario: {sc.duration:g} s simulated, step {sc.step:g} s, "
        f"{res['time_s'].size} communication points"
    )
    print(
        f"[1] co-simulation (2 FMUs, fmpy)  {t_co * per:6.2f} s per simulated s "
        f"(mean {res['iterations'].mean():.2f} contact iterations)  target < 10 s: "
        f"{'met' if t_co < 10 else 'NOT met'}"
    )
    print(
        f"[2] overhead floor (2 empty FMUs) {t_floor * per:6.2f} s per simulated s "
        f"(mean {res_f['iterations'].mean():.2f} iterations) -> co-simulation = "
        f"{t_co / t_floor:.2f}x floor (target <= 3x: {'met' if t_co <= 3 * t_floor else 'NOT met'})"
    )
    print(
        f"[2b] floor, two iterations        {t_floor2 * per:6.2f} s per simulated s "
        f"(mean {res_f2['iterations'].mean():.2f} iterations, as [1]) -> co-simulation = "
        f"{t_co / t_floor2:.2f}x this floor"
    )
    print(
        f"[3] monolithic reference          {t_mono * per:6.2f} s per simulated s -> FMUs cost "
        f"{t_co / t_mono:.2f}x in-process"
    )
    work = t_mono - t_idle
    print(
        f"[7] the models' own work          {work * per:6.2f} s per simulated s = [3] "
        f"{t_mono * per:.2f} - [7a] the master alone {t_idle * per:.2f} (mean "
        f"{res_i['iterations'].mean():.2f} iterations) -> {work / t_floor:.2f}x floor [2] "
        f"before any FMU cost"
    )
    dev = abs(res_n["force"] - res["force"]).max()
    print(
        f"[4] co-simulation, native FMUs    {t_nat * per:6.2f} s per simulated s -> "
        f"{t_nat / t_co:.2f}x of [1] (target < 0.5x: {'met' if t_nat < 0.5 * t_co else 'NOT met'})"
        f"; forces differ from [1] by at most {dev:.2g} N"
    )
    print(
        f"[6] libcosim, same native FMUs    {t_lc * per:6.2f} s per simulated s -> [4] = "
        f"{t_nat / t_lc:.2f}x libcosim (target <= 2x: {'met' if t_nat <= 2 * t_lc else 'NOT met'})"
    )
    dev_x = abs(res_x["force"] - res_n["force"]).max()
    print(
        f"[5] native track, Python vehicle  {t_mix * per:6.2f} s per simulated s -> "
        f"{t_mix / t_co:.2f}x of [1]; forces differ from [4] by at most {dev_x:.2g} N"
    )


if __name__ == "__main__":
    main()
