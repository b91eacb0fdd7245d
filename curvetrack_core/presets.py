"""Published track parameter sets.

Each preset returns a `Track` and accepts field overrides, e.g. ``metro_gb60(R=20.0)``.
Values the source does not give are stated in the docstring with where they come from.
"""

from __future__ import annotations

from collections.abc import Callable

from .params import Track

_GB60_RAIL = dict(
    E=2.059e11,
    G=7.919e10,
    A=7.725e-3,
    Ix=3.217e-5,
    Iy=0.528e-5,
    Id=0.215e-5,
    I0=3.714e-5,
    kappa_vertical=0.4507,
    kappa_lateral=0.5329,
    eta=0.01,
    rho=7850.0,
)


def metro_gb60(**overrides: object) -> Track:
    """Non-ballasted metro track of the paper's Table 3 (GB60 rail, DTVI2 fastener).

    R = 300 m, L = 0.6 m. The table's ``c_v = 0.04 MN/m`` is read as 0.04 MN·s/m (reading
    notes). Table 3 gives no height for the lateral load point B; ``h1 = 0.08 m`` (the
    gauge-side head point of a 60 kg/m rail, about 80 mm above the centroid) is used.
    Point A is on the head centreline (``b = 0``).
    """
    values: dict[str, object] = dict(
        _GB60_RAIL,
        kv=60e6,
        cv=0.04e6,
        kh=25e6,
        ch=16.7e3,
        kz=25e6,
        cz=16.7e3,
        kr=337.5e3,
        cr=0.225e3,
        L=0.6,
        R=300.0,
        h1=0.08,
        b=0.0,
        support="discrete",
    )
    values.update(overrides)
    return Track.from_mapping(values)


def kostovasilis(**overrides: object) -> Track:
    """Curved track of the paper's Table 1 (after Kostovasilis et al.), R = 20 m.

    Table 1 gives the rail, ``k_v = 20 MN/m``, ``L = 0.6 m`` and ``η = 0.1``. It gives no
    torsional constant, shear factors, lateral/axial/torsional fastener values, dampers or
    ``h1``: those are taken from Table 3 (`metro_gb60`), with all fastener dampers zero as
    in the source's undamped supports.
    """
    table1 = dict(
        E=2.1e11,
        G=7.956e10,
        A=7.672e-3,
        Ix=3.038e-5,
        Iy=0.5123e-5,
        I0=3.551e-5,
        eta=0.1,
        kv=20e6,
        cv=0.0,
        ch=0.0,
        cz=0.0,
        cr=0.0,
        R=20.0,
    )
    return metro_gb60(**(table1 | overrides))


def ang_dai(**overrides: object) -> Track:
    """Continuously supported curved track of the paper's Table 2 (after Ang and Dai).

    Table 2 gives the foundation per metre (k_v = 10 MN/m², c_v = 2.45 kN·s/m², k_h = k_z =
    5.5 MN/m², c_h = c_z = 1.82 kN·s/m², k_r = 71 kN·m/rad/m, c_r = 4.84 N·m·s/rad/m) and
    R = 1000 m. `Track` stores per-fastener values, so they are multiplied by the nominal
    spacing ``L = 0.6 m`` (only the ratio matters for continuous support). The table has no
    polar moment, shear factors, loss factor or ``h1``: ``I0 = Ix + Iy``, the shear factors
    and ``h1`` of Table 3 and ``η = 0.01`` are used.
    """
    L = 0.6
    table2 = dict(
        E=2.0e11,
        G=8.33e10,
        A=7.69e-3,
        Ix=3.055e-5,
        Iy=0.513e-5,
        Id=0.423e-5,
        I0=3.055e-5 + 0.513e-5,
        rho=7800.0,
        kv=10e6 * L,
        cv=2.45e3 * L,
        kh=5.5e6 * L,
        ch=1.82e3 * L,
        kz=5.5e6 * L,
        cz=1.82e3 * L,
        kr=71e3 * L,
        cr=4.84 * L,
        L=L,
        R=1000.0,
        support="continuous",
    )
    return metro_gb60(**(table2 | overrides))


PRESETS: dict[str, Callable[..., Track]] = {
    "metro_gb60": metro_gb60,
    "kostovasilis": kostovasilis,
    "ang_dai": ang_dai,
}


def preset(name: str, **overrides: object) -> Track:
    """Track of the preset ``name`` with field overrides; unknown names raise ValueError."""
    try:
        factory = PRESETS[name]
    except KeyError:
        raise ValueError(
            f"unknown preset {name!r}; available: {', '.join(sorted(PRESETS))}"
        ) from None
    return factory(**overrides)
