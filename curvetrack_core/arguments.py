"""Checks of the public functions' numeric arguments: one rule per kind of argument.

Each returns the value in its canonical type or raises ValueError naming the argument and
the allowed range, before anything is allocated or computed: a wrong type (None, a list, a
string, a bool, a complex number), NaN, inf or a value out of range never reaches numpy
(whose messages name no argument: "cannot convert float NaN to integer") or an
allocation (n_harmonics = 10**7 asked for 43 GiB).
"""

from __future__ import annotations

import math
import numbers


def count(value: object, name: str, low: int, high: int) -> int:
    """``value`` as an int in [low, high]: an integer (a float only if integral, as numpy
    scalars are), not a bool."""
    ok = isinstance(value, numbers.Integral) and not isinstance(value, bool)
    if not ok and isinstance(value, numbers.Real) and not isinstance(value, bool):
        ok = math.isfinite(value) and float(value).is_integer()
    if not ok or not low <= int(value) <= high:
        raise ValueError(f"{name} must be an integer from {low} to {high}, got {value!r}")
    return int(value)


def real(
    value: object, name: str, low: float, high: float, unit: str = "", *, low_open: bool = False
) -> float:
    """``value`` as a finite float in [low, high] (``(low, high]`` with ``low_open``): a
    real number, not a bool or a complex one."""
    bounds = f"{'(' if low_open else '['}{low:g}, {high:g}]{' ' + unit if unit else ''}"
    if not isinstance(value, numbers.Real) or isinstance(value, bool):
        raise ValueError(f"{name} must be a real number in {bounds}, got {value!r}")
    v = float(value)
    inside = (low < v if low_open else low <= v) and v <= high
    if not (math.isfinite(v) and inside):
        raise ValueError(f"{name} must be a finite number in {bounds}, got {value!r}")
    return v
