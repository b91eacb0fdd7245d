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
    """Copy the FMU ``src`` to ``dst`` with its modelDescription.xml completed."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "modelDescription.xml":
                data = complete(data, step_size=step_size, stop_time=stop_time)
            zout.writestr(item, data)
