"""Opening FMUs for co-simulation through fmpy: one helper for every caller.

`FmuInstance` extracts an FMU into a private temporary folder, instantiates it as an
FMI 2.0 co-simulation slave (fmpy's `FMU2Slave`) with the process-wide callbacks of
`process_callbacks`, keeps the messages it logs, and on `close` frees the instance and
deletes the folder. `close` may be called any number of times.
"""

from __future__ import annotations

import shutil
import tempfile
import zipfile
from pathlib import Path

#: Messages logged by FMU instances, by instance name (the last 100 of each).
_MESSAGES: dict[str, list[str]] = {}
_CALLBACKS: list = []  # the one callback structure of this process, created on first use


def process_callbacks(echo: bool = True):
    """The FMI callbacks shared by every instance of this process.

    pythonfmu FMUs share one library in a process and keep the logger of the *first*
    instance, so the logger must outlive every instance: a per-instance callback, freed
    with its instance, would leave later instances logging through a dangling pointer. The
    logger records each message under its instance name and, with ``echo``, prints it as
    fmpy's default logger does (``echo`` only counts on the first call).
    """
    if not _CALLBACKS:
        from ctypes import byref

        from fmpy import calloc, free
        from fmpy.fmi2 import (
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )

        def logger(env, instance, status, category, message):
            name = instance.decode(errors="replace") if instance else ""
            text = message.decode(errors="replace")
            log = _MESSAGES.setdefault(name, [])
            log.append(text)
            del log[:-100]
            if echo:
                print(f"[{name}] {text}")

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy

            addLoggerProxy(byref(cb))  # formats the logger's variadic message
        except ImportError:  # pragma: no cover - older fmpy
            pass
        _CALLBACKS.append(cb)
    return _CALLBACKS[0]


def messages_of(name: str) -> list[str]:
    """Messages logged under the instance name ``name`` through `process_callbacks` (the
    last 100)."""
    return _MESSAGES.get(name, [])


def check_fmu_file(fmu: str | Path) -> Path:
    """``fmu`` if it is an FMU file that can be opened: an existing, complete zip archive
    (every member's CRC checked) holding ``modelDescription.xml``; ValueError naming the
    file and what is wrong otherwise (a truncated download or an interrupted copy used to
    give zipfile's BadZipFile traceback)."""
    fmu = Path(fmu)
    if not fmu.is_file():
        raise ValueError(f"FMU {fmu} does not exist" + (" (a folder)" if fmu.is_dir() else ""))
    try:
        with zipfile.ZipFile(fmu) as zf:
            bad = zf.testzip()
            names = set(zf.namelist())
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        raise ValueError(f"FMU {fmu} is not a complete zip archive ({exc})") from None
    if bad is not None:
        raise ValueError(f"FMU {fmu} is corrupt: member {bad} fails its CRC check")
    if "modelDescription.xml" not in names:
        raise ValueError(f"FMU {fmu} holds no modelDescription.xml")
    return fmu


class FmuInstance:
    """An FMI 2.0 instance of the FMU at ``fmu``: co-simulation (``interface="cs"``) or
    model exchange (``"me"``).

    Attributes: ``md`` (fmpy's model description), ``vr`` (variable name → value
    reference), ``slave`` (the `FMU2Slave`, or for model exchange the `FMU2Model`,
    instantiated), ``unzip_dir``.
    ``unzip_dir`` may name a folder the FMU is already extracted to (it is then neither
    written nor deleted); otherwise a private one is made and removed by `close`.
    """

    def __init__(
        self,
        fmu: str | Path,
        name: str,
        *,
        unzip_dir: str | Path | None = None,
        logging: bool = True,
        interface: str = "cs",
    ) -> None:
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Model, FMU2Slave

        if interface not in ("cs", "me"):
            raise ValueError(f"interface must be 'cs' or 'me', got {interface!r}")
        fmu = check_fmu_file(fmu)
        self.name = name
        self.md = read_model_description(str(fmu))
        kind = self.md.coSimulation if interface == "cs" else self.md.modelExchange
        if kind is None:
            what = "co-simulation" if interface == "cs" else "model exchange"
            raise ValueError(f"FMU {fmu} does not support {what}")
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self._owned = unzip_dir is None
        if self._owned:
            unzip_dir = extract(str(fmu), tempfile.mkdtemp(prefix="curvetrack_fmu_"))
        self.unzip_dir = Path(unzip_dir)
        _MESSAGES[name] = []
        self.slave = None
        try:
            slave = (FMU2Slave if interface == "cs" else FMU2Model)(
                guid=self.md.guid,
                unzipDirectory=str(self.unzip_dir),
                modelIdentifier=kind.modelIdentifier,
                instanceName=name,
            )
            slave.instantiate(callbacks=process_callbacks(), loggingOn=logging)
        except BaseException:
            self._remove_folder()
            raise
        self.slave = slave

    @property
    def messages(self) -> list[str]:
        """Messages this instance logged (the last 100)."""
        return messages_of(self.name)

    def last_message(self) -> str:
        return self.messages[-1] if self.messages else "(no message logged)"

    def _remove_folder(self) -> None:
        if self._owned:
            shutil.rmtree(self.unzip_dir, ignore_errors=True)
            self._owned = False

    def close(self) -> None:
        """Terminate and free the instance and delete its folder; idempotent."""
        slave, self.slave = self.slave, None
        try:
            if slave is not None:
                try:
                    slave.terminate()
                except Exception:  # noqa: BLE001 - an instance in error may refuse terminate
                    pass
                slave.freeInstance()
        finally:
            self._remove_folder()

    def __enter__(self) -> FmuInstance:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class RealPort:
    """A fixed list of Real variables of an instance, read and written with the least
    overhead a Python master can have: preallocated C arrays and direct calls of the FMI
    functions (fmpy's `getReal`/`setReal` build new arrays and go through its call logger
    each time, which is most of the cost of a communication-loop call on a native FMU).

    ``values`` is a numpy view of the C array: `get` fills it, `set` copies into it. A
    status above fmi2Warning raises fmpy's `FMICallException`, as fmpy's calls do.
    """

    def __init__(self, inst: FmuInstance, names: list[str]) -> None:
        import ctypes

        import numpy as np

        missing = [n for n in names if n not in inst.vr]
        if missing:
            raise ValueError(f"{inst.name}: no variables {missing}")
        n = len(names)
        self._n = n
        self._vr = (ctypes.c_uint * n)(*(inst.vr[name] for name in names))
        self._buf = (ctypes.c_double * n)()
        self.values = np.ctypeslib.as_array(self._buf)
        self._component = inst.slave.component
        self._get = _function(inst, "fmi2GetReal", ctypes.POINTER(ctypes.c_double))
        self._set = _function(inst, "fmi2SetReal", ctypes.POINTER(ctypes.c_double))

    def get(self):
        """The current values (a new numpy array)."""
        _check("fmi2GetReal", self._get(self._component, self._vr, self._n, self._buf))
        return self.values.copy()

    def set(self, values) -> None:
        """Set ``values`` (one per variable)."""
        self.values[:] = values
        _check("fmi2SetReal", self._set(self._component, self._vr, self._n, self._buf))


def do_step_function(inst: FmuInstance):
    """``step(t, h)``: fmi2DoStep of ``inst`` called directly (no fmpy call logger), raising
    `FMICallException` on a status above fmi2Warning."""
    import ctypes

    fn = inst.slave.dll.fmi2DoStep
    fn.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    fn.restype = ctypes.c_int
    component = inst.slave.component

    def step(t: float, h: float) -> None:
        _check("fmi2DoStep", fn(component, t, h, 1))

    return step


def _function(inst: FmuInstance, name: str, values_type):
    import ctypes

    fn = getattr(inst.slave.dll, name)
    fn.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t, values_type]
    fn.restype = ctypes.c_int
    return fn


def _check(function: str, status: int) -> None:
    if status > 1:  # above fmi2Warning
        from fmpy.fmi1 import FMICallException

        raise FMICallException(function=function, status=status)
