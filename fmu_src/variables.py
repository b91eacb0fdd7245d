"""FMU variable tables: one table per model, and every view of it generated from it.

A model's table (`ModelTable`) is an ordered list of `Group`s: a scalar variable or an array
of them (one per contact, channel, channel pair, track field or state). A group states its
causality, variability, initial, type and size (a C expression over the model's size
symbols), and for one build its elements: name, description (with the unit in brackets,
`fmu_src.description`), start and the build's value. Value references are positions in the
table (every type numbered together, as pythonfmu does), so both runtimes give every
variable the same value reference.

Generated from a table:

* `rows`: the variables of one build, with value references;
* `rows_json`: the pythonfmu registration (``variables.json`` in the FMU's resources, read
  by `fmu_src.protocol.slave.TableSlave`);
* `add_model_variables`: ``<ModelVariables>`` of the native modelDescription.xml;
* `c_header`: a C header of the first value reference of every group, as functions of the
  size symbols, which the native model includes (committed; a test regenerates it).

Groups only one runtime has (the native model's continuous states) come last, so the
other runtime's value references are the same prefix.
"""

from __future__ import annotations

import json
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from .description import add_variable, unit_of
from .protocol import VARIABLES_FILE, VARIABLES_SCHEMA

RUNTIMES = ("pythonfmu", "native")
__all__ = ["VARIABLES_FILE", "Element", "Group", "ModelTable", "Variable", "rows", "rows_json"]


@dataclass(frozen=True)
class Element:
    """One scalar variable of a group, for one build."""

    name: str
    description: str
    start: str | None = None  # the start attribute (inputs and parameters)
    value: float | int | bool | None = None  # the build's value (calculated parameters)


@dataclass(frozen=True)
class Group:
    """A scalar variable or an array of them; ``count`` is a C expression over the model's
    size symbols, ``elements(build)`` lists them for one build (a model-specific object)."""

    key: str
    count: str
    causality: str
    variability: str
    elements: Callable[[object], list[Element]]
    initial: str | None = None
    kind: str = "Real"
    runtimes: tuple[str, ...] = RUNTIMES
    #: For derivatives of states: the key of the group whose elements they differentiate.
    derivative_of: str | None = None


@dataclass(frozen=True)
class Variable:
    """One variable of one build: a row of the table, with its value reference."""

    name: str
    vr: int
    kind: str
    causality: str
    variability: str
    initial: str | None
    description: str
    start: str | None
    value: float | int | bool | None
    group: str
    index: int  # position in its group (contact, channel, field or state index)
    derivative_of: str | None = None  # the state's name, for a derivative

    @property
    def unit(self) -> str | None:
        return unit_of(self.name, self.description) if self.kind == "Real" else None


@dataclass(frozen=True)
class ModelTable:
    """The variable table of one model.

    ``sizes``: size symbol → meaning (the C header's struct members); ``sizes_of(build)``:
    the symbols' values for a build; ``prefix``: the C prefix of the generated names.
    """

    model: str
    prefix: str
    sizes: dict[str, str]
    sizes_of: Callable[[object], dict[str, int]]
    groups: tuple[Group, ...] = field(default_factory=tuple)

    def group(self, key: str) -> Group:
        for g in self.groups:
            if g.key == key:
                return g
        raise KeyError(f"{self.model} has no variable group {key!r}")


def _count(expr: str, sizes: dict[str, int]) -> int:
    if not re.fullmatch(r"[0-9a-z_ */+()]+", expr):
        raise ValueError(f"group size {expr!r} is not an expression over size symbols")
    return int(eval(expr, {"__builtins__": {}}, dict(sizes)))  # noqa: S307 - checked above


def rows(table: ModelTable, build: object, runtime: str = "native") -> list[Variable]:
    """The variables of ``build`` in ``runtime``, value references in table order; each
    group's element count is checked against its size expression."""
    if runtime not in RUNTIMES:
        raise ValueError(f"runtime must be one of {RUNTIMES}, got {runtime!r}")
    sizes = table.sizes_of(build)
    out: list[Variable] = []
    vr = 0
    seen_other = False
    for g in table.groups:
        elements = g.elements(build)
        n = _count(g.count, sizes)
        if len(elements) != n:
            raise AssertionError(
                f"{table.model}: group {g.key} has {len(elements)} elements, its size {g.count} "
                f"is {n}"
            )
        if runtime not in g.runtimes:
            seen_other = True
            vr += n
            continue
        if seen_other:
            raise AssertionError(f"{table.model}: group {g.key} follows a group {runtime} lacks")
        states = table.group(g.derivative_of).elements(build) if g.derivative_of else None
        for i, e in enumerate(elements):
            out.append(
                Variable(
                    e.name,
                    vr,
                    g.kind,
                    g.causality,
                    g.variability,
                    g.initial,
                    e.description,
                    e.start,
                    e.value,
                    g.key,
                    i,
                    states[i].name if states else None,
                )
            )
            vr += 1
    names = [v.name for v in out]
    if len(set(names)) != len(names):
        raise AssertionError(f"{table.model}: variable names repeat")
    return out


def by_group(variables: Sequence[Variable]) -> dict[str, list[Variable]]:
    """The variables of each group, in order."""
    out: dict[str, list[Variable]] = {}
    for v in variables:
        out.setdefault(v.group, []).append(v)
    return out


def rows_json(variables: Sequence[Variable]) -> str:
    """The pythonfmu registration of ``variables`` (``variables.json``)."""
    return json.dumps(
        {
            "schema": VARIABLES_SCHEMA,
            "variables": [
                {
                    "name": v.name,
                    "vr": v.vr,
                    "kind": v.kind,
                    "causality": v.causality,
                    "variability": v.variability,
                    "initial": v.initial,
                    "description": v.description,
                    "start": v.start,
                    "value": v.value,
                    "group": v.group,
                }
                for v in variables
            ],
        },
        indent=1,
    )


def add_model_variables(root: ET.Element, variables: Sequence[Variable]) -> dict[str, int]:
    """``<ModelVariables>`` of ``variables`` under the modelDescription ``root``; returns
    the 1-based index of each variable by name (what ``<ModelStructure>`` refers to)."""
    mv = ET.SubElement(root, "ModelVariables")
    index: dict[str, int] = {}
    for v in variables:
        index[v.name] = add_variable(
            mv,
            v.name,
            v.description,
            vr=v.vr,
            causality=v.causality,
            variability=v.variability,
            initial=v.initial,
            start=v.start,
            derivative=index[v.derivative_of] if v.derivative_of else None,
            kind=v.kind,
        )
    return index


def c_header(table: ModelTable, source: str) -> str:
    """C99 header of the first value reference of every group of ``table`` (and the end),
    as functions of the size symbols; ``source`` names the table's module."""
    p = table.prefix
    guard = f"{p.upper()}_VR_H"
    lines = [
        f"/* Value references of the {table.model} FMU, generated from its variable table",
        f" * ({source}) by fmu_src.variables.c_header.",
        " * Do not edit: change the table and run `make headers` (a test fails while this",
        " * file differs from the table).",
        " */",
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        "/* The build's sizes. */",
        "typedef struct {",
    ]
    lines += [f"    unsigned {s}; /* {meaning} */" for s, meaning in table.sizes.items()]
    lines += [f"}} {p}_sizes;", ""]
    prev = None
    for g in table.groups:
        doc = f"{g.kind} {g.causality}, {g.count} value(s)"
        if prev is None:
            body = "(void)s;\n    return 0u;"
        else:
            body = f"return {p}_vr_{prev.key}(s) + {_c_expr(prev.count)};"
        lines += [
            f"/* {g.key}: {doc} */",
            f"static inline unsigned {p}_vr_{g.key}(const {p}_sizes *s)",
            "{",
            f"    {body}",
            "}",
        ]
        prev = g
    lines += [
        "/* One past the last value reference. */",
        f"static inline unsigned {p}_vr_end(const {p}_sizes *s)",
        "{",
        f"    return {p}_vr_{prev.key}(s) + {_c_expr(prev.count)};",
        "}",
        "",
        f"#endif /* {guard} */",
        "",
    ]
    return "\n".join(lines)


def _c_expr(expr: str) -> str:
    """A size expression with the symbols read from ``s`` (integer literals unsigned)."""
    out = re.sub(r"\b([a-z_][a-z0-9_]*)\b", r"s->\1", expr)
    out = re.sub(r"\b([0-9]+)\b", r"\1u", out)
    return out if re.fullmatch(r"[a-z0-9_>\-u]+", out) else f"({out})"


def write_header(table: ModelTable, source: str, path: Path) -> Path:
    """Write `c_header` of ``table`` to ``path`` (atomically: a temporary file, then a
    rename) if its content differs; returns ``path``."""
    text = c_header(table, source)
    if path.exists() and path.read_text(encoding="utf-8") == text:
        return path
    tmp = path.with_name(f".{path.name}.part")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
    return path
