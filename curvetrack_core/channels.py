"""Names and order of the wheel–rail force/displacement channels: the one definition.

Standard library only. The FMU variable tables (`fmu_src.track_variables`,
`vehicle_demo.vehicle_variables`) name their variables with it, so the track FMU, the
vehicle FMU, the tables, the co-simulation master, the SSP export and the regression
references all name the channels the same way.

Order: per contact ``i`` (1-based) the vertical channel, then the lateral one,
``[vertical_1, lateral_1, vertical_2, lateral_2, ...]``. With both rails the outer rail's
channels come first and every name carries its rail, ``outer_vertical_1``.
Signs: vertical positive downward, lateral positive outward (away from the curve centre).
"""

from __future__ import annotations

DIRECTIONS = ("vertical", "lateral")
RAILS = ("outer", "inner")


def channel_names(n_contacts: int) -> list[str]:
    """``["vertical_1", "lateral_1", ..., "vertical_n", "lateral_n"]`` for n contacts."""
    return [f"{d}_{i + 1}" for i in range(n_contacts) for d in DIRECTIONS]


def rail_channel_names(rails: int, n_contacts: int = 2) -> list[str]:
    """Channels of a vehicle on ``rails`` rails (1: the outer rail only, unprefixed;
    2: ``outer_…`` then ``inner_…``)."""
    one = channel_names(n_contacts)
    if rails == 1:
        return one
    if rails != 2:
        raise ValueError(f"rails must be 1 or 2, got {rails!r}")
    return [f"{r}_{c}" for r in RAILS for c in one]


def wheel_names(rails: int, n_contacts: int = 2) -> list[str]:
    """One name per wheel, in channel order: ``["1", "2"]`` or ``["outer_1", ...,
    "inner_2"]``; wheel ``w`` owns the channels ``2w`` (vertical) and ``2w + 1`` (lateral)."""
    return [c.replace("vertical_", "") for c in rail_channel_names(rails, n_contacts)[::2]]
