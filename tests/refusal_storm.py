"""Run by tests/test_bad_input.py in a child process (a crash must not take the test run
down): many refused FMU calls of every kind, in fresh and reused instances of each FMU,
then a co-simulation that must equal a clean run made before them.

usage: python refusal_storm.py <pythonfmu track> <vehicle> [<native track> <native vehicle>]
Prints one JSON line: the number of refused calls and the largest force difference (N).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from fmu_src.fmi import FmuInstance
from vehicle_demo import cosim
from vehicle_demo.scenario import builtin, from_mapping, load

INSTANCES = 10  # fresh instances per FMU
ROUNDS = 10  # rounds of every kind of bad call per instance


def bad_calls(s, md):
    """Every kind of refused call, for an instance after initialisation."""
    by = {}
    for v in md.modelVariables:
        if v.type == "Real":
            by.setdefault(v.causality, []).append(v.valueReference)
    inputs, output, param = by["input"], by["output"][0], by["calculatedParameter"][0]
    return [
        lambda: s.setReal(inputs[:2], [6e4, math.nan]),
        lambda: s.setReal(inputs[:1], [math.inf]),
        lambda: s.setReal([output], [1.0]),
        lambda: s.setReal([param], [123.0]),
        lambda: s.setReal([10**6], [1.0]),
        lambda: s.getReal([10**6]),
        lambda: s.setInteger([0], [1]),
        lambda: s.getString([0]),
        lambda: s.setBoolean([0], [False]),
        lambda: s.doStep(0.0, 0.0),
        lambda: s.doStep(0.0, 5e-324),
        lambda: s.doStep(0.0, math.nan),
        lambda: s.doStep(-1.0, 2e-5),
        lambda: s.doStep(math.nan, 2e-5),
    ]


def storm(fmu: str) -> int:
    refused = 0
    for i in range(INSTANCES):
        inst = FmuInstance(fmu, f"storm_{i}")
        s = inst.slave
        try:
            s.doStep(0.0, 2e-5)  # before initialisation
        except Exception:
            refused += 1
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        for _ in range(ROUNDS):
            for call in bad_calls(s, inst.md):
                try:
                    call()
                except Exception:
                    pass
                refused += 1
        s.terminate()
        try:
            s.doStep(0.0, 2e-5)  # after terminate
        except Exception:
            refused += 1
        inst.close()
        inst.close()  # idempotent
    return refused


def main() -> None:
    track, vehicle = sys.argv[1:3]
    native, native_vehicle = (sys.argv[3:5] + ["", ""])[:2]
    sc = from_mapping(dict(load(builtin("sinusoid")).source, duration=0.01))
    clean = cosim.run_fmus(sc, Path(track), Path(vehicle))
    refused = 0
    for fmu in (track, vehicle, native, native_vehicle):
        if fmu:
            refused += storm(fmu)
    diffs = [
        np.max(np.abs(cosim.run_fmus(sc, Path(track), Path(vehicle))["force"] - clean["force"]))
    ]
    if native:
        diffs.append(
            np.max(
                np.abs(
                    cosim.run_fmus(sc, Path(native), Path(native_vehicle))["force"] - clean["force"]
                )
            )
        )
    print(json.dumps({"refused": refused, "max_force_difference_N": [float(d) for d in diffs]}))


if __name__ == "__main__":
    # Ends with the interpreter's and the libraries' whole teardown, which the test judges
    # too (its return code): this process loads 30-odd copies of pythonfmu's C++ library,
    # whose exit once corrupted the heap (README, Two runtimes: fixed in the GUID check).
    main()
