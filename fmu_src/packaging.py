"""Packing a pythonfmu slave with its runtime package and data files into an FMU.

Both FMUs of the project (CurvedTrack here, TwoAxleVehicle in `vehicle_demo.fmu`) are a
pythonfmu slave script plus numpy-only modules and data files in the FMU's ``resources``.
The modules go into a package of their own (e.g. ``curvetrack_track_runtime``), named per
FMU so that two different FMUs loaded into one Python process cannot pick up each other's
modules; inside it the modules keep their source names and relative imports.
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
    modules: dict[str, Path],
    data: dict[str, str],
    step_size: float,
    stop_time: float = 1.0,
    **options: bool,
) -> Path:
    """Build ``out`` (``.fmu``) from the slave script ``slave``.

    ``modules``: name inside ``package`` (e.g. ``"stepper.py"``) → source file;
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
        for name, source in modules.items():
            shutil.copy2(source, pkg / name)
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


def _complete_description(src: Path, dst: Path, *, step_size: float, stop_time: float) -> None:
    """Copy the FMU ``src`` to ``dst`` with its modelDescription.xml completed."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "modelDescription.xml":
                data = complete(data, step_size=step_size, stop_time=stop_time)
            zout.writestr(item, data)
