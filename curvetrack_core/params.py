"""Track parameters: the first stage of the chain.

`Track` is a frozen dataclass in SI units. It is validated at construction, so every later
stage can assume finite, physical values.

Coordinates and signs used throughout curvetrack
-------------------------------------------------
* ``z`` runs along the rail (m). Fasteners sit at ``z = j·L``; mid-span is ``z = L/2``.
* Public rail-head quantities use **vertical positive downward** and **lateral positive
  outward** (away from the centre of curvature). A static positive force then gives a
  positive displacement.
* The beam operator works in centroid coordinates ``x`` (lateral, positive toward the centre
  of curvature), ``y`` (vertical, positive downward) and ``z`` (along the rail), with the
  strain definitions of the reading notes (see `curvetrack_core.beam`).
* Time convention ``e^{+iωt}``: a point receptance has ``Im H < 0`` for ``ω > 0``.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import sys
from dataclasses import dataclass, fields
from pathlib import Path

from .fields import TRACK_FIELDS

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised only on Python 3.10
    import tomli as tomllib

SUPPORTS = ("discrete", "continuous")

#: Fields of the second support layer (sleeper or slab on ballast or isolators), per support
#: like the fastener values. All zero (the default): no second layer, the paper's track.
SECOND_LAYER = ("ms", "Is", "kbv", "cbv", "kbh", "cbh", "kbz", "cbz", "kbr", "cbr")
# Of those, the ones a second layer must give (> 0); its dampers may be zero.
_LAYER_REQUIRED = ("ms", "Is", "kbv", "kbh", "kbz", "kbr")

# Fields that may be zero (dampers, the lateral offset of the vertical load point, and the
# second layer, whose completeness is checked as a whole).
_MAY_BE_ZERO = {"cv", "ch", "cz", "cr", "b", *SECOND_LAYER}
# Fields that may take any finite real value.
_ANY_SIGN = {"b"}

_UNITS = {name: unit for name, (unit, _) in TRACK_FIELDS.items()}


def field_unit(name: str) -> str:
    """The SI unit of the `Track` field ``name`` (``"1"`` dimensionless, ``""`` for text)."""
    return _UNITS[name]


@dataclass(frozen=True)
class Track:
    """Curved rail on periodically spaced fasteners (or a continuous foundation).

    All values are SI. Fastener values are per fastener; with ``support="continuous"`` the
    foundation per metre is the fastener value divided by ``L``.

    Attributes
    ----------
    E, G : Young's and shear modulus of the rail (Pa).
    A : cross-sectional area (m^2).
    Ix : second moment of area for vertical bending (m^4).
    Iy : second moment of area for lateral bending (m^4).
    Id : torsional constant (m^4).
    I0 : polar moment of area, for torsional inertia (m^4).
    kappa_vertical, kappa_lateral : shear factors of vertical and lateral bending (-).
    eta : rail loss factor, ``E* = E(1 + iη)``, ``G* = G(1 + iη)`` (-); must be > 0.
    rho : rail density (kg/m^3).
    kv, cv : vertical fastener stiffness (N/m) and damping (N s/m).
    kh, ch : lateral fastener stiffness (N/m) and damping (N s/m).
    kz, cz : axial fastener stiffness (N/m) and damping (N s/m).
    kr, cr : torsional fastener stiffness (N m/rad) and damping (N m s/rad).
    L : fastener spacing (m).
    R : radius of curvature (m); ``math.inf`` is a straight track.
    h1 : height of rail-head point B (lateral load point) above the centroid (m).
    b : lateral offset of rail-head point A (vertical load point) from the head centreline,
        positive outward (m).
    support : ``"discrete"`` (fasteners at ``z = jL``) or ``"continuous"``.
    ms : mass of the sleeper (or slab) per support (kg); 0 with every other second-layer
        field: no second layer.
    Is : rotary inertia of the sleeper per support about the rail axis (kg m^2), moved by
        the fastener's torsional DOF.
    kbv, cbv : vertical ballast (or isolator) stiffness (N/m) and damping (N s/m) from the
        sleeper to the ground, per support.
    kbh, cbh : lateral ballast stiffness (N/m) and damping (N s/m).
    kbz, cbz : axial ballast stiffness (N/m) and damping (N s/m).
    kbr, cbr : rotational ballast stiffness (N m/rad) and damping (N m s/rad).

    With a second layer each fastener joins the rail to a rigid sleeper body with four
    DOFs (vertical, lateral, axial, roll), each on its ballast spring and dashpot to the
    ground: the support the rail feels is the exact dynamic stiffness of pad and sleeper on
    ballast in series (`beam.PlaneOperator.support_stiffness`). With
    ``support="continuous"`` the per-metre values (slab mass, isolator stiffness) are the
    fields divided by ``L``, as for the fastener: a floating slab without bending stiffness.
    """

    E: float
    G: float
    A: float
    Ix: float
    Iy: float
    Id: float
    I0: float
    kappa_vertical: float
    kappa_lateral: float
    eta: float
    rho: float
    kv: float
    cv: float
    kh: float
    ch: float
    kz: float
    cz: float
    kr: float
    cr: float
    L: float
    R: float
    h1: float
    b: float = 0.0
    support: str = "discrete"
    ms: float = 0.0
    Is: float = 0.0
    kbv: float = 0.0
    cbv: float = 0.0
    kbh: float = 0.0
    cbh: float = 0.0
    kbz: float = 0.0
    cbz: float = 0.0
    kbr: float = 0.0
    cbr: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "support":
                if value not in SUPPORTS:
                    raise ValueError(f"Track.support must be one of {SUPPORTS}, got {value!r}")
                continue
            # numbers.Real covers numpy scalars (np.float32, np.int64, ...); bools are not
            # values of a physical parameter even though Python counts them as integers.
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise ValueError(
                    f"Track.{f.name} must be a real number ({_UNITS[f.name]}), got {value!r}"
                )
            # Store plain floats so that equality, hashing and TOML output are stable.
            object.__setattr__(self, f.name, float(value))
            value = float(value)
            if math.isnan(value):
                raise ValueError(f"Track.{f.name} is NaN; allowed: {_allowed(f.name)}")
            if f.name == "R":
                if not value > 0:
                    raise ValueError(f"Track.R = {value} m; allowed: {_allowed('R')}")
                continue
            if math.isinf(value):
                raise ValueError(
                    f"Track.{f.name} = {value} is not finite; allowed: {_allowed(f.name)}"
                )
            if f.name in _ANY_SIGN:
                continue
            ok = value >= 0 if f.name in _MAY_BE_ZERO else value > 0
            if not ok:
                raise ValueError(
                    f"Track.{f.name} = {value} {_UNITS[f.name]}; allowed: {_allowed(f.name)}"
                )
        if self.has_second_layer:
            missing = [n for n in _LAYER_REQUIRED if not getattr(self, n) > 0]
            if missing:
                given = [n for n in SECOND_LAYER if getattr(self, n) != 0]
                raise ValueError(
                    f"Track: a second support layer is given in part ({', '.join(given)} set) "
                    f"but {', '.join(f'{n} ({_UNITS[n]})' for n in missing)} "
                    f"{'is' if len(missing) == 1 else 'are'} zero; allowed: all of "
                    f"{', '.join(_LAYER_REQUIRED)} > 0 (dampers >= 0), or every second-layer "
                    "field 0 for the single layer"
                )

    @property
    def has_second_layer(self) -> bool:
        """Whether the fasteners rest on sleepers (or a slab) on ballast (or isolators)."""
        return any(getattr(self, n) != 0 for n in SECOND_LAYER)

    @property
    def layer_frequency(self) -> float:
        """The second layer's lowest frequency on the ballast alone, ``√(k_b/m_s)/2π`` over
        its vertical, lateral, axial and roll DOFs (Hz); ``math.inf`` without a layer. It
        bounds the layer's resonances from below (the pad only stiffens them), so the
        table, the fit and the static limit are placed below it."""
        if not self.has_second_layer:
            return math.inf
        pairs = ((self.kbv, self.ms), (self.kbh, self.ms), (self.kbz, self.ms),
                 (self.kbr, self.Is))  # fmt: skip
        return min(math.sqrt(k / m) for k, m in pairs) / (2 * math.pi)

    @property
    def curvature(self) -> float:
        """Curvature 1/R (1/m); zero for a straight track."""
        return 0.0 if math.isinf(self.R) else 1.0 / self.R

    def replace(self, **changes: object) -> Track:
        """Return a copy with fields changed; unknown field names raise ValueError."""
        return Track.from_mapping(self.as_dict() | changes)

    def as_dict(self) -> dict[str, float | str]:
        """Field values by name, in declaration order."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def to_toml(self) -> str:
        """TOML text of this track, one ``key = value`` line per field with its unit."""
        lines = ["# curvetrack Track parameters, SI units"]
        for name, value in self.as_dict().items():
            unit = _UNITS[name]
            comment = f"  # {unit}" if unit else ""
            if isinstance(value, str):
                lines.append(f'{name} = "{value}"{comment}')
            else:
                lines.append(f"{name} = {_toml_float(value)}{comment}")
        return "\n".join(lines) + "\n"

    def save(self, path: str | Path) -> None:
        """Write the track as TOML to ``path``."""
        Path(path).write_text(self.to_toml(), encoding="utf-8")

    @classmethod
    def from_mapping(cls, data: dict[str, object]) -> Track:
        """Build a track from a mapping of field names; unknown names raise ValueError."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown Track field(s) {unknown}; known fields: {sorted(known)}")
        missing = [
            f.name for f in fields(cls) if f.name not in data and f.default is dataclasses.MISSING
        ]
        if missing:
            raise ValueError(f"missing Track field(s) {missing}")
        return cls(**data)  # type: ignore[arg-type]

    @classmethod
    def load(cls, path: str | Path) -> Track:
        """Read a track from a TOML file written by `save` (or by hand)."""
        return cls.from_mapping(read_toml(path, "track file"))


def read_toml(path: str | Path, what: str) -> dict:
    """Parse a TOML file; a missing or malformed file raises ValueError naming ``what``."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ValueError(f"{what} {path} does not exist") from None
    except IsADirectoryError:
        raise ValueError(f"{what} {path} is a directory, not a TOML file") from None
    except UnicodeDecodeError as exc:
        raise ValueError(f"{what} {path} is not UTF-8 text: {exc.reason}") from None
    except OSError as exc:
        raise ValueError(f"{what} {path} cannot be read: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{what} {path} is not valid TOML: {exc}") from None


def _allowed(name: str) -> str:
    if name == "R":
        return "R > 0 m (math.inf for a straight track)"
    if name in _ANY_SIGN:
        return f"any finite value ({_UNITS[name]})"
    if name in _MAY_BE_ZERO:
        return f"finite and >= 0 {_UNITS[name]}"
    return f"finite and > 0 {_UNITS[name]}".rstrip()


def _toml_float(value: float) -> str:
    if math.isinf(value):
        return "inf"
    return repr(float(value))


def parse_override(text: str) -> tuple[str, float | str]:
    """Parse a ``KEY=VALUE`` override (as given to ``--set``) into a name and a value."""
    if "=" not in text:
        raise ValueError(f"override {text!r} must have the form KEY=VALUE")
    key, raw = (s.strip() for s in text.split("=", 1))
    known = {f.name for f in fields(Track)}
    if key not in known:
        raise ValueError(f"unknown Track field {key!r} in override {text!r}")
    if key == "support":
        return key, raw
    try:
        value = float(raw)
    except ValueError:
        raise ValueError(f"value of {key} must be a number, got {raw!r}") from None
    if math.isinf(value) and raw.lower().lstrip("+-") not in ("inf", "infinity"):
        # 1e400 would silently become inf (for R: a straight track).
        raise ValueError(
            f"value of {key} = {raw} overflows a float (at most 1.8e308); "
            "write inf for an infinite value (R = inf: a straight track)"
        )
    return key, value
