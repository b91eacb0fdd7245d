"""The FMI 2.0 state machine of the native runtime: every function in every state.

The expected table is the standard's (FMI 2.0, sections 3.2.3 and 4.2.4: which functions
may be called in which state), written out here independently of the C table in
``native/fmi2_plumbing.c``. A call outside it must return fmi2Error with a message naming
the call and the state, and change nothing (the instance is then still in the same state,
checked by a call that state allows and by the outputs after the run goes on).
"""

from __future__ import annotations

import ctypes

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model, FMU2Slave

from fmu_src.fmi import messages_of, process_callbacks

#: The states of an instance, as the standard names them (no error state: a refused call
#: leaves the instance where it was).
STATES = ("instantiated", "initialization", "step", "event", "continuous", "terminated")

#: function → the states (of STATES) in which FMI 2.0 allows it; co-simulation functions
#: only exist in step mode, model-exchange ones only in event/continuous modes.
ALLOWED = {
    "fmi2SetupExperiment": {"instantiated"},
    "fmi2EnterInitializationMode": {"instantiated"},
    "fmi2ExitInitializationMode": {"initialization"},
    "fmi2Terminate": {"step", "event", "continuous"},
    "fmi2GetReal": {"initialization", "step", "event", "continuous", "terminated"},
    "fmi2SetReal": {"instantiated", "initialization", "step", "event", "continuous"},
    "fmi2GetBoolean": {"initialization", "step", "event", "continuous", "terminated"},
    "fmi2SetBoolean": {"instantiated", "initialization", "step", "event", "continuous"},
    "fmi2DoStep": {"step"},
    "fmi2EnterEventMode": {"event", "continuous"},
    "fmi2NewDiscreteStates": {"event"},
    "fmi2EnterContinuousTimeMode": {"event"},
    "fmi2CompletedIntegratorStep": {"continuous"},
    "fmi2SetTime": {"event", "continuous"},
    "fmi2SetContinuousStates": {"continuous"},
    "fmi2GetContinuousStates": {"initialization", "event", "continuous", "terminated"},
    "fmi2GetDerivatives": {"initialization", "event", "continuous", "terminated"},
}
CS_ONLY = {"fmi2DoStep"}
ME_ONLY = {
    "fmi2EnterEventMode",
    "fmi2NewDiscreteStates",
    "fmi2EnterContinuousTimeMode",
    "fmi2CompletedIntegratorStep",
    "fmi2SetTime",
    "fmi2SetContinuousStates",
    "fmi2GetContinuousStates",
    "fmi2GetDerivatives",
}


class _Instance:
    """A fresh native instance (co-simulation ``cs`` or model exchange ``me``) with its
    messages recorded (`fmu_src.fmi.process_callbacks`); FMI functions called raw."""

    count = 0

    def __init__(self, unzip, md, kind: str):
        _Instance.count += 1
        self.name = f"sm{_Instance.count}"
        cls = FMU2Slave if kind == "cs" else FMU2Model
        ident = (md.coSimulation if kind == "cs" else md.modelExchange).modelIdentifier
        self.fmu = cls(
            guid=md.guid, unzipDirectory=unzip, modelIdentifier=ident, instanceName=self.name
        )
        self.fmu.instantiate(callbacks=process_callbacks(echo=False), loggingOn=True)
        self.dll, self.c = self.fmu.dll, self.fmu.component
        self.n_states = sum(1 for v in md.modelVariables if v.derivative is not None)
        self.vr_force = [v.valueReference for v in md.modelVariables if v.name.startswith("force_")]
        self.vr_bool = next(v.valueReference for v in md.modelVariables if v.type == "Boolean")

    @property
    def messages(self) -> list[str]:
        return messages_of(self.name)

    def raw(self, name, *args, argtypes=None):
        fn = getattr(self.dll, name)
        fn.restype = ctypes.c_int
        if argtypes is not None:
            fn.argtypes = [ctypes.c_void_p, *argtypes]
        return fn(self.c, *args)

    def enter(self, state: str) -> None:
        """Drive the fresh instance into ``state`` by allowed calls."""
        if state == "instantiated":
            return
        assert (
            self.raw(
                "fmi2SetupExperiment",
                0,
                0.0,
                0.0,
                0,
                0.0,
                argtypes=[
                    ctypes.c_int,
                    ctypes.c_double,
                    ctypes.c_double,
                    ctypes.c_int,
                    ctypes.c_double,
                ],
            )
            == 0
        )
        assert self.raw("fmi2EnterInitializationMode") == 0
        if state == "initialization":
            return
        assert self.raw("fmi2ExitInitializationMode") == 0  # step (cs) or event (me)
        if state == "continuous":
            assert self.raw("fmi2EnterContinuousTimeMode") == 0
        if state == "terminated":
            assert self.raw("fmi2Terminate") == 0

    def call(self, name: str) -> int:
        """``name`` with valid arguments; its status."""
        u = (ctypes.c_uint * len(self.vr_force))(*self.vr_force)
        d = (ctypes.c_double * len(self.vr_force))(*([6e4, 1e4] * (len(self.vr_force) // 2)))
        n = self.n_states
        x = (ctypes.c_double * max(n, 1))()
        dbl, uint_p, size, dbl_p = (
            ctypes.c_double,
            ctypes.POINTER(ctypes.c_uint),
            ctypes.c_size_t,
            ctypes.POINTER(ctypes.c_double),
        )
        if name == "fmi2SetupExperiment":
            return self.raw(
                name, 0, 0.0, 0.0, 0, 0.0, argtypes=[ctypes.c_int, dbl, dbl, ctypes.c_int, dbl]
            )
        if name in (
            "fmi2EnterInitializationMode",
            "fmi2ExitInitializationMode",
            "fmi2Terminate",
            "fmi2EnterEventMode",
            "fmi2EnterContinuousTimeMode",
        ):
            return self.raw(name, argtypes=[])
        if name in ("fmi2GetReal", "fmi2SetReal"):
            return self.raw(name, u, len(self.vr_force), d, argtypes=[uint_p, size, dbl_p])
        if name in ("fmi2GetBoolean", "fmi2SetBoolean"):
            b = (ctypes.c_uint * 1)(self.vr_bool)
            v = (ctypes.c_int * 1)(1)
            return self.raw(name, b, 1, v, argtypes=[uint_p, size, ctypes.POINTER(ctypes.c_int)])
        if name == "fmi2DoStep":
            return self.raw(name, 0.0, 2e-5, 1, argtypes=[dbl, dbl, ctypes.c_int])
        if name == "fmi2NewDiscreteStates":
            info = (ctypes.c_byte * 64)()
            return self.raw(name, info, argtypes=[ctypes.c_void_p])
        if name == "fmi2CompletedIntegratorStep":
            a, b = ctypes.c_int(0), ctypes.c_int(0)
            return self.raw(
                name,
                1,
                ctypes.byref(a),
                ctypes.byref(b),
                argtypes=[ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p],
            )
        if name == "fmi2SetTime":
            return self.raw(name, 0.0, argtypes=[dbl])
        if name in ("fmi2SetContinuousStates", "fmi2GetContinuousStates", "fmi2GetDerivatives"):
            return self.raw(name, x, n, argtypes=[dbl_p, size])
        raise KeyError(name)

    def close(self):
        fn = self.dll.fmi2FreeInstance
        fn.argtypes, fn.restype = [ctypes.c_void_p], None
        fn(self.c)


@pytest.mark.parametrize("kind", ["cs", "me"])
def test_every_function_in_every_state(native_fmu, tmp_path, kind):
    """For each state reachable in the interface and each function of the table: a call the
    standard allows is not refused for its state, and one it does not allow returns
    fmi2Error (3) with a message naming the call and the state, after which the instance
    still takes a call the state allows (nothing changed)."""
    md = read_model_description(str(native_fmu))
    unzip = extract(str(native_fmu), str(tmp_path / "u"))
    states = [s for s in STATES if not (kind == "cs" and s in ("event", "continuous"))]
    states = [s for s in states if not (kind == "me" and s == "step")]
    functions = [f for f in ALLOWED if not (kind == "cs" and f in ME_ONLY)]
    functions = [f for f in functions if not (kind == "me" and f in CS_ONLY)]
    probe = {
        "instantiated": "fmi2SetReal",
        "initialization": "fmi2GetReal",
        "step": "fmi2GetReal",
        "event": "fmi2GetReal",
        "continuous": "fmi2GetReal",
        "terminated": "fmi2GetReal",
    }
    for state in states:
        for fn in functions:
            inst = _Instance(unzip, md, kind)
            try:
                inst.enter(state)
                status = inst.call(fn)
                if state in ALLOWED[fn]:
                    assert status != 3 or "not allowed" not in " ".join(inst.messages), (fn, state)
                else:
                    assert status == 3, (fn, state, status)
                    assert any(fn in m and "not allowed in" in m for m in inst.messages), (
                        fn,
                        state,
                    )
                    assert inst.call(probe[state]) == 0, (fn, state)
            finally:
                inst.close()


@pytest.mark.parametrize("name", [None, ""])
def test_instance_name_is_required(native_fmu, tmp_path, name):
    """fmi2Instantiate with a NULL or empty instance name (FMI 2.0 requires one) returns
    NULL with a message, rather than an instance named after the model."""
    from raw_fmi import instantiate

    md = read_model_description(str(native_fmu))
    unzip = extract(str(native_fmu), str(tmp_path / "u"))
    before = len(messages_of(""))
    got = instantiate(native_fmu, unzip, guid=md.guid, name=name, logging_on=True)
    assert got is None
    assert "instanceName must be a non-empty string" in " ".join(messages_of("")[before:])


#: The co-simulation functions that reach a pythonfmu slave, in the standard's table.
PYTHONFMU_CS = {
    **{f: ALLOWED[f] for f in ALLOWED if f not in ME_ONLY},
    "fmi2GetInteger": ALLOWED["fmi2GetReal"],
    "fmi2SetInteger": ALLOWED["fmi2SetReal"],
}
CS_STATES = ("instantiated", "initialization", "step", "terminated")


def _pythonfmu_call(inst, fn: str) -> None:
    """Call ``fn`` on the pythonfmu instance with valid arguments (so that only the state
    can make it a refusal)."""
    from fmpy.fmi1 import FMICallException

    s, vr = inst.slave, inst.vr
    force, eq, order = vr["force_vertical_1"], vr["start_in_equilibrium"], vr["fit_order"]
    calls = {
        "fmi2SetupExperiment": lambda: s.setupExperiment(startTime=0.0),
        "fmi2EnterInitializationMode": s.enterInitializationMode,
        "fmi2ExitInitializationMode": s.exitInitializationMode,
        "fmi2Terminate": s.terminate,
        "fmi2GetReal": lambda: s.getReal([force]),
        "fmi2SetReal": lambda: s.setReal([force], [5e4]),
        "fmi2GetBoolean": lambda: s.getBoolean([eq]),
        "fmi2SetBoolean": lambda: s.setBoolean([eq], [True]),
        "fmi2GetInteger": lambda: s.getInteger([order]),
        "fmi2SetInteger": lambda: s.setInteger([order], s.getInteger([order])),
        "fmi2DoStep": lambda: s.doStep(0.0, 2e-5),
    }
    try:
        calls[fn]()
    except FMICallException:
        pass  # doStep answers fmi2Discard when refused


def _pythonfmu_in_state(track_fmu, state: str, name: str):
    from fmu_src.fmi import FmuInstance

    inst = FmuInstance(track_fmu, name)
    s = inst.slave
    if state != "instantiated":
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
    if state in ("step", "terminated"):
        s.exitInitializationMode()
    if state == "terminated":
        s.terminate()
    return inst


@pytest.mark.parametrize("state", CS_STATES)
def test_pythonfmu_every_function_in_every_state(track_fmu, state):
    """The pythonfmu runtime against the same FMI 2.0 table: every co-simulation function
    that reaches the slave, in every state. A call the standard does not allow there is
    refused with an error-level message naming the call and the state, and changes
    nothing: the instance is still in that state (a call allowed there goes through
    without a message). pythonfmu cannot return fmi2Error without crashing the host, so
    the refusal is the message and, as for every refusal of this runtime, a Discarded next
    doStep; doStep itself answers fmi2Discard. (fmi2SetInteger is refused in every state:
    fit_order is a calculated parameter.)"""
    probe = {
        "instantiated": "fmi2SetupExperiment",
        "initialization": "fmi2ExitInitializationMode",
        "step": "fmi2Terminate",
        "terminated": "fmi2GetReal",
    }[state]
    for fn, allowed in PYTHONFMU_CS.items():
        inst = _pythonfmu_in_state(track_fmu, state, f"py_{state}_{fn}")
        try:
            n = len(inst.messages)
            _pythonfmu_call(inst, fn)
            new = " ".join(inst.messages[n:])
            if fn == "fmi2SetInteger":
                assert "fixed by the build" in new or "not allowed" in new, new
            elif fn == "fmi2SetBoolean" and state == "step":
                # Allowed by the state machine; start_in_equilibrium itself is fixed.
                assert "can only be set before initialisation" in new, new
            elif state in allowed:
                assert new == "", (fn, state, new)
            elif fn == "fmi2DoStep":
                assert "doStep refused" in new, (state, new)
            else:
                assert f"{fn} is not allowed in the {state} state" in new, (fn, state, new)
            if state not in allowed and fn != probe:
                n = len(inst.messages)
                _pythonfmu_call(inst, probe)
                assert " ".join(inst.messages[n:]) == "", (fn, state)
        finally:
            inst.close()


def test_pythonfmu_terminate_and_set_after_terminate_refused(track_fmu):
    """The pythonfmu runtime refuses (logs, changes nothing) fmi2Terminate before
    initialisation and a second fmi2Terminate, and fmi2SetReal after fmi2Terminate: pythonfmu
    cannot return fmi2Error without crashing the host, so the refusal is the logged
    message (and, before termination, a failing next doStep)."""
    from fmu_src.fmi import FmuInstance

    with FmuInstance(track_fmu, "pyterm") as inst:
        s = inst.slave
        s.terminate()
        assert "fmi2Terminate is not allowed in the instantiated state" in inst.last_message()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        n = len(inst.messages)
        s.terminate()
        assert len(inst.messages) == n  # the first terminate after initialisation is fine
        s.setReal([inst.vr["force_vertical_1"]], [1.0])
        assert "fmi2SetReal is not allowed in the terminated state" in inst.last_message()
        s.terminate()
        assert "fmi2Terminate is not allowed in the terminated state" in inst.last_message()
