"""The native CurvedTrack FMU: C99 sources plus a binary, co-simulation and model exchange.

`build_native_fmu` writes an FMI 2.0 FMU holding

* ``sources/`` — the C runtime (``native/``: ``curvetrack_model.c`` the equations,
  ``curvetrack_hold.c`` the first-order hold's coefficients, ``curvetrack_fmi.c`` the
  model's variables, ``fmi2_plumbing.c`` the FMI plumbing shared with the vehicle demo's
  native FMU, ``sealed_file.c`` the checksummed resource reader)
  and the FMI 2.0 headers, listed in ``<SourceFiles>`` so that an importing tool can
  compile it for its own platform;
* ``binaries/<platform>/CurvedTrack.<so|dll|dylib>`` — compiled on the build machine with
  the system C compiler (``$CC``, else ``cc``), ``-std=c99 -O2``; a C compiler is required;
* ``resources/curvetrack_model.txt`` — the model file (`track_runtime.model_file`), the same file
  the pythonfmu runtime reads; its CRC-32 is part of the GUID and checked at
  instantiation.

The system compiler is called directly rather than through CMake: the runtime is a few
files with no dependencies, so one compiler call is the whole build and needs nothing
beyond a C compiler on PATH. `NativeRuntime`, `compile_runtime` and `write_native_fmu`
serve any model written against ``native/fmi2_model.h``.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path

from .description import TRACK_STEP, add_units, set_default_experiment
from .track_runtime.model_file import read_model
from .track_variables import TrackBuild, track_rows
from .variables import add_model_variables, by_group

NATIVE = Path(__file__).resolve().parent / "native"
#: The FMI plumbing every native model is compiled with (``native/fmi2_model.h``).
PLUMBING_SOURCES = (NATIVE / "fmi2_plumbing.c", NATIVE / "sealed_file.c")
PLUMBING_HEADERS = (NATIVE / "fmi2_model.h", NATIVE / "sealed_file.h")
FMI_HEADERS = ["fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"]
#: ``-fvisibility=hidden``: a binary exports its ``fmi2*`` functions only (the FMI headers
#: mark them visible), so two FMUs of this project loaded into one process, even with
#: ``RTLD_GLOBAL``, never bind each other's internal functions.
CFLAGS = ["-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-shared", "-fvisibility=hidden"]


@dataclass(frozen=True)
class NativeRuntime:
    """A native model: its FMI model identifier and its own C sources and headers (the
    plumbing is added)."""

    model_identifier: str
    sources: tuple[Path, ...]
    headers: tuple[Path, ...]

    @property
    def all_sources(self) -> tuple[Path, ...]:
        return self.sources + PLUMBING_SOURCES

    @property
    def all_headers(self) -> tuple[Path, ...]:
        return self.headers + PLUMBING_HEADERS


TRACK_RUNTIME = NativeRuntime(
    "CurvedTrack",
    (NATIVE / "curvetrack_hold.c", NATIVE / "curvetrack_model.c", NATIVE / "curvetrack_fmi.c"),
    (NATIVE / "curvetrack_hold.h", NATIVE / "curvetrack_model.h", NATIVE / "curvetrack_vr.h"),
)
MODEL_IDENTIFIER = TRACK_RUNTIME.model_identifier


def fmi_headers_dir() -> Path:
    """The FMI 2.0 headers shipped with fmpy."""
    import fmpy

    return Path(fmpy.__file__).resolve().parent / "c-code"


def platform_dir() -> tuple[str, str]:
    """FMI 2.0 platform folder and shared-library suffix of this machine."""
    from fmpy import platform, sharedLibraryExtension

    return platform, sharedLibraryExtension


def c_compiler(purpose: str = "") -> str:
    """The C compiler (``$CC``, else ``cc``); RuntimeError naming ``purpose`` if it is not
    on PATH."""
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        raise RuntimeError(f"{purpose} needs a C compiler: {cc!r} is not on PATH (set CC)")
    return cc


def compile_runtime(
    out: Path, runtime: NativeRuntime = TRACK_RUNTIME, *, extra_flags: list[str] | None = None
) -> Path:
    """Compile ``runtime`` into the shared library ``out``; raises RuntimeError with the
    compiler's message when no compiler is found or compilation fails."""
    cc = c_compiler("the native runtime")
    dirs = sorted({str(p.parent) for p in runtime.all_headers})
    cmd = [cc, *CFLAGS, *(extra_flags or []), f"-I{fmi_headers_dir()}", *(f"-I{d}" for d in dirs)]
    cmd += [str(s) for s in runtime.all_sources] + ["-o", str(out), "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"compiling the native runtime failed:\n{res.stderr}")
    return out


#: The GUID check placed in front of pythonfmu's binary in the pythonfmu FMUs (`packaging`).
GUID_GUARD_SOURCE = NATIVE / "pythonfmu_guid.c"


#: The C compiler of each FMI platform the GUID check is built for, and how it is chosen:
#: linux64 the machine's own (`c_compiler`, on Linux), win64 the MinGW-w64 cross compiler
#: (``$CC_WIN64``, else ``x86_64-w64-mingw32-gcc``; Debian ``gcc-mingw-w64-x86-64``).
GUARD_PLATFORMS = ("linux64", "win64")


def guid_guard_compiler(platform: str) -> str:
    """The C compiler that builds the GUID check for the FMI platform folder ``platform``
    (`GUARD_PLATFORMS`); RuntimeError naming it if it is not on PATH (or, for linux64, if
    this machine is not Linux: its own compiler would build for another platform)."""
    if platform == "linux64":
        if platform_dir()[0] != "linux64":
            raise RuntimeError(f"the linux64 GUID check is built on Linux, not {platform_dir()[0]}")
        return c_compiler("the GUID check")
    if platform == "win64":
        cc = os.environ.get("CC_WIN64", "x86_64-w64-mingw32-gcc")
        if shutil.which(cc) is None:
            raise RuntimeError(f"the win64 GUID check needs {cc!r} on PATH (set CC_WIN64)")
        return cc
    raise ValueError(f"platform must be one of {GUARD_PLATFORMS}, got {platform!r}")


def compile_guid_guard(
    out: Path,
    *,
    guid: str,
    target_file: str,
    platform: str = "linux64",
    extra_flags: list[str] | None = None,
) -> Path:
    """Compile `GUID_GUARD_SOURCE` into ``out`` for the FMI platform ``platform``
    (`GUARD_PLATFORMS`) and the FMU of GUID ``guid`` whose pythonfmu binary is the file
    ``target_file`` beside it (``extra_flags`` added, as `compile_runtime`'s);
    RuntimeError as `compile_runtime`'s (no compiler, failed compilation)."""
    cc = guid_guard_compiler(platform)
    for name, value in (("guid", guid), ("target_file", target_file)):
        if not value or any(ch in value for ch in '"\\\n') or not value.isascii():
            raise ValueError(f"{name} {value!r} cannot be compiled into the GUID check")
    if platform == "win64":  # a DLL: no -fPIC (all Windows code is), exports by FMI2_Export
        flags, libs = ["-std=c99", "-O2", "-shared", "-s", "-Wall", "-Wextra", "-pedantic"], []
    else:
        flags, libs = CFLAGS, ["-ldl", "-lpthread"]
    cmd = [cc, *flags, *(extra_flags or []), f"-I{fmi_headers_dir()}"]
    cmd += [f'-DCT_EXPECTED_GUID="{guid}"']
    cmd += [f'-DCT_TARGET_FILE="{target_file}"', str(GUID_GUARD_SOURCE), "-o", str(out)]
    res = subprocess.run(cmd + libs, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"compiling the {platform} GUID check failed:\n{res.stderr}")
    return out


def source_files_element(parent: ET.Element, runtime: NativeRuntime) -> None:
    """``<SourceFiles>`` listing the runtime's C files, under ``parent``."""
    files = ET.SubElement(parent, "SourceFiles")
    for s in runtime.all_sources:
        ET.SubElement(files, "File", name=s.name)


def add_interfaces(
    root: ET.Element,
    runtime: NativeRuntime,
    *,
    directional_derivatives: bool,
    model_exchange: bool = True,
) -> None:
    """The ``<ModelExchange>`` (unless ``model_exchange`` is false) and ``<CoSimulation>``
    elements of a native runtime (the shared plumbing's capabilities: FMU states, variable
    steps, no memory callbacks), each listing the C sources."""
    extra = {"providesDirectionalDerivative": "true"} if directional_derivatives else {}
    interfaces = [("CoSimulation", {"canHandleVariableCommunicationStepSize": "true"})]
    if model_exchange:
        interfaces.insert(0, ("ModelExchange", {"completedIntegratorStepNotNeeded": "true"}))
    for kind, attrs in interfaces:
        el = ET.SubElement(
            root,
            kind,
            modelIdentifier=runtime.model_identifier,
            canGetAndSetFMUstate="true",
            canSerializeFMUstate="true",
            canNotUseMemoryManagementFunctions="true",
            **extra,
            **attrs,
        )
        source_files_element(el, runtime)


def write_native_fmu(
    out: str | Path, runtime: NativeRuntime, xml: bytes, resources: dict[str, str]
) -> Path:
    """Compile ``runtime`` and write the FMU (description ``xml``, text ``resources`` by
    file name, the sources and the binary) to ``out`` (``.fmu``), atomically (a temporary
    file beside ``out``, then a rename)."""
    out = Path(out)
    if out.suffix != ".fmu":
        raise ValueError(f"output file must end in .fmu, got {out}")
    out.parent.mkdir(parents=True, exist_ok=True)
    plat, ext = platform_dir()
    ident = runtime.model_identifier
    with tempfile.TemporaryDirectory(prefix="curvetrack_native_") as tmp:
        lib = compile_runtime(Path(tmp) / f"{ident}{ext}", runtime)
        staged = out.with_name(f".{out.name}.{os.getpid()}.part")
        try:
            with zipfile.ZipFile(staged, "w", zipfile.ZIP_DEFLATED) as zf:
                zf.writestr("modelDescription.xml", xml)
                zf.write(lib, f"binaries/{plat}/{ident}{ext}")
                for path in runtime.all_sources + runtime.all_headers:
                    zf.write(path, f"sources/{path.name}")
                for name in FMI_HEADERS:
                    zf.write(fmi_headers_dir() / name, f"sources/{name}")
                for name, text in resources.items():
                    zf.writestr(f"resources/{name}", text)
            os.replace(staged, out)
        finally:
            staged.unlink(missing_ok=True)
    return out


def guid(crc: int) -> str:
    """The FMU's GUID: derived from the model file's CRC-32 (checked at instantiation)."""
    return f"{{curvetrack-model-{crc:08x}}}"


def model_description(text: str) -> bytes:
    """modelDescription.xml for the model file ``text``: the variables of the table
    `fmu_src.track_variables` (whose value references ``native/curvetrack_vr.h`` gives the
    C runtime)."""
    md = read_model(text)
    crc = int(text.rstrip().rsplit(" ", 1)[1], 16)
    rolling = "speed_m_per_s" in md
    root = ET.Element(
        "fmiModelDescription",
        fmiVersion="2.0",
        modelName="CurvedTrack",
        guid=guid(crc),
        description=(
            "Curved railway track receptance at wheel-rail contact points (periodic-structure "
            "model, causal passive rational fit), native C runtime. Inputs: wheel forces on "
            "the rail [N]; outputs: rail-head displacements [m] and velocities [m/s]. Vertical "
            "positive downward, lateral positive outward (away from the curve centre)."
            + (" The contacts roll along the rail at speed_m_per_s." if rolling else "")
        ),
        generationTool="curvetrack",
        variableNamingConvention="flat",
        numberOfEventIndicators="0",
    )
    # Rolling over changed supports: co-simulation only, the compliance outputs instead of
    # directional derivatives (native/curvetrack_fmi.c refuses both otherwise).
    plain = not md.get("changed_supports")
    add_interfaces(root, TRACK_RUNTIME, directional_derivatives=plain, model_exchange=plain)
    set_default_experiment(root, step_size=TRACK_STEP, stop_time=1.0)
    variables = track_rows(md, "native")
    index = add_model_variables(root, variables)
    add_units(root)
    groups = by_group(variables)
    ms = ET.SubElement(root, "ModelStructure")
    outs = ET.SubElement(ms, "Outputs")
    forces = [index[v.name] for v in groups["force"]]
    states = groups.get("state", [])
    feed = " ".join(str(i) for i in forces + [index[v.name] for v in states])
    for key in ("disp", "vel", "support_force"):
        for v in groups.get(key, []):
            ET.SubElement(outs, "Unknown", index=str(index[v.name]), dependencies=feed)
    for v in groups["compliance"] + groups.get("travelled", []):
        ET.SubElement(outs, "Unknown", index=str(index[v.name]), dependencies="")
    # Each state is driven by its force channels and (complex poles) its partner part.
    ders = ET.SubElement(ms, "Derivatives")
    force_of = {v.name.removeprefix("force_"): index[v.name] for v in groups["force"]}
    drives = {name: forces for name, _, forces in TrackBuild(md).states()}
    for der in groups.get("derivative", []):
        name = der.derivative_of
        deps = {index[name]} | {force_of[c] for c in drives[name]}
        for part, other in (("_re", "_im"), ("_im", "_re")):
            if name.endswith(part):
                deps.add(index[name[: -len(part)] + other])
        ET.SubElement(
            ders,
            "Unknown",
            index=str(index[der.name]),
            dependencies=" ".join(map(str, sorted(deps))),
        )
    init = ET.SubElement(ms, "InitialUnknowns")
    for v in variables:
        if v.causality not in ("input", "parameter"):
            ET.SubElement(init, "Unknown", index=str(index[v.name]))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def build_native_fmu(text: str, out: str | Path) -> Path:
    """Write the native CurvedTrack FMU for the model file ``text`` to ``out`` (``.fmu``),
    atomically."""
    return write_native_fmu(
        out, TRACK_RUNTIME, model_description(text), {"curvetrack_model.txt": text}
    )
