"""Changed supports (a failed fastener, a stiff zone, a hanging sleeper) in the frequency
domain: the low-rank update of the periodic solution (`curvetrack_core.supports`) against
the independent direct finite-element model with the same supports changed, and its
limits, symmetries and refusals."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import outside_bands, sharp_peaks

from curvetrack_core import (
    ReceptanceTable,
    ballasted_60e1,
    build_table,
    decay_rate,
    kostovasilis,
    metro_gb60,
    mobility,
    moving_response,
    moving_transfer_harmonics,
    receptance,
    receptance_matrix,
    static_receptance_matrix,
)
from curvetrack_core.beam import PLANES, plane_operator
from curvetrack_core.direct import DirectRail, richardson_receptances
from curvetrack_core.periodic import floquet_multipliers
from curvetrack_core.supports import FASTENER_FIELDS, MAX_SUPPORT_CHANGES, MAX_SUPPORT_INDEX

FREQS = np.geomspace(20.0, 3000.0, 60)
MISSING = {0: {f: 0.0 for f in FASTENER_FIELDS}}


def _stiff_zone(track):
    return {j: {"kv": 4 * track.kv, "kh": 4 * track.kh, "kr": 4 * track.kr} for j in range(-2, 3)}


CASES = {
    "missing fastener, single layer": (lambda: metro_gb60().replace(R=300.0), lambda t: MISSING),
    "five-support stiff zone, ballasted": (
        lambda: ballasted_60e1().replace(R=300.0),
        _stiff_zone,
    ),
    "hanging sleeper, ballasted": (
        lambda: ballasted_60e1().replace(R=300.0),
        lambda t: {1: {"kbv": 1e-3 * t.kbv, "kbr": 1e-3 * t.kbr, "kbh": 1e-3 * t.kbh}},
    ),
}


@pytest.fixture(scope="module", params=list(CASES))
def case(request):
    make_track, make_changes = CASES[request.param]
    track = make_track()
    changes = make_changes(track)
    L = track.L
    loads = [0.0, L / 2]  # on the changed support (or the zone's centre) and mid-span
    zs = [0.0, L / 2, L / 2 + 4 * L, -2.5 * L]
    fe = {
        d: richardson_receptances(
            track, FREQS, load=d, load_z=loads, z=zs, support_changes=changes
        )
        for d in ("vertical", "lateral")
    }
    return request.param, track, changes, loads, zs, fe


@pytest.mark.parametrize("load", ["vertical", "lateral"])
@pytest.mark.parametrize("response", ["vertical", "lateral"])
def test_changed_supports_match_the_direct_model(case, load, response):
    """Point and transfer receptances (load on the change and at mid-span; responses on
    it, beyond it either side) within 0.5 % of the direct model's, cross terms
    (vertical ↔ lateral, through the curvature) within 2 %, outside ±2 % bands around
    sharp peaks. The reference is good to 0.1 % (tests/test_validation_direct.py); the
    cross terms are two to three orders smaller than the direct terms and pass through
    near-zeros, where the same absolute error is a larger fraction."""
    name, track, changes, loads, zs, fe = case
    tol = 0.005 if load == response else 0.02
    for j, x in enumerate(loads):
        H = receptance(
            track, FREQS, load=load, load_z=x, z=zs, response=response, support_changes=changes
        )
        for i, z in enumerate(zs):
            ref = fe[load][response][:, j, i]
            peaks = sharp_peaks(FREQS, np.abs(H[:, i]))
            keep = outside_bands(FREQS, peaks, 0.02)
            err = np.abs(np.abs(H[keep, i]) / np.abs(ref[keep]) - 1.0)
            assert err.max() < tol, (
                f"{name}: {load} load at {x} m, {response} at {z} m: {100 * err.max():.3f} % "
                f"at {FREQS[keep][np.argmax(err)]:.0f} Hz"
            )


def test_the_change_is_large_enough_to_test_something(case):
    """The validation above means something only if the changes move the receptance well
    beyond its tolerance: here by more than 10 % somewhere on the rail."""
    name, track, changes, loads, zs, _ = case
    H0 = receptance(track, FREQS, load="vertical", load_z=loads[0], z=zs, response="vertical")
    H1 = receptance(
        track, FREQS, load="vertical", load_z=loads[0], z=zs, response="vertical",
        support_changes=changes,
    )  # fmt: skip
    assert np.max(np.abs(H1 / H0 - 1.0)) > 0.1, name


def test_no_change_is_the_periodic_solution():
    """A change that gives a support the track's own values (ΔK = 0) and an empty
    mapping both return the periodic receptance matrix to 1e-12 (rounding: the update's
    correction is exactly zero)."""
    track = ballasted_60e1().replace(R=300.0)
    pos = [0.0, 0.3, 2.1]
    H0 = receptance_matrix(track, FREQS, positions=pos)
    same = {2: {"kv": track.kv, "kbv": track.kbv}, -1: {"kh": track.kh}}
    for changes in (same, {}):
        H = receptance_matrix(track, FREQS, positions=pos, support_changes=changes)
        assert np.max(np.abs(H - H0)) <= 1e-12 * np.max(np.abs(H0))


def test_far_change_fades_as_the_least_attenuated_wave():
    """A failed fastener n spacings away changes the point receptance at z = 0 by at most
    ``|Λ|^(2n)`` of it at each frequency (plus 1e-13 for rounding), ``Λ`` the least
    attenuated Floquet multiplier of either plane: the change is felt through a wave that
    travels there and back. On this lightly damped track that wave loses only 0.015 dB
    per spacing near 140 Hz, so at n = 1000 the change is still 6e-7, and it must fall
    with n."""
    track = kostovasilis().replace(R=300.0)
    omega = 2 * np.pi * FREQS
    lam = np.concatenate(
        [floquet_multipliers(plane_operator(track, p), omega) for p in PLANES], axis=1
    )
    worst = np.abs(lam).max(axis=1)
    H0 = receptance_matrix(track, FREQS, positions=[0.0])
    effects = []
    for n in (30, 100, 1000):
        H = receptance_matrix(track, FREQS, positions=[0.0], support_changes={n: MISSING[0]})
        e = np.max(np.abs(H - H0), axis=(1, 2)) / np.max(np.abs(H0), axis=(1, 2))
        assert np.all(e <= worst ** (2 * n) + 1e-13), n
        effects.append(e.max())
    assert effects[0] > effects[1] > effects[2] and effects[2] < 1e-6


def test_changed_track_is_reciprocal_and_passive():
    """With a stiff zone and a failed fastener the track is still a linear, passive,
    reciprocal structure: the receptance matrix is symmetric (to 1e-10 of its largest
    entry, rounding of the update) and ``−Im H`` is positive semi-definite (the power
    taken by any set of harmonic forces is ≥ 0; −1e-12 of the largest entry allowed for
    rounding)."""
    track = ballasted_60e1().replace(R=300.0)
    changes = _stiff_zone(track) | {4: {"kv": 0.0, "cv": 0.0}}
    pos = [0.0, 0.3, 2.4, 3.0]
    H = receptance_matrix(track, FREQS, positions=pos, support_changes=changes)
    scale = np.max(np.abs(H))
    assert np.max(np.abs(H - np.swapaxes(H, 1, 2))) <= 1e-10 * scale
    herm = -(H - np.conj(np.swapaxes(H, 1, 2))) / 2j
    assert np.linalg.eigvalsh(herm).min() >= -1e-12 * scale


def test_centroid_response_carries_the_changes():
    """`centroid_response` with a failed fastener: the vertical centroid displacement (the
    rail-head vertical at A less the twist times the offset b, here 0) equals the changed
    vertical receptance to 1e-12 (the same solve through other projections), and the
    failed support itself moves where the periodic track holds it."""
    from curvetrack_core import centroid_response

    track = metro_gb60().replace(R=300.0)
    f = FREQS[::5]
    kw = dict(load="vertical", load_z=0.3, z=[0.0, 0.3, 1.2])
    c = centroid_response(track, f, support_changes=MISSING, **kw)
    H = receptance(track, f, response="vertical", support_changes=MISSING, **kw)
    assert track.b == 0.0
    assert np.max(np.abs(c.uy - H)) <= 1e-12 * np.max(np.abs(H))
    c0 = centroid_response(track, f, **kw)
    assert np.all(np.abs(c.uy[:, 0]) > 1.1 * np.abs(c0.uy[:, 0]))


def test_quadrature_and_floquet_agree_with_changes():
    """The update on top of the κ quadrature (the paper's method, an independent periodic
    solver) agrees with the update on the Floquet residues to 1e-4 (the quadrature's
    tolerance, rtol 1e-6, with margin for the 2J × 2J solve)."""
    track = kostovasilis().replace(R=300.0)
    f = FREQS[::6]
    kw = dict(load="vertical", load_z=0.3, z=[0.0, 0.3, 1.8], response="lateral")
    Hf = receptance(track, f, support_changes=MISSING, **kw)
    Hq = receptance(track, f, support_changes=MISSING, method="quadrature", rtol=1e-6, **kw)
    assert np.max(np.abs(Hq - Hf)) <= 1e-4 * np.max(np.abs(Hf))


def test_static_compliance_with_a_failed_fastener():
    """The static compliance of the changed track is the low-frequency limit of its
    receptance (within 0.5 % at 0.05 Hz, where the rail's loss factor still adds an
    imaginary part of a few per cent but the real part is static), and a failed fastener
    under the load makes the rail softer there."""
    track = kostovasilis().replace(R=300.0)
    pos = [0.0, 0.3]
    S = static_receptance_matrix(track, positions=pos, support_changes=MISSING)
    H = receptance_matrix(track, [0.05], positions=pos, support_changes=MISSING)[0]
    assert np.allclose(S, H.real, rtol=5e-3, atol=5e-3 * np.abs(S).max())
    S0 = static_receptance_matrix(track, positions=pos)
    assert S[0, 0] > 1.2 * S0[0, 0]


def test_table_keeps_its_support_changes(tmp_path):
    """`build_table` with changes stores them; they survive save/load and are covered by
    the checksum (an edited change is refused), and the table equals the changed
    receptance matrix."""
    track = kostovasilis().replace(R=300.0)
    f = np.geomspace(50.0, 2000.0, 40)
    table = build_table(track, [0.0, 2.5], f, support_changes=MISSING)
    assert table.support_changes == {"0": dict.fromkeys(sorted(FASTENER_FIELDS), 0.0)}
    H = receptance_matrix(track, f, positions=[0.0, 2.5], support_changes=MISSING)
    assert np.allclose(table.H, 0.5 * (H + np.swapaxes(H, 1, 2)), rtol=0, atol=1e-12 * abs(H).max())
    path = table.save(tmp_path / "t.npz")
    again = ReceptanceTable.load(path)
    assert again.support_changes == table.support_changes
    assert '# support_changes: {"0": {"ch": 0.0, "cr": 0.0' in again.to_csv_text()
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(str(arrays["metadata"]))
    meta["support_changes"]["0"]["kv"] = 1e6
    arrays["metadata"] = np.array(json.dumps(meta))
    np.savez(tmp_path / "edited.npz", **arrays)
    with pytest.raises(ValueError, match="checksum"):
        ReceptanceTable.load(tmp_path / "edited.npz")


@pytest.mark.parametrize(
    "changes, message",
    [
        ({0.5: {"kv": 0.0}}, r"support_changes: the support indices must be integers"),
        ({True: {"kv": 0.0}}, r"must be integers"),
        ({MAX_SUPPORT_INDEX + 1: {"kv": 0.0}}, rf"from -{MAX_SUPPORT_INDEX} to"),
        ({0: {"colour": 1.0}}, r"support_changes\[0\]: 'colour' is not a support field"),
        ({0: {"kbv": 1.0}}, r"'kbv' .*second-layer field; this track has no second layer"),
        ({0: {"E": 1.0}}, r"'E' is not a support field"),
        ({0: {"kv": -1.0}}, r"support_changes\[0\]\.kv = -1.0 N/m; allowed: finite, >= 0"),
        ({0: {"kv": float("nan")}}, r"support_changes\[0\]\.kv = nan"),
        ({0: {"cv": float("inf")}}, r"support_changes\[0\]\.cv = inf"),
        ({0: {"kv": "soft"}}, r"support_changes\[0\]\.kv must be a real number"),
        ({0: {}}, r"support_changes\[0\] must be a non-empty mapping"),
        ({0: {"kv": 0.0}, "0": {"kh": 0.0}}, r"support_changes\[0\]: support 0 is changed twice"),
        ([(0, {"kv": 0.0})], r"support_changes must be a mapping"),
        (
            {j: {"kv": 0.0} for j in range(MAX_SUPPORT_CHANGES + 1)},
            rf"changes {MAX_SUPPORT_CHANGES + 1} supports; at most {MAX_SUPPORT_CHANGES}",
        ),
    ],
)
def test_bad_support_changes_are_refused_before_any_work(changes, message):
    """Every malformed change is refused by name (the table, the support, the field) and
    the allowed range, by every function that takes changes."""
    track = kostovasilis()
    with pytest.raises(ValueError, match=message):
        receptance(
            track, [100.0], load="vertical", load_z=0.0, z=[0.0], response="vertical",
            support_changes=changes,
        )  # fmt: skip
    with pytest.raises(ValueError, match=message):
        receptance_matrix(track, [100.0], positions=[0.0], support_changes=changes)
    with pytest.raises(ValueError, match=message):
        DirectRail(track, spans=4, absorbing_spans=1, support_changes=changes)


def test_layer_and_support_rules():
    """A zero sleeper mass is refused on a layered track (its DOF would have no
    equation); a continuous foundation has no supports to change; the direct model
    refuses a change it cannot represent (in its absorbing ends)."""
    with pytest.raises(
        ValueError, match=r"support_changes\[0\]\.ms = 0.0 kg; allowed: finite, > 0"
    ):
        receptance_matrix(
            ballasted_60e1(), [100.0], positions=[0.0], support_changes={0: {"ms": 0.0}}
        )
    cont = kostovasilis().replace(support="continuous")
    with pytest.raises(ValueError, match="need discrete supports"):
        receptance_matrix(cont, [100.0], positions=[0.0], support_changes=MISSING)
    with pytest.raises(ValueError, match=r"supports \[30\] are outside the interior"):
        DirectRail(kostovasilis(), spans=40, absorbing_spans=10, support_changes={30: {"kv": 0.0}})


def test_periodic_only_quantities_refuse_changes():
    """Decay rates, moving-load spectra and moving harmonics are defined for the periodic
    track: given support changes they raise, saying so, instead of ignoring them."""
    track = kostovasilis()
    msg = "defined for the periodic track: support_changes cannot be given"
    with pytest.raises(ValueError, match=msg):
        decay_rate(track, direction="vertical", support_changes=MISSING)
    with pytest.raises(ValueError, match=msg):
        moving_response(
            track, freqs=[100.0], f_load=100.0, speed=20.0, load="vertical",
            response="vertical", z_obs=0.0, support_changes=MISSING,
        )  # fmt: skip
    with pytest.raises(ValueError, match=msg):
        moving_transfer_harmonics(
            track, [10.0], speed=20.0, contacts=[0.0], n_harmonics=1, support_changes=MISSING
        )
    assert mobility(track, [100.0], load="vertical", load_z=0.0, z=[0.0], response="vertical",
                    support_changes=MISSING).shape == (1, 1)  # fmt: skip


def test_direct_time_domain_model_over_a_failed_fastener_is_quasi_static_at_low_speed():
    """The direct finite-element model stepped in time (`direct.moving_load_history`, the
    reference for rolling over changed supports) with a failed fastener: a 10 kN load
    ramped up over 0.3 s and moved at 1 m/s across the failed support deflects the rail by
    the changed track's static compliance (`static_receptance_matrix` with the same change,
    the periodic solution's low-rank update) within 1e-3, where the change itself is a
    factor 1.5–1.8. At 1 m/s the inertia terms are (v/c)² ≈ 1e-6 of the static ones and the
    ramp's transient has died out; what is left is the coarse mesh's error (5e-5 seen)."""
    from curvetrack_core.direct import moving_load_history

    track = metro_gb60().replace(R=300.0)
    changes = {0: {"kv": 0.0, "cv": 0.0, "kr": 0.0, "cr": 0.0}}
    F0, v, z0, h = 1e4, 1.0, -0.9, 2e-3
    t, u = moving_load_history(
        track, speed=v, z_start=z0, duration=1.3, step=h,
        force=lambda s: F0 * min(1.0, s / 0.3), support_changes=changes,
    )  # fmt: skip
    for tq in (0.6, 0.75, 0.9, 1.05, 1.2):
        z = z0 + v * tq
        S = static_receptance_matrix(track, positions=[z], support_changes=changes)[0, 0]
        S0 = static_receptance_matrix(track, positions=[z])[0, 0]
        assert S > 1.5 * S0
        assert abs(u[int(round(tq / h))] / F0 / S - 1) < 1e-3, z


def _cli(*args):
    import subprocess
    import sys

    return subprocess.run(
        [sys.executable, "-m", "curvetrack", *map(str, args)], capture_output=True, text=True
    )


FAILED_FILE = """# a failed fastener at z = 0 and a soft pad at z = 0.6 m
[[support_change]]
index = 0
kv = 0.0
cv = 0.0

[[support_change]]
index = "1"
kv = 2e7
"""


def test_support_changes_file_and_command_line(tmp_path):
    """A ``[[support_change]]`` file gives the same receptance as the mapping it holds;
    ``curvetrack receptance --support-changes`` writes it with the changes in the CSV
    header, ``table --support-changes`` keeps them in the table, and ``build-fmu --speed``
    refuses a bad changes file with exit status 2 before any work (no FMU written)."""
    from curvetrack_core.supports import read_support_changes

    path = tmp_path / "changes.toml"
    path.write_text(FAILED_FILE)
    changes = read_support_changes(path)
    assert changes == {0: {"kv": 0.0, "cv": 0.0}, 1: {"kv": 2e7}}
    track = metro_gb60()
    kw = dict(load="vertical", load_z=0.0, z=[0.0], response="vertical")
    f = np.geomspace(10.0, 5000.0, 40)
    H = receptance(track, f, support_changes=changes, **kw)[:, 0]
    proc = _cli("receptance", "--preset", "metro_gb60", "--load-z", "fastener", "--n", 40,
                "--support-changes", path, "-o", tmp_path / "r.csv", "--plot")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "r.png").stat().st_size > 10_000  # periodic and changed, drawn
    text = (tmp_path / "r.csv").read_text()
    assert '# support_changes: {"0": {"cv": 0.0, "kv": 0.0}, "1": {"kv": 20000000.0}}' in text
    rows = [ln for ln in text.splitlines() if not ln.startswith("#")][1:]
    data = np.array([[float(c) for c in ln.split(",")] for ln in rows])
    assert np.allclose(data[:, 1] + 1j * data[:, 2], H, rtol=1e-10, atol=0)
    proc = _cli("table", "--preset", "metro_gb60", "--support-changes", path,
                "-o", tmp_path / "t.npz")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert ReceptanceTable.load(tmp_path / "t.npz").support_changes == {
        "0": {"cv": 0.0, "kv": 0.0}, "1": {"kv": 2e7}
    }  # fmt: skip
    bad = tmp_path / "bad.toml"
    bad.write_text("[[support_change]]\nindex = 3\ncolour = 1.0\n")
    proc = _cli("build-fmu", "--speed", "20", "--support-changes", bad, "-o", tmp_path / "R.fmu")
    assert proc.returncode == 2 and "'colour' is not a support field" in proc.stderr
    assert not (tmp_path / "R.fmu").exists()


def test_stationary_fmu_over_a_failed_fastener(tmp_path):
    """A stationary CurvedTrack FMU (fixed contacts, native) built with a failed fastener
    under contact 2: its model file records the change, so `table_from_fmu` rebuilds the
    changed table; its steady harmonic response equals that table within the FMU's stated
    accuracy (2 % in amplitude up to 2 kHz at 2e-5 s, README Accuracy) and differs from the
    periodic track's by far more; a scenario on the periodic track refuses it."""
    from fmu_src.accuracy import harmonic_response
    from fmu_src.build import build_fmu, read_fmu_model, table_from_fmu
    from vehicle_demo.cosim import check_track_fmu
    from vehicle_demo.scenario import builtin, from_mapping, load

    sc = from_mapping(dict(load(builtin("sinusoid")).source, contact="fixed"))
    track, contacts = sc.track, sc.contacts
    j = round(contacts[1] / track.L - 0.5)  # the fastener just behind wheel 2
    changes = {j: {"kv": 0.0, "cv": 0.0, "kr": 0.0, "cr": 0.0}}
    fmu = build_fmu(track, tmp_path / "T.fmu", contacts=contacts, runtime="native",
                    support_changes=changes)  # fmt: skip
    assert read_fmu_model(fmu)["support_changes"] == {str(j): changes[j]}
    table = table_from_fmu(fmu)
    for f0 in (60.0, 200.0, 640.0):
        k = int(np.argmin(np.abs(table.freqs - f0)))
        got = harmonic_response(fmu, 2, table.freqs[k], 2e-5)[2]  # vertical at contact 2
        assert abs(abs(got) / abs(table.H[k, 2, 2]) - 1) < 0.02, f0
        p = receptance_matrix(track, [table.freqs[k]], positions=contacts)[0, 2, 2]
        assert abs(abs(got) / abs(p) - 1) > 0.1, f0
    with pytest.raises(ValueError, match="built with the support changes"):
        check_track_fmu(sc, track, fmu)


@pytest.mark.parametrize(
    "text, message",
    [
        (None, "does not exist"),
        ("[[support_change]]\nkv = 0.0\n", "support_change table 1 has no index"),
        ("[[support_change]]\nindex = 1.5\nkv = 0.0\n", "table 1: the support indices must be"),
        (
            "[[support_change]]\nindex = 2\nkv = 0.0\n[[support_change]]\nindex = 2\nkh = 0.0\n",
            "support_change table 2: support 2 is already changed by an earlier table",
        ),
        ("support_change = 3\n", r"must be an array of tables \(\[\[support_change\]\]\)"),
        ("[[support_change]]\nindex = 0\nkv = 0.0\n[track]\nkv = 1.0\n", r"not \['track'\]"),
        ("[[support_change]\n", "is not valid TOML"),
    ],
)
def test_bad_support_changes_files_are_refused_naming_them(tmp_path, text, message):
    """A support changes file that is missing, not TOML, not an array of tables, has a
    table without an integer index, changes a support twice or holds anything else is
    refused naming the file (and the table's number); the CLI exits 2 before any work."""
    from curvetrack_core.supports import read_support_changes

    path = tmp_path / "changes.toml"
    if text is not None:
        path.write_text(text)
    with pytest.raises(ValueError, match=message) as info:
        read_support_changes(path)
    assert str(path) in str(info.value)
    proc = _cli("receptance", "--support-changes", path, "-o", tmp_path / "r.csv")
    assert proc.returncode == 2 and "changes.toml" in proc.stderr
    assert not (tmp_path / "r.csv").exists()


def test_scenario_over_a_failed_fastener_with_fixed_contacts(tmp_path):
    """A scenario's ``[[support_change]]`` (``ahead = k``: the k-th support ahead of wheel
    1's start) with fixed contacts: the track FMU is built over the changed support
    (native, cached under its own key), and without roughness the wheels rest on it with
    the rail deflected by the changed track's static compliance (curvetrack_core, not the
    table) times the wheel loads, within 0.1 % (the tolerance of the periodic track's
    static test, tests/test_vehicle.py). The failed fastener 0.2 m ahead of wheel 1 deflects
    that wheel's rail by more than 20 % more than the periodic track; the periodic
    scenario's FMU is refused for it."""
    from vehicle_demo import cosim, fmu_cache
    from vehicle_demo.scenario import builtin, first_support_behind, from_mapping, load

    failed = {"kv": 0.0, "cv": 0.0, "kr": 0.0, "cr": 0.0}
    base = dict(load(builtin("sinusoid")).source, contact="fixed", duration=0.02,
                roughness={"type": "none"})  # fmt: skip
    sc = from_mapping(dict(base, support_change=[{"ahead": 1, **failed}]))
    j = first_support_behind(sc.track, sc.vehicle) + 1
    assert sc.support_changes == {str(j): dict(sorted(failed.items()))}
    assert 0 < j * sc.track.L - sc.contacts[0] < sc.track.L  # just ahead of wheel 1
    cache = tmp_path / "cache"
    tracks = fmu_cache.track_fmus_for(sc, cache, "native")
    res = cosim.run_fmus(sc, tracks, fmu_cache.vehicle_fmu_for(sc, cache, "native"))
    loads = np.array(sc.initial_forces()[:4])
    S = static_receptance_matrix(sc.track, positions=sc.contacts, support_changes={j: failed})
    S0 = static_receptance_matrix(sc.track, positions=sc.contacts)
    y, y0 = S @ loads, S0 @ loads
    assert y[0] > 1.2 * y0[0]
    assert np.all(np.abs(res["rail_disp"][:, [0, 2]] - y[[0, 2]]) <= 1e-3 * y[0])
    periodic = from_mapping(base)
    assert fmu_cache.track_fmus_for(periodic, cache, "native") != tracks
    with pytest.raises(ValueError, match="built with the support changes"):
        cosim.check_track_fmu(periodic, periodic.track, tracks[0])


@pytest.mark.parametrize(
    "tables, message",
    [
        ([{"kv": 0.0}], r"support_change table 1: ahead must be an integer"),
        ([{"ahead": 1.5, "kv": 0.0}], r"support_change table 1: ahead must be an integer"),
        ([{"ahead": 1}], r"support_change table 1 \(ahead = 1\)\[5\] must be a non-empty mapping"),
        ([{"ahead": 2, "kv": -1.0}], r"table 1 \(ahead = 2\)\[\d+\]\.kv = -1.0 N/m; allowed"),
        ([{"ahead": 2, "colour": 1.0}], r"'colour' is not a support field"),
        (
            [{"ahead": 2, "kv": 0.0}, {"ahead": 2, "kh": 0.0}],
            r"support_change table 2: the support ahead = 2 is already changed",
        ),
        ({"ahead": 2}, r"support_change must be an array of tables"),
    ],
)
def test_bad_scenario_support_changes_are_refused_naming_the_table(tables, message):
    """Every malformed ``[[support_change]]`` table of a scenario is refused when the
    scenario is read, naming the table (its number and ``ahead``) and the field; with
    two rails (the two-rail track cannot carry them yet) they are refused too."""
    from vehicle_demo.scenario import builtin, from_mapping, load

    base = dict(load(builtin("sinusoid")).source, contact="fixed")
    with pytest.raises(ValueError, match=message):
        from_mapping(dict(base, support_change=tables))
    with pytest.raises(ValueError, match="support_change needs rails = 1"):
        from_mapping(dict(base, rails=2, support_change=[{"ahead": 1, "kv": 0.0}]))
