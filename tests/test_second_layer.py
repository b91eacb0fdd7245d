"""Ballasted and floating-slab track: the second support layer (sleeper or slab on ballast
or isolators) through the frequency-domain solver, against independent references."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import outside_bands, sharp_peaks

from curvetrack_core import (
    Track,
    ballasted_60e1,
    floating_slab,
    metro_gb60,
    moving_response,
    receptance,
    receptance_matrix,
)
from curvetrack_core.beam import plane_operator
from curvetrack_core.direct import DirectRail, richardson_receptances
from curvetrack_core.params import SECOND_LAYER, parse_override
from curvetrack_core.receptance import static_receptance_matrix

# ------------------------------------------------------------------ no second layer


# receptance_matrix(metro_gb60(), [31.5, 640, 2500] Hz, positions=[L/2, L/2 + 2.5]) at
# entries [0, 0] (vertical point), [1, 1] (lateral point) and [2, 3] (vertical/lateral cross
# at contact 2), computed by commit 6f1fca1, the solver before the second layer existed.
BEFORE = np.array(
    [
        [7.7060863485143124e-09 - 7.4174651207638217e-10j,
         3.4655540826263761e-08 - 3.0228754782694264e-09j,
         2.5653586853795083e-11 - 3.0870909237923519e-12j],
        [-4.2310004512506078e-10 - 1.3649319497777663e-09j,
         -1.5410798526639059e-08 - 2.2613522471957378e-08j,
         -3.1895468394085499e-11 - 2.5094710939132060e-11j],
        [-8.9152668290164166e-11 - 2.0754193416201274e-10j,
         -3.3930938266469862e-10 - 5.9882934426989768e-10j,
         9.1628119429644068e-14 - 1.7159775159340385e-14j],
    ]
)  # fmt: skip


def test_without_second_layer_results_are_unchanged(gb60):
    """A track without a second layer is the paper's: the receptance matrix equals the one
    the solver gave before the layer existed to 1e-12 (rounding; identical bits seen), and
    the support stiffness is exactly the fastener's ``k + iωc``."""
    H = receptance_matrix(gb60, [31.5, 640.0, 2500.0], positions=[gb60.L / 2, gb60.L / 2 + 2.5])
    got = H[:, [0, 1, 2], [0, 1, 3]]
    assert np.all(np.abs(got - BEFORE) <= 1e-12 * np.abs(BEFORE))
    assert not gb60.has_second_layer
    op = plane_operator(gb60, "outofplane")
    w = np.array([10.0, 1e3])
    assert op.m_sleeper is None
    assert np.array_equal(op.support_stiffness(w), op.k_support + 1j * w[:, None] * op.c_support)


# ------------------------------------------------------------------ parameters


LAYER = dict(ms=125.5, Is=18.0, kbv=50e6, cbv=20e3, kbh=25e6, cbh=10e3, kbz=25e6, cbz=10e3,
             kbr=7e6, cbr=3e3)  # fmt: skip


@pytest.mark.parametrize(
    "change, names",
    [
        ({"ms": 125.5}, ["kbv", "kbh", "kbz", "kbr", "Is"]),  # a mass without ballast
        ({"kbv": 50e6}, ["ms", "Is"]),
        ({**LAYER, "kbr": 0.0}, ["kbr (N m/rad)"]),
        ({**LAYER, "Is": 0.0}, ["Is (kg m^2)"]),
    ],
)
def test_second_layer_given_in_part_is_refused(gb60, change, names):
    """A second layer is all or nothing: every mass and spring of it > 0, or all zero. The
    message names what is missing with its unit."""
    with pytest.raises(ValueError, match="second support layer is given in part") as exc:
        gb60.replace(**change)
    for name in names:
        assert name in str(exc.value)


@pytest.mark.parametrize("field", SECOND_LAYER)
@pytest.mark.parametrize("value", [-1.0, math.nan, math.inf])
def test_bad_second_layer_values_are_refused(gb60, field, value):
    """Negative, NaN and infinite values are refused naming the field."""
    with pytest.raises(ValueError, match=f"Track.{field} "):
        gb60.replace(**(LAYER | {field: value}))


def test_second_layer_in_toml_and_overrides(tmp_path):
    """The fields round-trip through a track file and parse as ``--set`` overrides."""
    track = ballasted_60e1()
    track.save(tmp_path / "t.toml")
    assert Track.load(tmp_path / "t.toml") == track
    assert "kbv = " in track.to_toml() and "# N/m" in track.to_toml()
    assert parse_override("kbv=4e7") == ("kbv", 4e7)
    assert track.replace(kbv=4e7).kbv == 4e7


# ------------------------------------------------------------------ finite elements

FREQS = np.geomspace(30.0, 2500.0, 48)
TRACKS = {
    "ballasted straight": ballasted_60e1(R=math.inf),
    "ballasted R=150": ballasted_60e1(R=150.0),
    "slab straight": floating_slab(R=math.inf),
    "slab R=300": floating_slab(),
}


# The curved tracks in the default suite; their straight limits (8 and 17 s) in the slow.
_CURVED = ("ballasted R=150", "slab R=300")


@pytest.fixture(
    scope="module",
    params=[name if name in _CURVED else pytest.param(name, marks=pytest.mark.slow)
            for name in TRACKS],
    ids=list(TRACKS),
)  # fmt: skip
def layered_reference(request):
    track = TRACKS[request.param]
    L = track.L
    loads, zs = [L / 2], [L / 2, 0.0, L / 2 + 4 * L]
    fe = {
        load: richardson_receptances(track, FREQS, load=load, load_z=loads, z=zs)
        for load in ("vertical", "lateral")
    }
    return track, loads, zs, fe


def test_second_layer_matches_direct_model_with_explicit_sleepers(layered_reference):
    """The Floquet solver with the condensed sleeper chain against finite elements in which
    every sleeper (or the slab at every node) is an unknown of its own, 30 Hz–2.5 kHz,
    point (mid-span), transfer to a fastener and 4 spans away: within 0.5 % of |H| (the
    FE reference is good to 0.1 %, test_validation_direct) outside ±2 % bands around sharp
    peaks, where a 0.1 % frequency shift alone changes |H| by more. Vertical/lateral cross
    terms within 2 % of the point scale √(|H_vv||H_ll|) at the two points (they vanish on
    straight track, in both models)."""
    track, loads, zs, fe = layered_reference
    for direction in ("vertical", "lateral"):
        for i, z in enumerate(zs):
            H = receptance(track, FREQS, load=direction, load_z=loads[0], z=z,
                           response=direction)[:, 0]  # fmt: skip
            Href = fe[direction][direction][:, 0, i]
            keep = outside_bands(FREQS, sharp_peaks(FREQS, np.abs(H)), 0.02)
            err = np.abs(np.abs(H[keep]) / np.abs(Href[keep]) - 1.0)
            assert err.max() < 0.005, (
                f"{direction} at {z} m: {100 * err.max():.3f} % at "
                f"{FREQS[keep][np.argmax(err)]:.0f} Hz"
            )
    for i, z in enumerate(zs):
        H = receptance(track, FREQS, load="vertical", load_z=loads[0], z=z, response="lateral")
        Href = fe["vertical"]["lateral"][:, 0, i]
        scale = np.sqrt(
            np.abs(fe["vertical"]["vertical"][:, 0, i]) * np.abs(fe["lateral"]["lateral"][:, 0, i])
        )
        if math.isinf(track.R):
            assert np.all(H == 0) and np.all(Href == 0)
        else:
            assert np.abs(Href).max() > 1e-3 * scale.max()  # the cross term is there
            assert np.all(np.abs(H[:, 0] - Href) <= 0.02 * scale)


@pytest.mark.parametrize("track", [ballasted_60e1(), floating_slab()], ids=["ballasted", "slab"])
def test_static_compliance_against_direct_model(track):
    """The static receptance (the Laplace-axis limit, where the chain is the pad and the
    ballast in series; σ lowered below the 12 Hz slab, `receptance.static_sigma`) equals
    the direct model's static solution with explicit sleepers within 0.05 % of the point
    terms (FE mesh error ~1e-4)."""
    z = [track.L / 2, track.L / 2 + 2.5]
    S = static_receptance_matrix(track, positions=z)
    fe = DirectRail(track)
    for j, load in enumerate(["vertical", "lateral"] * 2):
        res = fe.receptances(np.array([0.0]), load=load, load_z=[z[j // 2]], z=z)
        dirs = ["vertical", "lateral"] * 2
        col = np.array([res[d][0, 0, i // 2].real for i, d in enumerate(dirs)])
        scale = np.sqrt(np.abs(np.diag(S)) * abs(S[j, j]))
        assert np.all(np.abs(S[:, j] - col) <= 5e-4 * scale)


# ------------------------------------------------------------------ limits and closed form


def test_limits_give_the_single_layer_again(gb60):
    """A vanishing sleeper on an infinitely stiff ballast (ms → 0, kb → ∞) and an
    immovable one on no ballast (ms → ∞, kb → 0) both leave the rail on its pads on a
    rigid base: the receptance matrix of the single-layer track, 10 Hz–3 kHz. Tolerance
    1e-5 of each point term: the limits are approached to kp/kb ≤ 1e-7 and
    kp/(ω² ms) ≤ 2e-7 at 10 Hz."""
    f = np.geomspace(10.0, 3000.0, 30)
    z = [gb60.L / 2, gb60.L / 2 + 2.5]
    H = receptance_matrix(gb60, f, positions=z)
    d = np.sqrt(np.abs(np.einsum("fii->fi", H)))
    scale = d[:, :, None] * d[:, None, :]
    stiff = dict(kbv=1e15, kbh=1e15, kbz=1e15, kbr=1e13)
    for layer in (
        dict(ms=1e-6, Is=1e-8, **stiff),
        dict(ms=1e11, Is=1e10, kbv=1e-3, kbh=1e-3, kbz=1e-3, kbr=1e-3),
    ):
        H2 = receptance_matrix(gb60.replace(**layer), f, positions=z)
        assert np.all(np.abs(H2 - H) <= 1e-5 * scale), layer


def test_continuous_double_layer_euler_bernoulli_closed_form():
    """Straight rail on a continuous pad – slab – isolator foundation, Euler–Bernoulli
    limit: the point receptance in closed form. With the per-metre pad k_p, the slab's
    ``k_s − ω² m_s`` on the isolators in series, ``K(ω) = k_p k_s'/(k_p + k_s')``, the beam
    equation ``EI w'''' + (K − ρAω²) w = F δ`` has
    ``w(0)/F = i Σ 1/(4 EI k_j³)`` over the two roots of ``EI k⁴ + K − ρAω² = 0`` with
    Im k > 0 (residues of the Fourier integral). The solver's Timoshenko rail is brought to
    the Euler–Bernoulli limit by a shear stiffness 1e4 × larger and a rotary inertia 1e4 ×
    smaller at the same EI (E × 1e4, Ix / 1e4): its corrections are then below 1e-4, so
    agreement within 1e-3 of |H|, 2 Hz–2 kHz (slab and pad resonances included)."""
    base = floating_slab(R=math.inf)
    eb = base.replace(E=base.E * 1e4, G=base.G * 1e4, Ix=base.Ix / 1e4)
    f = np.geomspace(2.0, 2000.0, 200)
    w = 2 * np.pi * f
    H = receptance(eb, f, load="vertical", load_z=0.0, z=0.0, response="vertical")[:, 0]
    L = eb.L
    kp = (eb.kv + 1j * w * eb.cv) / L
    ks = (eb.kbv + 1j * w * eb.cbv - w**2 * eb.ms) / L
    K = kp * ks / (kp + ks)
    EI = eb.E * (1 + 1j * eb.eta) * eb.Ix
    ref = np.empty(f.size, dtype=complex)
    for i in range(f.size):
        roots = np.roots([EI, 0, 0, 0, K[i] - eb.rho * eb.A * w[i] ** 2])
        up = roots[roots.imag > 0]
        ref[i] = 1j * np.sum(1.0 / (4 * EI * up**3))
    assert np.all(np.abs(H / ref - 1) < 1e-3)
    assert abs(f[np.argmax(np.abs(H))] - 11.8) < 0.5  # the slab resonance, 12 Hz by design


# ------------------------------------------------------------------ physics of the chain

LAYERED = [ballasted_60e1(R=150.0), floating_slab()]


@pytest.mark.parametrize("track", LAYERED, ids=["ballasted", "slab"])
def test_second_layer_is_reciprocal_and_passive(track):
    """Reciprocity H_ab = H_ba (1e-9 of the point scale) and passivity: the 4×4 point and
    transfer mobility between two rail-head points has a positive semidefinite Hermitian
    part (the chain of passive parts is passive), 2 Hz–10 kHz."""
    f = np.geomspace(2.0, 1e4, 300)
    H = receptance_matrix(track, f, positions=[track.L / 2, track.L / 2 + 2.5])
    d = np.sqrt(np.abs(np.einsum("fii->fi", H)))
    assert np.all(np.abs(H - np.swapaxes(H, 1, 2)) <= 1e-9 * d[:, :, None] * d[:, None, :])
    Y = 2j * np.pi * f[:, None, None] * H
    eig = np.linalg.eigvalsh((Y + np.conj(np.swapaxes(Y, 1, 2))) / 2)
    assert np.all(eig[:, 0] >= -1e-9 * eig[:, -1])


@pytest.mark.parametrize("track", LAYERED, ids=["ballasted", "slab"])
def test_floquet_residues_against_quadrature_with_second_layer(track):
    """The default residues and the κ quadrature (rtol 1e-9) agree to 1e-7 of the largest
    entry: the frequency-dependent support changes nothing in either method."""
    f = np.geomspace(20.0, 5000.0, 20)
    z = [track.L / 2, track.L / 2 + 2.5]
    a = receptance_matrix(track, f, positions=z)
    b = receptance_matrix(track, f, positions=z, method="quadrature", rtol=1e-9)
    assert np.all(np.abs(a - b) <= 1e-7 * np.abs(a).max(axis=(1, 2), keepdims=True))


def test_sleeper_resonance_and_antiresonance():
    """On the ballasted track with light pad and ballast damping (5 and 2 kN·s/m; the
    preset's 75 kN·s/m pad smears the anti-resonance out) the mid-span point receptance
    shows the two-mass chain: the rail and sleeper in phase on the ballast (a peak below
    120 Hz), the anti-resonance where the pad holds the sleeper blocked,
    √((k_p + k_b)/m_s)/2π = 152 Hz (within 10 Hz: the rail's own inertia shifts it), and
    the rail on the pad in anti-phase above it. The single layer with the same static
    (series) stiffness has no dip there: |H| at least twice as large."""
    track = ballasted_60e1(R=math.inf, cv=5e3, cbv=2e3)
    f = np.arange(40.0, 420.0, 2.0)
    H = np.abs(receptance(track, f, load="vertical", load_z=0.3, z=0.3, response="vertical")[:, 0])
    i = np.argmax(H)
    j = i + np.argmin(H[i:])
    k = j + np.argmax(H[j:])
    assert 60.0 < f[i] < 120.0
    assert abs(f[j] - 152.0) < 10.0
    assert f[k] > f[j] + 40.0 and H[k] > 2 * H[j]
    series = track.kv * track.kbv / (track.kv + track.kbv)
    single = track.replace(**{n: 0.0 for n in SECOND_LAYER}, kv=series)
    Hs = receptance(single, f, load="vertical", load_z=0.3, z=0.3, response="vertical")[:, 0]
    assert H[j] < 0.5 * np.abs(Hs[j])


@pytest.mark.parametrize("load, response", [("vertical", "vertical"), ("lateral", "lateral")])
def test_moving_load_on_ballast_is_the_superposition_of_stationary_receptances(load, response):
    """The moving-load spectrum on the ballasted track, whose support is evaluated at each
    κ point's fixed-frame frequency ω = ω_F + vκ, against the superposition of stationary
    transfer receptances over the path (test_moving's reference: trapezoid step L/40, path
    ±30 m): within 1 %."""
    from test_moving import superposition_of_stationary_receptances

    track = ballasted_60e1()
    v, z_obs = 100 / 3.6, 0.3
    freqs = np.array([140.0, 150.0, 160.0, 185.0])
    got = moving_response(track, f_load=150.0, speed=v, load=load, response=response,
                          z_obs=z_obs, freqs=freqs, check_grid=False)  # fmt: skip
    ref = superposition_of_stationary_receptances(track, freqs, 150.0, v, load, response, z_obs)
    assert np.all(np.abs(got / ref - 1) < 0.01), (got, ref)


@pytest.mark.parametrize("f0", [90.0, 300.0])
def test_slow_transfer_harmonics_on_ballast_are_cell_fourier_coefficients(f0):
    """Two contacts 2.5 m apart moving at 1 km/h over the ballasted track, at the
    rail-and-sleeper resonance (90 Hz) and above it: every A_n[a, b] tends to the Fourier
    coefficients over one cell of the stationary receptance between the moving points
    (test_moving's v → 0 reference, 48-point periodic trapezoid on `receptance_matrix`, no
    κ integral of the moving load); within 0.5 % of the largest |A_0|. The moving-load
    integrand evaluates the support at ω = ω_F + vκ over a κ range of many cells, so this
    checks the frequency-dependent support there."""
    from curvetrack_core import moving_transfer_harmonics

    track = ballasted_60e1()
    z = np.array([0.3, 2.8])
    res = moving_transfer_harmonics(track, [f0], speed=1 / 3.6, contacts=z, n_harmonics=2)
    ss = np.arange(48) * track.L / 48
    H = np.array([receptance_matrix(track, [f0], positions=z + s)[0] for s in ss])
    ref = np.array(
        [np.mean(H * np.exp(-2j * np.pi * n * ss / track.L)[:, None, None], axis=0) for n in res.n]
    )
    scale = np.max(np.abs(ref[res.n == 0]))
    assert np.max(np.abs(res.A[0] - ref)) < 5e-3 * scale


def test_critical_speed_counts_travelling_waves_only(gb60):
    """The lowest phase speed of a layered track is the lowest stationary one: the sleeper
    branch (local vibration at every wavenumber, ω/k falling to zero) carries no wave. A
    rigidly fastened massless sleeper gives the single layer's; soft ballast, on which the
    sleepers move with the rail, lowers it; the floating slab's rail-and-slab (1560 kg/m on
    the pads and isolators in series, no slab bending stiffness) gives the classical
    (4 s EI/m²)^{1/4} of that beam within 2 % (the Timoshenko rail and the flexible pad
    account for the rest)."""
    from curvetrack_core.moving import lowest_phase_speed

    single = lowest_phase_speed(gb60)
    rigid = gb60.replace(ms=1e-3, Is=1e-5, kbv=1e12, kbh=1e12, kbz=1e12, kbr=1e12)
    assert lowest_phase_speed(rigid) == pytest.approx(single, rel=1e-4)
    soft = gb60.replace(**LAYER | {"kbv": 5e6, "kbh": 5e6})
    assert 100.0 < lowest_phase_speed(soft) < 0.7 * single
    slab = floating_slab()
    s = slab.kv * slab.kbv / (slab.kv + slab.kbv) / slab.L
    m = slab.rho * slab.A + slab.ms / slab.L
    classical = (4 * s * slab.E * slab.Ix / m**2) ** 0.25
    assert lowest_phase_speed(slab) == pytest.approx(classical, rel=0.02)


# ------------------------------------------------------------------ table, fit and FMUs


@pytest.fixture(scope="module", params=["ballasted", "slab"])
def layered_fit(request):
    """The stationary table and fit of the ballasted and the floating-slab preset."""
    from curvetrack_core import build_table, fit_table
    from fmu_src.build import default_contacts

    track = ballasted_60e1() if request.param == "ballasted" else floating_slab()
    table = build_table(track, default_contacts(track))
    return table, fit_table(table)


def test_fit_of_layered_table_meets_criterion_and_is_passive(layered_fit):
    """The stationary tables of the ballasted preset (from 20 Hz) and of the floating slab
    (from 5.8 Hz, half its 11.7 Hz isolator frequency, `table.lowest_frequency`, so that its
    resonance is fitted) are fitted to the default criterion (point
    terms within 1 % of |H|, cross and transfer terms within 1 % of √(|H_ii||H_jj|)) and
    the fit is passive: Re(iω H(iω)) positive semidefinite from 0
    to 10× the table's top frequency on a grid independent of the enforcement's
    (test_rational's check; 1e-12 of the largest eigenvalue for rounding). The chain of
    passive parts is passive, so a passive fit must exist."""
    from curvetrack_core.rational import fit_errors, mobility_hermitian_eigs

    table, model = layered_fit
    err = fit_errors(model, table.freqs, table.H)
    assert err["point_max"] <= 0.01 and err["cross_max"] <= 0.01
    fmax = 10 * table.freqs[-1]
    grid = np.concatenate([np.linspace(0.0, fmax, 40001)[1:], np.geomspace(0.01, fmax, 5000)])
    w = 2 * np.pi * grid
    lam = mobility_hermitian_eigs(model, w)
    assert lam[:, 0].min() >= -1e-12 * lam.max()
    d = np.sqrt(np.abs(np.diag(table.static)))
    assert np.all(np.abs(model.static() - table.static) <= 0.005 * np.outer(d, d))


def test_layered_fmus_agree_between_runtimes_and_state_the_layer(layered_fit, tmp_path):
    """Both runtimes of the ballasted and the floating-slab track's FMU declare every
    numeric Track field as a calculated parameter ``track_<field>`` with the build's value
    and unit (the second layer among them), and step the same model file to the same
    displacements (1e-12 of the largest, 400 steps of random forces)."""
    from fmpy import read_model_description
    from test_fmu import CHANNELS
    from test_fmu import Track as FmuTrack

    from fmu_src.build import build_description, model_track, package_track, read_fmu_model
    from fmu_src.track_runtime.model_file import model_text

    table, model = layered_fit
    text = model_text(model.to_dict(), build_description(table, model))
    rng = np.random.default_rng(3)
    forces = 64e3 + 5e3 * rng.standard_normal((400, len(CHANNELS)))
    out = {}
    for runtime in ("pythonfmu", "native"):
        fmu = package_track(text, tmp_path / f"{runtime}.fmu", runtime)
        md = read_model_description(str(fmu))
        var = {v.name: v for v in md.modelVariables}
        fields = {"kbv": "N/m", "ms": "kg", "Is": "kg.m2", "cbr": "N.m.s/rad", "E": "Pa"}
        for field, unit in fields.items():
            v = var[f"track_{field}"]
            assert v.causality == "calculatedParameter" and v.unit == unit
        assert "track_support" not in var  # a text field: in the model file only
        assert model_track(read_fmu_model(fmu)) == table.track  # the model file's record
        tr = FmuTrack(fmu, forces=forces[0])
        # Calculated parameters have no start value in the description (FMI 2.0): the
        # instance reports them.
        got = tr.slave.getReal([tr.vr[f"track_{f}"] for f in fields])
        assert got == [getattr(table.track, f) for f in fields]
        out[runtime] = tr.run(forces, 2e-5)
        tr.close()
    scale = np.abs(out["pythonfmu"]).max()
    assert np.abs(out["native"] - out["pythonfmu"]).max() <= 1e-12 * scale


# ------------------------------------------------------------------ rolling over sleepers


def test_finite_element_wheel_on_sleepers_starts_in_equilibrium():
    """`direct.rolling_wheel_history` on the ballasted track (sleepers as unknowns of the
    Newmark system): at a creeping 1 cm/s the contact force stays at the static load
    within 1e-4 (as on the single layer, test_rolling)."""
    from curvetrack_core.direct import rolling_wheel_history

    kw = dict(wheel_mass=710.0, contact_stiffness=1.22e9, static_load=64108.35, step=2e-5)
    _, F = rolling_wheel_history(ballasted_60e1(), speed=0.01, z_start=0.3, duration=0.02, **kw)
    assert np.max(np.abs(F / 64108.35 - 1)) < 1e-4


@pytest.mark.slow  # a moving table with its checks and a finite-element run: about 3 min
def test_sleeper_passing_lines_against_finite_elements_with_sleepers():
    """A wheel (710 kg, 64.1 kN static load, linearised Hertz contact 1.22 GN/m) rolling at
    120 km/h over the smooth ballasted track: the rolling model (default moving table,
    checked fits, static corrections) coupled by the co-simulation master against
    `direct.rolling_wheel_history` with every sleeper an unknown of the Newmark system (no
    code shared with the moving-load solution, the fits or the master). The contact-force
    lines at p·v/L, p = 1…5, over 16 sleeper periods after 0.1 s (an integer number of
    periods, so the FE mesh's node-passing artefact at 16 v/L and its multiples drops
    out), agree within 5 % of the largest line in complex amplitude."""
    from test_rolling import rolling_wheel_both_ways

    track = ballasted_60e1(R=math.inf)
    v, h = 120 / 3.6, 2e-5
    period = track.L / v
    duration = 0.1 + 16 * period + 0.005
    t, F_fe, F_model = rolling_wheel_both_ways(track, v, h, duration)
    F_model = F_model[: t.size]
    sel = (t >= 0.1) & (t < 0.1 + 16 * period - h / 2)

    def lines(F):
        tt, x = t[sel], F[sel] - F[sel].mean()
        return np.array(
            [2 * np.mean(x * np.exp(-2j * np.pi * p * tt / period)) for p in range(1, 6)]
        )

    a, b = lines(F_fe), lines(F_model)
    assert np.abs(a).max() > 100.0  # N: the wheel does feel the sleepers pass
    assert np.all(np.abs(a - b) <= 0.05 * np.abs(a).max()), (np.abs(a), np.abs(b))


# ------------------------------------------------------------------ decay, rails, interfaces


@pytest.mark.parametrize("direction", ["vertical", "lateral"])
def test_decay_rates_on_ballast(direction):
    """EN 15461 decay rates of the ballasted track against the same pads on a rigid base.
    From the 1.6 kHz band up the sleeper is held still by its inertia (the support differs
    from the pad by k_p/(ω² m_s) ≤ 1.3 %), so the rates agree within 3 %; in the 125 and
    160 Hz bands, around the sleeper resonance, the chain changes them by more than 20 %."""
    from curvetrack_core import decay_rate

    track = ballasted_60e1(R=math.inf)
    rigid = track.replace(**{n: 0.0 for n in SECOND_LAYER})
    a, b = decay_rate(track, direction=direction), decay_rate(rigid, direction=direction)
    assert np.all(np.isfinite(a.rates)) and np.all(a.rates > 0)
    high = a.centres >= 1500.0
    assert np.all(np.abs(a.rates[high] / b.rates[high] - 1) < 0.03)
    low = (a.centres > 110.0) & (a.centres < 180.0)
    assert np.all(np.abs(a.rates[low] / b.rates[low] - 1) > 0.2)


def test_rail_sections():
    """Each section gives the fields of its source; h1 is the head top less the 14 mm of
    the gauge point; UIC60 is 60E1; names are case-insensitive; a preset takes a rail and
    an explicit field still wins; unknown names are refused with the list."""
    from curvetrack_core import preset, rail_names, rail_section

    assert rail_names() == ["49E1", "54E1", "60E1", "60E2", "GB60", "UIC60"]
    s = rail_section("60E1")
    assert s["A"] == 76.71e-4 and s["Ix"] == 3.03813e-5 and s["Id"] == 2.21072e-6
    assert s["h1"] == pytest.approx(0.09109 - 0.014)
    assert rail_section("uic60") == s
    assert rail_section("GB60")["A"] == metro_gb60().A  # the paper's Table 3 rail
    for name in ("60E1", "60E2", "54E1", "49E1"):
        sec = rail_section(name)
        assert 0.05 < sec["h1"] < 0.08 and sec["Ix"] > 4 * sec["Iy"]
        assert sec["rho"] * sec["A"] == pytest.approx(int(name[:2]), rel=0.02)  # kg/m
    t = preset("metro_gb60", rail="54E1")
    assert t.A == rail_section("54E1")["A"] and t.kv == metro_gb60().kv
    assert preset("metro_gb60", rail="54E1", h1=0.07).h1 == 0.07
    with pytest.raises(ValueError, match="rail must be one of 49E1, 54E1"):
        rail_section("UIC54")


def test_cli_with_rail_preset_and_layer_overrides(tmp_path, capsys):
    """``--preset ballasted_60e1 --rail 54E1 --set kbv=...`` computes on that track and
    writes its fields; a bad rail or a partial layer exits 2 with a one-line message."""
    from curvetrack.cli import main

    out = tmp_path / "r.csv"
    argv = ["receptance", "--preset", "ballasted_60e1", "--rail", "54E1", "--set", "kbv=4e7",
            "--n", "20", "-o", str(out)]  # fmt: skip
    assert main(argv) == 0
    text = out.read_text()
    assert "kbv = 40000000.0" in text and f"A = {rail_section_area('54E1')!r}" in text
    assert main(["receptance", "--rail", "S49", "-o", str(out)]) == 2
    assert "--rail: rail must be one of" in capsys.readouterr().err
    assert main(["receptance", "--set", "ms=200", "-o", str(out)]) == 2
    assert "second support layer is given in part" in capsys.readouterr().err


def rail_section_area(name):
    from curvetrack_core import rail_section

    return rail_section(name)["A"]


def test_scenario_and_study_take_the_layer_and_the_rail(tmp_path):
    """A scenario's ``[track]`` takes ``rail`` and the layer's fields; the built-in
    ``ballasted`` scenario is the preset at 120 km/h with rolling contacts; a partial layer
    is refused naming the file; a frequency study varies ``track.kbv`` and ``track.rail``,
    and the stiffer ballast raises the vertical mobility's peak frequency."""
    from studies.execution import run_sweep
    from studies.store import read_table
    from studies.study_file import load_study
    from vehicle_demo.scenario import builtin, from_mapping, load

    sc = load(builtin("ballasted"))
    assert sc.track == ballasted_60e1() and sc.speed == pytest.approx(33.333)
    assert sc.contact == "rolling"
    data = {"name": "x", "track": {"preset": "ballasted_60e1", "rail": "49E1", "kbv": 3e7}}
    t = from_mapping(data).track
    assert t.Ix == pytest.approx(1.83086e-5) and t.kbv == 3e7 and t.ms == 125.5
    with pytest.raises(ValueError, match="x.toml: track: .*second support layer"):
        from_mapping({"name": "x", "track": {"kbv": 3e7}}, source="x.toml")
    study = tmp_path / "s.toml"
    study.write_text(
        '[study]\nkind = "frequency"\ndecay = false\nbase = "ballasted"\n[axes]\n'
        '"track.kbv" = [2e7, 2e8]\n"track.rail" = ["60E1", "49E1"]\n'
    )
    rep = run_sweep(load_study(study), tmp_path / "out", workers=0, progress=False)
    rows = read_table(rep.table)
    assert len(rows) == 4 and all(r["status"] == "ok" for r in rows)
    # Rail names stay text in the table (60E1 would otherwise read as the number 600).
    assert [r["track.rail [-]"] for r in rows] == ["60E1", "49E1", "60E1", "49E1"]
    if rep.parquet is not None:
        import pyarrow.parquet as pq

        assert pq.read_table(rep.parquet).column("track.rail [-]").to_pylist()[0] == "60E1"
    pp = {(r["track.kbv [N/m]"], r["track.rail [-]"]): r["pinned_pinned_frequency [Hz]"]
          for r in rows}  # fmt: skip
    # Pinned–pinned ∝ √(EI/m)/L² for Euler–Bernoulli (0.855 from 60E1 to 49E1); the
    # Timoshenko rails' shear softens the stiffer one more, and the ballast does not matter
    # at 1 kHz.
    assert 0.8 < pp[(2e7, "49E1")] / pp[(2e7, "60E1")] < 0.95
    assert pp[(2e8, "60E1")] == pytest.approx(pp[(2e7, "60E1")], rel=1e-3)
