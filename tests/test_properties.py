"""Property-based tests (hypothesis): for any input, a ValueError naming the field or a
finite result; never another exception, never NaN."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from curvetrack_core import metro_gb60
from curvetrack_core.params import Track
from curvetrack_core.receptance import receptance
from vehicle_demo.scenario import FIELDS, builtin, from_mapping, load

BASE = metro_gb60()
FIELD_NAMES = [f.name for f in dataclasses.fields(Track)]
# Small example counts: every receptance example is a full periodic solve (~10 ms).
SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])

any_value = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**12), max_value=10**12),
    st.booleans(),
    st.text(max_size=5),
    st.none(),
    st.lists(st.floats(), max_size=2),
)


@SETTINGS
@given(changes=st.dictionaries(st.sampled_from(FIELD_NAMES + ["bogus"]), any_value, max_size=3))
def test_track_construction(changes):
    """Any field values: a Track whose numeric fields are finite floats (R may be inf), or
    a ValueError naming one of the fields changed."""
    try:
        t = BASE.replace(**changes)
    except ValueError as exc:
        assert any(name in str(exc) for name in changes), (changes, exc)
        return
    for name, value in t.as_dict().items():
        if name != "support":
            assert isinstance(value, float) and not math.isnan(value)
            assert math.isfinite(value) or name == "R"


positions = st.one_of(
    st.floats(min_value=-10, max_value=10), st.floats(allow_nan=True, allow_infinity=True)
)


@SETTINGS
@given(
    freqs=st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=0, max_size=3),
    z=st.one_of(positions, st.lists(positions, min_size=0, max_size=3)),
    load_z=st.one_of(positions, st.lists(positions, min_size=0, max_size=2)),
    load=st.sampled_from(["vertical", "lateral", "up"]),
)
def test_receptance_arguments(freqs, z, load_z, load):
    """Any frequencies and positions: a finite (len(freqs), len(z)) result, or a ValueError
    naming the argument that is wrong."""
    try:
        H = receptance(BASE, freqs, z=z, load_z=load_z, load=load, response="vertical")
    except ValueError as exc:
        assert any(k in str(exc) for k in ("freqs", "z", "load")), exc
        return
    assert H.shape == (len(freqs), np.atleast_1d(z).size)
    assert np.all(np.isfinite(H))


SOURCE = dict(load(builtin("sinusoid")).source)
scenario_values = st.one_of(
    any_value,
    st.dictionaries(st.text(max_size=8), any_value, max_size=2),
    st.fixed_dictionaries({"type": st.sampled_from(["none", "sinusoid", "dipped_joint"])}),
)


@SETTINGS
@given(
    changes=st.dictionaries(
        st.sampled_from(sorted(FIELDS) + ["extra"]), scenario_values, max_size=3
    )
)
def test_scenario_mapping(changes):
    """Any scenario fields: a Scenario, or a ValueError naming a field; never another
    exception (a TypeError or KeyError used to escape for tables that were not tables)."""
    data = SOURCE | changes
    try:
        sc = from_mapping(data)
    except ValueError as exc:
        text = str(exc)
        assert any(name in text for name in changes) or "roughness" in text, (changes, exc)
        return
    assert sc.duration / sc.step >= 10
    assert math.isfinite(sc.speed) and sc.speed > 0
