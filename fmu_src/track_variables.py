"""The variable table of the CurvedTrack FMU (fixed or rolling contacts): the one place
its variables are written.

Both runtimes are generated from it (`fmu_src.variables`): the pythonfmu registration, the
native modelDescription.xml and ``native/curvetrack_vr.h``, the value references the C
runtime uses. A build is described by the model file (`track_runtime.model_file.read_model`);
`TrackBuild` is what the table reads from it.

Signs: vertical positive downward, lateral positive outward (away from the curve centre);
forces are those of the wheels on the rail.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from curvetrack_core.channels import channel_names
from curvetrack_core.fields import track_parameter

from .track_runtime.model_file import track_parameters
from .variables import Element, Group, ModelTable, Variable, rows, write_header


@dataclass(frozen=True)
class TrackBuild:
    """What the variable table needs from a model file (`read_model`'s dict)."""

    model: dict

    @property
    def channels(self) -> list[str]:
        return channel_names(len(self.model["contacts_m"]))

    @property
    def rolling(self) -> bool:
        return "speed_m_per_s" in self.model

    def states(self) -> list[tuple[str, str, tuple[str, ...]]]:
        """(name, description, driving channels) of the native model's continuous states,
        in the runtime's order: harmonic 0's poles, then each harmonic's; per pole each
        state (a force channel, or with a state basis each of its rows), the real and
        imaginary part of a complex pole. The driving channels are the forces its
        derivative depends on: z' = p z + q u, so the forces with a nonzero real (for the
        real part) or imaginary (imaginary part) weight in its row q."""
        md = self.model
        ch = self.channels
        unit = np.eye(len(ch))
        out = []
        sets = [("", "", md)] + [
            (f"harmonic_{h['n']}_", f" of harmonic {h['n']}", h) for h in md.get("harmonics", [])
        ]
        for prefix, of, part in sets:
            p, basis = part["poles"], part.get("state_basis")
            for k in range(p.size):
                parts = ("_re", "_im") if p[k].imag != 0 else ("",)
                if basis is None:  # x' = p x + u_c: only the real part is driven
                    rows = [(c, f"driven by force_{c}", unit[i]) for i, c in enumerate(ch)]
                else:
                    rows = [
                        (str(j + 1), f"row {j + 1} of its state basis (model file)", q)
                        for j, q in enumerate(basis[k])
                    ]
                for tag, how, q in rows:
                    for part_name in parts:
                        weights = q.imag if part_name == "_im" else q.real
                        out.append(
                            (
                                f"{prefix}mode_{k + 1}_{tag}{part_name}",
                                f"Modal state of pole {k + 1}{of}, {how} [N.s]",
                                tuple(c for c, w in zip(ch, weights, strict=True) if w != 0),
                            )
                        )
        return out


def _sign(c: str) -> str:
    return (
        "positive downward"
        if c.startswith("vertical")
        else "positive outward (away from the curve centre)"
    )


def _contact(c: str) -> str:
    return c.rsplit("_", 1)[1]


def _per_channel(prefix: str, what: str, unit: str, start: str | None = None):
    """Elements ``<prefix>_<channel>``: "<Direction> <what> at contact i [unit], <sign>"."""

    def elements(b: TrackBuild) -> list[Element]:
        return [
            Element(
                f"{prefix}_{c}",
                f"{c.split('_')[0].capitalize()} {what} at contact {_contact(c)} [{unit}], "
                f"{_sign(c)}",
                start=start,
            )
            for c in b.channels
        ]

    return elements


def _compliance(b: TrackBuild) -> list[Element]:
    return [
        Element(
            f"compliance_{a}__{c}",
            f"One-step compliance d(disp_{a})/d(force_{c}) at the current communication "
            "point [m/N]: the direct feedthrough of the force just set, for an implicit "
            "contact solve (co-simulation); the instantaneous feedthrough D in model exchange",
        )
        for a in b.channels
        for c in b.channels
    ]


def _travelled(b: TrackBuild) -> list[Element]:
    if not b.rolling:
        return []
    return [
        Element(
            "travelled_m",
            "Distance the contacts have rolled since the start [m]: contact i is at "
            "contact_position_i_m + travelled_m along the rail",
        )
    ]


#: Description of each changed support DOF's force output (`track_runtime.local`).
_SUPPORT_FORCE = {
    "vertical": ("force", "N", "vertical force, positive downward"),
    "twist": ("moment", "N.m", "twisting moment about the rail axis, along +z"),
    "lateral": ("lateral_force", "N", "lateral force, positive outward"),
    "axial": ("axial_force", "N", "axial force, along +z (the direction of travel)"),
}


def _support_forces(b: TrackBuild) -> list[Element]:
    sup = b.model.get("changed_supports")
    if not sup:
        return []
    L = float(b.model["fastener_spacing_m"])
    indices = sorted({c["j"] for c in sup["channels"]})
    out = []
    for c in sup["channels"]:
        what, unit, desc = _SUPPORT_FORCE[c["name"]]
        k = indices.index(c["j"]) + 1
        suffix = unit.replace(".", "")
        out.append(
            Element(
                f"support_{what}_{k}_{suffix}",
                f"Changed support {k} (at z = {c['j'] * L:g} m): {desc}, of the rail on the "
                f"support [{unit}]",
            )
        )
    return out


def _build_parameters(b: TrackBuild) -> list[Element]:
    md = b.model
    out = [
        Element(
            "radius_m",
            "Radius of curvature of the track [m] (1e300: straight); fixed by the build",
            value=min(float(md["radius_m"]), 1e300),
        ),
        Element(
            "fastener_spacing_m",
            "Fastener spacing [m]; fixed by the build",
            value=float(md["fastener_spacing_m"]),
        ),
    ]
    out += [
        Element(
            f"contact_position_{i + 1}_m",
            f"Position of contact {i + 1} along the rail from a fastener [m]; fixed by the build",
            value=float(z),
        )
        for i, z in enumerate(md["contacts_m"])
    ]
    if b.rolling:
        out.append(
            Element(
                "speed_m_per_s",
                "Speed at which the contacts roll along the rail [m/s]; fixed by the build",
                value=float(md["speed_m_per_s"]),
            )
        )
    return out


def _fit_order(b: TrackBuild) -> list[Element]:
    return [
        Element(
            "fit_order",
            "Number of poles of the rational model (a count); fixed by the build",
            value=int(b.model["fit_order"]),
        )
    ]


def _track_fields(b: TrackBuild) -> list[Element]:
    out = []
    for f, value in track_parameters(b.model):
        name, desc = track_parameter(f)
        out.append(Element(name, desc, value=float(value)))
    return out


def _start_in_equilibrium(b: TrackBuild) -> list[Element]:
    return [
        Element(
            "start_in_equilibrium",
            "Start from static equilibrium under the initial forces (true) or from rest "
            "with zero state (false)",
            start="true",
        )
    ]


def _states(b: TrackBuild) -> list[Element]:
    return [Element(name, desc) for name, desc, _ in b.states()]


def _derivatives(b: TrackBuild) -> list[Element]:
    return [
        Element(f"der({name})", f"Time derivative of {name} [N]") for name, _, _ in b.states()
    ]


_OUT = dict(causality="output", variability="continuous", initial="calculated")
_CALC = dict(causality="calculatedParameter", variability="fixed", initial="calculated")
_LOCAL = dict(
    causality="local", variability="continuous", initial="calculated", runtimes=("native",)
)

CURVED_TRACK = ModelTable(
    model="CurvedTrack",
    prefix="ct",
    sizes={
        "m": "force channels, 2 per contact",
        "n": "contacts",
        "r": "1 for rolling contacts, else 0",
        "n_track": "numeric track records of the model file",
        "n_x": "continuous states (native model exchange)",
        "n_s": "changed support DOFs (rolling builds over changed supports)",
    },
    sizes_of=lambda b: {
        "m": len(b.channels),
        "n": len(b.model["contacts_m"]),
        "r": int(b.rolling),
        "n_track": len(track_parameters(b.model)),
        "n_x": len(b.states()),
        "n_s": len((b.model.get("changed_supports") or {}).get("channels", [])),
    },
    groups=(
        Group(
            "force",
            "m",
            "input",
            "continuous",
            _per_channel("force", "force of the wheel on the rail", "N", start="0.0"),
        ),
        Group("disp", "m", elements=_per_channel("disp", "rail-head displacement", "m"), **_OUT),
        Group("vel", "m", elements=_per_channel("vel", "rail-head velocity", "m/s"), **_OUT),
        Group("compliance", "m*m", elements=_compliance, **_OUT),
        Group("travelled", "r", elements=_travelled, **_OUT),
        Group("support_force", "n_s", elements=_support_forces, **_OUT),
        Group("build", "2+n+r", elements=_build_parameters, **_CALC),
        Group("track", "n_track", elements=_track_fields, **_CALC),
        Group(
            "start_in_equilibrium",
            "1",
            "parameter",
            "fixed",
            _start_in_equilibrium,
            initial="exact",
            kind="Boolean",
        ),
        Group("fit_order", "1", elements=_fit_order, kind="Integer", **_CALC),
        Group("state", "n_x", elements=_states, **_LOCAL),
        Group("derivative", "n_x", elements=_derivatives, derivative_of="state", **_LOCAL),
    ),
)


def track_rows(model: dict, runtime: str = "native") -> list[Variable]:
    """The CurvedTrack variables of the model file ``model`` (`read_model`) in ``runtime``."""
    return rows(CURVED_TRACK, TrackBuild(model), runtime)


#: The C header of the table's value references, included by ``native/curvetrack_fmi.c``.
HEADER = Path(__file__).resolve().parent / "native" / "curvetrack_vr.h"

if __name__ == "__main__":  # `make headers`
    print(write_header(CURVED_TRACK, "fmu_src/track_variables.py", HEADER))
