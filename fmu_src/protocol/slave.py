"""`TableSlave`: the FMI 2.0 co-simulation protocol of our pythonfmu slaves, written once.

A slave of this project is a `TableSlave` subclass that keeps only its model: it reads its
resources (`load`), computes its outputs (`outputs`), steps (`step`) and gives and takes
its state (`model_state`, `set_model_state`). This class owns the rest:

* the variables, registered from the FMU's ``variables.json`` (generated from the model's
  variable table by `fmu_src.variables`; value references are table positions);
* the call sequence, time and input checks (`guard.Guard`), and the rule that a refused
  call changes nothing, logs why and makes the next doStep fail until valid inputs are set;
* get/set of every type, including the types a model does not use (refused by name);
* FMU states: the model's state with the protocol's, restored whole or not at all.

Values: every Real variable has its slot in one array in value-reference order, inputs
first, then outputs, then parameters (the table's order). Runs with the standard library,
numpy and pythonfmu only (it is shipped inside the FMUs).
"""

from __future__ import annotations

import hashlib
import json
import math
from abc import abstractmethod
from pathlib import Path

import numpy as np
from pythonfmu import (
    Boolean,
    Fmi2Causality,
    Fmi2Initial,
    Fmi2Slave,
    Fmi2Variability,
    Integer,
    Real,
)
from pythonfmu.enums import Fmi2Status

from . import VARIABLES_FILE, VARIABLES_SCHEMA
from .guard import PHASES, Guard


def read_resource(path: Path) -> str:
    """The UTF-8 text of the resource ``path``; a byte that is not UTF-8 is a ValueError
    naming the file and its line (OSError if the file cannot be read)."""
    data = Path(path).read_bytes()
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise ValueError(
            f"resource {path}, line {line}: byte 0x{data[exc.start]:02x} is not UTF-8 text"
        ) from None


#: The pythonfmu class of each variable type, and the attribute value it starts with (a
#: calculated parameter's build value; a Boolean parameter's start). Integer variables
#: are calculated parameters (counts fixed by the build).
_TYPES = {
    "Real": (Real, lambda row: float(row["value"] or 0.0)),
    "Boolean": (Boolean, lambda row: row["start"] == "true"),
    "Integer": (Integer, lambda row: int(row["value"] or 0)),
}


class TableSlave(Fmi2Slave):
    """Base of the project's pythonfmu slaves; subclasses set ``model_name`` and
    ``input_unit`` and implement the abstract model hooks below (Python refuses to
    instantiate a slave that lacks one); `inputs_set` and `start` do nothing by default."""

    model_name = "Model"
    input_unit = ""

    # ------------------------------------------------------------- model hooks
    @abstractmethod
    def load(self, resources: Path) -> None:
        """Read the model's resources; raise OSError if one cannot be read, ValueError
        (naming the file) if one is invalid."""

    def inputs_set(self, u: np.ndarray) -> None:
        """The inputs (a copy, in table order) were changed by an accepted call."""

    @abstractmethod
    def outputs(self, u: np.ndarray, initializing: bool) -> np.ndarray:
        """Every output in table order, at the current time for inputs ``u``; during
        initialisation they show the starting state."""

    def start(self, u: np.ndarray) -> None:
        """fmi2ExitInitializationMode: the starting state from the inputs ``u``."""

    @abstractmethod
    def step(self, current_time: float, step_size: float, u: np.ndarray) -> str | None:
        """Advance by ``step_size`` (s) with the inputs ``u`` held (or interpolated) from the
        start; returns None, or the reason the step is refused (nothing changed then)."""

    @abstractmethod
    def model_state(self) -> dict:
        """The model's complete state (JSON-serialisable)."""

    @abstractmethod
    def set_model_state(self, state: dict) -> None:
        """Restore `model_state`'s result; raise on anything that is not one."""

    # ------------------------------------------------------------ construction
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        if self.resources is None:
            raise RuntimeError(f"{self.model_name}: no resources folder given")
        res = Path(self.resources)
        self._guard = Guard(self.model_name, lambda msg: self.log(msg, Fmi2Status.error))
        path = res / VARIABLES_FILE
        try:
            table = json.loads(read_resource(path))
            if table.get("schema") != VARIABLES_SCHEMA:
                raise ValueError(f"schema is not {VARIABLES_SCHEMA}")
            rows = table["variables"]
        except (OSError, ValueError, KeyError, AttributeError) as exc:
            raise RuntimeError(f"{self.model_name}: resource {path} is invalid: {exc}") from None
        try:
            self.load(res)
        except OSError as exc:
            raise RuntimeError(
                f"{self.model_name}: cannot read resource {exc.filename}: {exc.strerror}"
            ) from None
        except (ValueError, KeyError, TypeError) as exc:
            raise RuntimeError(f"{self.model_name}: invalid resource: {exc}") from None
        self._register(rows)
        # The model's identity, carried by its FMU states: a digest of the resource files.
        identity = hashlib.sha256()
        for f in sorted(p for p in res.iterdir() if p.is_file()):
            identity.update(f.name.encode() + b"\0" + f.read_bytes())
        self._identity = identity.hexdigest()

    def _register(self, rows: list[dict]) -> None:
        names, reals, booleans, integers = [], [], {}, {}
        for row in rows:
            name, kind = row["name"], row["kind"]
            causality = Fmi2Causality[row["causality"]]
            variability = Fmi2Variability[row["variability"]]
            initial = Fmi2Initial[row["initial"]] if row["initial"] else None
            if kind not in _TYPES:
                raise RuntimeError(f"{self.model_name}: variable {name} has unknown type {kind}")
            cls, initial_value = _TYPES[kind]
            setattr(self, name, initial_value(row))
            var = cls(
                name,
                causality=causality,
                description=row["description"],
                variability=variability,
                initial=initial,
            )
            self.register_variable(var)
            if var.value_reference != row["vr"]:
                raise RuntimeError(
                    f"{self.model_name}: {name} is not at valueReference {row['vr']}"
                )
            if kind == "Real":
                reals.append(row)
                names.append(name)
            elif kind == "Integer":
                if row["causality"] != "calculatedParameter":
                    raise RuntimeError(f"{self.model_name}: Integer {name} must be calculated")
                integers[var.value_reference] = name
            else:
                booleans[var.value_reference] = name
        causes = [r["causality"] for r in reals]
        self._n_in = causes.count("input")
        self._first_parameter = self._n_in + causes.count("output")
        order = ["input"] * self._n_in + ["output"] * (self._first_parameter - self._n_in)
        if causes[: self._first_parameter] != order or any(
            c not in ("parameter", "calculatedParameter") for c in causes[self._first_parameter :]
        ):
            raise RuntimeError(
                f"{self.model_name}: Real variables must be inputs, outputs, parameters"
            )
        self._real_names = names
        self._index = {vr: vr for vr in range(len(names))}  # Reals come first
        self._get_rows: dict[tuple, np.ndarray] = {}  # getReal lists seen, see get_real
        self._values = np.array([getattr(self, k) for k in names], dtype=float)
        self._booleans = booleans
        self._integers = integers
        self._dirty = True

    # --------------------------------------------------------------- variables
    @property
    def _u(self) -> np.ndarray:
        return self._values[: self._n_in]

    def _refresh(self) -> None:
        if self._dirty:
            self._values[self._n_in : self._first_parameter] = self.outputs(
                self._u.copy(), self._guard.initializing
            )
            self._dirty = False

    def get_real(self, vrs):
        if not self._guard.allow("fmi2GetReal"):
            return [0.0] * len(vrs)
        # A master reads the same few lists at every step: each one checked once, its rows
        # kept as an index array (Reals come first, so a valueReference is its row).
        key = tuple(vrs)
        rows = self._get_rows.get(key)
        if rows is None:
            if not self._guard.known(vrs, self._index, "Real"):
                return [0.0] * len(vrs)
            if len(self._get_rows) >= 64:  # bounded, as the guard's setReal shapes
                self._get_rows.clear()
            rows = self._get_rows[key] = np.array(key, dtype=np.intp)
        self._refresh()
        return self._values[rows].tolist()

    def set_real(self, vrs, values):
        updates = self._guard.real_updates(
            vrs,
            values,
            names=self._real_names,
            index=self._index,
            n_inputs=self._n_in,
            first_parameter=self._first_parameter,
            current=self._values,
            input_unit=self.input_unit,
        )
        if updates is None:
            return
        for k, value in updates:
            self._values[k] = value
        self._guard.accept()
        self._dirty = True
        self.inputs_set(self._u.copy())

    def get_boolean(self, vrs):
        if not self._guard.allow("fmi2GetBoolean") or not self._guard.known(
            vrs, self._booleans, "Boolean"
        ):
            return [False] * len(vrs)
        return [bool(getattr(self, self._booleans[vr])) for vr in vrs]

    def set_boolean(self, vrs, values):
        if not self._guard.allow("fmi2SetBoolean") or not self._guard.known(
            vrs, self._booleans, "Boolean"
        ):
            return
        if len(vrs) != len(values):
            self._guard.refuse("setBoolean got as many valueReferences as values")
            return
        if not self._guard.initializing:
            names = ", ".join(self._booleans[vr] for vr in vrs)
            self._guard.refuse(f"{names} can only be set before initialisation")
            return
        for vr, value in zip(vrs, values, strict=True):
            setattr(self, self._booleans[vr], bool(value))
        self._dirty = True

    def get_integer(self, vrs):
        if not self._guard.allow("fmi2GetInteger") or not self._guard.known(
            vrs, self._integers, "Integer"
        ):
            return [0] * len(vrs)
        return [int(getattr(self, self._integers[vr])) for vr in vrs]

    def set_integer(self, vrs, values):
        if not self._guard.allow("fmi2SetInteger"):
            return
        if self._guard.known(vrs, self._integers, "Integer") and len(vrs) > 0:
            names = ", ".join(self._integers[vr] for vr in vrs)
            self._guard.refuse(f"{names} is fixed by the build (calculatedParameter); rebuild")

    def get_string(self, vrs):
        if self._guard.allow("fmi2GetString"):
            self._guard.known(vrs, {}, "String")
        return [""] * len(vrs)

    def set_string(self, vrs, values):
        if self._guard.allow("fmi2SetString"):
            self._guard.known(vrs, {}, "String")

    # ---------------------------------------------------------------- protocol
    def setup_experiment(self, start_time, stop_time, tolerance):
        self._guard.setup_experiment(start_time)

    def enter_initialization_mode(self):
        self._guard.enter_initialization()

    def exit_initialization_mode(self):
        if self._guard.exit_initialization():
            self.start(self._u.copy())
            self._dirty = True

    def terminate(self):
        self._guard.terminate()

    def do_step(self, current_time, step_size):
        if not self._guard.begin_step(current_time, step_size):
            return False
        why = self.step(current_time, step_size, self._u.copy())
        if why is not None:
            self._guard.say(why)
            return False
        self._guard.stepped(current_time, step_size)
        self._dirty = True
        return True

    # --------------------------------------------------------------- FMU state
    # A state carries the identity of the model it belongs to (a digest of the FMU's
    # resource files: another model's state is refused, another instance's of the same FMU
    # accepted, as FMI 2.0 allows) and a digest of its content, so that edited or random
    # bytes are refused; non-finite numbers are refused wherever they are. Nothing here
    # raises into pythonfmu (which would answer fmi2Fatal): a refused restore changes
    # nothing and makes the next doStep fail, like a refused setReal.

    def _get_fmu_state(self):
        body = {
            "model": self.model_state(),
            "inputs": self._u.tolist(),
            "booleans": {name: bool(getattr(self, name)) for name in self._booleans.values()},
            "guard": self._guard.get_state(),
        }
        return {"identity": self._identity, "body": body, "digest": _digest(body)}

    @staticmethod
    def _fmu_state_from_bytes(state: bytes):
        try:
            return json.loads(bytes(state).decode("utf-8"))
        except Exception as exc:  # noqa: BLE001 - refused at restore, never raised here
            return {"refused": f"its bytes are not a serialised state ({type(exc).__name__})"}

    def _set_fmu_state(self, state):
        why = self._state_problem(state)
        if why is not None:
            self._guard.refuse(f"the FMU state given is refused: {why}; the instance is unchanged")
            return
        body = state["body"]
        backup, guard_backup = self.model_state(), self._guard.get_state()
        try:
            self.set_model_state(body["model"])
            self._guard.set_state(body["guard"])
        except Exception as exc:  # noqa: BLE001 - never raise through pythonfmu (see guard)
            self.set_model_state(backup)
            self._guard.set_state(guard_backup)
            self._guard.refuse(f"the FMU state given is refused: {exc}; the instance is unchanged")
            return
        self._values[: self._n_in] = body["inputs"]
        for name in self._booleans.values():
            setattr(self, name, bool(body["booleans"][name]))
        self.inputs_set(self._u.copy())
        self._dirty = True

    def _state_problem(self, state) -> str | None:
        """Why ``state`` cannot be restored here, or None."""
        if not isinstance(state, dict):
            return "it is not a state of this FMU"
        if "refused" in state:
            return str(state["refused"])
        if state.get("identity") != self._identity:
            return "it is a state of another model"
        body = state.get("body")
        if not isinstance(body, dict) or state.get("digest") != _digest(body):
            return "its digest does not match its content (corrupted)"
        if not _all_finite(body):
            return "it holds a value that is not finite"
        inputs, guard = body.get("inputs"), body.get("guard")
        if not (isinstance(inputs, list) and len(inputs) == self._n_in):
            return "its inputs do not match this model"
        if not (isinstance(guard, dict) and guard.get("phase") in PHASES):
            return "its phase is invalid"
        booleans = body.get("booleans")
        if not (isinstance(booleans, dict) and set(booleans) == set(self._booleans.values())):
            return "its parameters do not match this model"
        return None


def _digest(body) -> str:
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode("utf-8")).hexdigest()


def _all_finite(obj) -> bool:
    """Whether every number in the JSON-like ``obj`` is finite."""
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return True
    if isinstance(obj, (int, float)):
        return math.isfinite(obj)
    if isinstance(obj, dict):
        return all(_all_finite(v) for v in obj.values())
    if isinstance(obj, (list, tuple)):
        return all(_all_finite(v) for v in obj)
    return False
