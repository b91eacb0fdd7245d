"""FMI 2.0 co-simulation call checks for our pythonfmu slaves, without raising.

Standard library only: part of the `fmu_src.protocol` folder shipped inside both pythonfmu
FMUs, used by `slave.TableSlave`.

Why no exceptions: pythonfmu 0.7 turns an exception raised in a slave method into
fmi2Fatal, and after a few of them the host process crashes. So a refused call is signalled
the only other way pythonfmu offers: the slave logs the reason at error level, changes
nothing, and `Guard` remembers the refusal; the next doStep then returns fmi2Discard (with
the reason logged again) until a call that sets inputs is accepted. A master that ignores
the log still cannot step past a refused input.

The checks match the native runtimes' (``native/fmi2_plumbing.c`` and each model's
variables file), which return fmi2Error for the same cases.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

#: Smallest communication step (s); below it ``force / h`` style terms lose all precision.
MIN_STEP = 1e-300
#: Largest communication step (s): a larger one is a mistake (1e150 s would overflow the
#: steppers' coefficients) and is refused rather than poisoning the instance. The native
#: runtime's limits are the same (``native/fmi2_model.h``).
MAX_STEP = 1e3
PHASES = ("instantiated", "initialization", "step", "terminated")
#: Refusal messages one instance logs at most (each one stays in pythonfmu's memory).
MAX_REFUSAL_MESSAGES = 1000

#: The FMI 2.0 co-simulation state machine (sections 2.1 and 4.2.4): the phases in which
#: each function that reaches the slave is allowed. As the native runtime's table
#: (``ALLOW`` in ``native/fmi2_plumbing.c``), written here for the pythonfmu runtime.
_READ = frozenset({"initialization", "step", "terminated"})
_WRITE = frozenset({"instantiated", "initialization", "step"})
ALLOWED = {
    "fmi2SetupExperiment": frozenset({"instantiated"}),
    "fmi2EnterInitializationMode": frozenset({"instantiated"}),
    "fmi2ExitInitializationMode": frozenset({"initialization"}),
    "fmi2Terminate": frozenset({"step"}),
    "fmi2DoStep": frozenset({"step"}),
    **{f"fmi2Get{t}": _READ for t in ("Real", "Integer", "Boolean", "String")},
    **{f"fmi2Set{t}": _WRITE for t in ("Real", "Integer", "Boolean", "String")},
}


class Guard:
    """Call sequence, time and input checks of one slave instance.

    ``model`` prefixes every message; ``log_error(message)`` writes a message at fmi2Error
    level to the master's logger.
    """

    def __init__(self, model: str, log_error: Callable[[str], None]):
        self.model = model
        self._log = log_error
        self.phase = "instantiated"
        self.time = 0.0  # s, the communication point the next doStep must start at
        self.pending: str | None = None
        self._logged = 0  # refusal messages logged so far
        self._inputs_only: dict[tuple, list[int]] = {}  # setReal calls seen that set inputs only

    # ------------------------------------------------------------------ refusals
    def refuse(self, message: str) -> None:
        """Log ``message`` and make the next doStep fail until inputs are accepted. The
        same refusal repeated without an accepted call in between is logged once: pythonfmu
        keeps every message it is given for the life of the process (measured: 240 bytes
        per message), so a host retrying a bad call in a loop would grow without bound; and
        after `MAX_REFUSAL_MESSAGES` messages the instance refuses without logging."""
        if message != self.pending:
            self.say(message)
        self.pending = message

    def say(self, message: str) -> None:
        """Log ``message`` (prefixed with the model's name) at error level, unless this
        instance has logged `MAX_REFUSAL_MESSAGES` already."""
        if self._logged >= MAX_REFUSAL_MESSAGES:
            return
        self._logged += 1
        note = (
            ""
            if self._logged < MAX_REFUSAL_MESSAGES
            else f" (message {MAX_REFUSAL_MESSAGES}: later refusals are not logged)"
        )
        self._log(f"{self.model}: {message}{note}")

    def accept(self) -> None:
        """A call setting inputs was accepted: a refused earlier call no longer blocks."""
        self.pending = None

    def allow(self, call: str) -> bool:
        """Whether FMI 2.0 allows ``call`` in the current phase (`ALLOWED`); refuses it,
        naming the call and the phase, if not. A refused call changes nothing."""
        if self.phase in ALLOWED[call]:
            return True
        allowed = ", ".join(p for p in PHASES if p in ALLOWED[call])
        self.refuse(
            f"{call} is not allowed in the {self.phase} state (FMI 2.0 state machine; "
            f"allowed in: {allowed})"
        )
        return False

    # -------------------------------------------------------------- call sequence
    def setup_experiment(self, start_time: float) -> bool:
        if not self.allow("fmi2SetupExperiment"):
            return False
        if not _finite(start_time):
            self.refuse(f"start time {start_time!r} s is not a finite number")
            return False
        self.time = float(start_time)
        return True

    def enter_initialization(self) -> bool:
        if not self.allow("fmi2EnterInitializationMode"):
            return False
        self.phase = "initialization"
        return True

    def exit_initialization(self) -> bool:
        if not self.allow("fmi2ExitInitializationMode"):
            return False
        self.phase = "step"
        return True

    def terminate(self) -> bool:
        if not self.allow("fmi2Terminate"):
            return False
        self.phase = "terminated"
        return True

    @property
    def initializing(self) -> bool:
        """Before fmi2ExitInitializationMode: parameters may still be set."""
        return self.phase in ("instantiated", "initialization")

    def begin_step(self, current_time: float, step_size: float) -> bool:
        """Whether doStep(current_time, step_size) may run; logs the reason if not."""
        if self.phase != "step":
            why = (
                "before fmi2ExitInitializationMode" if self.initializing else "after fmi2Terminate"
            )
            self.say(f"doStep refused: it is not allowed {why}")
            return False
        if not (_finite(step_size) and MIN_STEP <= step_size <= MAX_STEP):
            self.say(
                f"step size {step_size!r} s rejected; it must be in [{MIN_STEP:g}, {MAX_STEP:g}] s"
            )
            return False
        if not _finite(current_time) or abs(current_time - self.time) > 1e-9 * (
            abs(self.time) + step_size
        ):
            self.say(
                f"currentCommunicationPoint {current_time!r} s does not follow the previous "
                f"step (expected {self.time!r} s)"
            )
            return False
        if self.pending is not None:
            self.say(
                f"doStep refused: an earlier call was refused ({self.pending}); set valid "
                "inputs first"
            )
            return False
        return True

    def stepped(self, current_time: float, step_size: float) -> None:
        self.time = float(current_time) + float(step_size)

    # -------------------------------------------------------------------- values
    def real_updates(
        self,
        vrs: Sequence[int],
        values: Sequence[float],
        *,
        names: Sequence[str],
        index: dict[int, int],
        n_inputs: int,
        first_parameter: int,
        current: Sequence[float],
        input_unit: str,
    ) -> list[tuple[int, float]] | None:
        """Check a setReal call against the value table of the slave.

        ``index`` maps a valueReference to its position in the table ``names``/``current``;
        positions below ``n_inputs`` are inputs, from ``first_parameter`` on fixed
        parameters (which may be "set" to their own value, as masters do with start
        values), the others outputs. Returns ``[(position, value), ...]`` to apply, or None
        after refusing the whole call (nothing is to be applied then).
        """
        if not self.allow("fmi2SetReal"):
            return None
        if len(vrs) != len(values):
            self.refuse(f"setReal got {len(vrs)} valueReferences and {len(values)} values")
            return None
        # Fast path for the call a master makes at every step: inputs only, finite values.
        key = tuple(vrs)
        positions = self._inputs_only.get(key)
        if positions is None and all(index.get(vr, n_inputs) < n_inputs for vr in vrs):
            if len(self._inputs_only) >= 64:  # bounded: a master uses a few call shapes
                self._inputs_only.clear()
            positions = self._inputs_only[key] = [index[vr] for vr in vrs]
        if positions is not None and all(map(_finite, values)):
            return list(zip(positions, map(float, values), strict=True))
        updates = []
        for vr, value in zip(vrs, values, strict=True):
            k = index.get(vr)
            if k is None:
                self.refuse(f"valueReference {vr} is not a Real variable")
                return None
            name = names[k]
            if k >= first_parameter:
                if value == current[k]:
                    continue
                self.refuse(
                    f"{name} cannot be set: it describes the build (rebuild the FMU to change it)"
                )
                return None
            if k >= n_inputs:
                self.refuse(f"{name} cannot be set: it is an output")
                return None
            if not _finite(value):
                self.refuse(
                    f"input {name} = {value!r} is not finite; inputs must be finite numbers "
                    f"in {input_unit}; the previous value is kept"
                )
                return None
            updates.append((k, float(value)))
        return updates

    def known(self, vrs: Sequence[int], index: dict[int, int], kind: str) -> bool:
        """Whether every valueReference of a get call is in ``index``; refuses if not."""
        bad = [vr for vr in vrs if vr not in index]
        if bad:
            self.refuse(f"valueReferences {bad} are not {kind} variables")
            return False
        return True

    # --------------------------------------------------------------------- state
    def get_state(self) -> dict:
        return {"phase": self.phase, "time": self.time}

    def set_state(self, state: dict) -> None:
        """Restore `get_state`'s result; ValueError (nothing changed) if it is not one."""
        phase, time = state["phase"], float(state["time"])
        if phase not in PHASES or not math.isfinite(time):
            raise ValueError(f"phase {phase!r} or time {time!r} is invalid")
        self.phase, self.time = phase, time


def _finite(x) -> bool:
    try:
        return math.isfinite(x)
    except TypeError:
        return False
