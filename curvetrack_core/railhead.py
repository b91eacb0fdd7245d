"""Rail-head load and response points A (vertical) and B (lateral) in centroid DOFs.

A force on the rail head equals a force at the centroid plus a moment about ``z``. The
rail-head displacement uses the same lever arm, so load and response vectors coincide and
point receptances are reciprocal and passive (reading notes, "Moment convention").

Public signs: vertical positive downward, lateral positive outward (away from the centre of
curvature). The centroid ``x`` axis points toward the centre, hence the minus signs.

* A (vertical): ``u_A = u_y − b φ_z``; a downward force F gives ``F_y = F``, ``M_z = −b F``.
* B (lateral, height ``h1`` above the centroid): ``u_B = −(u_x + h1 φ_z)``; an outward force
  F gives ``F_x = −F``, ``M_z = −h1 F``.
"""

from __future__ import annotations

import numpy as np

from .channels import DIRECTIONS
from .params import Track


def check_direction(value: str, name: str) -> str:
    """Return ``value`` if it is "vertical" or "lateral", else raise ValueError naming ``name``."""
    if value not in DIRECTIONS:
        raise ValueError(f"{name} must be one of {DIRECTIONS}, got {value!r}")
    return value


def railhead_vectors(track: Track, direction: str) -> dict[str, np.ndarray]:
    """Centroid vectors of the rail-head point for ``direction``, keyed by plane.

    Each value is a (3,) array on the plane's DOFs (`beam.PLANE_DOFS`): the generalised
    force of a unit rail-head force, and equally the weights that give the rail-head
    displacement from the centroid DOFs.
    """
    if direction == "vertical":
        return {
            "inplane": np.zeros(3),
            "outofplane": np.array([1.0, 0.0, -track.b]),
        }
    if direction == "lateral":
        return {
            "inplane": np.array([-1.0, 0.0, 0.0]),
            "outofplane": np.array([0.0, 0.0, -track.h1]),
        }
    raise ValueError(f"direction must be one of {DIRECTIONS}, got {direction!r}")
