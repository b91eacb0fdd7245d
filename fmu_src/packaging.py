"""Packing a pythonfmu slave with its runtime folders and data files into an FMU.

Both pythonfmu FMUs of the project (CurvedTrack here, TwoAxleVehicle in `vehicle_demo.fmu`)
are a slave script plus numpy-only runtime folders and data files in the FMU's
``resources``. Each runtime folder is a package of the source tree, copied whole (every
module in it, nothing else) as a subpackage of one package named per FMU (e.g.
``curvetrack_track_runtime.protocol`` from `fmu_src.protocol`), so that two different FMUs
loaded into one Python process cannot pick up each other's modules. Inside a folder the
modules import each other relatively, so they run unchanged in the FMU.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import zipfile
from pathlib import Path

from .description import complete


def build_pythonfmu(
    slave: Path,
    out: str | Path,
    *,
    package: str,
    folders: dict[str, Path],
    data: dict[str, str],
    step_size: float,
    stop_time: float = 1.0,
    **options: bool,
) -> Path:
    """Build ``out`` (``.fmu``) from the slave script ``slave``.

    ``folders``: subpackage name inside ``package`` → source package folder (see
    `runtime_modules`);
    ``data``: file name in ``resources`` → UTF-8 text; ``step_size``, ``stop_time`` (s): the
    ``<DefaultExperiment>``; ``options``: pythonfmu's co-simulation capability flags.
    pythonfmu's modelDescription.xml is completed with the units the variable descriptions
    state (`fmu_src.description`). The FMU is written to a temporary file beside ``out``
    and renamed into place, so ``out`` is never left half-written.
    """
    from pythonfmu.builder import FmuBuilder

    out = Path(out)
    if out.suffix != ".fmu":
        raise ValueError(f"output file must end in .fmu, got {out}")
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="curvetrack_build_") as tmp:
        tmp = Path(tmp)
        script = tmp / slave.name
        shutil.copy2(slave, script)
        pkg = tmp / package
        pkg.mkdir()
        (pkg / "__init__.py").write_text(
            '"""Runtime modules of the FMU (copied from the curvetrack sources)."""\n',
            encoding="utf-8",
        )
        for sub, folder in folders.items():
            (pkg / sub).mkdir()
            for source in runtime_modules(folder):
                shutil.copy2(source, pkg / sub / source.name)
        files = [pkg]
        for name, text in data.items():
            (tmp / name).write_text(text, encoding="utf-8")
            files.append(tmp / name)
        part = tmp / out.name
        FmuBuilder.build_FMU(script, dest=part, project_files=files, **options)
        staged = out.with_name(f".{out.name}.{os.getpid()}.part")
        try:
            _complete_description(part, staged, step_size=step_size, stop_time=stop_time)
            os.replace(staged, out)
        finally:
            staged.unlink(missing_ok=True)
    return out


def runtime_modules(folder: Path) -> list[Path]:
    """The modules of the runtime folder ``folder`` (a package: ``__init__.py`` and its
    other ``.py`` files, no subfolders), all of which ship."""
    folder = Path(folder)
    if not (folder / "__init__.py").is_file():
        raise ValueError(f"runtime folder {folder} is not a package (no __init__.py)")
    return sorted(folder.glob("*.py"))


def _complete_description(src: Path, dst: Path, *, step_size: float, stop_time: float) -> None:
    """Copy the FMU ``src`` to ``dst`` with its modelDescription.xml completed, pythonfmu's
    binaries taken from the installed distribution (`pythonfmu_binaries`) and the GUID
    check in front of each pythonfmu binary this machine can compile it for
    (`guid_guards`)."""
    import xml.etree.ElementTree as ET

    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        description = complete(zin.read("modelDescription.xml"), step_size=step_size,
                               stop_time=stop_time)  # fmt: skip
        root = ET.fromstring(description)
        ident = root.find("CoSimulation").get("modelIdentifier")
        for item in zin.infolist():
            if item.filename.startswith("binaries/"):
                continue  # taken from the installed pythonfmu below
            data = description if item.filename == "modelDescription.xml" else zin.read(item)
            zout.writestr(item, data)
        binaries = pythonfmu_binaries(ident)
        guarded = guid_guards(root.get("guid"), ident, list(binaries))
        for name, data in binaries.items():
            if name in guarded:
                # pythonfmu's binary moves beside the check that takes its name.
                moved, data_guard = guarded[name]
                zout.writestr(moved, data)
                data = data_guard
            zout.writestr(name, data)


def pythonfmu_binaries(ident: str) -> dict[str, bytes]:
    """pythonfmu's prebuilt binaries named for the model ``ident``, as pythonfmu's builder
    places them (``binaries/<platform>/<ident>.<so|dll|dylib>``), read from the installed
    pythonfmu distribution.

    Not from the module that builds: every pythonfmu FMU carries a copy of pythonfmu's
    Python modules, without the binaries, in its resources folder, and pythonfmu puts that
    folder first on ``sys.path`` when it loads the FMU. A process that has loaded one, and
    any worker process it starts, may then import that copy and build FMUs with no binary
    at all. RuntimeError if the distribution has no binary for this machine's platform."""
    from importlib.metadata import distribution

    from .native_build import platform_dir

    folder = Path(distribution("pythonfmu").locate_file("pythonfmu/resources/binaries"))
    found = sorted(f for f in folder.rglob("*") if f.suffix in (".so", ".dll", ".dylib"))
    out = {f"binaries/{f.parent.name}/{ident}{f.suffix}": f.read_bytes() for f in found}
    plat, ext = platform_dir()
    if f"binaries/{plat}/{ident}{ext}" not in out:
        raise RuntimeError(f"the installed pythonfmu ({folder}) has no binary for {plat}")
    return out


def guid_guards(guid: str, ident: str, binaries: list[str]) -> dict[str, tuple[str, bytes]]:
    """The GUID checks of the pythonfmu FMU of GUID ``guid`` and model identifier
    ``ident``, for those of pythonfmu's ``binaries`` (``binaries/<platform>/<id>.<ext>``)
    whose platform has a compiler here (`native_build.GUARD_PLATFORMS`): ``{binary:
    (moved, library)}``. pythonfmu's binary is stored as ``moved``
    (``<id>_pythonfmu.<ext>``) and ``library`` (``native/pythonfmu_guid.c`` compiled for
    this GUID) takes its place, so that fmi2Instantiate refuses another build's GUID as
    FMI 2.0 asks (pythonfmu 0.7 ignores it). A platform without its compiler is named on
    stderr: its binary stays pythonfmu's own and does not check the GUID."""
    import sys

    from .native_build import compile_guid_guard, guid_guard_compiler

    out = {}
    for binary in binaries:
        plat, name = Path(binary).parent.name, Path(binary)
        try:
            guid_guard_compiler(plat)
        except (RuntimeError, ValueError) as exc:
            print(f"curvetrack: {ident}: {plat} binary without its GUID check ({exc})",
                  file=sys.stderr)  # fmt: skip
            continue
        moved = f"binaries/{plat}/{ident}_pythonfmu{name.suffix}"
        with tempfile.TemporaryDirectory(prefix="curvetrack_guid_") as tmp:
            lib = Path(tmp) / name.name
            compile_guid_guard(lib, guid=guid, target_file=Path(moved).name, platform=plat)
            out[binary] = (moved, lib.read_bytes())
    return out
