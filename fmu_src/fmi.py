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

    ``values`` is a numpy view of the C array: `read` fills it, `set` copies into it. A
    status above fmi2Warning raises fmpy's `FMICallException`, as fmpy's calls do.
    """

    def __init__(self, inst: FmuInstance, names: list[str]) -> None:
        import ctypes

        import numpy as np

        missing = [n for n in names if n not in inst.vr]
        if missing:
            raise ValueError(f"{inst.name}: no variables {missing}")
        n = len(names)
        self._vr = (ctypes.c_uint * n)(*(inst.vr[name] for name in names))
        self._buf = (ctypes.c_double * n)()
        self.values = np.ctypeslib.as_array(self._buf)
        self._args = (ctypes.c_void_p(inst.slave.component), self._vr, ctypes.c_size_t(n))
        self._get = _raw_function(inst, "fmi2GetReal")
        self._set = _raw_function(inst, "fmi2SetReal")

    def read(self):
        """Fill ``values`` with the current values and return it: the port's own array,
        overwritten by the next `read` (copy what must outlive it)."""
        c, vr, n = self._args
        status = self._get(c, vr, n, self._buf)
        if status > 1:  # above fmi2Warning; tested here, not in a call, as it runs per step
            _raise("fmi2GetReal", status)
        return self.values

    def get(self):
        """The current values (a new numpy array)."""
        return self.read().copy()

    def set(self, values) -> None:
        """Set ``values`` (one per variable)."""
        self.values[:] = values
        c, vr, n = self._args
        status = self._set(c, vr, n, self._buf)
        if status > 1:
            _raise("fmi2SetReal", status)


def do_step_function(inst: FmuInstance):
    """``step(t, h)``: fmi2DoStep of ``inst`` called directly (no fmpy call logger), raising
    `FMICallException` on a status above fmi2Warning."""
    import ctypes

    fn = _raw_function(inst, "fmi2DoStep")
    component, no_set_state = ctypes.c_void_p(inst.slave.component), ctypes.c_int(1)
    t_c, h_c = ctypes.c_double(), ctypes.c_double()

    def step(t: float, h: float) -> None:
        t_c.value = t
        h_c.value = h
        status = fn(component, t_c, h_c, no_set_state)
        if status > 1:
            _raise("fmi2DoStep", status)

    return step


def _raw_function(inst: FmuInstance, name: str):
    """A new ctypes handle on the FMI function ``name`` of ``inst``'s binary, returning
    fmi2Status, with no argument types: its callers pass ctypes objects only, which ctypes
    hands over without the per-argument conversion that declared argument types cost
    (0.3-0.6 µs of a 1-2 µs call, measured on a native FMU). A handle of its own, so that
    fmpy's declarations on the binary's shared attributes stay as fmpy set them."""
    import ctypes

    fn = inst.slave.dll[name]
    fn.restype = ctypes.c_int
    return fn


def _raise(function: str, status: int) -> None:
    """Raise fmpy's `FMICallException` for ``function``'s ``status`` (above fmi2Warning)."""
    from fmpy.fmi1 import FMICallException

    raise FMICallException(function=function, status=status)
