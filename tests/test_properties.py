"""Property-based tests (hypothesis): for any input, a ValueError naming the field or a
finite result; never another exception, never NaN."""

from __future__ import annotations

import dataclasses
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from curvetrack_core import metro_gb60
from curvetrack_core.params import Track
from curvetrack_core.receptance import receptance
from vehicle_demo.scenario import FIELDS, builtin, from_mapping, load

BASE = metro_gb60()
FIELD_NAMES = [f.name for f in dataclasses.fields(Track)]
#: Examples per property. Small in `make test` (every receptance example is a full periodic
#: solve, ~10 ms); `test_properties_with_many_examples` (slow) reruns this module with
#: MANY_EXAMPLES through the environment variable.
EXAMPLES_VARIABLE = "CURVETRACK_PROPERTY_EXAMPLES"
MANY_EXAMPLES = 4000
SETTINGS = settings(
    max_examples=int(os.environ.get(EXAMPLES_VARIABLE, "60")),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)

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


# ------------------------------------------------------------------ studies, API, references
AXIS_NAMES = ["speed", "track.R", "track.kv", "roughness.seed", "vehicle.kz", "colour", "track"]
axis_spec = st.one_of(
    st.lists(any_value, max_size=3),
    st.fixed_dictionaries({"range": any_value}),
    st.fixed_dictionaries({"start": any_value, "stop": any_value, "num": any_value}),
    any_value,
)


def _toml_value(v) -> str:
    """A TOML rendering of a generated value (None, which TOML lacks, as a string)."""
    import json

    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return (
            "nan"
            if math.isnan(v)
            else ("inf" if v == math.inf else ("-inf" if v == -math.inf else repr(v)))
        )
    if isinstance(v, int):
        return str(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    return json.dumps("" if v is None else str(v))


@SETTINGS
@given(
    axes=st.dictionaries(st.sampled_from(AXIS_NAMES), axis_spec, max_size=3),
    name=st.one_of(st.none(), st.text(max_size=6)),
)
def test_study_files(tmp_path_factory, axes, name):
    """Any [axes] table and study name: a Study, or a ValueError (naming the file); never
    another exception, and never more than the stated number of points."""
    from studies.study_file import MAX_POINTS, load_study

    folder = tmp_path_factory.mktemp("study")
    lines = ["[study]"] + ([f"name = {_toml_value(name)}"] if name is not None else [])
    lines += ["[axes]"] + [f'"{k}" = {_toml_value(v)}' for k, v in axes.items()]
    path = folder / "s.toml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    try:
        study = load_study(path)
    except ValueError as exc:
        assert str(path) in str(exc) or "study file" in str(exc)
        return
    assert 1 <= len(study.points()) <= MAX_POINTS


@SETTINGS
@given(n=any_value, rtol=any_value, kappa=any_value)
def test_moving_size_arguments(n, rtol, kappa):
    """Any n_harmonics, rtol and kappa_max of `moving_transfer_harmonics`: a result with
    finite coefficients or a ValueError naming one of them; never another exception or an
    attempt to allocate without bound (sizes are checked first)."""
    from curvetrack_core.moving import moving_transfer_harmonics

    try:
        res = moving_transfer_harmonics(
            BASE, [50.0], speed=20.0, contacts=[0.3], n_harmonics=n, rtol=rtol, kappa_max=kappa
        )
    except ValueError as exc:
        assert any(a in str(exc) for a in ("n_harmonics", "rtol", "kappa_max"))
        return
    assert np.all(np.isfinite(res.A))


@SETTINGS
@given(
    name=st.sampled_from(["sinusoid_ref.opt", "sinusoid_in.csv", "track.toml", "vehicle.json"]),
    data=st.binary(max_size=200),
)
def test_reference_files(tmp_path_factory, name, data):
    """Any bytes in a reference's option, input, track or vehicle file: `regress.check`
    refuses with a ValueError naming the file before anything is simulated (or, for a file
    that still parses, reaches the simulation, stubbed here); never another exception."""
    import shutil
    from pathlib import Path

    from vehicle_demo import regress

    ref = tmp_path_factory.mktemp("ref") / "ref"
    shutil.copytree(Path(regress.__file__).resolve().parent / "references" / "sinusoid", ref)
    (ref / name).write_bytes(data)

    class Reached(Exception):
        pass

    def stub(*args, **kwargs):
        raise Reached

    saved = regress._simulate
    regress._simulate = stub
    try:
        regress.check(builtin("sinusoid"), ref)
    except ValueError as exc:
        assert name in str(exc) or "reference" in str(exc)
    except Reached:
        pass
    finally:
        regress._simulate = saved


cli_value = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(min_value=-(10**9), max_value=10**9).map(str),
    st.text(alphabet="0123456789.e-+xinfa,", max_size=8),
)


@SETTINGS
@given(
    options=st.lists(
        st.tuples(st.sampled_from(["--fmin", "--fmax", "--n", "--set", "--method"]), cli_value),
        max_size=3,
    )
)
def test_cli_exit_statuses(tmp_path_factory, options):
    """Any values of `curvetrack receptance`'s options: exit status 0 (a result), or 2 with
    a message (argparse's or ours); never an exception out of `main` and never another
    status. The run is kept small (at most 50 frequencies)."""
    from curvetrack.cli import main

    argv = ["receptance", "-o", str(tmp_path_factory.mktemp("cli") / "r.csv")]
    for opt, value in options:
        if opt == "--set":
            value = f"kv={value}"
        argv += [opt, value]
    n_values = [value for opt, value in options if opt == "--n"]  # the last one counts
    if not n_values:
        argv += ["--n", "5"]
    else:
        try:
            long_run = int(n_values[-1]) > 50  # as the parser reads it: "--0" is no number
        except ValueError:
            long_run = False
        if long_run:
            return  # a legal but long run; the sizes the parser refuses are tested elsewhere
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse refusing an option value
        status = exc.code
    assert status in (0, 2)


@pytest.mark.slow
def test_properties_with_many_examples():
    """Every property of this module with `MANY_EXAMPLES` examples (about 8 minutes) and
    RuntimeWarnings as errors, in a child pytest. The default 60 examples missed what 4000
    found at once: an overflow warning from a frequency grid up to the largest float, bands
    that overflowed into NaN, positions near 1e20 m blamed on the track."""
    env = dict(os.environ, **{EXAMPLES_VARIABLE: str(MANY_EXAMPLES)})
    res = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-m", "not slow"]
        + ["-W", "error::RuntimeWarning", str(Path(__file__))],
        capture_output=True,
        text=True,
        env=env,
        timeout=3600,
    )
    assert res.returncode == 0, res.stdout[-3000:]
