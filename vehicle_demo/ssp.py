"""The vehicle–track system as an SSP 1.0 package, and a master that runs it.

`export_ssp` writes ``system.ssp``: a zip holding ``SystemStructure.ssd`` and both FMUs
under ``resources/``. The SSD lists the two components, the eight connections (rail
displacements track → vehicle, contact forces vehicle → track) and, as inline parameter
bindings, the start values that put the system in static equilibrium: the static wheel and
lateral loads on the track's force inputs and the static rail displacements on the
vehicle's inputs.

`run_ssp` is a master that reads such a package and co-simulates it with *explicit*
(Jacobi) coupling at a fixed step: at each step every FMU receives the outputs its inputs
are connected to from the previous step, then both step, then the outputs are read. This
is the coupling an SSP-driven master such as libcosim's fixed-step algorithm applies; it is
stable here because the loop gain per step (Hertz stiffness × one-step rail compliance) is
about 0.04. It differs from `master.run`, which solves the contact loop implicitly at every
point: the explicit scheme lags by one step, a first-order error (on the dipped joint at
2e-5 s, 19 % rms of the dynamic force, halving with the step; tests/test_ssp.py).
"""

from __future__ import annotations

import os
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np

from curvetrack_core.channels import channel_names
from curvetrack_core.receptance import static_receptance_matrix
from fmu_src.fmi import FmuInstance

from .fmu_cache import DEFAULT_CACHE, track_fmu_for, vehicle_fmu_for
from .scenario import Scenario

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    # libcosim reads the step size from its own annotation of the default experiment.
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
CH = channel_names(2)
CONNECTIONS = [("track", f"disp_{c}", "vehicle", f"rail_disp_{c}") for c in CH] + [
    ("vehicle", f"force_{c}", "track", f"force_{c}") for c in CH
]


def initial_values(sc: Scenario) -> dict[str, dict[str, float]]:
    """Start values of the static equilibrium, per component."""
    W, Y = sc.vehicle.static_wheel_load, sc.lateral_load
    u = np.array([W, Y, W, Y])
    y = static_receptance_matrix(sc.track, positions=sc.contacts) @ u
    return {
        "track": {f"force_{c}": float(v) for c, v in zip(CH, u, strict=True)},
        "vehicle": {f"rail_disp_{c}": float(v) for c, v in zip(CH, y, strict=True)},
    }


def _ssd(sc: Scenario, sources: dict[str, str]) -> bytes:
    for prefix, uri in NS.items():
        ET.register_namespace(prefix, uri)
    q = {k: "{" + v + "}" for k, v in NS.items()}
    root = ET.Element(
        q["ssd"] + "SystemStructureDescription",
        {"version": "1.0", "name": f"VehicleTrack_{sc.name}"},
    )
    system = ET.SubElement(root, q["ssd"] + "System", {"name": "VehicleTrack"})
    elements = ET.SubElement(system, q["ssd"] + "Elements")
    start = initial_values(sc)
    io = {
        "track": ([f"force_{c}" for c in CH], [f"disp_{c}" for c in CH]),
        "vehicle": ([f"rail_disp_{c}" for c in CH], [f"force_{c}" for c in CH]),
    }
    for name in ("track", "vehicle"):
        comp = ET.SubElement(
            elements,
            q["ssd"] + "Component",
            {"name": name, "type": "application/x-fmu-sharedlibrary", "source": sources[name]},
        )
        conns = ET.SubElement(comp, q["ssd"] + "Connectors")
        ins, outs = io[name]
        for kind, names in (("input", ins), ("output", outs)):
            for n in names:
                c = ET.SubElement(conns, q["ssd"] + "Connector", {"name": n, "kind": kind})
                ET.SubElement(c, q["ssc"] + "Real")
        binding = ET.SubElement(
            ET.SubElement(comp, q["ssd"] + "ParameterBindings"), q["ssd"] + "ParameterBinding"
        )
        values = ET.SubElement(binding, q["ssd"] + "ParameterValues")
        pset = ET.SubElement(
            values, q["ssv"] + "ParameterSet", {"version": "1.0", "name": f"{name}_equilibrium"}
        )
        params = ET.SubElement(pset, q["ssv"] + "Parameters")
        for n, v in start[name].items():
            p = ET.SubElement(params, q["ssv"] + "Parameter", {"name": n})
            ET.SubElement(p, q["ssv"] + "Real", {"value": repr(v)})
    connections = ET.SubElement(system, q["ssd"] + "Connections")
    for a, ac, b, bc in CONNECTIONS:
        ET.SubElement(
            connections,
            q["ssd"] + "Connection",
            {"startElement": a, "startConnector": ac, "endElement": b, "endConnector": bc},
        )
    experiment = ET.SubElement(
        root, q["ssd"] + "DefaultExperiment", {"startTime": "0.0", "stopTime": repr(sc.duration)}
    )
    note = ET.SubElement(
        ET.SubElement(experiment, q["ssd"] + "Annotations"),
        q["ssc"] + "Annotation",
        {"type": "com.opensimulationplatform"},
    )
    ET.SubElement(
        ET.SubElement(note, q["osp"] + "Algorithm"),
        q["osp"] + "FixedStepAlgorithm",
        {"baseStepSize": repr(sc.step)},
    )
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def export_ssp(
    sc: Scenario, out: str | Path, *, cache: Path | None = None, runtime: str = "pythonfmu"
) -> Path:
    """Write the SSP package of scenario ``sc`` to ``out`` (``.ssp``), with the FMUs
    of ``runtime`` (`fmu_src.build.RUNTIMES`)."""
    out = Path(out)
    if out.suffix != ".ssp":
        raise ValueError(f"output file must end in .ssp, got {out}")
    if sc.rails != 1:
        raise ValueError("the SSP export covers the one-rail system (rails = 1)")
    cache = DEFAULT_CACHE if cache is None else Path(cache)
    fmus = {
        "track": track_fmu_for(sc, cache, runtime),
        "vehicle": vehicle_fmu_for(sc, cache, runtime),
    }
    sources = {"track": "resources/CurvedTrack.fmu", "vehicle": "resources/TwoAxleVehicle.fmu"}
    out.parent.mkdir(parents=True, exist_ok=True)
    # Staged and renamed: an interrupted or failed export leaves no half-written package.
    staged = out.with_name(f".{out.name}.{os.getpid()}.part")
    try:
        with zipfile.ZipFile(staged, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.writestr("SystemStructure.ssd", _ssd(sc, sources))
            for name, path in fmus.items():
                zf.write(path, sources[name])
        os.replace(staged, out)
    except OSError as exc:
        raise OSError(exc.errno, f"cannot write {out}: {exc.strerror}", str(out)) from None
    finally:
        staged.unlink(missing_ok=True)
    return out


def read_ssd(ssp: str | Path) -> tuple[dict, list, dict]:
    """Components ``{name: source}``, connections and start values of an SSP package.
    A component whose FMU is missing from the package raises ValueError naming the path."""
    ssp = Path(ssp)
    if not ssp.exists():
        raise ValueError(f"SSP package {ssp} does not exist")
    with zipfile.ZipFile(ssp) as zf:
        names = set(zf.namelist())
        root = ET.fromstring(zf.read("SystemStructure.ssd"))
    comps, starts = {}, {}
    for comp in root.iter("{" + NS["ssd"] + "}Component"):
        src = comp.get("source")
        if src not in names:
            raise ValueError(
                f"SSP {ssp}: component {comp.get('name')!r} references the missing FMU {src!r}"
            )
        comps[comp.get("name")] = src
        starts[comp.get("name")] = {
            p.get("name"): float(p.find("ssv:Real", NS).get("value"))
            for p in comp.iter("{" + NS["ssv"] + "}Parameter")
        }
    conns = [
        (c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
        for c in root.iter("{" + NS["ssd"] + "}Connection")
    ]
    return comps, conns, starts


def ssd_step(ssp: str | Path) -> float:
    """The fixed communication step (s) the package's SSD states (libcosim's annotation of
    the default experiment); ValueError if it states none."""
    with zipfile.ZipFile(ssp) as zf:
        root = ET.fromstring(zf.read("SystemStructure.ssd"))
    algo = root.find("ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation/osp:Algorithm", NS)
    fixed = None if algo is None else algo.find("osp:FixedStepAlgorithm", NS)
    if fixed is None or fixed.get("baseStepSize") is None:
        raise ValueError(f"SSP {ssp}: the SSD states no step size (osp:FixedStepAlgorithm)")
    return float(fixed.get("baseStepSize"))


def run_ssp(
    ssp: str | Path, *, stop_time: float, step: float, record: list[tuple[str, str]]
) -> dict:
    """Explicit fixed-step co-simulation of an SSP package (see the module docstring).

    ``record``: (component, variable) pairs to return, sampled after every step; the result
    has ``time_s`` (the time after each step) and one array per recorded pair.
    """
    comps, conns, starts = read_ssd(ssp)
    with tempfile.TemporaryDirectory() as tmp:
        with zipfile.ZipFile(ssp) as zf:
            zf.extractall(tmp)
        fmus: dict[str, FmuInstance] = {}
        try:
            for name, src in comps.items():
                fmus[name] = FmuInstance(Path(tmp) / src, name)
                s = fmus[name].slave
                s.setupExperiment(startTime=0.0)
                s.enterInitializationMode()
                if starts[name]:
                    s.setReal([fmus[name].vr[k] for k in starts[name]], list(starts[name].values()))
                s.exitInitializationMode()
            slaves = {name: f.slave for name, f in fmus.items()}
            vr = {name: f.vr for name, f in fmus.items()}
            n = int(round(stop_time / step))
            out = {"time_s": (np.arange(n) + 1) * step}
            for key in record:
                out[key] = np.zeros(n)
            for k in range(n):
                values = {(a, ac): slaves[a].getReal([vr[a][ac]])[0] for a, ac, _, _ in conns}
                for a, ac, b, bc in conns:
                    slaves[b].setReal([vr[b][bc]], [values[(a, ac)]])
                for s in slaves.values():
                    s.doStep(k * step, step)
                for key in record:
                    c, v = key
                    out[key][k] = slaves[c].getReal([vr[c][v]])[0]
        finally:
            for f in fmus.values():
                f.close()
    return out


def run_libcosim(
    ssp: str | Path, *, stop_time: float, record: list[tuple[str, str]], step: float | None = None
) -> dict:
    """The same package run by libcosim (C++ master on FMI Library, through libcosimpy),
    sampled after every step like `run_ssp`. ``step`` (s): None uses the step the SSD
    states (`export_ssp` writes it)."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    read_ssd(ssp)  # same up-front checks (missing FMUs named)
    log_output_level(CosimLogLevel.ERROR)
    if step is None:
        step = ssd_step(ssp)
        ex = CosimExecution.from_ssp_file(str(ssp))
    else:
        ex = CosimExecution.from_ssp_file(str(ssp), step_size=int(round(step * 1e9)))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)

    def name(x):
        return x.decode() if isinstance(x, bytes) else x

    index = {name(i.name): i.index for i in ex.slave_infos()}
    refs = {c: {name(v.name): v.reference for v in ex.slave_variables(index[c])} for c in index}

    def advance(k: int) -> None:
        if not ex.step():
            raise RuntimeError(f"libcosim step {k} failed")

    def read(c: str, v: str) -> float:
        return obs.last_real_values(index[c], [refs[c][v]])[0]

    return _sampled(stop_time, step_size=step, record=record, advance=advance, read=read)


def run_ecos(
    ssp: str | Path, *, stop_time: float, record: list[tuple[str, str]], step: float | None = None
) -> dict:
    """The same package run by Ecos (NTNU's C++ co-simulation engine, through ecospy),
    sampled after every step like `run_ssp`. ``step`` (s): None uses the step the SSD
    states. Ecos applies an SSD parameter set only when it is named at initialisation and
    ours are one per component, so the start values are set on the instances before
    initialisation instead (the same values, in the same initialisation mode)."""
    from ecospy import EcosSimulation

    _, _, starts = read_ssd(ssp)  # same up-front checks (missing FMUs named)
    h = ssd_step(ssp) if step is None else step
    with EcosSimulation(ssp_path=str(ssp), step_size=h) as sim:
        for comp, values in starts.items():
            for var, value in values.items():
                sim.set_real(f"{comp}::{var}", value)
        if not sim.init():
            raise RuntimeError("Ecos could not initialise the system")
        return _sampled(
            stop_time,
            step_size=h,
            record=record,
            advance=lambda k: sim.step(),
            read=lambda c, v: sim.get_real(f"{c}::{v}"),
        )


def _sampled(stop_time: float, *, step_size: float, record, advance, read) -> dict:
    """Step a master ``stop_time/step_size`` times (``advance(k)``) and sample each recorded
    (component, variable) after every step (``read(c, v)``), as `run_ssp` returns it."""
    n = int(round(stop_time / step_size))
    out = {"time_s": (np.arange(n) + 1) * step_size}
    for key in record:
        out[key] = np.zeros(n)
    for k in range(n):
        advance(k)
        for c, v in record:
            out[(c, v)][k] = read(c, v)
    return out
