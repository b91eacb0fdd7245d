"""fmi2Instantiate called raw for the tests: arguments a well-behaved wrapper such as fmpy
would never pass (a NULL GUID or instance name, no callbacks)."""

from __future__ import annotations

import ctypes
from pathlib import Path

from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave

from fmu_src.fmi import process_callbacks


def instantiate(fmu: Path, unzip: str, *, guid: str | None, name: str | None,
                logger: bool = True, logging_on: bool = False) -> int | None:  # fmt: skip
    """fmi2Instantiate (co-simulation) of ``fmu`` extracted in ``unzip`` with ``guid`` and
    instance ``name`` (None: a NULL pointer), the process's callbacks
    (`fmu_src.fmi.process_callbacks`; messages under ``name``) or, without ``logger``, none
    at all. Returns the component pointer (None: NULL); an instance made is freed again."""
    md = read_model_description(str(fmu))
    slave = FMU2Slave(
        guid=md.guid,
        unzipDirectory=unzip,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="raw",
    )
    fn = slave.dll.fmi2Instantiate
    fn.restype = ctypes.c_void_p
    fn.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p,
                   ctypes.c_void_p, ctypes.c_int, ctypes.c_int]  # fmt: skip
    cb = process_callbacks(echo=False)
    uri = (Path(unzip) / "resources").as_uri().encode()
    got = fn(
        None if name is None else name.encode(),
        1,
        None if guid is None else guid.encode(),
        uri,
        ctypes.addressof(cb) if logger else None,
        0,
        int(logging_on),
    )
    if got is not None:
        slave.dll.fmi2FreeInstance.argtypes = [ctypes.c_void_p]
        slave.dll.fmi2FreeInstance(got)
    return got
